//! From device motion to scroll deltas: pure code, a pipeline of stages.
//!
//! Per frame, in order (each stage is unit-tested on synthetic motion and can be switched off):
//!
//! 1. [`OneEuro`] smoothing (Casiez, Roussel, Vogel 2012): a low-pass filter whose cutoff rises
//!    with speed, so that slow motion is steady and fast motion does not lag.
//! 2. [`DeadZone`]: the paper's threshold delta per axis, with hysteresis: an axis starts to
//!    scroll when `|v| > delta * (1 + hysteresis)` and stops when `|v| <= delta`, so that motion
//!    hovering near delta does not flicker on and off, and rest stays still.
//! 3. [`AxisLock`]: a motion within `angle_deg` of an axis is snapped to that axis.
//! 4. [`Acceleration`]: a gain that grows with speed, like pointer acceleration.
//! 5. [`Gain`]: the paper's lambda per axis, with the inversion's sign.
//! 6. [`Inertia`] (off by default): when the motion stops abruptly, the scroll goes on with the
//!    speed it had and slows down with friction (a fling), until the camera moves again.
//!
//! With smoothing, acceleration and axis lock off and no hysteresis this is exactly the paper's
//! rule: `d = lambda * v` per axis if `|v| > delta`, else 0.
//!
//! [`Clutch`], beside the pipeline, is the auto-pause: a long loss of tracking (lens covered)
//! holds scrolling off until tracking has been stable again for a while.

use crate::settings::{KeyError, Section};
use serde::{Deserialize, Serialize};

/// A 2-D value flowing through the pipeline: source pixels per frame at the start, scroll
/// pixels per frame at the end.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vec2 {
    pub x: f64,
    pub y: f64,
}

impl Vec2 {
    pub const ZERO: Vec2 = Vec2 { x: 0.0, y: 0.0 };
    pub fn new(x: f64, y: f64) -> Vec2 {
        Vec2 { x, y }
    }
    pub fn norm(self) -> f64 {
        self.x.hypot(self.y)
    }
    pub fn is_zero(self) -> bool {
        self.x == 0.0 && self.y == 0.0
    }
    fn scaled(self, k: f64) -> Vec2 {
        Vec2::new(self.x * k, self.y * k)
    }
}

/// 1-euro filter settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SmoothingParams {
    pub enabled: bool,
    /// Cutoff frequency at rest, Hz: lower is steadier and lags more.
    pub min_cutoff: f64,
    /// How fast the cutoff rises with the rate of change of the motion, Hz per (px/frame/s):
    /// higher lags less on fast moves.
    pub beta: f64,
    /// Cutoff of the filter on the rate of change itself, Hz.
    pub d_cutoff: f64,
}

/// Acceleration curve: gain 1 up to `speed_low`, rising linearly to `max_gain` at
/// `speed_high`, flat above. Speeds in source pixels per second.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AccelerationParams {
    pub enabled: bool,
    pub speed_low: f64,
    pub speed_high: f64,
    pub max_gain: f64,
}

/// Axis lock: a motion within `angle_deg` of the x or y axis keeps only that axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AxisLockParams {
    pub enabled: bool,
    pub angle_deg: f64,
}

/// Fling on release. Speeds in scroll pixels per second.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InertiaParams {
    pub enabled: bool,
    /// Exponential decay rate of the fling speed, 1/s (a fling travels `speed / friction`).
    pub friction: f64,
    /// A release faster than this (averaged over `window`) flings; slower ones just stop.
    pub min_speed: f64,
    /// The fling ends below this speed.
    pub stop_speed: f64,
    /// Seconds before the release over which its speed is averaged.
    #[serde(rename = "window_s")]
    pub window: f64,
}

/// Auto-pause: after `after` seconds lost, scrolling stays off until tracking has been
/// stable for `resume_after` seconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutoPauseParams {
    pub enabled: bool,
    #[serde(rename = "after_s")]
    pub after: f64,
    #[serde(rename = "resume_after_s")]
    pub resume_after: f64,
}

/// Scroll settings: also the `[scroll]` config section (config/camscroll.toml), whose
/// sub-sections `[scroll.smoothing]`, `[scroll.acceleration]`, ... are each stage's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScrollParams {
    /// lambda: scroll pixels per source pixel of device motion.
    pub scale_x: f64,
    pub scale_y: f64,
    /// delta: motion at or below this magnitude (source pixels per frame) does not scroll.
    pub threshold_x: f64,
    pub threshold_y: f64,
    pub invert_x: bool,
    pub invert_y: bool,
    /// An axis starts scrolling above `threshold * (1 + hysteresis)`.
    pub hysteresis: f64,
    /// Start with scrolling paused (the clutch out) until a client sends `resume`; read once,
    /// at start (the gesture pipeline ignores it).
    pub start_paused: bool,
    pub smoothing: SmoothingParams,
    pub acceleration: AccelerationParams,
    pub axis_lock: AxisLockParams,
    pub inertia: InertiaParams,
    pub auto_pause: AutoPauseParams,
}

