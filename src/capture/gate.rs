//! Whether the source should be open: the daemon's switch for the camera (its LED), which the
//! capture thread follows between two frames.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use tokio_util::sync::CancellationToken;

/// Whether the source should be open: the daemon's switch for the camera (and its LED).
///
/// The daemon wants the source while someone consumes motion (a subscriber, the virtual wheel)
/// and the user has not paused; otherwise the capture thread closes the device and waits here
/// until it is wanted again, then opens it anew. A fast replay is always wanted.
#[derive(Debug)]
pub struct SourceGate {
    want: AtomicBool,
    state: Mutex<GateState>,
    changed: Condvar,
}

/// What the capture thread reports of the source, for `status`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GateState {
    /// The device or file is open (for a camera: streaming, its LED on).
    pub open: bool,
    /// When `open` last changed.
    pub since: Instant,
}

impl SourceGate {
    pub fn new(want: bool) -> SourceGate {
        SourceGate {
            want: AtomicBool::new(want),
            state: Mutex::new(GateState {
                open: false,
                since: Instant::now(),
            }),
            changed: Condvar::new(),
        }
    }

    /// Asks for the source to be open (`true`) or closed; the capture thread follows between
    /// two frames.
    pub fn set_wanted(&self, want: bool) {
        let _guard = self.lock();
        self.want.store(want, Ordering::SeqCst);
        self.changed.notify_all();
    }

    pub fn wanted(&self) -> bool {
        self.want.load(Ordering::SeqCst)
    }

    /// Whether the source is open now, and since when.
    pub fn state(&self) -> GateState {
        *self.lock()
    }

    fn lock(&self) -> MutexGuard<'_, GateState> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    pub(super) fn set_open(&self, open: bool) {
        let mut s = self.lock();
        if s.open != open {
            *s = GateState {
                open,
                since: Instant::now(),
            };
        }
        drop(s);
        self.changed.notify_all();
    }

    /// Wakes the capture thread's wait, to look at cancellation at once (the pipeline's stop).
    pub fn wake(&self) {
        let _guard = self.lock();
        self.changed.notify_all();
    }

    /// Waits until the source is wanted (true) or `cancel` fires (false). The pipeline's stop
    /// wakes it ([`SourceGate::wake`]); the timeout is for a cancellation that does not (a
    /// failed worker), and keeps an idle daemon to one wake-up a second.
    pub(super) fn wait_wanted(&self, cancel: &CancellationToken) -> bool {
        let mut s = self.lock();
        while !self.wanted() {
            if cancel.is_cancelled() {
                return false;
            }
            s = self
                .changed
                .wait_timeout(s, Duration::from_secs(1))
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        !cancel.is_cancelled()
    }

    /// Waits until the capture thread reports the source open (`open`) or closed, at most
    /// `limit`; returns whether it got there.
    pub fn wait_open(&self, open: bool, limit: Duration) -> bool {
        let deadline = Instant::now() + limit;
        let mut s = self.lock();
        while s.open != open {
            let now = Instant::now();
            if now >= deadline {
                return false;
            }
            s = self
                .changed
                .wait_timeout(s, deadline - now)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        true
    }
}
