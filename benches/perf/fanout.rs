//! Fan-out: the daemon's CPU and its added latency with 1 to 2000 subscribers.
//!
//! The daemon serves in process on a runtime of its own (2 workers, as `camscroll run`'s) while
//! the subscribers are plain sockets read by three epoll threads of the benchmark's, so that the
//! daemon's CPU time (its runtime's, capture and flow threads' utime + stime, from
//! /proc/self/task) counts none of the subscribers' work. Each run has two passes
//! ([`Pass`]): one with every reader asleep until a line comes (the CPU figures), one with the
//! probes' reader polling (the latency figures). Latency, two figures for every `motion` line
//! read on a probe subscriber (one in `n / 50`, spread evenly through the daemon's order, read by
//! a thread of their own; see [`read_split`]): added by the fan-out (from the daemon beginning
//! to publish the line to its reading), the target; and in full (from the worker taking the
//! frame, so the tracking included, to the line's reading). Printed beside them, from the pass
//! asleep: the added p99 on the same probes, and on the other subscribers, each read among
//! hundreds by one of two draining threads (so after those threads' reads of the sockets
//! before it).
//!
//! A second table gives the floor on the machine: one thread sending a line of the same size
//! to each subscriber per frame with plain non-blocking sends, and nothing else, read by the
//! same threads (its CPU per send and its latency from the start of a frame's sends), and the
//! same with io_uring: one `IORING_OP_SEND` per subscriber, a batch of them submitted with one
//! `io_uring_enter`.
//!
//! `-- --fanout-only --clients 1000[,2000] [--seconds 30] [--runs 1]` measures only those
//! subscriber counts (for a profile of the steady state); `--floor-only` beside it prints the
//! floor's table alone, `--no-floor` the daemon's alone; `--io-uring off` runs the daemon with `server.io_uring = "off"`.

use super::support::{TestDaemon, TestSettings};
use camscroll::pipeline::PipelineStats;
use serde_json::{Value, json};
use std::collections::HashMap;
use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The name the daemon's runtime threads carry (its capture and flow threads are
/// `camscroll-*`).
const DAEMON_THREADS: &str = "bench-daemon";

/// One measurement: `clients` subscribers for a window.
#[derive(Debug, Clone, Copy)]
pub struct Run {
    /// Daemon CPU, % of one core.
    pub cpu: f64,
    /// Daemon CPU per frame processed, as % of a core at 30 fps.
    pub cpu_at_30: f64,
    /// Added by the fan-out: publish -> read, on the probe subscribers.
    pub added: Latency,
    /// The same on the drained subscribers (read among hundreds by one thread).
    pub drained: Latency,
    /// In full: frame taken -> read.
    pub full: Latency,
    pub samples: usize,
    /// Steal over the window, % of the machine's time.
    pub steal: f64,
}

/// Percentiles of one latency, ms.
#[derive(Debug, Clone, Copy)]
pub struct Latency {
    pub p50_ms: f64,
    pub p99_ms: f64,
}

impl Latency {
    fn of(mut ms: Vec<f64>) -> Latency {
        ms.sort_by(f64::total_cmp);
        let pct = |p: f64| {
            if ms.is_empty() {
                f64::NAN
            } else {
                ms[((ms.len() - 1) as f64 * p).round() as usize]
            }
        };
        Latency {
            p50_ms: pct(0.5),
            p99_ms: pct(0.99),
        }
    }
}

/// CPU seconds (utime + stime) of this process's threads whose name starts with one of
/// `prefixes`.
fn threads_cpu(prefixes: &[&str]) -> f64 {
    let tick = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    let mut ticks = 0u64;
    for task in std::fs::read_dir("/proc/self/task").unwrap().flatten() {
        let Ok(stat) = std::fs::read_to_string(task.path().join("stat")) else {
            continue;
        };
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let name = &stat[open + 1..close];
        if !prefixes.iter().any(|p| name.starts_with(p)) {
            continue;
        }
        let f: Vec<&str> = stat[close + 2..].split_whitespace().collect();
        ticks += f[11].parse::<u64>().unwrap_or(0) + f[12].parse::<u64>().unwrap_or(0);
    }
    ticks as f64 / tick
}

fn daemon_cpu() -> f64 {
    threads_cpu(&[DAEMON_THREADS, "camscroll-"])
}

