//! The simulated user: a hand that sees the window and the target and moves the camera.
//!
//! The model is the stochastic optimized-submovement model of Meyer, Abrams, Kornblum, Wright
//! and Smith (1988, "Optimality in human motor performance: ideal control of rapid aimed
//! movements", Psychological Review 95(3)): an aimed movement is a sequence of submovements,
//! each aimed at the target's centre, each ending with a Gaussian error whose standard
//! deviation grows with the submovement's mean speed (sigma = k * D / T); when one ends off
//! target, another is made from where it ended, after the time it takes to see where that is.
//! Each submovement follows the minimum-jerk profile (Flash and Hogan 1985), and its duration
//! grows as the square root of the distance over the tolerance, as the model's optimum
//! (T = t0 + c * sqrt(D / W)). On top: a reaction time when a target appears, physiological
//! tremor (about 8-12 Hz, Elble and Koller 1990) and the user's estimate of the gain (page
//! pixels per camera pixel), learnt from each submovement's outcome as a user adapts to a
//! pointer's speed. Pure: the caller owns the clock and the camera.

use super::task::Point;
use crate::synth::Rng;
use serde::Serialize;

/// The hand's constants (seconds, page pixels).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HandParams {
    /// Reaction time to a new target: mean and standard deviation.
    pub reaction_s: f64,
    pub reaction_sd_s: f64,
    /// Seeing where a submovement ended before planning the next.
    pub feedback_s: f64,
    /// Submovement duration T = t0 + c * sqrt(D / W).
    pub t0_s: f64,
    pub c_s: f64,
    /// Endpoint noise: sigma = k * D / T along the movement, times `across` across it.
    pub k_s: f64,
    pub across: f64,
    /// Tremor amplitude (camera pixels, per axis) and frequency.
    pub tremor_px: f64,
    pub tremor_hz: f64,
    /// How much of a gain error one submovement corrects (0: never learns).
    pub learning: f64,
    /// The next submovement waits for the window to be slower than this (page px/s), at most
    /// `max_wait_s` (so that a fling is seen out).
    pub settle_px_s: f64,
    pub max_wait_s: f64,
}

impl Default for HandParams {
    fn default() -> Self {
        HandParams {
            reaction_s: 0.25,
            reaction_sd_s: 0.04,
            feedback_s: 0.12,
            t0_s: 0.15,
            c_s: 0.12,
            k_s: 0.05,
            across: 0.6,
            tremor_px: 0.12,
            tremor_hz: 9.0,
            learning: 0.4,
            settle_px_s: 40.0,
            max_wait_s: 1.0,
        }
    }
}

/// What the user sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// The window's centre (the cursor) and the target, page pixels.
    pub cursor: Point,
    pub target: Point,
    /// How fast the window moves, page px/s.
    pub speed: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Submovement {
    t0: f64,
    duration: f64,
    /// Camera position at the start, and the displacement aimed at (camera px).
    from: Point,
    delta: Point,
    cursor_at_start: Point,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Until the target is seen.
    Reacting {
        until: f64,
    },
    Moving(Submovement),
    /// The last submovement ended: see where, wait for the window to settle.
    Settling {
        since: f64,
    },
}

/// The hand's state.
#[derive(Debug, Clone)]
pub struct Hand {
    p: HandParams,
    rng: Rng,
    phase: Phase,
    /// The camera's position without tremor, camera pixels.
    camera: Point,
    /// The estimated gain per axis (page px per camera px, signed).
    gain: Point,
    /// The tolerance the user aims within (page px), for the duration law.
    width: f64,
    tremor_phase: [f64; 4],
    submovements: u32,
    /// The gain the hand starts believing: its estimate stays within a factor 4 of it.
    nominal: Point,
    /// Where the camera can go (the photograph's extent), camera pixels.
    bounds: (Point, Point),
}

/// The minimum-jerk profile: the fraction of the way done at fraction `s` of the time.
fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

