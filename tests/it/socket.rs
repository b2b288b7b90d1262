//! The daemon over a real Unix socket: in process (`daemon::run`) and as the real binary.

use crate::common::*;
use camscroll::config::{self, Overrides, Settings};
use camscroll::daemon::{self, DaemonError};
use camscroll::server::ServerError;
use serde_json::Value;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::UnixStream;
use tokio::net::unix::{OwnedReadHalf, OwnedWriteHalf};
use tokio_util::sync::CancellationToken;

pub(crate) const WAIT: Duration = Duration::from_secs(20);

pub(crate) fn daemon_settings(socket: &Path, file: &str, sets: &[&str]) -> Settings {
    let o = Overrides {
        replay: Some(fixture(file)),
        socket: Some(socket.to_path_buf()),
        realtime: true,
        looped: true,
        set: sets.iter().map(|s| s.to_string()).collect(),
        ..Overrides::default()
    };
    config::from_str("", "test", &o).unwrap()
}

pub(crate) struct Client {
    lines: tokio::io::Lines<BufReader<OwnedReadHalf>>,
    write: OwnedWriteHalf,
}

impl Client {
    pub(crate) async fn connect(path: &Path) -> Client {
        let deadline = tokio::time::Instant::now() + WAIT;
        let stream = loop {
            match UnixStream::connect(path).await {
                Ok(s) => break s,
                Err(_) if tokio::time::Instant::now() < deadline => {
                    tokio::time::sleep(Duration::from_millis(20)).await
                }
                Err(e) => panic!("cannot connect to {}: {e}", path.display()),
            }
        };
        let (r, w) = stream.into_split();
        Client {
            lines: BufReader::new(r).lines(),
            write: w,
        }
    }

    pub(crate) async fn send(&mut self, line: &[u8]) {
        self.write.write_all(line).await.unwrap();
    }

    /// The next message, or None when the server closed the connection.
    pub(crate) async fn next(&mut self) -> Option<Value> {
        let line = tokio::time::timeout(WAIT, self.lines.next_line())
            .await
            .expect("a message within the timeout")
            .ok()??;
        Some(serde_json::from_str(&line).unwrap_or_else(|e| panic!("{line:?}: {e}")))
    }

    pub(crate) async fn next_of(&mut self, t: &str) -> Value {
        loop {
            let m = self.next().await.expect("connection open");
            if m["type"] == t {
                return m;
            }
        }
    }
}

