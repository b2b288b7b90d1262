//! The flow worker's state machine: the tracker (and so all OpenCV state), the gesture
//! pipeline and the auto-pause, and the state they add up to. It takes frames and controls and
//! returns the protocol messages they make; where frames come from and where messages go is
//! the thread's business ([`super::run`]).

use super::Control;
use crate::frame::Frame;
use crate::gesture::{AutoPause, AutoPauseState, GesturePipeline, ScrollParams, Vec2};
use crate::protocol::{Motion, ReadoutInfo, ReadoutMode, Rotate, Scroll, State, Status, Zoom};
use crate::tracker::{Estimate, LostReason, Tracker, TrackerError, TrackerParams, Verdict};
use crate::zoom::{ZoomParams, ZoomStage};

/// Why the state is `idle`.
const IDLE_REASON: &str = "no client consumes motion: the source is closed";

/// What one processed frame makes, in the order it is sent.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameOutput {
    /// A state change (or a new track's `starting`), before the frame's motion.
    pub status: Option<Status>,
    pub motion: Motion,
    /// The gesture pipeline's delta, if it scrolls.
    pub scroll: Option<Scroll>,
    /// The zoom gesture's step, if it zooms (`zoom.enabled`).
    pub zoom: Option<Zoom>,
    /// The frame's roll, on a tracked frame that rolled.
    pub rotate: Option<Rotate>,
    /// The frame was measured `lost` (also while the auto-pause holds, which reports it as
    /// `auto_paused`).
    pub lost: bool,
    /// The rolling readout the tracker corrects for, after this frame.
    pub readout: ReadoutInfo,
}

/// The flow worker's state.
pub struct FlowWorker {
    tracker: Tracker,
    gesture: GesturePipeline,
    zoom: ZoomStage,
    auto_pause: AutoPause,
    /// The state last announced.
    state: State,
    paused: bool,
    /// The source is closed for want of a consumer (state `idle`).
    closed: bool,
    /// Why the next track starts, for its `starting` status.
    restart_reason: Option<&'static str>,
    /// The last frame's seq and t.
    last: Option<(u64, f64)>,
    /// The time of a frame the tracker set aside (a glitch or an abrupt start): its motion, if
    /// found real on the next frame, goes through the gesture pipeline then, at this time.
    set_aside: Option<f64>,
}

impl FlowWorker {
    pub fn new(
        tracker: &TrackerParams,
        scroll: &ScrollParams,
        zoom: &ZoomParams,
    ) -> Result<FlowWorker, TrackerError> {
        Ok(FlowWorker {
            tracker: Tracker::new(tracker.clone())?,
            gesture: GesturePipeline::new(scroll),
            zoom: ZoomStage::new(zoom.clone()),
            auto_pause: AutoPause::new(scroll.auto_pause),
            state: State::Starting,
            paused: false,
            closed: false,
            restart_reason: None,
            last: None,
            set_aside: None,
        })
    }

    /// The state last announced.
    pub fn state(&self) -> State {
        self.state
    }

    /// Paused, or the source closed for want of a consumer: frames are not tracked.
    pub fn holding(&self) -> bool {
        self.paused || self.closed
    }

    /// Applies `c`; returns the status to announce, if it makes one. Fails only when new
    /// tracker settings cannot be applied.
    pub fn apply(&mut self, c: Control) -> Result<Option<Status>, TrackerError> {
        match c {
            Control::Pause if !self.paused => {
                self.paused = true;
                self.auto_pause.reset();
                self.zoom.reset();
                return Ok(Some(self.announce(State::Paused, "paused by a client")));
            }
            Control::Resume if self.paused => {
                self.paused = false;
                self.new_track(Some("resumed: motion is measured from here"));
                if self.closed {
                    return Ok(Some(self.announce(State::Idle, IDLE_REASON)));
                }
            }
            Control::Pause | Control::Resume => {}
            Control::Recenter => self.new_track(Some("recentered: a new reference")),
            Control::Idle if !self.closed => {
                self.closed = true;
                self.new_track(None);
                if !self.paused {
                    return Ok(Some(self.announce(State::Idle, IDLE_REASON)));
                }
            }
            Control::Wake if self.closed => {
                self.closed = false;
                self.new_track(Some("a consumer came: the source is open again"));
            }
            Control::Idle | Control::Wake => {}
            Control::Settings {
                tracker,
                scroll,
                zoom,
            } => self.configure(*tracker, *scroll, *zoom)?,
        }
        Ok(None)
    }

