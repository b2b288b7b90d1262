//! From the motion model's per-frame zoom to zoom steps: pure code, like the scroll stages of
//! `gesture`.
//!
//! The input is the relative change of scale the tracker measured on one frame (0.01: the
//! content grew 1 %, the camera moved toward the surface). Per frame, in order:
//!
//! 1. To the log of the scale (`ln(1 + zoom)`), where steps add up: the product of the factors
//!    is `exp` of the sum. A frame whose fit residual (`spread`) jumps far above the track's
//!    usual (more than [`OUTLIER_RATIO`] times it and [`OUTLIER_FLOOR`] px) counts as no
//!    scale change: such a frame's zoom is the fit's error, not the camera's (a moving object
//!    pulling the fit, the skew of a rolling shutter at the start of a fast pan).
//! 2. Smoothing: an exponential moving average with time constant `smoothing` seconds (0: off).
//! 3. A dead zone with hysteresis like the scroll axes': zooming starts when the smoothed
//!    rate exceeds `threshold * (1 + hysteresis)` (log units per frame, about the relative
//!    change) and stops when it falls to `threshold`, so that depth jitter and rest never
//!    zoom.
//! 4. A gain: the step's factor is `exp(gain * rate)`, so gain 1 zooms the page by what the
//!    camera saw and gain 2 by its square.
//!
//! A frame that is not tracked resets the stage and zooms nothing.

use crate::settings::{KeyError, Section};
use serde::{Deserialize, Serialize};

/// `[zoom]`: the zoom gesture (moving toward the surface zooms in). Every key can be changed
/// while the daemon runs.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ZoomParams {
    /// The zoom stream and the wheel's Ctrl + wheel steps; off by default.
    pub enabled: bool,
    /// Dead zone: the smoothed relative scale change per frame at which zooming stops.
    pub threshold: f64,
    /// Zooming starts above `threshold * (1 + hysteresis)`. Not a setting (0.5: what keeps
    /// depth jitter from zooming); a field for the tests.
    #[serde(skip)]
    pub hysteresis: f64,
    /// Zoom factor exponent: the page zooms by (camera zoom)^gain.
    pub gain: f64,
    /// Smoothing time constant, seconds (0: none). Not a setting (0.05 s: steadies the scale
    /// estimate with about a frame and a half of lag); a field for the tests.
    #[serde(skip)]
    pub smoothing: f64,
}

impl Default for ZoomParams {
    fn default() -> Self {
        ZoomParams {
            enabled: false,
            threshold: 0.003,
            hysteresis: 0.5,
            gain: 1.0,
            smoothing: 0.05,
        }
    }
}

impl ZoomParams {
    /// Checks `[zoom]`.
    pub fn validate(&self) -> Result<(), KeyError> {
        let s = Section("zoom");
        s.range("threshold", self.threshold, 0.0, 0.5)?;
        s.range("gain", self.gain, 0.01, 100.0)?;
        Ok(())
    }
}

/// Frame interval assumed for the first frame and for timestamps that do not advance.
const DEFAULT_DT: f64 = 1.0 / 30.0;

/// A frame whose spread exceeds this many times the track's usual spread, and
/// [`OUTLIER_FLOOR`], is an outlier: its zoom is not the camera's.
pub const OUTLIER_RATIO: f64 = 4.0;
/// Spreads up to this (source px) are never outliers (a still, sharp track's usual spread is a
/// few hundredths of a pixel: its noise alone must not count).
pub const OUTLIER_FLOOR: f64 = 0.25;
/// Time constant (s) of the usual spread's running average; an outlier moves it by at most
/// twice the usual (or [`OUTLIER_FLOOR`], if more), so that a lasting change of light or blur
/// is learnt within seconds.
const SPREAD_TAU: f64 = 1.0;

/// The running zoom gesture.
#[derive(Debug, Clone)]
pub struct ZoomStage {
    params: ZoomParams,
    /// Smoothed log-scale rate, per frame.
    rate: f64,
    /// Inside the dead zone's "on" state.
    active: bool,
    last_t: Option<f64>,
    /// The track's usual spread (running average), once it has a frame.
    usual_spread: Option<f64>,
}

impl ZoomStage {
    pub fn new(params: ZoomParams) -> ZoomStage {
        ZoomStage {
            params,
            rate: 0.0,
            active: false,
            last_t: None,
            usual_spread: None,
        }
    }

    /// New parameters (a live `set`); the state is kept.
    pub fn set_params(&mut self, params: ZoomParams) {
        self.params = params;
    }

    /// Whether the gesture is zooming now (scroll caused by the zoom is to be held back).
    pub fn zooming(&self) -> bool {
        self.active
    }

