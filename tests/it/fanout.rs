//! Fan-out to many subscribers: each gets every scroll line, in order (or, had it fallen behind,
//! merged sums that cover them, in order), with the pipeline's totals, while a client that
//! never reads sits beside them. Real daemon (in process), real
//! sockets. (How much the fan-out costs: `cargo bench --bench perf -- --fanout-only`.)

use crate::support::*;
use std::time::Duration;

const SUBSCRIBERS: usize = 200;

/// The scroll lines one subscriber read until `ended`: each one's first and last seq and how
/// many deltas it holds (1 unless merged), their sum, and how many `lagged` notices came.
#[derive(Debug, Default)]
struct Scrolls {
    lines: Vec<(u64, u64, u64)>,
    dx: f64,
    dy: f64,
    lagged: u64,
    /// Lines that were merged sums (of one delta or more).
    merged: usize,
}

impl Scrolls {
    /// What a failed check shows: the counts and the first and last lines.
    fn brief(&self) -> String {
        format!(
            "{} lines, first {:?}, last {:?}, {} merged, {} lagged notices",
            self.lines.len(),
            self.lines.first(),
            self.lines.last(),
            self.merged,
            self.lagged
        )
    }

    /// Whether the lines are the pipeline's deltas `want` (their seqs), each once and in
    /// order: a plain line is the next delta, a merged one the next `merged` deltas.
    fn cover(&self, want: &[u64]) -> bool {
        let mut at = 0;
        for &(first, last, n) in &self.lines {
            let n = n as usize;
            if n == 0 || at + n > want.len() || want[at] != first || want[at + n - 1] != last {
                return false;
            }
            at += n;
        }
        at == want.len()
    }
}