/// Lets this process hold the sockets of both ends of every subscriber.
fn raise_fd_limit() {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    unsafe {
        libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim);
        lim.rlim_cur = lim.rlim_max;
        libc::setrlimit(libc::RLIMIT_NOFILE, &lim);
    }
}

/// `n` subscribed sockets, their `ack` read.
fn subscribers(sock: &Path, n: usize) -> Vec<UnixStream> {
    let mut socks: Vec<UnixStream> = (0..n)
        .map(|_| {
            let mut s = UnixStream::connect(sock).unwrap();
            s.write_all(b"{\"cmd\":\"subscribe\",\"streams\":[\"motion\"]}\n")
                .unwrap();
            s
        })
        .collect();
    for s in &mut socks {
        s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
        let mut seen = Vec::new();
        let mut buf = [0u8; 4096];
        while !seen.windows(12).any(|w| w == b"\"type\":\"ack\"") {
            let k = s.read(&mut buf).expect("the subscription is acknowledged");
            assert!(k > 0, "the daemon closed a subscriber");
            seen.extend_from_slice(&buf[..k]);
        }
        s.set_nonblocking(true).unwrap();
    }
    socks
}

/// The seq of a `motion` line, read without a full parse.
fn motion_seq(line: &[u8]) -> Option<u64> {
    let rest = line.strip_prefix(b"{\"type\":\"motion\",\"seq\":")?;
    let end = rest.iter().position(|b| !b.is_ascii_digit())?;
    std::str::from_utf8(&rest[..end]).ok()?.parse().ok()
}

/// What the reading threads measure against: when the frame of each line was taken and when
/// its line was published, the sender's CPU seconds so far and the frames it has sent.
trait Sender: Send + Sync {
    fn times(&self, seq: u64) -> (Option<Instant>, Option<Instant>);
    fn cpu(&self) -> f64;
    fn frames(&self) -> u64;
}

impl Sender for PipelineStats {
    fn times(&self, seq: u64) -> (Option<Instant>, Option<Instant>) {
        (self.handoff_time(seq), self.publish_time(seq))
    }

    fn cpu(&self) -> f64 {
        daemon_cpu()
    }

    fn frames(&self) -> u64 {
        self.live().1.unwrap_or(0)
    }
}

/// What the reading thread measured.
struct Window {
    /// Daemon CPU, % of one core over the window.
    cpu: f64,
    /// The same per frame processed, at 30 frames a second (frames the starved pipeline
    /// dropped on a loaded machine cost nothing).
    cpu_at_30: f64,
    /// Publish -> read, ms.
    added_ms: Vec<f64>,
    /// Frame taken -> read, ms.
    full_ms: Vec<f64>,
    /// The share of the machine's time its host gave to others (steal), % over the window.
    steal: f64,
}

/// The machine's (steal, all) ticks so far, from /proc/stat's `cpu` line.
fn machine_ticks() -> (u64, u64) {
    let stat = std::fs::read_to_string("/proc/stat").unwrap_or_default();
    let ticks: Vec<u64> = stat
        .lines()
        .next()
        .unwrap_or_default()
        .split_whitespace()
        .skip(1)
        .filter_map(|t| t.parse().ok())
        .collect();
    (ticks.get(7).copied().unwrap_or(0), ticks.iter().sum())
}

