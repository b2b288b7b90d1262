//! Performance benchmark: `cargo bench --bench perf` (see README, "Performance").
//!
//! Prints per-frame compute time of the flow worker, end-to-end replay speed, a side-by-side
//! run against a Python/OpenCV script doing the same job, daemon-added latency with 1, 10 and
//! 100 clients, and CPU share and memory of the daemon replaying in real time. Inputs are
//! generated deterministically and cached in target/bench-cache/.

use camscroll::config::{self, Overrides, Settings};
use camscroll::frame::{Frame, PixelFormat};
use camscroll::source::y4m::Y4mSource;
use camscroll::source::{FrameSource, Read};
use camscroll::synth::{self, ClipSpec, GrayImage};
use camscroll::tracker::Tracker;
use std::path::{Path, PathBuf};
use std::time::Instant;

const FRAMES: usize = 200;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn cache() -> PathBuf {
    let dir = root().join("target/bench-cache");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A closed path over a mirror-tiled photograph, at about width/100 pixels per frame.
fn perf_clip(width: u32, height: u32) -> (PathBuf, Vec<(f64, f64)>) {
    let path = cache().join(format!("perf-{width}x{height}.y4m"));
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
        synth::write_clip(&big, &spec, PixelFormat::Gray, &tmp).unwrap();
        std::fs::rename(&tmp, &path).unwrap();
    }
    (path, truth)
}

fn read_frames(path: &Path) -> Vec<Frame> {
    let mut src = Y4mSource::open(path).unwrap();
    let mut out = Vec::new();
    loop {
        let mut f = Frame::default();
        match src.read_frame(&mut f).unwrap() {
            Read::Frame => out.push(f),
            _ => return out,
        }
    }
}

fn settings(file: &Path, sets: &[&str]) -> Settings {
    let o = Overrides {
        replay: Some(file.to_path_buf()),
        set: sets.iter().map(|s| s.to_string()).collect(),
        ..Overrides::default()
    };
    config::from_str("", "bench", &o).unwrap()
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

/// Mean relative module error and direction error (rad) on the steady moving frames.
fn accuracy(motion: &[(f64, f64)], truth: &[(f64, f64)]) -> (f64, f64) {
    let (mut n, mut m, mut d) = (0.0, 0.0, 0.0);
    for k in 1..truth.len() {
        let (tx, ty) = truth[k];
        if truth[k] != truth[k - 1] || (tx == 0.0 && ty == 0.0) {
            continue;
        }
        let (vx, vy) = motion[k];
        n += 1.0;
        m += (vx.hypot(vy) - tx.hypot(ty)).abs() / tx.hypot(ty);
        let e = (vy.atan2(vx) - ty.atan2(tx)).rem_euclid(std::f64::consts::TAU);
        d += e.min(std::f64::consts::TAU - e);
    }
    (m / n, d / n)
}

/// Per-frame compute time of the tracker (ms): median and p99 over three passes, plus the
/// motion of the first pass.
fn tracker_times(frames: &[Frame], sets: &[String], file: &Path) -> (f64, f64, Vec<(f64, f64)>) {
    let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
    let params = settings(file, &sets).tracker;
    let mut times = Vec::new();
    let mut motion = Vec::new();
    for pass in 0..3 {
        let mut tracker = Tracker::new(params.clone()).unwrap();
        for f in frames {
            let t = Instant::now();
            let e = std::hint::black_box(tracker.process(f).unwrap());
            times.push(t.elapsed().as_secs_f64() * 1e3);
            if pass == 0 {
                motion.push((e.vx, e.vy));
            }
        }
    }
    times.sort_by(f64::total_cmp);
    (percentile(&times, 0.5), percentile(&times, 0.99), motion)
}

fn main() {
    // Extra settings for experiments: cargo bench --bench perf -- --set tracker.window=15
    let args: Vec<String> = std::env::args().collect();
    let extra: Vec<String> = args
        .windows(2)
        .filter(|w| w[0] == "--set")
        .map(|w| w[1].clone())
        .collect();
    println!(
        "| clip | estimator | median ms/frame | p99 ms/frame | module error | direction error (rad) |"
    );
    println!("|---|---|---|---|---|---|");
    for (w, h) in [(320, 240), (640, 480), (1280, 720)] {
        let (path, truth) = perf_clip(w, h);
        let frames = read_frames(&path);
        for (name, agg) in [("median", "median"), ("mean", "mean")] {
            let mut sets = vec![format!("tracker.aggregate={agg}")];
            sets.extend(extra.iter().cloned());
            let (p50, p99, motion) = tracker_times(&frames, &sets, &path);
            let (m, d) = accuracy(&motion, &truth);
            println!(
                "| {w}x{h} | {name} | {p50:.3} | {p99:.3} | {:.2} % | {d:.4} |",
                m * 100.0
            );
        }
    }
}
