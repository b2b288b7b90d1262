//! Scroll deltas (pixels) to wheel reports, as a high-resolution mouse wheel sends them: pure
//! code.
//!
//! One notch of a wheel is 120 high-resolution units (REL_WHEEL_HI_RES, REL_HWHEEL_HI_RES) and
//! one legacy unit (REL_WHEEL, REL_HWHEEL). `pixels_per_notch` scroll pixels make one notch.
//! Fractions of a unit are carried to the next delta, and a legacy notch is sent each time the
//! running total of high-resolution units crosses a multiple of 120, so no distance is lost.
//! Signs are the kernel's: a positive REL_WHEEL scrolls up (so a positive `dy`, the page
//! scrolling down, gives negative values) and a positive REL_HWHEEL scrolls right.

/// A wheel axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    Vertical,
    Horizontal,
}

/// One report (the events of one axis, then a SYN_REPORT): never both axes in one report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Report {
    pub axis: Axis,
    /// REL_WHEEL_HI_RES or REL_HWHEEL_HI_RES value (not zero).
    pub hi_res: i32,
    /// REL_WHEEL or REL_HWHEEL value; 0 means the legacy event is left out.
    pub notches: i32,
}

/// Units per notch, fixed by the kernel's high-resolution wheel protocol.
pub const UNITS_PER_NOTCH: i64 = 120;

#[derive(Debug, Clone, Copy, Default)]
struct AxisState {
    /// High-resolution units not sent yet (|carry| < 1).
    carry: f64,
    /// Units sent since the start.
    sent: i64,
    /// Legacy notches sent since the start: always `sent / 120` rounded toward zero.
    notches: i64,
}

impl AxisState {
    fn push(&mut self, units: f64) -> Option<(i32, i32)> {
        let total = self.carry + units;
        let whole = total.trunc().clamp(-1e9, 1e9);
        self.carry = total - whole;
        let whole = whole as i64;
        if whole == 0 {
            return None;
        }
        self.sent += whole;
        let notches = self.sent / UNITS_PER_NOTCH;
        let new_notches = notches - self.notches;
        self.notches = notches;
        Some((whole as i32, new_notches as i32))
    }
}

/// The running conversion.
#[derive(Debug, Clone)]
pub struct Wheel {
    units_per_pixel: f64,
    vertical: AxisState,
    horizontal: AxisState,
}

impl Wheel {
    pub fn new(pixels_per_notch: f64) -> Wheel {
        Wheel {
            units_per_pixel: UNITS_PER_NOTCH as f64 / pixels_per_notch,
            vertical: AxisState::default(),
            horizontal: AxisState::default(),
        }
    }

    /// The reports for one scroll delta (page pixels; `dy > 0` scrolls the page down): the
    /// vertical one first, each only when it moves.
    pub fn push(&mut self, dx: f64, dy: f64) -> Vec<Report> {
        let mut out = Vec::with_capacity(2);
        if dy.is_finite()
            && let Some((hi_res, notches)) = self.vertical.push(-dy * self.units_per_pixel)
        {
            out.push(Report {
                axis: Axis::Vertical,
                hi_res,
                notches,
            });
        }
        if dx.is_finite()
            && let Some((hi_res, notches)) = self.horizontal.push(dx * self.units_per_pixel)
        {
            out.push(Report {
                axis: Axis::Horizontal,
                hi_res,
                notches,
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn totals(reports: &[Report], axis: Axis) -> (i64, i64) {
        reports
            .iter()
            .filter(|r| r.axis == axis)
            .fold((0, 0), |(h, n), r| {
                (h + i64::from(r.hi_res), n + i64::from(r.notches))
            })
    }

    #[test]
    fn signs_are_the_kernels() {
        let mut w = Wheel::new(60.0);
        // 30 px down = half a notch down = -60 units on the vertical wheel; 15 px right = +30.
        assert_eq!(
            w.push(15.0, 30.0),
            [
                Report {
                    axis: Axis::Vertical,
                    hi_res: -60,
                    notches: 0
                },
                Report {
                    axis: Axis::Horizontal,
                    hi_res: 30,
                    notches: 0
                }
            ]
        );
        // Another 30 px down crosses the notch: a legacy -1 with it.
        assert_eq!(
            w.push(0.0, 30.0),
            [Report {
                axis: Axis::Vertical,
                hi_res: -60,
                notches: -1
            }]
        );
    }

    #[test]
    fn no_distance_is_lost_in_small_deltas() {
        let mut w = Wheel::new(57.0);
        let mut all = Vec::new();
        // 10 000 deltas of 0.013 px down and 0.3 px left: each far below one unit... almost.
        for _ in 0..10_000 {
            all.extend(w.push(-0.3, 0.013));
        }
        let (v, vn) = totals(&all, Axis::Vertical);
        let (h, hn) = totals(&all, Axis::Horizontal);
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
        for dy in [-100.0, 250.0, -300.0, -100.0] {
            n.push(totals(&w.push(0.0, dy), Axis::Vertical));
        }
        assert_eq!(n, [(100, 0), (-250, -1), (300, 2), (100, 1)]);
    }

    #[test]
    fn one_axis_per_report_and_nothing_for_nothing() {
        let mut w = Wheel::new(60.0);
        assert!(w.push(0.0, 0.0).is_empty());
        assert!(w.push(0.1, -0.1).is_empty());
        assert!(w.push(f64::NAN, f64::INFINITY).is_empty());
        let r = w.push(100.0, 100.0);
        assert_eq!(r.len(), 2);
        assert_ne!(r[0].axis, r[1].axis);
    }
}