pub(crate) fn start(
    settings: Settings,
) -> (
    CancellationToken,
    tokio::task::JoinHandle<Result<daemon::RunSummary, DaemonError>>,
) {
    let shutdown = CancellationToken::new();
    let handle = tokio::spawn(daemon::run(settings, shutdown.clone()));
    (shutdown, handle)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_clients_receive_hello_and_the_same_scroll_events() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let (shutdown, daemon) = start(daemon_settings(&sock, "rectangle.y4m", &[]));
    let mut a = Client::connect(&sock).await;
    let mut b = Client::connect(&sock).await;
    for c in [&mut a, &mut b] {
        let hello = c.next().await.unwrap();
        assert_eq!(hello["type"], "hello");
        assert_eq!(hello["protocol"], 1);
        assert_eq!(hello["source"]["kind"], "y4m");
        assert_eq!(hello["source"]["width"], 160);
        c.send(b"{\"cmd\":\"subscribe\",\"streams\":[\"scroll\"]}\n")
            .await;
        let ack = c.next().await.unwrap();
        assert_eq!(ack["type"], "ack");
        assert_eq!(ack["streams"], serde_json::json!(["scroll"]));
    }
    // Collect 40 scroll events on each; both subscribed before these were emitted, so the
    // events from the later subscriber's first one on must be identical.
    let mut got_a = Vec::new();
    let mut got_b = Vec::new();
    for _ in 0..40 {
        got_a.push(a.next().await.unwrap());
        got_b.push(b.next().await.unwrap());
    }
    assert!(
        got_a.iter().chain(&got_b).all(|m| m["type"] == "scroll"),
        "only subscribed streams arrive"
    );
    let first = seq(&got_a[0]).max(seq(&got_b[0]));
    let tail_a: Vec<_> = got_a.iter().filter(|m| seq(m) >= first).collect();
    let tail_b: Vec<_> = got_b.iter().filter(|m| seq(m) >= first).collect();
    let n = tail_a.len().min(tail_b.len());
    assert!(n >= 30, "only {n} common events");
    assert_eq!(tail_a[..n], tail_b[..n]);
    // --loop keeps seq increasing past the file's 65 frames.
    assert!(seq(got_a.last().unwrap()) > seq(&got_a[0]));
    shutdown.cancel();
    let summary = daemon.await.unwrap().unwrap();
    assert!(summary.frames > 0);
    assert!(!sock.exists(), "socket file removed on shutdown");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_lines_get_errors_and_the_connection_stays_open() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let (shutdown, daemon) = start(daemon_settings(&sock, "rest.y4m", &["server.max_line=256"]));
    let mut bad = Client::connect(&sock).await;
    let mut good = Client::connect(&sock).await;
    bad.next_of("hello").await;
    good.next_of("hello").await;
    good.send(b"{\"cmd\":\"subscribe\",\"streams\":[\"motion\"]}\n")
        .await;
    good.next_of("ack").await;
    for (line, code) in [
        (&b"hello daemon\n"[..], "invalid_json"),
        (b"{\"cmd\":\"launch\"}\n", "unknown_command"),
        (
            b"{\"cmd\":\"subscribe\",\"streams\":[\"video\"]}\n",
            "invalid_request",
        ),
        (b"[1,2,3]\n", "invalid_request"),
        (b"\xff\xfe\xfd\n", "invalid_json"),
        (
            b"{\"cmd\":\"subscribe\",\"streams\":\"scroll\"}\n",
            "invalid_request",
        ),
    ] {
        bad.send(line).await;
        let reply = bad.next().await.expect("still connected");
        assert_eq!(reply["type"], "error", "{reply}");
        assert_eq!(
            reply["code"],
            code,
            "{}: {reply}",
            String::from_utf8_lossy(line)
        );
        assert!(!reply["message"].as_str().unwrap().is_empty());
    }
    // Unsubscribed, the bad client got nothing but replies; it can still ask for status.
    bad.send(b"{\"cmd\":\"status\"}\n").await;
    let status = bad.next().await.unwrap();
    assert_eq!(status["type"], "status", "{status}");
    assert!(
        status["frames"].as_u64().is_some() && status["clients"].as_u64() == Some(2),
        "{status}"
    );
    assert_eq!(
        status["source"]["path"],
        fixture("rest.y4m").to_str().unwrap()
    );
    assert_eq!(status["settings"]["aggregate"], "consensus");
    // An over-long line closes that connection only.
    let mut long = vec![b'x'; 1000];
    long.push(b'\n');
    bad.send(&long).await;
    let reply = bad.next().await.expect("an error before the close");
    assert_eq!(reply["code"], "line_too_long");
    assert!(bad.next().await.is_none(), "the connection is closed");
    // The other client never noticed.
    for _ in 0..5 {
        let m = good.next().await.unwrap();
        assert_eq!(m["type"], "motion");
    }
    shutdown.cancel();
    daemon.await.unwrap().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn status_subscribers_are_told_when_the_daemon_stops() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let (shutdown, daemon) = start(daemon_settings(&sock, "rest.y4m", &[]));
    let mut c = Client::connect(&sock).await;
    c.next_of("hello").await;
    c.send(b"{\"cmd\":\"subscribe\"}\n").await;
    let ack = c.next_of("ack").await;
    assert_eq!(
        ack["streams"],
        serde_json::json!(["scroll", "motion", "status"])
    );
    c.next_of("motion").await;
    shutdown.cancel();
    let bye = c.next_of("status").await;
    let bye = if bye["state"] == "stopping" {
        bye
    } else {
        c.next_of("status").await
    };
    assert_eq!(bye["state"], "stopping", "{bye}");
    assert!(c.next().await.is_none());
    daemon.await.unwrap().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_live_socket_is_never_stolen_and_a_stale_one_is_replaced() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let (shutdown, daemon) = start(daemon_settings(&sock, "rest.y4m", &[]));
    let mut c = Client::connect(&sock).await;
    c.next_of("hello").await;
    let mode = std::fs::metadata(&sock).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o660);
    // A second daemon on the same path fails and leaves the first serving.
    let second = daemon::run(
        daemon_settings(&sock, "rest.y4m", &[]),
        CancellationToken::new(),
    )
    .await;
    match second {
        Err(e @ DaemonError::Server(ServerError::InUse { .. })) => {
            assert_eq!(e.exit_code(), 1);
            assert!(e.to_string().contains(sock.to_str().unwrap()));
        }
        other => panic!("expected InUse, got {other:?}"),
    }
    c.send(b"{\"cmd\":\"status\"}\n").await;
    assert_eq!(c.next_of("status").await["type"], "status");
    shutdown.cancel();
    daemon.await.unwrap().unwrap();

    // A stale socket file (nobody listening) is replaced.
    let stale = std::os::unix::net::UnixListener::bind(&sock).unwrap();
    drop(stale);
    assert!(sock.exists());
    let (shutdown, daemon) = start(daemon_settings(&sock, "rest.y4m", &[]));
    let mut c = Client::connect(&sock).await;
    assert_eq!(c.next().await.unwrap()["type"], "hello");
    shutdown.cancel();
    daemon.await.unwrap().unwrap();

    // Something that is not a socket is never removed.
    std::fs::write(&sock, b"precious").unwrap();
    let err = daemon::run(
        daemon_settings(&sock, "rest.y4m", &[]),
        CancellationToken::new(),
    )
    .await
    .unwrap_err();
    assert!(err.to_string().contains("not a socket"), "{err}");
    assert_eq!(std::fs::read(&sock).unwrap(), b"precious");
}