    /// One frame: its measured `zoom` (relative scale change; 0.01 = grew 1 %), the fit's
    /// `spread` (source px), whether it was tracked, its time (seconds). Returns the zoom
    /// step's factor (> 1: zoom in), if any.
    pub fn push(&mut self, zoom: f64, spread: f64, tracking: bool, t: f64) -> Option<f64> {
        if !tracking || !zoom.is_finite() || zoom <= -1.0 {
            self.reset();
            return None;
        }
        let dt = match self.last_t {
            Some(last) if t > last => t - last,
            _ => DEFAULT_DT,
        };
        self.last_t = Some(t);
        let log = if self.outlier(spread, dt) {
            0.0
        } else {
            (1.0 + zoom).ln()
        };
        self.rate = if self.params.smoothing > 0.0 {
            let alpha = 1.0 - (-dt / self.params.smoothing).exp();
            self.rate + alpha * (log - self.rate)
        } else {
            log
        };
        let on = self.params.threshold * (1.0 + self.params.hysteresis);
        self.active = if self.active {
            self.rate.abs() > self.params.threshold
        } else {
            self.rate.abs() > on
        };
        (self.active && self.params.enabled).then(|| (self.params.gain * self.rate).exp())
    }

    /// Whether a frame of this `spread` is an outlier of the track; learns the usual spread.
    fn outlier(&mut self, spread: f64, dt: f64) -> bool {
        if !spread.is_finite() || spread < 0.0 {
            return true;
        }
        let usual = *self.usual_spread.get_or_insert(spread);
        let alpha = 1.0 - (-dt / SPREAD_TAU).exp();
        // An outlier teaches at most twice the usual, and at least the floor: a track whose
        // first spreads were exactly zero (a synthetic or saturated image) still learns.
        let taught = spread.min((2.0 * usual).max(OUTLIER_FLOOR));
        self.usual_spread = Some(usual + alpha * (taught - usual));
        spread > OUTLIER_FLOOR && spread > OUTLIER_RATIO * usual
    }

