//! The camera on demand, with a real-time replay standing in for the camera (a fast replay is
//! never closed): the source is open only while a client consumes motion, closed
//! `source.idle_close_s` after the last one and while paused, and the daemon exits after
//! `server.idle_exit_s` without a client. "Open" is checked from the process's own file
//! descriptors (/proc/self/fd), as the VM test checks /dev/video*.

use crate::support::{Client, TestDaemon, TestSettings, command, fixture, subscribed};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Whether any file descriptor of this process points at `path`.
fn holds(path: &Path) -> bool {
    std::fs::read_dir("/proc/self/fd")
        .unwrap()
        .filter_map(|e| std::fs::read_link(e.ok()?.path()).ok())
        .any(|target| target == path)
}

/// Polls `cond` every 20 ms for at most `limit` (a hang bound); whether it came true, and when.
async fn within(limit: Duration, mut cond: impl FnMut() -> bool) -> Option<Duration> {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if cond() {
            return Some(t0.elapsed());
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    None
}

/// A private copy of a clip (so that no other test's file descriptor counts), served in real
/// time with an idle close of `close_s`.
async fn daemon(dir: &Path, close_s: f64, sets: &[&str]) -> (TestDaemon, PathBuf) {
    let clip = dir.join("clip.y4m");
    std::fs::copy(fixture("rectangle.y4m"), &clip).unwrap();
    let mut all = vec![format!("source.idle_close_s={close_s}")];
    all.extend(sets.iter().map(|s| s.to_string()));
    let settings = TestSettings::replay(&clip)
        .socket(&dir.join("s.sock"))
        .live()
        .set(&all)
        .build();
    (TestDaemon::start(settings).await, clip)
}

async fn status(sock: &Path) -> Value {
    command(sock, r#"{"cmd":"status"}"#).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_source_is_open_only_while_a_client_consumes_motion() {
    let dir = tempfile::tempdir().unwrap();
    let (d, clip) = daemon(dir.path(), 0.5, &[]).await;
    let sock = d.socket().to_path_buf();
    // Nobody subscribes: closed after idle_close_s.
    let closed = within(Duration::from_secs(10), || !holds(&clip)).await;
    assert!(closed.is_some(), "still open with no consumer");
    let st = status(&sock).await;
    assert_eq!(st["source_open"], false, "{st}");
    assert_eq!(st["state"], "idle", "{st}");
    assert_eq!(st["consumers"], 0, "{st}");
    // A client that only connects and asks does not open it.
    let mut watcher = subscribed(&sock, r#"{"cmd":"subscribe","streams":["status"]}"#).await;
    command(&sock, r#"{"cmd":"get"}"#).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(!holds(&clip), "opened for a status-only client");
    // A subscriber opens it: starting (with the reason), then tracking motion within 2 s.
    let t0 = Instant::now();
    let mut c = subscribed(
        &sock,
        r#"{"cmd":"subscribe","streams":["motion","status"]}"#,
    )
    .await;
    let starting = c.next_state("starting").await;
    assert!(
        starting["reason"]
            .as_str()
            .unwrap()
            .contains("source is open"),
        "{starting}"
    );
    c.next_where("tracking motion", |m| {
        m["type"] == "motion" && m["state"] == "tracking"
    })
    .await;
    assert!(t0.elapsed() < Duration::from_secs(2), "{:?}", t0.elapsed());
    assert!(holds(&clip));
    let st = status(&sock).await;
    assert_eq!(
        (st["source_open"].clone(), st["consumers"].clone()),
        (true.into(), 1.into())
    );
    // The status watcher heard of both changes.
    watcher.next_state("starting").await;
    // The subscriber leaves: closed within idle_close_s + 1 s.
    drop(c);
    let t1 = Instant::now();
    assert!(
        within(Duration::from_secs(10), || !holds(&clip))
            .await
            .is_some()
    );
    assert!(
        t1.elapsed() < Duration::from_millis(1500),
        "{:?}",
        t1.elapsed()
    );
    watcher.next_state("idle").await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pause_closes_the_source_and_resume_and_toggle_reopen_it() {
    let dir = tempfile::tempdir().unwrap();
    let (d, clip) = daemon(dir.path(), 3.0, &[]).await;
    let sock = d.socket().to_path_buf();
    let mut c = subscribed(
        &sock,
        r#"{"cmd":"subscribe","streams":["motion","status"]}"#,
    )
    .await;
    c.next_where("motion", |m| m["type"] == "motion").await;
    assert!(holds(&clip));
    assert_eq!(command(&sock, r#"{"cmd":"pause"}"#).await["cmd"], "pause");
    c.next_state("paused").await;
    assert!(
        within(Duration::from_secs(10), || !holds(&clip))
            .await
            .is_some()
    );
    assert_eq!(status(&sock).await["source_open"], false);
    // toggle: paused, so it resumes.
    assert_eq!(command(&sock, r#"{"cmd":"toggle"}"#).await["cmd"], "resume");
    c.next_state("starting").await;
    c.next_where("tracking", |m| {
        m["type"] == "motion" && m["state"] == "tracking"
    })
    .await;
    assert!(holds(&clip));
    // toggle again: running, so it pauses.
    assert_eq!(command(&sock, r#"{"cmd":"toggle"}"#).await["cmd"], "pause");
    c.next_state("paused").await;
    assert!(
        within(Duration::from_secs(10), || !holds(&clip))
            .await
            .is_some()
    );
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_fast_replay_is_never_closed() {
    let dir = tempfile::tempdir().unwrap();
    let clip = dir.path().join("clip.y4m");
    std::fs::copy(fixture("rectangle.y4m"), &clip).unwrap();
    let settings = TestSettings::replay(&clip)
        .socket(&dir.path().join("s.sock"))
        .paused()
        .set(&["source.idle_close_s=0.2"])
        .build();
    let d = TestDaemon::start(settings).await;
    tokio::time::sleep(Duration::from_millis(600)).await;
    assert!(holds(&clip), "a fast replay was closed");
    assert_eq!(status(d.socket()).await["source_open"], true);
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_daemon_exits_cleanly_after_idle_exit_with_no_client() {
    let dir = tempfile::tempdir().unwrap();
    let (d, _clip) = daemon(dir.path(), 0.2, &["server.idle_exit_s=1"]).await;
    let sock = d.socket().to_path_buf();
    // A connected client keeps it.
    let c = Client::greeted(&sock).await;
    tokio::time::sleep(Duration::from_millis(1500)).await;
    assert!(!d.finished(), "exited with a client connected");
    drop(c);
    let t0 = Instant::now();
    let summary = d.wait(Duration::from_secs(10)).await;
    let took = t0.elapsed();
    assert!(took >= Duration::from_millis(900), "{took:?}");
    assert!(summary.frames > 0, "{summary:?}");
    assert!(!sock.exists(), "socket left behind");
}