/// `n` clients subscribed to scroll and status, each read by its own task to the end.
async fn scroll_readers(sock: &std::path::Path, n: usize) -> Vec<tokio::task::JoinHandle<Scrolls>> {
    let mut readers = Vec::with_capacity(n);
    for _ in 0..n {
        let c = subscribed(sock, r#"{"cmd":"subscribe","streams":["scroll","status"]}"#).await;
        readers.push(tokio::spawn(read_scrolls(c)));
    }
    readers
}

async fn read_scrolls(mut c: Client) -> Scrolls {
    let mut r = Scrolls::default();
    loop {
        let m = c.next().await.expect("connection open until ended");
        match m["type"].as_str() {
            Some("scroll") => {
                let last = seq(&m);
                let first = m["first_seq"].as_u64().unwrap_or(last);
                r.lines
                    .push((first, last, m["merged"].as_u64().unwrap_or(1)));
                r.merged += usize::from(m.get("merged").is_some());
                r.dx += f(&m, "dx");
                r.dy += f(&m, "dy");
            }
            Some("lagged") => r.lagged += 1,
            Some("status") if m["state"] == "ended" => return r,
            _ => {}
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_hundred_subscribers_get_every_scroll_line_in_order_beside_a_stuck_client() {
    let clip = long_clip();
    let settings = TestSettings::replay(clip).build();
    let msgs = tokio::task::spawn_blocking(move || replay_messages(&settings))
        .await
        .unwrap();
    let scrolls = of_type(&msgs, "scroll");
    let want: Vec<u64> = scrolls.iter().map(|s| seq(s)).collect();
    let (dx, dy) = scrolls
        .iter()
        .fold((0.0, 0.0), |(x, y), s| (x + f(s, "dx"), y + f(s, "dy")));
    assert!(want.len() > 1000, "{} scroll lines", want.len());

    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("fanout.sock");
    let sets = [
        format!("server.max_clients={}", SUBSCRIBERS + 4),
        format!("server.max_clients_per_uid={}", SUBSCRIBERS + 4),
    ];
    let daemon = TestDaemon::start(
        TestSettings::replay(clip)
            .socket(&sock)
            .paused()
            .set(&sets)
            .build(),
    )
    .await;
    // Subscribed to everything, never read until the others are done: its socket and its
    // queue fill with motion lines.
    let stuck = subscribed(&sock, r#"{"cmd":"subscribe"}"#).await;
    let readers = scroll_readers(&sock, SUBSCRIBERS).await;
    resume(&sock).await;
    let mut lagging = 0;
    for (i, r) in readers.into_iter().enumerate() {
        // A hang bound only: had anything waited for the stuck client, the replay would not end.
        let r = tokio::time::timeout(Duration::from_secs(120), r)
            .await
            .expect("the replay ends while a client reads nothing")
            .unwrap();
        assert!(
            r.cover(&want),
            "subscriber {i}: every scroll line, in order: {}",
            r.brief()
        );
        assert_eq!(r.merged > 0, r.lagged > 0, "subscriber {i}: {}", r.brief());
        assert!(
            (r.dx - dx).abs() < 1e-9 && (r.dy - dy).abs() < 1e-9,
            "subscriber {i}: ({}, {}) against ({dx}, {dy})",
            r.dx,
            r.dy
        );
        if r.lagged == 0 {
            // Nothing merged: the very lines, to the bit.
            assert_eq!((r.dx, r.dy), (dx, dy), "subscriber {i}");
        }
        lagging += usize::from(r.lagged > 0);
    }
    eprintln!("{SUBSCRIBERS} subscribers: {lagging} of them lagged at some point");
    // The stuck client overflowed, and its merged deltas still add up.
    let s = stuck.read_until_ended().await;
    assert!(
        s.lagged > 0 && s.motion_dropped > 0,
        "never overflowed: {s:?}"
    );
    assert!(
        (s.dx - dx).abs() < 1e-9 && (s.dy - dy).abs() < 1e-9 && s.deltas == want.len() as u64,
        "the stuck client: {s:?}"
    );
    daemon.stop().await;
}

/// Readers kept up with in `send_paths_give_every_client_its_stream`.
const KEEPING_UP: usize = 140;

/// The pipeline's scroll lines for the long clip: their seqs and sums.
async fn wanted_scrolls() -> (Vec<u64>, f64, f64) {
    let settings = TestSettings::replay(long_clip()).build();
    let msgs = tokio::task::spawn_blocking(move || replay_messages(&settings))
        .await
        .unwrap();
    let scrolls = of_type(&msgs, "scroll");
    let (dx, dy) = scrolls
        .iter()
        .fold((0.0, 0.0), |(x, y), s| (x + f(s, "dx"), y + f(s, "dy")));
    (scrolls.iter().map(|s| seq(s)).collect(), dx, dy)
}

/// Whether this host lets a process set up an io_uring (a container's seccomp profile or
/// `kernel.io_uring_disabled` may refuse it; the daemon then falls back to plain sends).
fn host_has_io_uring() -> bool {
    // struct io_uring_params is 120 bytes; zeroed asks for nothing special.
    let mut params = [0u8; 120];
    // SAFETY: io_uring_setup writes at most sizeof(struct io_uring_params) into `params`.
    let fd = unsafe { libc::syscall(libc::SYS_io_uring_setup, 1u32, params.as_mut_ptr()) };
    if fd < 0 {
        return false;
    }
    // SAFETY: `fd` is the ring this call made, closed once.
    unsafe { libc::close(fd as i32) };
    true
}

/// Descriptors of this process that are io_uring instances.
fn rings_open() -> usize {
    std::fs::read_dir("/proc/self/fd")
        .unwrap()
        .flatten()
        .filter(|e| {
            std::fs::read_link(e.path()).is_ok_and(|l| l.to_string_lossy().contains("io_uring"))
        })
        .count()
}

/// A client that reads a few lines, then stops until its queue has overflowed (its socket
/// full, the rest of its lines left to the queue and its writer), then reads on to the end.
async fn stop_then_catch_up(mut c: Client, daemon: &TestDaemon, id: u64) -> Scrolls {
    for _ in 0..8 {
        c.next().await.expect("a line");
    }
    for _ in 0..60_000 {
        if daemon
            .hub()
            .client_overflows()
            .get(&id)
            .is_some_and(|&n| n > 0)
        {
            break;
        }
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    read_scrolls(c).await
}

/// The long clip served with `server.io_uring = mode` to [`KEEPING_UP`] readers (over
/// `SPLIT_FROM`: both halves of a publish are batched), one that stops reading and catches up,
/// and one that disconnects mid-stream: every reader's scroll lines, in order.
async fn serve_with(mode: &str) -> (Vec<Scrolls>, Scrolls, bool) {
    let (want, dx, dy) = wanted_scrolls().await;
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("paths.sock");
    let n = KEEPING_UP + 8;
    let sets = [
        format!("server.io_uring={mode}"),
        format!("server.max_clients={n}"),
        format!("server.max_clients_per_uid={n}"),
    ];
    let daemon = TestDaemon::start(
        TestSettings::replay(long_clip())
            .socket(&sock)
            .paused()
            .set(&sets)
            .build(),
    )
    .await;
    // Connection ids count from 1 in the order accepted: the sleeper is the first.
    let sleeper = subscribed(&sock, r#"{"cmd":"subscribe"}"#).await;
    let mut leaver = subscribed(&sock, r#"{"cmd":"subscribe"}"#).await;
    let readers = scroll_readers(&sock, KEEPING_UP).await;
    resume(&sock).await;
    let leaving = tokio::spawn(async move {
        for _ in 0..200 {
            leaver.next().await.expect("a line before leaving");
        }
    });
    let caught_up = tokio::time::timeout(
        Duration::from_secs(120),
        stop_then_catch_up(sleeper, &daemon, 1),
    )
    .await
    .expect("the sleeper reads to the end");
    let mut got = Vec::new();
    for r in readers {
        let r = tokio::time::timeout(Duration::from_secs(120), r).await;
        got.push(r.expect("the replay ends").unwrap());
    }
    leaving.await.unwrap();
    let rings = rings_open() > 0;
    daemon.stop().await;
    for (i, r) in got.iter().chain([&caught_up]).enumerate() {
        assert!(
            r.cover(&want),
            "{mode}: reader {i}: every scroll line, in order: {r:?}"
        );
        assert!(
            (r.dx - dx).abs() < 1e-9 && (r.dy - dy).abs() < 1e-9,
            "{mode}: reader {i}: ({}, {}) against ({dx}, {dy})",
            r.dx,
            r.dy
        );
    }
    (got, caught_up, rings)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn send_paths_give_every_client_its_stream() {
    let (batched, sleeper, rings) = serve_with("auto").await;
    if host_has_io_uring() {
        assert!(rings, "the batched path set up its rings");
    } else {
        eprintln!("this host refuses io_uring_setup: the auto run took the plain sends");
    }
    let overflowed = |s: &Scrolls| s.lagged > 0;
    assert!(
        overflowed(&sleeper),
        "the sleeper's queue overflowed: {}",
        sleeper.brief()
    );
    let (plain, sleeper, _) = serve_with("off").await;
    assert!(overflowed(&sleeper), "{}", sleeper.brief());
    // Readers that kept up got the same lines both ways.
    let exact = |v: &[Scrolls]| -> Vec<Vec<(u64, u64, u64)>> {
        v.iter()
            .filter(|r| r.lagged == 0)
            .map(|r| r.lines.clone())
            .collect()
    };
    let (a, b) = (exact(&batched), exact(&plain));
    assert!(
        !a.is_empty() && !b.is_empty(),
        "{} and {} readers kept up",
        a.len(),
        b.len()
    );
    assert_eq!(a[0], b[0], "the same stream with io_uring and without");
}

/// Makes `io_uring_setup` fail with `EPERM` in the child, as a seccomp filter does (a
/// container's default profile, or systemd's `SystemCallFilter` without `@aio`).
#[cfg(target_arch = "x86_64")]
fn deny_io_uring(cmd: &mut std::process::Command) {
    use std::os::unix::process::CommandExt;
    let filter = [
        // The syscall's number; io_uring_setup: EPERM; anything else: allowed.
        libc::sock_filter {
            code: 0x20,
            jt: 0,
            jf: 0,
            k: 0,
        },
        libc::sock_filter {
            code: 0x15,
            jt: 0,
            jf: 1,
            k: libc::SYS_io_uring_setup as u32,
        },
        libc::sock_filter {
            code: 0x06,
            jt: 0,
            jf: 0,
            k: libc::SECCOMP_RET_ERRNO | libc::EPERM as u32,
        },
        libc::sock_filter {
            code: 0x06,
            jt: 0,
            jf: 0,
            k: libc::SECCOMP_RET_ALLOW,
        },
    ];
    // SAFETY: only prctl between fork and exec; the program outlives both calls.
    unsafe {
        cmd.pre_exec(move || {
            let prog = libc::sock_fprog {
                len: filter.len() as u16,
                filter: filter.as_ptr().cast_mut(),
            };
            if libc::prctl(libc::PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0
                || libc::prctl(libc::PR_SET_SECCOMP, libc::SECCOMP_MODE_FILTER, &prog) != 0
            {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

#[cfg(target_arch = "x86_64")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_io_uring_the_daemon_warns_once_and_sends_every_line() {
    let (want, dx, dy) = wanted_scrolls().await;
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("denied.sock");
    let mut cmd = std::process::Command::new(bin());
    cmd.env_remove("RUST_LOG")
        .args(["run", "--replay"])
        .arg(long_clip())
        .args(["--set", "scroll.start_paused=true", "--socket"])
        .arg(&sock)
        .stderr(std::process::Stdio::piped());
    deny_io_uring(&mut cmd);
    let mut daemon = Process::spawn(&mut cmd);
    wait_for(&sock);
    let readers = scroll_readers(&sock, 4).await;
    resume(&sock).await;
    for (i, r) in readers.into_iter().enumerate() {
        let r = tokio::time::timeout(Duration::from_secs(120), r).await;
        let r = r.expect("the replay ends").unwrap();
        assert!(r.cover(&want), "reader {i}: {r:?}");
        assert!(
            (r.dx - dx).abs() < 1e-9 && (r.dy - dy).abs() < 1e-9,
            "reader {i}: {r:?}"
        );
    }
    daemon.signal(libc::SIGTERM);
    assert!(daemon.wait_exit(Duration::from_secs(30)).success());
    let err = daemon.stderr();
    let warnings: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("io_uring is not used"))
        .collect();
    assert_eq!(warnings.len(), 1, "one warning: {err}");
    assert!(
        warnings[0].contains("cannot set up a ring") && warnings[0].contains("permitted"),
        "the reason named: {}",
        warnings[0]
    );
}
