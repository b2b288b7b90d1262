//! The flow worker's thread: takes frames from the capture slot and controls from the daemon,
//! feeds them to the [`FlowWorker`], records the frames it tracks, keeps the live figures, and
//! passes its messages on to the channel.

use super::worker::{FlowWorker, FrameOutput};
use super::{Control, PipelineError, PipelineStats};
use crate::capture::{Closed, FrameSlot, Next, SlotPolicy};
use crate::gesture::ScrollParams;
use crate::protocol::{ErrorCode, ServerMessage, State, Status};
use crate::record::Recorder;
use crate::tracker::TrackerParams;
use crate::zoom::ZoomParams;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::thread::JoinHandle;
use std::time::Duration;
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;

/// How long the worker waits for a frame before it looks at cancellation and the source.
const FRAME_WAIT: Duration = Duration::from_millis(50);
/// While paused: how long a camera's frames are waited for, and how often a file's worker
/// looks at cancellation.
const PAUSED_WAIT: Duration = Duration::from_millis(100);
const PAUSED_POLL: Duration = Duration::from_millis(10);

/// Whether the worker goes on after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Step {
    Go,
    /// The source ended, the pipeline was cancelled, the recording is full, or nobody listens
    /// any more: stop quietly.
    Stop,
}

/// Everything the worker's thread owns besides the worker.
pub(super) struct Runner {
    pub slot: Arc<FrameSlot>,
    pub stats: Arc<PipelineStats>,
    pub tx: mpsc::Sender<ServerMessage>,
    pub control: std::sync::mpsc::Receiver<Control>,
    pub cancel: CancellationToken,
    pub recorder: Option<Recorder>,
}

impl Runner {
    /// Starts the worker's thread with these settings.
    pub fn spawn(
        self,
        tracker: TrackerParams,
        scroll: ScrollParams,
        zoom: ZoomParams,
    ) -> Result<JoinHandle<Result<(), PipelineError>>, PipelineError> {
        std::thread::Builder::new()
            .name("camscroll-flow".into())
            .spawn(move || self.run(&tracker, &scroll, &zoom))
            .map_err(|source| PipelineError::Thread {
                what: "flow",
                source,
            })
    }

    /// Runs the worker until it stops or fails; then finishes the recording, tells the
    /// listeners of a failure, and ends capture too.
    fn run(
        mut self,
        tracker: &TrackerParams,
        scroll: &ScrollParams,
        zoom: &ZoomParams,
    ) -> Result<(), PipelineError> {
        let mut result = FlowWorker::new(tracker, scroll, zoom)
            .map_err(PipelineError::from)
            .and_then(|mut worker| self.run_worker(&mut worker));
        if let Some(r) = self.recorder.take()
            && let Err(e) = r.finish()
        {
            result = result.and(Err(e.into()));
        }
        if let Err(e) = &result {
            let code = match e {
                PipelineError::Source(_) => ErrorCode::SourceError,
                _ => ErrorCode::Internal,
            };
            let _ = self
                .tx
                .blocking_send(ServerMessage::error(code, e.to_string()));
        }
        // Whatever ended the worker ends capture too.
        self.cancel.cancel();
        result
    }

    fn run_worker(&mut self, worker: &mut FlowWorker) -> Result<(), PipelineError> {
        loop {
            while let Ok(c) = self.control.try_recv() {
                // The on-demand source follows the worker's controls, after their status.
                let gate = match c {
                    Control::Idle => Some(false),
                    Control::Wake => Some(true),
                    _ => None,
                };
                if let Some(status) = worker.apply(c)?
                    && self.announce(status) == Step::Stop
                {
                    return Ok(());
                }
                if let Some(want) = gate {
                    self.stats.gate.set_wanted(want);
                }
            }
            let step = if worker.holding() {
                self.idle()?
            } else {
                self.step(worker)?
            };
            if step == Step::Stop {
                return Ok(());
            }
        }
    }

