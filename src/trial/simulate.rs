//! The simulated session: the hand ([`super::hand`]) moves a virtual camera over a
//! photograph; each frame is rendered from the camera's position ([`crate::synth`]) and fed
//! to the flow worker exactly as the daemon runs it (tracker, gesture stages, scroll); the
//! window moves by the scroll it emits, and the scorer watches the window's centre.

use super::hand::{Hand, HandParams, View};
use super::report::SessionResult;
use super::score::{Event, Scorer, Summary};
use super::sessions::{SessionSpec, recorded};
use super::task::{Geometry, Point};
use super::TrialError;
use crate::frame::Frame;
use crate::pipeline::FlowWorker;
use crate::synth::{ClipSpec, GrayImage, Rng, render_frame};
use std::time::Duration;

/// How a simulated session runs.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    pub seed: u64,
    pub targets: Vec<Point>,
    pub geometry: Geometry,
    pub hand: HandParams,
    /// The virtual camera: frame size and rate (simulated time).
    pub width: u32,
    pub height: u32,
    pub fps: f64,
    /// A target not hit within this many seconds is a miss.
    pub time_limit: f64,
    /// Keep the cursor path (for plots).
    pub keep_path: bool,
}

impl SimOptions {
    /// 320x240 at 30 fps, the default hand.
    pub fn new(seed: u64, targets: Vec<Point>, geometry: Geometry) -> SimOptions {
        SimOptions {
            seed,
            targets,
            geometry,
            hand: HandParams::default(),
            width: 320,
            height: 240,
            fps: 30.0,
            time_limit: 30.0,
            keep_path: false,
        }
    }
}

/// The largest photograph side a session tiles (memory: its square, in bytes).
const MAX_TILE: f64 = 6144.0;

/// The virtual camera over the photograph, mirror-tiled large enough for the session's
/// travel: its top-left corner in photo pixels (one photo pixel per camera pixel).
struct Camera {
    photo: GrayImage,
    origin: Point,
    spec: ClipSpec,
    rng: Rng,
    frame: Frame,
}

impl Camera {
    fn new(photo: &GrayImage, opts: &SimOptions, gain: Point) -> Camera {
        let g = &opts.geometry;
        let side = |page: f64, gain: f64, frame: u32| {
            (page / gain.abs().max(0.05) * 1.5 + 2.0 * f64::from(frame) + 256.0).min(MAX_TILE)
        };
        let (w, h) = (
            side(g.page_width, gain.x, opts.width),
            side(g.page_height, gain.y, opts.height),
        );
        let photo = photo.mirror_tiled(w as u32, h as u32);
        let origin = Point::new(
            (w - f64::from(opts.width)) / 2.0,
            (h - f64::from(opts.height)) / 2.0,
        );
        let spec = ClipSpec {
            width: opts.width,
            height: opts.height,
            zoom: 1.0,
            path: vec![(origin.x, origin.y); 2],
            blur_samples: 2,
            exposure: 0.5,
            noise_sigma: 2.0,
            seed: opts.seed,
            fps: opts.fps,
        };
        let mut frame = Frame::default();
        frame.reshape(opts.width, opts.height);
        Camera {
            photo,
            origin,
            spec,
            rng: Rng::new(opts.seed ^ 0x63_616d_6572_61),
            frame,
        }
    }

    /// The frame `seq` at `t` with the camera at `at` (camera pixels from the start).
    fn shoot(&mut self, seq: u64, t: f64, at: Point) -> &Frame {
        let max_x = f64::from(self.photo.width - self.spec.width - 1);
        let max_y = f64::from(self.photo.height - self.spec.height - 1);
        let pos = (
            (self.origin.x + at.x).clamp(0.0, max_x),
            (self.origin.y + at.y).clamp(0.0, max_y),
        );
        self.spec.path[0] = self.spec.path[1];
        self.spec.path[1] = pos;
        render_frame(
            &self.photo,
            &self.spec,
            1,
            &mut self.rng,
            &mut self.frame.luma,
        );
        self.frame.seq = seq;
        self.frame.timestamp = Duration::from_secs_f64(t);
        &self.frame
    }
}

/// Runs one simulated session of `session`'s settings over `photo`.
pub fn simulate(
    session: &SessionSpec,
    photo: &GrayImage,
    opts: &SimOptions,
) -> Result<SessionResult, TrialError> {
    let s = &session.settings;
    let mut worker = FlowWorker::new(&s.tracker, &s.scroll)?;
    let sign = |invert: bool| if invert { -1.0 } else { 1.0 };
    let gain = Point::new(
        s.scroll.scale_x * sign(s.scroll.invert_x),
        s.scroll.scale_y * sign(s.scroll.invert_y),
    );
    let mut camera = Camera::new(photo, opts, gain);
    let g = opts.geometry;
    let mut hand = Hand::new(opts.hand, opts.seed, Point::new(0.0, 0.0), gain, g.width());
    let mut scorer = Scorer::new(g, opts.targets.clone(), opts.time_limit);
    let mut cursor = g.start();
    let mut speed = 0.0;
    let mut path = Vec::new();
    scorer.begin(0.0, cursor);
    hand.target_appeared(0.0);
    let frames = (opts.targets.len() as f64 * opts.time_limit * opts.fps).ceil() as u64 + 1;
    for seq in 0..frames {
        let Some(target) = scorer.current() else {
            break;
        };
        let t = seq as f64 / opts.fps;
        let at = hand.step(
            t,
            View {
                cursor,
                target,
                speed,
            },
        );
        let before = cursor;
        let out = worker.on_frame(camera.shoot(seq, t, at))?;
        if let Some(d) = out.and_then(|o| o.scroll) {
            cursor = g.clamp(Point::new(cursor.x + d.dx, cursor.y + d.dy));
        }
        speed = cursor.distance(before) * opts.fps;
        if opts.keep_path {
            path.push((t, cursor));
        }
        if matches!(scorer.sample(t, cursor), Event::Hit(_) | Event::Missed(_)) {
            hand.target_appeared(t);
        }
    }
    Ok(SessionResult {
        settings: session.name.clone(),
        input: "simulated".into(),
        summary: Summary::of(scorer.records(), &g),
        variation: None,
        set: session.set.clone(),
        config: recorded(s),
        per_target: scorer.records().to_vec(),
        path,
    })
}
