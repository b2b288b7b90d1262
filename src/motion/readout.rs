//! The rolling readout (issue 12): a camera that reads its rows one after the other (a rolling
//! shutter) reads row `y` at `t = k + ρ ((y + 0.5) / H - 0.5)` (frames; `ρ` the readout over
//! the frame period, `H` the rows). Pure code: the tracker measures, this estimates `ρ` and
//! takes the readout out of each frame's motion.
//!
//! - **Translation.** With a constant content velocity `u` (what a global shutter would see,
//!   pixels per frame) the content at the centre moves by `d = u / (1 - ρ u_y / H)` between
//!   two frames, in both components (its later rows are read later, while it moved): so
//!   `u = d / (1 + ρ d_y / H)`. The truth is the motion of the scene point at the centre row's
//!   time, which is `u`.
//! - **Estimating `ρ`.** At a constant velocity both frames are stretched alike and `ρ` does
//!   not show. When the velocity changes by `Δu`, the frame-to-frame affine map gets `ρ Δu / H`
//!   in its `b` and `d` terms, which a rotation and a zoom cannot make (they cancel in `b + c`
//!   and `d - a`): the fit's [`Stretch`]. Over one change of velocity (an *event*: a start, a
//!   stop, a turn) the stretch of its frames adds up to `ρ` times the change, whatever the
//!   change's timing within the readouts; frame by frame it does not (the readout of a frame
//!   spans part of the change, and the frames' stretches and their velocity differences are
//!   half a frame apart). So each event's summed stretch `S` is set against its summed change
//!   `U` (`U` from the centre's velocities `(u_{k+1} - u_{k-1}) / 2`, centred like the
//!   stretch), and `ρ` is the median of the events' `S·U / |U|²`, weighted by `|U|²`: an
//!   outlier event (a lost start, an object) moves it little. It is used once the events
//!   add up to [`MIN_EVIDENCE`] and is clamped to [-1, 1] (negative: a sensor read bottom to
//!   top, or a flipped image).
//! - **Rotation and zoom.** A similarity fit takes a share of the stretch as rotation and
//!   zoom (a vertical pan's start looks like a 0.9 % zoom at `ρ` = 0.9): when a readout is
//!   known, that share of the frame's measured stretch is taken out of them.

use super::{Model, Stretch};
use serde::{Deserialize, Serialize};

/// How the readout is known: the `tracker.readout_ms` setting.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ReadoutSetting {
    /// Estimated from the frames (the default).
    #[default]
    Auto,
    /// Given: the readout of the frame's rows, milliseconds (0: a global shutter). The frame
    /// period comes from the frames' timestamps.
    Millis(f64),
}

impl Serialize for ReadoutSetting {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            ReadoutSetting::Auto => s.serialize_str("auto"),
            ReadoutSetting::Millis(ms) => s.serialize_f64(*ms),
        }
    }
}

impl<'de> Deserialize<'de> for ReadoutSetting {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Value {
            Word(String),
            Number(f64),
        }
        match Value::deserialize(d).map_err(|_| {
            serde::de::Error::custom("expected \"auto\" or the readout in milliseconds")
        })? {
            Value::Word(w) if w == "auto" => Ok(ReadoutSetting::Auto),
            Value::Word(w) => Err(serde::de::Error::custom(format!(
                "\"{w}\" is not a readout (expected \"auto\" or milliseconds, 0 for a global shutter)"
            ))),
            Value::Number(ms) => Ok(ReadoutSetting::Millis(ms)),
        }
    }
}

