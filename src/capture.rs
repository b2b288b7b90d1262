//! The capture thread and the one-frame slot between it and the flow worker.
//!
//! A live source (camera) never waits: when the worker is still busy, the newest frame replaces
//! the pending one and the drop is counted. A file replayed as fast as possible waits instead,
//! so that every frame is processed. Frame buffers circulate between the two threads (a small
//! free list), so steady-state capture allocates nothing.

use crate::config::ReplayMode;
use crate::frame::Frame;
use crate::source::{FrameSource, Read, SourceError, SourceSpec};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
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

/// Counters the capture thread keeps.
#[derive(Debug, Default)]
pub struct CaptureStats {
    /// Frames read from the source.
    pub captured: AtomicU64,
    /// Times a file was started over (`--loop`).
    pub loops: AtomicU64,
    /// Frames the driver dropped (gaps in its sequence numbers) before the last reconnection.
    pub sequence_gaps: AtomicU64,
    /// ... and since it.
    pub current_gaps: AtomicU64,
    /// Times the camera came back after it went away.
    pub reconnects: AtomicU64,
    /// Why the camera is gone, while it is (`None` while it streams).
    lost: Mutex<Option<String>>,
}

impl CaptureStats {
    /// Why the source is gone, while the capture thread waits for it to come back.
    pub fn lost(&self) -> Option<String> {
        self.lost.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    fn set_lost(&self, why: Option<String>) {
        *self.lost.lock().unwrap_or_else(|e| e.into_inner()) = why;
    }
}

/// Waits between attempts to reopen a camera that went away: 0.25 s, doubling, at most 3 s.
const REOPEN_FIRST: Duration = Duration::from_millis(250);
const REOPEN_MAX: Duration = Duration::from_secs(3);

/// Owns the capture thread; joining it on drop.
pub struct CaptureHandle {
    thread: Option<JoinHandle<()>>,
}

impl CaptureHandle {
    /// Starts reading `source` into `slot` on a new thread.
    /// `reopen`: for a camera, what to open again when it goes away (hot-plug); the thread
    /// then waits for it instead of ending.
    pub fn spawn(
        mut source: Box<dyn FrameSource>,
        reopen: Option<SourceSpec>,
        slot: Arc<FrameSlot>,
        mode: ReplayMode,
        stats: Arc<CaptureStats>,
        cancel: CancellationToken,
    ) -> std::io::Result<CaptureHandle> {
        let thread = std::thread::Builder::new()
            .name("camscroll-capture".into())
            .spawn(move || {
                let why = loop {
                    let why = capture_loop(source.as_mut(), &slot, mode, &stats, &cancel);
                    let (Closed::Failed(e), Some(spec)) = (&why, &reopen) else {
                        break why;
                    };
                    if !e.is_gone() {
                        break why;
                    }
                    tracing::warn!("{e}; waiting for the camera to come back");
                    stats.set_lost(Some(e.to_string()));
                    let gaps = stats.current_gaps.swap(0, Ordering::Relaxed);
                    stats.sequence_gaps.fetch_add(gaps, Ordering::Relaxed);
                    // Close the dead device before opening it again.
                    let info = source.info().clone();
                    drop(std::mem::replace(&mut source, Box::new(Gone(info))));
                    match reopen_source(spec, &cancel) {
                        Some(s) => {
                            tracing::info!(device = %s.info().path, "the camera is back");
                            source = s;
                            stats.reconnects.fetch_add(1, Ordering::Relaxed);
                            stats.set_lost(None);
                        }
                        None => break Closed::Cancelled,
                    }
                };
                slot.close(why);
            })?;
        Ok(CaptureHandle {
            thread: Some(thread),
        })
    }

    /// Waits for the thread to end (after cancellation or the end of the source).
    pub fn join(mut self) {
        self.join_inner();
    }

    fn join_inner(&mut self) {
        if let Some(t) = self.thread.take()
            && t.join().is_err()
        {
            tracing::error!("the capture thread panicked");
        }
    }
}

impl Drop for CaptureHandle {
    fn drop(&mut self) {
        self.join_inner();
    }
}

/// Opens `spec` until it works or `cancel` fires (then `None`), backing off between attempts.
fn reopen_source(spec: &SourceSpec, cancel: &CancellationToken) -> Option<Box<dyn FrameSource>> {
    let mut wait = REOPEN_FIRST;
    loop {
        let until = Instant::now() + wait;
        while Instant::now() < until {
            if cancel.is_cancelled() {
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        match crate::source::open(spec) {
            Ok(s) => return Some(s),
            Err(e) => tracing::debug!(error = %e, "the camera is not back yet"),
        }
        wait = (wait * 2).min(REOPEN_MAX);
    }
}

/// What the capture thread holds between a camera that went away and its return.
struct Gone(crate::frame::SourceInfo);

impl FrameSource for Gone {
    fn info(&self) -> &crate::frame::SourceInfo {
        &self.0
    }
    fn read_frame(&mut self, _: &mut Frame) -> Result<Read, SourceError> {
        Ok(Read::End)
    }
    fn rewind(&mut self) -> Result<(), SourceError> {
        Ok(())
    }
    fn is_live(&self) -> bool {
        true
    }
}

fn capture_loop(
    source: &mut dyn FrameSource,
    slot: &FrameSlot,
    mode: ReplayMode,
    stats: &CaptureStats,
    cancel: &CancellationToken,
) -> Closed {
    let live = source.is_live();
    let pace = mode.realtime && !live;
    let started = Instant::now();
    // Offsets that keep seq and t increasing across --loop restarts.
    let mut seq_offset = 0u64;
    let mut t_offset = Duration::ZERO;
    let mut last = (0u64, Duration::ZERO);
    let frame_period = Duration::from_secs_f64(1.0 / source.info().fps.max(0.001));
    loop {
        if cancel.is_cancelled() {
            return Closed::Cancelled;
        }
        let mut frame = slot.take_buffer();
        match source.read_frame(&mut frame) {
            Ok(Read::Frame) => {
                if !live {
                    frame.seq += seq_offset;
                    frame.timestamp += t_offset;
                    last = (frame.seq, frame.timestamp);
                }
                stats.captured.fetch_add(1, Ordering::Relaxed);
                if live {
                    stats
                        .current_gaps
                        .store(source.sequence_gaps(), Ordering::Relaxed);
                }
                if pace {
                    let due = started + frame.timestamp;
                    // Sleep in short steps so that shutdown is noticed.
                    while let Some(left) = due.checked_duration_since(Instant::now()) {
                        if cancel.is_cancelled() {
                            return Closed::Cancelled;
                        }
                        std::thread::sleep(left.min(Duration::from_millis(50)));
                    }
                }
                if !slot.publish(frame, cancel) {
                    return Closed::Cancelled;
                }
            }
            Ok(Read::Idle) => slot.recycle(frame),
            Ok(Read::End) => {
                slot.recycle(frame);
                if !mode.looped {
                    return Closed::End;
                }
                if stats.captured.load(Ordering::Relaxed) == 0 {
                    return Closed::End;
                }
                if let Err(e) = source.rewind() {
                    return Closed::Failed(e);
                }
                stats.loops.fetch_add(1, Ordering::Relaxed);
                seq_offset = last.0 + 1;
                t_offset = last.1 + frame_period;
            }
            Err(e) => {
                slot.recycle(frame);
                return Closed::Failed(e);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
