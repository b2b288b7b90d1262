//! `camscroll calibrate`: measures the noise floor with the camera held still and proposes a
//! threshold; measures one deliberate sweep and proposes a scale so that it scrolls a given
//! distance. The analysis is pure ([`analyse`]); [`measure`] runs the production pipeline on
//! the configured source to feed it.

use crate::config::Settings;
use crate::daemon::DaemonError;
use crate::gesture::{GesturePipeline, ScrollParams, Vec2};
use crate::pipeline::Pipeline;
use crate::protocol::{ServerMessage, State};
use tokio_util::sync::CancellationToken;

/// What calibration asks of the user.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Seconds the camera is held still.
    pub still: f64,
    /// Page pixels the sweep should scroll.
    pub distance: f64,
    /// Seconds to wait for the sweep after the still phase.
    pub timeout: f64,
}

/// Why calibration could not propose values.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    #[error(transparent)]
    Daemon(#[from] DaemonError),
    #[error(
        "the camera was tracked on {tracked} of {frames} frames while held still: point it at a textured, lit surface and try again"
    )]
    Untracked { tracked: usize, frames: usize },
    #[error(
        "the still phase held only {frames} frames: it needs 10 or more (a longer --still, or a faster camera)"
    )]
    StillTooShort { frames: usize },
    #[error("the source ended during the still phase ({seconds:.1} s of {needed} s)")]
    EndedStill { seconds: f64, needed: f64 },
    #[error(
        "no sweep seen in {after} s after the still phase: move the camera in one steady sweep, then hold it still"
    )]
    NoSweep { after: f64 },
    #[error(
        "the sweep scrolled only {scrolled:.1} px at scale 1 (it must move the camera further, for longer than 0.2 s)"
    )]
    SweepTooShort { scrolled: f64 },
}

/// |v| figures of one axis at rest, pixels per frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Noise {
    pub mean: f64,
    pub p99: f64,
    pub max: f64,
}

/// The measured sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sweep {
    pub frames: usize,
    pub seconds: f64,
    /// Camera motion over the sweep, source pixels.
    pub camera: Vec2,
    /// What it scrolls at scale 1 with the other scroll settings (and the proposed
    /// thresholds), page pixels, along the dominant axis.
    pub scrolled: f64,
    /// True when the sweep was mostly vertical.
    pub vertical: bool,
}

/// What calibration measured and proposes.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    pub still_frames: usize,
    pub noise: (Noise, Noise),
    /// Proposed scroll.threshold_x, scroll.threshold_y.
    pub threshold: (f64, f64),
    pub sweep: Sweep,
    /// Proposed scroll.scale_x = scroll.scale_y.
    pub scale: f64,
}

/// A threshold is this many times the largest rest motion (with the dead zone's hysteresis
/// and the smoothing on top, rest then stays still), and no less than [`MIN_THRESHOLD`].
pub const NOISE_MARGIN: f64 = 1.5;
pub const MIN_THRESHOLD: f64 = 0.02;
/// The sweep ends once the camera has been still this long.
pub const SWEEP_END_STILL: f64 = 0.5;

/// One measured frame: time, motion, tracked.
pub type Sample = (f64, Vec2, bool);

fn noise(values: impl Iterator<Item = f64>) -> Noise {
    let mut v: Vec<f64> = values.map(f64::abs).collect();
    if v.is_empty() {
        return Noise::default();
    }
    v.sort_by(f64::total_cmp);
    let p99 = v[((v.len() - 1) as f64 * 0.99).round() as usize];
    Noise {
        mean: v.iter().sum::<f64>() / v.len() as f64,
        p99,
        max: v[v.len() - 1],
    }
}

fn round3(x: f64) -> f64 {
    (x * 1000.0).ceil() / 1000.0
}

/// The proposed thresholds for rest motion `still`.
pub fn propose_threshold(still: &[Vec2]) -> ((Noise, Noise), (f64, f64)) {
    let nx = noise(still.iter().map(|v| v.x));
    let ny = noise(still.iter().map(|v| v.y));
    let t = |n: Noise| round3((n.max * NOISE_MARGIN).max(MIN_THRESHOLD));
    ((nx, ny), (t(nx), t(ny)))
}

/// Finds the sweep in `after` (the frames after the still phase): from the first frame that
/// moves beyond the thresholds to the last before the camera was still for
/// [`SWEEP_END_STILL`], as a range of indexes. `None` when nothing moved.
pub fn find_sweep(after: &[Sample], threshold: (f64, f64)) -> Option<std::ops::Range<usize>> {
    let moving = |s: &Sample| s.2 && (s.1.x.abs() > threshold.0 || s.1.y.abs() > threshold.1);
    let start = after.iter().position(moving)?;
    let mut last_moving = start;
    for (i, s) in after.iter().enumerate().skip(start) {
        if moving(s) {
            last_moving = i;
        } else if s.0 - after[last_moving].0 >= SWEEP_END_STILL {
            break;
        }
    }
    Some(start..last_moving + 1)
}

