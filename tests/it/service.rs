//! The daemon as a service: many and slow clients, the protocol's control commands, limits,
//! bad requests. Real daemon (in process), real sockets.

use crate::support::*;
use serde_json::{Value, json};
use std::path::Path;
use std::time::{Duration, Instant};
use tokio::io::AsyncWriteExt;
use tokio::net::UnixStream;
use tokio_util::sync::CancellationToken;

const SUBSCRIBE_ALL: &str = r#"{"cmd":"subscribe"}"#;

/// A daemon replaying `clip` as fast as it can (every frame processed), paused until a client
/// resumes it.
async fn paused_daemon(sock: &Path, clip: &Path, sets: &[&str]) -> TestDaemon {
    TestDaemon::start(
        TestSettings::replay(clip)
            .socket(sock)
            .paused()
            .set(sets)
            .build(),
    )
    .await
}

/// Asserts that `r` adds up to `reference`: the exact sum, every delta once, every frame's
/// motion line received or counted as dropped.
fn assert_exact(r: &Received, reference: &Reference, who: &str) {
    assert!(
        reference.same_sum(r.dx, r.dy, 1e-9),
        "{who}: ({}, {}) against {reference:?}",
        r.dx,
        r.dy
    );
    assert_eq!(
        r.deltas, reference.deltas,
        "{who}: every delta counted once"
    );
    assert_eq!(
        r.motion() + r.motion_dropped,
        reference.frames,
        "{who}: {r:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_hundred_clients_each_get_the_exact_scroll_sum_and_every_frame() {
    let clip = long_clip();
    let reference = Reference::of(clip).await;
    assert!(
        reference.frames >= 2500 && reference.deltas > 1000,
        "{reference:?}"
    );
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let daemon = paused_daemon(&sock, clip, &["server.max_clients=300"]).await;
    let mut readers = Vec::new();
    for _ in 0..200 {
        let c = subscribed(&sock, SUBSCRIBE_ALL).await;
        readers.push(tokio::spawn(c.read_until_ended()));
    }
    resume(&sock).await;
    let mut lagging = 0;
    for (i, r) in readers.into_iter().enumerate() {
        let r = r.await.unwrap();
        assert_exact(&r, &reference, &format!("client {i}"));
        lagging += usize::from(r.lagged > 0);
    }
    eprintln!("200 clients: {lagging} of them lagged at some point");
    daemon.stop().await;
}

/// The long clip, paused, with `queue` lines per client: a client subscribed to everything
/// (that the caller may never read), and one subscribed with `request`; then resumed.
async fn stuck_beside(sock: &Path, queue: usize, request: &str) -> (TestDaemon, Client, Client) {
    let queue = format!("server.client_queue={queue}");
    let daemon = paused_daemon(sock, long_clip(), &[&queue]).await;
    let stuck = subscribed(sock, SUBSCRIBE_ALL).await;
    let other = subscribed(sock, request).await;
    resume(sock).await;
    (daemon, stuck, other)
}

/// A client that never reads: the worker and the other clients never wait for it (the replay
/// ends and the reading client gets every line while it has not read one), its queue
/// overflows into an exact merged sum, and the memory it holds stays bounded by its queue.
/// (How fast the replay runs with and without it: `cargo bench --bench perf`.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_never_reads_holds_back_no_one_and_then_gets_the_exact_sum() {
    let clip = long_clip();
    let reference = Reference::of(clip).await;
    let dir = tempfile::tempdir().unwrap();

    // Nothing waits for it. (A queue that a reader that keeps up never fills, that the stuck
    // client with its socket's buffer overflows within the clip's 5000 lines.)
    let (daemon, stuck, reader) =
        stuck_beside(&dir.path().join("cs.sock"), 1024, SUBSCRIBE_ALL).await;
    // A hang bound only: had anything waited for the stuck client, the replay would not end.
    let r = tokio::time::timeout(Duration::from_secs(30), reader.read_until_ended())
        .await
        .expect("the replay ends while a client reads nothing");
    assert_eq!(r.lagged, 0, "the reader lagged: {r:?}");
    assert_eq!(
        r.motion_seqs,
        (0..reference.frames).collect::<Vec<_>>(),
        "every frame's motion, in order"
    );
    assert_exact(&r, &reference, "the reader");
    let s = stuck.read_until_ended().await;
    assert!(
        s.lagged > 0 && s.motion_dropped > 0,
        "never overflowed: {s:?}"
    );
    assert_exact(&s, &reference, "the stuck client");
    eprintln!("reader: {r:?}; stuck client: {s:?}");
    daemon.stop().await;

    // Memory and exactness: a stuck client, then it reads.
    let status_only = r#"{"cmd":"subscribe","streams":["status"]}"#;
    let (daemon, slow, watcher) = stuck_beside(&dir.path().join("cs2.sock"), 64, status_only).await;
    let mut most = 0;
    let watching = tokio::spawn(watcher.read_until_ended());
    while !watching.is_finished() {
        most = most.max(daemon.hub().queued());
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
    // The queue (64) plus the reserves for status lines and replies (64 each), for both
    // clients at most; never the whole clip's 5000 lines.
    assert!(most <= 2 * (64 + 64 + 64), "{most} lines queued");
    let r = slow.read_until_ended().await;
    assert!(r.lagged > 0, "the client never lagged: {r:?}");
    assert_exact(&r, &reference, "the stuck client");
    eprintln!("stuck client: {r:?}, at most {most} lines queued");
    daemon.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn accumulate_mode_sums_until_poll() {
    let clip = long_clip();
    let reference = Reference::of(clip).await;
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let daemon = paused_daemon(&sock, clip, &[]).await;
    let mut acc = subscribed(
        &sock,
        r#"{"cmd":"subscribe","streams":["scroll","status"],"mode":"accumulate"}"#,
    )
    .await;
    // Nothing yet: an empty sum.
    acc.send(b"{\"cmd\":\"poll\"}\n").await;
    let empty = acc.next_of("scroll").await;
    assert_eq!((f(&empty, "dx"), f(&empty, "dy")), (0.0, 0.0));
    assert_eq!(empty["merged"], 0);
    resume(&sock).await;
    // Poll while it plays, then once more after the end: the sums add up exactly.
    let (mut x, mut y, mut n) = (0.0, 0.0, 0);
    let mut ended = false;
    while !ended {
        tokio::time::sleep(Duration::from_millis(30)).await;
        acc.send(b"{\"cmd\":\"poll\"}\n").await;
        loop {
            let m = acc.next().await.unwrap();
            match m["type"].as_str() {
                Some("status") if m["state"] == "ended" => ended = true,
                Some("scroll") => {
                    assert!(m["merged"].is_u64(), "{m}");
                    x += f(&m, "dx");
                    y += f(&m, "dy");
                    n += m["merged"].as_u64().unwrap();
                    break;
                }
                _ => {}
            }
        }
    }
    acc.send(b"{\"cmd\":\"poll\"}\n").await;
    let last = acc.next_of("scroll").await;
    x += f(&last, "dx");
    y += f(&last, "dy");
    n += last["merged"].as_u64().unwrap();
    assert!(
        reference.same_sum(x, y, 1e-9),
        "({x}, {y}) against {reference:?}"
    );
    assert_eq!(n, reference.deltas);
    // poll without accumulate mode is an error, not silence.
    let mut s = subscribed(&sock, r#"{"cmd":"subscribe","streams":["scroll"]}"#).await;
    s.send(b"{\"cmd\":\"poll\"}\n").await;
    assert_eq!(s.next_of("error").await["code"], "invalid_request");
    daemon.stop().await;
}

/// `n` scroll lines with their frame's motion line, from the frame after the next motion (the
/// first frame certain to be tracked with settings just changed).
async fn scrolls_after_change(c: &mut Client, n: usize) -> Vec<(Value, Value)> {
    let after = c.next_of("motion").await["seq"].as_u64().unwrap();
    let (mut motion, mut out) = (None, Vec::new());
    while out.len() < n {
        let m = c.next().await.unwrap();
        match m["type"].as_str() {
            Some("motion") => motion = Some(m),
            Some("scroll") if m["seq"].as_u64().unwrap() <= after => {}
            Some("scroll") => {
                let v: Value = motion.take().expect("motion before its scroll");
                assert_eq!(v["seq"], m["seq"]);
                out.push((m, v));
            }
            _ => {}
        }
    }
    out
}

/// Sends `set` with `settings` (a JSON object); the `settings` broadcast that follows.
async fn set(c: &mut Client, settings: &str) -> Value {
    c.request(&format!(r#"{{"cmd":"set","settings":{settings}}}"#))
        .await;
    c.next_of("settings").await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pause_resume_recenter_and_live_settings() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let daemon = TestDaemon::live(&sock, "rectangle.y4m", &[]).await;
    let mut c = subscribed(&sock, SUBSCRIBE_ALL).await;
    // Without smoothing, a scroll is exactly scale times its frame's motion.
    let broadcast = set(&mut c, r#"{"scroll.smoothing.enabled":false}"#).await;
    assert_eq!(
        broadcast["settings"]["scroll"]["smoothing"]["enabled"],
        false
    );
    c.next_of("scroll").await;

    // Pause: a `paused` status, then no motion and no scroll.
    c.send(b"{\"cmd\":\"pause\"}\n").await;
    c.next_state("paused").await;
    let quiet = tokio::time::timeout(Duration::from_millis(400), async {
        loop {
            let m = c.next().await.unwrap();
            if m["type"] == "scroll" || m["type"] == "motion" {
                return m;
            }
        }
    })
    .await;
    assert!(quiet.is_err(), "paused, yet: {quiet:?}");
    let status = command(&sock, r#"{"cmd":"status"}"#).await;
    assert_eq!(status["state"], "paused", "{status}");

    // Resume: a new track (zero captured): `starting` with zero motion, then tracking.
    c.send(b"{\"cmd\":\"resume\"}\n").await;
    let starting = c.next_of("status").await;
    assert_eq!(starting["state"], "starting", "{starting}");
    assert!(starting["reason"].as_str().unwrap().contains("resumed"));
    let first = c.next_of("motion").await;
    assert_eq!((f(&first, "vx"), f(&first, "vy")), (0.0, 0.0), "{first}");

    // Recenter: a new track too.
    c.send(b"{\"cmd\":\"recenter\"}\n").await;
    let m = c.next_state("starting").await;
    assert!(m["reason"].as_str().unwrap().contains("recentered"), "{m}");

    // set: validated, applied, broadcast; scale 3 triples the scroll.
    let broadcast = set(&mut c, r#"{"scroll.scale_x":3,"scroll.scale_y":3}"#).await;
    assert_eq!(broadcast["settings"]["scroll"]["scale_x"], 3.0);
    assert_eq!(
        broadcast["changed"],
        json!(["scroll.scale_x", "scroll.scale_y"])
    );
    // The frame being tracked while the change arrived still has the old scale.
    for (m, v) in scrolls_after_change(&mut c, 5).await {
        for (d, vv) in [("dx", "vx"), ("dy", "vy")] {
            if f(&m, d) != 0.0 {
                assert!((f(&m, d) - 3.0 * f(&v, vv)).abs() < 1e-9, "{m} {v}");
            }
        }
    }
    // A stage of the gesture pipeline switched on live: smoothed, the scroll is no longer
    // exactly scale times the frame's motion.
    let broadcast = set(&mut c, r#"{"scroll.smoothing.enabled":true}"#).await;
    assert_eq!(
        broadcast["settings"]["scroll"]["smoothing"]["enabled"],
        true
    );
    // `changed` names the full key, not its section.
    assert_eq!(broadcast["changed"], json!(["scroll.smoothing.enabled"]));
    let differ = scrolls_after_change(&mut c, 10)
        .await
        .iter()
        .filter(|(m, v)| {
            // (An axis the axis lock zeroed says nothing about smoothing.)
            [("dx", "vx"), ("dy", "vy")]
                .iter()
                .any(|(d, vv)| f(m, d) != 0.0 && (f(m, d) - 3.0 * f(v, vv)).abs() > 1e-6)
        })
        .count();
    assert!(differ >= 5, "{differ} of 10 scrolls smoothed");
    let got = command(&sock, r#"{"cmd":"get"}"#).await;
    assert_eq!(got["type"], "settings");
    assert_eq!(got["settings"]["scroll"]["scale_y"], 3.0);
    assert!(got.get("changed").is_none());
    let status = command(&sock, r#"{"cmd":"status"}"#).await;
    assert_eq!(status["settings"]["scale_x"], 3.0, "{status}");
    for field in [
        "fps",
        "frames",
        "dropped",
        "clients",
        "uptime",
        "lost_frames",
    ] {
        assert!(status[field].is_number(), "{field} in {status}");
    }
    // The rolling readout in use (a plain clip: estimated, none measured, nothing corrected).
    let readout = &status["readout"];
    assert_eq!(
        (readout["mode"].as_str(), readout["in_use"].as_bool()),
        (Some("auto"), Some(false)),
        "{status}"
    );
    assert_eq!(readout["fraction"], 0.0, "{status}");
    assert_eq!(got["settings"]["tracker"]["readout_ms"], "auto");

    // A bad set changes nothing and names the key.
    for (req, key) in [
        (
            r#"{"cmd":"set","settings":{"scroll.scale_x":"fast"}}"#,
            "scroll.scale_x",
        ),
        (
            r#"{"cmd":"set","settings":{"scroll.threshold_x":-1}}"#,
            "scroll.threshold_x",
        ),
        (
            r#"{"cmd":"set","settings":{"tracker.featurs":60}}"#,
            "featurs",
        ),
        (
            r#"{"cmd":"set","settings":{"source.width":320}}"#,
            "source.width",
        ),
        (
            r#"{"cmd":"set","settings":{"scroll.scale_x":1,"scroll.scale_y":null}}"#,
            "scroll.scale_y",
        ),
    ] {
        let e = command(&sock, req).await;
        assert_eq!(e["code"], "invalid_setting", "{req}: {e}");
        assert!(e["message"].as_str().unwrap().contains(key), "{req}: {e}");
    }
    let got = command(&sock, r#"{"cmd":"get"}"#).await;
    assert_eq!(got["settings"]["scroll"]["scale_x"], 3.0, "all or nothing");
    daemon.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn limits_on_clients_and_request_rate() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let daemon = TestDaemon::live(
        &sock,
        "rest.y4m",
        &["server.max_clients=3", "server.max_requests_per_second=5"],
    )
    .await;
    let mut held = Vec::new();
    for _ in 0..3 {
        held.push(Client::greeted(&sock).await);
    }
    let mut over = Client::connect(&sock).await;
    let refused = over.next().await.unwrap();
    assert_eq!(refused["code"], "too_many_clients", "{refused}");
    assert!(over.next().await.is_none(), "closed after the error");

    // A burst of 20 requests: 5 answered, the rest refused, the connection stays.
    let c = &mut held[0];
    let burst = "{\"cmd\":\"status\"}\n".repeat(20);
    c.send(burst.as_bytes()).await;
    let (mut answered, mut limited) = (0, 0);
    for _ in 0..20 {
        let m = c.next().await.unwrap();
        match (m["type"].as_str(), m["code"].as_str()) {
            (Some("status"), _) => answered += 1,
            (Some("error"), Some("rate_limited")) => limited += 1,
            _ => panic!("{m}"),
        }
    }
    assert!(
        answered >= 5 && limited >= 10,
        "{answered} answered, {limited} limited"
    );
    // A client leaving frees its place (once the daemon has seen it go).
    drop(held.pop());
    let deadline = Instant::now() + WAIT;
    loop {
        let mut again = Client::connect(&sock).await;
        let m = again.next().await.unwrap();
        if m["type"] == "hello" {
            break;
        }
        assert_eq!(m["code"], "too_many_clients", "{m}");
        assert!(Instant::now() < deadline, "the place was never freed");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    daemon.stop().await;
}

/// A request that must be answered with an error `code`, or make the daemon close the
/// connection (`None`).
struct Bad {
    what: &'static str,
    bytes: Vec<u8>,
    code: Option<&'static str>,
}

fn bad(what: &'static str, bytes: impl Into<Vec<u8>>, code: Option<&'static str>) -> Bad {
    Bad {
        what,
        bytes: bytes.into(),
        code,
    }
}

fn corpus() -> Vec<Bad> {
    let nested = format!("{}{}\n", "[".repeat(2000), "]".repeat(2000));
    vec![
        bad("invalid JSON", "{not json\n", Some("invalid_json")),
        bad(
            "truncated JSON",
            "{\"cmd\":\"subscribe\"\n",
            Some("invalid_json"),
        ),
        bad(
            "binary junk",
            b"\x00\x01\x02\xff\xfe\x7f\n".to_vec(),
            Some("invalid_json"),
        ),
        bad(
            "not UTF-8",
            b"{\"cmd\":\"st\xc3\x28tus\"}\n".to_vec(),
            Some("invalid_json"),
        ),
        bad("a JSON array", "[1,2,3]\n", Some("invalid_request")),
        bad("a JSON number", "42\n", Some("invalid_request")),
        bad("a JSON string", "\"status\"\n", Some("invalid_request")),
        bad("null", "null\n", Some("invalid_request")),
        bad(
            "no cmd",
            "{\"streams\":[\"scroll\"]}\n",
            Some("invalid_request"),
        ),
        bad("cmd not a string", "{\"cmd\":7}\n", Some("invalid_request")),
        bad(
            "unknown cmd",
            "{\"cmd\":\"launch\"}\n",
            Some("unknown_command"),
        ),
        bad(
            "cmd with a NUL",
            "{\"cmd\":\"sta\\u0000tus\"}\n",
            Some("unknown_command"),
        ),
        bad(
            "unknown field",
            "{\"cmd\":\"status\",\"verbose\":true}\n",
            Some("invalid_request"),
        ),
        bad(
            "streams not a list",
            "{\"cmd\":\"subscribe\",\"streams\":\"scroll\"}\n",
            Some("invalid_request"),
        ),
        bad(
            "unknown stream",
            "{\"cmd\":\"subscribe\",\"streams\":[\"video\"]}\n",
            Some("invalid_request"),
        ),
        bad(
            "unknown mode",
            "{\"cmd\":\"subscribe\",\"mode\":\"later\"}\n",
            Some("invalid_request"),
        ),
        bad(
            "set without settings",
            "{\"cmd\":\"set\"}\n",
            Some("invalid_request"),
        ),
        bad(
            "set with no key",
            "{\"cmd\":\"set\",\"settings\":{}}\n",
            Some("invalid_request"),
        ),
        bad(
            "set of an unknown key",
            "{\"cmd\":\"set\",\"settings\":{\"scroll.speed\":2}}\n",
            Some("invalid_setting"),
        ),
        bad(
            "set of a wrong type",
            "{\"cmd\":\"set\",\"settings\":{\"scroll.invert_x\":\"yes\"}}\n",
            Some("invalid_setting"),
        ),
        bad(
            "set out of range",
            "{\"cmd\":\"set\",\"settings\":{\"tracker.features\":1}}\n",
            Some("invalid_setting"),
        ),
        bad(
            "set of a restart-only key",
            "{\"cmd\":\"set\",\"settings\":{\"server.socket\":\"/tmp/x\"}}\n",
            Some("invalid_setting"),
        ),
        bad(
            "a number out of range",
            "{\"cmd\":\"set\",\"settings\":{\"scroll.scale_x\":1e999}}\n",
            Some("invalid_json"),
        ),
        bad("deep nesting", nested, Some("invalid_json")),
        bad(
            "poll without accumulate",
            "{\"cmd\":\"poll\"}\n",
            Some("invalid_request"),
        ),
        bad(
            "a huge line",
            format!("{{\"cmd\":\"{}\"}}\n", "x".repeat(10_000)),
            None,
        ),
        bad("a huge line without newline", "y".repeat(100_000), None),
    ]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_corpus_of_bad_requests_gets_errors_and_the_daemon_keeps_serving() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let daemon = TestDaemon::live(&sock, "rectangle.y4m", &[]).await;
    // A well-behaved client that must be served throughout.
    let mut good = subscribed(&sock, r#"{"cmd":"subscribe","streams":["motion"]}"#).await;
    let cases = corpus();
    assert!(cases.len() >= 20);
    for case in &cases {
        let mut c = Client::greeted(&sock).await;
        c.send(&case.bytes).await;
        match case.code {
            Some(code) => {
                let m = c
                    .next()
                    .await
                    .unwrap_or_else(|| panic!("{}: closed", case.what));
                assert_eq!(m["type"], "error", "{}: {m}", case.what);
                assert_eq!(m["code"], code, "{}: {m}", case.what);
                // The connection stays usable.
                c.send(b"{\"cmd\":\"status\"}\n").await;
                assert_eq!(c.next_of("status").await["type"], "status", "{}", case.what);
            }
            None => {
                // An error line may come first; then the daemon closes.
                loop {
                    match c.next().await {
                        None => break,
                        Some(m) => assert_eq!(m["code"], "line_too_long", "{}: {m}", case.what),
                    }
                }
            }
        }
        assert_eq!(
            good.next_of("motion").await["type"],
            "motion",
            "after {}",
            case.what
        );
    }

    // Half a line, then a disconnect; empty lines; rapid connect/disconnect.
    for _ in 0..50 {
        let mut s = UnixStream::connect(&sock).await.unwrap();
        s.write_all(b"{\"cmd\":\"subsc").await.unwrap();
    }
    for _ in 0..200 {
        drop(UnixStream::connect(&sock).await.unwrap());
    }
    let mut c = Client::greeted(&sock).await;
    c.send(b"\n\n   \n\r\n{\"cmd\":\"status\"}\r\n").await;
    let status = c.next().await.unwrap();
    assert_eq!(
        status["type"], "status",
        "blank lines are ignored: {status}"
    );
    good.next_of("motion").await;
    // Every refused or dropped connection is gone from the count.
    tokio::time::timeout(WAIT, async {
        loop {
            let s = command(&sock, r#"{"cmd":"status"}"#).await;
            // `good`, `c` and the asking client.
            if s["clients"] == 3 {
                break;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await
    .expect("connections are released");
    daemon.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_socket_gets_its_group_and_unknown_groups_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    // SAFETY: getegid has no preconditions.
    let gid = unsafe { libc::getegid() };
    let daemon = TestDaemon::live(
        &sock,
        "rest.y4m",
        &[&format!("server.socket_group=\"{gid}\"")],
    )
    .await;
    Client::greeted(&sock).await;
    use std::os::unix::fs::MetadataExt;
    let meta = std::fs::metadata(&sock).unwrap();
    assert_eq!(meta.gid(), gid);
    assert_eq!(meta.mode() & 0o777, 0o660);
    daemon.stop().await;

    let settings = TestSettings::live_on(
        &dir.path().join("other.sock"),
        "rest.y4m",
        &["server.socket_group=no-such-group-here"],
    );
    let err = camscroll::daemon::run(settings, CancellationToken::new())
        .await
        .unwrap_err();
    assert_eq!(err.exit_code(), 2, "{err}");
    assert!(err.to_string().contains("no-such-group-here"), "{err}");
    assert!(!dir.path().join("other.sock").exists());
}

#[test]
fn only_allowed_users_may_connect() {
    if !crate::support::needs_root(
        "only_allowed_users_may_connect",
        "only root can run a client as another user",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    std::fs::set_permissions(
        dir.path(),
        std::os::unix::fs::PermissionsExt::from_mode(0o1777),
    )
    .unwrap();
    let sock = dir.path().join("cs.sock");
    let ctl_sock = sock.clone();
    let ctl_as = move |uid: u32| {
        use std::os::unix::process::CommandExt;
        camscroll()
            .args(["ctl", "--socket"])
            .arg(&ctl_sock)
            .arg("status")
            .uid(uid)
            .gid(uid)
            .output()
            .unwrap()
    };
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let daemon = TestDaemon::live(
            &sock,
            "rest.y4m",
            &["server.allow_uids=[4242]", "server.allow_gids=[4343]"],
        )
        .await;
        Client::greeted(&sock).await;
        std::fs::set_permissions(&sock, std::os::unix::fs::PermissionsExt::from_mode(0o666))
            .unwrap();
        let nobody = tokio::task::spawn_blocking(move || ctl_as(65534))
            .await
            .unwrap();
        let stderr = String::from_utf8_lossy(&nobody.stderr);
        if stderr.contains("Permission denied") && stderr.contains("exec") {
            crate::support::skip(
                "only_allowed_users_may_connect (nobody's ctl)",
                &format!("the test binary is not executable by nobody: {stderr}"),
            );
        } else {
            assert_eq!(nobody.status.code(), Some(1), "{stderr}");
            assert!(stderr.contains("forbidden"), "{stderr}");
        }
        // The daemon's own user always may.
        let me = command(&sock, r#"{"cmd":"status"}"#).await;
        assert_eq!(me["type"], "status");
        daemon.stop().await;
    });
}
