//! The simulated user: a hand that sees the window and the target and moves the camera.
//!
//! The model is the stochastic optimized-submovement model of Meyer, Abrams, Kornblum, Wright
//! and Smith (1988, "Optimality in human motor performance: ideal control of rapid aimed
//! movements", Psychological Review 95(3)): an aimed movement is a sequence of submovements,
//! each aimed at the target's centre, each ending with a Gaussian error whose standard
//! deviation grows with the submovement's mean speed (sigma = k * D / T, Schmidt et al. 1979);
//! when one ends off target, another is made from where it ended, after the time it takes to
//! see where that is. Each submovement follows the minimum-jerk profile (Flash and Hogan
//! 1985), and its duration grows as the square root of the distance over the tolerance, as
//! the model's optimum (T = t0 + c * sqrt(D / W)). On top:
//!
//! - a reaction time when a target appears;
//! - physiological tremor (two sinusoids per axis in the 8-12 Hz band, Elble and Koller 1990)
//!   and a slow postural drift (an Ornstein-Uhlenbeck wander), always there, at rest too;
//! - the user's belief of the gain (page pixels per camera pixel) as a function of the
//!   distance aimed at, learnt from each submovement's outcome (a visuomotor gain adaptation
//!   that generalises to nearby amplitudes), so that a speed-dependent gain is learnt too;
//! - a reach: the hand moves the camera only so far from its comfortable posture (and the
//!   camera sees only so much of the scene). When a movement would go beyond it, the user
//!   clutches as with a mouse lifted off the table: presses the pause key (`camscroll ctl
//!   toggle` bound to a key), brings the camera back, presses it again, and aims anew;
//! - a rest between targets: the hand holds still (with its tremor and drift) and the
//!   window should not move.
//!
//! The constants of each simulated subject are drawn from published distributions
//! ([`super::subject`]). Pure: the caller owns the clock and the camera.

use super::task::Point;
use crate::synth::Rng;
use serde::Serialize;

/// A subject's motor constants (seconds, page pixels, camera pixels).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HandParams {
    /// Reaction time to a new target: this subject's mean and the trial-to-trial spread.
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
    /// Postural drift: the wander's standard deviation (camera pixels, per axis) and time
    /// constant.
    pub drift_px: f64,
    pub drift_tau_s: f64,
    /// How much of a gain error one submovement corrects (0: never learns).
    pub learning: f64,
    /// The next submovement waits for the window to be slower than this (page px/s), at most
    /// `max_wait_s` (so that a fling is seen out).
    pub settle_px_s: f64,
    pub max_wait_s: f64,
    /// How far the camera goes from the comfortable posture (camera pixels, per axis).
    pub reach_x_px: f64,
    pub reach_y_px: f64,
    /// One press of the pause key (the clutch), seconds.
    pub key_s: f64,
}

impl Default for HandParams {
    /// The panel's median subject.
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
            tremor_hz: 10.0,
            drift_px: 0.4,
            drift_tau_s: 1.0,
            learning: 0.3,
            settle_px_s: 40.0,
            max_wait_s: 1.0,
            reach_x_px: 107.0,
            reach_y_px: 80.0,
            key_s: 0.28,
        }
    }
}

/// What the user sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// The window's centre (the cursor) and the target (None while resting), page pixels.
    pub cursor: Point,
    pub target: Option<Point>,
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
    /// The page distance aimed at (for the gain belief); 0 for a clutch's repositioning.
    aimed: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Holding still between targets (and before the first), since then.
    Resting {
        since: f64,
    },
    /// The target was hit during this submovement: it is carried out (a movement under way
    /// cannot be stopped at once), then the hand rests.
    Finishing(Submovement),
    /// Until the target is seen.
    Reacting {
        until: f64,
    },
    Moving(Submovement),
    /// The last submovement ended: see where, wait for the window to settle.
    Settling {
        since: f64,
    },
    /// The clutch: pressing the key (out), bringing the camera back with the clutch out,
    /// pressing it again (in).
    ClutchOut {
        until: f64,
        back: Point,
    },
    Repositioning(Submovement),
    ClutchIn {
        until: f64,
    },
}

