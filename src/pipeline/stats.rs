//! The live figures of a running pipeline, shared between its flow worker (which writes them)
//! and the daemon (which reads them for `status`).

use crate::capture::{CaptureStats, FrameSlot, SourceGate};
use crate::protocol::{ReadoutInfo, State};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Frames whose hand-off (and publish) instant is remembered.
const HANDOFF_LOG: usize = 512;

/// The instants of the last frames' events (seq, instant), for latency measurement.
#[derive(Default)]
struct TimeLog(Mutex<VecDeque<(u64, Instant)>>);

impl TimeLog {
    fn find(&self, seq: u64) -> Option<Instant> {
        let log = self.0.lock().unwrap_or_else(|e| e.into_inner());
        log.iter().rev().find(|(s, _)| *s == seq).map(|(_, t)| *t)
    }

    fn note(&self, seq: u64) {
        let mut log = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if log.len() == HANDOFF_LOG {
            log.pop_front();
        }
        log.push_back((seq, Instant::now()));
    }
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
    /// Whether the source is wanted and open (the on-demand camera).
    pub gate: Arc<SourceGate>,
    slot: Arc<FrameSlot>,
    live: Mutex<Live>,
    /// When the worker took each of the last frames, for latency measurement.
    handoffs: TimeLog,
    /// When the daemon began publishing each of the last frames' `motion` line to the clients.
    publishes: TimeLog,
    /// The rolling readout the tracker corrects for, after the last frame.
    readout: Mutex<Option<ReadoutInfo>>,
}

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
    /// The figures of a pipeline whose frames pass through `slot`: nothing yet, `starting`.
    pub(super) fn new(slot: Arc<FrameSlot>) -> PipelineStats {
        PipelineStats {
            frames: AtomicU64::new(0),
            scrolls: AtomicU64::new(0),
            lost_frames: AtomicU64::new(0),
            capture: Arc::new(CaptureStats::default()),
            gate: Arc::new(SourceGate::new(true)),
            slot,
            live: Mutex::new(Live {
                state: State::Starting,
                seq: None,
                t: None,
                fps: 0.0,
                window_start: None,
                window_frames: 0,
            }),
            handoffs: TimeLog::default(),
            publishes: TimeLog::default(),
            readout: Mutex::new(None),
        }
    }

    /// The rolling readout the tracker corrects for, once a frame was processed.
    pub fn readout(&self) -> Option<ReadoutInfo> {
        *self.readout.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The readout after the last frame.
    pub(super) fn set_readout(&self, r: ReadoutInfo) {
        *self.readout.lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
    }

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

    /// A processed frame: its state, seq and t.
    pub(super) fn record(&self, state: State, seq: u64, t: f64) {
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
        self.handoffs.find(seq)
    }

    /// The worker took frame `seq` now.
    pub(super) fn note_handoff(&self, seq: u64) {
        self.handoffs.note(seq);
    }

    /// When the daemon began publishing frame `seq`'s `motion` line to the clients (the last
    /// 512 frames only): what the fan-out adds is measured from there.
    pub fn publish_time(&self, seq: u64) -> Option<Instant> {
        self.publishes.find(seq)
    }

    /// The daemon begins publishing frame `seq`'s `motion` line now.
    pub(crate) fn note_publish(&self, seq: u64) {
        self.publishes.note(seq);
    }

    /// A state change that is not a frame's (paused, source lost, ended).
    pub(super) fn set_state(&self, state: State) {
        self.live.lock().unwrap_or_else(|e| e.into_inner()).state = state;
    }
}