pub(crate) fn wait_for(path: &Path) {
    let deadline = std::time::Instant::now() + WAIT;
    while std::os::unix::net::UnixStream::connect(path).is_err() {
        assert!(
            std::time::Instant::now() < deadline,
            "{} never served",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Kills the child on drop unless it was taken out.
pub(crate) struct Killer(pub(crate) Option<std::process::Child>);
impl Killer {
    pub(crate) fn child(&mut self) -> &mut std::process::Child {
        self.0.as_mut().expect("not taken")
    }
    pub(crate) fn take(&mut self) -> std::process::Child {
        self.0.take().expect("not taken")
    }
}
impl Drop for Killer {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

#[test]
fn sigterm_works_even_when_stderr_is_closed() {
    // A log reader that went away (a pipe whose reader quit) must not break shutdown.
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let mut daemon = Killer(Some(
        bin()
            .args([
                "run",
                "--replay",
                fixture("rest.y4m").to_str().unwrap(),
                "--realtime",
                "--loop",
            ])
            .args(["--socket", sock.to_str().unwrap()])
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap(),
    ));
    drop(daemon.child().stderr.take());
    wait_for(&sock);
    // A client makes the daemon log (to the closed pipe) before the signal.
    let c = std::os::unix::net::UnixStream::connect(&sock).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    unsafe { libc::kill(daemon.child().id() as i32, libc::SIGTERM) };
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    let status = loop {
        if let Some(s) = daemon.child().try_wait().unwrap() {
            break s;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "the daemon ignored SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    drop(c);
    assert!(status.success(), "{status:?}");
    assert!(!sock.exists());
}

#[test]
fn the_binary_serves_watch_and_removes_its_socket_on_sigterm() {
    let dir = tempfile::tempdir().unwrap();
    let sock: PathBuf = dir.path().join("cs.sock");
    let sock_s = sock.to_str().unwrap();
    let daemon = bin()
        .args([
            "run",
            "--replay",
            fixture("rectangle.y4m").to_str().unwrap(),
            "--realtime",
            "--loop",
            "--socket",
            sock_s,
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut daemon = Killer(Some(daemon));
    wait_for(&sock);
    // Two watchers printing JSON lines (each prints hello, the ack, then events) and one
    // printing words.
    let watch = |json: bool| {
        let mut args = vec!["watch", "--socket", sock_s, "--streams", "scroll"];
        if json {
            args.push("--json");
        }
        Killer(Some(
            bin()
                .args(args)
                .stdout(std::process::Stdio::piped())
                .spawn()
                .unwrap(),
        ))
    };
    let watchers: Vec<_> = (0..2).map(|_| watch(true)).collect();
    let words = watch(false);
    std::thread::sleep(Duration::from_millis(1500));
    unsafe { libc::kill(daemon.child().id() as i32, libc::SIGTERM) };
    let status = daemon.child().wait().unwrap();
    assert!(status.success(), "daemon exit {status:?}");
    assert!(!sock.exists(), "socket file removed on SIGTERM");
    for mut w in watchers {
        let out = w.take().wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "watch exits 0 when the daemon goes away"
        );
        let msgs = parse_lines(&out.stdout);
        assert_eq!(msgs[0]["type"], "hello");
        assert_eq!(msgs[1]["type"], "ack");
        let scrolls = of_type(&msgs, "scroll");
        assert!(
            scrolls.len() >= 10,
            "{} scroll events in 1.5 s",
            scrolls.len()
        );
    }
    // In words: the source in the hello line, then scroll lines with a running total that
    // adds up their deltas.
    let out = { words }.take().wait_with_output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(
        lines[0].starts_with("hello    camscroll") && lines[0].contains("rectangle.y4m"),
        "{text}"
    );
    let scroll_lines: Vec<Vec<f64>> = lines
        .iter()
        .filter(|l| l.contains(" scroll  dx "))
        .map(|l| {
            l.split_whitespace()
                .filter_map(|w| w.parse::<f64>().ok())
                .collect()
        })
        .collect();
    assert!(scroll_lines.len() >= 10, "{text}");
    // seq, dx, dy, total x, total y (the time ends in "s" and does not parse).
    let (mut x, mut y) = (0.0, 0.0);
    for v in &scroll_lines {
        assert_eq!(v.len(), 5, "{v:?} in {text}");
        x += v[1];
        y += v[2];
        assert!(
            (x - v[3]).abs() < 0.01 * scroll_lines.len() as f64 + 0.1,
            "{v:?}"
        );
        assert!(
            (y - v[4]).abs() < 0.01 * scroll_lines.len() as f64 + 0.1,
            "{v:?}"
        );
    }
    let mut stderr = String::new();
    use std::io::Read;
    daemon
        .child()
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    assert!(stderr.contains("listening"), "{stderr}");
}