/// Bins of the gain belief: page distances 2^1 .. 2^11 px, one per octave.
const BINS: usize = 11;

/// The hand's state.
#[derive(Debug, Clone)]
pub struct Hand {
    p: HandParams,
    rng: Rng,
    phase: Phase,
    /// The camera's position without tremor and drift, camera pixels from the posture.
    camera: Point,
    /// The believed gain per axis (page px per camera px, signed), per octave of distance.
    gain: [Point; BINS],
    /// The tolerance the user aims within (page px), for the duration law.
    width: f64,
    tremor_phase: [f64; 4],
    drift: Point,
    drift_t: f64,
    submovements: u32,
    clutches: u32,
    /// The gain the hand starts believing: its estimate stays within a factor 8 of it.
    nominal: Point,
    /// Where the camera can go (the reach), camera pixels.
    bounds: (Point, Point),
}

/// The minimum-jerk profile: the fraction of the way done at fraction `s` of the time.
fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

/// The belief's bin position (fractional) of a page distance.
fn bin_of(distance: f64) -> f64 {
    (distance.max(2.0).log2() - 1.0).clamp(0.0, (BINS - 1) as f64)
}

impl Hand {
    /// A hand at the posture that believes the gain is `gain` and aims within `width` page
    /// pixels; `seed` makes its noise. It rests until the first target appears.
    pub fn new(p: HandParams, seed: u64, gain: Point, width: f64) -> Hand {
        let mut rng = Rng::new(seed ^ 0x0068_616e_6400);
        let tremor_phase = std::array::from_fn(|_| rng.uniform() * std::f64::consts::TAU);
        let drift = Point::new(p.drift_px * rng.normal(), p.drift_px * rng.normal());
        let (rx, ry) = (p.reach_x_px, p.reach_y_px);
        Hand {
            p,
            rng,
            phase: Phase::Resting { since: 0.0 },
            camera: Point::new(0.0, 0.0),
            gain: [gain; BINS],
            width,
            tremor_phase,
            drift,
            drift_t: 0.0,
            submovements: 0,
            clutches: 0,
            nominal: gain,
            bounds: (Point::new(-rx, -ry), Point::new(rx, ry)),
        }
    }

    fn inside(&self, p: Point) -> Point {
        let (lo, hi) = self.bounds;
        Point::new(p.x.clamp(lo.x, hi.x), p.y.clamp(lo.y, hi.y))
    }

    /// A new target appears at `t`.
    pub fn target_appeared(&mut self, t: f64) {
        let rt = (self.p.reaction_s + self.p.reaction_sd_s * self.rng.normal()).max(0.1);
        self.stop(t);
        self.phase = Phase::Reacting { until: t + rt };
    }

    /// The target was hit (or its time ran out) at `t`: the hand finishes the submovement
    /// under way, then holds still until the next.
    pub fn rest(&mut self, t: f64) {
        self.phase = match self.phase {
            Phase::Moving(m) => Phase::Finishing(m),
            _ => {
                self.stop(t);
                Phase::Resting { since: t }
            }
        };
    }

    /// How long the hand has been holding still between targets, at `t` (0 if it is not).
    pub fn rested_for(&self, t: f64) -> f64 {
        match self.phase {
            Phase::Resting { since } => (t - since).max(0.0),
            _ => 0.0,
        }
    }

    /// A movement under way is stopped where it is; a clutch under way is finished (the
    /// camera where it is, the key released).
    fn stop(&mut self, t: f64) {
        if let Phase::Moving(m) | Phase::Repositioning(m) | Phase::Finishing(m) = self.phase {
            self.camera = Self::planned(&m, t);
        }
    }

    /// Submovements made so far (a clutch's repositioning not counted).
    pub fn submovements(&self) -> u32 {
        self.submovements
    }

    /// Clutches made so far.
    pub fn clutches(&self) -> u32 {
        self.clutches
    }

