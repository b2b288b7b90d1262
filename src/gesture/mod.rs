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
//! [`AutoPause`], beside the pipeline: a long loss of tracking (lens covered) holds scrolling
//! off until tracking has been stable again for a while. (The clutch is the user's own pause:
//! `camscroll ctl pause` and `resume`, the flow worker's.)
//!
//! Files: `params.rs` the settings (also the `[scroll]` section), `stages.rs` the stages,
//! `auto_pause.rs` the auto-pause; the pipeline that runs the stages in order is here.

mod auto_pause;
mod params;
mod stages;
#[cfg(test)]
mod tests;

pub use auto_pause::{AutoPause, AutoPauseState};
pub use params::*;
pub use stages::{Acceleration, AxisLock, DeadZone, Gain, Inertia, OneEuro};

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
    pub(crate) fn scaled(self, k: f64) -> Vec2 {
        Vec2::new(self.x * k, self.y * k)
    }
}
/// One step of the gesture pipeline.
pub trait Stage: Send {
    /// Transforms one frame's value; `dt` is the time since the previous frame, seconds (> 0).
    fn apply(&mut self, v: Vec2, dt: f64) -> Vec2;
    /// Forgets any state (called when tracking is lost, resumes or restarts).
    fn reset(&mut self) {}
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