impl Default for ScrollParams {
    fn default() -> Self {
        ScrollParams {
            scale_x: 1.0,
            scale_y: 1.0,
            threshold_x: 0.25,
            threshold_y: 0.25,
            invert_x: false,
            invert_y: false,
            hysteresis: 0.5,
            start_paused: false,
            smoothing: SmoothingParams {
                enabled: true,
                min_cutoff: 4.0,
                beta: 0.02,
                d_cutoff: 1.0,
            },
            // Chosen on the simulated panel (docs/bench/feel.md): a wrist reaches about 100
            // camera pixels either way, so at gain 1 a target across the page takes three
            // clutches; a gain that grows to 4 on fast moves halves them and keeps slow moves
            // (the last few pixels, tremor) at 1.
            acceleration: AccelerationParams {
                enabled: true,
                speed_low: 100.0,
                speed_high: 600.0,
                max_gain: 4.0,
            },
            axis_lock: AxisLockParams {
                enabled: true,
                angle_deg: 12.0,
            },
            inertia: InertiaParams {
                enabled: false,
                friction: 4.0,
                min_speed: 400.0,
                stop_speed: 30.0,
                window: 0.1,
            },
            auto_pause: AutoPauseParams {
                enabled: true,
                after: 1.0,
                resume_after: 0.5,
            },
        }
    }
}

// Each stage's settings are also its `[scroll.*]` config section; their defaults are the
// pipeline's.
macro_rules! default_from_scroll {
    ($($ty:ident => $field:ident),*) => {
        $(impl Default for $ty {
            fn default() -> Self {
                ScrollParams::default().$field
            }
        })*
    };
}
default_from_scroll!(
    SmoothingParams => smoothing,
    AccelerationParams => acceleration,
    AxisLockParams => axis_lock,
    InertiaParams => inertia,
    AutoPauseParams => auto_pause
);

impl ScrollParams {
    /// Checks every key of the `[scroll]` section and its sub-sections; an error names the key.
    pub fn validate(&self) -> Result<(), KeyError> {
        let s = Section("scroll");
        s.range("scale_x", self.scale_x, -1e6, 1e6)?;
        s.range("scale_y", self.scale_y, -1e6, 1e6)?;
        s.range("threshold_x", self.threshold_x, 0.0, 1e6)?;
        s.range("threshold_y", self.threshold_y, 0.0, 1e6)?;
        s.range("hysteresis", self.hysteresis, 0.0, 10.0)?;
        self.smoothing.validate()?;
        self.acceleration.validate()?;
        self.axis_lock.validate()?;
        self.inertia.validate()?;
        self.auto_pause.validate()
    }
}

impl SmoothingParams {
    /// Checks `[scroll.smoothing]`.
    pub fn validate(&self) -> Result<(), KeyError> {
        let s = Section("scroll.smoothing");
        s.range("min_cutoff", self.min_cutoff, 0.01, 1000.0)?;
        s.range("beta", self.beta, 0.0, 1000.0)?;
        s.range("d_cutoff", self.d_cutoff, 0.01, 1000.0)
    }
}

impl AccelerationParams {
    /// Checks `[scroll.acceleration]`.
    pub fn validate(&self) -> Result<(), KeyError> {
        let s = Section("scroll.acceleration");
        s.range("speed_low", self.speed_low, 0.0, 1e6)?;
        s.range("speed_high", self.speed_high, 0.0, 1e6)?;
        s.range("max_gain", self.max_gain, 0.01, 100.0)?;
        if self.speed_high <= self.speed_low {
            return Err(s.error(
                "speed_high",
                format!(
                    "{} is not above {} ({})",
                    self.speed_high,
                    s.key("speed_low"),
                    self.speed_low
                ),
            ));
        }
        Ok(())
    }
}

impl AxisLockParams {
    /// Checks `[scroll.axis_lock]`.
    pub fn validate(&self) -> Result<(), KeyError> {
        Section("scroll.axis_lock").range("angle_deg", self.angle_deg, 0.0, 44.0)
    }
}

