//! `camscroll view` in a real terminal (tmux), driven by a real daemon replaying a clip: what
//! the pane shows is the text at the offset the scroll stream adds up to.

use crate::support::*;
use camscroll::frame::PixelFormat;
use camscroll::synth::{ClipSpec, GrayImage, path_with_legs, write_clip};
use std::time::{Duration, Instant};

fn text_line(i: usize) -> String {
    // "L0042:" then 400 columns whose digits say where they are (column 10 starts "0010").
    let mut l = format!("L{i:04}:");
    while l.len() < 400 {
        l.push_str(&format!("{:04}_{i:04}|", l.len()));
    }
    l
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_viewer_shows_the_text_where_the_scroll_stream_moved_it() {
    let dir = tempfile::tempdir().unwrap();
    let text = dir.path().join("big.txt");
    let lines: Vec<String> = (0..3000).map(text_line).collect();
    std::fs::write(&text, lines.join("\n") + "\n").unwrap();
    // The camera moves right, then down: the window moves right and down over the text.
    let clip = dir.path().join("pan.y4m");
    let photo = GrayImage::load_pgm(&root().join("fixtures/photos/coffee.pgm")).unwrap();
    let spec = ClipSpec {
        width: 160,
        height: 120,
        zoom: 2.0,
        path: path_with_legs((40.0, 30.0), 4.0, &[(25, 0), (0, 40)], 5),
        blur_samples: 2,
        exposure: 0.5,
        noise_sigma: 2.0,
        seed: 3,
        fps: 30.0,
    };
    write_clip(&photo, &spec, PixelFormat::Gray, &clip).unwrap();
    let sock = dir.path().join("cs.sock");
    let daemon = TestDaemon::start(
        TestSettings::replay(&clip)
            .socket(&sock)
            .paused()
            .set(&["scroll.scale_x=3", "scroll.scale_y=15"])
            .build(),
    )
    .await;
    let mut me = subscribed(
        &sock,
        r#"{"cmd":"subscribe","streams":["scroll","status"]}"#,
    )
    .await;

    let tmux = Tmux::new(format!("camscroll-test-{}", std::process::id()), "view");
    // The viewer connects through a relay that sees its subscription acknowledged.
    let relay = Relay::start(&sock, &dir.path().join("relay.sock"));
    let viewer = format!(
        "{} view {} --socket {}",
        bin().display(),
        text.display(),
        relay.path().display()
    );
    let out = tmux.cmd(&[
        "new-session",
        "-d",
        "-s",
        "view",
        "-x",
        "100",
        "-y",
        "30",
        &viewer,
    ]);
    assert!(out.status.success(), "{out:?}");
    let pane = tmux.wait_for("lines 1-29 of 3000");
    assert!(pane.starts_with("L0000:"), "{pane}");
    // The viewer subscribed: play the clip.
    relay.wait_for_subscriptions(1).await;
    resume(&sock).await;
    // Where the window must be: each delta added, kept inside the text (3000 lines in 29
    // rows of 16 px, 400 columns in 100 of 8 px).
    let (max_x, max_y) = ((400.0 - 100.0) * 8.0, (3000.0 - 29.0) * 16.0);
    let (mut x, mut y) = (0.0f64, 0.0f64);
    loop {
        let m = me.next().await.unwrap();
        match m["type"].as_str() {
            Some("scroll") => {
                x = (x + f(&m, "dx")).clamp(0.0, max_x);
                y = (y + f(&m, "dy")).clamp(0.0, max_y);
            }
            Some("status") if m["state"] == "ended" => break,
            _ => {}
        }
    }
    let (top, left) = ((y / 16.0).floor() as usize, (x / 8.0).floor() as usize);
    assert!(
        top > 50 && left > 10,
        "the clip moves the window: ({x}, {y})"
    );
    let expect: String = lines[top].chars().skip(left).take(100).collect();
    let status = format!("lines {}-{} of 3000  col {}", top + 1, top + 29, left + 1);
    let pane = tmux.wait_for(&status);
    let rows: Vec<&str> = pane.lines().collect();
    assert_eq!(rows[0], expect, "pane:\n{pane}");
    let next: String = lines[top + 28].chars().skip(left).take(100).collect();
    assert_eq!(rows[28], next);
    // q quits and gives the terminal back.
    tmux.cmd(&["send-keys", "-t", "view", "q"]);
    let deadline = Instant::now() + WAIT;
    while tmux.cmd(&["has-session", "-t", "view"]).status.success() {
        assert!(Instant::now() < deadline, "the viewer did not quit on q");
        std::thread::sleep(Duration::from_millis(50));
    }
    daemon.stop().await;
}

#[test]
fn the_viewer_names_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("none.sock");
    let out = run_bin(&["view", "/no/such/text", "--socket", sock.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/no/such/text"));
    let text = dir.path().join("t.txt");
    std::fs::write(&text, "hello\n").unwrap();
    let out = run_bin(&[
        "view",
        text.to_str().unwrap(),
        "--socket",
        sock.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("none.sock") && err.contains("camscroll run"),
        "{err}"
    );
    let out = run_bin(&["view", text.to_str().unwrap(), "--row-px", "0"]);
    assert_eq!(out.status.code(), Some(2));
}
