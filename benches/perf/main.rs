//! Performance benchmark: `cargo bench --bench perf` (docs/bench/performance.md).
//!
//! Prints per-frame compute time of the flow worker, end-to-end replay speed, a side-by-side
//! run against a Python/OpenCV script doing the same job, daemon-added latency and CPU with 1
//! to 2000 clients, replay speed with and without a client that never reads, SIGTERM-to-exit time
//! with such a client, CPU share and memory of the daemon replaying in real time, and the
//! camera on demand (CPU of the idle daemon, subscription to first motion). Inputs
//! are generated deterministically and cached in target/bench-cache/.

use camscroll::frame::{Frame, PixelFormat};
use camscroll::synth::{self, ClipSpec, GrayImage};
use camscroll::tracker::Tracker;
use serde_json::{Value, json};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;
use std::time::Instant;

const FRAMES: usize = 200;

mod fanout;

use camscroll_testkit::stress::python_env;
use camscroll_testkit::{cases, support};
use support::{
    BlockingClient, Process, TestDaemon, TestSettings, long_clip, read_frames, resume, root,
    subscribed, wait_for,
};

fn cache() -> PathBuf {
    let dir = root().join("target/bench-cache");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A closed path over a mirror-tiled photograph, at about width/100 pixels per frame (luma
/// only).
fn perf_clip(width: u32, height: u32) -> (PathBuf, Vec<(f64, f64)>) {
    clip_in(width, height, PixelFormat::Gray)
}

/// [`perf_clip`] in `format` (4:2:0, as cameras give, for the replays that read chroma).
fn clip_in(width: u32, height: u32, format: PixelFormat) -> (PathBuf, Vec<(f64, f64)>) {
    let suffix = if format == PixelFormat::Gray {
        ""
    } else {
        "-420"
    };
    let path = cache().join(format!("perf-{width}x{height}{suffix}.y4m"));
    let speed = f64::from(width) / 100.0;
    let side = (FRAMES as i32 - 8) / 4;
    let spec = ClipSpec {
        width,
        height,
        zoom: 1.0,
        path: synth::path_with_legs(
            (8.0, 8.0),
            speed,
            &[(side, 0), (0, side), (-side, 0), (0, -side)],
            4,
        ),
        blur_samples: 4,
        exposure: 0.5,
        noise_sigma: 2.0,
        seed: u64::from(width),
        fps: 30.0,
    };
    let truth = spec.truth();
    if !path.exists() {
        let photo = GrayImage::load_pgm(&root().join("fixtures/photos/gravel.pgm")).unwrap();
        let big = photo.mirror_tiled(
            width + 2 * side as u32 * speed as u32 + 64,
            height + 2 * side as u32 * speed as u32 + 64,
        );
        let tmp = path.with_extension("tmp");
        synth::write_clip(&big, &spec, format, &tmp).unwrap();
        std::fs::rename(&tmp, &path).unwrap();
    }
    (path, truth)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

/// Module error, direction error (rad) and vector error (px/frame) of `motion`, as the
/// accuracy benchmark defines them (steady moving steps only).
fn accuracy(motion: &[(f64, f64)], truth: &[(f64, f64)]) -> (f64, f64, f64) {
    let measured = cases::Measured {
        motion: motion.to_vec(),
        ..cases::Measured::default()
    };
    let ix = cases::indexes(&measured, truth);
    (ix.module, ix.direction, ix.abs_error)
}

/// CPU time of the calling thread, seconds (CLOCK_THREAD_CPUTIME_ID: other load on the machine
/// does not count, only this thread's own work).
fn thread_cpu() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid timespec.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// What [`tracker_times`] measured: per frame, the work until the estimate is handed on
/// (`Tracker::process`: the motion line waits for it) and the whole work of the frame (also
/// `Tracker::prepare_next`, the features selected anew for the next frame, which the flow
/// worker does after sending the frame's messages).
struct Times {
    /// To the estimate: median and p99, ms.
    p50: f64,
    p99: f64,
    /// The whole frame: median and p99, ms.
    whole_p50: f64,
    whole_p99: f64,
    /// The motion of the first pass.
    motion: Vec<(f64, f64)>,
    /// The frames that select features anew: how many (of the three passes), their median to
    /// the estimate and whole.
    reselect: (usize, f64, f64),
    /// The median of the other frames (the same both ways).
    others_p50: f64,
}

/// Per-frame compute of the tracker (ms of this thread's CPU time) over three passes.
fn tracker_times(frames: &[Frame], sets: &[String], file: &Path) -> Times {
    let params = TestSettings::replay(file).set(sets).build().tracker;
    let (mut times, mut whole) = (Vec::new(), Vec::new());
    let (mut reselect, mut reselect_whole, mut others) = (Vec::new(), Vec::new(), Vec::new());
    let mut motion = Vec::new();
    for pass in 0..3 {
        let mut tracker = Tracker::new(params.clone()).unwrap();
        for f in frames {
            let t = thread_cpu();
            let e = std::hint::black_box(tracker.process(f).unwrap());
            let handed = thread_cpu();
            tracker.prepare_next().unwrap();
            let done = thread_cpu();
            let (ms, all) = ((handed - t) * 1e3, (done - t) * 1e3);
            times.push(ms);
            whole.push(all);
            if e.redetected {
                reselect.push(ms);
                reselect_whole.push(all);
            } else {
                others.push(all);
            }
            if pass == 0 {
                motion.push((e.vx, e.vy));
            }
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            0.0
        } else {
            percentile(v, 0.5)
        }
    };
    times.sort_by(f64::total_cmp);
    whole.sort_by(f64::total_cmp);
    Times {
        p50: percentile(&times, 0.5),
        p99: percentile(&times, 0.99),
        whole_p50: percentile(&whole, 0.5),
        whole_p99: percentile(&whole, 0.99),
        motion,
        reselect: (
            reselect.len(),
            median(&mut reselect),
            median(&mut reselect_whole),
        ),
        others_p50: median(&mut others),
    }
}

/// The median per-frame CPU (ms, the whole frame: `process` and `prepare_next`) of two trackers, with `sets.0` and with `sets.1`, run frame by
/// frame in turn over three passes: the machine's load changes both alike.
fn paired_p50(frames: &[Frame], sets: (&[String], &[String]), file: &Path) -> (f64, f64) {
    let params = |s: &[String]| TestSettings::replay(file).set(s).build().tracker;
    let (pa, pb) = (params(sets.0), params(sets.1));
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for _ in 0..3 {
        let mut ta = Tracker::new(pa.clone()).unwrap();
        let mut tb = Tracker::new(pb.clone()).unwrap();
        for f in frames {
            for (tracker, times) in [(&mut ta, &mut a), (&mut tb, &mut b)] {
                let t = thread_cpu();
                std::hint::black_box(tracker.process(f).unwrap());
                tracker.prepare_next().unwrap();
                times.push((thread_cpu() - t) * 1e3);
            }
        }
    }
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    (percentile(&a, 0.5), percentile(&b, 0.5))
}

/// What one run of the Python reference measured.
struct PythonRun {
    p50_ms: f64,
    motion: Vec<(f64, f64)>,
    /// Median number of tracks.
    tracks: u64,
}

/// Runs crates/camscroll-testkit/data/lk_track.py on `clip` with one of its parameter sets.
fn python_run(python: &Path, clip: &Path, params: &str) -> Option<PythonRun> {
    let out = Command::new(python)
        .arg(support::data("lk_track.py"))
        .arg(clip)
        .args(["--params", params])
        .output()
        .ok()?;
    if !out.status.success() {
        eprintln!(
            "bench: lk_track.py failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        return None;
    }
    let v: Value = serde_json::from_slice(&out.stdout).ok()?;
    let mut times: Vec<f64> = v["frame_ms"]
        .as_array()?
        .iter()
        .filter_map(Value::as_f64)
        .collect();
    times.sort_by(f64::total_cmp);
    let motion = v["motion"]
        .as_array()?
        .iter()
        .map(|m| (m[0].as_f64().unwrap_or(0.0), m[1].as_f64().unwrap_or(0.0)))
        .collect();
    Some(PythonRun {
        p50_ms: percentile(&times, 0.5),
        motion,
        tracks: v["tracks"].as_u64().unwrap_or(0),
    })
}

/// The runtime the daemon and its clients share in the benchmarks (as `camscroll run`'s).
fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

/// Frames per second of a full-speed replay of `clip` from resume to `ended`, as one reading
/// client sees it, with a client that never reads beside it if `stuck`; and the most lines
/// ever queued for the clients.
async fn replay_speed(clip: &Path, stuck: bool) -> (f64, usize) {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let settings = TestSettings::replay(clip)
        .socket(&sock)
        .paused()
        .set(&["server.client_queue=64"])
        .build();
    let daemon = TestDaemon::start(settings).await;
    let slow = if stuck {
        Some(subscribed(&sock, r#"{"cmd":"subscribe"}"#).await)
    } else {
        None
    };
    let reader = subscribed(
        &sock,
        r#"{"cmd":"subscribe","streams":["scroll","status"]}"#,
    )
    .await;
    let reading = tokio::spawn(reader.read_until_ended());
    let t0 = Instant::now();
    resume(&sock).await;
    let mut most = 0;
    while !reading.is_finished() {
        most = most.max(daemon.hub().queued());
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
    let took = t0.elapsed().as_secs_f64();
    reading.await.unwrap();
    drop(slow);
    let frames = daemon.stop().await.frames;
    (frames as f64 / took, most)
}

/// Best of `runs` replays each way (the machines are noisy): frames per second without and
/// with a client that never reads, and the most lines queued with it.
fn stuck_client_speed(runs: usize) -> (f64, f64, usize) {
    runtime().block_on(async {
        let clip = long_clip();
        let (mut without, mut with, mut most) = (0.0f64, 0.0f64, 0);
        for _ in 0..runs {
            without = without.max(replay_speed(clip, false).await.0);
            let (fps, queued) = replay_speed(clip, true).await;
            with = with.max(fps);
            most = most.max(queued);
        }
        (without, with, most)
    })
}

/// Milliseconds from SIGTERM to the exit of `camscroll run` replaying `clip` at full speed,
/// with a client subscribed to everything that never reads (its queue overflowed).
fn sigterm_to_exit_ms(clip: &Path) -> f64 {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("term.sock");
    let mut daemon = Process::daemon(&["--replay", clip.to_str().unwrap(), "--loop"], &sock, &[]);
    drop(daemon.child().stderr.take());
    wait_for(&sock);
    let mut stuck = BlockingClient::connect(&sock);
    stuck.request(r#"{"cmd":"subscribe"}"#);
    std::thread::sleep(Duration::from_millis(500));
    let t0 = Instant::now();
    daemon.signal(libc::SIGTERM);
    let status = daemon.wait_exit(Duration::from_secs(10));
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    assert!(status.success(), "{status:?}");
    drop(stuck);
    ms
}

fn proc_field(pid: u32, file: &str, key: &str) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/{file}")).ok()?;
    text.lines()
        .find(|l| l.starts_with(key))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

/// Times its threads were switched in (wakeups, near enough), from each thread's schedstat.
fn switches(pid: u32) -> u64 {
    std::fs::read_dir(format!("/proc/{pid}/task"))
        .unwrap()
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().nth(2)?.parse::<u64>().ok())
        .sum()
}

/// utime + stime of a process, seconds.
fn cpu_seconds(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    let after = &stat[stat.rfind(')').unwrap() + 2..];
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks: u64 = f[11].parse::<u64>().unwrap() + f[12].parse::<u64>().unwrap();
    ticks as f64 / unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64
}

/// Each thread of `pid`: (thread id, name, nanoseconds on a CPU), from its schedstat.
fn task_times(pid: u32) -> Vec<(u32, String, u64)> {
    let Ok(dir) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return Vec::new();
    };
    dir.filter_map(|t| {
        let path = t.ok()?.path();
        let tid = path.file_name()?.to_str()?.parse().ok()?;
        let name = std::fs::read_to_string(path.join("comm")).ok()?;
        let ns = std::fs::read_to_string(path.join("schedstat")).ok()?;
        let ns = ns.split_whitespace().next()?.parse().ok()?;
        Some((tid, name.trim().to_string(), ns))
    })
    .collect()
}

/// CPU seconds between two [`task_times`] snapshots: the whole process (threads alive at
/// both) and by thread name (threads of one name, as tokio's workers, summed), largest first.
fn cpu_between(
    before: &[(u32, String, u64)],
    after: &[(u32, String, u64)],
) -> (f64, Vec<(String, f64)>) {
    let mut by_name: Vec<(String, f64)> = Vec::new();
    let mut total = 0.0;
    for (tid, name, ns) in after {
        let Some((_, _, ns0)) = before.iter().find(|b| b.0 == *tid) else {
            continue;
        };
        let s = ns.saturating_sub(*ns0) as f64 * 1e-9;
        total += s;
        match by_name.iter_mut().find(|(n, _)| n == name) {
            Some((_, t)) => *t += s,
            None => by_name.push((name.clone(), s)),
        }
    }
    by_name.sort_by(|a, b| b.1.total_cmp(&a.1));
    (total, by_name)
}

/// The per-thread figures as `name a.aa, name b.bb` (`scale` applied, at most four names).
fn threads_text(threads: &[(String, f64)], scale: f64, digits: usize) -> String {
    let shown: Vec<String> = threads
        .iter()
        .take(4)
        .map(|(n, t)| format!("{n} {:.digits$}", t * scale))
        .collect();
    shown.join(", ")
}

/// `camscroll replay --loop CLIP` at full speed, its stdout read here: CPU per frame (ms) of
/// the whole process and of its threads, over `frames` frames after the first `warm`.
fn replay_cpu(clip: &Path, extra: &[String], warm: u64, frames: u64) -> (f64, Vec<(String, f64)>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_camscroll"))
        .args(["replay", "--loop"])
        .arg(clip)
        .args(extra.iter().flat_map(|e| ["--set", e.as_str()]))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let pid = child.id();
    let (mut count, mut before) = (0u64, Vec::new());
    let mut result = (0.0, Vec::new());
    for line in BufReader::new(child.stdout.take().unwrap()).lines() {
        if !line.unwrap().starts_with("{\"type\":\"motion\"") {
            continue;
        }
        count += 1;
        if count == warm {
            before = task_times(pid);
        }
        if count == warm + frames {
            let (total, threads) = cpu_between(&before, &task_times(pid));
            let per = |s: f64| s / frames as f64 * 1e3;
            result = (
                per(total),
                threads.into_iter().map(|(n, s)| (n, per(s))).collect(),
            );
            break;
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    result
}

/// What the daemon replaying a clip in real time with one client used.
struct Live {
    /// CPU of the whole process (its threads' schedstat), % of one core.
    cpu: f64,
    /// By thread name, % of one core.
    threads: Vec<(String, f64)>,
    rss: u64,
    hwm: u64,
}

/// The daemon replaying `clip` in real time at 30 fps with one client subscribed to `motion`
/// and reading every line: its CPU over `seconds`, by thread, and its memory.
fn live_cpu(clip: &Path, seconds: f64) -> Live {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cpu.sock");
    let mut child = Command::new(env!("CARGO_BIN_EXE_camscroll"))
        .args(["run", "--realtime", "--loop", "--replay"])
        .arg(clip)
        .arg("--socket")
        .arg(&sock)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let pid = child.id();
    wait_for(&sock);
    let mut client = BlockingClient::connect(&sock);
    client.request(r#"{"cmd":"subscribe","streams":["motion"]}"#);
    let reader = std::thread::spawn(move || while client.next().is_some() {});
    std::thread::sleep(Duration::from_secs(2));
    let (c0, t0) = (task_times(pid), Instant::now());
    std::thread::sleep(Duration::from_secs_f64(seconds));
    let (c1, t1) = (task_times(pid), Instant::now());
    let rss = proc_field(pid, "status", "VmRSS:").unwrap_or(0);
    let hwm = proc_field(pid, "status", "VmHWM:").unwrap_or(0);
    unsafe { libc::kill(pid as i32, libc::SIGTERM) };
    let _ = child.wait();
    let _ = reader.join();
    let wall = t1.duration_since(t0).as_secs_f64();
    let (total, threads) = cpu_between(&c0, &c1);
    Live {
        cpu: total / wall * 100.0,
        threads: threads
            .into_iter()
            .map(|(n, s)| (n, s / wall * 100.0))
            .collect(),
        rss,
        hwm,
    }
}

/// Thread CPU (µs) of one `motion::aggregate` call on `n` synthetic vectors (a coherent
/// motion with noise over a 320x240 grid, one in eight an outlier), median of batches.
fn aggregate_us(agg: &str, n: usize) -> f64 {
    use camscroll::motion::{self, Aggregate, FeatureVector};
    let method: Aggregate = serde_json::from_value(json!(agg)).unwrap();
    let rules = camscroll::tracker::TrackerParams::default().rules();
    let mut state = 12345u64;
    let mut rand = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 40) as f32 / (1u64 << 24) as f32 - 0.5
    };
    let side = (n as f32).sqrt().ceil() as usize;
    let features: Vec<FeatureVector> = (0..n)
        .map(|i| {
            let (x, y) = ((i % side) as f32, (i / side) as f32);
            let outlier = i % 8 == 7;
            FeatureVector {
                x: 10.0 + x * 300.0 / side as f32,
                y: 10.0 + y * 220.0 / side as f32,
                dx: if outlier {
                    8.0 * rand()
                } else {
                    2.0 + 0.05 * rand()
                },
                dy: if outlier {
                    8.0 * rand()
                } else {
                    -1.0 + 0.05 * rand()
                },
                fb_error: Some(0.01),
                good: true,
                weight: 1.0,
                prior: 1.0,
            }
        })
        .collect();
    let mut scratch = motion::Scratch::default();
    let reps = (20_000 / n).max(20);
    let mut batches: Vec<f64> = (0..9)
        .map(|_| {
            let t = thread_cpu();
            for _ in 0..reps {
                std::hint::black_box(motion::aggregate(
                    std::hint::black_box(&features),
                    method,
                    &rules,
                    (160.0, 120.0),
                    &mut scratch,
                ));
            }
            (thread_cpu() - t) / reps as f64 * 1e6
        })
        .collect();
    batches.sort_by(f64::total_cmp);
    batches[batches.len() / 2]
}

/// Whether a file descriptor of process `pid` points at `path`.
fn holds(pid: u32, path: &Path) -> bool {
    std::fs::read_dir(format!("/proc/{pid}/fd"))
        .unwrap()
        .filter_map(|e| std::fs::read_link(e.ok()?.path()).ok())
        .any(|target| target == path)
}

/// Polls `cond` every 5 ms for at most 10 s (a hang bound); how long it took.
fn time_until(mut cond: impl FnMut() -> bool) -> Duration {
    let t0 = Instant::now();
    while !cond() {
        assert!(t0.elapsed() < Duration::from_secs(10), "never happened");
        std::thread::sleep(Duration::from_millis(5));
    }
    t0.elapsed()
}

/// The camera on demand, with a real-time replay standing in for the camera.
struct OnDemand {
    /// CPU of the idle daemon (no consumer, the source closed), % of one core.
    idle_cpu: f64,
    /// Its threads' wakeups per second meanwhile.
    idle_wakeups: f64,
    /// Subscription to the first `motion` line, and to the first `tracking` one, ms.
    first_motion_ms: Vec<f64>,
    first_tracking_ms: Vec<f64>,
    /// The subscriber gone to the source closed, ms.
    closed_ms: Vec<f64>,
}

/// `camscroll run --realtime --loop --replay CLIP` with source.idle_close_s at 1 s: its CPU
/// (/proc/PID/stat utime + stime) over `seconds` with nobody subscribed and the clip closed,
/// then `subs` subscriptions, one at a time, each timed to its first motion, and its end to
/// the clip closed again.
fn on_demand(clip: &Path, seconds: f64, subs: usize) -> OnDemand {
    let dir = tempfile::tempdir().unwrap();
    // A private copy: the descriptor checked is this daemon's only.
    let file = dir.path().join("clip.y4m");
    std::fs::copy(clip, &file).unwrap();
    let sock = dir.path().join("demand.sock");
    let mut daemon = Process::spawn(
        Command::new(env!("CARGO_BIN_EXE_camscroll"))
            .args(["run", "--realtime", "--loop", "--replay"])
            .arg(&file)
            .arg("--socket")
            .arg(&sock)
            .args(["--set", "source.idle_close_s=1"])
            .stderr(Stdio::null()),
    );
    let pid = daemon.child().id();
    wait_for(&sock);
    time_until(|| !holds(pid, &file));
    std::thread::sleep(Duration::from_secs(1));
    let (c0, w0, t0) = (cpu_seconds(pid), switches(pid), Instant::now());
    std::thread::sleep(Duration::from_secs_f64(seconds));
    let (c1, w1, t1) = (cpu_seconds(pid), switches(pid), Instant::now());
    assert!(!holds(pid, &file), "the source was opened with no consumer");
    let span = t1.duration_since(t0).as_secs_f64();
    let mut d = OnDemand {
        idle_cpu: (c1 - c0) / span * 100.0,
        idle_wakeups: w1.saturating_sub(w0) as f64 / span,
        first_motion_ms: Vec::new(),
        first_tracking_ms: Vec::new(),
        closed_ms: Vec::new(),
    };
    for _ in 0..subs {
        let mut c = BlockingClient::connect(&sock);
        c.next_of("hello");
        let t0 = Instant::now();
        c.request(r#"{"cmd":"subscribe","streams":["motion"]}"#);
        c.next_of("motion");
        d.first_motion_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        c.next_where("tracking", |m| {
            m["type"] == "motion" && m["state"] == "tracking"
        });
        d.first_tracking_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        drop(c);
        d.closed_ms
            .push(time_until(|| !holds(pid, &file)).as_secs_f64() * 1e3);
    }
    daemon.signal(libc::SIGTERM);
    assert!(daemon.wait_exit(Duration::from_secs(10)).success());
    d
}

/// Prints (and adds to `report`) the figures of [`on_demand`].
fn on_demand_figures(seconds: f64, report: &mut Value) {
    println!(
        "\n### The camera on demand (640x480 replayed in real time at 30 fps standing in for the camera, source.idle_close_s 1)\n"
    );
    let (clip640, _) = perf_clip(640, 480);
    let subs = 10;
    let mut d = on_demand(&clip640, seconds, subs);
    println!(
        "Idle daemon (no consumer, the source closed), over {seconds:.0} s: {:.3} % of one core (target < 0.1 %), {:.1} thread wakeups/s\n",
        d.idle_cpu, d.idle_wakeups
    );
    println!("| {subs} subscriptions, one at a time | median ms | max ms |");
    println!("|---|---|---|");
    let mut rows = json!({});
    for (what, key, xs) in [
        (
            "subscribe -> first `motion` line",
            "first_motion_ms",
            &mut d.first_motion_ms,
        ),
        (
            "subscribe -> first `tracking` motion",
            "first_tracking_ms",
            &mut d.first_tracking_ms,
        ),
        (
            "last subscriber gone -> source closed",
            "closed_ms",
            &mut d.closed_ms,
        ),
    ] {
        xs.sort_by(f64::total_cmp);
        let (p50, max) = (percentile(xs, 0.5), xs[xs.len() - 1]);
        println!("| {what} | {p50:.0} | {max:.0} |");
        rows[key] = json!({"p50": p50, "max": max});
    }
    rows["idle_cpu_percent"] = json!(d.idle_cpu);
    rows["idle_wakeups_per_s"] = json!(d.idle_wakeups);
    rows["idle_seconds"] = json!(seconds);
    report["on_demand"] = rows;
}

/// RSS (kB) of `camscroll replay --loop` after 1 000 and after 10 000 frames.
fn rss_growth(clip: &Path) -> (u64, u64) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_camscroll"))
        .args(["replay", "--loop"])
        .arg(clip)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let pid = child.id();
    let mut frames = 0u64;
    let (mut at_1k, mut at_10k) = (0, 0);
    for line in BufReader::new(child.stdout.take().unwrap()).lines() {
        if line.unwrap().starts_with("{\"type\":\"motion\"") {
            frames += 1;
            if frames == 1_000 {
                at_1k = proc_field(pid, "status", "VmRSS:").unwrap_or(0);
            }
            if frames == 10_000 {
                at_10k = proc_field(pid, "status", "VmRSS:").unwrap_or(0);
                break;
            }
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    (at_1k, at_10k)
}

/// Prints (and adds to `report`) replay speed with and without a client that never reads,
/// and SIGTERM-to-exit time with one.
fn stuck_client_figures(quick: bool, report: &mut Value) {
    println!(
        "\n### A client that never reads (128x96 clip of 2633 frames at full speed, client queue 64)\n"
    );
    let (without, with, most) = stuck_client_speed(if quick { 1 } else { 3 });
    println!("| frames/s without it | frames/s with it | ratio | most lines queued |");
    println!("|---|---|---|---|");
    println!(
        "| {without:.0} | {with:.0} | {:.2} | {most} |",
        with / without
    );
    report["stuck_client"] = json!({"fps_without": without, "fps_with": with, "ratio": with / without, "most_queued": most});
    let rect = root().join("fixtures/rectangle.y4m");
    let mut exits: Vec<f64> = (0..if quick { 1 } else { 5 })
        .map(|_| sigterm_to_exit_ms(&rect))
        .collect();
    exits.sort_by(f64::total_cmp);
    let exit_ms = percentile(&exits, 0.5);
    println!(
        "\nSIGTERM to exit with that client connected (`camscroll run`, full speed): {exit_ms:.0} ms (median of {})",
        exits.len()
    );
    report["sigterm_to_exit_ms"] = json!(exit_ms);
}

/// Prints (and adds to `report`) the tracker's CPU per frame by feature count, and one
/// aggregate call's on synthetic vectors.
fn feature_figures(extra: &[String], report: &mut Value) {
    println!(
        "\n### CPU by feature count (640x480; tracker.process, median thread CPU per frame; '÷ 40 features': over a tracker at 40 features run frame by frame beside it, so that both see the same load; one aggregate call on synthetic vectors)\n"
    );
    println!(
        "| features | similarity: tracker ms | ÷ 40 features | aggregate µs | consensus: tracker ms | ÷ 40 features | aggregate µs |"
    );
    println!("|---|---|---|---|---|---|---|");
    let (path, _) = perf_clip(640, 480);
    let frames = read_frames(&path);
    let mut at = std::collections::HashMap::new();
    let mut refused = Vec::new();
    for n in [20, 40, 80, 160, 320] {
        let mut row = format!("| {n} |");
        for agg in ["similarity", "consensus"] {
            let us = aggregate_us(agg, n);
            report["features"][agg][n.to_string()]["aggregate_us"] = json!(us);
            at.insert((agg, n, "aggregate"), us);
            let mut sets = vec![
                format!("tracker.aggregate={agg}"),
                format!("tracker.features={n}"),
            ];
            sets.extend(extra.iter().cloned());
            // Settings the validation refuses (with --set, or a tighter bound) are a row's
            // note, not a panic.
            let overrides = camscroll::config::Overrides {
                set: sets.clone(),
                ..Default::default()
            };
            if let Err(e) = camscroll::config::from_str("", "perf --set", &overrides) {
                row += &format!(" refused | – | {us:.1} |");
                refused.push(format!("{n} features, {agg}: {e}"));
                continue;
            }
            let mut forty = sets.clone();
            forty[1] = "tracker.features=40".to_string();
            let (p50, p50_40) = paired_p50(&frames, (&sets, &forty), &path);
            let ratio = p50 / p50_40;
            row += &format!(" {p50:.3} | {ratio:.2}x | {us:.1} |");
            report["features"][agg][n.to_string()]["tracker_ms"] = json!(p50);
            report["features"][agg][n.to_string()]["tracker_over_40"] = json!(ratio);
            at.insert((agg, n, "tracker"), ratio);
        }
        println!("{row}");
    }
    for why in &refused {
        println!("\nrefused: {why}");
    }
    for agg in ["similarity", "consensus"] {
        let alone = at[&(agg, 320, "aggregate")] / at[&(agg, 40, "aggregate")];
        let tracker = at.get(&(agg, 320, "tracker")).copied();
        let text = tracker.map_or("–".to_string(), |t| format!("{t:.2}x"));
        println!(
            "\n{agg}: the tracker at 320 features costs {text} its CPU at 40 (issue 18: at most 4x); the aggregate at 320, {alone:.2}x at 40"
        );
        report["features"][agg]["tracker_320_over_40"] = json!(tracker);
        report["features"][agg]["aggregate_320_over_40"] = json!(alone);
    }
}

/// Prints (and adds to `report`) whole-process and per-thread CPU per frame of `camscroll
/// replay` on 4:2:0 clips up to 1920x1080.
fn replay_cpu_figures(extra: &[String], report: &mut Value) {
    println!(
        "\n### CPU per frame of `camscroll replay --loop` (4:2:0 clips, full speed; frames 100-500; the threads' schedstat)\n"
    );
    println!("| clip | process ms/frame | vs 640x480 | by thread (ms/frame) |");
    println!("|---|---|---|---|");
    let mut base = None;
    for (w, h) in [(320, 240), (640, 480), (1280, 720), (1920, 1080)] {
        let (path, _) = clip_in(w, h, PixelFormat::Yuv420p);
        let (total, threads) = replay_cpu(&path, extra, 100, 400);
        if w == 640 {
            base = Some(total);
        }
        let vs = base.map_or("".into(), |b| format!("{:.2}x", total / b));
        println!(
            "| {w}x{h} | {total:.3} | {vs} | {} |",
            threads_text(&threads, 1.0, 3)
        );
        report["replay_cpu"][format!("{w}x{h}")] =
            json!({"ms_per_frame": total, "threads": threads});
    }
}

/// Prints (and adds to `report`) the CPU and memory of the daemon replaying in real time with
/// one client.
fn live_figures(cpu_secs: f64, report: &mut Value) {
    println!(
        "\n### The daemon replaying in real time at 30 fps, one client reading `motion` ({cpu_secs:.0} s; the threads' schedstat)\n"
    );
    println!("| clip | CPU (% of one core) | by thread (%) | RSS | peak RSS |");
    println!("|---|---|---|---|---|");
    for (w, h) in [(640, 480), (1280, 720), (1920, 1080)] {
        let (clip, _) = clip_in(w, h, PixelFormat::Yuv420p);
        let live = live_cpu(&clip, cpu_secs);
        println!(
            "| {w}x{h} | {:.2} % | {} | {:.1} MB | {:.1} MB |",
            live.cpu,
            threads_text(&live.threads, 1.0, 2),
            live.rss as f64 / 1024.0,
            live.hwm as f64 / 1024.0
        );
        report["realtime"][format!("{w}x{h}")] = json!({"cpu_percent": live.cpu, "threads": live.threads, "rss_kb": live.rss, "peak_rss_kb": live.hwm, "seconds": cpu_secs});
    }
}

/// Issue 12's per-frame budget of the flow worker's compute: (clip width, median ms), and
/// the p99 for all.
const BUDGET: [(u32, f64); 2] = [(320, 1.0), (640, 1.4)];
const BUDGET_P99: f64 = 2.0;

/// The compute table: each clip and estimator, to the estimate and the whole frame; the frames
/// that select features anew; the budget. Returns (width, estimator) -> (whole median, module
/// error, direction error, vector error).
fn compute_figures(
    extra: &[String],
    report: &mut Value,
) -> std::collections::HashMap<(u32, &'static str), (f64, f64, f64, f64)> {
    println!("### Flow worker compute per frame (tracker.process, 3 passes over 200 frames)\n");
    println!(
        "Thread CPU per frame, ms. *To the estimate*: `Tracker::process`, what the frame's \
         motion line waits for. *Whole frame*: also `Tracker::prepare_next`, the features \
         selected anew for the next frame, which the flow worker does after sending the \
         frame's messages (the CPU a frame costs).\n"
    );
    println!(
        "| clip | estimator | to the estimate: median ms | p99 ms | whole frame: median ms | p99 ms | module error | direction error (rad) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut ours = std::collections::HashMap::new();
    let (mut reselections, mut budget) = (Vec::new(), Vec::new());
    for (w, h) in [(320, 240), (640, 480), (1280, 720)] {
        let (path, truth) = perf_clip(w, h);
        let frames = read_frames(&path);
        let measure = |set: &[String]| {
            let mut sets = set.to_vec();
            sets.extend(extra.iter().cloned());
            let t = tracker_times(&frames, &sets, &path);
            let (m, d, e) = accuracy(&t.motion, &truth);
            (t, m, d, e)
        };
        let mut rows = vec![];
        for agg in ["similarity", "consensus", "mean"] {
            let (t, m, d, e) = measure(&[format!("tracker.aggregate={agg}")]);
            if agg == "similarity" {
                reselections.push(format!(
                    "| {w}x{h} | {} of {} | {:.3} | {:.3} | {:.3} |",
                    t.reselect.0,
                    3 * frames.len(),
                    t.reselect.1,
                    t.reselect.2,
                    t.others_p50
                ));
                if let Some(&(_, median)) = BUDGET.iter().find(|b| b.0 == w) {
                    budget.push(budget_row(w, h, median, &t));
                }
            }
            ours.insert((w, agg), (t.whole_p50, m, d, e));
            rows.push((agg.to_string(), agg.to_string(), t, m, d));
        }
        if w > 320 {
            // What reduced-resolution tracking costs in accuracy: the same clip at the widest
            // tracking size the cost bounds allow (640: full size at 640x480).
            let (t, m, d, _) = measure(&[
                "tracker.max_width=640".to_string(),
                "tracker.detect_level=2".to_string(),
            ]);
            let label = "consensus, tracked 640 wide".to_string();
            rows.push((label, "consensus_full_resolution".to_string(), t, m, d));
        }
        for (label, key, t, m, d) in rows {
            println!(
                "| {w}x{h} | {label} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} % | {d:.5} |",
                t.p50,
                t.p99,
                t.whole_p50,
                t.whole_p99,
                m * 100.0
            );
            report["compute"][format!("{w}x{h}")][key] = json!({"p50_ms": t.p50, "p99_ms": t.p99,
                "whole_p50_ms": t.whole_p50, "whole_p99_ms": t.whole_p99,
                "module_error": m, "direction_error": d});
        }
    }
    println!("\nThe frames that select features anew (similarity; thread CPU, ms):\n");
    println!(
        "| clip | frames | their median to the estimate | their median whole | the others' median |"
    );
    println!("|---|---|---|---|---|");
    for row in &reselections {
        println!("{row}");
    }
    println!(
        "\nIssue 12's budget (similarity), read as the time from a frame to its motion line \
         (to the estimate) and, beside it, as the CPU of the whole frame:\n"
    );
    println!("| clip | budget | to the estimate | whole frame |");
    println!("|---|---|---|---|");
    for row in &budget {
        println!("{row}");
    }
    ours
}

/// The budget's rows for a `w` x `h` clip whose median budget is `median`.
fn budget_row(w: u32, h: u32, median: f64, t: &Times) -> String {
    let mark = |v: f64, limit: f64| format!("{v:.3} {}", if v <= limit { "✓" } else { "✗" });
    format!(
        "| {w}x{h} | median ≤ {median} ms | {} | {} |\n| {w}x{h} | p99 ≤ {BUDGET_P99} ms | {} | {} |",
        mark(t.p50, median),
        mark(t.whole_p50, median),
        mark(t.p99, BUDGET_P99),
        mark(t.whole_p99, BUDGET_P99)
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    // Extra settings for experiments: cargo bench --bench perf -- --set tracker.window=21
    let extra: Vec<String> = args
        .windows(2)
        .filter(|w| w[0] == "--set")
        .map(|w| w[1].clone())
        .collect();
    let cpu_secs = if quick { 10.0 } else { 60.0 };
    let mut report = json!({});
    if args.iter().any(|a| a == "--fanout-only") {
        // cargo bench --bench perf -- --fanout-only [--quick]: the fan-out table alone.
        fanout::figures(&perf_clip(320, 240).0, quick, &mut report);
        return;
    }
    if args.iter().any(|a| a == "--cost-only") {
        // cargo bench --bench perf -- --cost-only [--quick] [--no-features]: features, replay
        // CPU, live CPU.
        if !args.iter().any(|a| a == "--no-features") {
            feature_figures(&extra, &mut report);
        }
        replay_cpu_figures(&extra, &mut report);
        live_figures(cpu_secs, &mut report);
        return;
    }
    if args.iter().any(|a| a == "--on-demand-only") {
        // cargo bench --bench perf -- --on-demand-only [--quick]: that section alone.
        on_demand_figures(cpu_secs, &mut report);
        return;
    }

    let ours = compute_figures(&extra, &mut report);

    if args.iter().any(|a| a == "--compute-only") {
        return;
    }
    feature_figures(&extra, &mut report);
    replay_cpu_figures(&extra, &mut report);
    println!(
        "\n### End to end: `camscroll replay CLIP > /dev/null` (the binary, JSON lines written)\n"
    );
    println!("| clip | frames/s |");
    println!("|---|---|");
    for (w, h) in [(320, 240), (640, 480), (1280, 720)] {
        let (path, _) = perf_clip(w, h);
        let t = Instant::now();
        let status = Command::new(env!("CARGO_BIN_EXE_camscroll"))
            .arg("replay")
            .arg(&path)
            .args(extra.iter().flat_map(|e| ["--set", e.as_str()]))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .unwrap();
        assert!(status.success());
        let fps = FRAMES as f64 / t.elapsed().as_secs_f64();
        println!("| {w}x{h} | {fps:.0} |");
        report["replay_fps"][format!("{w}x{h}")] = json!(fps);
    }

    println!(
        "\n### Side by side with OpenCV-Python (crates/camscroll-testkit/data/lk_track.py, lk_track style), same clips\n"
    );
    match python_env() {
        Some(python) => {
            println!(
                "| clip | Python parameters | Python median ms | camscroll median ms | speed-up | Python error: vector (px/frame) / module / direction (rad) | camscroll error: vector / module / direction |"
            );
            println!("|---|---|---|---|---|---|---|");
            for params in ["paper", "sample"] {
                for (w, h) in [(320, 240), (640, 480)] {
                    let (path, truth) = perf_clip(w, h);
                    if let Some(PythonRun {
                        p50_ms: p50,
                        motion,
                        tracks,
                    }) = python_run(&python, &path, params)
                    {
                        let (pm, pd, pe) = accuracy(&motion, &truth);
                        let (c50, cm, cd, ce) = ours[&(w, "consensus")];
                        println!(
                            "| {w}x{h} | {params} ({tracks} tracks) | {p50:.3} | {c50:.3} | {:.1}x | {pe:.4} / {:.2} % / {pd:.5} | {ce:.4} / {:.2} % / {cd:.5} |",
                            p50 / c50,
                            pm * 100.0,
                            cm * 100.0
                        );
                        report["python"][params][format!("{w}x{h}")] = json!({"p50_ms": p50, "speedup": p50 / c50, "vector_error": pe, "module_error": pm, "direction_error": pd, "tracks": tracks, "camscroll_vector_error": ce});
                    }
                }
            }
        }
        None => println!("(skipped: no Python reference)"),
    }

    let (clip320, _) = perf_clip(320, 240);
    fanout::figures(&clip320, quick, &mut report);

    stuck_client_figures(quick, &mut report);

    live_figures(cpu_secs, &mut report);

    on_demand_figures(cpu_secs, &mut report);

    let (r1k, r10k) = rss_growth(&clip320);
    println!("\n### Memory over time (`camscroll replay --loop`, 320x240)\n");
    println!("| RSS after 1 000 frames | RSS after 10 000 frames | growth |");
    println!("|---|---|---|");
    println!("| {r1k} kB | {r10k} kB | {} kB |", r10k as i64 - r1k as i64);
    report["rss_growth"] = json!({"after_1000_kb": r1k, "after_10000_kb": r10k});

    let machine = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_default();
    println!(
        "\nMachine: {machine}, {} cores",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(0)
    );
    report["machine"] = json!(machine);
    let out = cache().join("perf.json");
    std::fs::write(&out, serde_json::to_string_pretty(&report).unwrap()).unwrap();
    println!("Figures also written to {}", out.display());
}
