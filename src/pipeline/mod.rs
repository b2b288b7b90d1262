//! The production pipeline: source -> capture thread -> flow worker -> protocol messages.
//!
//! The daemon and `camscroll replay` both run exactly this; they differ only in where the
//! messages go (clients on the socket, or stdout). The flow worker owns the tracker (and so all
//! OpenCV state) and the gesture pipeline; it emits plain protocol values.

use crate::capture::{CaptureHandle, CaptureStats, Closed, FrameSlot, Next, SlotPolicy};
use crate::config::Settings;
use crate::gesture::{Clutch, ClutchState, GesturePipeline, ScrollParams, Vec2};
use crate::protocol::{self, ServerMessage, State};
use crate::record::Recorder;
use crate::source::{FrameSource, SourceError};
use crate::tracker::{Tracker, TrackerError, TrackerParams};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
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
    /// New live settings; a changed tracker is rebuilt (a new track starts).
    Settings {
        tracker: Box<TrackerParams>,
        scroll: Box<ScrollParams>,
    },
}

/// Live figures of a running pipeline, for `status`.
pub struct PipelineStats {
    /// Frames the worker processed.
    pub frames: AtomicU64,
    /// Scroll messages emitted.
    pub scrolls: AtomicU64,
    /// Frames processed while `lost`.
    pub lost_frames: AtomicU64,
    pub capture: Arc<CaptureStats>,
    slot: Arc<FrameSlot>,
    live: Mutex<Live>,
    /// When the worker took each of the last frames (seq, instant), for latency measurement.
    handoffs: Mutex<std::collections::VecDeque<(u64, Instant)>>,
}

/// Frames whose hand-off instant is remembered.
const HANDOFF_LOG: usize = 512;

#[derive(Debug, Clone, Copy)]
struct Live {
    state: State,
    seq: Option<u64>,
    t: Option<f64>,
    fps: f64,
    window_start: Option<Instant>,
    window_frames: u64,
}

impl PipelineStats {
    /// Frames the capture thread replaced before the worker took them.
    pub fn dropped(&self) -> u64 {
        self.slot.dropped()
    }

    /// Frames the driver dropped before camscroll saw them (sequence gaps), so far.
    pub fn driver_dropped(&self) -> u64 {
        self.capture.sequence_gaps.load(Ordering::Relaxed)
            + self.capture.current_gaps.load(Ordering::Relaxed)
    }

    /// Current state, last seq and t, and frames per second over the last second.
    pub fn live(&self) -> (State, Option<u64>, Option<f64>, f64) {
        let l = *self.live.lock().unwrap_or_else(|e| e.into_inner());
        (l.state, l.seq, l.t, l.fps)
    }

    fn record(&self, state: State, seq: u64, t: f64) {
        let mut l = self.live.lock().unwrap_or_else(|e| e.into_inner());
        l.state = state;
        l.seq = Some(seq);
        l.t = Some(t);
        let now = Instant::now();
        let start = *l.window_start.get_or_insert(now);
        l.window_frames += 1;
        let elapsed = now.duration_since(start);
        if elapsed >= Duration::from_secs(1) {
            l.fps = l.window_frames as f64 / elapsed.as_secs_f64();
            l.window_start = Some(now);
            l.window_frames = 0;
        }
    }

    /// When the worker took frame `seq` from the capture thread (the last 512 frames only).
    pub fn handoff_time(&self, seq: u64) -> Option<Instant> {
        let log = self.handoffs.lock().unwrap_or_else(|e| e.into_inner());
        log.iter().rev().find(|(s, _)| *s == seq).map(|(_, t)| *t)
    }

    fn note_handoff(&self, seq: u64) {
        let mut log = self.handoffs.lock().unwrap_or_else(|e| e.into_inner());
        if log.len() == HANDOFF_LOG {
            log.pop_front();
        }
        log.push_back((seq, Instant::now()));
    }