    /// New live settings: a new gesture pipeline, new zoom parameters (its state kept); a new
    /// auto-pause and a new tracker (and so a new track) only if their settings changed.
    fn configure(
        &mut self,
        tracker: TrackerParams,
        scroll: ScrollParams,
        zoom: ZoomParams,
    ) -> Result<(), TrackerError> {
        self.gesture = GesturePipeline::new(&scroll);
        self.zoom.set_params(zoom);
        if scroll.auto_pause != self.auto_pause.params() {
            self.auto_pause = AutoPause::new(scroll.auto_pause);
        }
        if tracker != *self.tracker.params() {
            self.tracker = Tracker::new(tracker)?;
            self.restart_reason = Some("new tracker settings");
        }
        Ok(())
    }

    /// Starts a new track at the next frame: new features, new reference, gesture state and
    /// auto-pause forgotten. `why` is told in its `starting` status; without one, a reason
    /// already pending is kept.
    pub fn new_track(&mut self, why: Option<&'static str>) {
        self.tracker.reset();
        self.gesture.reset();
        self.zoom.reset();
        self.set_aside = None;
        self.auto_pause.reset();
        if why.is_some() {
            self.restart_reason = why;
        }
    }

    /// Enters `state` (not a frame's: paused, source lost, ended) for `reason`; returns its
    /// status, at the last frame.
    pub fn announce(&mut self, state: State, reason: impl Into<String>) -> Status {
        self.state = state;
        self.status(Some(reason.into()))
    }

    /// The status of the current state at the last frame.
    fn status(&self, reason: Option<String>) -> Status {
        Status {
            state: self.state,
            seq: self.last.map(|(seq, _)| seq),
            t: self.last.map(|(_, t)| t),
            reason,
            snapshot: None,
        }
    }

    /// Tracks `frame`; returns what it makes (nothing while paused or closed: the frame is
    /// discarded).
    pub fn on_frame(&mut self, frame: &Frame) -> Result<Option<FrameOutput>, TrackerError> {
        if self.holding() {
            return Ok(None);
        }
        // A sequence that goes backwards (a file started over, a camera back) starts a new
        // track.
        let back = self.state == State::SourceLost;
        if back || self.last.is_some_and(|(s, _)| frame.seq <= s) {
            self.new_track(back.then_some("the camera is back"));
        }
        let (seq, t) = (frame.seq, frame.timestamp.as_secs_f64());
        self.last = Some((seq, t));
        let estimate = self.tracker.process(frame)?;
        Ok(Some(self.output(&estimate, seq, t)))
    }

    /// After a frame's messages are sent: the tracker's work for the next frame that the
    /// motion did not wait for (features selected anew; see [`Tracker::prepare_next`]).
    pub fn prepare_next(&mut self) -> Result<(), TrackerError> {
        self.tracker.prepare_next()
    }

