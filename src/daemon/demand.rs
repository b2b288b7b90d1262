//! When the camera is on, and when the daemon may go: the on-demand rule, as pure state.
//!
//! The source is wanted while something consumes motion (a client subscribed to `scroll` or
//! `motion`, or the virtual wheel) and the user has not paused; when the last consumer leaves,
//! it stays open `idle_close` longer (a client that comes straight back finds it warm), then
//! closes. With no client connected for `idle_exit`, the daemon exits (socket activation
//! starts it again). A fast replay is never closed: it has no camera and no LED.

use crate::server::Presence;
use std::time::{Duration, Instant};

/// The timers of the rule: zero turns one off.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timers {
    /// How long the source stays open after its last consumer left (zero: it stays open).
    pub idle_close: Duration,
    /// How long the daemon runs with no client connected before it exits (zero: forever).
    pub idle_exit: Duration,
}

/// The inputs of the rule and the instants its timers count from.
#[derive(Debug, Clone)]
pub struct Demand {
    timers: Timers,
    /// The source can be closed and reopened (a camera, a real-time replay).
    gated: bool,
    /// The virtual wheel consumes motion whenever the daemon is not paused.
    wheel: bool,
    paused: bool,
    presence: Presence,
    /// Since when nothing consumes motion (`None` while something does).
    unconsumed_since: Option<Instant>,
    /// Since when no client is connected (`None` while one is).
    alone_since: Option<Instant>,
}

impl Demand {
    /// The rule at start-up (`now`): nobody connected yet, so both timers run.
    pub fn new(timers: Timers, gated: bool, wheel: bool, paused: bool, now: Instant) -> Demand {
        let mut d = Demand {
            timers,
            gated,
            wheel,
            paused,
            presence: Presence::default(),
            unconsumed_since: None,
            alone_since: None,
        };
        d.restart_timers(now);
        d
    }

    /// What consumes motion now: subscribed clients, and the wheel unless paused.
    pub fn consumers(&self) -> u64 {
        self.presence.consumers + u64::from(self.wheel && !self.paused)
    }

    pub fn paused(&self) -> bool {
        self.paused
    }

    /// Clients connected, and consumers among them, changed.
    pub fn set_presence(&mut self, presence: Presence, now: Instant) {
        self.presence = presence;
        self.restart_timers(now);
    }

    /// The user paused or resumed.
    pub fn set_paused(&mut self, paused: bool, now: Instant) {
        self.paused = paused;
        self.restart_timers(now);
    }

    pub fn set_timers(&mut self, timers: Timers) {
        self.timers = timers;
    }

    /// Starts the timers that the current inputs run, keeping those already running.
    fn restart_timers(&mut self, now: Instant) {
        if self.consumers() == 0 {
            self.unconsumed_since.get_or_insert(now);
        } else {
            self.unconsumed_since = None;
        }
        if self.presence.clients == 0 && !self.wheel {
            self.alone_since.get_or_insert(now);
        } else {
            self.alone_since = None;
        }
    }

    /// Whether the source should be open at `now`.
    pub fn wants_source(&self, now: Instant) -> bool {
        if !self.gated {
            return true;
        }
        if self.paused {
            return false;
        }
        match self.close_at() {
            Some(at) => now < at,
            None => true,
        }
    }

    /// Whether the daemon should exit at `now` (idle for `idle_exit`).
    pub fn exit_due(&self, now: Instant) -> bool {
        self.exit_at().is_some_and(|at| now >= at)
    }

    /// The next instant at which [`Demand::wants_source`] or [`Demand::exit_due`] may
    /// change by itself (a timer running out), if any.
    pub fn next_deadline(&self, now: Instant) -> Option<Instant> {
        [self.close_at(), self.exit_at()]
            .into_iter()
            .flatten()
            .filter(|at| *at > now)
            .min()
    }

    fn close_at(&self) -> Option<Instant> {
        if self.timers.idle_close.is_zero() {
            return None;
        }
        self.unconsumed_since.map(|t| t + self.timers.idle_close)
    }

