//! Rate-limited logging (pure): the first event of an interval is logged as it happens, the
//! others are counted and told as one line with their number when the interval is over. A
//! burst of a thousand refusals or failed accepts is then two lines, not a thousand.

use std::time::{Duration, Instant};

/// Events of one kind, counted per interval.
#[derive(Debug, Clone)]
pub(super) struct Tally {
    interval: Duration,
    /// When the open interval began (its first event).
    opened: Option<Instant>,
    /// Events after the first in the open interval.
    more: u64,
}

impl Tally {
    pub(super) fn new(interval: Duration) -> Tally {
        Tally {
            interval,
            opened: None,
            more: 0,
        }
    }

    /// Counts an event at `now`; true if it is the first of an interval (to be logged now).
    /// Call [`close`](Tally::close) first, so that an interval that is over is told.
    pub(super) fn note(&mut self, now: Instant) -> bool {
        if self.opened.is_some() {
            self.more += 1;
            return false;
        }
        self.opened = Some(now);
        true
    }

    /// When the open interval is over, if one is open.
    pub(super) fn due(&self) -> Option<Instant> {
        self.opened.map(|t| t + self.interval)
    }

    /// Closes the interval if it is over at `now`: the events counted after its first, if
    /// any (to be logged as one line).
    pub(super) fn close(&mut self, now: Instant) -> Option<u64> {
        let due = self.due()?;
        if now < due {
            return None;
        }
        self.opened = None;
        let more = std::mem::take(&mut self.more);
        (more > 0).then_some(more)
    }

    /// Closes the open interval whether it is over or not (the end of the server): the events
    /// counted after its first, if any.
    pub(super) fn finish(&mut self) -> Option<u64> {
        self.opened = None;
        let more = std::mem::take(&mut self.more);
        (more > 0).then_some(more)
    }

    /// The interval's length (for the log line).
    pub(super) fn interval(&self) -> Duration {
        self.interval
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_burst_is_one_line_then_one_count() {
        let t0 = Instant::now();
        let s = Duration::from_secs(1);
        let mut t = Tally::new(10 * s);
        let mut lines = 0;
        for i in 0..2000u32 {
            let now = t0 + Duration::from_millis(u64::from(i));
            if t.close(now).is_some() {
                lines += 1;
            }
            if t.note(now) {
                lines += 1;
            }
        }
        assert_eq!(lines, 1);
        assert_eq!(t.due(), Some(t0 + 10 * s));
        assert_eq!(t.close(t0 + 9 * s), None);
        assert_eq!(t.close(t0 + 10 * s), Some(1999));
        assert_eq!(t.due(), None);
        assert_eq!(t.close(t0 + 20 * s), None);
    }

    #[test]
    fn a_lone_event_is_told_once() {
        let t0 = Instant::now();
        let mut t = Tally::new(Duration::from_secs(10));
        assert!(t.note(t0));
        assert_eq!(t.close(t0 + Duration::from_secs(11)), None);
        assert!(t.note(t0 + Duration::from_secs(12)));
        assert!(!t.note(t0 + Duration::from_secs(13)));
        assert_eq!(t.finish(), Some(1));
        assert_eq!(t.due(), None);
    }
}