/// The tracked motion of the still phase, or why it cannot give a noise floor (too few frames,
/// too few of them tracked).
fn still_motion(still: &[Sample]) -> Result<Vec<Vec2>, CalibrateError> {
    if still.len() < 10 {
        return Err(CalibrateError::StillTooShort {
            frames: still.len(),
        });
    }
    let tracked: Vec<Vec2> = still.iter().filter(|s| s.2).map(|s| s.1).collect();
    if tracked.len() < still.len() * 3 / 4 {
        return Err(CalibrateError::Untracked {
            tracked: tracked.len(),
            frames: still.len(),
        });
    }
    Ok(tracked)
}

/// The whole analysis: thresholds from `still`, then the sweep in `after` run through the
/// gesture pipeline of `params` at scale 1 with those thresholds, and the scale that makes it
/// scroll `distance`.
pub fn analyse(
    still: &[Sample],
    after: &[Sample],
    params: &ScrollParams,
    distance: f64,
) -> Result<Calibration, CalibrateError> {
    let tracked = still_motion(still)?;
    let (noise, threshold) = propose_threshold(&tracked);
    let range = find_sweep(after, threshold).ok_or(CalibrateError::NoSweep { after: 0.0 })?;
    let sweep = &after[range.clone()];
    let mut unit = ScrollParams {
        scale_x: 1.0,
        scale_y: 1.0,
        invert_x: false,
        invert_y: false,
        threshold_x: threshold.0,
        threshold_y: threshold.1,
        ..*params
    };
    // A fling would add distance the hand did not make.
    unit.inertia.enabled = false;
    let mut g = GesturePipeline::new(&unit);
    // From rest before the sweep (the smoothing starts from it, as it will in use) to the
    // end of its tail (the smoothing's lag).
    let end = (range.end + 30).min(after.len());
    let mut out = Vec2::ZERO;
    for s in &after[range.start.saturating_sub(15)..end] {
        if let Some(d) = g.step(s.1, s.2, s.0) {
            out = Vec2::new(out.x + d.x, out.y + d.y);
        }
    }
    let camera = sweep
        .iter()
        .fold(Vec2::ZERO, |a, s| Vec2::new(a.x + s.1.x, a.y + s.1.y));
    let vertical = camera.y.abs() >= camera.x.abs();
    let scrolled = if vertical { out.y.abs() } else { out.x.abs() };
    let seconds = sweep[sweep.len() - 1].0 - sweep[0].0;
    if scrolled < 5.0 || seconds < 0.2 {
        return Err(CalibrateError::SweepTooShort { scrolled });
    }
    Ok(Calibration {
        still_frames: tracked.len(),
        noise,
        threshold,
        sweep: Sweep {
            frames: sweep.len(),
            seconds,
            camera,
            scrolled,
            vertical,
        },
        scale: (distance / scrolled * 1000.0).round() / 1000.0,
    })
}

