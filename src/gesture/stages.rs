//! The gesture pipeline's stages, in the order they run (see [`super`]): 1-euro smoothing,
//! the dead zone, the axis lock, acceleration, the gain, inertia. Each is a [`Stage`].

use super::params::{AccelerationParams, InertiaParams, SmoothingParams};
use super::{Stage, Vec2};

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
