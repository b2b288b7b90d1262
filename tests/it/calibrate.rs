//! `camscroll calibrate` on recordings: a still part then a sweep. The proposal, replayed,
//! keeps rest still and scrolls the sweep the asked distance.

use crate::support::*;
use camscroll::frame::PixelFormat;
use camscroll::synth::{ClipSpec, GrayImage, path_with_legs, write_clip};
use std::path::Path;

/// 3.5 s still (105 frames), a 1.5 s sweep down at 2 px/frame (90 px), 1 s still.
pub(crate) fn sweep_clip(path: &Path) -> Vec<(f64, f64)> {
    let photo = GrayImage::load_pgm(&root().join("fixtures/photos/gravel.pgm")).unwrap();
    let mut p = path_with_legs((40.0, 20.0), 4.0, &[(0, 45)], 30);
    let mut still = vec![p[0]; 75];
    still.append(&mut p);
    let spec = ClipSpec {
        width: 160,
        height: 120,
        zoom: 2.0,
        path: still,
        blur_samples: 2,
        exposure: 0.5,
        noise_sigma: 2.0,
        seed: 21,
        fps: 30.0,
    };
    write_clip(&photo, &spec, PixelFormat::Gray, path).unwrap()
}

fn proposal(stdout: &[u8]) -> (f64, f64, f64) {
    let text = String::from_utf8_lossy(stdout);
    let t: toml::Table = text.parse().unwrap_or_else(|e| panic!("{e}: {text}"));
    let s = t["scroll"].as_table().unwrap();
    let v = |k: &str| s[k].as_float().unwrap();
    assert_eq!(v("scale_x"), v("scale_y"));
    (v("threshold_x"), v("threshold_y"), v("scale_y"))
}

#[test]
fn calibration_proposes_a_still_threshold_and_the_asked_scale() {
    let dir = tempfile::tempdir().unwrap();
    let clip = dir.path().join("sweep.y4m");
    let truth = sweep_clip(&clip);
    let c = clip.to_str().unwrap();
    let out = run_bin(&["calibrate", "--replay", c, "--distance", "900"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("Hold the camera still") && err.contains("one steady sweep"),
        "{err}"
    );
    let (tx, ty, scale) = proposal(&out.stdout);

    // The thresholds clear the rest motion measured here, and stay far below the sweep.
    let msgs = replay_messages(&TestSettings::replay(&clip).build());
    let motion = of_type(&msgs, "motion");
    let rest_max = |axis: &str| {
        motion
            .iter()
            .take(100)
            .skip(1)
            .map(|m| f(m, axis).abs())
            .fold(0.0, f64::max)
    };
    assert!(tx > rest_max("vx") && ty > rest_max("vy"), "{tx} {ty}");
    assert!(tx < 0.5 && ty < 0.5, "{tx} {ty}");
    // The sweep moves the camera 90 px: the scale is about 900 / 90.
    let moved: f64 = truth.iter().map(|t| t.1).sum();
    assert!((moved - 90.0).abs() < 1e-9);
    assert!((scale - 10.0).abs() < 0.5, "scale {scale}");

    // Replayed with the proposal: nothing at rest, the sweep scrolls 900 px.
    let sets: Vec<String> = [
        ("threshold_x", tx),
        ("threshold_y", ty),
        ("scale_x", scale),
        ("scale_y", scale),
    ]
    .iter()
    .map(|(k, v)| format!("scroll.{k}={v}"))
    .collect();
    let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
    let msgs = replay_messages(&TestSettings::replay(&clip).set(&sets).build());
    let scrolls = of_type(&msgs, "scroll");
    assert!(scrolls.iter().all(|s| seq(s) >= 105), "scrolled at rest");
    let dy: f64 = scrolls.iter().map(|s| f(s, "dy")).sum();
    assert!(
        (dy - 900.0).abs() < 0.02 * 900.0,
        "the sweep scrolled {dy} px"
    );

    // --write puts the values into the config file and keeps its comments.
    let config = dir.path().join("camscroll.toml");
    std::fs::copy(root().join("config/camscroll.toml"), &config).unwrap();
    let cfg = config.to_str().unwrap();
    let out = run_bin(&[
        "calibrate",
        "--replay",
        c,
        "--distance",
        "900",
        "--config",
        cfg,
        "--write",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&config).unwrap();
    assert!(text.contains("# The 1-euro filter"), "comments lost");
    let s = camscroll::config::load(Some(&config), &Default::default()).unwrap();
    assert_eq!(
        (s.scroll.threshold_x, s.scroll.threshold_y, s.scroll.scale_y),
        (tx, ty, scale)
    );
}

#[test]
fn calibration_names_what_it_could_not_measure() {
    let fail = |args: &[&str], code: i32, needle: &str| {
        let out = run_bin(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    };
    let uniform = fixture("uniform.y4m");
    let rest = fixture("rest.y4m");
    let rect = fixture("rectangle.y4m");
    // A blank wall: never tracked.
    fail(
        &[
            "calibrate",
            "--replay",
            uniform.to_str().unwrap(),
            "--still",
            "0.5",
        ],
        1,
        "tracked on",
    );
    // 24 frames: shorter than the still phase.
    fail(
        &["calibrate", "--replay", rest.to_str().unwrap()],
        1,
        "ended during the still phase",
    );
    // Still, then nothing moves before the end.
    fail(
        &[
            "calibrate",
            "--replay",
            rest.to_str().unwrap(),
            "--still",
            "0.4",
        ],
        1,
        "no sweep",
    );
    fail(
        &["calibrate", "--replay", rect.to_str().unwrap(), "--write"],
        2,
        "--config",
    );
    fail(
        &[
            "calibrate",
            "--replay",
            rect.to_str().unwrap(),
            "--distance",
            "0",
        ],
        2,
        "positive",
    );
}
