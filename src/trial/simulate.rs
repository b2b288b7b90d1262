//! The simulated session: the hand ([`super::hand`]) moves a virtual camera over a
//! photograph; each frame is rendered from the camera's position ([`crate::synth`]) and fed
//! to the flow worker exactly as the daemon runs it (tracker, gesture stages, scroll); the
//! window moves by the scroll it emits, and the scorer watches the window's centre. The
//! hand's clutch is the daemon's pause and resume (frames with the clutch out are not
//! tracked, so they are not rendered); between targets it rests, and what scrolls then is
//! counted.

use super::TrialError;
use super::hand::{Hand, HandParams, View};
use super::report::SessionResult;
use super::score::{Event, Scorer, Summary};
use super::sessions::{SessionSpec, recorded};
use super::task::{Geometry, Point};
use crate::frame::Frame;
use crate::pipeline::{Control, FlowWorker};
use crate::synth::{GrayImage, Rng};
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
    /// The rest before each target, seconds: the hand holds still, and what scrolls is
    /// counted.
    pub rest_s: f64,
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
            rest_s: REST_S,
            keep_path: false,
        }
    }
}

/// The rest before each target, seconds.
pub const REST_S: f64 = 2.0;
/// The rest is scored from this long after the hand came to rest (the window may still be
/// rendering the end of the last movement: smoothing, a fling).
pub const REST_SETTLE_S: f64 = 0.5;
/// Room around the hand's reach in the tiled photograph (tremor, drift, blur), camera px.
const ROOM: f64 = 24.0;
/// Sensor noise, grey levels (as the bundled fixtures).
const NOISE_SIGMA: f64 = 2.0;
/// The shutter is open over the last half of the frame interval (motion blur).
const EXPOSURE: f64 = 0.5;
const NOISE_TABLE: usize = 1 << 16;

/// The virtual camera over the photograph, mirror-tiled large enough for the session's
/// travel: one photo pixel per camera pixel. A frame is the window at the camera's position
/// (bilinear, as [`GrayImage::sample`]), averaged with the window halfway back along the last
/// frame's motion (motion blur over the exposure), plus Gaussian sensor noise. This is the
/// case of [`crate::synth::render_frame`] at zoom 1 with two blur samples, specialised to a
/// translation (one set of bilinear weights per frame) and with the noise drawn from a table,
/// so that rendering costs a fraction of tracking.
struct Camera {
    photo: GrayImage,
    origin: Point,
    size: (usize, usize),
    last: Point,
    noise: Vec<f32>,
    rng: Rng,
    acc: Vec<f32>,
    frame: Frame,
}

impl Camera {
    fn new(photo: &GrayImage, opts: &SimOptions) -> Camera {
        let side = |reach: f64, frame: u32| (2.0 * (reach + ROOM) + f64::from(frame)).ceil();
        let (w, h) = (
            side(opts.hand.reach_x_px, opts.width),
            side(opts.hand.reach_y_px, opts.height),
        );
        let photo = photo.mirror_tiled(w as u32, h as u32);
        let origin = Point::new(
            (w - f64::from(opts.width)) / 2.0,
            (h - f64::from(opts.height)) / 2.0,
        );
        let mut rng = Rng::new(opts.seed ^ 0x6361_6d65_7261);
        let noise = (0..NOISE_TABLE)
            .map(|_| (NOISE_SIGMA * rng.normal()) as f32)
            .collect();
        let mut frame = Frame::default();
        frame.reshape(opts.width, opts.height);
        let size = (opts.width as usize, opts.height as usize);
        Camera {
            photo,
            origin,
            size,
            last: origin,
            noise,
            rng,
            acc: vec![0.0; size.0 * size.1],
            frame,
        }
    }

    /// Adds `weight` times the window whose top-left corner is at `at` (photo pixels, inside
    /// the photograph) into `acc`.
    fn add_window(&mut self, at: Point, weight: f32) {
        let (x0, y0) = (at.x.floor(), at.y.floor());
        let (fx, fy) = ((at.x - x0) as f32, (at.y - y0) as f32);
        let w = [
            (1.0 - fx) * (1.0 - fy) * weight,
            fx * (1.0 - fy) * weight,
            (1.0 - fx) * fy * weight,
            fx * fy * weight,
        ];
        let (x0, y0, pw) = (x0 as usize, y0 as usize, self.photo.width as usize);
        let (width, height) = self.size;
        for y in 0..height {
            let top = &self.photo.data[(y0 + y) * pw + x0..][..width + 1];
            let bottom = &self.photo.data[(y0 + y + 1) * pw + x0..][..width + 1];
            let row = &mut self.acc[y * width..][..width];
            for (x, out) in row.iter_mut().enumerate() {
                *out += w[0] * f32::from(top[x])
                    + w[1] * f32::from(top[x + 1])
                    + w[2] * f32::from(bottom[x])
                    + w[3] * f32::from(bottom[x + 1]);
            }
        }
    }

    /// The camera at `at` (camera pixels from the start), inside the photograph.
    fn place(&self, at: Point) -> Point {
        let max_x = f64::from(self.photo.width) - self.size.0 as f64 - 1.0;
        let max_y = f64::from(self.photo.height) - self.size.1 as f64 - 1.0;
        Point::new(
            (self.origin.x + at.x).clamp(0.0, max_x),
            (self.origin.y + at.y).clamp(0.0, max_y),
        )
    }