/// Reads every socket until `warmup + seconds` are over, with epoll (polling it without
/// sleeping, yielding the processor to any other thread that wants it, if `polled`); the
/// latency of every `motion` line read after `warmup`, and the daemon's CPU share over that
/// window.
fn read_all(
    socks: Vec<UnixStream>,
    sender: Arc<dyn Sender>,
    (warmup, seconds): (f64, f64),
    polled: bool,
) -> Window {
    let ep = unsafe { libc::epoll_create1(0) };
    assert!(ep >= 0);
    for (i, s) in socks.iter().enumerate() {
        let mut ev = libc::epoll_event {
            events: libc::EPOLLIN as u32,
            u64: i as u64,
        };
        let r = unsafe { libc::epoll_ctl(ep, libc::EPOLL_CTL_ADD, s.as_raw_fd(), &mut ev) };
        assert_eq!(r, 0);
    }
    let mut partial: Vec<Vec<u8>> = vec![Vec::new(); socks.len()];
    // Per seq: when the worker took the frame, when the daemon began publishing its line.
    let mut times: HashMap<u64, (Option<Instant>, Option<Instant>)> = HashMap::new();
    let mut events = vec![libc::epoll_event { events: 0, u64: 0 }; 512];
    let mut buf = vec![0u8; 1 << 16];
    let start = Instant::now() + Duration::from_secs_f64(warmup);
    let end = start + Duration::from_secs_f64(seconds);
    let mut cpu0: Option<(f64, Instant, u64, (u64, u64))> = None;
    let (mut added_ms, mut full_ms) = (Vec::new(), Vec::new());
    let ms = |at: Instant, t: Instant| at.duration_since(t).as_secs_f64() * 1e3;
    loop {
        let now = Instant::now();
        if now >= end {
            break;
        }
        if cpu0.is_none() && now >= start {
            cpu0 = Some((sender.cpu(), now, sender.frames(), machine_ticks()));
        }
        let wait_ms = if polled { 0 } else { 20 };
        let k = unsafe { libc::epoll_wait(ep, events.as_mut_ptr(), events.len() as i32, wait_ms) };
        if polled && k == 0 {
            unsafe { libc::sched_yield() };
        }
        for ev in &events[..k.max(0) as usize] {
            let i = ev.u64 as usize;
            let Ok(got) = (&socks[i]).read(&mut buf) else {
                continue;
            };
            let at = Instant::now();
            let line_buf = &mut partial[i];
            line_buf.extend_from_slice(&buf[..got]);
            let mut from = 0;
            while let Some(nl) = line_buf[from..].iter().position(|&b| b == b'\n') {
                let line = &line_buf[from..from + nl];
                from += nl + 1;
                if at < start {
                    continue;
                }
                let Some(seq) = motion_seq(line) else {
                    continue;
                };
                let (handoff, publish) = *times.entry(seq).or_insert_with(|| sender.times(seq));
                if let (Some(h), Some(p)) = (handoff, publish) {
                    full_ms.push(ms(at, h));
                    added_ms.push(ms(at, p));
                }
            }
            line_buf.drain(..from);
        }
    }
    unsafe { libc::close(ep) };
    let (c0, t0, f0, (steal0, all0)) = cpu0.expect("the window started");
    let (steal1, all1) = machine_ticks();
    let used = sender.cpu() - c0;
    let cpu = used / t0.elapsed().as_secs_f64() * 100.0;
    let frames = sender.frames().saturating_sub(f0).max(1);
    Window {
        cpu,
        cpu_at_30: used / frames as f64 * 30.0 * 100.0,
        added_ms,
        full_ms,
        steal: (steal1 - steal0) as f64 / (all1 - all0).max(1) as f64 * 100.0,
    }
}

/// How the probe subscribers are read in one pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pass {
    /// Every reading thread sleeps in `epoll_wait` until a line comes: the pass the CPU
    /// figures come from (nothing keeps a processor awake for the sender).
    Asleep,
    /// The probes' thread polls without sleeping (yielding to any other thread): it learns of
    /// a line when it lands in the socket, not when a halted processor has woken up for it
    /// (on this VM that takes milliseconds now and then, for any sender). The pass the
    /// latency target is read from.
    Polled,
}

/// The daemon replaying `clip` live (30 fps) to `clients` subscribers of `motion`.
pub fn run(clip: &Path, clients: usize, seconds: f64, pass: Pass) -> Run {
    raise_fd_limit();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name(DAEMON_THREADS)
        .enable_all()
        .build()
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("fanout.sock");
    let max = clients + 8;
    // All queues together hold at most MAX_QUEUED lines (server.client_queue x max_clients).
    let queue = (camscroll::config::MAX_QUEUED / max).min(256);
    let mut sets = vec![
        format!("server.max_clients={max}"),
        format!("server.max_clients_per_uid={max}"),
        format!("server.client_queue={queue}"),
    ];
    if let Some(mode) = option::<String>("--io-uring") {
        sets.push(format!("server.io_uring={mode}"));
    }
    let settings = TestSettings::replay(clip)
        .socket(&sock)
        .live()
        .set(&sets)
        .build();
    let daemon = rt.block_on(TestDaemon::start(settings));
    let socks = subscribers(&sock, clients);
    let readings = read_split(socks, daemon.stats().clone(), seconds, pass);
    rt.block_on(daemon.stop());
    summarise(readings)
}