impl Hand {
    /// A hand at camera position `camera` that believes the gain is `gain` and aims within
    /// `width` page pixels; `seed` makes its noise.
    pub fn new(p: HandParams, seed: u64, camera: Point, gain: Point, width: f64) -> Hand {
        let mut rng = Rng::new(seed ^ 0x0068_616e_6400);
        let tremor_phase = std::array::from_fn(|_| rng.uniform() * std::f64::consts::TAU);
        Hand {
            p,
            rng,
            phase: Phase::Reacting { until: 0.0 },
            camera,
            gain,
            width,
            tremor_phase,
            submovements: 0,
            nominal: gain,
            bounds: (
                Point::new(f64::MIN, f64::MIN),
                Point::new(f64::MAX, f64::MAX),
            ),
        }
    }

    /// The camera cannot leave `lo`..`hi` (the edges of what it looks at): a submovement aims
    /// within them, as a hand stops at the end of its reach.
    pub fn confine(&mut self, lo: Point, hi: Point) {
        self.bounds = (lo, hi);
    }

    fn inside(&self, p: Point) -> Point {
        let (lo, hi) = self.bounds;
        Point::new(p.x.clamp(lo.x, hi.x), p.y.clamp(lo.y, hi.y))
    }

    /// A new target appears at `t`.
    pub fn target_appeared(&mut self, t: f64) {
        let rt = (self.p.reaction_s + self.p.reaction_sd_s * self.rng.normal()).max(0.1);
        // A movement under way is stopped where it is.
        if let Phase::Moving(m) = self.phase {
            self.camera = self.planned(&m, t);
        }
        self.phase = Phase::Reacting { until: t + rt };
    }

    /// Submovements made so far.
    pub fn submovements(&self) -> u32 {
        self.submovements
    }

    fn planned(&self, m: &Submovement, t: f64) -> Point {
        let f = min_jerk((t - m.t0) / m.duration);
        Point::new(m.from.x + m.delta.x * f, m.from.y + m.delta.y * f)
    }

    /// Where the camera is at `t` (camera pixels), having seen `view`.
    pub fn step(&mut self, t: f64, view: View) -> Point {
        match self.phase {
            Phase::Reacting { until } if t >= until => self.plan(t, view),
            Phase::Moving(m) if t >= m.t0 + m.duration => {
                self.camera = Point::new(m.from.x + m.delta.x, m.from.y + m.delta.y);
                self.learn(&m, view.cursor);
                self.phase = Phase::Settling { since: t };
            }
            Phase::Moving(m) => self.camera = self.planned(&m, t),
            Phase::Settling { since } => {
                let seen = t - since >= self.p.feedback_s;
                let still = view.speed < self.p.settle_px_s || t - since >= self.p.max_wait_s;
                if seen && still {
                    self.plan(t, view);
                }
            }
            Phase::Reacting { .. } => {}
        }
        let tremor = self.tremor(t);
        Point::new(self.camera.x + tremor.x, self.camera.y + tremor.y)
    }

    /// Two sinusoids per axis in the physiological band.
    fn tremor(&self, t: f64) -> Point {
        let w = std::f64::consts::TAU * self.p.tremor_hz;
        let ph = &self.tremor_phase;
        let a = self.p.tremor_px;
        Point::new(
            a * ((w * t + ph[0]).sin() + 0.5 * (1.3 * w * t + ph[1]).sin()),
            a * ((1.1 * w * t + ph[2]).sin() + 0.5 * (0.8 * w * t + ph[3]).sin()),
        )
    }

