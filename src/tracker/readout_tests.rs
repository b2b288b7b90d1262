//! The rolling readout end to end (issue 12): frames of a photograph read row by row while
//! the camera pans (a rolling shutter of 0.9 frame), through the real tracker (OpenCV), the
//! readout estimated from the starts and stops and each frame's motion corrected.

use super::*;
use crate::motion::ReadoutSetting;
use crate::synth::GrayImage;
use std::path::Path;
use std::time::Duration;

const W: u32 = 320;
const H: u32 = 240;
const READOUT: f64 = 0.9;

/// The camera's position over the photograph at time `t` (frames): rests and constant-velocity
/// moves (pixels per frame), starting and stopping between frames.
fn position(t: f64) -> (f64, f64) {
    const MOVES: [(f64, f64); 5] = [(0.0, 5.0), (6.0, 0.0), (0.0, -5.0), (3.0, 4.0), (0.0, 5.0)];
    let (mut p, mut start) = ((100.0, 40.0), 5.3);
    for (vx, vy) in MOVES {
        let run = (t - start).clamp(0.0, 14.0);
        p = (p.0 + vx * run, p.1 + vy * run);
        start += 20.0;
    }
    p
}

/// Frame `k`: row `y` shows the photograph where the camera was at its own time,
/// `k + READOUT ((y + 0.5) / H - 0.5)`.
fn frame(photo: &GrayImage, k: usize) -> Frame {
    let mut luma = Vec::with_capacity((W * H) as usize);
    for y in 0..H {
        let t = k as f64 + READOUT * ((f64::from(y) + 0.5) / f64::from(H) - 0.5);
        let (px, py) = position(t);
        for x in 0..W {
            let v = photo.sample(px + f64::from(x), py + f64::from(y));
            luma.push(v.round().clamp(0.0, 255.0) as u8);
        }
    }
    Frame {
        seq: k as u64,
        timestamp: Duration::from_secs_f64(k as f64 / 30.0),
        width: W,
        height: H,
        luma,
    }
}

/// The tracker's mean relative error of the device motion over the last move's steady frames
/// (the truth: the camera's motion between the frames' centre rows), and its readout.
fn last_move_error(frames: &[Frame], readout_ms: ReadoutSetting) -> (f64, f64) {
    let params = TrackerParams {
        readout_ms,
        ..TrackerParams::default()
    };
    let mut tracker = Tracker::new(params).unwrap();
    let mut errors = Vec::new();
    for (k, f) in frames.iter().enumerate() {
        let e = tracker.process(f).unwrap();
        // The last move: frames 85.3 to 99.3; steady from 87 to 98.
        if (87..=98).contains(&k) {
            assert!(e.reliable() && !e.glitch, "frame {k}: {e:?}");
            let t = k as f64 + READOUT * (0.5 / f64::from(H));
            let (a, b) = (position(t - 1.0), position(t));
            let truth = (b.0 - a.0).hypot(b.1 - a.1);
            errors.push((e.vx.hypot(e.vy) - truth).abs() / truth);
        }
    }
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    (mean, tracker.readout().rho())
}

#[test]
fn a_rolling_readout_is_estimated_and_taken_out_of_the_motion() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/photos/coffee.pgm");
    let photo = GrayImage::load_pgm(&path).unwrap().mirror_tiled(800, 700);
    let frames: Vec<Frame> = (0..104).map(|k| frame(&photo, k)).collect();
    let (off, rho_off) = last_move_error(&frames, ReadoutSetting::Millis(0.0));
    let (auto, rho) = last_move_error(&frames, ReadoutSetting::Auto);
    let (set, rho_set) = last_move_error(&frames, ReadoutSetting::Millis(30.0));
    eprintln!(
        "5 px/frame pan down, 0.9 readout: module error {:.3} % uncorrected, {:.3} % auto \
         (estimate {rho:.3}), {:.3} % set to 30 ms",
        100.0 * off,
        100.0 * auto,
        100.0 * set
    );
    // Uncorrected, the content moves up 5 / (1 + 0.9 * 5 / 240) = 4.91 rows a frame (its
    // later rows are read after the camera moved on): 1.8 % short.
    assert!(off > 0.015, "{off}");
    assert_eq!(rho_off, 0.0);
    assert!((rho - READOUT).abs() < 0.1, "{rho}");
    assert!((rho_set - READOUT).abs() < 1e-6, "{rho_set}");
    assert!(auto < 0.004 && set < 0.004, "{auto} {set}");
}
