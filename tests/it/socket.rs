//! The daemon over a real Unix socket: in process and as the real binary.

use crate::support::*;
use camscroll::daemon::{self, DaemonError};
use camscroll::server::ServerError;
use std::io::{BufRead, BufReader};
use std::os::unix::fs::PermissionsExt;
use std::path::PathBuf;
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;
use tokio_util::sync::CancellationToken;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_clients_receive_hello_and_the_same_scroll_events() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let daemon = TestDaemon::live(&sock, "rectangle.y4m", &[]).await;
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
    // From the later subscriber's first event on, both get the same events: 40 of them.
    let mut got = [vec![a.next().await.unwrap()], vec![b.next().await.unwrap()]];
    let first = seq(&got[0][0]).max(seq(&got[1][0]));
    for (c, got) in [&mut a, &mut b].into_iter().zip(&mut got) {
        assert_eq!(got[0]["type"], "scroll", "only subscribed streams arrive");
        got.retain(|m| seq(m) >= first);
        while got.len() < 40 {
            let m = c.next().await.unwrap();
            assert_eq!(m["type"], "scroll", "only subscribed streams arrive: {m}");
            if seq(&m) >= first {
                got.push(m);
            }
        }
    }
    let [got_a, got_b] = got;
    assert_eq!(got_a, got_b);
    // --loop keeps seq increasing past the file's 65 frames.
    assert!(seq(got_a.last().unwrap()) > seq(&got_a[0]));
    let summary = daemon.stop().await;
    assert!(summary.frames > 0);
    assert!(!sock.exists(), "socket file removed on shutdown");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_lines_get_errors_and_the_connection_stays_open() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let daemon = TestDaemon::live(&sock, "rest.y4m", &["server.max_line=256"]).await;
    let mut bad = Client::greeted(&sock).await;
    let mut good = subscribed(&sock, r#"{"cmd":"subscribe","streams":["motion"]}"#).await;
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
    assert_eq!(status["settings"]["aggregate"], "similarity");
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
    daemon.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn status_subscribers_are_told_when_the_daemon_stops() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let daemon = TestDaemon::live(&sock, "rest.y4m", &[]).await;
    let mut c = Client::greeted(&sock).await;
    c.send(b"{\"cmd\":\"subscribe\"}\n").await;
    let ack = c.next_of("ack").await;
    assert_eq!(
        ack["streams"],
        serde_json::json!(["scroll", "motion", "status"])
    );
    c.next_of("motion").await;
    let stopping = tokio::spawn(daemon.stop());
    // Whatever statuses come first (a loop of the file starts a new track), `stopping` is the
    // last line.
    c.next_state("stopping").await;
    assert!(c.next().await.is_none());
    stopping.await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_live_socket_is_never_stolen_and_a_stale_one_is_replaced() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let daemon = TestDaemon::live(&sock, "rest.y4m", &[]).await;
    let mut c = Client::greeted(&sock).await;
    let mode = std::fs::metadata(&sock).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o660);
    // A second daemon on the same path fails and leaves the first serving.
    let second = daemon::run(
        TestSettings::live_on(&sock, "rest.y4m", &[]),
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
    daemon.stop().await;

    // A stale socket file (nobody listening) is replaced.
    let stale = std::os::unix::net::UnixListener::bind(&sock).unwrap();
    drop(stale);
    assert!(sock.exists());
    let daemon = TestDaemon::live(&sock, "rest.y4m", &[]).await;
    let mut c = Client::connect(&sock).await;
    assert_eq!(c.next().await.unwrap()["type"], "hello");
    daemon.stop().await;

    // Something that is not a socket is never removed.
    std::fs::write(&sock, b"precious").unwrap();
    let err = daemon::run(
        TestSettings::live_on(&sock, "rest.y4m", &[]),
        CancellationToken::new(),
    )
    .await
    .unwrap_err();
    assert!(err.to_string().contains("not a socket"), "{err}");
    assert_eq!(std::fs::read(&sock).unwrap(), b"precious");
}

/// A child's stdout read line by line on a thread, every line kept.
struct Lines {
    seen: Arc<(Mutex<Vec<String>>, Condvar)>,
    thread: std::thread::JoinHandle<()>,
}

impl Lines {
    fn of(p: &mut Process) -> Lines {
        let out = p.child().stdout.take().expect("stdout piped");
        let seen = Arc::new((Mutex::new(Vec::new()), Condvar::new()));
        let thread = {
            let seen = seen.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(out).lines() {
                    let Ok(line) = line else { break };
                    seen.0.lock().unwrap().push(line);
                    seen.1.notify_all();
                }
            })
        };
        Lines { seen, thread }
    }

    /// Waits (bounded by WAIT) until `n` lines hold `needle`.
    fn wait_for(&self, n: usize, needle: &str) {
        let (lines, cv) = &*self.seen;
        let (lines, timeout) = cv
            .wait_timeout_while(lines.lock().unwrap(), WAIT, |l| {
                l.iter().filter(|l| l.contains(needle)).count() < n
            })
            .unwrap();
        assert!(
            !timeout.timed_out(),
            "{needle:?} not {n} times in {lines:?}"
        );
    }

    /// Every line, once the stream ended.
    fn finish(self) -> Vec<String> {
        self.thread.join().unwrap();
        std::mem::take(&mut *self.seen.0.lock().unwrap())
    }
}

