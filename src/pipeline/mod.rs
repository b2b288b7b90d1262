//! The production pipeline: source -> capture thread -> flow worker -> protocol messages.
//!
//! The daemon and `camscroll replay` both run exactly this; they differ only in where the
//! messages go (clients on the socket, or stdout). The flow worker owns the tracker (and so all
//! OpenCV state) and the gesture pipeline; it emits plain protocol values.
//!
//! The worker's state machine (`worker`) takes frames and controls and returns the messages
//! they make; its thread (`run`) feeds it from the capture slot and passes them on; the live
//! figures for `status` are [`PipelineStats`].

mod run;
mod stats;
mod worker;

pub use stats::PipelineStats;
/// The flow worker, for the simulated trial (`trial/simulate.rs`), which runs it in process.
pub(crate) use worker::FlowWorker;

use crate::capture::{CaptureHandle, CaptureSource, FrameSlot, SlotPolicy};
use crate::config::Settings;
use crate::gesture::ScrollParams;
use crate::protocol::ServerMessage;
use crate::record::Recorder;
use crate::source::{FrameSource, SourceError};
use crate::tracker::{TrackerError, TrackerParams};
use crate::zoom::ZoomParams;
use run::Runner;
use std::sync::Arc;
use std::thread::JoinHandle;
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;

/// Messages buffered between the worker and whoever consumes them.
const EVENT_QUEUE: usize = 1024;

/// Errors that end the pipeline.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Source(#[from] SourceError),
    #[error("motion tracking failed: {0}")]
    Tracker(#[from] TrackerError),
    #[error("cannot start the {what} thread: {source}")]
    Thread {
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
    #[error("the {0} thread panicked")]
    Panicked(&'static str),
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
}

/// A change the daemon asks of the running worker.
#[derive(Debug, Clone, PartialEq)]
pub enum Control {
    /// Stop tracking and scrolling. A file holds its place; a camera's frames are discarded.
    Pause,
    /// Scroll again from a new reference (the first frame after is `starting`).
    Resume,
    /// Start a new track now: new features, new reference, gesture state forgotten.
    Recenter,
    /// The daemon closes the source: nothing consumes motion (state `idle`; frames that
    /// still arrive are discarded).
    Idle,
    /// The daemon opens the source again for a consumer: a new track starts.
    Wake,
    /// New live settings; a changed tracker is rebuilt (a new track starts).
    Settings {
        tracker: Box<TrackerParams>,
        scroll: Box<ScrollParams>,
        zoom: Box<ZoomParams>,
    },
}

/// The running pipeline: owns both threads and joins them when dropped.
pub struct Pipeline {
    capture: Option<CaptureHandle>,
    worker: Option<JoinHandle<Result<(), PipelineError>>>,
    stats: Arc<PipelineStats>,
    cancel: CancellationToken,
    control: std::sync::mpsc::Sender<Control>,
}

impl Pipeline {
    /// Starts capture and flow threads on `source`. Messages arrive on the returned receiver;
    /// it closes when the pipeline ends. `cancel` (or dropping the pipeline) stops it.
    pub fn start(
        source: Box<dyn FrameSource>,
        settings: &Settings,
        cancel: CancellationToken,
    ) -> Result<(Pipeline, mpsc::Receiver<ServerMessage>), PipelineError> {
        Pipeline::start_recording(source, settings, cancel, None)
    }

    /// As [`Pipeline::start`], with every frame the worker processes also written by
    /// `recorder`; the pipeline ends when the recorder's frame limit is reached.
    pub fn start_recording(
        source: Box<dyn FrameSource>,
        settings: &Settings,
        cancel: CancellationToken,
        recorder: Option<Recorder>,
    ) -> Result<(Pipeline, mpsc::Receiver<ServerMessage>), PipelineError> {
        // --loop on a FIFO fails here, at start, not after one pass.
        crate::source::check_loop(source.as_ref(), settings.replay.looped)?;
        let cancel = cancel.child_token();
        let policy = if source.is_live() || settings.replay.realtime {
            SlotPolicy::NewestWins
        } else {
            SlotPolicy::Lossless
        };
        let slot = Arc::new(FrameSlot::new(policy));
        let stats = Arc::new(PipelineStats::new(slot.clone()));
        let (tx, rx) = mpsc::channel(EVENT_QUEUE);
        let (control, control_rx) = std::sync::mpsc::channel();
        if settings.start_paused {
            let _ = control.send(Control::Pause);
        }
        let runner = Runner {
            slot: slot.clone(),
            stats: stats.clone(),
            tx,
            control: control_rx,
            cancel: cancel.clone(),
            recorder,
        };
        let worker = runner.spawn(
            settings.tracker.clone(),
            settings.scroll,
            settings.zoom.clone(),
        )?;
        let capture = spawn_capture(source, settings, slot, &stats, &cancel)?;
        Ok((
            Pipeline {
                capture: Some(capture),
                worker: Some(worker),
                stats,
                cancel,
                control,
            },
            rx,
        ))
    }

    /// Passes a change to the worker; it takes effect before the next frame.
    pub fn control(&self, c: Control) {
        // A send error means the worker has ended: nothing left to change.
        let _ = self.control.send(c);
    }

    pub fn stats(&self) -> &Arc<PipelineStats> {
        &self.stats
    }

    /// Asks both threads to stop (waking a capture thread that waits for the source to be
    /// wanted).
    pub fn stop(&self) {
        self.cancel.cancel();
        self.stats.gate.wake();
    }

    /// Waits for both threads (blocking) and returns how the worker ended. Call after the
    /// receiver has been drained or dropped, or after [`Pipeline::stop`].
    pub fn join(mut self) -> Result<(), PipelineError> {
        self.join_inner()
    }

    fn join_inner(&mut self) -> Result<(), PipelineError> {
        let worker = match self.worker.take() {
            Some(w) => w.join().unwrap_or(Err(PipelineError::Panicked("flow"))),
            None => Ok(()),
        };
        self.stop();
        if let Some(c) = self.capture.take() {
            c.join();
        }
        worker
    }
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        self.stop();
        let _ = self.join_inner();
    }
}

/// Starts the capture thread of `source` into `slot` (a camera is reopened with the
/// configured source when it goes away); cancels the pipeline if it cannot start.
fn spawn_capture(
    source: Box<dyn FrameSource>,
    settings: &Settings,
    slot: Arc<FrameSlot>,
    stats: &PipelineStats,
    cancel: &CancellationToken,
) -> Result<CaptureHandle, PipelineError> {
    // A camera is reopened when it comes back or when the gate wants it again; so is a file
    // replayed in real time. A fast replay is never closed.
    let gated = source.is_live() || settings.replay.realtime;
    CaptureHandle::spawn(
        CaptureSource {
            source,
            reopen: gated.then(|| settings.source.clone()),
        },
        slot,
        settings.replay,
        stats.capture.clone(),
        stats.gate.clone(),
        cancel.clone(),
    )
    .map_err(|source| {
        cancel.cancel();
        PipelineError::Thread {
            what: "capture",
            source,
        }
    })
}