/// Runs the pipeline on the configured source: `opts.still` seconds still, then up to
/// `opts.timeout` seconds for the sweep, telling the user what to do through `say`.
pub fn measure(
    settings: &Settings,
    opts: &Options,
    cancel: CancellationToken,
    say: &mut dyn FnMut(&str),
) -> Result<Calibration, CalibrateError> {
    let source = crate::source::open(&settings.source).map_err(DaemonError::from)?;
    let mut settings = settings.clone();
    settings.start_paused = false;
    let (pipeline, mut rx) =
        Pipeline::start(source, &settings, cancel.clone()).map_err(DaemonError::from)?;
    say(&format!(
        "Hold the camera still for {} s (measuring the noise floor)...",
        opts.still
    ));
    let (mut still, mut after) = (Vec::new(), Vec::new());
    let mut t0 = None;
    // Set when the still phase ends: the thresholds the sweep is looked for with.
    let mut threshold = None;
    let mut sweep_seen = false;
    let mut untracked = None;
    while let Some(msg) = rx.blocking_recv() {
        let ServerMessage::Motion(m) = msg else {
            continue;
        };
        let t0 = *t0.get_or_insert(m.t);
        let sample = (m.t, Vec2::new(m.vx, m.vy), m.state == State::Tracking);
        if m.t - t0 < opts.still {
            still.push(sample);
            continue;
        }
        let sweep_threshold = match threshold {
            Some(t) => t,
            // The still phase is over. Not tracked while still: say so now rather than after
            // the sweep's wait.
            None => match still_motion(&still) {
                Ok(tracked) => {
                    let t = propose_threshold(&tracked).1;
                    threshold = Some(t);
                    say(&format!(
                        "Now move the camera in one steady sweep, as far as should scroll {} px, then hold it still.",
                        opts.distance
                    ));
                    t
                }
                Err(e) => {
                    untracked = Some(e);
                    break;
                }
            },
        };
        after.push(sample);
        match find_sweep(&after, sweep_threshold) {
            Some(sweep) => {
                sweep_seen = true;
                let (first, last) = (after[sweep.start].0, after[sweep.end - 1].0);
                if m.t - last >= SWEEP_END_STILL {
                    if last - first >= 0.2 {
                        break;
                    }
                    // A twitch, not the sweep: forget it and wait on.
                    after.drain(..sweep.end);
                }
            }
            None if m.t - t0 - opts.still >= opts.timeout => break,
            None => {}
        }
    }
    cancel.cancel();
    while rx.blocking_recv().is_some() {}
    pipeline.join().map_err(DaemonError::from)?;
    if let Some(e) = untracked {
        return Err(e);
    }
    let still_seconds = still.last().map_or(0.0, |s| s.0) - still.first().map_or(0.0, |s| s.0);
    if threshold.is_none() {
        return Err(CalibrateError::EndedStill {
            seconds: still_seconds,
            needed: opts.still,
        });
    }
    let result = analyse(&still, &after, &settings.scroll, opts.distance);
    match result {
        Err(CalibrateError::NoSweep { .. }) if !sweep_seen => Err(CalibrateError::NoSweep {
            after: opts.timeout,
        }),
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1.0 / 30.0;

    fn noise_at(i: usize) -> f64 {
        ((i as f64) * 1.7).sin() * 0.03
    }

    /// `rest` frames still (with +-0.03 noise), `moving` frames at `speed` px/frame down,
    /// then `rest` still again, from time `t0`.
    fn clip(t0: f64, rest: usize, moving: usize, speed: f64) -> Vec<Sample> {
        (0..rest + moving + rest)
            .map(|i| {
                let v = if (rest..rest + moving).contains(&i) {
                    Vec2::new(noise_at(i), speed + noise_at(i + 7))
                } else {
                    Vec2::new(noise_at(i), noise_at(i + 7))
                };
                (t0 + i as f64 * DT, v, true)
            })
            .collect()
    }

    #[test]
    fn the_threshold_clears_the_noise_at_rest() {
        let still: Vec<Sample> = clip(0.0, 90, 0, 0.0);
        let v: Vec<Vec2> = still.iter().map(|s| s.1).collect();
        let ((nx, ny), (tx, ty)) = propose_threshold(&v);
        assert!(nx.max <= 0.03 && ny.max <= 0.03 && nx.max > 0.029, "{nx:?}");
        assert!(nx.mean < nx.p99 && nx.p99 <= nx.max);
        assert!(
            (tx - 0.045).abs() < 0.0011 && (ty - 0.045).abs() < 0.0011,
            "{tx} {ty}"
        );
        // A camera on a table: the floor keeps the threshold from reaching zero.
        let (_, (tx, _)) = propose_threshold(&[Vec2::ZERO; 30]);
        assert_eq!(tx, MIN_THRESHOLD);
    }

    #[test]
    fn the_scale_makes_the_sweep_scroll_the_distance() {
        let still = clip(0.0, 90, 0, 0.0);
        // 2 s later: 0.5 s of rest, 40 frames at 2 px/frame (80 px of camera motion), rest.
        let after = clip(3.0, 15, 40, 2.0);
        let c = analyse(&still, &after, &ScrollParams::default(), 800.0).unwrap();
        assert!(c.sweep.vertical);
        assert!((c.sweep.camera.y - 80.0).abs() < 0.5, "{:?}", c.sweep);
        assert!((c.sweep.frames as i64 - 40).abs() <= 1, "{:?}", c.sweep);
        // The defaults scroll nearly all of the 80 px at scale 1: about 10.
        assert!((c.scale - 10.0).abs() < 0.3, "{c:?}");
        // Run with the proposal, the sweep scrolls the distance.
        let p = ScrollParams {
            scale_x: c.scale,
            scale_y: c.scale,
            threshold_x: c.threshold.0,
            threshold_y: c.threshold.1,
            ..ScrollParams::default()
        };
        let mut g = GesturePipeline::new(&p);
        let total: f64 = after
            .iter()
            .filter_map(|s| g.step(s.1, s.2, s.0))
            .map(|d| d.y)
            .sum();
        assert!((total - 800.0).abs() < 1.0, "{total}");
        // With acceleration on, a faster sweep of the same length gets a smaller scale.
        let mut accel = ScrollParams::default();
        accel.acceleration.enabled = true;
        let fast = clip(3.0, 15, 8, 10.0);
        let c2 = analyse(&still, &fast, &accel, 800.0).unwrap();
        assert!(c2.scale < c.scale * 0.9, "{} vs {}", c2.scale, c.scale);
    }

    #[test]
    fn no_sweep_and_no_tracking_are_named() {
        let still = clip(0.0, 90, 0, 0.0);
        let rest = clip(3.0, 60, 0, 0.0);
        assert!(matches!(
            analyse(&still, &rest, &ScrollParams::default(), 800.0),
            Err(CalibrateError::NoSweep { .. })
        ));
        let lost: Vec<Sample> = still.iter().map(|s| (s.0, s.1, false)).collect();
        let e = analyse(&lost, &rest, &ScrollParams::default(), 800.0).unwrap_err();
        assert!(e.to_string().contains("tracked on 0 of 180 frames"), "{e}");
        // A twitch (2 frames) is too short to calibrate on.
        let twitch = clip(3.0, 15, 2, 3.0);
        assert!(matches!(
            analyse(&still, &twitch, &ScrollParams::default(), 800.0),
            Err(CalibrateError::SweepTooShort { .. })
        ));
    }
}