/// Events whose velocity change is below this (pixels per frame) are not counted: their
/// stretch is mostly noise.
const MIN_CHANGE: f64 = 1.0;
/// A frame pair takes part in an event when its velocity change or its stretch exceeds this,
/// pixels per frame.
const ACTIVE: f64 = 0.5;
/// An event ends after this many quiet pairs (which it includes: the tails of the change)...
const QUIET_END: usize = 2;
/// ...or when it has this many pairs (a velocity that keeps changing: hand motion).
const MAX_EVENT: usize = 12;
/// The summed `|U|²` of the events (pixels² per frame²) before an estimate is used: about two
/// starts or stops of 5 px/frame.
pub const MIN_EVIDENCE: f64 = 40.0;
/// Events needed before an estimate is used...
pub const MIN_EVENTS: usize = 3;
/// ...and they must agree: the weighted median of their ratios' distances from the estimate
/// at most this share of it. A readout gives every change of velocity the same ratio; the
/// parallax of a 3-D scene stretches the image too, but by its depths, differently at each
/// change (measured on the rendered scene: ratios -0.005, 0.39 and 1.75 at its three turns,
/// against 0.57-1.07 at the flicker clip's starts and stops).
const MAX_DISAGREEMENT: f64 = 0.5;
/// Events kept for the median (the most recent).
const MAX_EVENTS: usize = 32;
/// An estimate below this `|ρ|` is taken for a global shutter (0): measured on the stress
/// clips without a readout, the estimate lies within ±0.06 of 0 (low light: -0.054, the
/// fastest pans 0.019), and a readout this short changes a 5 px/frame vertical pan by 0.3 %.
pub const MIN_RHO: f64 = 0.15;

/// One frame's measurement, as the readout needs it.
#[derive(Debug, Clone, Copy)]
struct Step {
    /// The content's velocity at the centre, readout taken out (tracking pixels per frame).
    u: [f64; 2],
    /// The fit's stretch ([`Stretch::skew`]).
    skew: [f64; 2],
}

/// An event being summed.
#[derive(Debug, Clone, Copy, Default)]
struct Event {
    s: [f64; 2],
    u: [f64; 2],
    pairs: usize,
    quiet: usize,
    /// A pair before the event started, added when it starts (its tail).
    lead: Option<([f64; 2], [f64; 2])>,
}

/// The readout's state over a track: the estimate and what it is made of.
#[derive(Debug, Clone)]
pub struct Readout {
    setting: ReadoutSetting,
    /// The last two frames' steps (older first), in an unbroken chain.
    steps: [Option<Step>; 2],
    event: Event,
    /// Finished events: `(ratio S·U/|U|², weight |U|²)`.
    events: Vec<(f64, f64)>,
    /// The current estimate (auto), the evidence behind it and whether its events agree.
    rho: f64,
    evidence: f64,
    agree: bool,
    /// The frame period, seconds (the median of the recent frame intervals).
    period: Option<f64>,
    last_t: Option<f64>,
    intervals: Vec<f64>,
}

/// What [`Readout::correct`] gives for a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corrected {
    /// The content's velocity at the centre, readout taken out, tracking pixels per frame.
    pub tx: f64,
    pub ty: f64,
    /// Rotation and zoom (as [`Model::rotation`] and [`Model::zoom`]), readout taken out.
    pub rotation: f64,
    pub zoom: f64,
}

impl Readout {
    pub fn new(setting: ReadoutSetting) -> Readout {
        Readout {
            setting,
            steps: [None, None],
            event: Event::default(),
            events: Vec::with_capacity(MAX_EVENTS),
            rho: 0.0,
            evidence: 0.0,
            agree: false,
            period: None,
            last_t: None,
            intervals: Vec::with_capacity(INTERVALS),
        }
    }

    /// Forgets the chain of frames (a new track); the estimate is kept: it is the camera's.
    pub fn reset(&mut self) {
        self.steps = [None, None];
        self.event = Event::default();
        self.last_t = None;
    }

    /// The chain of frames is broken (a frame not measured, or set aside): the next frame
    /// starts a new one; an event being summed is dropped.
    pub fn break_chain(&mut self) {
        self.steps = [None, None];
        self.event = Event::default();
    }

