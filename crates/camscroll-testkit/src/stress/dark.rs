//! The dark rest table of the stress benchmark (issue 26, "test at the floor"): a still camera
//! in the dark, the frame's luma divided by 8, 16 or 32 (a sensor's gain turned down, or a
//! night room), plus independent uniform noise of ±4, ±8 or ±16 grey levels per frame, five
//! seeds of 20 s each; and every estimator on pure noise (no image at all). Nothing may scroll.
//!
//! The clips are made on the fly (600 frames each, deleted after: they are cheap to make and
//! 46 MB each), through the production pipeline with the defaults (the auto-pause on) and with
//! the auto-pause off (every frame `tracking` with motion scrolls), and through
//! crates/camscroll-testkit/data/lk_track.py beside (its motion summed: it has no notion of `lost`).

use super::{Condition, Track, lk_track_motion, measure, render};
use crate::cases::write_y4m;
use crate::support::root;
use camscroll::synth::Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Frames per clip: 20 s at 30 fps.
pub const FRAMES: usize = 600;
/// Seeds per case.
pub const SEEDS: u64 = 5;
/// The luma divisors and the noise amplitudes of the dark rest cases.
pub const DIVISORS: [u32; 3] = [8, 16, 32];
pub const NOISE: [f64; 3] = [4.0, 8.0, 16.0];
/// Pure noise: no image, the noise about a black level of this many grey levels.
pub const BLACK: f64 = 16.0;
/// The estimators tried on pure noise (`tracker.aggregate`).
pub const ESTIMATORS: [&str; 5] = ["similarity", "affine", "consensus", "median", "mean"];

/// One case's figures over its seeds.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct DarkRow {
    /// "luma/16, ±8" or "pure noise ±8, consensus".
    pub case: String,
    pub estimator: String,
    /// Page px scrolled over each seed's clip (summed |delta|), with the defaults.
    pub scrolled: Vec<f64>,
    /// The same with the auto-pause off.
    pub scrolled_no_pause: Vec<f64>,
    /// Frames reported `tracking` with motion (non-zero), over all seeds (auto-pause off).
    pub tracking_moving: usize,
    /// Frames reported `lost` (auto-pause off), over all seeds.
    pub lost: usize,
    pub frames: usize,
    /// lk_track.py: the length of its summed motion over each clip (px).
    pub lk_track: Vec<f64>,
}

/// Frames of a still camera looking at the stress clips' coffee photo in the dark (`divisor`;
/// 0: no image, pure noise about [`BLACK`]) with uniform noise of `noise` grey levels.
fn frames(clean: &[u8], divisor: u32, noise: f64, seed: u64) -> Vec<Vec<u8>> {
    let mut rng = Rng::new(0xda12 ^ seed ^ (u64::from(divisor) << 8) ^ ((noise as u64) << 16));
    (0..FRAMES)
        .map(|_| {
            clean
                .iter()
                .map(|&v| {
                    let level = if divisor == 0 {
                        BLACK
                    } else {
                        f64::from(v) / f64::from(divisor)
                    };
                    let n = noise * (2.0 * rng.uniform() - 1.0);
                    (level + n).round().clamp(0.0, 255.0) as u8
                })
                .collect()
        })
        .collect()
}

/// The still frame the dark cases divide: the stress generator's coffee at rest, no noise.
fn clean_frame() -> (u32, u32, Vec<u8>) {
    let mut c = Condition::base("dark", "dark", 1);
    c.frames = 1;
    c.noise = Track::constant(0.0);
    c.jpeg = 100;
    c.camera = super::Camera::new(&[(1, 0.0, 0.0)], 1.0);
    (c.width, c.height, render(&c).remove(0))
}