/// One subscriber in this many (at least one, at most [`PROBES`] in all) is a probe.
const PROBES: usize = 50;

/// The subscribers read in three threads: the probes (every `n / PROBES`-th socket, so spread
/// evenly through the daemon's order, which is the order they connected in) by a thread of
/// their own, which reads little and so learns of a line about when it lands in the socket,
/// as a client process reading its own socket does (polled in a [`Pass::Polled`]); the others
/// by two draining threads that read hundreds of sockets one after the other, so that a line
/// waits there for the reads of the sockets before it. The latency figures are the probes'
/// (the drained ones are printed beside them); the probes' thread also measures the sender's
/// CPU over the window.
fn read_split(
    socks: Vec<UnixStream>,
    sender: Arc<dyn Sender>,
    seconds: f64,
    pass: Pass,
) -> Readings {
    let every = socks.len().div_ceil(PROBES).max(1);
    let (mut probes, mut rest) = (Vec::new(), Vec::new());
    for (i, s) in socks.into_iter().enumerate() {
        if i % every == 0 {
            probes.push(s);
        } else {
            rest.push(s);
        }
    }
    let half = rest.split_off(rest.len() / 2);
    let readers: Vec<_> = [probes, half, rest]
        .into_iter()
        .enumerate()
        .map(|(k, part)| {
            let sender = sender.clone();
            std::thread::Builder::new()
                .name(
                    if k == 0 {
                        "bench-probes"
                    } else {
                        "bench-clients"
                    }
                    .into(),
                )
                .spawn(move || {
                    read_all(part, sender, (1.0, seconds), k == 0 && pass == Pass::Polled)
                })
                .unwrap()
        })
        .collect();
    let mut windows = readers.into_iter().map(|r| r.join().unwrap());
    Readings {
        probes: windows.next().expect("the probes' window"),
        drained: windows.collect(),
    }
}

/// What the three reading threads measured.
struct Readings {
    probes: Window,
    drained: Vec<Window>,
}

fn summarise(readings: Readings) -> Run {
    let window = readings.probes;
    let drained: Vec<f64> = readings
        .drained
        .iter()
        .flat_map(|w| w.added_ms.iter().copied())
        .collect();
    Run {
        cpu: window.cpu,
        cpu_at_30: window.cpu_at_30,
        added: Latency::of(window.added_ms),
        samples: window.full_ms.len() + drained.len(),
        drained: Latency::of(drained),
        full: Latency::of(window.full_ms),
        steal: window.steal,
    }
}

/// How the floor's thread sends a frame's lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Way {
    /// One plain non-blocking send per subscriber.
    Send,
    /// One `IORING_OP_SEND` per subscriber, submitted (and waited for) in batches of at most
    /// `ring` with one `io_uring_enter` each.
    Uring { ring: u32 },
}

impl std::fmt::Display for Way {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Way::Send => write!(f, "send"),
            Way::Uring { ring } => write!(f, "io_uring, {ring} a batch"),
        }
    }
}

/// The floor on this machine: one thread sending a line of a `motion` line's size to each
/// subscriber per frame at 30 fps, without waiting, and nothing else.
struct Floor {
    way: Way,
    sent: Mutex<HashMap<u64, Instant>>,
    /// The sending thread's CPU time, ns.
    cpu_ns: AtomicU64,
    frames: AtomicU64,
    done: AtomicBool,
}

impl Sender for Floor {
    fn times(&self, seq: u64) -> (Option<Instant>, Option<Instant>) {
        let t = self.sent.lock().unwrap().get(&seq).copied();
        (t, t)
    }

    fn cpu(&self) -> f64 {
        self.cpu_ns.load(Ordering::Relaxed) as f64 * 1e-9
    }

    fn frames(&self) -> u64 {
        self.frames.load(Ordering::Relaxed)
    }
}

/// This thread's CPU time, ns.
fn thread_cpu_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Non-blocking, and never SIGPIPE.
const SEND_FLAGS: i32 = libc::MSG_NOSIGNAL | libc::MSG_DONTWAIT;