    /// The messages of frame `seq` at `t`, whose motion is `e`.
    fn output(&mut self, e: &Estimate, seq: u64, t: f64) -> FrameOutput {
        let measured = match e.verdict {
            Verdict::First => State::Starting,
            Verdict::Tracking => State::Tracking,
            Verdict::Lost(_) => State::Lost,
        };
        // The auto-pause watches measured frames only; while it holds, nothing scrolls.
        let change = if e.measured() {
            self.auto_pause.update(e.reliable(), t)
        } else {
            None
        };
        let held = self.auto_pause.state() == AutoPauseState::Held;
        let state = if held { State::AutoPaused } else { measured };
        let restart = self.restart_reason.take();
        let status = if state != self.state || (state == State::Starting && restart.is_some()) {
            self.state = state;
            Some(self.status(self.reason(change, e.lost_reason(), restart)))
        } else {
            None
        };
        let (vx, vy) = if held { (0.0, 0.0) } else { (e.vx, e.vy) };
        let (rotation, zoom) = if held {
            (0.0, 0.0)
        } else {
            (e.rotation, e.zoom)
        };
        let tracking_now = e.reliable() && !held && !e.glitch;
        // A frame set aside before this one and found real: its motion is reported here too,
        // so that the motion lines add up to the device's path.
        let (rx, ry) = if held || !e.reliable() {
            (0.0, 0.0)
        } else {
            e.released
        };
        let motion = Motion {
            seq,
            t,
            vx: vx + rx,
            vy: vy + ry,
            rotation,
            zoom,
            tracked: e.tracked as u32,
            quality: if held { 0.0 } else { e.quality() },
            spread: e.spread,
            se: (tracking_now && e.se.is_finite()).then_some(e.se),
            state,
        };
        let tracking = e.reliable() && !held;
        let (zoom, rotate) = self.zoom_and_roll(&motion, tracking);
        // While zooming, the translation the zoom makes does not scroll.
        let v = if zoom.is_some() { (0.0, 0.0) } else { (vx, vy) };
        let scroll = self.gesture_step(e, v, tracking, t).map(|d| Scroll {
            seq,
            t,
            dx: d.x,
            dy: d.y,
            first_seq: None,
            merged: None,
        });
        FrameOutput {
            status,
            motion,
            scroll,
            zoom,
            rotate,
            lost: measured == State::Lost,
            readout: self.readout(),
        }
    }

    /// The rolling readout the tracker corrects for (`status` reports it).
    pub fn readout(&self) -> ReadoutInfo {
        let r = self.tracker.readout();
        ReadoutInfo {
            mode: if r.auto() {
                ReadoutMode::Auto
            } else {
                ReadoutMode::Set
            },
            fraction: r.rho(),
            ms: r.millis(),
            events: r.evidence().1 as u32,
            in_use: r.in_use(),
        }
    }

    /// The zoom gesture's step and the roll of a frame whose motion is `m`.
    fn zoom_and_roll(&mut self, m: &Motion, tracking: bool) -> (Option<Zoom>, Option<Rotate>) {
        let (seq, t) = (m.seq, m.t);
        let zoom = self
            .zoom
            .push(m.zoom, m.spread, tracking, t)
            .map(|factor| Zoom { seq, t, factor });
        let rolled = tracking && m.state == State::Tracking && m.rotation != 0.0;
        let rotate = rolled.then_some(Rotate {
            seq,
            t,
            rotation: m.rotation,
        });
        (zoom, rotate)
    }

    /// The gesture pipeline's delta for this frame's motion `v`. A frame the tracker set aside
    /// does not step it; if the next frame finds it real, its motion steps it first, one frame
    /// late, at its own time, and the two deltas are summed.
    fn gesture_step(
        &mut self,
        e: &Estimate,
        v: (f64, f64),
        tracking: bool,
        t: f64,
    ) -> Option<Vec2> {
        if e.glitch && tracking {
            self.set_aside = Some(t);
            return None;
        }
        let late = match self.set_aside.take() {
            Some(at) if tracking && e.released != (0.0, 0.0) => {
                let (rx, ry) = e.released;
                self.gesture.step(Vec2::new(rx, ry), true, at)
            }
            _ => None,
        };
        let now = self.gesture.step(Vec2::new(v.0, v.1), tracking, t);
        match (late, now) {
            (Some(a), Some(b)) => Some(Vec2::new(a.x + b.x, a.y + b.y)),
            (a, b) => a.or(b),
        }
    }