    /// The next submovement, toward the target seen now.
    fn plan(&mut self, t: f64, view: View) {
        let (ex, ey) = (view.target.x - view.cursor.x, view.target.y - view.cursor.y);
        let d = ex.hypot(ey).max(1e-9);
        let duration = self.p.t0_s + self.p.c_s * (d / self.width).sqrt();
        let sigma = self.p.k_s * d / duration;
        let (along, across) = (
            sigma * self.rng.normal(),
            sigma * self.p.across * self.rng.normal(),
        );
        let (ux, uy) = (ex / d, ey / d);
        let aim = Point::new(ex + along * ux - across * uy, ey + along * uy + across * ux);
        let to = self.inside(Point::new(
            self.camera.x + aim.x / self.gain.x,
            self.camera.y + aim.y / self.gain.y,
        ));
        let m = Submovement {
            t0: t,
            duration,
            from: self.camera,
            delta: Point::new(to.x - self.camera.x, to.y - self.camera.y),
            cursor_at_start: view.cursor,
        };
        self.submovements += 1;
        self.phase = Phase::Moving(m);
    }

    /// Adapts the gain estimate to what the submovement `m` did to the window.
    fn learn(&mut self, m: &Submovement, cursor: Point) {
        let moved = Point::new(
            cursor.x - m.cursor_at_start.x,
            cursor.y - m.cursor_at_start.y,
        );
        // Seen: page / cam, with the belief's sign; the belief stays within a factor 4 of
        // the nominal gain (a user knows the pointer's speed roughly).
        let adapt = |g: f64, nominal: f64, page: f64, cam: f64, lr: f64| {
            if cam.abs() < 3.0 {
                return g;
            }
            let n = nominal.abs();
            let seen = (page / cam).abs().clamp(n / 4.0, n * 4.0) * nominal.signum();
            g + lr * (seen - g)
        };
        let lr = self.p.learning;
        self.gain = Point::new(
            adapt(self.gain.x, self.nominal.x, moved.x, m.delta.x, lr),
            adapt(self.gain.y, self.nominal.y, moved.y, m.delta.y, lr),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A direct mapping: the window moves as the camera times `gain`, no lag.
    fn run(gain: f64, believed: f64, seconds: f64) -> (Hand, Vec<(f64, Point)>) {
        let mut hand = Hand::new(
            HandParams::default(),
            1,
            Point::new(0.0, 0.0),
            Point::new(believed, believed),
            32.0,
        );
        let target = Point::new(300.0, -200.0);
        let mut path = Vec::new();
        let mut cursor = Point::new(0.0, 0.0);
        hand.target_appeared(0.0);
        for k in 0..(seconds * 30.0) as usize {
            let t = k as f64 / 30.0;
            let cam = hand.step(
                t,
                View {
                    cursor,
                    target,
                    speed: 0.0,
                },
            );
            cursor = Point::new(cam.x * gain, cam.y * gain);
            path.push((t, cursor));
        }
        (hand, path)
    }

    #[test]
    fn the_hand_waits_its_reaction_time_then_reaches_the_target() {
        let (hand, path) = run(1.0, 1.0, 4.0);
        // Still (but for tremor) for the reaction time.
        assert!(
            path[4].1.distance(Point::new(0.0, 0.0)) < 1.0,
            "{:?}",
            path[4]
        );
        let end = path.last().unwrap().1;
        assert!(end.distance(Point::new(300.0, -200.0)) < 16.0, "{end:?}");
        assert!(hand.submovements() >= 1);
    }

    #[test]
    fn a_wrong_gain_is_learnt_from_the_outcome() {
        // The window moves twice as far as the hand believes: it overshoots, then adapts.
        let (hand, path) = run(2.0, 1.0, 8.0);
        let end = path.last().unwrap().1;
        assert!(end.distance(Point::new(300.0, -200.0)) < 16.0, "{end:?}");
        assert!(hand.gain.x > 1.5 && hand.gain.y > 1.5, "{:?}", hand.gain);
    }

    #[test]
    fn min_jerk_goes_from_rest_to_rest() {
        assert_eq!(min_jerk(0.0), 0.0);
        assert_eq!(min_jerk(1.0), 1.0);
        assert!((min_jerk(0.5) - 0.5).abs() < 1e-12);
        assert!(min_jerk(0.01) < 1e-4);
    }
}