/// One frame's `line` to every socket with `IORING_OP_SEND`s, `ring`'s size at a time, each
/// batch submitted and its completions waited for with one `io_uring_enter` (the line
/// outlives every entry naming it). A socket with no room completes with `-EAGAIN` (the
/// entries carry `MSG_DONTWAIT`: io_uring does not wait for room).
fn send_uring(ring: &mut io_uring::IoUring, socks: &[UnixStream], line: &[u8]) {
    let batch = ring.params().sq_entries() as usize;
    for chunk in socks.chunks(batch) {
        {
            let mut sq = ring.submission();
            for (i, s) in chunk.iter().enumerate() {
                let fd = io_uring::types::Fd(s.as_raw_fd());
                let entry = io_uring::opcode::Send::new(fd, line.as_ptr(), line.len() as u32)
                    .flags(SEND_FLAGS)
                    .build()
                    .user_data(i as u64);
                // SAFETY: the line and the sockets outlive the wait for every completion below.
                unsafe { sq.push(&entry) }.expect("a batch fits the ring");
            }
        }
        ring.submit_and_wait(chunk.len())
            .expect("io_uring_enter submits the batch");
        let done = ring.completion().count();
        assert_eq!(done, chunk.len(), "every send of the batch completed");
    }
}

impl Floor {
    fn new(way: Way) -> Floor {
        Floor {
            way,
            sent: Mutex::default(),
            cpu_ns: AtomicU64::new(0),
            frames: AtomicU64::new(0),
            done: AtomicBool::new(false),
        }
    }

    /// Sends frame after frame to `socks` until done.
    fn send(&self, socks: &[UnixStream]) {
        let mut ring = match self.way {
            Way::Send => None,
            Way::Uring { ring } => Some(
                io_uring::IoUring::builder()
                    .setup_single_issuer()
                    .setup_coop_taskrun()
                    .build(ring)
                    .expect("an io_uring can be set up"),
            ),
        };
        let start = Instant::now();
        for seq in 1.. {
            std::thread::sleep(
                (start + Duration::from_secs_f64(seq as f64 / 30.0))
                    .saturating_duration_since(Instant::now()),
            );
            if self.done.load(Ordering::Relaxed) {
                return;
            }
            // As long as a daemon's `motion` line (160 bytes).
            let mut line = format!("{{\"type\":\"motion\",\"seq\":{seq},\"pad\":\"");
            line.push_str(&"0".repeat(157 - line.len()));
            line.push_str("\"}\n");
            self.sent.lock().unwrap().insert(seq, Instant::now());
            match &mut ring {
                None => {
                    for s in socks {
                        unsafe {
                            libc::send(s.as_raw_fd(), line.as_ptr().cast(), line.len(), SEND_FLAGS)
                        };
                    }
                }
                Some(ring) => send_uring(ring, socks, line.as_bytes()),
            }
            self.cpu_ns.store(thread_cpu_ns(), Ordering::Relaxed);
            self.frames.store(seq, Ordering::Relaxed);
        }
    }
}

/// The floor with `clients` subscribers sent to `way`: the sender's CPU and the latency from
/// the start of a frame's sends to each reading, by the same reading threads as the daemon's
/// figures.
fn floor(clients: usize, way: Way, seconds: f64, pass: Pass) -> Run {
    let (ours, theirs): (Vec<UnixStream>, Vec<UnixStream>) =
        (0..clients).map(|_| UnixStream::pair().unwrap()).unzip();
    for s in &theirs {
        s.set_nonblocking(true).unwrap();
    }
    let floor = Arc::new(Floor::new(way));
    let sender = {
        let floor = floor.clone();
        std::thread::Builder::new()
            .name("bench-floor".into())
            .spawn(move || floor.send(&ours))
            .unwrap()
    };
    let readings = read_split(theirs, floor.clone(), seconds, pass);
    floor.done.store(true, Ordering::Relaxed);
    sender.join().unwrap();
    summarise(readings)
}

