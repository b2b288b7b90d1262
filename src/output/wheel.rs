//! Scroll deltas (pixels) and zoom steps to wheel reports, so that libinput reports what was
//! sent: pure code.
//!
//! One notch of a wheel is 120 high-resolution units (REL_WHEEL_HI_RES, REL_HWHEEL_HI_RES) and
//! one legacy unit (REL_WHEEL, REL_HWHEEL). `pixels_per_notch` scroll pixels make one notch.
//! Fractions of a unit are carried to the next delta, and a legacy notch is sent each time the
//! running total of high-resolution units crosses a multiple of 120, so no distance is lost.
//! Signs are the kernel's: a positive REL_WHEEL scrolls up (so a positive `dy`, the page
//! scrolling down, gives negative values) and a positive REL_HWHEEL scrolls right.
//!
//! # What libinput does with them
//!
//! libinput 1.22 (Debian 12; src/evdev-wheel.c) does not pass high-resolution wheel movement
//! straight on. [`LibinputModel`] is its state machine: after 500 ms without wheel events,
//! and whenever a high-resolution event's axis or sign differs from the previous one's, it
//! *accumulates* both axes and reports nothing until one axis's sum reaches 60 units at a
//! SYN_REPORT; then it reports both sums and passes movement on (*scrolling*) until the next
//! change of direction or axis, or 500 ms without events. What it holds is not lost, only held
//! until the next time an axis reaches 60; so at rest up to 59 units (half a notch) per axis
//! stay behind, and what libinput reported over a stretch of time differs from what was sent
//! by up to 59 units per axis either way. Diagonal motion, with both axes in every frame,
//! changes the axis at every frame, so libinput accumulates all the time.
//!
//! So [`Wheel`] sends one report per frame with both axes in it (never a frame split over two
//! reports), keeps the model in step with what it sends, and once the motion has rested for
//! [`SETTLE_AFTER_S`] while the model says libinput holds something (or the timing was too
//! close to libinput's timeout to be sure), it *settles*: a report of [`SETTLE_UNITS`] (one
//! notch) on the axis holding the most, in the direction it holds, and at once a report of
//! minus that on the same axis. Whatever libinput holds (under 60 a axis after any report),
//! the first brings an axis past 60, so libinput reports everything it held plus the notch;
//! the second (a change of direction, 120 units) is reported at once and takes the notch
//! back: net, libinput has reported exactly what was sent, and the page moves by what the
//! stream said. The legacy notches leave the pair out (they follow the movement only). Newer
//! libinput (1.27 on) passes a virtual device's wheel straight through; the pair then arrives
//! as sent and sums to zero the same way.

/// A wheel axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    Vertical,
    Horizontal,
}

impl Axis {
    fn index(self) -> usize {
        match self {
            Axis::Vertical => 0,
            Axis::Horizontal => 1,
        }
    }
}

/// One report: the events before one SYN_REPORT, vertical first. A zero is left out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Report {
    /// REL_WHEEL_HI_RES (positive: up).
    pub wheel: i32,
    /// REL_WHEEL, legacy notches.
    pub wheel_notches: i32,
    /// REL_HWHEEL_HI_RES (positive: right).
    pub hwheel: i32,
    /// REL_HWHEEL, legacy notches.
    pub hwheel_notches: i32,
    /// A zoom step: sent with Ctrl held (pressed in a report of its own before, released in
    /// one after).
    pub ctrl: bool,
}

impl Report {
    fn hi_res(&self, axis: Axis) -> i32 {
        match axis {
            Axis::Vertical => self.wheel,
            Axis::Horizontal => self.hwheel,
        }
    }
}

/// Units per notch, fixed by the kernel's high-resolution wheel protocol.
pub const UNITS_PER_NOTCH: i64 = 120;

/// libinput's accumulation threshold (ACC_V120_THRESHOLD), in high-resolution units.
pub const LIBINPUT_THRESHOLD: i64 = 60;

/// libinput's WHEEL_SCROLL_TIMEOUT, seconds.
pub const LIBINPUT_TIMEOUT_S: f64 = 0.5;

/// The model counts libinput's timeout as expired this early (the clocks differ a little; an
/// early guess only costs a settle that was not needed).
const MODEL_TIMEOUT_S: f64 = 0.35;

/// Seconds without movement before the wheel settles what libinput holds.
pub const SETTLE_AFTER_S: f64 = 0.25;