    /// The clutch is out: the pause key has been pressed and not yet pressed again.
    pub fn clutch_out(&self) -> bool {
        matches!(self.phase, Phase::Repositioning(_) | Phase::ClutchIn { .. })
    }

    /// The hand means to hold still now (resting or seeing a new target): any scroll is
    /// unintended.
    pub fn still(&self) -> bool {
        matches!(self.phase, Phase::Resting { .. } | Phase::Reacting { .. })
    }

    fn planned(m: &Submovement, t: f64) -> Point {
        let f = min_jerk((t - m.t0) / m.duration);
        Point::new(m.from.x + m.delta.x * f, m.from.y + m.delta.y * f)
    }

    /// Where the camera is at `t` (camera pixels from the posture), having seen `view`.
    pub fn step(&mut self, t: f64, view: View) -> Point {
        match self.phase {
            Phase::Reacting { until } if t >= until => self.plan(t, view),
            Phase::Moving(m) if t >= m.t0 + m.duration => {
                self.camera = Point::new(m.from.x + m.delta.x, m.from.y + m.delta.y);
                self.learn(&m, view.cursor);
                self.phase = Phase::Settling { since: t };
            }
            Phase::Moving(m) | Phase::Repositioning(m) | Phase::Finishing(m)
                if t < m.t0 + m.duration =>
            {
                self.camera = Self::planned(&m, t)
            }
            Phase::Finishing(m) => {
                self.camera = Point::new(m.from.x + m.delta.x, m.from.y + m.delta.y);
                self.phase = Phase::Resting { since: t };
            }
            Phase::Repositioning(m) => {
                self.camera = Point::new(m.from.x + m.delta.x, m.from.y + m.delta.y);
                self.phase = Phase::ClutchIn {
                    until: t + self.p.key_s,
                };
            }
            Phase::Settling { since } => {
                let seen = t - since >= self.p.feedback_s;
                let still = view.speed < self.p.settle_px_s || t - since >= self.p.max_wait_s;
                if seen && still {
                    self.plan(t, view);
                }
            }
            Phase::ClutchOut { until, back } if t >= until => self.reposition(t, back),
            // Pressed again: the movement is seen anew.
            Phase::ClutchIn { until } if t >= until => self.phase = Phase::Settling { since: t },
            _ => {}
        }
        let tremor = self.tremor(t);
        let drift = self.drift(t);
        Point::new(
            self.camera.x + tremor.x + drift.x,
            self.camera.y + tremor.y + drift.y,
        )
    }

    /// Two sinusoids per axis in the physiological band.
    fn tremor(&self, t: f64) -> Point {
        let w = std::f64::consts::TAU * self.p.tremor_hz;
        let ph = &self.tremor_phase;
        let a = self.p.tremor_px;
        Point::new(
            a * ((w * t + ph[0]).sin() + 0.5 * (1.13 * w * t + ph[1]).sin()),
            a * ((1.07 * w * t + ph[2]).sin() + 0.5 * (0.87 * w * t + ph[3]).sin()),
        )
    }

    /// The postural drift at `t` (times never go back): an Ornstein-Uhlenbeck process,
    /// sampled exactly.
    fn drift(&mut self, t: f64) -> Point {
        let dt = t - self.drift_t;
        if dt > 0.0 {
            self.drift_t = t;
            let a = (-dt / self.p.drift_tau_s).exp();
            let s = self.p.drift_px * (1.0 - a * a).sqrt();
            self.drift = Point::new(
                self.drift.x * a + s * self.rng.normal(),
                self.drift.y * a + s * self.rng.normal(),
            );
        }
        self.drift
    }

    /// The believed gain for a page distance `d`, interpolated between octaves.
    fn believed(&self, d: f64) -> Point {
        let b = bin_of(d);
        let (i, f) = (b.floor() as usize, b.fract());
        let j = (i + 1).min(BINS - 1);
        let (a, c) = (self.gain[i], self.gain[j]);
        Point::new(a.x + (c.x - a.x) * f, a.y + (c.y - a.y) * f)
    }