impl InertiaParams {
    /// Checks `[scroll.inertia]`.
    pub fn validate(&self) -> Result<(), KeyError> {
        let s = Section("scroll.inertia");
        s.range("friction", self.friction, 0.01, 1000.0)?;
        s.range("min_speed", self.min_speed, 0.0, 1e6)?;
        s.range("stop_speed", self.stop_speed, 0.001, 1e6)?;
        s.range("window_s", self.window, 0.01, 2.0)
    }
}

impl AutoPauseParams {
    /// Checks `[scroll.auto_pause]`.
    pub fn validate(&self) -> Result<(), KeyError> {
        let s = Section("scroll.auto_pause");
        s.range("after_s", self.after, 0.05, 3600.0)?;
        s.range("resume_after_s", self.resume_after, 0.0, 3600.0)
    }
}

/// One step of the gesture pipeline.
pub trait Stage: Send {
    /// Transforms one frame's value; `dt` is the time since the previous frame, seconds (> 0).
    fn apply(&mut self, v: Vec2, dt: f64) -> Vec2;
    /// Forgets any state (called when tracking is lost, resumes or restarts).
    fn reset(&mut self) {}
}

/// First-order low-pass filter with a per-sample smoothing factor.
#[derive(Debug, Clone, Copy, Default)]
struct LowPass {
    last: Option<f64>,
}

impl LowPass {
    fn filter(&mut self, x: f64, alpha: f64) -> f64 {
        let y = match self.last {
            Some(prev) => prev + alpha * (x - prev),
            None => x,
        };
        self.last = Some(y);
        y
    }
}

fn alpha(cutoff: f64, dt: f64) -> f64 {
    let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff);
    1.0 / (1.0 + tau / dt)
}

/// The 1-euro filter on one axis.
#[derive(Debug, Clone, Copy)]
struct OneEuroAxis {
    x: LowPass,
    dx: LowPass,
    prev: Option<f64>,
}

impl OneEuroAxis {
    fn new() -> Self {
        OneEuroAxis {
            x: LowPass::default(),
            dx: LowPass::default(),
            prev: None,
        }
    }
    fn filter(&mut self, p: &SmoothingParams, value: f64, dt: f64) -> f64 {
        let rate = match self.prev {
            Some(prev) => (value - prev) / dt,
            None => 0.0,
        };
        self.prev = Some(value);
        let rate = self.dx.filter(rate, alpha(p.d_cutoff, dt));
        let cutoff = p.min_cutoff + p.beta * rate.abs();
        self.x.filter(value, alpha(cutoff, dt))
    }
}

/// 1-euro smoothing of both axes.
#[derive(Debug, Clone, Copy)]
pub struct OneEuro {
    params: SmoothingParams,
    x: OneEuroAxis,
    y: OneEuroAxis,
}

impl OneEuro {
    pub fn new(params: SmoothingParams) -> OneEuro {
        OneEuro {
            params,
            x: OneEuroAxis::new(),
            y: OneEuroAxis::new(),
        }
    }
}

impl Stage for OneEuro {
    fn apply(&mut self, v: Vec2, dt: f64) -> Vec2 {
        Vec2::new(
            self.x.filter(&self.params, v.x, dt),
            self.y.filter(&self.params, v.y, dt),
        )
    }
    fn reset(&mut self) {
        *self = OneEuro::new(self.params);
    }
}

/// The paper's threshold delta per axis, with hysteresis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadZone {
    pub threshold: Vec2,
    pub hysteresis: f64,
    engaged: (bool, bool),
}

impl DeadZone {
    pub fn new(threshold: Vec2, hysteresis: f64) -> DeadZone {
        DeadZone {
            threshold,
            hysteresis,
            engaged: (false, false),
        }
    }
}

impl Stage for DeadZone {
    fn apply(&mut self, v: Vec2, _dt: f64) -> Vec2 {
        let k = 1.0 + self.hysteresis;
        let gate = |value: f64, delta: f64, engaged: &mut bool| {
            *engaged = if *engaged {
                value.abs() > delta
            } else {
                value.abs() > delta * k
            };
            if *engaged { value } else { 0.0 }
        };
        Vec2::new(
            gate(v.x, self.threshold.x, &mut self.engaged.0),
            gate(v.y, self.threshold.y, &mut self.engaged.1),
        )
    }
    fn reset(&mut self) {
        self.engaged = (false, false);
    }
}

/// Snaps a nearly straight motion to its dominant axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisLock {
    tan: f64,
}

impl AxisLock {
    pub fn new(angle_deg: f64) -> AxisLock {
        AxisLock {
            tan: angle_deg.to_radians().tan(),
        }
    }
}