/// The settling pair's size: with under 60 held, one notch takes any axis past 60 either way.
pub const SETTLE_UNITS: i32 = 120;

/// Gaps between events this close to libinput's timeout leave its state in doubt.
const DOUBT_S: (f64, f64) = (MODEL_TIMEOUT_S, LIBINPUT_TIMEOUT_S + 0.15);

/// Zoom factor of one Ctrl+wheel notch (browsers' and viewers' usual step).
pub const ZOOM_PER_NOTCH: f64 = 1.1;

#[derive(Debug, Clone, Copy, PartialEq)]
enum State {
    None,
    Accumulating,
    /// Passing movement on until this time (seconds), or a change of direction.
    Scrolling(f64),
}

/// libinput 1.22's wheel state machine (src/evdev-wheel.c), fed the reports as sent: what it
/// reports for each, and what it holds.
#[derive(Debug, Clone)]
pub struct LibinputModel {
    state: State,
    /// Axis and sign of the last high-resolution event.
    dir: Option<(Axis, bool)>,
    /// Held units, vertical and horizontal (kernel signs).
    pending: [i64; 2],
    /// Seconds after which the scrolling state ends without events.
    timeout: f64,
}

impl Default for LibinputModel {
    fn default() -> Self {
        LibinputModel::new(LIBINPUT_TIMEOUT_S)
    }
}

impl LibinputModel {
    /// A model whose scrolling state ends after `timeout` seconds without events.
    pub fn new(timeout: f64) -> LibinputModel {
        LibinputModel {
            state: State::None,
            dir: None,
            pending: [0, 0],
            timeout,
        }
    }

    /// What libinput holds back now, vertical and horizontal (kernel signs).
    pub fn pending(&self) -> [i64; 2] {
        self.pending
    }

    /// Feeds one report sent at `t` seconds; returns what libinput reports for it (vertical,
    /// horizontal, kernel signs).
    pub fn report(&mut self, r: &Report, t: f64) -> [i64; 2] {
        if let State::Scrolling(until) = self.state
            && t >= until
        {
            self.state = State::None;
        }
        for axis in [Axis::Vertical, Axis::Horizontal] {
            let v = r.hi_res(axis);
            if v != 0 {
                self.event(axis, v, t);
            }
        }
        self.syn(t)
    }

    fn event(&mut self, axis: Axis, value: i32, t: f64) {
        self.pending[axis.index()] += i64::from(value);
        let dir = Some((axis, value > 0));
        if dir != self.dir {
            self.dir = dir;
            // WHEEL_EVENT_SCROLL_DIR_CHANGED: accumulating or scrolling -> none.
            self.state = State::None;
        }
        // WHEEL_EVENT_SCROLL.
        self.state = match self.state {
            State::None => State::Accumulating,
            State::Accumulating => State::Accumulating,
            State::Scrolling(_) => State::Scrolling(t + self.timeout),
        };
    }