    /// The next submovement, toward the target seen now (none while resting).
    fn plan(&mut self, t: f64, view: View) {
        let Some(target) = view.target else {
            self.phase = Phase::Resting { since: t };
            return;
        };
        let (ex, ey) = (target.x - view.cursor.x, target.y - view.cursor.y);
        let d = ex.hypot(ey).max(1e-9);
        let g = self.believed(d);
        let wanted = Point::new(self.camera.x + ex / g.x, self.camera.y + ey / g.y);
        if self.inside(wanted) != wanted {
            // Out of reach: clutch, and bring the camera back so that the movement is
            // centred on the posture (as far as the reach allows).
            let half = Point::new(-ex / g.x / 2.0, -ey / g.y / 2.0);
            let back = self.inside(half);
            if back.distance(self.camera) > 4.0 {
                self.clutches += 1;
                self.phase = Phase::ClutchOut {
                    until: t + self.p.key_s,
                    back,
                };
                return;
            }
        }
        let duration = self.p.t0_s + self.p.c_s * (d / self.width).sqrt();
        let sigma = self.p.k_s * d / duration;
        let (along, across) = (
            sigma * self.rng.normal(),
            sigma * self.p.across * self.rng.normal(),
        );
        let (ux, uy) = (ex / d, ey / d);
        let aim = Point::new(ex + along * ux - across * uy, ey + along * uy + across * ux);
        let to = self.inside(Point::new(
            self.camera.x + aim.x / g.x,
            self.camera.y + aim.y / g.y,
        ));
        self.submovements += 1;
        self.phase = Phase::Moving(Submovement {
            t0: t,
            duration,
            from: self.camera,
            delta: Point::new(to.x - self.camera.x, to.y - self.camera.y),
            cursor_at_start: view.cursor,
            aimed: d,
        });
    }

    /// With the clutch out: the camera back to `back`, a movement that needs no precision
    /// (its tolerance a quarter of the reach).
    fn reposition(&mut self, t: f64, back: Point) {
        let d = back.distance(self.camera);
        let tolerance = self.p.reach_x_px.min(self.p.reach_y_px) / 4.0;
        let duration = self.p.t0_s + self.p.c_s * (d / tolerance).sqrt();
        self.phase = Phase::Repositioning(Submovement {
            t0: t,
            duration,
            from: self.camera,
            delta: Point::new(back.x - self.camera.x, back.y - self.camera.y),
            cursor_at_start: Point::new(0.0, 0.0),
            aimed: 0.0,
        });
    }

