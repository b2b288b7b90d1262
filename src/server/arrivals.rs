//! Arrivals per uid (pure): how fast each uid may connect ([`ACCEPTS_PER_SECOND`], bursts of
//! [`ACCEPT_BURST`]; control users are not limited), and the connections of each uid counted
//! for the log: one line per uid per interval with its counts, never a line per connection, so
//! that a connect/close loop cannot flood the journal.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Connections a second one uid that is not a control user may open, on average.
pub(super) const ACCEPTS_PER_SECOND: f64 = 200.0;
/// Connections such a uid may open at once after a quiet while (a fleet of clients starting
/// together, a burst of `ctl` calls).
pub(super) const ACCEPT_BURST: f64 = 500.0;

/// One uid's arrivals in the open interval, and its accept budget.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Uid {
    /// Accept tokens left, and when they were last counted.
    tokens: f64,
    at: Instant,
    accepted: u64,
    refused: u64,
}

/// What one uid did in an interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Counts {
    pub(super) uid: u32,
    pub(super) accepted: u64,
    /// Refused for connecting too fast.
    pub(super) refused: u64,
}

/// Every uid's arrivals, counted per interval.
#[derive(Debug, Clone)]
pub(super) struct Arrivals {
    interval: Duration,
    /// When the open interval began (the first arrival in it).
    opened: Option<Instant>,
    uids: BTreeMap<u32, Uid>,
}

impl Arrivals {
    pub(super) fn new(interval: Duration) -> Arrivals {
        Arrivals {
            interval,
            opened: None,
            uids: BTreeMap::new(),
        }
    }

    /// A connection of `uid` at `now`: whether it may go on (a control user always may;
    /// others within their rate). Counted either way.
    pub(super) fn arrive(&mut self, uid: u32, control: bool, now: Instant) -> bool {
        self.opened.get_or_insert(now);
        let u = self.uids.entry(uid).or_insert(Uid {
            tokens: ACCEPT_BURST,
            at: now,
            accepted: 0,
            refused: 0,
        });
        let earned = now.saturating_duration_since(u.at).as_secs_f64() * ACCEPTS_PER_SECOND;
        u.tokens = (u.tokens + earned).min(ACCEPT_BURST);
        u.at = now;
        let allowed = control || u.tokens >= 1.0;
        if allowed {
            u.tokens = (u.tokens - 1.0).max(0.0);
            u.accepted += 1;
        } else {
            u.refused += 1;
        }
        allowed
    }

    /// When the open interval is over, if one is open.
    pub(super) fn due(&self) -> Option<Instant> {
        self.opened.map(|t| t + self.interval)
    }

    /// Closes the interval if it is over at `now` (or whatever its time if `finish`): each
    /// uid's counts in it, to log one line each. A uid whose budget is full again is forgotten.
    pub(super) fn close(&mut self, now: Instant, finish: bool) -> Vec<Counts> {
        match self.due() {
            Some(due) if finish || now >= due => {}
            _ => return Vec::new(),
        }
        self.opened = None;
        let counts = self
            .uids
            .iter_mut()
            .filter(|(_, u)| u.accepted + u.refused > 0)
            .map(|(&uid, u)| Counts {
                uid,
                accepted: std::mem::take(&mut u.accepted),
                refused: std::mem::take(&mut u.refused),
            })
            .collect();
        self.uids.retain(|_, u| {
            let earned = now.saturating_duration_since(u.at).as_secs_f64() * ACCEPTS_PER_SECOND;
            u.tokens + earned < ACCEPT_BURST
        });
        counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_uid_that_connects_too_fast_is_refused_and_others_are_not() {
        let t0 = Instant::now();
        let mut a = Arrivals::new(Duration::from_secs(10));
        let mut allowed = 0;
        for i in 0..1000 {
            // 1000 connections in 1 s.
            let now = t0 + Duration::from_millis(i);
            allowed += u64::from(a.arrive(9, false, now));
        }
        let expected = ACCEPT_BURST + ACCEPTS_PER_SECOND;
        assert!(
            (allowed as f64 - expected).abs() <= 2.0,
            "{allowed} allowed, about {expected} expected"
        );
        let later = t0 + Duration::from_secs(1);
        assert!(
            a.arrive(10, false, later),
            "another uid has a budget of its own"
        );
        assert!((0..100).all(|_| a.arrive(0, true, later)), "control users");
        // A second on, the budget has grown by the rate.
        let next = t0 + Duration::from_secs(2);
        let again = (0..1000).filter(|_| a.arrive(9, false, next)).count() as f64;
        assert!((again - ACCEPTS_PER_SECOND).abs() <= 1.0, "{again}");
    }

    #[test]
    fn each_uid_is_one_line_per_interval_with_its_counts() {
        let t0 = Instant::now();
        let mut a = Arrivals::new(Duration::from_secs(10));
        for _ in 0..600 {
            a.arrive(9, false, t0);
        }
        a.arrive(0, true, t0);
        assert!(a.close(t0 + Duration::from_secs(9), false).is_empty());
        assert_eq!(a.due(), Some(t0 + Duration::from_secs(10)));
        let counts = a.close(t0 + Duration::from_secs(10), false);
        assert_eq!(
            counts,
            [
                Counts {
                    uid: 0,
                    accepted: 1,
                    refused: 0
                },
                Counts {
                    uid: 9,
                    accepted: ACCEPT_BURST as u64,
                    refused: 600 - ACCEPT_BURST as u64
                },
            ]
        );
        assert_eq!(a.due(), None);
        // Quiet for long: every budget is full again and the uids are forgotten.
        assert!(a.uids.is_empty(), "{:?}", a.uids);
        a.arrive(9, false, t0 + Duration::from_secs(20));
        assert_eq!(a.close(t0, true).len(), 1);
    }
}
