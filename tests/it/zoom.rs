//! The zoom gesture through the production pipeline: a generated clip of a camera approaching
//! a photo (the content grows 25 %), replayed with and without `zoom.enabled`, and served to a
//! client that subscribes to `zoom` only (which opens the on-demand source).

use crate::support::*;
use camscroll::synth::{GrayImage, write_scaled_clip};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The true zoom of the clip.
const TRUTH: f64 = 1.25;

/// Writes the clip into `dir`: 320 x 240 at 30 fps, rest 1 s, the content grows 25 % over
/// 1 s about the frame centre, rest 0.7 s.
fn zoom_clip(dir: &Path) -> PathBuf {
    let photo = GrayImage::load_pgm(&root().join("fixtures/photos/gravel.pgm"))
        .unwrap()
        .mirror_tiled(900, 700);
    let grow = TRUTH.powf(1.0 / 30.0);
    let views: Vec<_> = (0..80)
        .map(|k: i32| ((450.0, 350.0), grow.powi((k - 30).clamp(0, 30))))
        .collect();
    let path = dir.join("zoom.y4m");
    write_scaled_clip(&photo, (320, 240), 30.0, &views, &path).unwrap();
    path
}

/// The product of the zoom lines' factors, and their number.
fn product(msgs: &[&Value]) -> (f64, usize) {
    (msgs.iter().map(|m| f(m, "factor")).product(), msgs.len())
}

#[test]
fn a_replayed_approach_zooms_by_the_truth_only_when_enabled() {
    let dir = tempfile::tempdir().unwrap();
    let clip = zoom_clip(dir.path());
    let clip = clip.to_str().unwrap();
    let on = run_bin(&["replay", clip, "--set", "zoom.enabled=true"]);
    assert!(
        on.status.success(),
        "{}",
        String::from_utf8_lossy(&on.stderr)
    );
    let msgs = parse_lines(&on.stdout);
    let (total, steps) = product(&of_type(&msgs, "zoom"));
    eprintln!("replay: zoom x{total:.4} in {steps} steps (truth x{TRUTH})");
    assert!(
        (total / TRUTH - 1.0).abs() < 0.02,
        "x{total} in {steps} steps"
    );
    // While only zooming, the page hardly scrolls.
    let px: f64 = of_type(&msgs, "scroll")
        .iter()
        .map(|s| f(s, "dx").abs() + f(s, "dy").abs())
        .sum();
    assert!(px < 3.0, "scrolled {px} px");
    let off = run_bin(&["replay", clip]);
    assert!(off.status.success());
    let msgs = parse_lines(&off.stdout);
    assert!(of_type(&msgs, "zoom").is_empty(), "zoom lines while off");
    assert_eq!(of_type(&msgs, "motion").len(), 80);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_zoom_only_subscriber_opens_the_source_and_gets_the_steps() {
    let dir = tempfile::tempdir().unwrap();
    let clip = zoom_clip(dir.path());
    let settings = TestSettings::replay(&clip)
        .socket(&dir.path().join("s.sock"))
        .realtime()
        .set(&["zoom.enabled=true", "source.idle_close_s=0.1"])
        .build();
    let d = TestDaemon::start(settings).await;
    let sock = d.socket().to_path_buf();
    let mut watcher = subscribed(&sock, r#"{"cmd":"subscribe","streams":["status"]}"#).await;
    watcher.next_state("idle").await;
    let mut c = subscribed(&sock, r#"{"cmd":"subscribe","streams":["zoom","status"]}"#).await;
    c.next_state("starting").await;
    let mut zooms = Vec::new();
    let limit = Duration::from_secs(10);
    tokio::time::timeout(limit, async {
        loop {
            let m = c.next().await.expect("open until the end");
            match m["type"].as_str() {
                Some("zoom") => zooms.push(m),
                Some("status") if m["state"] == "ended" => break,
                Some("status") | Some("lagged") => {}
                other => panic!("not subscribed: {other:?} {m}"),
            }
        }
    })
    .await
    .expect("the clip ends");
    let (total, steps) = product(&zooms.iter().collect::<Vec<_>>());
    eprintln!("served: zoom x{total:.4} in {steps} steps (truth x{TRUTH})");
    assert!(
        (total / TRUTH - 1.0).abs() < 0.02,
        "x{total} in {steps} steps"
    );
}
