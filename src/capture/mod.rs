//! The capture thread, and what it shares with the flow worker and the daemon.
//!
//! A live source (camera) never waits: when the worker is still busy, the newest frame replaces
//! the pending one and the drop is counted ([`FrameSlot`]). A file replayed as fast as possible
//! waits instead, so that every frame is processed. Frame buffers circulate between the two
//! threads (a small free list), so steady-state capture allocates nothing. The thread closes
//! the source while the daemon does not want it ([`SourceGate`]) and reopens a camera that
//! went away.

mod gate;
mod slot;

pub use gate::SourceGate;
pub use slot::{Closed, FrameSlot, Next, SlotPolicy};

use crate::config::ReplayMode;
use crate::frame::Frame;
use crate::source::{Fetched, FrameSource, SourceError, SourceSpec};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tokio_util::sync::CancellationToken;

/// Counters the capture thread keeps.
#[derive(Debug, Default)]
pub struct CaptureStats {
    /// Frames the driver dropped (gaps in its sequence numbers) before the last reconnection.
    pub sequence_gaps: AtomicU64,
    /// ... and since it.
    pub current_gaps: AtomicU64,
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

/// What the capture thread reads from, and how it gets it back.
pub struct CaptureSource {
    /// The opened source.
    pub source: Box<dyn FrameSource>,
    /// What to open again: a camera that went away (hot-plug) or a source the gate closed.
    /// Without it, the source is never closed and a camera that goes away ends the stream.
    pub reopen: Option<SourceSpec>,
}

/// The capture thread's state: the source (while open) and what it reports to.
struct Capture {
    source: Option<Box<dyn FrameSource>>,
    info: crate::frame::SourceInfo,
    reopen: Option<SourceSpec>,
    slot: Arc<FrameSlot>,
    mode: ReplayMode,
    stats: Arc<CaptureStats>,
    gate: Arc<SourceGate>,
    cancel: CancellationToken,
    clock: Clock,
}

impl CaptureHandle {
    /// Starts reading `source` into `slot` on a new thread. The thread closes the source
    /// whenever `gate` does not want it (and `source.reopen` says how to open it again), and
    /// waits for a camera that went away instead of ending.
    pub fn spawn(
        source: CaptureSource,
        slot: Arc<FrameSlot>,
        mode: ReplayMode,
        stats: Arc<CaptureStats>,
        gate: Arc<SourceGate>,
        cancel: CancellationToken,
    ) -> std::io::Result<CaptureHandle> {
        let info = source.source.info().clone();
        let mut opened = source.source;
        // A stream's blocked read gives up when the pipeline stops.
        opened.set_cancel(cancel.clone());
        let capture = Capture {
            source: Some(opened),
            info,
            reopen: source.reopen,
            slot,
            mode,
            stats,
            gate,
            cancel,
            clock: Clock::default(),
        };
        let thread = std::thread::Builder::new()
            .name("camscroll-capture".into())
            .spawn(move || capture.run())?;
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

impl Capture {
    fn run(mut self) {
        let why = self.stream();
        // The stream's end closes the source quietly; only the gate's closing is news.
        self.source = None;
        self.gate.set_open(false);
        self.slot.close(why);
    }

    /// Reads until the stream ends for good, closing and reopening the source as the gate
    /// and the camera ask.
    fn stream(&mut self) -> Closed {
        loop {
            if self.cancel.is_cancelled() {
                return Closed::Cancelled;
            }
            if self.reopen.is_some() && !self.gate.wanted() {
                self.close_source();
                if !self.gate.wait_wanted(&self.cancel) {
                    return Closed::Cancelled;
                }
            }
            if self.source.is_none()
                && let Err(Some(why)) = self.open_again(Duration::ZERO)
            {
                return why;
            }
            let Some(source) = self.source.as_mut() else {
                continue;
            };
            self.gate.set_open(true);
            let why = capture_loop(
                source.as_mut(),
                &self.slot,
                self.mode,
                &self.stats,
                &self.cancel,
                &mut self.clock,
                self.reopen.is_some().then_some(&*self.gate),
            );
            match why {
                None => {}
                Some(Closed::Failed(e)) if e.is_gone() && self.reopen.is_some() => {
                    if let Err(Some(why)) = self.camera_gone(e) {
                        return why;
                    }
                }
                Some(other) => return other,
            }
        }
    }

    fn close_source(&mut self) {
        if self.source.take().is_some() {
            tracing::info!(source = %crate::pretty::clip(&self.info.path), "source closed");
        }
        self.gate.set_open(false);
    }

    /// Opens the source's spec again after `first`. `Err(None)`: the gate stopped wanting it
    /// meanwhile; `Err(Some(why))`: cancelled, or a file could not be opened.
    fn open_again(&mut self, first: Duration) -> Result<(), Option<Closed>> {
        let Some(spec) = &self.reopen else {
            return Err(Some(Closed::Cancelled));
        };
        match reopen_source(spec, first, &self.gate, &self.cancel) {
            Reopen::Opened(s) => {
                tracing::info!(source = %crate::pretty::clip(&s.info().path), "source opened");
                self.info = s.info().clone();
                if !s.is_live() {
                    // A file opened again starts over: its frames follow the last one sent.
                    self.clock.restart(frame_period(&self.info));
                }
                self.source = Some(s);
                self.stats.set_lost(None);
                Ok(())
            }
            Reopen::Abandoned if self.cancel.is_cancelled() => Err(Some(Closed::Cancelled)),
            Reopen::Abandoned => Err(None),
            Reopen::Failed(e) => Err(Some(Closed::Failed(e))),
        }
    }

    /// A camera that went away: report it, close the dead device, wait for it to come back
    /// (or for the gate to stop wanting it).
    fn camera_gone(&mut self, e: SourceError) -> Result<(), Option<Closed>> {
        tracing::warn!("{e}; waiting for the camera to come back");
        self.stats.set_lost(Some(e.to_string()));
        let gaps = self.stats.current_gaps.swap(0, Ordering::Relaxed);
        self.stats.sequence_gaps.fetch_add(gaps, Ordering::Relaxed);
        // Close the dead device before opening it again.
        self.close_source();
        self.open_again(REOPEN_FIRST)?;
        tracing::info!("the camera is back");
        Ok(())
    }
}

/// Keeps a file's seq and t increasing across `--loop` restarts and reopenings.
#[derive(Debug, Default)]
struct Clock {
    seq_offset: u64,
    t_offset: Duration,
    /// The last frame's (seq, t), after the offsets; `None` before the first frame.
    last: Option<(u64, Duration)>,
}

impl Clock {
    fn stamp(&mut self, frame: &mut Frame) {
        frame.seq += self.seq_offset;
        frame.timestamp += self.t_offset;
        self.last = Some((frame.seq, frame.timestamp));
    }

    /// The file starts over: its next frame follows the last one by one frame period.
    fn restart(&mut self, period: Duration) {
        if let Some((seq, t)) = self.last {
            self.seq_offset = seq + 1;
            self.t_offset = t + period;
        }
    }
}

fn frame_period(info: &crate::frame::SourceInfo) -> Duration {
    Duration::from_secs_f64(1.0 / info.fps.max(0.001))
}

/// How an attempt to open a source again ended.
enum Reopen {
    Opened(Box<dyn FrameSource>),
    /// Shutdown was requested, or the gate no longer wants the source.
    Abandoned,
    /// A file could not be opened again.
    Failed(SourceError),
}

/// Opens `spec`, first after `first` (zero: at once). A camera that is not there is tried
/// again, backing off, until it works, `cancel` fires or `gate` stops wanting it; a file that
/// cannot be opened fails at once.
fn reopen_source(
    spec: &SourceSpec,
    first: Duration,
    gate: &SourceGate,
    cancel: &CancellationToken,
) -> Reopen {
    let mut wait = first;
    loop {
        let until = Instant::now() + wait;
        loop {
            if cancel.is_cancelled() || !gate.wanted() {
                return Reopen::Abandoned;
            }
            if Instant::now() >= until {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        match crate::source::open_cancellable(spec, cancel) {
            Ok(s) => return Reopen::Opened(s),
            Err(_) if cancel.is_cancelled() => return Reopen::Abandoned,
            Err(e) if matches!(spec, SourceSpec::File { .. }) => return Reopen::Failed(e),
            Err(e) => tracing::debug!(error = %e, "the camera is not back yet"),
        }
        wait = (wait * 2).clamp(REOPEN_FIRST, REOPEN_MAX);
    }
}

/// Sleeps until `due`, in short steps so that shutdown is noticed; false if cancelled.
fn pace_until(due: Instant, cancel: &CancellationToken) -> bool {
    while let Some(left) = due.checked_duration_since(Instant::now()) {
        if cancel.is_cancelled() {
            return false;
        }
        std::thread::sleep(left.min(Duration::from_millis(50)));
    }
    true
}

/// Reads frames from `source` into `slot` until the stream ends, fails, is cancelled, or
/// `gate` (when given) stops wanting the source (then `None`).
fn capture_loop(
    source: &mut dyn FrameSource,
    slot: &FrameSlot,
    mode: ReplayMode,
    stats: &CaptureStats,
    cancel: &CancellationToken,
    clock: &mut Clock,
    gate: Option<&SourceGate>,
) -> Option<Closed> {
    let live = source.is_live();
    let pace = mode.realtime && !live;
    // Real-time replay: frame t is due at `started` + (t - the first frame's t).
    let started = Instant::now();
    let mut t0 = None;
    let period = frame_period(source.info());
    let mut read_in_run = 0u64;
    loop {
        if cancel.is_cancelled() {
            return Some(Closed::Cancelled);
        }
        if gate.is_some_and(|g| !g.wanted()) {
            return None;
        }
        let mut frame = slot.take_buffer();
        match source.read_frame(&mut frame) {
            Ok(Fetched::Frame) => {
                read_in_run += 1;
                if live {
                    stats
                        .current_gaps
                        .store(source.sequence_gaps(), Ordering::Relaxed);
                } else {
                    clock.stamp(&mut frame);
                }
                if pace {
                    let first = *t0.get_or_insert(frame.timestamp);
                    let due = started + frame.timestamp.saturating_sub(first);
                    if !pace_until(due, cancel) {
                        return Some(Closed::Cancelled);
                    }
                }
                if !slot.publish(frame, cancel) {
                    return Some(Closed::Cancelled);
                }
            }
            Ok(Fetched::Idle) => slot.recycle(frame),
            Ok(Fetched::End) => {
                slot.recycle(frame);
                if !mode.looped || read_in_run == 0 {
                    return Some(Closed::End);
                }
                if let Err(e) = source.rewind() {
                    return Some(Closed::Failed(e));
                }
                read_in_run = 0;
                clock.restart(period);
            }
            Err(_) if cancel.is_cancelled() => {
                // A stream's read gave up because of the stop, not because of the stream.
                slot.recycle(frame);
                return Some(Closed::Cancelled);
            }
            Err(e) => {
                slot.recycle(frame);
                return Some(Closed::Failed(e));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn realtime_file(
        slot: &Arc<FrameSlot>,
        gate: &Arc<SourceGate>,
        cancel: &CancellationToken,
    ) -> CaptureHandle {
        let spec = SourceSpec::File {
            path: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/rest.y4m"),
            raw: None,
        };
        let source = crate::source::open(&spec).unwrap();
        let mode = ReplayMode {
            realtime: true,
            looped: false,
        };
        CaptureHandle::spawn(
            CaptureSource {
                source,
                reopen: Some(spec),
            },
            slot.clone(),
            mode,
            Arc::new(CaptureStats::default()),
            gate.clone(),
            cancel.clone(),
        )
        .unwrap()
    }

    fn next_seq(slot: &FrameSlot) -> u64 {
        match slot.next(Duration::from_secs(10)) {
            Next::Frame(f) => f.seq,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_gate_closes_and_reopens_the_source_and_seq_keeps_increasing() {
        let slot = Arc::new(FrameSlot::new(SlotPolicy::NewestWins));
        let gate = Arc::new(SourceGate::new(true));
        let cancel = CancellationToken::new();
        let handle = realtime_file(&slot, &gate, &cancel);
        let before = next_seq(&slot);
        assert!(gate.wait_open(true, Duration::from_secs(10)));
        gate.set_wanted(false);
        assert!(gate.wait_open(false, Duration::from_secs(10)), "not closed");
        // Nothing arrives while closed (at most the frame that was pending).
        let _ = slot.next(Duration::ZERO);
        assert!(matches!(
            slot.next(Duration::from_millis(300)),
            Next::Timeout
        ));
        gate.set_wanted(true);
        assert!(
            gate.wait_open(true, Duration::from_secs(10)),
            "not reopened"
        );
        let after = next_seq(&slot);
        assert!(after > before, "seq {after} after {before}");
        gate.set_wanted(false);
        assert!(
            gate.wait_open(false, Duration::from_secs(10)),
            "not closed again"
        );
        // Shutdown ends the wait of a closed gate.
        cancel.cancel();
        handle.join();
    }

    #[test]
    fn a_closed_gate_waits_and_shutdown_ends_the_wait() {
        let slot = Arc::new(FrameSlot::new(SlotPolicy::NewestWins));
        let gate = Arc::new(SourceGate::new(false));
        let cancel = CancellationToken::new();
        let handle = realtime_file(&slot, &gate, &cancel);
        assert!(matches!(
            slot.next(Duration::from_millis(300)),
            Next::Timeout
        ));
        assert!(!gate.state().open);
        cancel.cancel();
        handle.join();
        assert!(matches!(
            slot.next(Duration::from_secs(1)),
            Next::Closed(Closed::Cancelled)
        ));
    }
}