    /// No frame is taken (the clutch is out): the camera is at `at` all the same.
    fn skip(&mut self, at: Point) {
        self.last = self.place(at);
    }

    /// The frame `seq` at `t` with the camera at `at` (camera pixels from the start).
    fn shoot(&mut self, seq: u64, t: f64, at: Point) -> &Frame {
        let pos = self.place(at);
        let mid = Point::new(
            pos.x - (pos.x - self.last.x) * EXPOSURE,
            pos.y - (pos.y - self.last.y) * EXPOSURE,
        );
        self.acc.fill(0.0);
        self.add_window(mid, 0.5);
        self.add_window(pos, 0.5);
        self.last = pos;
        // The noise: the table read from a random place with a random odd stride.
        let r = self.rng.next_u64();
        let (start, stride) = ((r & 0xffff) as usize, ((r >> 16) as usize & 0xfff) | 1);
        let mask = NOISE_TABLE - 1;
        for (i, (o, a)) in self.frame.luma.iter_mut().zip(&self.acc).enumerate() {
            let n = self.noise[(start + i * stride) & mask];
            *o = (a + n).round().clamp(0.0, 255.0) as u8;
        }
        self.frame.seq = seq;
        self.frame.timestamp = Duration::from_secs_f64(t);
        &self.frame
    }
}

/// One simulated session's results: the scored task, and what the scoring of targets does
/// not see.
#[derive(Debug, Clone)]
pub struct SimResult {
    pub session: SessionResult,
    /// Seconds of rest scored (between targets and before the first, from
    /// [`REST_SETTLE_S`] after the hand came to rest) and the page pixels the window moved
    /// meanwhile (the length of its path).
    pub rest_s: f64,
    pub rest_px: f64,
    /// The page pixels the window moved while the hand meant it to stay (resting, or seeing
    /// a new target before moving).
    pub unintended_px: f64,
    /// Clutches (pause, reposition, resume) and submovements the hand made.
    pub clutches: u32,
    pub submovements: u32,
}

/// Runs one simulated session of `session`'s settings over `photo`.
pub fn simulate(
    session: &SessionSpec,
    photo: &GrayImage,
    opts: &SimOptions,
) -> Result<SimResult, TrialError> {
    let s = &session.settings;
    let mut worker = FlowWorker::new(&s.tracker, &s.scroll, &s.zoom)?;
    let sign = |invert: bool| if invert { -1.0 } else { 1.0 };
    let gain = Point::new(
        s.scroll.scale_x * sign(s.scroll.invert_x),
        s.scroll.scale_y * sign(s.scroll.invert_y),
    );
    let mut camera = Camera::new(photo, opts);
    let g = opts.geometry;
    let mut hand = Hand::new(opts.hand, opts.seed, gain, g.width());
    let mut scorer = Scorer::new(g, opts.targets.clone(), opts.time_limit).with_rest(opts.rest_s);
    let mut cursor = g.start();
    let mut speed = 0.0;
    let mut path = Vec::new();
    let (mut rest_s, mut rest_px, mut unintended_px) = (0.0, 0.0, 0.0);
    let mut out_ = false;
    scorer.begin(0.0, cursor);
    if !scorer.resting() {
        hand.target_appeared(0.0);
    }
    let per_target = opts.time_limit + opts.rest_s;
    let frames = (opts.targets.len() as f64 * per_target * opts.fps).ceil() as u64 + 1;
    for seq in 0..frames {
        if scorer.finished() {
            break;
        }
        let t = seq as f64 / opts.fps;
        let target = scorer.current();
        let at = hand.step(
            t,
            View {
                cursor,
                target,
                speed,
            },
        );
        if hand.clutch_out() != out_ {
            out_ = hand.clutch_out();
            worker.apply(if out_ {
                Control::Pause
            } else {
                Control::Resume
            })?;
        }
        let before = cursor;
        if worker.holding() {
            camera.skip(at);
        } else if let Some(d) = worker
            .on_frame(camera.shoot(seq, t, at))?
            .and_then(|o| o.scroll)
        {
            cursor = g.clamp(Point::new(cursor.x + d.dx, cursor.y + d.dy));
        }
        let moved = cursor.distance(before);
        speed = moved * opts.fps;
        if scorer.resting() && hand.rested_for(t) >= REST_SETTLE_S {
            rest_s += 1.0 / opts.fps;
            rest_px += moved;
        }
        if hand.still() && (hand.rested_for(t) >= REST_SETTLE_S || !scorer.resting()) {
            unintended_px += moved;
        }
        if opts.keep_path {
            path.push((t, cursor));
        }
        match scorer.sample(t, cursor) {
            Event::None => {}
            Event::Appeared(_) => hand.target_appeared(t),
            Event::Hit(_) | Event::Missed(_) if opts.rest_s > 0.0 => hand.rest(t),
            event => {
                tracing::debug!(session = %session.name, t, ?event, "simulated target");
                hand.target_appeared(t);
            }
        }
    }
    let session = SessionResult {
        settings: session.name.clone(),
        input: "simulated".into(),
        summary: Summary::of(scorer.records(), &g),
        variation: None,
        set: session.set.clone(),
        config: recorded(s),
        per_target: scorer.records().to_vec(),
        path,
    };
    Ok(SimResult {
        session,
        rest_s,
        rest_px,
        unintended_px,
        clutches: hand.clutches(),
        submovements: hand.submovements(),
    })
}