/// Measures one case (`divisor`, `noise`) with `estimator` over the seeds.
fn case(
    clean: &(u32, u32, Vec<u8>),
    (divisor, noise): (u32, f64),
    estimator: &str,
    extra: &[String],
) -> DarkRow {
    let dir = root().join("target/bench-cache/stress/dark");
    std::fs::create_dir_all(&dir).unwrap();
    let python = super::python_env();
    let mut row = DarkRow {
        case: if divisor == 0 {
            format!("pure noise ±{noise}")
        } else {
            format!("luma/{divisor}, ±{noise}")
        },
        estimator: estimator.into(),
        ..DarkRow::default()
    };
    for seed in 0..SEEDS {
        let clip = dir.join(format!("dark-{divisor}-{noise}-{seed}.y4m"));
        let f = frames(&clean.2, divisor, noise, seed);
        let refs: Vec<&[u8]> = f.iter().map(Vec::as_slice).collect();
        write_y4m(&clip, clean.0, clean.1, &refs);
        let mut sets = vec![format!("tracker.aggregate={estimator}")];
        sets.extend_from_slice(extra);
        let sum = |r: &super::Reported| -> f64 {
            r.scroll.iter().flatten().map(|d| d.0.hypot(d.1)).sum()
        };
        row.scrolled.push(sum(&measure(&clip, true, &sets)));
        let r = measure(&clip, false, &sets);
        row.scrolled_no_pause.push(sum(&r));
        row.frames += r.motion.len();
        row.lost += r.state.iter().filter(|s| *s == "lost").count();
        row.tracking_moving += (r.state.iter().zip(&r.motion))
            .filter(|(s, m)| *s == "tracking" && (m.0 != 0.0 || m.1 != 0.0))
            .count();
        if let Some(motion) = python
            .as_ref()
            .and_then(|p| lk_track_motion(p, &clip, "median"))
        {
            let (x, y) = motion
                .iter()
                .fold((0.0, 0.0), |a, m| (a.0 + m.0, a.1 + m.1));
            row.lk_track.push(x.hypot(y));
        }
        let _ = std::fs::remove_file(&clip);
    }
    row
}

/// Every dark case with the default estimator, then (if `every`) every estimator on pure
/// noise (and on luma/32 ±8); `extra` settings after.
pub fn run(extra: &[String], every: bool) -> Vec<DarkRow> {
    let clean = clean_frame();
    let mut rows = Vec::new();
    for divisor in DIVISORS {
        for noise in NOISE {
            eprintln!("stress: dark rest luma/{divisor} ±{noise}");
            rows.push(case(&clean, (divisor, noise), "similarity", extra));
        }
    }
    for estimator in ESTIMATORS.into_iter().filter(|_| every) {
        for (divisor, noise) in [(0, 8.0), (0, 16.0), (32, 8.0)] {
            if divisor != 0 && estimator == "similarity" {
                continue;
            }
            eprintln!("stress: dark rest {divisor} ±{noise}, {estimator}");
            rows.push(case(&clean, (divisor, noise), estimator, extra));
        }
    }
    rows
}

fn list(v: &[f64]) -> String {
    if v.is_empty() {
        return "n/a".into();
    }
    v.iter()
        .map(|x| format!("{:.1}", x + 0.0))
        .collect::<Vec<_>>()
        .join(" · ")
}

/// The markdown table of `rows`.
pub fn table(rows: &[DarkRow]) -> String {
    let mut md = String::from(
        "| case | estimator | scrolled per seed, defaults (px; < 1 in total) | auto-pause off (px) | frames tracking with motion | frames lost | lk_track: its summed motion per seed (px) |\n|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let worst = r
            .scrolled
            .iter()
            .chain(&r.scrolled_no_pause)
            .fold(0.0f64, |a, &b| a.max(b));
        md.push_str(&format!(
            "| {} | {} | {}{} | {} | {} of {} | {} | {} |\n",
            r.case,
            r.estimator,
            list(&r.scrolled),
            super::mark(worst < 1.0),
            list(&r.scrolled_no_pause),
            r.tracking_moving,
            r.frames,
            r.lost,
            list(&r.lk_track),
        ));
    }
    md
}

/// Writes stress-dark.{md,json} into `out`.
pub fn write(out: &Path, rows: &[DarkRow], md: &str) {
    std::fs::create_dir_all(out).unwrap();
    std::fs::write(out.join("stress-dark.md"), md).unwrap();
    let json = serde_json::json!({"frames": FRAMES, "seeds": SEEDS, "rows": rows});
    std::fs::write(
        out.join("stress-dark.json"),
        serde_json::to_string_pretty(&json).unwrap() + "\n",
    )
    .unwrap();
}
