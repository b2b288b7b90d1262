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
    let mut readers = Vec::new();
    for _ in 0..SUBSCRIBERS {
        let c = subscribed(
            &sock,
            r#"{"cmd":"subscribe","streams":["scroll","status"]}"#,
        )
        .await;
        readers.push(tokio::spawn(read_scrolls(c)));
    }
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
            "subscriber {i}: every scroll line, in order: {r:?}"
        );
        assert_eq!(r.merged > 0, r.lagged > 0, "subscriber {i}: {r:?}");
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