impl Stage for AxisLock {
    fn apply(&mut self, v: Vec2, _dt: f64) -> Vec2 {
        if v.y.abs() <= v.x.abs() * self.tan {
            Vec2::new(v.x, 0.0)
        } else if v.x.abs() <= v.y.abs() * self.tan {
            Vec2::new(0.0, v.y)
        } else {
            v
        }
    }
}

/// Gain as a function of speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Acceleration {
    pub params: AccelerationParams,
}

impl Acceleration {
    /// The gain at `speed` (source pixels per second).
    pub fn gain(&self, speed: f64) -> f64 {
        let p = &self.params;
        if speed <= p.speed_low {
            1.0
        } else if speed >= p.speed_high {
            p.max_gain
        } else {
            1.0 + (p.max_gain - 1.0) * (speed - p.speed_low) / (p.speed_high - p.speed_low)
        }
    }
}

impl Stage for Acceleration {
    fn apply(&mut self, v: Vec2, dt: f64) -> Vec2 {
        v.scaled(self.gain(v.norm() / dt))
    }
}

/// The paper's lambda, per axis, with the sign of the inversion folded in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gain {
    pub x: f64,
    pub y: f64,
}

impl Stage for Gain {
    fn apply(&mut self, v: Vec2, _dt: f64) -> Vec2 {
        Vec2::new(v.x * self.x, v.y * self.y)
    }
}

/// Fling with friction after an abrupt release.
#[derive(Debug, Clone)]
pub struct Inertia {
    params: InertiaParams,
    /// (dt, delta) of the recent frames of the current motion, newest last.
    recent: std::collections::VecDeque<(f64, Vec2)>,
    /// The fling's velocity, scroll pixels per second.
    fling: Option<Vec2>,
}

impl Inertia {
    pub fn new(params: InertiaParams) -> Inertia {
        Inertia {
            params,
            recent: Default::default(),
            fling: None,
        }
    }
}

impl Stage for Inertia {
    fn apply(&mut self, v: Vec2, dt: f64) -> Vec2 {
        if !v.is_zero() {
            self.fling = None;
            self.recent.push_back((dt, v));
            let mut span: f64 = self.recent.iter().map(|(dt, _)| dt).sum();
            while self.recent.len() > 1 && span - self.recent[0].0 >= self.params.window {
                span -= self.recent[0].0;
                self.recent.pop_front();
            }
            return v;
        }
        if !self.recent.is_empty() {
            // Released: the average speed over the last window decides.
            let (span, sum) = self
                .recent
                .drain(..)
                .fold((0.0, Vec2::ZERO), |(t, s), (dt, d)| {
                    (t + dt, Vec2::new(s.x + d.x, s.y + d.y))
                });
            let speed = sum.scaled(1.0 / span);
            if speed.norm() >= self.params.min_speed {
                self.fling = Some(speed);
            }
        }
        match self.fling {
            Some(speed) => {
                let slower = speed.scaled((-self.params.friction * dt).exp());
                if slower.norm() < self.params.stop_speed {
                    self.fling = None;
                    Vec2::ZERO
                } else {
                    self.fling = Some(slower);
                    slower.scaled(dt)
                }
            }
            None => Vec2::ZERO,
        }
    }
    fn reset(&mut self) {
        self.recent.clear();
        self.fling = None;
    }
}

/// The frame interval assumed when timestamps say nothing useful (first frame, a jump).
const DEFAULT_DT: f64 = 1.0 / 30.0;

/// The ordered stages from device motion to a scroll delta.
pub struct GesturePipeline {
    stages: Vec<Box<dyn Stage>>,
    last_t: Option<f64>,
    last_dt: f64,
}

impl GesturePipeline {
    /// The stages `params` switch on, in the documented order.
    pub fn new(params: &ScrollParams) -> GesturePipeline {
        let sign = |invert: bool| if invert { -1.0 } else { 1.0 };
        let mut stages: Vec<Box<dyn Stage>> = Vec::new();
        if params.smoothing.enabled {
            stages.push(Box::new(OneEuro::new(params.smoothing)));
        }
        stages.push(Box::new(DeadZone::new(
            Vec2::new(params.threshold_x, params.threshold_y),
            params.hysteresis,
        )));
        if params.axis_lock.enabled {
            stages.push(Box::new(AxisLock::new(params.axis_lock.angle_deg)));
        }
        if params.acceleration.enabled {
            stages.push(Box::new(Acceleration {
                params: params.acceleration,
            }));
        }
        stages.push(Box::new(Gain {
            x: params.scale_x * sign(params.invert_x),
            y: params.scale_y * sign(params.invert_y),
        }));
        if params.inertia.enabled {
            stages.push(Box::new(Inertia::new(params.inertia)));
        }
        GesturePipeline {
            stages,
            last_t: None,
            last_dt: DEFAULT_DT,
        }
    }