    fn set_state(&self, state: State) {
        self.live.lock().unwrap_or_else(|e| e.into_inner()).state = state;
    }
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
        let cancel = cancel.child_token();
        let policy = if source.is_live() || settings.replay.realtime {
            SlotPolicy::NewestWins
        } else {
            SlotPolicy::Lossless
        };
        let slot = Arc::new(FrameSlot::new(policy));
        let stats = Arc::new(PipelineStats {
            frames: AtomicU64::new(0),
            scrolls: AtomicU64::new(0),
            lost_frames: AtomicU64::new(0),
            capture: Arc::new(CaptureStats::default()),
            slot: slot.clone(),
            live: Mutex::new(Live {
                state: State::Starting,
                seq: None,
                t: None,
                fps: 0.0,
                window_start: None,
                window_frames: 0,
            }),
            handoffs: Mutex::new(std::collections::VecDeque::with_capacity(HANDOFF_LOG)),
        });
        let (tx, rx) = mpsc::channel(EVENT_QUEUE);
        let (control, control_rx) = std::sync::mpsc::channel();
        if settings.start_paused {
            let _ = control.send(Control::Pause);
        }
        let worker = {
            let slot = slot.clone();
            let stats = stats.clone();
            let cancel = cancel.clone();
            let settings = settings.clone();
            std::thread::Builder::new()
                .name("camscroll-flow".into())
                .spawn(move || {
                    let mut recorder = recorder;
                    let mut result = worker_loop(
                        &slot,
                        &settings,
                        &stats,
                        &tx,
                        &control_rx,
                        &cancel,
                        &mut recorder,
                    );
                    if let Some(r) = recorder
                        && let Err(e) = r.finish()
                    {
                        result = result.and(Err(e.into()));
                    }
                    if let Err(e) = &result {
                        let code = match e {
                            PipelineError::Source(_) => "source_error",
                            _ => "internal",
                        };
                        let _ = tx.blocking_send(ServerMessage::error(code, e.to_string()));
                    }
                    // Whatever ended the worker ends capture too.
                    cancel.cancel();
                    result
                })
                .map_err(|source| PipelineError::Thread {
                    what: "flow",
                    source,
                })?
        };
        let reopen = source.is_live().then(|| settings.source.clone());
        let capture = CaptureHandle::spawn(
            source,
            reopen,
            slot,
            settings.replay,
            stats.capture.clone(),
            cancel.clone(),
        )
        .map_err(|source| {
            cancel.cancel();
            PipelineError::Thread {
                what: "capture",
                source,
            }
        })?;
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

    /// Asks both threads to stop.
    pub fn stop(&self) {
        self.cancel.cancel();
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
        self.cancel.cancel();
        if let Some(c) = self.capture.take() {
            c.join();
        }
        worker
    }
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        self.cancel.cancel();
        let _ = self.join_inner();
    }
}

/// Copies the scroll settings into the protocol's view of them.
pub fn settings_view(settings: &Settings) -> protocol::SettingsView {
    protocol::SettingsView {
        scale_x: settings.scroll.scale_x,
        scale_y: settings.scroll.scale_y,
        threshold_x: settings.scroll.threshold_x,
        threshold_y: settings.scroll.threshold_y,
        invert_x: settings.scroll.invert_x,
        invert_y: settings.scroll.invert_y,
        aggregate: settings.tracker.aggregate.name().into(),
        features: settings.tracker.features as u32,
    }
}