    /// The readout over the frame period in use (`ρ`): the estimate once it has the evidence
    /// (auto), or the setting over the measured frame period; 0 until known.
    pub fn rho(&self) -> f64 {
        match self.setting {
            ReadoutSetting::Auto if self.in_use() => self.rho,
            ReadoutSetting::Auto => 0.0,
            ReadoutSetting::Millis(ms) => self
                .period
                .map_or(0.0, |p| (ms / 1000.0 / p).clamp(-1.0, 1.0)),
        }
    }

    /// Whether the readout is estimated from the frames (`auto`).
    pub fn auto(&self) -> bool {
        self.setting == ReadoutSetting::Auto
    }

    /// Whether the correction is applied: a setting, or an estimate with the evidence.
    pub fn in_use(&self) -> bool {
        match self.setting {
            ReadoutSetting::Auto => {
                self.evidence >= MIN_EVIDENCE
                    && self.events.len() >= MIN_EVENTS
                    && self.agree
                    && self.rho.abs() >= MIN_RHO
            }
            ReadoutSetting::Millis(ms) => ms != 0.0 && self.period.is_some(),
        }
    }

    /// The readout in milliseconds (`ρ` times the frame period), if known.
    pub fn millis(&self) -> Option<f64> {
        match self.setting {
            ReadoutSetting::Millis(ms) => Some(ms),
            ReadoutSetting::Auto => self.period.map(|p| self.rho() * p * 1000.0),
        }
    }

    /// The estimate's evidence so far (summed `|U|²` of its events) and the events behind it.
    pub fn evidence(&self) -> (f64, usize) {
        (self.evidence, self.events.len())
    }

    /// Notes a frame at `t` (seconds): the frame period follows the frames' timestamps.
    pub fn frame_time(&mut self, t: f64) {
        if let Some(last) = self.last_t.replace(t) {
            let dt = t - last;
            if dt > 0.0 && dt.is_finite() {
                if self.intervals.len() == INTERVALS {
                    self.intervals.remove(0);
                }
                self.intervals.push(dt);
                // Sorted on the stack: nothing is allocated per frame.
                let n = self.intervals.len();
                let mut sorted = [0.0; INTERVALS];
                sorted[..n].copy_from_slice(&self.intervals);
                sorted[..n].sort_by(f64::total_cmp);
                // The smaller median: a dropped frame doubles an interval, it never halves one.
                self.period = Some(sorted[(n - 1) / 2]);
            }
        }
    }

    /// The frame's motion with the readout taken out: `model` the fit (image motion about the
    /// centre, `rows` rows high, over `span` frames), `stretch` its measured stretch. Also
    /// learns from the frame (auto) when `learn` (a reliable frame measured from the frame before).
    pub fn correct(
        &mut self,
        model: &Model,
        stretch: &Stretch,
        rows: f64,
        span: f64,
        learn: bool,
    ) -> Corrected {
        let rho = self.rho();
        // Over `span` frames the centre row's time moves by `span + ρ d_y / H`.
        let k = 1.0 + rho * model.ty / (span * rows);
        let k = if k > 0.25 { k } else { 1.0 };
        let (tx, ty) = (model.tx / k, model.ty / k);
        let mut l = model.l;
        if rho != 0.0 && stretch.measured && l != [0.0; 4] {
            l = without_stretch(l, stretch, rows);
        }
        let shape = Model { l, ..*model };
        if learn && stretch.measured {
            self.learn(Step {
                u: [tx, ty],
                skew: stretch.skew,
            });
        } else {
            self.break_chain();
        }
        Corrected {
            tx,
            ty,
            rotation: shape.rotation(),
            zoom: shape.zoom(),
        }
    }

    /// Adds frame `k + 1`'s step: pairs frame `k`'s stretch with `(u_{k+1} - u_{k-1}) / 2`.
    fn learn(&mut self, next: Step) {
        let [before, this] = self.steps;
        self.steps = [this, Some(next)];
        let (Some(before), Some(this)) = (before, this) else {
            return;
        };
        let change = [
            (next.u[0] - before.u[0]) / 2.0,
            (next.u[1] - before.u[1]) / 2.0,
        ];
        self.pair(this.skew, change);
    }