    /// Maps one frame's device motion at time `t` (seconds); `None` when nothing should
    /// scroll. While `tracking` is false the motion is not trusted: nothing scrolls (a fling
    /// stops too) and every stage is reset.
    pub fn step(&mut self, motion: Vec2, tracking: bool, t: f64) -> Option<Vec2> {
        if !tracking {
            self.reset();
            return None;
        }
        let dt = match self.last_t {
            Some(last) if t > last && t - last <= 1.0 => t - last,
            _ => self.last_dt,
        };
        self.last_t = Some(t);
        self.last_dt = dt;
        let out = self
            .stages
            .iter_mut()
            .fold(motion, |v, stage| stage.apply(v, dt));
        (!out.is_zero()).then_some(out)
    }

    pub fn reset(&mut self) {
        self.last_t = None;
        for stage in &mut self.stages {
            stage.reset();
        }
    }
}

/// What the auto-pause says about the current frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClutchState {
    /// Scrolling follows tracking.
    Engaged,
    /// Held off after a long loss; nothing scrolls, whatever tracking says.
    Held,
}

/// The auto-pause state machine: `after` seconds of continuous loss hold scrolling off;
/// `resume_after` seconds of continuous tracking release it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clutch {
    params: AutoPauseParams,
    state: ClutchState,
    /// When the current run of lost (while engaged) or tracking (while held) frames began.
    since: Option<f64>,
}

