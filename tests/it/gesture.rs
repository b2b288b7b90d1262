//! The gesture pipeline in the production path: auto-pause on a covered lens, and the default
//! feel on a sweep.

use crate::support::*;
use camscroll::frame::PixelFormat;
use camscroll::source::y4m::Y4mWriter;
use camscroll::synth::{ClipSpec, GrayImage, Rng, path_with_legs, render_frame};
use std::path::Path;

/// A clip that moves down over a photo, has its lens covered (dark, noisy frames) for
/// `covered` frames, and moves down again. Returns the frames' index ranges.
fn covered_clip(path: &Path, covered: usize) -> (usize, usize) {
    let photo = GrayImage::load_pgm(&root().join("fixtures/photos/coffee.pgm")).unwrap();
    let spec = ClipSpec {
        width: 160,
        height: 120,
        zoom: 2.0,
        path: path_with_legs((40.0, 20.0), 4.0, &[(0, 30)], 5),
        blur_samples: 2,
        exposure: 0.5,
        noise_sigma: 2.0,
        seed: 5,
        fps: 30.0,
    };
    let n = spec.path.len();
    let (cover_from, cover_to) = (18, 18 + covered);
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = Y4mWriter::new(file, 160, 120, 30.0, PixelFormat::Gray).unwrap();
    let mut rng = Rng::new(9);
    let mut luma = vec![0u8; 160 * 120];
    // Frames after the cover replay the path from its start, so the camera moves again.
    for i in 0..cover_to + n {
        if (cover_from..cover_to).contains(&i) {
            for p in &mut luma {
                *p = (6.0 + 1.5 * rng.normal()).round().clamp(0.0, 255.0) as u8;
            }
        } else {
            let k = if i < cover_from {
                i
            } else {
                (i - cover_to) % n
            };
            render_frame(&photo, &spec, k, &mut rng, &mut luma);
        }
        w.write_luma(&luma).unwrap();
    }
    use std::io::Write;
    w.finish().unwrap().flush().unwrap();
    (cover_from, cover_to)
}

fn statuses(msgs: &[serde_json::Value]) -> Vec<(u64, String, String)> {
    of_type(msgs, "status")
        .iter()
        .filter(|m| m.get("seq").is_some_and(|s| s.is_u64()))
        .map(|m| {
            (
                seq(m),
                m["state"].as_str().unwrap().to_string(),
                m["reason"].as_str().unwrap_or("").to_string(),
            )
        })
        .collect()
}

#[test]
fn covering_the_lens_auto_pauses_until_tracking_is_stable() {
    let dir = tempfile::tempdir().unwrap();
    let clip = dir.path().join("covered.y4m");
    // 1.5 s covered: more than scroll.auto_pause.after_s (1 s).
    let (from, to) = covered_clip(&clip, 45);
    let msgs = replay_messages(&TestSettings::replay(&clip).build());
    let st = statuses(&msgs);
    let find = |state: &str| st.iter().find(|s| s.1 == state).cloned();
    let lost = find("lost").expect("lost when covered");
    let held = find("auto_paused").expect("auto_paused after a second lost");
    assert!((from as u64..from as u64 + 3).contains(&lost.0), "{st:?}");
    // Held one second after the loss began (30 frames at 30 fps).
    assert_eq!(held.0, lost.0 + 30, "{st:?}");
    assert!(held.2.contains("lens covered"), "{held:?}");
    // Released once tracking has been stable for 0.5 s (15 frames) after uncovering.
    let back = st
        .iter()
        .find(|s| s.0 > held.0 && s.1 == "tracking")
        .expect("tracking again");
    assert!(back.2.contains("stable"), "{back:?}");
    assert!(
        (to as u64 + 14..to as u64 + 19).contains(&back.0),
        "uncovered at {to}: {st:?}"
    );
    // Nothing scrolls from the loss to the release, though the camera moves after uncovering;
    // motion is reported as zero while held, and scrolling resumes after.
    let scrolls: Vec<u64> = of_type(&msgs, "scroll").iter().map(|m| seq(m)).collect();
    assert!(
        !scrolls.iter().any(|s| (lost.0..back.0).contains(s)),
        "{scrolls:?}"
    );
    for m in of_type(&msgs, "motion") {
        if m["state"] == "auto_paused" {
            assert_eq!((f(m, "vx"), f(m, "vy")), (0.0, 0.0), "{m}");
        }
    }
    assert!(scrolls.iter().any(|s| *s > back.0 && *s < back.0 + 10));
    assert!(scrolls.iter().any(|s| *s < lost.0));

    // A short cover (0.5 s) is only lost: no auto-pause.
    let short = dir.path().join("short.y4m");
    covered_clip(&short, 15);
    let st = statuses(&replay_messages(&TestSettings::replay(&short).build()));
    assert!(st.iter().any(|s| s.1 == "lost"), "{st:?}");
    assert!(!st.iter().any(|s| s.1 == "auto_paused"), "{st:?}");
    // Switched off: lost for as long as it lasts, never auto_paused.
    let st = statuses(&replay_messages(
        &TestSettings::replay(&clip)
            .set(&["scroll.auto_pause.enabled=false"])
            .build(),
    ));
    assert!(!st.iter().any(|s| s.1 == "auto_paused"), "{st:?}");
}

#[test]
fn the_default_feel_keeps_the_distance_and_turns_in_a_few_frames() {
    // rectangle.y4m: right, down, left, up, with rests. With the defaults' smoothing, axis
    // lock and hysteresis (a constant gain: acceleration scrolls further by design) the
    // total is the paper's rule's total within 2 %.
    let clip = fixture("rectangle.y4m");
    let sum = |msgs: &[serde_json::Value]| {
        of_type(msgs, "scroll")
            .iter()
            .fold((0.0, 0.0, 0), |(x, y, both), s| {
                let (dx, dy) = (f(s, "dx"), f(s, "dy"));
                (
                    x + dx.abs(),
                    y + dy.abs(),
                    both + usize::from(dx != 0.0 && dy != 0.0),
                )
            })
    };
    let ours = sum(&replay_messages(
        &TestSettings::replay(&clip)
            .set(&["scroll.acceleration.enabled=false"])
            .build(),
    ));
    let paper = sum(&replay_messages(
        &TestSettings::replay(&clip)
            .set(&[
                "scroll.acceleration.enabled=false",
                "scroll.smoothing.enabled=false",
                "scroll.axis_lock.enabled=false",
                "scroll.hysteresis=0",
            ])
            .build(),
    ));
    // Only the smoothed turns at the path's three corners go diagonally (3 frames each at
    // most). (The legs here are straight; the axis lock's work on a wobbly sweep is in
    // gesture.rs's unit tests.)
    assert!(ours.2 <= 9, "diagonal scrolls: {ours:?}");
    for (a, b) in [(ours.0, paper.0), (ours.1, paper.1)] {
        assert!((a - b).abs() < 0.02 * b, "{ours:?} vs {paper:?}");
    }
}
