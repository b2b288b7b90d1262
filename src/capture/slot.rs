//! The one-frame slot between the capture thread and the flow worker, with a free list of
//! buffers: a live source's newest frame replaces the pending one (the drop counted); a fast
//! replay waits for the worker instead.

use crate::frame::Frame;
use crate::source::SourceError;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use tokio_util::sync::CancellationToken;

/// How the producer behaves when the consumer has not taken the pending frame yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlotPolicy {
    /// Replace the pending frame and count a drop (cameras, real-time replay).
    NewestWins,
    /// Wait until the consumer takes it (replay as fast as possible: no frame is lost).
    Lossless,
}

/// How the stream of frames ended.
#[derive(Debug)]
pub enum Closed {
    /// The file ended.
    End,
    /// Shutdown was requested.
    Cancelled,
    /// The source failed.
    Failed(SourceError),
}

/// What the consumer gets from [`FrameSlot::next`].
#[derive(Debug)]
pub enum Next {
    Frame(Frame),
    /// No frame within the wait; look at cancellation and ask again.
    Timeout,
    Closed(Closed),
}

struct Inner {
    pending: Option<Frame>,
    free: Vec<Frame>,
    closed: Option<Closed>,
}

/// A one-frame mailbox with a free list of buffers.
pub struct FrameSlot {
    inner: Mutex<Inner>,
    changed: Condvar,
    policy: SlotPolicy,
    dropped: AtomicU64,
}

/// Buffers kept for reuse; more would only hold memory.
const FREE_LIST: usize = 4;

impl FrameSlot {
    /// Whether this slot replaces or waits.
    pub fn policy(&self) -> SlotPolicy {
        self.policy
    }

    pub fn new(policy: SlotPolicy) -> FrameSlot {
        FrameSlot {
            inner: Mutex::new(Inner {
                pending: None,
                free: Vec::with_capacity(FREE_LIST),
                closed: None,
            }),
            changed: Condvar::new(),
            policy,
            dropped: AtomicU64::new(0),
        }
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        // A panicking holder cannot leave Inner inconsistent (every update is one assignment).
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Frames replaced before the worker could take them.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// A buffer to fill: a recycled one when available.
    pub fn take_buffer(&self) -> Frame {
        self.lock().free.pop().unwrap_or_default()
    }

    /// Returns a buffer for reuse.
    pub fn recycle(&self, frame: Frame) {
        let mut inner = self.lock();
        if inner.free.len() < FREE_LIST {
            inner.free.push(frame);
        }
    }

    /// Hands a frame to the consumer. With [`SlotPolicy::Lossless`] this waits for the previous
    /// frame to be taken, unless `cancel` fires (then the frame is recycled and false returned).
    pub fn publish(&self, frame: Frame, cancel: &CancellationToken) -> bool {
        let mut inner = self.lock();
        if self.policy == SlotPolicy::Lossless {
            while inner.pending.is_some() {
                if cancel.is_cancelled() {
                    inner.free.push(frame);
                    return false;
                }
                inner = self
                    .changed
                    .wait_timeout(inner, Duration::from_millis(50))
                    .unwrap_or_else(|e| e.into_inner())
                    .0;
            }
        }
        if let Some(old) = inner.pending.replace(frame) {
            self.dropped.fetch_add(1, Ordering::Relaxed);
            if inner.free.len() < FREE_LIST {
                inner.free.push(old);
            }
        }
        drop(inner);
        self.changed.notify_all();
        true
    }

    /// Marks the end of the stream; frames already pending are still delivered first.
    pub fn close(&self, why: Closed) {
        let mut inner = self.lock();
        if inner.closed.is_none() {
            inner.closed = Some(why);
        }
        drop(inner);
        self.changed.notify_all();
    }

    /// Takes the pending frame, waiting up to `wait` for one.
    pub fn next(&self, wait: Duration) -> Next {
        let mut inner = self.lock();
        let deadline = Instant::now() + wait;
        loop {
            if let Some(frame) = inner.pending.take() {
                drop(inner);
                self.changed.notify_all();
                return Next::Frame(frame);
            }
            if let Some(closed) = inner.closed.take() {
                // Leave a marker so that later calls see the stream as closed too.
                inner.closed = Some(Closed::Cancelled);
                return Next::Closed(closed);
            }
            let now = Instant::now();
            if now >= deadline {
                return Next::Timeout;
            }
            inner = self
                .changed
                .wait_timeout(inner, deadline - now)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    fn frame(seq: u64) -> Frame {
        Frame {
            seq,
            ..Frame::default()
        }
    }

    #[test]
    fn newest_frame_wins_and_drops_are_counted() {
        let slot = FrameSlot::new(SlotPolicy::NewestWins);
        let cancel = CancellationToken::new();
        for seq in 0..5 {
            assert!(slot.publish(frame(seq), &cancel));
        }
        assert_eq!(slot.dropped(), 4);
        match slot.next(Duration::ZERO) {
            Next::Frame(f) => assert_eq!(f.seq, 4),
            other => panic!("{other:?}"),
        }
        assert!(matches!(slot.next(Duration::from_millis(1)), Next::Timeout));
    }

    #[test]
    fn lossless_waits_for_the_consumer() {
        let slot = Arc::new(FrameSlot::new(SlotPolicy::Lossless));
        let cancel = CancellationToken::new();
        let producer = {
            let slot = slot.clone();
            let cancel = cancel.clone();
            std::thread::spawn(move || {
                for seq in 0..100 {
                    assert!(slot.publish(frame(seq), &cancel));
                }
                slot.close(Closed::End);
            })
        };
        let mut seen = Vec::new();
        loop {
            match slot.next(Duration::from_secs(5)) {
                Next::Frame(f) => seen.push(f.seq),
                Next::Closed(Closed::End) => break,
                other => panic!("{other:?}"),
            }
        }
        producer.join().unwrap();
        assert_eq!(seen, (0..100).collect::<Vec<_>>());
        assert_eq!(slot.dropped(), 0);
    }

    #[test]
    fn a_blocked_lossless_producer_notices_cancellation() {
        let slot = FrameSlot::new(SlotPolicy::Lossless);
        let cancel = CancellationToken::new();
        assert!(slot.publish(frame(0), &cancel));
        cancel.cancel();
        assert!(!slot.publish(frame(1), &cancel));
    }

    #[test]
    fn pending_frames_are_delivered_before_the_close() {
        let slot = FrameSlot::new(SlotPolicy::NewestWins);
        slot.publish(frame(7), &CancellationToken::new());
        slot.close(Closed::End);
        assert!(matches!(slot.next(Duration::ZERO), Next::Frame(f) if f.seq == 7));
        assert!(matches!(
            slot.next(Duration::ZERO),
            Next::Closed(Closed::End)
        ));
        assert!(matches!(
            slot.next(Duration::ZERO),
            Next::Closed(Closed::Cancelled)
        ));
    }
}