impl Clutch {
    pub fn new(params: AutoPauseParams) -> Clutch {
        Clutch {
            params,
            state: ClutchState::Engaged,
            since: None,
        }
    }
    pub fn state(&self) -> ClutchState {
        self.state
    }
    pub fn params(&self) -> AutoPauseParams {
        self.params
    }
    /// Feeds one measured frame (`tracking`: its motion is reliable) at time `t`; returns the
    /// new state when it changed.
    pub fn update(&mut self, tracking: bool, t: f64) -> Option<ClutchState> {
        if !self.params.enabled {
            return None;
        }
        // The run that counts: loss while engaged, tracking while held.
        let counting = match self.state {
            ClutchState::Engaged => !tracking,
            ClutchState::Held => tracking,
        };
        if !counting {
            self.since = None;
            return None;
        }
        let since = *self.since.get_or_insert(t);
        let needed = match self.state {
            ClutchState::Engaged => self.params.after,
            ClutchState::Held => self.params.resume_after,
        };
        if t - since >= needed - 1e-9 {
            self.state = match self.state {
                ClutchState::Engaged => ClutchState::Held,
                ClutchState::Held => ClutchState::Engaged,
            };
            self.since = None;
            return Some(self.state);
        }
        None
    }
    /// Back to engaged (a client resumed or recentered, the source restarted).
    pub fn reset(&mut self) {
        self.state = ClutchState::Engaged;
        self.since = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1.0 / 30.0;

    /// The paper's mapping only: threshold and scale, nothing else.
    fn papers() -> ScrollParams {
        let mut p = ScrollParams {
            hysteresis: 0.0,
            ..ScrollParams::default()
        };
        p.smoothing.enabled = false;
        p.acceleration.enabled = false;
        p.axis_lock.enabled = false;
        p.inertia.enabled = false;
        p
    }

    fn pipeline(f: impl FnOnce(&mut ScrollParams)) -> GesturePipeline {
        let mut p = papers();
        f(&mut p);
        GesturePipeline::new(&p)
    }

    /// Runs `input` at 30 fps; a missing scroll is zero.
    fn run(g: &mut GesturePipeline, input: &[Vec2]) -> Vec<Vec2> {
        input
            .iter()
            .enumerate()
            .map(|(i, v)| g.step(*v, true, i as f64 * DT).unwrap_or(Vec2::ZERO))
            .collect()
    }

    fn sum(v: &[Vec2]) -> Vec2 {
        v.iter()
            .fold(Vec2::ZERO, |s, d| Vec2::new(s.x + d.x, s.y + d.y))
    }

    /// A deterministic noise in [-1, 1].
    fn noise(i: usize) -> f64 {
        let x = (i as u64 + 1)
            .wrapping_mul(6364136223846793005)
            .rotate_left(29);
        (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }

    #[test]
    fn the_papers_rule_per_axis() {
        let mut g = pipeline(|p| {
            p.scale_x = 2.0;
            p.scale_y = 3.0;
            p.threshold_x = 1.0;
            p.threshold_y = 0.5;
        });
        // |vx| <= delta_x: no x scroll; vy above its own threshold scrolls.
        assert_eq!(
            g.step(Vec2::new(1.0, 0.625), true, 0.0),
            Some(Vec2::new(0.0, 1.875))
        );
        assert_eq!(
            g.step(Vec2::new(-1.5, 0.5), true, DT),
            Some(Vec2::new(-3.0, 0.0))
        );
        assert_eq!(g.step(Vec2::new(0.9, -0.4), true, 2.0 * DT), None);
        assert_eq!(
            g.step(Vec2::new(4.0, -2.0), true, 3.0 * DT),
            Some(Vec2::new(8.0, -6.0))
        );
    }

    #[test]
    fn inversion_flips_one_axis() {
        let mut g = pipeline(|p| {
            p.invert_y = true;
            p.threshold_x = 0.0;
            p.threshold_y = 0.0;
        });
        assert_eq!(
            g.step(Vec2::new(1.0, 2.0), true, 0.0),
            Some(Vec2::new(1.0, -2.0))
        );
        let mut g = pipeline(|p| p.invert_x = true);
        assert_eq!(
            g.step(Vec2::new(1.0, 2.0), true, 0.0),
            Some(Vec2::new(-1.0, 2.0))
        );
    }

    #[test]
    fn nothing_scrolls_while_lost() {
        let mut g = GesturePipeline::new(&ScrollParams::default());
        assert_eq!(g.step(Vec2::new(10.0, 10.0), false, 0.0), None);
        assert!(g.step(Vec2::new(10.0, 10.0), true, DT).is_some());
    }

    #[test]
    fn rest_with_noise_is_still_with_the_defaults() {
        // Hand tremor and estimation noise up to 0.3 px/frame, above the threshold at times.
        let mut g = GesturePipeline::new(&ScrollParams::default());
        let input: Vec<_> = (0..600)
            .map(|i| Vec2::new(0.3 * noise(i), 0.3 * noise(i + 1000)))
            .collect();
        assert_eq!(sum(&run(&mut g, &input)), Vec2::ZERO);
        // The paper's rule lets the same noise through.
        let mut paper = pipeline(|_| {});
        assert!(sum(&run(&mut paper, &input)).norm() > 0.0);
    }

    #[test]
    fn one_euro_passes_a_constant_and_keeps_the_distance() {
        let p = ScrollParams::default().smoothing;
        let mut f = OneEuro::new(p);
        // Rest, a 1 s move at 3 px/frame, rest: the output converges to the input and the
        // distance comes out nearly whole (a low-pass filter's gain at zero frequency is 1;
        // the cutoff that varies with speed makes it not exactly 1).
        let input: Vec<_> = (0..100)
            .map(|i| {
                if (10..40).contains(&i) {
                    Vec2::new(3.0, -1.0)
                } else {
                    Vec2::ZERO
                }
            })
            .collect();
        let out: Vec<_> = input.iter().map(|v| f.apply(*v, DT)).collect();
        assert!((out[39].x - 3.0).abs() < 0.01, "{:?}", out[39]);
        let total = sum(&out);
        assert!((total.x - 90.0).abs() < 1.8, "{total:?}");
        assert!((total.y + 30.0).abs() < 0.6, "{total:?}");
        assert!(out[99].norm() < 1e-6);
    }

    #[test]
    fn one_euro_steadies_slow_motion_and_follows_fast_motion() {
        let p = ScrollParams::default().smoothing;
        // Slow: 0.5 px/frame with +-0.3 noise. The noise's spread drops by more than half.
        let mut f = OneEuro::new(p);
        let out: Vec<f64> = (0..300)
            .map(|i| f.apply(Vec2::new(0.5 + 0.3 * noise(i), 0.0), DT).x)
            .collect();
        let spread = |v: &[f64]| {
            let m = v.iter().sum::<f64>() / v.len() as f64;
            (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
        };
        let raw: Vec<f64> = (0..300).map(|i| 0.5 + 0.3 * noise(i)).collect();
        assert!(
            spread(&out[30..]) < 0.5 * spread(&raw[30..]),
            "{} vs {}",
            spread(&out[30..]),
            spread(&raw[30..])
        );
        // Fast: a jump from 0 to 20 px/frame is followed within 3 frames to 90 %, faster than
        // the same filter without its speed term (beta = 0).
        let reach = |beta: f64| {
            let mut f = OneEuro::new(SmoothingParams { beta, ..p });
            f.apply(Vec2::ZERO, DT);
            (1..30)
                .find(|_| f.apply(Vec2::new(20.0, 0.0), DT).x >= 18.0)
                .unwrap()
        };
        assert!(reach(p.beta) <= 3, "{}", reach(p.beta));
        assert!(
            reach(p.beta) < reach(0.0),
            "{} {}",
            reach(p.beta),
            reach(0.0)
        );
    }

    #[test]
    fn dead_zone_hysteresis_starts_high_and_stops_low() {
        let mut d = DeadZone::new(Vec2::new(1.0, 1.0), 0.5);
        let xs = [1.2, 1.4, 1.6, 1.2, 1.01, 1.0, 1.2, 1.4];
        let out: Vec<f64> = xs
            .iter()
            .map(|x| d.apply(Vec2::new(*x, 0.0), DT).x)
            .collect();
        // Not above 1.5 yet; engaged at 1.6 and held down to 1.01; released at 1.0; 1.2 and
        // 1.4 are below the engage level again.
        assert_eq!(out, [0.0, 0.0, 1.6, 1.2, 1.01, 0.0, 0.0, 0.0]);
        // Per axis, and negative values alike.
        let mut d = DeadZone::new(Vec2::new(1.0, 0.1), 0.5);
        assert_eq!(d.apply(Vec2::new(-2.0, 0.12), DT), Vec2::new(-2.0, 0.0));
        assert_eq!(d.apply(Vec2::new(-1.1, 0.2), DT), Vec2::new(-1.1, 0.2));
        d.reset();
        assert_eq!(d.apply(Vec2::new(-1.1, 0.12), DT), Vec2::ZERO);
    }

    #[test]
    fn axis_lock_snaps_nearly_straight_motion() {
        let mut a = AxisLock::new(12.0);
        // 10 degrees off x: snapped; 10 degrees off y (negative): snapped; 30 degrees: kept.
        let (s, c) = (10f64.to_radians().sin(), 10f64.to_radians().cos());
        assert_eq!(
            a.apply(Vec2::new(5.0 * c, 5.0 * s), DT),
            Vec2::new(5.0 * c, 0.0)
        );
        assert_eq!(
            a.apply(Vec2::new(-5.0 * s, -5.0 * c), DT),
            Vec2::new(0.0, -5.0 * c)
        );
        let v = Vec2::new(30f64.to_radians().cos(), 30f64.to_radians().sin());
        assert_eq!(a.apply(v, DT), v);
        // A wobbly vertical sweep scrolls straight down with the lock, sideways without it.
        let sweep: Vec<_> = (0..60).map(|i| Vec2::new(0.4 * noise(i), 4.0)).collect();
        let mut locked = pipeline(|p| p.axis_lock.enabled = true);
        let mut free = pipeline(|_| {});
        assert_eq!(sum(&run(&mut locked, &sweep)).x, 0.0);
        assert!(sum(&run(&mut free, &sweep)).x.abs() > 0.0);
    }

    #[test]
    fn acceleration_is_one_when_slow_and_grows_with_speed() {
        let a = Acceleration {
            params: ScrollParams::default().acceleration,
        };
        assert_eq!(a.gain(0.0), 1.0);
        assert_eq!(a.gain(100.0), 1.0);
        assert!((a.gain(350.0) - 2.5).abs() < 1e-12);
        assert_eq!(a.gain(600.0), 4.0);
        assert_eq!(a.gain(5000.0), 4.0);
        // The same 60 px travelled slowly (2 px/frame = 60 px/s) and fast (20 px/frame =
        // 600 px/s): the fast one scrolls further.
        let mut g = pipeline(|p| p.acceleration.enabled = true);
        let slow = sum(&run(&mut g, &[Vec2::new(0.0, 2.0); 30])).y;
        g.reset();
        let fast = sum(&run(&mut g, &[Vec2::new(0.0, 20.0); 3])).y;
        assert!((slow - 60.0).abs() < 1e-9, "{slow}");
        assert!((fast - 60.0 * a.gain(600.0)).abs() < 1e-9, "{fast}");
    }

    #[test]
    fn inertia_flings_after_a_quick_release_and_stops_with_friction() {
        let p = InertiaParams {
            enabled: true,
            ..ScrollParams::default().inertia
        };
        let mut g = pipeline(|s| s.inertia = p);
        // A quick flick: 30 px/frame (900 px/s) for 5 frames, then the camera stops.
        let mut input = vec![Vec2::new(0.0, 30.0); 5];
        input.extend(vec![Vec2::ZERO; 120]);
        let out = run(&mut g, &input);
        // The fling goes on after the release and slows down every frame.
        assert!(out[5].y > 25.0 && out[5].y < 30.0, "{:?}", out[5]);
        assert!(
            out[5..40]
                .windows(2)
                .all(|w| w[1].y < w[0].y || w[1].y == 0.0)
        );
        // It ends (below the stop speed), and travels about speed / friction.
        assert_eq!(out[119], Vec2::ZERO);
        let fling = sum(&out[5..]).y;
        assert!((fling - 900.0 / p.friction).abs() < 30.0, "{fling}");
        // A slow stop (3 px/frame = 90 px/s) does not fling.
        g.reset();
        let mut slow = vec![Vec2::new(0.0, 3.0); 30];
        slow.extend(vec![Vec2::ZERO; 10]);
        let out = run(&mut g, &slow);
        assert!(out[30..].iter().all(|v| v.is_zero()));
        // Moving again cancels a fling, and so does losing track.
        let mut g = pipeline(|s| s.inertia = p);
        let mut input = vec![Vec2::new(0.0, 30.0); 5];
        input.extend(vec![Vec2::ZERO; 3]);
        let out = run(&mut g, &input);
        assert!(out[7].y > 0.0);
        assert_eq!(
            g.step(Vec2::new(0.0, 2.0), true, 8.0 * DT),
            Some(Vec2::new(0.0, 2.0))
        );
        assert_eq!(g.step(Vec2::ZERO, true, 9.0 * DT), None);
        let mut g = pipeline(|s| s.inertia = p);
        run(&mut g, &input[..6]);
        assert_eq!(g.step(Vec2::ZERO, false, 6.0 * DT), None);
        assert_eq!(g.step(Vec2::ZERO, true, 7.0 * DT), None);
    }

    #[test]
    fn time_steps_come_from_the_timestamps() {
        // At 15 fps the same speed in px/s is twice the px/frame: acceleration sees px/s.
        let mut g = pipeline(|p| p.acceleration.enabled = true);
        let a = Acceleration {
            params: ScrollParams::default().acceleration,
        };
        assert_eq!(
            g.step(Vec2::new(20.0, 0.0), true, 0.0).unwrap().x,
            20.0 * a.gain(600.0)
        );
        let d = g.step(Vec2::new(20.0, 0.0), true, 1.0 / 15.0).unwrap().x;
        assert!((d - 20.0 * a.gain(300.0)).abs() < 1e-9, "{d}");
    }

    #[test]
    fn the_defaults_follow_a_sweep_and_stop_soon_after() {
        let mut g = GesturePipeline::new(&ScrollParams::default());
        // Rest, a 1 s vertical sweep at 3 px/frame with a little sideways wobble, rest (at
        // most 99 px/s: below the acceleration's knee, gain 1).
        let mut input = vec![Vec2::ZERO; 15];
        input.extend((0..30).map(|i| Vec2::new(0.3 * noise(i), 3.0 + 0.3 * noise(i + 50))));
        input.extend(vec![Vec2::ZERO; 30]);
        let out = run(&mut g, &input);
        let total = sum(&out);
        // Nearly all the distance, all of it vertical; nothing before the sweep, and scrolling
        // stops within 6 frames (0.2 s) of its end.
        assert!((total.y - 90.0).abs() < 2.0, "{total:?}");
        assert_eq!(total.x, 0.0);
        assert!(out[..15].iter().all(|v| v.is_zero()));
        assert!(out[51..].iter().all(|v| v.is_zero()), "{:?}", &out[45..55]);
    }

    #[test]
    fn clutch_holds_after_a_long_loss_until_tracking_is_stable() {
        let mut c = Clutch::new(ScrollParams::default().auto_pause);
        let frames = |c: &mut Clutch, tracking: bool, from: usize, n: usize| {
            (from..from + n)
                .filter_map(|i| c.update(tracking, i as f64 * DT).map(|s| (i, s)))
                .collect::<Vec<_>>()
        };
        // A short loss (0.5 s) does not hold.
        assert!(frames(&mut c, false, 0, 15).is_empty());
        assert!(frames(&mut c, true, 15, 10).is_empty());
        // 1 s lost holds, at the frame that completes the second.
        assert_eq!(frames(&mut c, false, 25, 40), [(55, ClutchState::Held)]);
        // Tracking flickers back for 0.3 s: still held. Then 0.5 s stable: engaged.
        assert!(frames(&mut c, true, 65, 9).is_empty());
        assert!(frames(&mut c, false, 74, 2).is_empty());
        assert_eq!(frames(&mut c, true, 76, 30), [(91, ClutchState::Engaged)]);
        // Off: never holds.
        let mut off = Clutch::new(AutoPauseParams {
            enabled: false,
            ..ScrollParams::default().auto_pause
        });
        assert!(frames(&mut off, false, 0, 300).is_empty());
    }
}