    /// Why the state changed to the current one: the auto-pause's `change`, the tracker's
    /// reason for `lost`, or the new track's `restart` reason.
    fn reason(
        &self,
        change: Option<AutoPauseState>,
        lost: Option<LostReason>,
        restart: Option<&str>,
    ) -> Option<String> {
        let ap = self.auto_pause.params();
        match (change, lost) {
            (Some(AutoPauseState::Held), _) => Some(format!(
                "lost for {} s (lens covered, blank or dark): scrolling is held until tracking is stable for {} s",
                ap.after, ap.resume_after
            )),
            (Some(AutoPauseState::Engaged), _) => Some(format!(
                "tracking stable for {} s: scrolling again",
                ap.resume_after
            )),
            (None, Some(r)) => Some(r.describe().to_string()),
            (None, None) if self.state == State::Starting => {
                Some(restart.unwrap_or("first frame of a new track").into())
            }
            (None, None) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::y4m::Y4mSource;
    use crate::source::{Fetched, FrameSource};
    use std::path::Path;
    use std::time::Duration;

    /// Every frame of a bundled clip.
    fn clip(name: &str) -> Vec<Frame> {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("fixtures")
            .join(name);
        let mut source = Y4mSource::open(&path).unwrap();
        let mut frames = Vec::new();
        loop {
            let mut f = Frame::default();
            match source.read_frame(&mut f).unwrap() {
                Fetched::Frame => frames.push(f),
                Fetched::End => return frames,
                Fetched::Idle => unreachable!("a file is never idle"),
            }
        }
    }

    fn worker() -> FlowWorker {
        FlowWorker::new(
            &TrackerParams::default(),
            &ScrollParams::default(),
            &ZoomParams::default(),
        )
        .unwrap()
    }

    fn feed(w: &mut FlowWorker, frames: &[Frame]) -> Vec<FrameOutput> {
        frames
            .iter()
            .map(|f| w.on_frame(f).unwrap().expect("not paused"))
            .collect()
    }

    /// `frame` as frame `seq` at `t` seconds.
    fn at(frame: &Frame, seq: u64, t: f64) -> Frame {
        Frame {
            seq,
            timestamp: Duration::from_secs_f64(t),
            ..frame.clone()
        }
    }

    fn status(state: State, seq: u64, t: f64, reason: Option<&str>) -> Option<Status> {
        Some(Status {
            state,
            seq: Some(seq),
            t: Some(t),
            reason: reason.map(Into::into),
            snapshot: None,
        })
    }

    /// The first frame of a new track: `starting` with no motion and no scroll.
    fn assert_starts(out: &FrameOutput, reason: &str) {
        let (seq, t) = (out.motion.seq, out.motion.t);
        assert_eq!(out.status, status(State::Starting, seq, t, Some(reason)));
        assert_eq!(out.motion.state, State::Starting);
        assert_eq!(
            (out.motion.vx, out.motion.vy, out.motion.tracked),
            (0.0, 0.0, 0)
        );
        assert!(out.scroll.is_none() && !out.lost);
    }

    #[test]
    fn a_clip_starts_then_tracks_with_the_trackers_motion_and_scrolls() {
        let frames = clip("rectangle.y4m");
        let out = feed(&mut worker(), &frames);
        // The first frame is `starting`, the state it already is: no status.
        assert_eq!(out[0].status, None);
        assert_eq!(out[0].motion.state, State::Starting);
        let t1 = frames[1].timestamp.as_secs_f64();
        assert_eq!(out[1].status, status(State::Tracking, 1, t1, None));
        assert!(out[2..].iter().all(|o| o.status.is_none()));
        assert!(
            out[1..]
                .iter()
                .all(|o| o.motion.state == State::Tracking && !o.lost)
        );
        // The motion is the tracker's, frame for frame.
        let mut tracker = Tracker::new(TrackerParams::default()).unwrap();
        for (f, o) in frames.iter().zip(&out) {
            let e = tracker.process(f).unwrap();
            assert_eq!((o.motion.vx, o.motion.vy), (e.vx, e.vy));
            assert_eq!(o.motion.tracked, e.tracked as u32);
        }
        // At rest (5 frames) nothing scrolls; the first leg goes right, and so does the page.
        assert!(out[..5].iter().all(|o| o.scroll.is_none()));
        let first = out.iter().find_map(|o| o.scroll.as_ref()).unwrap();
        assert!(first.dx > 0.0 && first.dy == 0.0, "{first:?}");
        assert!(out.iter().filter(|o| o.scroll.is_some()).count() > 30);
    }

    #[test]
    fn pause_discards_frames_and_resume_starts_then_tracks() {
        let frames = clip("rectangle.y4m");
        let mut w = worker();
        feed(&mut w, &frames[..8]);
        let t7 = frames[7].timestamp.as_secs_f64();
        let paused = w.apply(Control::Pause).unwrap();
        assert_eq!(
            paused,
            status(State::Paused, 7, t7, Some("paused by a client"))
        );
        assert!(w.holding());
        assert_eq!(w.state(), State::Paused);
        assert_eq!(w.apply(Control::Pause).unwrap(), None, "already paused");
        // The camera moves while paused: nothing is tracked, nothing scrolls.
        for f in &frames[8..20] {
            assert_eq!(w.on_frame(f).unwrap(), None);
        }
        assert_eq!(w.state(), State::Paused);
        assert_eq!(w.apply(Control::Resume).unwrap(), None);
        assert!(!w.holding());
        assert_eq!(w.apply(Control::Resume).unwrap(), None, "already running");
        let out = feed(&mut w, &frames[20..23]);
        assert_starts(&out[0], "resumed: motion is measured from here");
        let t21 = frames[21].timestamp.as_secs_f64();
        assert_eq!(out[1].status, status(State::Tracking, 21, t21, None));
        assert_eq!(out[2].motion.state, State::Tracking);
    }

    #[test]
    fn idle_discards_frames_and_wake_starts_a_new_track() {
        let frames = clip("rectangle.y4m");
        let mut w = worker();
        feed(&mut w, &frames[..8]);
        let t7 = frames[7].timestamp.as_secs_f64();
        let idle = w.apply(Control::Idle).unwrap();
        assert_eq!(idle, status(State::Idle, 7, t7, Some(IDLE_REASON)));
        assert_eq!(w.apply(Control::Idle).unwrap(), None, "already idle");
        assert!(w.holding());
        // A frame still in flight is discarded.
        assert_eq!(w.on_frame(&frames[8]).unwrap(), None);
        // Paused and resumed while closed: still idle.
        assert_eq!(
            w.apply(Control::Pause).unwrap().unwrap().state,
            State::Paused
        );
        assert_eq!(
            w.apply(Control::Resume).unwrap().unwrap().state,
            State::Idle
        );
        assert_eq!(w.apply(Control::Wake).unwrap(), None);
        assert!(!w.holding());
        let out = feed(&mut w, &frames[20..22]);
        assert_starts(&out[0], "a consumer came: the source is open again");
        assert_eq!(out[1].motion.state, State::Tracking);
    }

    #[test]
    fn recenter_starts_a_new_track() {
        let frames = clip("rectangle.y4m");
        let mut w = worker();
        feed(&mut w, &frames[..10]);
        assert_eq!(w.apply(Control::Recenter).unwrap(), None);
        let out = feed(&mut w, &frames[10..12]);
        assert_starts(&out[0], "recentered: a new reference");
        assert_eq!(out[1].motion.state, State::Tracking);
        assert!(out[1].status.is_some());
    }

    #[test]
    fn a_blank_wall_is_lost_with_zero_motion() {
        let frames = clip("uniform.y4m");
        let out = feed(&mut worker(), &frames);
        assert_eq!(out[0].status, None);
        let t1 = frames[1].timestamp.as_secs_f64();
        let why = Some("too few trackable features");
        assert_eq!(out[1].status, status(State::Lost, 1, t1, why));
        for o in &out[1..] {
            assert_eq!(o.motion.state, State::Lost);
            assert_eq!((o.motion.vx, o.motion.vy), (0.0, 0.0));
            assert!(o.lost && o.scroll.is_none());
        }
        assert!(out[2..].iter().all(|o| o.status.is_none()));
    }

    #[test]
    fn a_long_loss_holds_scrolling_until_tracking_is_stable() {
        let (blank, moving) = (clip("uniform.y4m"), clip("rectangle.y4m"));
        let mut w = worker();
        // 1.4 s of blank wall, then the rectangle clip, all 0.1 s apart.
        let frames: Vec<Frame> = (0..15)
            .map(|k| &blank[k])
            .chain(&moving[5..])
            .enumerate()
            .map(|(k, f)| at(f, k as u64, k as f64 * 0.1))
            .collect();
        let out = feed(&mut w, &frames);
        let held: Vec<usize> = (0..out.len())
            .filter(|&k| out[k].motion.state == State::AutoPaused)
            .collect();
        // Lost from 0.1 s: held at 1.1 s, after `after_s` = 1 s.
        assert_eq!(held[0], 11);
        let reason = out[11].status.as_ref().unwrap().reason.as_deref().unwrap();
        assert!(reason.starts_with("lost for 1 s"), "{reason}");
        assert!(out[11].lost);
        // Held through the first tracked frames, released after `resume_after_s` = 0.5 s.
        let released = *held.last().unwrap() + 1;
        assert!(released > 16, "{released}");
        for o in &out[11..released] {
            assert_eq!((o.motion.vx, o.motion.vy), (0.0, 0.0));
            assert!(o.scroll.is_none());
        }
        let back = out[released].status.as_ref().unwrap();
        assert_eq!(back.state, State::Tracking);
        let why = "tracking stable for 0.5 s: scrolling again";
        assert_eq!(back.reason.as_deref(), Some(why));
        assert!(
            out[released..]
                .iter()
                .all(|o| o.motion.state == State::Tracking)
        );
        assert!(out[released..].iter().any(|o| o.scroll.is_some()));
    }

    #[test]
    fn a_camera_back_or_a_file_started_over_starts_a_new_track() {
        let frames = clip("rectangle.y4m");
        let mut w = worker();
        feed(&mut w, &frames[..5]);
        let t4 = frames[4].timestamp.as_secs_f64();
        let lost = w.announce(State::SourceLost, "unplugged");
        assert_eq!(
            Some(lost),
            status(State::SourceLost, 4, t4, Some("unplugged"))
        );
        assert_eq!(w.state(), State::SourceLost);
        let out = feed(&mut w, &[at(&frames[5], 100, 10.0)]);
        assert_starts(&out[0], "the camera is back");
        feed(&mut w, &[at(&frames[6], 101, 10.1)]);
        // A sequence that goes backwards: the file started over.
        let out = feed(&mut w, &frames[..2]);
        assert_starts(&out[0], "first frame of a new track");
        assert_eq!(out[1].motion.state, State::Tracking);
        let ended = w.announce(State::Ended, "end of file");
        let t1 = frames[1].timestamp.as_secs_f64();
        assert_eq!(
            Some(ended),
            status(State::Ended, 1, t1, Some("end of file"))
        );
    }

    /// A gravel photo seen from `views` (centre, scale: see `synth::render_scaled`), 320 x 240
    /// frames 1/30 s apart.
    fn scaled_frames(views: &[((f64, f64), f64)]) -> Vec<Frame> {
        use crate::synth::{GrayImage, render_scaled};
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/photos/gravel.pgm");
        let photo = GrayImage::load_pgm(&path).unwrap().mirror_tiled(900, 700);
        let (w, h) = (320, 240);
        (0..)
            .zip(views)
            .map(|(k, &(centre, scale))| {
                let mut luma = vec![0; (w * h) as usize];
                render_scaled(&photo, (w, h), centre, scale, &mut luma);
                Frame {
                    seq: k,
                    timestamp: Duration::from_secs_f64(k as f64 / 30.0),
                    width: w,
                    height: h,
                    luma,
                }
            })
            .collect()
    }

    fn zooming_worker(enabled: bool) -> FlowWorker {
        let zoom = ZoomParams {
            enabled,
            ..ZoomParams::default()
        };
        FlowWorker::new(&TrackerParams::default(), &ScrollParams::default(), &zoom).unwrap()
    }

    /// The product of the zoom steps, their number, and the scroll's summed |dx| + |dy|.
    fn zoomed(out: &[FrameOutput]) -> (f64, usize, f64) {
        let steps: Vec<f64> = out
            .iter()
            .filter_map(|o| o.zoom.as_ref())
            .map(|z| z.factor)
            .collect();
        let scrolled = out.iter().filter_map(|o| o.scroll.as_ref());
        let px = scrolled.map(|s| s.dx.abs() + s.dy.abs()).sum();
        (steps.iter().product(), steps.len(), px)
    }

    #[test]
    fn an_approach_zooms_by_the_truth_and_does_not_scroll() {
        // Rest 10 frames, the content grows 25 % over 30 frames, rest 20.
        let grow = 1.25f64.powf(1.0 / 30.0);
        let views: Vec<_> = (0..60)
            .map(|k: i32| ((450.0, 350.0), grow.powi((k - 10).clamp(0, 30))))
            .collect();
        let frames = scaled_frames(&views);
        let out = feed(&mut zooming_worker(true), &frames);
        let (product, steps, px) = zoomed(&out);
        eprintln!("approach x1.25: product {product:.4} in {steps} steps, {px:.2} px scrolled");
        assert!((product / 1.25 - 1.0).abs() < 0.02, "{product}");
        assert!(steps >= 20, "{steps}");
        assert!(px < 3.0, "scrolled {px} px while zooming");
        assert!(out[..11].iter().all(|o| o.zoom.is_none()), "at rest");
        // The zoom steps are the frames' own, and carry them.
        let z = out.iter().find_map(|o| o.zoom.as_ref()).unwrap();
        assert!(z.factor > 1.0 && z.t == z.seq as f64 / 30.0, "{z:?}");
        // Off (the default): the same clip makes no zoom step.
        let (_, steps, _) = zoomed(&feed(&mut zooming_worker(false), &frames));
        assert_eq!(steps, 0);
    }

    #[test]
    fn translating_or_resting_never_zooms() {
        // Rest 10 frames, 2 px a frame right for 40, rest 10.
        let views: Vec<_> = (0..60)
            .map(|k: i32| ((450.0 + 2.0 * f64::from((k - 10).clamp(0, 40)), 350.0), 1.0))
            .collect();
        let out = feed(&mut zooming_worker(true), &scaled_frames(&views));
        let (_, steps, px) = zoomed(&out);
        eprintln!("translating 80 px: {steps} zoom steps, {px:.2} px scrolled");
        assert_eq!(steps, 0);
        assert!(px > 40.0, "the translation scrolls: {px} px");
    }

    #[test]
    fn only_new_tracker_settings_start_a_new_track() {
        let frames = clip("rectangle.y4m");
        let mut w = worker();
        feed(&mut w, &frames[..3]);
        let settings = |tracker: TrackerParams| Control::Settings {
            tracker: Box::new(tracker),
            scroll: Box::new(ScrollParams::default()),
            zoom: Box::new(ZoomParams::default()),
        };
        assert_eq!(w.apply(settings(TrackerParams::default())).unwrap(), None);
        let out = feed(&mut w, &frames[3..4]);
        assert_eq!(out[0].status, None);
        assert_eq!(out[0].motion.state, State::Tracking);
        let fewer = TrackerParams {
            features: 20,
            ..TrackerParams::default()
        };
        assert_eq!(w.apply(settings(fewer)).unwrap(), None);
        let out = feed(&mut w, &frames[4..6]);
        assert_starts(&out[0], "new tracker settings");
        assert_eq!(out[1].motion.state, State::Tracking);
        assert!(out[1].motion.tracked <= 20);
    }
}