    fn exit_at(&self) -> Option<Instant> {
        if self.timers.idle_exit.is_zero() {
            return None;
        }
        self.alone_since.map(|t| t + self.timers.idle_exit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: Duration = Duration::from_secs(1);

    fn timers(close: u64, exit: u64) -> Timers {
        Timers {
            idle_close: S * close as u32,
            idle_exit: S * exit as u32,
        }
    }

    fn presence(clients: u64, consumers: u64) -> Presence {
        Presence { clients, consumers }
    }

    #[test]
    fn the_source_closes_idle_close_after_the_last_consumer_and_reopens_for_the_next() {
        let t0 = Instant::now();
        let mut d = Demand::new(timers(3, 0), true, false, false, t0);
        // Open at start for idle_close, so that a client coming at once finds it warm.
        assert!(d.wants_source(t0 + S * 2));
        assert!(!d.wants_source(t0 + S * 3));
        assert_eq!(d.next_deadline(t0), Some(t0 + S * 3));
        // A client that only connects (status, get) does not open it.
        d.set_presence(presence(1, 0), t0 + S * 4);
        assert!(!d.wants_source(t0 + S * 4));
        // A subscriber does, for as long as it stays.
        d.set_presence(presence(1, 1), t0 + S * 5);
        assert!(d.wants_source(t0 + S * 100));
        assert_eq!(d.next_deadline(t0 + S * 5), None);
        // It leaves: open 3 s more, then closed.
        d.set_presence(presence(1, 0), t0 + S * 10);
        assert!(d.wants_source(t0 + S * 12));
        assert!(!d.wants_source(t0 + S * 13));
    }

    #[test]
    fn pause_closes_at_once_and_resume_reopens() {
        let t0 = Instant::now();
        let mut d = Demand::new(timers(3, 0), true, false, false, t0);
        d.set_presence(presence(1, 1), t0);
        d.set_paused(true, t0 + S);
        assert!(!d.wants_source(t0 + S));
        d.set_paused(false, t0 + S * 2);
        assert!(d.wants_source(t0 + S * 2));
    }

    #[test]
    fn the_wheel_consumes_unless_paused_and_keeps_the_daemon() {
        let t0 = Instant::now();
        let mut d = Demand::new(timers(3, 60), true, true, false, t0);
        assert_eq!(d.consumers(), 1);
        assert!(d.wants_source(t0 + S * 1000));
        assert!(!d.exit_due(t0 + S * 1000));
        d.set_paused(true, t0 + S);
        assert_eq!(d.consumers(), 0);
        assert!(!d.wants_source(t0 + S));
        assert!(!d.exit_due(t0 + S * 1000));
    }

    #[test]
    fn zero_idle_close_keeps_the_source_open_but_pause_still_closes_it() {
        let t0 = Instant::now();
        let mut d = Demand::new(timers(0, 0), true, false, false, t0);
        assert!(d.wants_source(t0 + S * 1000));
        d.set_paused(true, t0);
        assert!(!d.wants_source(t0));
    }

    #[test]
    fn a_fast_replay_is_never_closed() {
        let t0 = Instant::now();
        let mut d = Demand::new(timers(3, 0), false, false, true, t0);
        assert!(d.wants_source(t0 + S * 1000));
        d.set_paused(true, t0);
        assert!(d.wants_source(t0 + S * 1000));
    }

    #[test]
    fn the_daemon_exits_after_idle_exit_with_no_client_and_not_while_one_is_connected() {
        let t0 = Instant::now();
        let mut d = Demand::new(timers(3, 60), true, false, false, t0);
        assert!(!d.exit_due(t0 + S * 59));
        assert!(d.exit_due(t0 + S * 60));
        assert_eq!(d.next_deadline(t0 + S * 4), Some(t0 + S * 60));
        d.set_presence(presence(1, 0), t0 + S * 30);
        assert!(!d.exit_due(t0 + S * 1000));
        assert_eq!(d.next_deadline(t0 + S * 30), None);
        d.set_presence(presence(0, 0), t0 + S * 40);
        assert!(!d.exit_due(t0 + S * 99));
        assert!(d.exit_due(t0 + S * 100));
        // Zero: never.
        let d = Demand::new(timers(3, 0), true, false, false, t0);
        assert!(!d.exit_due(t0 + S * 100_000));
    }
}