/// Prints the floor's table for `counts`: plain sends and io_uring batches alternated,
/// medians of `runs` runs each.
fn floor_figures(counts: &[usize], seconds: f64, runs: usize, report: &mut Value) {
    println!(
        "\nThe floor on this machine: one thread sending a 160-byte line to each subscriber per frame at 30 fps without waiting, and nothing else, read by the same threads in the same two passes (latency from the start of the frame's sends: on the polled probes; probes asleep and drained from the pass with every reader asleep, which the CPU is from too); plain non-blocking sends, or one IORING_OP_SEND per subscriber submitted in batches (one io_uring_enter a batch), alternated, median of {runs} runs:\n"
    );
    println!(
        "| subscribers | sent with | sender CPU (% of a core) | per send (µs) | p50 ms | p99 ms | p99 probes asleep ms | drained p99 ms | steal % asleep / polled |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let ways = [
        Way::Send,
        Way::Uring { ring: 256 },
        Way::Uring { ring: 1024 },
    ];
    for &n in counts {
        let mut got: Vec<Vec<Passes>> = vec![Vec::new(); ways.len()];
        for _ in 0..runs {
            for (w, way) in ways.iter().enumerate() {
                got[w].push(Passes::of(|pass| floor(n, *way, seconds, pass)));
            }
        }
        for (way, got) in ways.iter().zip(got) {
            let f = Figures::of(&got);
            let per = f.cpu_at_30 / 100.0 / 30.0 / n as f64 * 1e6;
            println!(
                "| {n} | {way} | {:.1} % | {per:.2} | {:.3} | {:.3} | {:.3} | {:.3} | {:.1} / {:.1} |",
                f.cpu_at_30,
                f.added.p50_ms,
                f.added.p99_ms,
                f.asleep_p99,
                f.drained_p99,
                f.steal.0,
                f.steal.1
            );
            report["fanout_floor"][way.to_string()][n.to_string()] = json!({
                "cpu_percent_per_frame_at_30fps": f.cpu_at_30, "us_per_send": per,
                "p50_ms": f.added.p50_ms, "p99_ms": f.added.p99_ms,
                "asleep_p99_ms": f.asleep_p99, "drained_p99_ms": f.drained_p99,
                "steal_percent": [f.steal.0, f.steal.1],
            });
        }
    }
}

/// One measurement in both passes, the one with every reader asleep first.
#[derive(Clone, Copy)]
struct Passes {
    asleep: Run,
    polled: Run,
}

impl Passes {
    fn of(mut measure: impl FnMut(Pass) -> Run) -> Passes {
        Passes {
            asleep: measure(Pass::Asleep),
            polled: measure(Pass::Polled),
        }
    }
}

/// The medians of some runs in both passes: CPU from the pass asleep, the latency target
/// from the polled one.
struct Figures {
    cpu: f64,
    cpu_at_30: f64,
    added: Latency,
    full: Latency,
    /// Added p99 on the probes in the pass asleep.
    asleep_p99: f64,
    /// Added p99 on the drained subscribers in the pass asleep.
    drained_p99: f64,
    samples: usize,
    /// Steal in the pass asleep and in the polled one, %.
    steal: (f64, f64),
}

