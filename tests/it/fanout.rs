//! Fan-out to many subscribers: each gets every scroll line, in order, with the pipeline's exact
//! totals, while a client that never reads sits beside them. Real daemon (in process), real
//! sockets. (How much the fan-out costs: `cargo bench --bench perf -- --fanout-only`.)

use crate::support::*;
use std::time::Duration;

const SUBSCRIBERS: usize = 200;
/// Lines each client's queue holds: more than the clip's scroll lines, so that a subscriber
/// never has a delta merged however late it reads; 204 of them stay within the daemon's bound
/// on all queues together (262 144 lines).
const QUEUE: usize = 1280;

/// The scroll lines one subscriber read until `ended`: their seqs in order, their sum, and
/// how many were merged or `lagged` notices came.
#[derive(Debug, Default)]
struct Scrolls {
    seqs: Vec<u64>,
    dx: f64,
    dy: f64,
    merged: u64,
    lagged: u64,
}

async fn read_scrolls(mut c: Client) -> Scrolls {
    let mut r = Scrolls::default();
    loop {
        let m = c.next().await.expect("connection open until ended");
        match m["type"].as_str() {
            Some("scroll") => {
                r.seqs.push(seq(&m));
                r.dx += f(&m, "dx");
                r.dy += f(&m, "dy");
                r.merged += u64::from(!m["merged"].is_null());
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
    assert!(
        want.len() > 1000 && want.len() + 16 < QUEUE,
        "{} scroll lines",
        want.len()
    );

    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("fanout.sock");
    let sets = [
        "server.max_clients=204".to_string(),
        format!("server.client_queue={QUEUE}"),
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
    for (i, r) in readers.into_iter().enumerate() {
        // A hang bound only: had anything waited for the stuck client, the replay would not end.
        let r = tokio::time::timeout(Duration::from_secs(120), r)
            .await
            .expect("the replay ends while a client reads nothing")
            .unwrap();
        assert_eq!(r.seqs, want, "subscriber {i}: every scroll line, in order");
        assert_eq!((r.merged, r.lagged), (0, 0), "subscriber {i}: {r:?}");
        assert_eq!((r.dx, r.dy), (dx, dy), "subscriber {i}: the exact totals");
    }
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