    fn syn(&mut self, t: f64) -> [i64; 2] {
        match self.state {
            State::None => [0, 0],
            State::Accumulating => {
                if self.pending.iter().any(|p| p.abs() >= LIBINPUT_THRESHOLD) {
                    self.state = State::Scrolling(t + self.timeout);
                    std::mem::take(&mut self.pending)
                } else {
                    [0, 0]
                }
            }
            State::Scrolling(_) => std::mem::take(&mut self.pending),
        }
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct AxisState {
    /// High-resolution units not sent yet (|carry| < 1).
    carry: f64,
    /// Units of movement sent since the start (settling pairs left out).
    sent: i64,
    /// Legacy notches sent since the start: always `sent / 120` rounded toward zero.
    notches: i64,
}

impl AxisState {
    /// Whole units and new legacy notches for `units` more.
    fn push(&mut self, units: f64) -> (i32, i32) {
        if !units.is_finite() {
            return (0, 0);
        }
        let total = self.carry + units;
        let whole = total.trunc().clamp(-1e9, 1e9);
        self.carry = total - whole;
        let whole = whole as i64;
        self.sent += whole;
        let notches = self.sent / UNITS_PER_NOTCH;
        let new_notches = notches - self.notches;
        self.notches = notches;
        (whole as i32, new_notches as i32)
    }
}

/// The running conversion, with libinput's state followed.
#[derive(Debug, Clone)]
pub struct Wheel {
    units_per_pixel: f64,
    vertical: AxisState,
    horizontal: AxisState,
    model: LibinputModel,
    /// When the last movement was sent (seconds).
    last_motion: f64,
    /// When the last report was sent (seconds): libinput's timer runs from it.
    last_event: f64,
    /// A gap since the last settle was too close to libinput's timeout to trust the model.
    doubt: bool,
    /// Zoom steps (natural log of the factor) not sent yet as whole notches.
    zoom_carry: f64,
}

impl Wheel {
    pub fn new(pixels_per_notch: f64) -> Wheel {
        Wheel {
            units_per_pixel: UNITS_PER_NOTCH as f64 / pixels_per_notch,
            vertical: AxisState::default(),
            horizontal: AxisState::default(),
            model: LibinputModel::new(MODEL_TIMEOUT_S),
            last_motion: 0.0,
            last_event: f64::NEG_INFINITY,
            doubt: false,
            zoom_carry: 0.0,
        }
    }

    /// The report for one scroll delta (page pixels; `dy > 0` scrolls the page down) at `t`
    /// seconds: both axes in one report, or none when neither moves a whole unit.
    pub fn push(&mut self, dx: f64, dy: f64, t: f64) -> Option<Report> {
        let (wheel, wheel_notches) = self.vertical.push(-dy * self.units_per_pixel);
        let (hwheel, hwheel_notches) = self.horizontal.push(dx * self.units_per_pixel);
        let r = Report {
            wheel,
            wheel_notches,
            hwheel,
            hwheel_notches,
            ctrl: false,
        };
        if r == Report::default() {
            return None;
        }
        self.send(&r, t);
        self.last_motion = t;
        Some(r)
    }

    fn send(&mut self, r: &Report, t: f64) {
        let gap = t - self.last_event;
        self.doubt |= (DOUBT_S.0..=DOUBT_S.1).contains(&gap);
        self.last_event = t;
        self.model.report(r, t);
    }

    fn holds(&self) -> bool {
        self.doubt || self.model.pending() != [0, 0]
    }

    /// When [`Wheel::settle`] has work, the time (seconds) it should run: `None` when
    /// libinput holds nothing.
    pub fn settle_at(&self) -> Option<f64> {
        self.holds().then_some(self.last_motion + SETTLE_AFTER_S)
    }

    /// The settling pair (see the module's docs) if libinput may hold something, else
    /// nothing.
    pub fn settle(&mut self, t: f64) -> Vec<Report> {
        if !self.holds() {
            return Vec::new();
        }
        let [v, h] = self.model.pending();
        let kick = |held: i64| {
            if held < 0 {
                -SETTLE_UNITS
            } else {
                SETTLE_UNITS
            }
        };
        let (first, second) = if v.abs() >= h.abs() {
            let one = |wheel| Report {
                wheel,
                ..Report::default()
            };
            (one(kick(v)), one(-kick(v)))
        } else {
            let one = |hwheel| Report {
                hwheel,
                ..Report::default()
            };
            (one(kick(h)), one(-kick(h)))
        };
        self.send(&first, t);
        self.send(&second, t);
        self.doubt = false;
        vec![first, second]
    }

    /// The reports for a zoom step by `factor` (> 1: zoom in, the content grows) at `t`:
    /// whole Ctrl+wheel notches, one per [`ZOOM_PER_NOTCH`] (up = in), the rest carried;
    /// what libinput holds of the scroll is settled first, so that none of it is reported
    /// with Ctrl.
    pub fn zoom(&mut self, factor: f64, t: f64) -> Vec<Report> {
        if !(factor.is_finite() && factor > 0.0) {
            return Vec::new();
        }
        self.zoom_carry += factor.ln() / ZOOM_PER_NOTCH.ln();
        let notches = self.zoom_carry.trunc().clamp(-1000.0, 1000.0);
        self.zoom_carry -= notches;
        if notches == 0.0 {
            return Vec::new();
        }
        let mut out = self.settle(t);
        let step = Report {
            wheel: notches as i32 * UNITS_PER_NOTCH as i32,
            wheel_notches: notches as i32,
            ctrl: true,
            ..Report::default()
        };
        self.send(&step, t);
        self.last_motion = t;
        out.push(step);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sums of (vertical, horizontal) high-resolution units and legacy notches of reports
    /// without Ctrl.
    fn totals(reports: &[Report]) -> ([i64; 2], [i64; 2]) {
        reports
            .iter()
            .filter(|r| !r.ctrl)
            .fold(([0, 0], [0, 0]), |(h, n), r| {
                (
                    [h[0] + i64::from(r.wheel), h[1] + i64::from(r.hwheel)],
                    [
                        n[0] + i64::from(r.wheel_notches),
                        n[1] + i64::from(r.hwheel_notches),
                    ],
                )
            })
    }

    #[test]
    fn signs_are_the_kernels_and_a_frame_is_one_report() {
        let mut w = Wheel::new(60.0);
        // 30 px down = half a notch down = -60 units on the vertical wheel; 15 px right = +30.
        assert_eq!(
            w.push(15.0, 30.0, 0.0),
            Some(Report {
                wheel: -60,
                hwheel: 30,
                ..Report::default()
            })
        );
        // Another 30 px down crosses the notch: a legacy -1 with it.
        assert_eq!(
            w.push(0.0, 30.0, 0.1),
            Some(Report {
                wheel: -60,
                wheel_notches: -1,
                ..Report::default()
            })
        );
        assert_eq!(w.push(0.0, 0.0, 0.2), None);
        assert_eq!(w.push(0.1, -0.1, 0.3), None);
        assert_eq!(w.push(f64::NAN, f64::INFINITY, 0.4), None);
    }

    #[test]
    fn no_distance_is_lost_in_small_deltas() {
        let mut w = Wheel::new(57.0);
        let mut all = Vec::new();
        // 10 000 deltas of 0.013 px down and 0.3 px left: each far below one unit... almost.
        for i in 0..10_000 {
            all.extend(w.push(-0.3, 0.013, f64::from(i) / 30.0));
        }
        let ([v, h], [vn, hn]) = totals(&all);
        let expect_v = -130.0 * 120.0 / 57.0;
        let expect_h = -3000.0 * 120.0 / 57.0;
        assert!((v as f64 - expect_v).abs() < 1.0, "{v} vs {expect_v}");
        assert!((h as f64 - expect_h).abs() < 1.0, "{h} vs {expect_h}");
        // The notches are the units' whole multiples of 120.
        assert_eq!(vn, v / 120);
        assert_eq!(hn, h / 120);
    }

    #[test]
    fn notches_follow_the_running_total_both_ways() {
        let mut w = Wheel::new(120.0);
        // 1 unit per pixel: up 100, down 250 (to -150: crosses -120), up 300 (to +150: back
        // across -120 and on across +120), up 100 (to +250: crosses +240).
        let mut n = Vec::new();
        for (i, dy) in [-100.0, 250.0, -300.0, -100.0].into_iter().enumerate() {
            let r = w.push(0.0, dy, i as f64).unwrap();
            n.push((r.wheel, r.wheel_notches));
        }
        assert_eq!(n, [(100, 0), (-250, -1), (300, 2), (100, 1)]);
    }

    /// What libinput 1.22 does, as the module's docs say.
    #[test]
    fn the_model_holds_what_libinput_holds() {
        let mut m = LibinputModel::default();
        let up = |v| Report {
            wheel: v,
            ..Report::default()
        };
        // From rest: 59 units are held, the 60th releases them all; then it passes on.
        assert_eq!(m.report(&up(30), 0.0), [0, 0]);
        assert_eq!(m.report(&up(29), 0.1), [0, 0]);
        assert_eq!(m.report(&up(1), 0.2), [60, 0]);
        assert_eq!(m.report(&up(5), 0.3), [5, 0]);
        // A change of direction holds again; so does a change of axis.
        assert_eq!(m.report(&up(-5), 0.4), [0, 0]);
        assert_eq!(m.pending(), [-5, 0]);
        assert_eq!(m.report(&up(-55), 0.5), [-60, 0]);
        let right = Report {
            hwheel: 10,
            ..Report::default()
        };
        assert_eq!(m.report(&right, 0.6), [0, 0]);
        // Both axes in a report: the later one changes the axis, so it accumulates.
        let both = Report {
            wheel: -50,
            hwheel: 10,
            ..Report::default()
        };
        assert_eq!(m.report(&both, 0.7), [0, 0]);
        assert_eq!(m.report(&both, 0.8), [-100, 30]);
        // Scrolling ends 500 ms after the last event.
        let h = |v| Report {
            hwheel: v,
            ..Report::default()
        };
        assert_eq!(m.report(&h(1), 0.9), [0, 1]);
        assert_eq!(m.report(&h(1), 1.41), [0, 0]);
    }

    /// A deterministic walk of slow diagonal motion, reversals and rests, sent through the
    /// wheel and read back through the model of libinput (with its timeout, and with timeouts
    /// 100 ms either side, for clocks that differ): after each settle, libinput has reported
    /// exactly the units sent.
    #[test]
    fn libinput_reports_what_was_sent_after_each_rest() {
        for timeout in [0.4, LIBINPUT_TIMEOUT_S, 0.6] {
            for seed in 1..20 {
                walk(timeout, seed);
            }
        }
    }

    fn walk(timeout: f64, mut seed: u64) {
        let mut w = Wheel::new(60.0);
        let mut li = LibinputModel::new(timeout);
        let mut reported = [0i64; 2];
        let mut sent = [0f64; 2];
        let mut t = 0.0;
        let mut rand = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as f64 / (1u64 << 31) as f64
        };
        let feed = |li: &mut LibinputModel, r: &[Report], t: f64, rep: &mut [i64; 2]| {
            for r in r {
                let [v, h] = li.report(r, t);
                rep[0] += v;
                rep[1] += h;
            }
        };
        for leg in 0..40 {
            let (vx, vy) = ((rand() - 0.5) * 1.5, (rand() - 0.5) * 1.5);
            for _ in 0..(5 + leg % 17) {
                // Frames at 30 fps, now and then a pause near libinput's timeout.
                t += if rand() < 0.05 {
                    0.3 + 0.4 * rand()
                } else {
                    1.0 / 30.0
                };
                let (dx, dy) = (vx + (rand() - 0.5) * 0.3, vy + (rand() - 0.5) * 0.3);
                sent[0] += -dy * 2.0;
                sent[1] += dx * 2.0;
                let r: Vec<Report> = w.push(dx, dy, t).into_iter().collect();
                feed(&mut li, &r, t, &mut reported);
            }
            if leg % 3 == 0 {
                // A rest: the wheel settles when it is due.
                t = w.settle_at().unwrap_or(t).max(t) + 0.6 * rand();
                let r = w.settle(t);
                feed(&mut li, &r, t, &mut reported);
                assert_eq!(li.pending(), [0, 0], "timeout {timeout} leg {leg}");
                for a in 0..2 {
                    assert!(
                        (reported[a] as f64 - sent[a]).abs() < 1.0,
                        "timeout {timeout} leg {leg} axis {a}: {reported:?} vs {sent:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn settling_is_net_zero_and_leaves_the_notches_alone() {
        let mut w = Wheel::new(60.0);
        w.push(5.0, -10.0, 0.0);
        assert_eq!(w.settle_at(), Some(SETTLE_AFTER_S));
        let pair = w.settle(0.3);
        assert_eq!(pair.len(), 2);
        let ([v, h], [vn, hn]) = totals(&pair);
        assert_eq!((v, h, vn, hn), (0, 0, 0, 0));
        assert_eq!(pair[0].wheel, SETTLE_UNITS);
        assert_eq!(w.settle_at(), None);
        assert!(w.settle(0.4).is_empty());
    }

    #[test]
    fn zoom_is_whole_ctrl_notches_with_the_scroll_settled_first() {
        let mut w = Wheel::new(60.0);
        assert!(w.zoom(1.05, 0.0).is_empty());
        // 1.05 * 1.05 = 1.1025: one notch up, Ctrl held.
        let r = w.zoom(1.05, 0.1);
        assert_eq!(
            r,
            [Report {
                wheel: 120,
                wheel_notches: 1,
                ctrl: true,
                ..Report::default()
            }]
        );
        // Held scroll is settled (without Ctrl) before a zoom step.
        w.push(0.0, 5.0, 0.2);
        let r = w.zoom(1.0 / (1.1f64.powi(2) * 1.0025), 0.3);
        assert_eq!(r.len(), 3);
        assert!(!r[0].ctrl && !r[1].ctrl);
        assert_eq!(
            (r[2].wheel, r[2].wheel_notches, r[2].ctrl),
            (-240, -2, true)
        );
        // The product of the factors is what the notches say, to within one carried step.
        let mut w = Wheel::new(60.0);
        let mut notches = 0;
        for i in 0..100 {
            notches += w
                .zoom(1.013, f64::from(i))
                .iter()
                .map(|r| r.wheel_notches)
                .sum::<i32>();
        }
        let expect = 100.0 * 1.013f64.ln() / 1.1f64.ln();
        assert!(
            (f64::from(notches) - expect).abs() < 1.0,
            "{notches} vs {expect}"
        );
        assert!(w.zoom(f64::NAN, 0.0).is_empty() && w.zoom(-1.0, 0.0).is_empty());
    }
}