    /// Paused (or closed for want of a consumer): a file waits where it is (its capture thread blocks on the full slot); a
    /// camera keeps streaming and its frames are taken and discarded, not counted as dropped.
    fn idle(&self) -> Result<Step, PipelineError> {
        if self.slot.policy() == SlotPolicy::Lossless {
            if self.cancel.is_cancelled() {
                return Ok(Step::Stop);
            }
            std::thread::sleep(PAUSED_POLL);
            return Ok(Step::Go);
        }
        match self.slot.next(PAUSED_WAIT) {
            Next::Frame(f) => self.slot.recycle(f),
            Next::Timeout => {}
            Next::Closed(Closed::Failed(e)) => return Err(e.into()),
            Next::Closed(_) => return Ok(Step::Stop),
        }
        Ok(self.go_on())
    }

    /// Takes the next frame (if one comes in time), records it, and tracks it.
    fn step(&mut self, worker: &mut FlowWorker) -> Result<Step, PipelineError> {
        let frame = match self.slot.next(FRAME_WAIT) {
            Next::Frame(f) => {
                self.stats.note_handoff(f.seq);
                f
            }
            Next::Timeout => return Ok(self.timeout(worker)),
            Next::Closed(Closed::Cancelled) => return Ok(Step::Stop),
            Next::Closed(Closed::End) => {
                self.announce(worker.announce(State::Ended, "end of file"));
                return Ok(Step::Stop);
            }
            Next::Closed(Closed::Failed(e)) => return Err(e.into()),
        };
        if let Some(rec) = &mut self.recorder {
            if rec.is_full() {
                self.slot.recycle(frame);
                return Ok(Step::Stop);
            }
            if let Err(e) = rec.record(&frame) {
                self.slot.recycle(frame);
                return Err(e.into());
            }
        }
        let output = worker.on_frame(&frame);
        self.slot.recycle(frame);
        let step = match output? {
            Some(output) => self.emit(output),
            None => Step::Go,
        };
        // The features for the next frame, once this frame's messages are out.
        worker.prepare_next()?;
        Ok(step)
    }

    /// No frame came in time: a camera that went away is announced (once).
    fn timeout(&self, worker: &mut FlowWorker) -> Step {
        if self.cancel.is_cancelled() {
            return Step::Stop;
        }
        if worker.state() != State::SourceLost
            && let Some(why) = self.stats.capture.lost()
        {
            return self.announce(worker.announce(State::SourceLost, why));
        }
        Step::Go
    }

    /// Counts a processed frame and sends its messages.
    fn emit(&self, output: FrameOutput) -> Step {
        let FrameOutput {
            status,
            motion,
            scroll,
            zoom,
            rotate,
            lost,
            readout,
        } = output;
        self.stats.set_readout(readout);
        self.stats.frames.fetch_add(1, Ordering::Relaxed);
        if lost {
            self.stats.lost_frames.fetch_add(1, Ordering::Relaxed);
        }
        self.stats.record(motion.state, motion.seq, motion.t);
        if let Some(status) = status
            && self.send(ServerMessage::Status(status)) == Step::Stop
        {
            return Step::Stop;
        }
        if self.send(ServerMessage::Motion(motion)) == Step::Stop {
            return Step::Stop;
        }
        if let Some(scroll) = scroll {
            self.stats.scrolls.fetch_add(1, Ordering::Relaxed);
            if self.send(ServerMessage::Scroll(scroll)) == Step::Stop {
                return Step::Stop;
            }
        }
        let rest = [
            zoom.map(ServerMessage::Zoom),
            rotate.map(ServerMessage::Rotate),
        ];
        for m in rest.into_iter().flatten() {
            if self.send(m) == Step::Stop {
                return Step::Stop;
            }
        }
        Step::Go
    }

    /// A state change that is not a frame's: into the live figures, and to the listeners.
    fn announce(&self, status: Status) -> Step {
        self.stats.set_state(status.state);
        self.send(ServerMessage::Status(status))
    }

    /// Sends `msg`; a closed receiver means nobody listens any more.
    fn send(&self, msg: ServerMessage) -> Step {
        match self.tx.blocking_send(msg) {
            Ok(()) => Step::Go,
            Err(_) => Step::Stop,
        }
    }

    fn go_on(&self) -> Step {
        if self.cancel.is_cancelled() {
            Step::Stop
        } else {
            Step::Go
        }
    }
}