impl Figures {
    fn of(got: &[Passes]) -> Figures {
        let med = |f: &dyn Fn(&Passes) -> f64| median(got.iter().map(f).collect());
        Figures {
            cpu: med(&|p| p.asleep.cpu),
            cpu_at_30: med(&|p| p.asleep.cpu_at_30),
            added: Latency {
                p50_ms: med(&|p| p.polled.added.p50_ms),
                p99_ms: med(&|p| p.polled.added.p99_ms),
            },
            full: Latency {
                p50_ms: med(&|p| p.polled.full.p50_ms),
                p99_ms: med(&|p| p.polled.full.p99_ms),
            },
            asleep_p99: med(&|p| p.asleep.added.p99_ms),
            drained_p99: med(&|p| p.asleep.drained.p99_ms),
            samples: got.iter().map(|p| p.polled.samples).sum::<usize>() / got.len().max(1),
            steal: (med(&|p| p.asleep.steal), med(&|p| p.polled.steal)),
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The value after `--name` among the benchmark's arguments, parsed.
fn option<T: std::str::FromStr>(name: &str) -> Option<T> {
    let args: Vec<String> = std::env::args().collect();
    let at = args.iter().position(|a| a == name)?;
    let value = args
        .get(at + 1)
        .unwrap_or_else(|| panic!("{name} wants a value"));
    Some(
        value
            .parse()
            .unwrap_or_else(|_| panic!("{name}: cannot read '{value}'")),
    )
}

/// Prints (and adds to `report`) the fan-out table: medians of `runs` runs per client count
/// (`--clients 1,1000` for some counts only, `--seconds`, `--runs`).
pub fn figures(clip: &Path, quick: bool, report: &mut Value) {
    let seconds = option("--seconds").unwrap_or(if quick { 2.0 } else { 5.0 });
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let runs = option("--runs").unwrap_or(if quick { 1 } else { 3 });
    let counts: Vec<usize> =
        option::<String>("--clients").map_or(vec![1, 10, 100, 1000, 2000], |l| {
            l.split(',')
                .map(|n| n.trim().parse().expect("--clients: a list of numbers"))
                .collect()
        });
    if std::env::args().any(|a| a == "--floor-only") {
        floor_figures(&counts, seconds, runs, report);
        return;
    }
    println!(
        "\n### Fan-out: daemon CPU and latency, 320x240 at 30 fps, server.io_uring = {}, median of {runs} runs of {seconds:.0} s, load average {}\n",
        option::<String>("--io-uring").unwrap_or_else(|| "auto".into()),
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!(
        "Two passes a run. Asleep: every reading thread sleeps until a line comes; the CPU figures are from it. Polled: the probes' thread polls without sleeping; the latency figures are from it. Latency added by the fan-out: from the daemon beginning to publish the `motion` line to its reading by a probe subscriber (one in n/50, spread evenly through the daemon's order, read by a thread of their own; the target). In full: from the worker taking the frame (tracking included) to the same reading. Probes asleep: the added p99 on the same probes in the pass asleep (the VM's halted processors wake up late now and then, for any sender: see the floor). Drained: the added p99 on the other subscribers in the pass asleep, each read among hundreds by one of two threads (so after those threads' reads of the sockets before it). Per subscriber: CPU per frame above one subscriber's. Steal: the share of the machine's time its host gave to others over each pass (/proc/stat); the tails grow with it.\n"
    );
    println!(
        "| subscribers | daemon CPU (% of a core) | per frame at 30 fps (% of a core) | per subscriber (µs/frame) | added p50 ms | added p99 ms | full p50 ms | full p99 ms | p99 probes asleep ms | drained p99 ms | steal % asleep / polled | samples |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut base = None;
    for &n in &counts {
        let got: Vec<Passes> = (0..runs)
            .map(|_| Passes::of(|pass| run(clip, n, seconds, pass)))
            .collect();
        let f = Figures::of(&got);
        // Added CPU per subscriber and frame, against the first count measured.
        let b = *base.get_or_insert((n, f.cpu_at_30));
        let per = if n > b.0 {
            format!(
                "{:.1}",
                (f.cpu_at_30 - b.1) / 100.0 / 30.0 / (n - b.0) as f64 * 1e6
            )
        } else {
            "-".into()
        };
        println!(
            "| {n} | {:.1} % | {:.1} % | {per} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.1} / {:.1} | {} |",
            f.cpu,
            f.cpu_at_30,
            f.added.p50_ms,
            f.added.p99_ms,
            f.full.p50_ms,
            f.full.p99_ms,
            f.asleep_p99,
            f.drained_p99,
            f.steal.0,
            f.steal.1,
            f.samples
        );
        let run_json = |r: &Run| {
            json!({"cpu_percent": r.cpu, "added_p50_ms": r.added.p50_ms, "added_p99_ms": r.added.p99_ms,
                "p50_ms": r.full.p50_ms, "p99_ms": r.full.p99_ms, "drained_p99_ms": r.drained.p99_ms,
                "steal_percent": r.steal})
        };
        let runs_json: Vec<Value> = got
            .iter()
            .map(|p| json!({"asleep": run_json(&p.asleep), "polled": run_json(&p.polled)}))
            .collect();
        report["fanout"][n.to_string()] = json!({
            "cpu_percent": f.cpu, "cpu_percent_per_frame_at_30fps": f.cpu_at_30,
            "added_p50_ms": f.added.p50_ms, "added_p99_ms": f.added.p99_ms,
            "p50_ms": f.full.p50_ms, "p99_ms": f.full.p99_ms,
            "asleep_p99_ms": f.asleep_p99, "drained_p99_ms": f.drained_p99,
            "steal_percent": [f.steal.0, f.steal.1], "samples": f.samples, "runs": runs_json,
        });
    }
    if !std::env::args().any(|a| a == "--no-floor") {
        floor_figures(&counts, seconds, runs, report);
    }
}