    /// Forgets the motion (tracking lost, paused, a new track).
    pub fn reset(&mut self) {
        self.rate = 0.0;
        self.active = false;
        self.last_t = None;
        self.usual_spread = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sharp, still track's spread (source px).
    const SPREAD: f64 = 0.03;

    fn on() -> ZoomParams {
        ZoomParams {
            enabled: true,
            ..ZoomParams::default()
        }
    }

    /// Runs `zooms` (one a frame at 30 fps) through a stage; the product of the factors and
    /// the number of steps.
    fn run(params: ZoomParams, zooms: &[f64]) -> (f64, usize) {
        let mut s = ZoomStage::new(params);
        let steps: Vec<f64> = zooms
            .iter()
            .enumerate()
            .filter_map(|(i, &z)| s.push(z, SPREAD, true, i as f64 / 30.0))
            .collect();
        (steps.iter().product(), steps.len())
    }

    #[test]
    fn an_approach_zooms_in_by_what_the_camera_saw() {
        // The content grows 25 % over one second, then rests.
        let per_frame = 1.25f64.powf(1.0 / 30.0) - 1.0;
        let mut zooms = vec![per_frame; 30];
        zooms.extend([0.0; 30]);
        let (total, steps) = run(on(), &zooms);
        assert!((total / 1.25 - 1.0).abs() < 0.02, "{total}");
        assert!(steps >= 25, "{steps}");
        // And back out: the factors' product returns to 1.
        let back = zooms.iter().map(|z| 1.0 / (1.0 + z) - 1.0);
        let zooms: Vec<f64> = zooms.iter().copied().chain(back).collect();
        let (total, _) = run(on(), &zooms);
        assert!((total - 1.0).abs() < 0.02, "{total}");
    }

    #[test]
    fn the_gain_is_an_exponent() {
        let zooms = vec![0.01; 30];
        let (one, _) = run(on(), &zooms);
        let (two, _) = run(ZoomParams { gain: 2.0, ..on() }, &zooms);
        assert!((two / (one * one) - 1.0).abs() < 1e-9, "{one} {two}");
    }

    #[test]
    fn jitter_and_rest_never_zoom() {
        // Depth noise below the threshold, alternating.
        let zooms: Vec<f64> = (0..300)
            .map(|i| if i % 2 == 0 { 0.002 } else { -0.002 })
            .collect();
        assert_eq!(run(on(), &zooms).1, 0);
        assert_eq!(run(on(), &[0.0; 100]).1, 0);
    }

    #[test]
    fn hysteresis_keeps_zooming_near_the_threshold() {
        let p = ZoomParams {
            smoothing: 0.0,
            ..on()
        };
        let mut s = ZoomStage::new(p.clone());
        // 0.0040 does not start (needs > 0.0045), 0.0050 does, 0.0040 goes on, 0.0029 stops.
        let steps: Vec<bool> = [0.0040, 0.0050, 0.0040, 0.0035, 0.0029, 0.0040]
            .iter()
            .enumerate()
            .map(|(i, &z)| s.push(z, SPREAD, true, i as f64 / 30.0).is_some())
            .collect();
        assert_eq!(steps, [false, true, true, true, false, false]);
    }

    #[test]
    fn off_lost_or_nonsense_zooms_nothing() {
        let (_, steps) = run(ZoomParams::default(), &[0.02; 30]);
        assert_eq!(steps, 0);
        let mut s = ZoomStage::new(on());
        for i in 0..10 {
            s.push(0.02, SPREAD, true, f64::from(i) / 30.0);
        }
        assert!(s.zooming());
        assert_eq!(s.push(0.02, SPREAD, false, 0.4), None);
        assert!(!s.zooming());
        assert_eq!(s.push(f64::NAN, SPREAD, true, 0.5), None);
        assert_eq!(s.push(-1.5, SPREAD, true, 0.6), None);
    }

    /// The stress bench's moving object over a panning camera (frames 28-35 of object_moving):
    /// for 8 frames the fit reads 1-2 % a frame of zoom with a spread of 0.8-1.0 px, where the
    /// track's usual is 0.1: no step. A real zoom with that usual spread still zooms, and so
    /// does one in low light, whose every frame has a high spread.
    #[test]
    fn a_frame_the_fit_got_wrong_does_not_zoom() {
        let mut s = ZoomStage::new(on());
        let mut t = 0.0;
        let mut frame = |s: &mut ZoomStage, zoom: f64, spread: f64| {
            t += 1.0 / 30.0;
            s.push(zoom, spread, true, t)
        };
        for _ in 0..30 {
            assert_eq!(frame(&mut s, 0.0005, 0.1), None);
        }
        let bad = [0.019, 0.017, 0.016, 0.013, 0.009, 0.011, 0.010, 0.018];
        let spreads = [1.03, 0.95, 0.79, 0.76, 0.80, 0.90, 0.85, 0.79];
        for (z, sp) in bad.into_iter().zip(spreads) {
            assert_eq!(frame(&mut s, z, sp), None, "zoom {z} at spread {sp}");
        }
        // Then a real approach, at the usual spread: it zooms by the truth.
        let per_frame = 1.25f64.powf(1.0 / 30.0) - 1.0;
        let steps: Vec<f64> = (0..40)
            .filter_map(|k| frame(&mut s, if k < 30 { per_frame } else { 0.0 }, 0.12))
            .collect();
        let total: f64 = steps.iter().product();
        assert!((total / 1.25 - 1.0).abs() < 0.02, "{total}");
        // Low light: every frame's spread is 0.4 px, zooms included.
        let mut dim = ZoomStage::new(on());
        let steps: Vec<f64> = (0..40)
            .filter_map(|k| {
                let z = if (5..35).contains(&k) { per_frame } else { 0.0 };
                dim.push(z, 0.4, true, f64::from(k) / 30.0)
            })
            .collect();
        let total: f64 = steps.iter().product();
        assert!((total / 1.25 - 1.0).abs() < 0.02, "{total}");
        // A single torn frame (the rolling shutter's skew at a pan's start): no step.
        let mut s = ZoomStage::new(on());
        for k in 0..20 {
            s.push(0.0, 0.04, true, f64::from(k) / 30.0);
        }
        assert_eq!(s.push(-0.044, 0.73, true, 20.0 / 30.0), None);
        assert_eq!(s.push(0.0, 0.04, true, 21.0 / 30.0), None);
    }

    /// A track that starts with a spread of exactly zero (a flat synthetic image, a saturated
    /// frame) and then goes dim: its usual spread learns the new level (it was stuck at zero,
    /// so every later frame above the floor was an outlier and nothing ever zoomed).
    #[test]
    fn a_track_that_starts_at_zero_spread_still_learns() {
        let mut s = ZoomStage::new(on());
        for k in 0..10 {
            assert_eq!(s.push(0.0, 0.0, true, f64::from(k) / 30.0), None);
        }
        // Three seconds at the dim level, still: the usual spread follows it.
        for k in 10..100 {
            assert_eq!(s.push(0.0, 0.4, true, f64::from(k) / 30.0), None);
        }
        let usual = s.usual_spread.expect("learnt");
        assert!(usual > 0.3 && usual <= 0.4, "usual spread {usual}");
        // Then an approach at that level zooms by the truth.
        let per_frame = 1.25f64.powf(1.0 / 30.0) - 1.0;
        let total: f64 = (100..140)
            .filter_map(|k| {
                let z = if k < 130 { per_frame } else { 0.0 };
                s.push(z, 0.4, true, f64::from(k) / 30.0)
            })
            .product();
        assert!((total / 1.25 - 1.0).abs() < 0.02, "{total}");
    }

    #[test]
    fn validation_names_the_key() {
        let bad = ZoomParams {
            gain: 0.0,
            ..ZoomParams::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("zoom.gain")
        );
        assert!(ZoomParams::default().validate().is_ok());
    }
}