fn worker_loop(
    slot: &FrameSlot,
    settings: &Settings,
    stats: &PipelineStats,
    tx: &mpsc::Sender<ServerMessage>,
    control: &std::sync::mpsc::Receiver<Control>,
    cancel: &CancellationToken,
    recorder: &mut Option<Recorder>,
) -> Result<(), PipelineError> {
    let mut params = settings.tracker.clone();
    let mut tracker = Tracker::new(params.clone())?;
    let mut gesture = GesturePipeline::new(&settings.scroll);
    let mut clutch = Clutch::new(settings.scroll.auto_pause);
    let mut state = State::Starting;
    let mut paused = false;
    // Why the next track starts, for its `starting` status.
    let mut restart_reason: Option<&str> = None;
    let mut last_seq: Option<u64> = None;
    // A closed receiver means nobody listens any more: stop quietly.
    let send = |msg: ServerMessage| tx.blocking_send(msg).is_ok();
    let status = |state: State, seq: Option<u64>, t: Option<f64>, reason: &str| {
        ServerMessage::Status(protocol::Status {
            state,
            seq,
            t,
            reason: Some(reason.into()),
            snapshot: None,
        })
    };
    loop {
        while let Ok(c) = control.try_recv() {
            match c {
                Control::Pause if !paused => {
                    paused = true;
                    clutch.reset();
                    state = State::Paused;
                    stats.set_state(State::Paused);
                    let (_, seq, t, _) = stats.live();
                    if !send(status(State::Paused, seq, t, "paused by a client")) {
                        return Ok(());
                    }
                }
                Control::Resume if paused => {
                    paused = false;
                    tracker.reset();
                    gesture.reset();
                    clutch.reset();
                    restart_reason = Some("resumed: motion is measured from here");
                }
                Control::Pause | Control::Resume => {}
                Control::Recenter => {
                    tracker.reset();
                    gesture.reset();
                    clutch.reset();
                    restart_reason = Some("recentered: a new reference");
                }
                Control::Settings { tracker: t, scroll } => {
                    let (t, scroll) = (*t, *scroll);
                    gesture = GesturePipeline::new(&scroll);
                    if scroll.auto_pause != clutch.params() {
                        clutch = Clutch::new(scroll.auto_pause);
                    }
                    if t != params {
                        tracker = Tracker::new(t.clone())?;
                        params = t;
                        restart_reason = Some("new tracker settings");
                    }
                }
            }
        }
        if paused {
            // A file waits where it is (its capture thread blocks on the full slot); a camera
            // keeps streaming and its frames are taken and discarded, not counted as dropped.
            if slot.policy() == crate::capture::SlotPolicy::Lossless {
                if cancel.is_cancelled() {
                    return Ok(());
                }
                std::thread::sleep(Duration::from_millis(10));
                continue;
            }
            match slot.next(Duration::from_millis(100)) {
                Next::Frame(f) => slot.recycle(f),
                Next::Timeout => {}
                Next::Closed(Closed::Failed(e)) => return Err(e.into()),
                Next::Closed(_) => return Ok(()),
            }
            if cancel.is_cancelled() {
                return Ok(());
            }
            continue;
        }
        let frame = match slot.next(Duration::from_millis(50)) {
            Next::Frame(f) => {
                stats.note_handoff(f.seq);
                f
            }
            Next::Timeout => {
                if cancel.is_cancelled() {
                    return Ok(());
                }
                if state != State::SourceLost
                    && let Some(why) = stats.capture.lost()
                {
                    state = State::SourceLost;
                    stats.set_state(State::SourceLost);
                    let (_, seq, t, _) = stats.live();
                    if !send(status(State::SourceLost, seq, t, &why)) {
                        return Ok(());
                    }
                }
                continue;
            }
            Next::Closed(Closed::Cancelled) => return Ok(()),
            Next::Closed(Closed::End) => {
                stats.set_state(State::Ended);
                let (_, seq, t, _) = stats.live();
                send(status(State::Ended, seq, t, "end of file"));
                return Ok(());
            }
            Next::Closed(Closed::Failed(e)) => return Err(e.into()),
        };
        // A sequence that goes backwards (a file started over, a camera back) starts a new
        // track.
        if last_seq.is_some_and(|s| frame.seq <= s) || state == State::SourceLost {
            tracker.reset();
            gesture.reset();
            clutch.reset();
            if state == State::SourceLost {
                restart_reason = Some("the camera is back");
            }
        }
        last_seq = Some(frame.seq);
        if let Some(rec) = recorder {
            if rec.is_full() {
                slot.recycle(frame);
                return Ok(());
            }
            if let Err(e) = rec.record(&frame) {
                slot.recycle(frame);
                return Err(e.into());
            }
        }
        let estimate = tracker.process(&frame);
        let (seq, t) = (frame.seq, frame.timestamp.as_secs_f64());
        slot.recycle(frame);
        let estimate = estimate?;
        let measured_state = if !estimate.measured() {
            State::Starting
        } else if estimate.reliable() {
            State::Tracking
        } else {
            State::Lost
        };
        // The auto-pause watches measured frames only; while it holds, nothing scrolls.
        let clutch_change = if estimate.measured() {
            clutch.update(estimate.reliable(), t)
        } else {
            None
        };
        let held = clutch.state() == ClutchState::Held;
        let new_state = if held {
            State::AutoPaused
        } else {
            measured_state
        };
        stats.frames.fetch_add(1, Ordering::Relaxed);
        if measured_state == State::Lost {
            stats.lost_frames.fetch_add(1, Ordering::Relaxed);
        }
        stats.record(new_state, seq, t);
        let reason_now = restart_reason.take();
        if new_state != state || (new_state == State::Starting && reason_now.is_some()) {
            state = new_state;
            let ap = clutch.params();
            let reason = match (clutch_change, estimate.lost_reason()) {
                (Some(ClutchState::Held), _) => Some(format!(
                    "lost for {} s (lens covered, blank or dark): scrolling is held until tracking is stable for {} s",
                    ap.after, ap.resume_after
                )),
                (Some(ClutchState::Engaged), _) => Some(format!(
                    "tracking stable for {} s: scrolling again",
                    ap.resume_after
                )),
                (None, Some(r)) => Some(r.describe().to_string()),
                (None, None) if state == State::Starting => {
                    Some(reason_now.unwrap_or("first frame of a new track").into())
                }
                (None, None) => None,
            };
            if !send(ServerMessage::Status(protocol::Status {
                state,
                seq: Some(seq),
                t: Some(t),
                reason,
                snapshot: None,
            })) {
                return Ok(());
            }
        }
        let (vx, vy) = if held {
            (0.0, 0.0)
        } else {
            (estimate.vx, estimate.vy)
        };
        if !send(ServerMessage::Motion(protocol::Motion {
            seq,
            t,
            vx,
            vy,
            tracked: estimate.tracked as u32,
            quality: estimate.quality(),
            spread: estimate.spread,
            state,
        })) {
            return Ok(());
        }
        if let Some(d) = gesture.step(Vec2::new(vx, vy), estimate.reliable() && !held, t) {
            stats.scrolls.fetch_add(1, Ordering::Relaxed);
            if !send(ServerMessage::Scroll(protocol::Scroll {
                seq,
                t,
                dx: d.x,
                dy: d.y,
                first_seq: None,
                merged: None,
            })) {
                return Ok(());
            }
        }
    }
}
