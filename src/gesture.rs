//! From device motion to scroll deltas: pure code, a small pipeline of stages.
//!
//! The paper's rule is the whole pipeline today: per axis `d = lambda * v` if `|v| > delta`,
//! else 0 (`scale` is lambda, `threshold` is delta), then the optional inversion. Smoothing and
//! acceleration join as further [`Stage`]s.

/// A 2-D value flowing through the pipeline, in pixels per frame.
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
}

/// Scroll settings, per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScrollParams {
    /// lambda: scroll pixels per source pixel of device motion.
    pub scale_x: f64,
    pub scale_y: f64,
    /// delta: motion at or below this magnitude (source pixels per frame) does not scroll.
    pub threshold_x: f64,
    pub threshold_y: f64,
    pub invert_x: bool,
    pub invert_y: bool,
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
        }
    }
}

/// One step of the gesture pipeline.
pub trait Stage: Send {
    /// Transforms one frame's value.
    fn apply(&mut self, v: Vec2) -> Vec2;
    /// Forgets any state (called when tracking is lost or resumes).
    fn reset(&mut self) {}
}

/// The paper's sensitivity threshold delta, per axis: `|v| <= delta` gives 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Threshold {
    pub x: f64,
    pub y: f64,
}

impl Stage for Threshold {
    fn apply(&mut self, v: Vec2) -> Vec2 {
        let gate = |value: f64, delta: f64| if value.abs() > delta { value } else { 0.0 };
        Vec2::new(gate(v.x, self.x), gate(v.y, self.y))
    }
}

/// The paper's lambda, per axis, with the sign of the inversion folded in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gain {
    pub x: f64,
    pub y: f64,
}

impl Stage for Gain {
    fn apply(&mut self, v: Vec2) -> Vec2 {
        Vec2::new(v.x * self.x, v.y * self.y)
    }
}

/// The ordered stages from device motion to a scroll delta.
pub struct GesturePipeline {
    stages: Vec<Box<dyn Stage>>,
}

impl GesturePipeline {
    /// The paper's mapping: threshold, then scale (and inversion).
    pub fn new(params: &ScrollParams) -> GesturePipeline {
        let sign = |invert: bool| if invert { -1.0 } else { 1.0 };
        GesturePipeline {
            stages: vec![
                Box::new(Threshold {
                    x: params.threshold_x,
                    y: params.threshold_y,
                }),
                Box::new(Gain {
                    x: params.scale_x * sign(params.invert_x),
                    y: params.scale_y * sign(params.invert_y),
                }),
            ],
        }
    }

    /// Maps one frame's device motion; `None` when nothing should scroll. While `tracking` is
    /// false the motion is not trusted: nothing scrolls and every stage is reset.
    pub fn step(&mut self, motion: Vec2, tracking: bool) -> Option<Vec2> {
        if !tracking {
            self.reset();
            return None;
        }
        let out = self
            .stages
            .iter_mut()
            .fold(motion, |v, stage| stage.apply(v));
        (out.x != 0.0 || out.y != 0.0).then_some(out)
    }

    pub fn reset(&mut self) {
        for stage in &mut self.stages {
            stage.reset();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pipeline(f: impl FnOnce(&mut ScrollParams)) -> GesturePipeline {
        let mut p = ScrollParams::default();
        f(&mut p);
        GesturePipeline::new(&p)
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
            g.step(Vec2::new(1.0, 0.625), true),
            Some(Vec2::new(0.0, 1.875))
        );
        assert_eq!(
            g.step(Vec2::new(-1.5, 0.5), true),
            Some(Vec2::new(-3.0, 0.0))
        );
        assert_eq!(g.step(Vec2::new(0.9, -0.4), true), None);
        assert_eq!(
            g.step(Vec2::new(4.0, -2.0), true),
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
            g.step(Vec2::new(1.0, 2.0), true),
            Some(Vec2::new(1.0, -2.0))
        );
        let mut g = pipeline(|p| p.invert_x = true);
        assert_eq!(
            g.step(Vec2::new(1.0, 2.0), true),
            Some(Vec2::new(-1.0, 2.0))
        );
    }

    #[test]
    fn nothing_scrolls_while_lost() {
        let mut g = pipeline(|_| {});
        assert_eq!(g.step(Vec2::new(10.0, 10.0), false), None);
        assert!(g.step(Vec2::new(10.0, 10.0), true).is_some());
    }

    #[test]
    fn rest_below_the_default_threshold_is_still() {
        let mut g = pipeline(|_| {});
        for i in 0..100 {
            let jitter = 0.2 * ((i as f64) * 0.7).sin();
            assert_eq!(g.step(Vec2::new(jitter, -jitter), true), None);
        }
    }
}
