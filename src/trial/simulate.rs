//! The simulated session: the hand ([`super::hand`]) moves a virtual camera over a
//! photograph; each frame is rendered from the camera's position ([`crate::synth`]) and fed
//! to the flow worker exactly as the daemon runs it (tracker, gesture stages, scroll); the
//! window moves by the scroll it emits, and the scorer watches the window's centre.

use super::TrialError;
use super::hand::{Hand, HandParams, View};
use super::report::SessionResult;
use super::score::{Event, Scorer, Summary};
use super::sessions::{SessionSpec, recorded};
use super::task::{Geometry, Point};
use crate::frame::Frame;
use crate::pipeline::FlowWorker;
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

    /// How far the camera can move from its start (camera pixels), a frame's tremor inside
    /// the photograph's edges.
    fn reach(&self) -> (Point, Point) {
        let max_x = f64::from(self.photo.width) - self.size.0 as f64 - 1.0;
        let max_y = f64::from(self.photo.height) - self.size.1 as f64 - 1.0;
        (
            Point::new(4.0 - self.origin.x, 4.0 - self.origin.y),
            Point::new(max_x - self.origin.x - 4.0, max_y - self.origin.y - 4.0),
        )
    }

    /// The frame `seq` at `t` with the camera at `at` (camera pixels from the start).
    fn shoot(&mut self, seq: u64, t: f64, at: Point) -> &Frame {
        let max_x = f64::from(self.photo.width) - self.size.0 as f64 - 1.0;
        let max_y = f64::from(self.photo.height) - self.size.1 as f64 - 1.0;
        let pos = Point::new(
            (self.origin.x + at.x).clamp(0.0, max_x),
            (self.origin.y + at.y).clamp(0.0, max_y),
        );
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

/// Runs one simulated session of `session`'s settings over `photo`.
pub fn simulate(
    session: &SessionSpec,
    photo: &GrayImage,
    opts: &SimOptions,
) -> Result<SessionResult, TrialError> {
    let s = &session.settings;
    let mut worker = FlowWorker::new(&s.tracker, &s.scroll, &s.zoom)?;
    let sign = |invert: bool| if invert { -1.0 } else { 1.0 };
    let gain = Point::new(
        s.scroll.scale_x * sign(s.scroll.invert_x),
        s.scroll.scale_y * sign(s.scroll.invert_y),
    );
    let mut camera = Camera::new(photo, opts, gain);
    let g = opts.geometry;
    let mut hand = Hand::new(opts.hand, opts.seed, Point::new(0.0, 0.0), gain, g.width());
    let (lo, hi) = camera.reach();
    hand.confine(lo, hi);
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
        if seq % 10 == 0 {
            tracing::trace!(
                t,
                ?at,
                ?cursor,
                ?target,
                state = ?out.as_ref().map(|o| o.motion.state),
                "simulated frame"
            );
        }
        if let Some(d) = out.and_then(|o| o.scroll) {
            cursor = g.clamp(Point::new(cursor.x + d.dx, cursor.y + d.dy));
        }
        speed = cursor.distance(before) * opts.fps;
        if opts.keep_path {
            path.push((t, cursor));
        }
        let event = scorer.sample(t, cursor);
        if event != Event::None {
            tracing::debug!(session = %session.name, t, ?event, "simulated target");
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