#[test]
fn sigterm_works_even_when_stderr_is_closed() {
    // A log reader that went away (a pipe whose reader quit) must not break shutdown.
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let rest = fixture("rest.y4m");
    let mut daemon = Process::daemon(
        &["--replay", rest.to_str().unwrap(), "--realtime", "--loop"],
        &sock,
        &[],
    );
    drop(daemon.child().stderr.take());
    wait_for(&sock);
    // A client makes the daemon log (to the closed pipe) before the signal: it logs the
    // connection before it sends the hello.
    let mut c = BlockingClient::connect(&sock);
    c.next_of("hello");
    daemon.signal(libc::SIGTERM);
    let status = daemon.wait_exit(Duration::from_secs(10));
    drop(c);
    assert!(status.success(), "{status:?}");
    assert!(!sock.exists());
}

#[test]
fn the_binary_serves_watch_and_removes_its_socket_on_sigterm() {
    let dir = tempfile::tempdir().unwrap();
    let sock: PathBuf = dir.path().join("cs.sock");
    let sock_s = sock.to_str().unwrap();
    let rect = fixture("rectangle.y4m");
    let mut daemon = Process::daemon(
        &["--replay", rect.to_str().unwrap(), "--realtime", "--loop"],
        &sock,
        &[],
    );
    wait_for(&sock);
    // Two watchers printing JSON lines (each prints hello, the ack, then events) and one
    // printing words.
    let watch = |json: bool| {
        let mut args = vec!["watch", "--socket", sock_s, "--streams", "scroll"];
        if json {
            args.push("--json");
        }
        let mut p = Process::spawn(camscroll().args(args).stdout(std::process::Stdio::piped()));
        let lines = Lines::of(&mut p);
        (p, lines)
    };
    let watchers: Vec<_> = (0..2).map(|_| watch(true)).collect();
    let words = watch(false);
    // Each has printed ten scroll events: stop the daemon.
    for (_, lines) in &watchers {
        lines.wait_for(10, r#""type":"scroll""#);
    }
    words.1.wait_for(10, " scroll  dx ");
    daemon.signal(libc::SIGTERM);
    let status = daemon.wait_exit(WAIT);
    assert!(status.success(), "daemon exit {status:?}");
    assert!(!sock.exists(), "socket file removed on SIGTERM");
    for (mut w, lines) in watchers {
        let status = w.wait_exit(WAIT);
        assert!(status.success(), "watch exits 0 when the daemon goes away");
        let text = lines.finish().join("\n");
        let msgs = parse_lines(text.as_bytes());
        assert_eq!(msgs[0]["type"], "hello");
        assert_eq!(msgs[1]["type"], "ack");
        let scrolls = of_type(&msgs, "scroll");
        assert!(scrolls.len() >= 10, "{} scroll events", scrolls.len());
    }
    // In words: the source in the hello line, then scroll lines with a running total that
    // adds up their deltas.
    let (mut w, lines) = words;
    assert!(w.wait_exit(WAIT).success());
    let lines = lines.finish();
    let text = lines.join("\n");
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
    let stderr = daemon.stderr();
    assert!(stderr.contains("listening"), "{stderr}");
}

/// Issue 28, finding 11b: a new subscription's `ack` comes before any line of it, however
/// busy the stream: 16 clients subscribe 40 times each (a subscription replaces the one
/// before) to a replay at full speed (thousands of motion lines a second); 4 of 4,373 new
/// subscribers got a `motion` line before their `ack`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_subscription_is_acknowledged_before_its_first_line() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let settings = TestSettings::fixture("rest.y4m")
        .socket(&sock)
        .with(|o| o.looped = true)
        .build();
    let daemon = TestDaemon::start(settings).await;
    let clients = (0..16).map(|_| {
        let sock = sock.clone();
        tokio::spawn(async move {
            let mut c = Client::greeted(&sock).await;
            let mut early = 0;
            for i in 0..40 {
                let streams = if i % 2 == 0 { "motion" } else { "status" };
                c.request(&format!(r#"{{"cmd":"subscribe","streams":["{streams}"]}}"#))
                    .await;
                // Everything before the ack belongs to the subscription before; the line after
                // it is the first of the new one. A motion line of the new one before its ack
                // would show as a motion line here while the previous one was status.
                loop {
                    let m = c.next().await.unwrap();
                    if m["type"] == "ack" {
                        break;
                    }
                    if m["type"] == "motion" && streams == "motion" && i > 0 {
                        early += 1;
                    }
                }
                if streams == "status" {
                    // Drain what the motion subscription had queued before its change.
                    tokio::time::sleep(Duration::from_millis(2)).await;
                }
            }
            early
        })
    });
    let mut early = 0;
    for c in clients.collect::<Vec<_>>() {
        early += c.await.unwrap();
    }
    assert_eq!(early, 0, "motion lines before their subscription's ack");
    daemon.stop().await;
}