    /// One pair (a frame's stretch, its velocity change) into the event being summed. An event
    /// counts only when quiet pairs (no change, no stretch) come before and after it: a
    /// stretch that stays while the velocity does not change is not a readout's (a tilted
    /// surface's parallax stretches the image in proportion to the velocity itself), and an
    /// event that does not end within [`MAX_EVENT`] pairs is dropped.
    fn pair(&mut self, s: [f64; 2], u: [f64; 2]) {
        let active = norm(u) > ACTIVE || norm(s) > ACTIVE;
        let e = &mut self.event;
        if e.pairs == 0 && !active {
            e.lead = Some((s, u));
            return;
        }
        if e.pairs == 0 {
            let Some((ls, lu)) = e.lead.take() else {
                // No quiet pair before it (the chain starts moving): not an event.
                return self.drop_event(active, s, u);
            };
            add(e, ls, lu);
        }
        add(e, s, u);
        e.quiet = if active { 0 } else { e.quiet + 1 };
        if e.quiet >= QUIET_END {
            let done = std::mem::take(&mut self.event);
            self.finish(done);
            self.event.lead = Some((s, u));
        } else if e.pairs >= MAX_EVENT {
            self.drop_event(active, s, u);
        }
    }

    /// Drops the event being summed, or waits for a quiet pair to drop it: a pair that is
    /// still active goes on counting towards nothing.
    fn drop_event(&mut self, active: bool, s: [f64; 2], u: [f64; 2]) {
        self.event = Event::default();
        if active {
            // Not quiet yet: no lead, so the next active pair is not an event either.
            self.event.lead = None;
        } else {
            self.event.lead = Some((s, u));
        }
    }

    /// A finished event: its ratio into the estimate.
    fn finish(&mut self, e: Event) {
        let uu = e.u[0] * e.u[0] + e.u[1] * e.u[1];
        if uu < MIN_CHANGE * MIN_CHANGE {
            return;
        }
        let ratio = (e.s[0] * e.u[0] + e.s[1] * e.u[1]) / uu;
        if self.events.len() == MAX_EVENTS {
            self.events.remove(0);
        }
        self.events.push((ratio, uu));
        self.evidence = self.events.iter().map(|e| e.1).sum();
        let rho = weighted_median(&mut self.events.clone());
        let mut deviations: Vec<(f64, f64)> = (self.events.iter())
            .map(|&(r, w)| ((r - rho).abs(), w))
            .collect();
        self.agree = weighted_median(&mut deviations) <= MAX_DISAGREEMENT * rho.abs();
        self.rho = rho.clamp(-1.0, 1.0);
    }
}

/// Frame intervals kept for the period.
const INTERVALS: usize = 15;

fn add(e: &mut Event, s: [f64; 2], u: [f64; 2]) {
    e.s = [e.s[0] + s[0], e.s[1] + s[1]];
    e.u = [e.u[0] + u[0], e.u[1] + u[1]];
    e.pairs += 1;
}