    /// Adapts the gain belief to what the submovement `m` did to the window: the octave of
    /// its distance most, its neighbours less.
    fn learn(&mut self, m: &Submovement, cursor: Point) {
        let moved = Point::new(
            cursor.x - m.cursor_at_start.x,
            cursor.y - m.cursor_at_start.y,
        );
        // Seen: page / cam, with the belief's sign; the belief stays within a factor 8 of
        // the nominal gain (a user knows the pointer's speed roughly).
        let adapt = |g: f64, nominal: f64, page: f64, cam: f64, lr: f64| {
            if cam.abs() < 3.0 {
                return g;
            }
            let n = nominal.abs();
            let seen = (page / cam).abs().clamp(n / 8.0, n * 8.0) * nominal.signum();
            g + lr * (seen - g)
        };
        let centre = bin_of(m.aimed);
        for (i, g) in self.gain.iter_mut().enumerate() {
            let lr = self.p.learning * (-0.5 * (i as f64 - centre).powi(2)).exp();
            *g = Point::new(
                adapt(g.x, self.nominal.x, moved.x, m.delta.x, lr),
                adapt(g.y, self.nominal.y, moved.y, m.delta.y, lr),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A direct mapping: the window moves as the camera times `gain`, no lag.
    fn run(p: HandParams, gain: f64, believed: f64, seconds: f64) -> (Hand, Vec<(f64, Point)>) {
        let mut hand = Hand::new(p, 1, Point::new(believed, believed), 32.0);
        let target = Point::new(300.0, -200.0);
        let mut path = Vec::new();
        let mut cursor = Point::new(0.0, 0.0);
        // Where the camera was when the clutch went out, and the cursor then.
        let mut held: Option<(Point, Point)> = None;
        let mut offset = Point::new(0.0, 0.0);
        hand.target_appeared(0.0);
        for k in 0..(seconds * 30.0) as usize {
            let t = k as f64 / 30.0;
            let view = View {
                cursor,
                target: Some(target),
                speed: 0.0,
            };
            let cam = hand.step(t, view);
            match (hand.clutch_out(), held) {
                (true, None) => held = Some((cam, cursor)),
                (false, Some((at, c))) => {
                    // Clutch in: the window follows the camera from here.
                    offset = Point::new(c.x - cam.x * gain, c.y - cam.y * gain);
                    let _ = at;
                    held = None;
                }
                _ => {}
            }
            if held.is_none() {
                cursor = Point::new(cam.x * gain + offset.x, cam.y * gain + offset.y);
            }
            path.push((t, cursor));
        }
        (hand, path)
    }

    fn roomy() -> HandParams {
        HandParams {
            reach_x_px: 1e4,
            reach_y_px: 1e4,
            ..HandParams::default()
        }
    }

    #[test]
    fn the_hand_waits_its_reaction_time_then_reaches_the_target() {
        let (hand, path) = run(roomy(), 1.0, 1.0, 4.0);
        // Still (but for tremor and drift) for the reaction time.
        assert!(
            path[4].1.distance(Point::new(0.0, 0.0)) < 2.0,
            "{:?}",
            path[4]
        );
        let end = path.last().unwrap().1;
        assert!(end.distance(Point::new(300.0, -200.0)) < 16.0, "{end:?}");
        assert!(hand.submovements() >= 1);
        assert_eq!(hand.clutches(), 0);
    }

    #[test]
    fn a_wrong_gain_is_learnt_from_the_outcome() {
        // The window moves twice as far as the hand believes: it overshoots, then adapts.
        let (hand, path) = run(roomy(), 2.0, 1.0, 8.0);
        let end = path.last().unwrap().1;
        assert!(end.distance(Point::new(300.0, -200.0)) < 16.0, "{end:?}");
        let g = hand.believed(300.0);
        assert!(g.x > 1.5 && g.y > 1.5, "{g:?}");
    }

    #[test]
    fn out_of_reach_the_hand_clutches_and_still_gets_there() {
        // 300 px at gain 1 with a reach of 107 px: at least one clutch, and the target.
        let (hand, path) = run(HandParams::default(), 1.0, 1.0, 12.0);
        assert!(hand.clutches() >= 1, "{}", hand.clutches());
        let end = path.last().unwrap().1;
        assert!(end.distance(Point::new(300.0, -200.0)) < 16.0, "{end:?}");
    }

    #[test]
    fn at_rest_the_hand_only_trembles_and_drifts() {
        let p = HandParams::default();
        let mut hand = Hand::new(p, 3, Point::new(1.0, 1.0), 32.0);
        let view = View {
            cursor: Point::new(0.0, 0.0),
            target: None,
            speed: 0.0,
        };
        let xs: Vec<Point> = (0..900).map(|k| hand.step(k as f64 / 30.0, view)).collect();
        assert!(hand.still());
        let max = xs
            .iter()
            .map(|p| p.x.abs().max(p.y.abs()))
            .fold(0.0, f64::max);
        // Tremor (1.5 x 0.12) plus a drift of sd 0.4: a few pixels at most, never a move.
        assert!(max < 3.0, "{max}");
        assert!(max > 0.1, "{max}");
        assert_eq!(hand.submovements(), 0);
    }

    #[test]
    fn min_jerk_goes_from_rest_to_rest() {
        assert_eq!(min_jerk(0.0), 0.0);
        assert_eq!(min_jerk(1.0), 1.0);
        assert!((min_jerk(0.5) - 0.5).abs() < 1e-12);
        assert!(min_jerk(0.01) < 1e-4);
    }
}