fn norm(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

/// `l` (a fit's `A - I`) without the frame's stretch: for a similarity (`l = [a, -b, b, a]`),
/// the share of it the fit took as zoom and rotation; for an affine map, all of it (from `b`
/// and `d`, where the readout puts it).
fn without_stretch(l: [f64; 4], stretch: &Stretch, rows: f64) -> [f64; 4] {
    let (bx, dy) = (stretch.skew[0] / rows, stretch.skew[1] / rows);
    let similarity = (l[0] - l[3]).abs() < 1e-12 && (l[1] + l[2]).abs() < 1e-12;
    if similarity {
        let w = stretch.share;
        [l[0] - w * dy, l[1] - w * bx, l[2] + w * bx, l[3] - w * dy]
    } else {
        [l[0], l[1] - bx, l[2], l[3] - dy]
    }
}

/// The weighted median of `(value, weight)` pairs (reordered).
fn weighted_median(v: &mut [(f64, f64)]) -> f64 {
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = v.iter().map(|p| p.1).sum();
    let mut acc = 0.0;
    for (x, w) in v.iter() {
        acc += w;
        if acc >= total / 2.0 {
            return *x;
        }
    }
    v.last().map_or(0.0, |p| p.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROWS: f64 = 240.0;

    /// A camera path: the image content's position (pixels) at time `t` (frames), a
    /// piecewise-linear track of rests and moves, the steps between them at fractional times
    /// (as a hand starts and stops between frames).
    struct Path(Vec<(f64, [f64; 2])>);

    impl Path {
        /// Velocities (pixels per frame) from each time on.
        fn at(&self, t: f64) -> [f64; 2] {
            let mut p = [0.0, 0.0];
            let mut last = (0.0, [0.0, 0.0]);
            for &(t0, v) in &self.0 {
                if t <= t0 {
                    break;
                }
                p = [
                    p[0] + last.1[0] * (t0 - last.0),
                    p[1] + last.1[1] * (t0 - last.0),
                ];
                last = (t0, v);
            }
            [
                p[0] + last.1[0] * (t - last.0),
                p[1] + last.1[1] * (t - last.0),
            ]
        }

        fn velocity(&self, t: f64) -> [f64; 2] {
            self.0
                .iter()
                .rev()
                .find(|(t0, _)| *t0 < t)
                .map_or([0.0; 2], |p| p.1)
        }
    }

    /// The standard moves: rests of 10 frames between moves of 20 (right 6 px/frame; down 5;
    /// up-left; down-right), starting between frames.
    fn standard() -> Path {
        let mut track = Vec::new();
        let moves = [
            [6.0, 0.0],
            [0.0, 5.0],
            [-3.0, -4.0],
            [4.0, 3.0],
            [0.0, -5.0],
        ];
        let mut t = 10.3;
        for (i, v) in moves.iter().enumerate() {
            track.push((t, *v));
            t += 20.0 + 0.17 * i as f64;
            track.push((t, [0.0, 0.0]));
            t += 10.0 + 0.29 * i as f64;
        }
        Path(track)
    }

    /// Frame `k`'s fit under a readout `rho` (exact rows, no noise): the content at the
    /// centre's displacement, and the least-squares slope over the rows of the displacement
    /// of each row (its point found again in the next frame at its own row's time).
    fn frame(path: &Path, rho: f64, k: usize) -> (Model, Stretch) {
        let k = k as f64;
        let row = |y: f64| {
            let before = path.at(k - 1.0 + rho * y / ROWS);
            let mut d = [0.0, 0.0];
            for _ in 0..8 {
                let now = path.at(k + rho * (y + d[1]) / ROWS);
                d = [now[0] - before[0], now[1] - before[1]];
            }
            d
        };
        let ys: Vec<f64> = (0..48)
            .map(|i| (i as f64 + 0.5) * ROWS / 48.0 - ROWS / 2.0)
            .collect();
        let yy: f64 = ys.iter().map(|y| y * y).sum();
        let (mut bx, mut dy) = (0.0, 0.0);
        for &y in &ys {
            let d = row(y);
            bx += y * d[0] / yy;
            dy += y * d[1] / yy;
        }
        let centre = row(0.0);
        let model = Model::translation((159.5, 119.5), centre[0], centre[1]);
        let stretch = Stretch {
            skew: [ROWS * bx, ROWS * dy],
            share: 0.36,
            measured: true,
        };
        (model, stretch)
    }

    /// Runs `readout` over `frames` frames of `path` under `rho`, `spoil` changing a frame's
    /// stretch; returns the worst relative error of the corrected translation on the frames
    /// of steady motion in the second half.
    fn run(
        readout: &mut Readout,
        path: &Path,
        rho: f64,
        mut spoil: impl FnMut(usize, &mut Stretch),
    ) -> f64 {
        let mut worst: f64 = 0.0;
        for k in 1..200 {
            readout.frame_time(k as f64 / 30.0);
            let (model, mut stretch) = frame(path, rho, k);
            spoil(k, &mut stretch);
            let c = readout.correct(&model, &stretch, ROWS, 1.0, true);
            let t = k as f64;
            let (v0, v1) = (path.velocity(t - 1.5), path.velocity(t + 0.5));
            let v = path.velocity(t);
            if k > 100 && v0 == v1 && v != [0.0, 0.0] {
                let err = (c.tx - v[0]).hypot(c.ty - v[1]) / v[0].hypot(v[1]);
                worst = worst.max(err);
            }
        }
        worst
    }

    #[test]
    fn the_estimate_converges_on_a_rolling_readout_and_corrects_the_motion() {
        let path = standard();
        let mut r = Readout::new(ReadoutSetting::Auto);
        let worst = run(&mut r, &path, 0.9, |_, _| {});
        assert!(r.in_use(), "{r:?}");
        assert!((r.rho() - 0.9).abs() < 0.05, "{r:?}");
        // 30 fps: 0.9 of the frame period.
        assert!((r.millis().unwrap() - 30.0).abs() < 2.0, "{r:?}");
        assert!(worst < 0.002, "corrected motion off by {worst}");
        // Uncorrected, a 5 px/frame vertical pan is off by about 1.9 %.
        let mut global = Readout::new(ReadoutSetting::Millis(0.0));
        let worst = run(&mut global, &path, 0.9, |_, _| {});
        assert!(worst > 0.015, "{worst}");
    }

    #[test]
    fn rows_read_bottom_to_top_give_a_negative_readout() {
        let mut r = Readout::new(ReadoutSetting::Auto);
        let worst = run(&mut r, &standard(), -0.6, |_, _| {});
        assert!((r.rho() + 0.6).abs() < 0.05, "{r:?}");
        assert!(worst < 0.002, "{worst}");
    }

    #[test]
    fn without_a_readout_the_estimate_stays_near_zero_and_nothing_is_corrected() {
        let path = standard();
        let mut r = Readout::new(ReadoutSetting::Auto);
        let mut rng = 0x1234_5678u64;
        // Noise of ±0.3 px on every frame's stretch, as in low light.
        let worst = run(&mut r, &path, 0.0, |_, s| {
            for v in s.skew.iter_mut() {
                rng = rng
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                *v += ((rng >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 0.6;
            }
        });
        assert!(r.evidence().1 >= MIN_EVENTS, "{r:?}");
        assert!(r.rho.abs() < MIN_RHO, "{r:?}");
        assert_eq!(r.rho(), 0.0);
        assert!(!r.in_use());
        assert!(worst < 1e-9, "{worst}");
    }

    #[test]
    fn one_outlier_frame_does_not_move_the_estimate() {
        let path = standard();
        let mut r = Readout::new(ReadoutSetting::Auto);
        // The first move's start reads a stretch of 40 px (a lost frame, an object).
        let worst = run(&mut r, &path, 0.9, |k, s| {
            if k == 11 {
                s.skew[0] += 40.0;
            }
        });
        assert!((r.rho() - 0.9).abs() < 0.05, "{r:?}");
        assert!(worst < 0.002, "{worst}");
    }

    #[test]
    fn a_stretch_that_follows_the_velocity_is_not_a_readout() {
        // A tilted surface: the rows below move 10 % faster per half frame than the centre,
        // at every frame of a move; nothing at the changes.
        let path = standard();
        let mut r = Readout::new(ReadoutSetting::Auto);
        for k in 1..200 {
            let (model, mut s) = frame(&path, 0.0, k);
            s.skew = [0.2 * model.tx, 0.2 * model.ty];
            r.correct(&model, &s, ROWS, 1.0, true);
        }
        assert!(!r.in_use(), "{r:?}");
        assert_eq!(r.rho(), 0.0);
    }

    #[test]
    fn a_set_readout_uses_the_frame_period_of_the_timestamps() {
        let mut r = Readout::new(ReadoutSetting::Millis(30.0));
        assert_eq!(r.rho(), 0.0, "no period yet");
        for k in 0..10 {
            // A dropped frame (k = 5) doubles one interval; the period stays 1/30 s.
            if k != 5 {
                r.frame_time(k as f64 / 30.0);
            }
        }
        assert!((r.rho() - 0.9).abs() < 1e-9, "{r:?}");
        assert!(r.in_use() && !r.auto());
        // Content moving down 5 rows a frame (the camera moving up) reads 5 / (1 - 0.9 * 5 /
        // 240) rows of image motion (its lower rows are read later), and as much more across.
        let k = 1.0 / (1.0 - 0.9 * 5.0 / ROWS);
        let m = Model::translation((159.5, 119.5), 2.0 * k, 5.0 * k);
        let c = r.correct(&m, &Stretch::default(), ROWS, 1.0, true);
        assert!(
            (c.tx - 2.0).abs() < 1e-12 && (c.ty - 5.0).abs() < 1e-12,
            "{c:?}"
        );
        // Over two frames (a glitch's), the same per frame.
        let m = Model::translation((159.5, 119.5), 4.0 * k, 10.0 * k);
        let c = r.correct(&m, &Stretch::default(), ROWS, 2.0, false);
        assert!((c.ty - 10.0).abs() < 1e-12, "{c:?}");
        let mut off = Readout::new(ReadoutSetting::Millis(0.0));
        off.frame_time(0.0);
        off.frame_time(1.0 / 30.0);
        assert_eq!(off.rho(), 0.0);
        assert!(!off.in_use());
    }

    #[test]
    fn the_readout_share_of_rotation_and_zoom_is_taken_out() {
        // A vertical pan's start under a 0.9 readout: `d` = 0.9 * 5 / 240; the similarity took
        // 36 % of it as a zoom.
        let mut r = Readout::new(ReadoutSetting::Millis(30.0));
        r.frame_time(0.0);
        r.frame_time(1.0 / 30.0);
        let d = 0.9 * 5.0 / ROWS;
        let z = 0.36 * d;
        let m = Model {
            l: [z, 0.0, 0.0, z],
            ..Model::translation((159.5, 119.5), 0.0, 2.5)
        };
        assert!(m.zoom() > 0.006, "{}", m.zoom());
        let s = Stretch {
            skew: [0.0, ROWS * d],
            share: 0.36,
            measured: true,
        };
        let c = r.correct(&m, &s, ROWS, 1.0, false);
        assert!(c.zoom.abs() < 1e-12 && c.rotation.abs() < 1e-12, "{c:?}");
        // A real zoom beside it stays.
        let m = Model {
            l: [z + 0.01, 0.0, 0.0, z + 0.01],
            ..m
        };
        let c = r.correct(&m, &s, ROWS, 1.0, false);
        assert!((c.zoom - 0.01).abs() < 1e-9, "{c:?}");
        // An affine fit holds the stretch in `d` alone: all of it is taken out.
        let m = Model {
            l: [0.0, 0.0, 0.0, d],
            ..m
        };
        let c = r.correct(&m, &s, ROWS, 1.0, false);
        assert!(c.zoom.abs() < 1e-12, "{c:?}");
    }

    #[test]
    fn the_setting_reads_auto_or_milliseconds() {
        #[derive(Deserialize, Serialize)]
        struct T {
            r: ReadoutSetting,
        }
        let t: T = toml::from_str("r = \"auto\"").unwrap();
        assert_eq!(t.r, ReadoutSetting::Auto);
        let t: T = toml::from_str("r = 30").unwrap();
        assert_eq!(t.r, ReadoutSetting::Millis(30.0));
        let t: T = toml::from_str("r = 12.5").unwrap();
        assert_eq!(t.r, ReadoutSetting::Millis(12.5));
        let e = toml::from_str::<T>("r = \"fast\"")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("\"fast\" is not a readout"), "{e}");
        assert_eq!(
            toml::to_string(&T {
                r: ReadoutSetting::Auto
            })
            .unwrap()
            .trim(),
            "r = \"auto\""
        );
    }
}
