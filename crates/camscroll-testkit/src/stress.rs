//! The stress benchmark of issue 12: clips made the way a hand-held camera really behaves
//! (roll, zoom, light, flicker, rolling shutter, blur, occluders, glitches), each with exact
//! truth, run through the production pipeline and beside crates/camscroll-testkit/data/lk_track.py.
//! `cargo bench --bench accuracy -- --stress` runs only this table; docs/bench/stress.md
//! documents the generator and the metrics.
//!
//! The generator: a camera looks at a photograph (mirror-tiled to a large canvas) through a
//! pose (centre cx, cy on the canvas, roll `angle`, `scale` canvas pixels per output pixel)
//! that is a continuous function of time. The output pixel at offset d from the frame centre
//! (continuous coordinates, the centre at (W/2, H/2)) shows the canvas point
//! P = c + scale * R(angle) * d, sampled bilinearly; each output pixel averages at least 4
//! samples (2x2 sub-pixel positions) spread over the exposure (motion blur), and each row is
//! read at its own time (rolling shutter). So the truth is exact: for step k (frame k-1 to k)
//! the scene point Q = c(k-1) at the centre of frame k-1 appears in frame k at
//! u = R(-angle(k)) (Q - c(k)) / scale(k) from the centre, and the device motion is -u (camera
//! right gives +x, y down). `rotation` = angle(k) - angle(k-1) (radians, the content turning
//! counter-clockwise on screen positive), `zoom` = scale(k-1) / scale(k) - 1 (0.01: the
//! content grew 1 %). Frame k's time is its centre row's.

use crate::cases::{jpeg_round_trip, write_y4m};
use crate::support::{TestSettings, data, replay_messages, root};
use camscroll::synth::{GrayImage, Rng};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The zoom gesture's table (issue 16).
pub mod zoom;

/// The dark rest table (issue 26).
pub mod dark;

/// Bump when the renderer changes what it makes for the same condition (the cache key also
/// hashes each condition's definition).
pub const GENERATOR_VERSION: u32 = 1;
pub const FPS: f64 = 30.0;
/// A rest "has lasted 10 frames" from its 10th still frame on.
pub const REST_SETTLED: usize = 10;

/// A value over time (in frames): piecewise linear through `keys` (held before the first and
/// after the last), plus sines (amplitude, frequency in Hz, phase).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Track {
    pub keys: Vec<(f64, f64)>,
    pub sines: Vec<(f64, f64, f64)>,
    /// Moves added to the keys' value, each with a smooth velocity profile (see [`Move`]).
    pub moves: Vec<Move>,
}

/// A move of `distance` from frame time `start` to `end`, added to a track's value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Move {
    pub start: f64,
    pub end: f64,
    pub distance: f64,
    pub profile: Profile,
}

/// The velocity profile of a [`Move`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Profile {
    /// A raised cosine: from rest to a peak of twice the mean velocity and back to rest, with
    /// no kink in velocity or acceleration anywhere (how hands move).
    RaisedCosine,
    /// An abrupt start (a flick): the full velocity (twice the mean) from the first instant,
    /// then down to rest along half a cosine, smoothly. Its start is a break.
    Flick,
}

impl Move {
    /// The share of the distance covered at `t`.
    fn done(&self, t: f64) -> f64 {
        let u = ((t - self.start) / (self.end - self.start)).clamp(0.0, 1.0);
        match self.profile {
            Profile::RaisedCosine => u - (TAU * u).sin() / TAU,
            Profile::Flick => u + (PI * u).sin() / PI,
        }
    }

    /// The peak velocity (per frame).
    pub fn peak(&self) -> f64 {
        2.0 * self.distance / (self.end - self.start)
    }
}

impl Track {
    pub fn constant(v: f64) -> Track {
        Track::keys(&[(0.0, v)])
    }

    pub fn keys(keys: &[(f64, f64)]) -> Track {
        Track {
            keys: keys.to_vec(),
            ..Track::default()
        }
    }

    /// Adds a move of `distance` over frames `start` to `end` with `profile`.
    pub fn with_move(mut self, start: f64, end: f64, distance: f64, profile: Profile) -> Track {
        self.moves.push(Move {
            start,
            end,
            distance,
            profile,
        });
        self
    }

    pub fn with_sine(mut self, amplitude: f64, hz: f64, phase: f64) -> Track {
        self.sines.push((amplitude, hz, phase));
        self
    }

    pub fn at(&self, t: f64) -> f64 {
        let base = match self.keys.as_slice() {
            [] => 0.0,
            [first, ..] if t <= first.0 => first.1,
            [.., last] if t >= last.0 => last.1,
            keys => {
                let i = keys.windows(2).position(|w| t < w[1].0).unwrap();
                let ((t0, v0), (t1, v1)) = (keys[i], keys[i + 1]);
                v0 + (v1 - v0) * (t - t0) / (t1 - t0)
            }
        };
        let wave: f64 = self
            .sines
            .iter()
            .map(|&(a, hz, ph)| a * (TAU * hz * t / FPS + ph).sin())
            .sum();
        let moved: f64 = self.moves.iter().map(|m| m.distance * m.done(t)).sum();
        base + wave + moved
    }

    /// Times where the slope changes (a start, stop, corner or step; a flick's start).
    pub fn breaks(&self) -> Vec<f64> {
        let k = &self.keys;
        let slope = |i: usize| (k[i + 1].1 - k[i].1) / (k[i + 1].0 - k[i].0);
        let mut out: Vec<f64> = (0..k.len())
            .filter(|&i| {
                let before = if i == 0 { 0.0 } else { slope(i - 1) };
                let after = if i + 1 == k.len() { 0.0 } else { slope(i) };
                (before - after).abs() > 1e-12
            })
            .map(|i| k[i].0)
            .collect();
        let flicks = self.moves.iter().filter(|m| m.profile == Profile::Flick);
        out.extend(flicks.map(|m| m.start));
        out
    }
}

/// Constant-velocity segments (frames, vx, vy in output px per frame; 0, 0 is a rest) as
/// position tracks in canvas pixels (`scale` canvas px per output px).
pub fn script(segments: &[(usize, f64, f64)], scale: f64) -> (Track, Track) {
    let (mut t, mut x, mut y) = (0.0, 0.0, 0.0);
    let (mut kx, mut ky) = (vec![(0.0, 0.0)], vec![(0.0, 0.0)]);
    for &(frames, vx, vy) in segments {
        t += frames as f64;
        x += vx * scale * frames as f64;
        y += vy * scale * frames as f64;
        kx.push((t, x));
        ky.push((t, y));
    }
    (Track::keys(&kx), Track::keys(&ky))
}

/// The default 190-frame script: rests of 0.5 s between four moves in four directions.
pub fn standard_script(speed: f64) -> Vec<(usize, f64, f64)> {
    let s = speed / 6.0;
    vec![
        (15, 0.0, 0.0),
        (30, 6.0 * s, 0.0),
        (15, 0.0, 0.0),
        (30, -3.0 * s, 4.0 * s),
        (15, 0.0, 0.0),
        (30, -3.0 * s, -4.0 * s),
        (15, 0.0, 0.0),
        (30, 0.0, 5.0 * s),
        (10, 0.0, 0.0),
    ]
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub cx: f64,
    pub cy: f64,
    pub angle: f64,
    pub scale: f64,
}

/// The camera: position (canvas px), roll (radians), magnification (the content's size
/// factor: scale = base_scale / mag).
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    pub x: Track,
    pub y: Track,
    pub angle: Track,
    pub mag: Track,
    pub base_scale: f64,
}

impl Camera {
    pub fn new(segments: &[(usize, f64, f64)], base_scale: f64) -> Camera {
        let (x, y) = script(segments, base_scale);
        Camera {
            x,
            y,
            angle: Track::constant(0.0),
            mag: Track::constant(1.0),
            base_scale,
        }
    }

    pub fn pose(&self, t: f64) -> Pose {
        Pose {
            cx: self.x.at(t),
            cy: self.y.at(t),
            angle: self.angle.at(t),
            scale: self.base_scale / self.mag.at(t),
        }
    }

    fn breaks(&self) -> Vec<f64> {
        [&self.x, &self.y, &self.angle, &self.mag]
            .iter()
            .flat_map(|t| t.breaks())
            .collect()
    }
}

/// A textured object in front of the surface, moving on screen on its own (its top-left
/// corner in output px).
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    pub photo: &'static str,
    pub width: f64,
    pub height: f64,
    pub x: Track,
    pub y: Track,
}

/// One condition of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct Condition {
    pub key: &'static str,
    pub title: &'static str,
    pub width: u32,
    pub height: u32,
    pub frames: usize,
    pub photo: &'static str,
    pub camera: Camera,
    /// Shutter open time, frames; the exposure is centred on each row's time.
    pub exposure: f64,
    /// Rolling-shutter readout, frames from the first row to the last (0: global shutter).
    pub readout: f64,
    /// Light: value = gain * (128 + contrast * (v * flicker(row) - 128)).
    pub gain: Track,
    pub contrast: Track,
    /// Amplitude of 100 Hz mains flicker, each row lit at its own time.
    pub flicker: f64,
    /// Sensor noise sigma (grey levels), per frame.
    pub noise: Track,
    /// JPEG quality each frame goes through (as from an MJPEG webcam; 100: none).
    pub jpeg: u8,
    /// Gaussian defocus sigma (output px), per frame.
    pub focus: Track,
    pub object: Option<Object>,
    /// (frame, tear): that frame reaches the daemon torn.
    pub torn: Option<(usize, Tear)>,
    /// Uniform sensor noise of this amplitude (grey levels, ±), per frame, after the Gaussian.
    pub uniform_noise: f64,
    /// Not rendered here: the POV-Ray scene of the accuracy benchmark (crates/camscroll-testkit/data/scene/room.pov,
    /// variant 0) rendered at the clip's size, 100 frames, the wall's motion as the truth.
    pub scene: bool,
    /// Run with the auto-pause on (the production default) instead of off.
    pub auto_pause: bool,
    /// A plain case: no moving frame may be lost.
    pub plain: bool,
    /// Module error target (fraction).
    pub module_target: f64,
    pub seed: u64,
}

impl Condition {
    fn base(key: &'static str, title: &'static str, seed: u64) -> Condition {
        Condition {
            key,
            title,
            width: 320,
            height: 240,
            frames: 190,
            photo: "coffee.pgm",
            camera: Camera::new(&standard_script(6.0), 1.0),
            exposure: 0.5,
            readout: 0.0,
            gain: Track::constant(1.0),
            contrast: Track::constant(1.0),
            flicker: 0.0,
            noise: Track::constant(2.0),
            jpeg: 85,
            focus: Track::constant(0.0),
            object: None,
            torn: None,
            uniform_noise: 0.0,
            scene: false,
            auto_pause: false,
            plain: false,
            module_target: 0.01,
            seed,
        }
    }

    fn frames_of(segments: &[(usize, f64, f64)]) -> usize {
        segments.iter().map(|s| s.0).sum()
    }
}

const DEG: f64 = PI / 180.0;

/// How a torn frame is broken.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tear {
    /// The buffer rotated by this many bytes: each row shifted left, its end taken from the
    /// next row (a partially written ring buffer).
    Rotate(usize),
    /// The rows from the middle down shifted right by this many pixels (the bottom half of
    /// another frame, or a capture that lost sync mid-frame); the gap filled with the row's
    /// first pixel.
    ShiftBottom(usize),
    /// A broken MJPEG frame: from the middle down, every 16x16 block flat grey (128), as a
    /// decoder fills the blocks it could not decode.
    GreyBlocks,
}

impl Tear {
    /// Tears frame `f` (`w` pixels wide).
    pub fn apply(self, f: &mut [u8], w: usize) {
        let h = f.len() / w;
        match self {
            Tear::Rotate(bytes) => f.rotate_left(bytes),
            Tear::ShiftBottom(px) => {
                for row in f.chunks_exact_mut(w).skip(h / 2) {
                    let first = row[0];
                    row.copy_within(0..w - px, px);
                    row[..px].fill(first);
                }
            }
            Tear::GreyBlocks => f[(h / 2) / 16 * 16 * w..].fill(128),
        }
    }
}

/// Every condition of the table, in order.
pub fn conditions() -> Vec<Condition> {
    let mut out = Vec::new();
    hand_conditions(&mut out);
    motion_conditions(&mut out);
    scene_conditions(&mut out);
    out.extend(honest_conditions());
    out
}

/// The hand's own motion: roll, distance, light.
fn hand_conditions(out: &mut Vec<Condition>) {
    let base = Condition::base;
    out.push(Condition {
        plain: true,
        ..base("plain", "plain (control: translation only)", 1)
    });
    let mut c = base("tremor", "roll tremor ±1.2° at 2-8 Hz, while moving", 2);
    c.camera.angle = Track::constant(0.0)
        .with_sine(0.6 * 1.2 * DEG, 2.3, 0.3)
        .with_sine(0.25 * 1.2 * DEG, 4.7, 1.1)
        .with_sine(0.15 * 1.2 * DEG, 7.6, 2.0);
    out.push(c);
    let mut c = base("roll_sweep", "roll sweep 10° while moving", 3);
    c.camera.angle = Track::keys(&[
        (15.0, 0.0),
        (45.0, 10.0 * DEG),
        (60.0, 10.0 * DEG),
        (90.0, 0.0),
        (105.0, 0.0),
        (135.0, -10.0 * DEG),
        (150.0, -10.0 * DEG),
        (180.0, 0.0),
    ]);
    c.plain = true;
    out.push(c);
    let mut c = base("zoom_drift", "distance drifting ±5 % while moving", 4);
    c.camera = Camera::new(&standard_script(6.0), 1.2);
    c.camera.mag = Track::constant(1.0).with_sine(0.05, 0.5, 0.0);
    c.plain = true;
    c.photo = "gravel.pgm";
    out.push(c);
    let mut c = base(
        "exposure",
        "exposure steps and ramps (gain ×0.6-1.4, contrast 0.7-1.3)",
        5,
    );
    c.gain = Track::keys(&[
        (29.0, 1.0),
        (30.0, 1.4),
        (60.0, 1.4),
        (100.0, 0.6),
        (119.0, 0.6),
        (120.0, 1.2),
        (170.0, 0.8),
    ]);
    c.contrast = Track::keys(&[
        (49.0, 1.0),
        (50.0, 0.7),
        (110.0, 1.3),
        (149.0, 1.3),
        (150.0, 1.0),
    ]);
    c.plain = true;
    out.push(c);
    // Dim light: the signal at 40 % (mean about 50 grey levels), the noise of a sensor's gain.
    let low_light = |c: &mut Condition| {
        c.gain = Track::constant(0.4);
        c.noise = Track::constant(13.5).with_sine(1.5, 0.4, 0.0);
        c.jpeg = 60;
    };
    let mut c = base(
        "low_light",
        "low light (gain ×0.4, noise sigma 12-15, JPEG q60)",
        6,
    );
    low_light(&mut c);
    out.push(c);
    let rests = [
        (10, 0.0, 0.0),
        (40, 5.0, 0.0),
        (90, 0.0, 0.0),
        (40, -4.0, 3.0),
        (20, 0.0, 0.0),
    ];
    let mut c = base(
        "low_light_rests",
        "low light with 3 s rests (auto-pause on)",
        7,
    );
    low_light(&mut c);
    c.photo = "gravel.pgm";
    c.camera = Camera::new(&rests, 1.0);
    c.frames = Condition::frames_of(&rests);
    c.auto_pause = true;
    out.push(c);
}

/// Fast motion, rolling shutter, moving objects, repetitive texture.
fn motion_conditions(out: &mut Vec<Condition>) {
    let base = Condition::base;
    let fast = [
        (10, 0.0, 0.0),
        (20, 15.0, 0.0),
        (10, 0.0, 0.0),
        (14, -25.0, 0.0),
        (10, 0.0, 0.0),
        (12, 0.0, 30.0),
        (10, 0.0, 0.0),
        (10, 40.0, 0.0),
        (10, 0.0, 0.0),
        (12, -20.0, -30.0),
        (10, 0.0, 0.0),
        (15, 0.0, 20.0),
        (10, 0.0, 0.0),
        (12, -30.0, 10.0),
        (25, 0.0, 0.0),
    ];
    let mut c = base(
        "fast",
        "fast motion 15-40 px/frame, motion blur to match",
        8,
    );
    c.camera = Camera::new(&fast, 1.0);
    c.frames = Condition::frames_of(&fast);
    out.push(c);
    let pans = [
        (10, 0.0, 0.0),
        (25, 12.0, 0.0),
        (10, 0.0, 0.0),
        (25, -18.0, 0.0),
        (10, 0.0, 0.0),
        (25, 0.0, 12.0),
        (10, 0.0, 0.0),
        (20, 0.0, -15.0),
        (10, 0.0, 0.0),
        (25, 15.0, 8.0),
        (20, 0.0, 0.0),
    ];
    let mut c = base(
        "rolling_shutter",
        "rolling shutter, 30 ms readout, fast pans",
        9,
    );
    c.camera = Camera::new(&pans, 1.0);
    c.frames = Condition::frames_of(&pans);
    c.readout = 0.030 * FPS;
    out.push(c);
    let object = Object {
        photo: "chelsea.pgm",
        width: 192.0,
        height: 128.0,
        x: Track::constant(64.0).with_sine(60.0, 0.37, 0.0),
        y: Track::constant(56.0).with_sine(50.0, 0.23, 1.0),
    };
    let mut c = base(
        "object_rest",
        "moving object over 32 % of the frame, camera at rest",
        10,
    );
    c.camera = Camera::new(&[(190, 0.0, 0.0)], 1.0);
    c.object = Some(object.clone());
    out.push(c);
    let mut c = base(
        "object_moving",
        "moving object over 32 % of the frame, camera moving",
        11,
    );
    c.object = Some(object);
    out.push(c);
    let bricks = [
        (10, 0.0, 0.0),
        (20, 10.0, 0.0),
        (10, 0.0, 0.0),
        (15, 0.0, 14.0),
        (10, 0.0, 0.0),
        (15, -20.0, 0.0),
        (10, 0.0, 0.0),
        (15, 12.0, -12.0),
        (10, 0.0, 0.0),
        (15, 0.0, -16.0),
        (10, 0.0, 0.0),
        (20, 17.0, 0.0),
        (30, 0.0, 0.0),
    ];
    let mut c = base("brick", "repetitive brick lattice, 10-20 px/frame", 12);
    c.photo = "brick.pgm";
    c.camera = Camera::new(&bricks, 1.0);
    c.frames = Condition::frames_of(&bricks);
    out.push(c);
}

/// The optics and the sensor: focus, JPEG, flicker, torn frames, zoom and roll alone.
fn scene_conditions(out: &mut Vec<Condition>) {
    let base = Condition::base;
    let mut c = base("focus", "focus hunt (defocus sigma 0-3-0 px)", 13);
    c.focus = Track::keys(&[
        (10.0, 0.0),
        (40.0, 3.0),
        (70.0, 0.0),
        (100.0, 3.0),
        (130.0, 0.0),
        (160.0, 3.0),
        (185.0, 0.0),
    ]);
    c.photo = "chelsea.pgm";
    c.plain = true;
    out.push(c);
    let mut c = base("vga_q50", "640x480 at JPEG q50", 14);
    c.width = 640;
    c.height = 480;
    c.camera = Camera::new(&standard_script(12.0), 1.0);
    c.jpeg = 50;
    c.plain = true;
    out.push(c);
    let mut c = base("flicker", "rolling 100 Hz mains flicker bands (±23 %)", 15);
    c.flicker = 0.23;
    c.readout = 0.030 * FPS;
    out.push(c);
    let mut c = base("torn", "a torn frame at rest (rows wrapped by 40 px)", 16);
    c.camera = Camera::new(&[(190, 0.0, 0.0)], 1.0);
    c.torn = Some((95, Tear::Rotate(40)));
    c.photo = "gravel.pgm";
    out.push(c);
    let still = [(190, 0.0, 0.0)];
    let mut c = base(
        "pure_zoom",
        "held out (issue 16): pure zoom, content +25 % over 1 s and back",
        17,
    );
    c.photo = "astronaut.pgm";
    c.camera = Camera::new(&still, 1.25);
    c.camera.mag = Track::keys(&[
        (20.0, 1.0),
        (50.0, 1.25),
        (60.0, 1.25),
        (90.0, 1.0),
        (100.0, 1.0),
        (130.0, 1.25),
        (140.0, 1.25),
        (170.0, 1.0),
    ]);
    out.push(c);
    let mut c = base(
        "pure_roll",
        "held out (issue 16): pure roll, 10° each way over 1 s",
        18,
    );
    c.photo = "astronaut.pgm";
    c.camera = Camera::new(&still, 1.0);
    c.camera.angle = Track::keys(&[
        (20.0, 0.0),
        (50.0, 10.0 * DEG),
        (60.0, 10.0 * DEG),
        (90.0, 0.0),
        (100.0, 0.0),
        (130.0, -10.0 * DEG),
        (140.0, -10.0 * DEG),
        (170.0, 0.0),
    ]);
    out.push(c);
}

/// A camera that moves by `moves` ((start, end, dx, dy, profile), output px at `base_scale`
/// canvas px per px) from rest.
fn moving(moves: &[(f64, f64, f64, f64, Profile)], base_scale: f64) -> Camera {
    let mut camera = Camera::new(&[(1, 0.0, 0.0)], base_scale);
    for &(a, b, dx, dy, profile) in moves {
        camera.x = camera.x.with_move(a, b, dx * base_scale, profile);
        camera.y = camera.y.with_move(a, b, dy * base_scale, profile);
    }
    camera
}

/// The conditions of issue 26 (an honest estimate): abrupt starts at 320x240 and 640x480,
/// smooth motion under a rolling readout, exposure steps with clipping while moving, a person
/// walking through the view, torn frames of other kinds, and the rendered scene at small sizes.
fn honest_conditions() -> Vec<Condition> {
    use Profile::{Flick, RaisedCosine};
    let base = Condition::base;
    let mut out = Vec::new();
    // Flicks (from rest to the full velocity in one frame, then a smooth stop) and smooth moves.
    let mut c = base(
        "abrupt",
        "abrupt starts (rest to 16 and 13 px/frame in one frame), smooth stops",
        19,
    );
    c.camera = moving(
        &[
            (20.0, 40.0, 160.0, 0.0, Flick),
            (60.0, 90.0, -120.0, 40.0, RaisedCosine),
            (110.0, 128.0, -72.0, -95.0, Flick),
        ],
        1.0,
    );
    c.frames = 160;
    out.push(c);
    let mut c = base(
        "abrupt_vga",
        "640x480: abrupt starts (rest to 20 and 14 px/frame), smooth stops",
        20,
    );
    (c.width, c.height) = (640, 480);
    c.camera = moving(
        &[
            (20.0, 40.0, 200.0, 0.0, Flick),
            (60.0, 90.0, -150.0, 90.0, RaisedCosine),
            (110.0, 130.0, -84.0, -112.0, Flick),
        ],
        1.0,
    );
    c.frames = 160;
    out.push(c);
    let mut c = base(
        "smooth_rs",
        "rolling shutter (30 ms), smooth moves (raised-cosine velocity) up to 30 px/frame",
        21,
    );
    c.camera = moving(
        &[
            (10.0, 40.0, 450.0, 0.0, RaisedCosine),
            (50.0, 80.0, 0.0, 300.0, RaisedCosine),
            (90.0, 125.0, -350.0, -250.0, RaisedCosine),
            (135.0, 160.0, 0.0, -250.0, RaisedCosine),
        ],
        1.0,
    );
    c.frames = 175;
    c.readout = 0.030 * FPS;
    out.push(c);
    let mut c = base(
        "exposure_clip",
        "exposure steps while moving (gain ×1.25 → ×0.7 in one frame), highlights clipped",
        22,
    );
    c.contrast = Track::constant(1.2);
    c.gain = Track::keys(&[
        (19.0, 1.0),
        (20.0, 1.25),
        (29.0, 1.25),
        (30.0, 0.7),
        (64.0, 0.7),
        (65.0, 1.25),
        (74.0, 1.25),
        (75.0, 0.7),
        (134.0, 0.7),
        (135.0, 1.3),
        (144.0, 1.3),
        (145.0, 0.75),
    ]);
    out.push(c);
    let mut c = base(
        "walker",
        "a person walking through the view (27 % of the frame), camera moving",
        23,
    );
    c.object = Some(Object {
        photo: "chelsea.pgm",
        width: 96.0,
        height: 216.0,
        x: Track::keys(&[(0.0, 330.0), (190.0, -110.0)]),
        y: Track::constant(14.0).with_sine(3.0, 2.0, 0.0),
    });
    out.push(c);
    honest_glitches_and_scenes(&mut out);
    out
}

/// Issue 26's torn frames of other kinds and the rendered scene at small sizes.
fn honest_glitches_and_scenes(out: &mut Vec<Condition>) {
    let base = Condition::base;
    let still = [(190, 0.0, 0.0)];
    for (key, title, tear, seed) in [
        (
            "torn_half",
            "a torn frame at rest (its bottom half shifted 40 px)",
            Tear::ShiftBottom(40),
            24,
        ),
        (
            "torn_grey",
            "a broken MJPEG frame at rest (its bottom half grey blocks)",
            Tear::GreyBlocks,
            25,
        ),
    ] {
        let mut c = base(key, title, seed);
        c.camera = Camera::new(&still, 1.0);
        c.torn = Some((95, tear));
        c.photo = "gravel.pgm";
        out.push(c);
    }
    let mut c = base(
        "torn_moving",
        "a torn frame while moving (rows wrapped by 40 px at frame 30)",
        26,
    );
    c.torn = Some((30, Tear::Rotate(40)));
    out.push(c);
    for (key, title, w, h) in [
        (
            "scene_160",
            "the rendered 3-D scene at 160x120 (POV-Ray)",
            160,
            120,
        ),
        (
            "scene_120",
            "the rendered 3-D scene at 120x90 (POV-Ray)",
            120,
            90,
        ),
    ] {
        let mut c = base(key, title, 0);
        (c.width, c.height, c.frames, c.scene) = (w, h, 100, true);
        out.push(c);
    }
}

/// The exact truth of a clip, per frame (index 0: zero).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// Device motion of the scene point at the frame centre, output px per frame.
    pub motion: Vec<(f64, f64)>,
    /// Radians per frame, the content turning counter-clockwise on screen positive.
    pub rotation: Vec<f64>,
    /// Relative scale change per frame (0.01: the content grew 1 %).
    pub zoom: Vec<f64>,
    /// No start, stop, corner or step of the camera's motion within the step's exposures:
    /// the steps the module error is measured on.
    pub steady: Vec<bool>,
    /// The torn frame.
    pub torn: Option<usize>,
    /// Frame k's own exposure (k ± exposure/2 ± readout/2) contains no start, stop or step of
    /// the camera's motion: a rest frame counts only when this holds.
    #[serde(default)]
    pub exposure_still: Vec<bool>,
}

/// The truth of `c`'s clip.
pub fn truth(c: &Condition) -> Truth {
    if c.scene {
        return scene_truth(c);
    }
    let breaks = c.camera.breaks();
    let margin = c.exposure / 2.0 + c.readout / 2.0 + 1e-9;
    let mut t = Truth {
        torn: c.torn.map(|t| t.0),
        ..Truth::default()
    };
    for k in 0..c.frames {
        if k == 0 {
            t.motion.push((0.0, 0.0));
            t.rotation.push(0.0);
            t.zoom.push(0.0);
            t.steady.push(false);
            t.exposure_still
                .push(!breaks.iter().any(|&x| x.abs() < margin));
            continue;
        }
        let (a, b) = (c.camera.pose(k as f64 - 1.0), c.camera.pose(k as f64));
        let (dx, dy) = (a.cx - b.cx, a.cy - b.cy);
        let (s, co) = (-b.angle).sin_cos();
        let u = ((co * dx - s * dy) / b.scale, (s * dx + co * dy) / b.scale);
        t.motion.push((-u.0 + 0.0, -u.1 + 0.0));
        t.rotation.push(b.angle - a.angle);
        t.zoom.push(a.scale / b.scale - 1.0);
        let (lo, hi) = (k as f64 - 1.0 - margin, k as f64 + margin);
        t.steady.push(!breaks.iter().any(|&x| x > lo && x < hi));
        let (lo, hi) = (k as f64 - margin, k as f64 + margin);
        t.exposure_still
            .push(!breaks.iter().any(|&x| x > lo && x < hi));
    }
    // A torn frame has no motion to measure, nor the frame after it (measured from it).
    if let Some(k) = t.torn {
        for j in k..(k + 2).min(c.frames) {
            t.steady[j] = false;
        }
    }
    t
}

/// The truth of a rendered-scene clip: the wall's motion (as the accuracy benchmark's); the
/// steps whose motion differs from the step before (the rectangle's corners) are not steady.
fn scene_truth(c: &Condition) -> Truth {
    let motion = crate::cases::scene_truth(c.frames, 1, c.width);
    let steady = (0..motion.len())
        .map(|k| k > 0 && motion[k] == motion[k - 1])
        .collect();
    Truth {
        rotation: vec![0.0; motion.len()],
        zoom: vec![0.0; motion.len()],
        exposure_still: vec![true; motion.len()],
        steady,
        torn: None,
        motion,
    }
}

/// The canvas a condition's camera looks at, and the canvas position of camera (0, 0).
struct Scene {
    canvas: GrayImage,
    origin: (f64, f64),
    object: Option<GrayImage>,
}

fn photo(name: &str) -> GrayImage {
    GrayImage::load_pgm(&root().join("fixtures/photos").join(name)).unwrap()
}

impl Scene {
    fn new(c: &Condition) -> Scene {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        let mut reach: f64 = 0.0;
        let mut t = -2.0;
        while t <= c.frames as f64 + 2.0 {
            let p = c.camera.pose(t);
            x0 = x0.min(p.cx);
            x1 = x1.max(p.cx);
            y0 = y0.min(p.cy);
            y1 = y1.max(p.cy);
            reach = reach.max(p.scale);
            t += 0.25;
        }
        let half = f64::from(c.width).hypot(f64::from(c.height)) / 2.0 * reach + 16.0;
        let (w, h) = ((x1 - x0 + 2.0 * half).ceil(), (y1 - y0 + 2.0 * half).ceil());
        Scene {
            canvas: photo(c.photo).mirror_tiled(w as u32, h as u32),
            origin: (half - x0, half - y0),
            object: c.object.as_ref().map(|o| photo(o.photo)),
        }
    }
}

/// The number of samples per pixel for frame `k`: at least 4 (2x2 sub-pixel positions),
/// more when anything moves more than 0.75 output px during the exposure.
fn samples(c: &Condition, k: usize) -> usize {
    let t = k as f64;
    let (a, b) = (
        c.camera.pose(t - c.exposure / 2.0),
        c.camera.pose(t + c.exposure / 2.0),
    );
    let (w, h) = (f64::from(c.width) / 2.0, f64::from(c.height) / 2.0);
    let mut disp: f64 = 0.0;
    for (dx, dy) in [(-w, -h), (w, -h), (-w, h), (w, h), (0.0, 0.0)] {
        let p = |q: &Pose| {
            let (s, co) = q.angle.sin_cos();
            (
                q.cx + q.scale * (co * dx - s * dy),
                q.cy + q.scale * (s * dx + co * dy),
            )
        };
        let (pa, pb) = (p(&a), p(&b));
        disp = disp.max((pa.0 - pb.0).hypot(pa.1 - pb.1) / b.scale);
    }
    if let Some(o) = &c.object {
        let (ta, tb) = (t - c.exposure / 2.0, t + c.exposure / 2.0);
        disp = disp.max((o.x.at(ta) - o.x.at(tb)).hypot(o.y.at(ta) - o.y.at(tb)));
    }
    let n = ((disp / 0.75).ceil() as usize).clamp(4, 64);
    n.div_ceil(4) * 4
}

/// Renders frame `k` of `c` as luma bytes (before JPEG and tearing).
fn render_frame(c: &Condition, scene: &Scene, k: usize, rng: &mut Rng) -> Vec<u8> {
    let (w, h) = (c.width as usize, c.height as usize);
    let n = samples(c, k);
    let mut img = vec![0.0f64; w * h];
    let (hw, hh) = (w as f64 / 2.0, h as f64 / 2.0);
    for y in 0..h {
        let t_row = k as f64 + c.readout * ((y as f64 + 0.5) / h as f64 - 0.5);
        // Per sample: time, sub-pixel offset, the canvas point of x = 0 and its step per x.
        let rows: Vec<_> = (0..n)
            .map(|i| {
                let t = t_row + c.exposure * ((i as f64 + 0.5) / n as f64 - 0.5);
                let (sx, sy) = (
                    (i % 2) as f64 * 0.5 + 0.25,
                    ((i / 2) % 2) as f64 * 0.5 + 0.25,
                );
                let p = c.camera.pose(t);
                let (s, co) = p.angle.sin_cos();
                let (dx, dy) = (sx - hw, y as f64 + sy - hh);
                let x0 = scene.origin.0 + p.cx + p.scale * (co * dx - s * dy) - 0.5;
                let y0 = scene.origin.1 + p.cy + p.scale * (s * dx + co * dy) - 0.5;
                let obj = c.object.as_ref().map(|o| (o.x.at(t), o.y.at(t)));
                (sx, y as f64 + sy, x0, y0, p.scale * co, p.scale * s, obj)
            })
            .collect();
        for x in 0..w {
            let mut acc = 0.0;
            for &(sx, py, x0, y0, stepx, stepy, obj) in &rows {
                let xf = x as f64;
                if let (Some((ox, oy)), Some(o), Some(img)) = (obj, &c.object, &scene.object) {
                    let px = xf + sx;
                    if px >= ox && px < ox + o.width && py >= oy && py < oy + o.height {
                        acc += img.sample(px - ox + 40.0, py - oy + 40.0);
                        continue;
                    }
                }
                acc += scene.canvas.sample(x0 + xf * stepx, y0 + xf * stepy);
            }
            img[y * w + x] = acc / n as f64;
        }
    }
    let sigma = c.focus.at(k as f64);
    if sigma > 0.05 {
        gaussian_blur(&mut img, w, h, sigma);
    }
    let (gain, contrast, noise) = (
        c.gain.at(k as f64),
        c.contrast.at(k as f64),
        c.noise.at(k as f64),
    );
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h {
        let t_row = k as f64 + c.readout * ((y as f64 + 0.5) / h as f64 - 0.5);
        let light = 1.0 + c.flicker * (TAU * 100.0 * t_row / FPS).sin();
        for x in 0..w {
            let v = gain * (128.0 + contrast * (img[y * w + x] * light - 128.0));
            let mut v = v + noise * rng.normal();
            if c.uniform_noise > 0.0 {
                v += c.uniform_noise * (2.0 * rng.uniform() - 1.0);
            }
            out.push(v.round().clamp(0.0, 255.0) as u8);
        }
    }
    out
}

/// A separable Gaussian blur (edges clamped).
fn gaussian_blur(img: &mut [f64], w: usize, h: usize, sigma: f64) {
    let r = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let norm: f64 = kernel.iter().sum();
    let mut tmp = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut a = 0.0;
            for (j, kv) in kernel.iter().enumerate() {
                let xx = (x as isize + j as isize - r).clamp(0, w as isize - 1) as usize;
                a += kv * img[y * w + xx];
            }
            tmp[y * w + x] = a / norm;
        }
    }
    for y in 0..h {
        for x in 0..w {
            let mut a = 0.0;
            for (j, kv) in kernel.iter().enumerate() {
                let yy = (y as isize + j as isize - r).clamp(0, h as isize - 1) as usize;
                a += kv * tmp[yy * w + x];
            }
            img[y * w + x] = a / norm;
        }
    }
}

/// Every frame of `c` as it reaches the daemon: rendered, JPEG, torn.
pub fn render(c: &Condition) -> Vec<Vec<u8>> {
    let scene = Scene::new(c);
    let mut rng = Rng::new(c.seed);
    (0..c.frames)
        .map(|k| {
            let mut f = render_frame(c, &scene, k, &mut rng);
            if c.jpeg < 100 {
                f = jpeg_round_trip(&f, c.width, c.height, c.jpeg);
            }
            if let Some((_, tear)) = c.torn.filter(|t| t.0 == k) {
                tear.apply(&mut f, c.width as usize);
            }
            f
        })
        .collect()
}

fn fnv(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    })
}

/// The clip of `c` in the cache (made if missing), and its truth.
pub fn clip(c: &Condition) -> (PathBuf, Truth) {
    let dir = root().join(format!("target/bench-cache/stress/v{GENERATOR_VERSION}"));
    std::fs::create_dir_all(&dir).unwrap();
    let stem = format!("{}-{:016x}", c.key, fnv(&format!("{c:?}")));
    let (y4m, json) = (
        dir.join(format!("{stem}.y4m")),
        dir.join(format!("{stem}.truth.json")),
    );
    if y4m.exists()
        && let Ok(text) = std::fs::read_to_string(&json)
        && serde_json::from_str::<Truth>(&text).is_ok()
    {
        // The truth is computed again (it is cheap): fields added since the clip was cached.
        return (y4m, truth(c));
    }
    eprintln!("stress: rendering {}", c.key);
    let frames = if c.scene {
        let cache = root().join("target/bench-cache/accuracy");
        crate::cases::render_scene(&cache, c.width, c.height, c.frames, 0)
    } else {
        render(c)
    };
    let refs: Vec<&[u8]> = frames.iter().map(Vec::as_slice).collect();
    let tmp = y4m.with_extension("y4m.tmp");
    write_y4m(&tmp, c.width, c.height, &refs);
    std::fs::rename(&tmp, &y4m).unwrap();
    let t = truth(c);
    std::fs::write(&json, serde_json::to_string(&t).unwrap()).unwrap();
    (y4m, t)
}

/// What the production pipeline reported, frame by frame.
#[derive(Debug, Clone, Default)]
pub struct Reported {
    pub motion: Vec<(f64, f64)>,
    pub state: Vec<String>,
    /// `rotation` and `zoom` of the motion lines, when they carry them.
    pub rotation: Vec<Option<f64>>,
    pub zoom: Vec<Option<f64>>,
    /// Scroll deltas (page px) per frame (summed when several).
    pub scroll: Vec<Option<(f64, f64)>>,
    /// The zoom stream's steps: (frame, factor).
    pub zoom_steps: Vec<(usize, f64)>,
}

/// Replays `clip` through the production pipeline (as `camscroll replay` does), with the
/// auto-pause on or off, and `sets` after.
pub fn measure(clip: &Path, auto_pause: bool, sets: &[String]) -> Reported {
    let settings = TestSettings::replay(clip)
        .set(&[format!("scroll.auto_pause.enabled={auto_pause}")])
        .set(sets)
        .build();
    let mut r = Reported::default();
    let mut scrolls = Vec::new();
    for v in replay_messages(&settings) {
        match v["type"].as_str() {
            Some("motion") => {
                r.motion
                    .push((v["vx"].as_f64().unwrap(), v["vy"].as_f64().unwrap()));
                r.state.push(v["state"].as_str().unwrap_or("").to_string());
                r.rotation.push(v["rotation"].as_f64());
                r.zoom.push(v["zoom"].as_f64());
            }
            Some("scroll") => scrolls.push(v),
            Some("zoom") => r.zoom_steps.push((
                v["seq"].as_u64().unwrap_or(0) as usize,
                v["factor"].as_f64().unwrap_or(1.0),
            )),
            _ => {}
        }
    }
    // Motion lines come one per frame, in order, their seq the frame's index (from 0); a
    // scroll names its frame by seq.
    r.scroll = vec![None; r.motion.len()];
    for v in scrolls {
        let k = v["seq"].as_u64().unwrap_or(0) as usize;
        let d = (
            v["dx"].as_f64().unwrap_or(0.0),
            v["dy"].as_f64().unwrap_or(0.0),
        );
        if let Some(slot) = r.scroll.get_mut(k) {
            let old = slot.unwrap_or((0.0, 0.0));
            *slot = Some((old.0 + d.0, old.1 + d.1));
        }
    }
    r
}

/// The figures of one estimator on one condition (fractions, not percent).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Figures {
    /// Mean | |v| - |t| | / |t| over steady steps whose centre moves at least 0.5 px.
    pub module: Option<f64>,
    pub steps_used: usize,
    /// Sum over moving frames of v . t / |t| (tracking frames; others report zero), over the
    /// sum of |t|: the share of the true path scrolled.
    pub path: Option<f64>,
    /// Moving frames (the centre, the roll or the scale changing) not `tracking`.
    pub lost: Option<usize>,
    /// Scroll events on frames of a translation rest that has lasted 10 frames.
    pub rest_scrolls: Option<usize>,
    /// Page px scrolled on those frames (summed |delta|).
    pub rest_scroll_px: Option<f64>,
    /// Page px scrolled from the torn frame through the 10 frames after it (summed |delta|).
    pub torn_px: Option<f64>,
    /// Mean over rolls (maximal runs of one sign, at least 1° in all) of
    /// |sum reported - sum true| / |sum true|.
    pub rotation: Option<f64>,
    /// Mean over approaches (maximal runs of one sign, at least 1 % in all) of
    /// |prod(1 + reported) / prod(1 + true) - 1|.
    pub zoom: Option<f64>,
    /// Page px scrolled (summed |delta|) over a clip whose centre never moves but whose roll
    /// or scale changes.
    pub turn_scroll_px: Option<f64>,
    /// The per-frame motion summed over the clip against the true path, per axis: the worse
    /// axis's |sum reported - sum true| over the path's length (sum of |t|).
    #[serde(default)]
    pub sum_error: Option<f64>,
    /// At each abrupt start (a frame moving at least [`ABRUPT`] px after a still one): the
    /// error (px, |v - t|) of its first moving frame and the larger of the next two frames';
    /// the start where the first exceeds the next most.
    #[serde(default)]
    pub first_frame: Option<(f64, f64)>,
}

/// A start from rest to at least this many px per frame in one frame is abrupt.
pub const ABRUPT: f64 = 5.0;

fn still_runs(t: &Truth) -> Vec<usize> {
    t.motion
        .iter()
        .scan(0usize, |run, m| {
            *run = if m.0.hypot(m.1) < 1e-9 { *run + 1 } else { 0 };
            Some(*run)
        })
        .collect()
}

/// Maximal runs of same-sign non-zero values: (start, end exclusive).
fn runs(v: &[f64]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut k = 0;
    while k < v.len() {
        if v[k].abs() < 1e-12 {
            k += 1;
            continue;
        }
        let s = k;
        while k < v.len() && v[k].abs() >= 1e-12 && v[k].signum() == v[s].signum() {
            k += 1;
        }
        out.push((s, k));
    }
    out
}

/// Module error and path share of any per-frame motion against the truth.
pub fn motion_figures(motion: &[(f64, f64)], t: &Truth) -> Figures {
    let mut f = Figures::default();
    let (mut err, mut along, mut length) = (0.0, 0.0, 0.0);
    for (k, (&(vx, vy), &(tx, ty))) in motion.iter().zip(&t.motion).enumerate() {
        let m = tx.hypot(ty);
        if m < 1e-9 {
            continue;
        }
        along += (vx * tx + vy * ty) / m;
        length += m;
        if t.steady[k] && m >= 0.5 {
            err += (vx.hypot(vy) - m).abs() / m;
            f.steps_used += 1;
        }
    }
    f.module = (f.steps_used > 0).then(|| err / f.steps_used as f64);
    f.path = (length > 0.0).then(|| along / length);
    let n = motion.len().min(t.motion.len());
    let sum = |v: &[(f64, f64)]| {
        v[..n]
            .iter()
            .fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1))
    };
    let (got, want) = (sum(motion), sum(&t.motion));
    f.sum_error =
        (length > 0.0).then(|| (got.0 - want.0).abs().max((got.1 - want.1).abs()) / length);
    let error = |k: usize| (motion[k].0 - t.motion[k].0).hypot(motion[k].1 - t.motion[k].1);
    let still = |k: usize| t.motion[k].0.hypot(t.motion[k].1) < 1e-9;
    f.first_frame = (1..n.saturating_sub(2))
        .filter(|&k| still(k - 1) && t.motion[k].0.hypot(t.motion[k].1) >= ABRUPT)
        .map(|k| (error(k), error(k + 1).max(error(k + 2))))
        .max_by(|a, b| (a.0 - a.1).total_cmp(&(b.0 - b.1)));
    f
}

/// The share of the true path that the scroll stream scrolled (the bench runs scale 1, no
/// acceleration, no inertia: page px = camera px): each scroll delta is projected on the
/// direction of the last moving frame at or before it (the gesture pipeline's smoothing and
/// a set-aside frame release motion a frame or two late), except on a settled rest, over the
/// sum of |t|.
fn scrolled_path(scroll: &[Option<(f64, f64)>], t: &Truth, still: &[usize]) -> Option<f64> {
    let (mut along, mut length, mut dir) = (0.0, 0.0, None);
    for (k, &(tx, ty)) in t.motion.iter().enumerate() {
        let m = tx.hypot(ty);
        if m > 1e-9 {
            length += m;
            dir = Some((tx / m, ty / m));
        }
        if let (Some((ux, uy)), Some(Some((dx, dy)))) = (dir, scroll.get(k))
            && still[k] < REST_SETTLED
        {
            along += dx * ux + dy * uy;
        }
    }
    (length > 0.0).then(|| along / length)
}

/// Every figure of the pipeline's report on one condition.
pub fn figures(r: &Reported, t: &Truth) -> Figures {
    assert_eq!(r.motion.len(), t.motion.len(), "one motion line per frame");
    let mut f = motion_figures(&r.motion, t);
    let moving = |k: usize| {
        t.motion[k].0.hypot(t.motion[k].1) > 1e-9
            || t.rotation[k].abs() > 1e-9
            || t.zoom[k].abs() > 1e-9
    };
    f.lost = Some(
        (1..r.state.len())
            .filter(|&k| moving(k) && r.state[k] != "tracking")
            .count(),
    );
    let still = still_runs(t);
    let mag = |d: Option<(f64, f64)>| d.map_or(0.0, |d| d.0.hypot(d.1));
    let rest: Vec<usize> = (0..still.len())
        .filter(|&k| still[k] >= REST_SETTLED && t.exposure_still.get(k).copied().unwrap_or(true))
        .collect();
    f.path = scrolled_path(&r.scroll, t, &still);
    f.rest_scrolls = Some(rest.iter().filter(|&&k| r.scroll[k].is_some()).count());
    f.rest_scroll_px = Some(rest.iter().map(|&k| mag(r.scroll[k])).sum());
    f.torn_px = t.torn.filter(|&k| still[k] > 0).map(|k| {
        (k..(k + 11).min(r.scroll.len()))
            .map(|j| mag(r.scroll[j]))
            .sum()
    });
    turn_figures(&mut f, &r.rotation, &r.zoom, t);
    f.turn_scroll_px = zoom::turn_scroll_px(&r.scroll, t);
    f
}

/// Rotation and zoom errors of per-frame `rotation` and `zoom` (None where a frame lacks them:
/// then the figure is None).
pub fn turn_figures(f: &mut Figures, rotation: &[Option<f64>], zoom: &[Option<f64>], t: &Truth) {
    let have_rot = rotation.iter().skip(1).all(Option::is_some);
    let rolls: Vec<_> = runs(&t.rotation)
        .into_iter()
        .filter(|&(a, b)| t.rotation[a..b].iter().sum::<f64>().abs() >= DEG)
        .collect();
    if have_rot && !rolls.is_empty() {
        let e: f64 = rolls
            .iter()
            .map(|&(a, b)| {
                let truth: f64 = t.rotation[a..b].iter().sum();
                let got: f64 = rotation[a..b].iter().map(|v| v.unwrap_or(0.0)).sum();
                (got - truth).abs() / truth.abs()
            })
            .sum();
        f.rotation = Some(e / rolls.len() as f64);
    }
    let have_zoom = zoom.iter().skip(1).all(Option::is_some);
    let prod = |v: &mut dyn Iterator<Item = f64>| v.fold(1.0, |p, z| p * (1.0 + z));
    let approaches: Vec<_> = runs(&t.zoom)
        .into_iter()
        .filter(|&(a, b)| (prod(&mut t.zoom[a..b].iter().copied()) - 1.0).abs() >= 0.01)
        .collect();
    if have_zoom && !approaches.is_empty() {
        let e: f64 = approaches
            .iter()
            .map(|&(a, b)| {
                let truth = prod(&mut t.zoom[a..b].iter().copied());
                let got = prod(&mut zoom[a..b].iter().map(|v| v.unwrap_or(0.0)));
                (got / truth - 1.0).abs()
            })
            .sum();
        f.zoom = Some(e / approaches.len() as f64);
    }
}

/// Creates (once) the venv with data/requirements.txt (used by benches/perf too, in
/// target/bench-venv); returns its python.
pub fn python_env() -> Option<PathBuf> {
    let venv = root().join("target/bench-venv");
    let python = venv.join("bin/python");
    let stamp = venv.join("requirements.stamp");
    let wanted = std::fs::read_to_string(data("requirements.txt")).ok()?;
    if std::fs::read_to_string(&stamp).ok().as_deref() != Some(wanted.as_str()) {
        eprintln!(
            "stress: creating {} (opencv-python-headless)",
            venv.display()
        );
        let ok = Command::new("python3")
            .args(["-m", "venv"])
            .arg(&venv)
            .status()
            .ok()?
            .success()
            && Command::new(&python)
                .args(["-m", "pip", "install", "-q", "-r"])
                .arg(data("requirements.txt"))
                .status()
                .ok()?
                .success();
        if !ok {
            eprintln!("stress: could not set up the Python reference; skipping it");
            return None;
        }
        std::fs::write(&stamp, wanted).ok()?;
    }
    Some(python)
}

/// crates/camscroll-testkit/data/lk_track.py's figures on `clip` (its paper parameter set: the same feature budget as
/// camscroll), with its per-axis median (`fit` "median") or a RANSAC similarity fit
/// ("similarity", which also reports rotation and zoom).
pub fn lk_track(python: &Path, clip: &Path, fit: &str, t: &Truth) -> Option<Figures> {
    let v = lk_track_json(python, clip, fit)?;
    let motion = motion_of(&v)?;
    let mut f = motion_figures(&motion, t);
    let per_frame = |key: &str| -> Vec<Option<f64>> {
        v[key].as_array().map_or_else(
            || vec![None; motion.len()],
            |a| a.iter().map(Value::as_f64).collect(),
        )
    };
    turn_figures(&mut f, &per_frame("rotation"), &per_frame("zoom"), t);
    Some(f)
}

/// crates/camscroll-testkit/data/lk_track.py's per-frame device motion on `clip` (see [`lk_track`]).
pub fn lk_track_motion(python: &Path, clip: &Path, fit: &str) -> Option<Vec<(f64, f64)>> {
    motion_of(&lk_track_json(python, clip, fit)?)
}

fn motion_of(v: &Value) -> Option<Vec<(f64, f64)>> {
    Some(
        v["motion"]
            .as_array()?
            .iter()
            .map(|m| (m[0].as_f64().unwrap_or(0.0), m[1].as_f64().unwrap_or(0.0)))
            .collect(),
    )
}

/// crates/camscroll-testkit/data/lk_track.py's output on `clip`.
fn lk_track_json(python: &Path, clip: &Path, fit: &str) -> Option<Value> {
    let out = Command::new(python)
        .arg(data("lk_track.py"))
        .arg(clip)
        .args(["--params", "paper", "--fit", fit])
        .output()
        .ok()?;
    if !out.status.success() {
        eprintln!(
            "stress: lk_track.py failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        return None;
    }
    serde_json::from_slice(&out.stdout).ok()
}

/// One row of the table.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Row {
    pub key: String,
    pub title: String,
    pub plain: bool,
    pub module_target: f64,
    pub camscroll: Figures,
    pub lk_track: Option<Figures>,
    /// lk_track.py with a RANSAC similarity fit: what a robust 2-D model reaches here.
    #[serde(default)]
    pub similarity: Option<Figures>,
}

/// Makes (or takes from the cache) every clip, measures it, and returns the rows.
pub fn run(sets: &[String], only: Option<&str>) -> Vec<Row> {
    let conds: Vec<Condition> = conditions()
        .into_iter()
        .filter(|c| only.is_none_or(|o| o.split(',').any(|k| k == c.key)))
        .collect();
    // Render on two threads (cached after the first run).
    let clips: Vec<(PathBuf, Truth)> = std::thread::scope(|s| {
        let half = conds.len().div_ceil(2);
        let (a, b) = conds.split_at(half);
        let ha = s.spawn(|| a.iter().map(clip).collect::<Vec<_>>());
        let hb = s.spawn(|| b.iter().map(clip).collect::<Vec<_>>());
        let mut v = ha.join().unwrap();
        v.extend(hb.join().unwrap());
        v
    });
    let python = python_env();
    conds
        .iter()
        .zip(&clips)
        .map(|(c, (path, t))| {
            eprintln!("stress: measuring {}", c.key);
            let r = measure(path, c.auto_pause, sets);
            Row {
                key: c.key.into(),
                title: c.title.into(),
                plain: c.plain,
                module_target: c.module_target,
                camscroll: figures(&r, t),
                lk_track: python.as_ref().and_then(|p| lk_track(p, path, "median", t)),
                similarity: python
                    .as_ref()
                    .and_then(|p| lk_track(p, path, "similarity", t)),
            }
        })
        .collect()
}

fn pct(v: Option<f64>) -> String {
    v.map_or("n/a".into(), |v| format!("{:.1} %", v * 100.0))
}

fn mark(ok: bool) -> &'static str {
    if ok { " ✓" } else { " ✗" }
}

/// One cell: the figure, ✓/✗ against its target (None: no target here).
fn cell(v: Option<f64>, shown: String, ok: impl Fn(f64) -> bool) -> String {
    match v {
        Some(x) => format!("{shown}{}", mark(ok(x))),
        None => shown,
    }
}

/// The markdown table of `rows`, with `before` (the baseline rows, by key) beside.
pub fn table(rows: &[Row], before: &[Row]) -> String {
    let mut md = String::from(
        "| condition | module error (≤ 1 %) | before | lk_track | path scrolled (≥ 97 %) | before | lk_track | moving frames lost (≤ 2, plain 0) | before | scrolls on a 10-frame rest (0) | before | torn frame (< 1 px) | rotation error (≤ 5 %) | zoom error (≤ 2 %) | motion lines' sum off, worse axis (≤ 0.1 % of the path) | first moving frame after a flick: error · next two's (px) | similarity fit: module · path · rotation · zoom |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let b = before.iter().find(|b| b.key == r.key).map(|b| &b.camscroll);
        let f = &r.camscroll;
        let lk = r.lk_track.as_ref();
        let lost_max = if r.plain { 0 } else { 2 };
        let cells = [
            r.title.clone(),
            cell(f.module, pct(f.module), |m| m <= r.module_target),
            pct(b.and_then(|b| b.module)),
            pct(lk.and_then(|l| l.module)),
            cell(f.path, pct(f.path), |p| p >= 0.97),
            pct(b.and_then(|b| b.path)),
            pct(lk.and_then(|l| l.path)),
            cell(f.lost.map(|v| v as f64), count(f.lost), |v| {
                v <= lost_max as f64
            }),
            count(b.and_then(|b| b.lost)),
            cell(
                f.rest_scrolls.map(|v| v as f64),
                format!(
                    "{} ({:.1} px)",
                    count(f.rest_scrolls),
                    f.rest_scroll_px.unwrap_or(0.0)
                ),
                |v| v == 0.0,
            ),
            count(b.and_then(|b| b.rest_scrolls)),
            cell(f.torn_px, px(f.torn_px), |v| v < 1.0),
            cell(f.rotation, pct(f.rotation), |v| v <= 0.05),
            cell(f.zoom, pct(f.zoom), |v| v <= 0.02),
            cell(
                f.sum_error,
                f.sum_error
                    .map_or("n/a".into(), |v| format!("{:.3} %", v * 100.0)),
                |v| v <= 0.001,
            ),
            f.first_frame.map_or("n/a".into(), |(a, b)| {
                format!("{a:.2} · {b:.2}{}", mark(a <= b))
            }),
            r.similarity.as_ref().map_or("n/a".into(), |s| {
                [s.module, s.path, s.rotation, s.zoom].map(pct).join(" · ")
            }),
        ];
        md.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    md
}

fn count(v: Option<usize>) -> String {
    v.map_or("n/a".into(), |v| v.to_string())
}

fn px(v: Option<f64>) -> String {
    v.map_or("–".into(), |v| format!("{v:.1} px"))
}

/// The baseline (main's estimator before issue 12's model, commit 4787e41), committed beside
/// this file.
pub fn baseline() -> Vec<Row> {
    std::fs::read_to_string(data("stress-baseline.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<Value>(&t).ok())
        .and_then(|v| serde_json::from_value(v["rows"].clone()).ok())
        .unwrap_or_default()
}

/// The table as JSON.
pub fn to_json(rows: &[Row], zoom_rows: &[zoom::ZoomRow], sets: &[String]) -> Value {
    json!({
        "generator_version": GENERATOR_VERSION,
        "sets": sets,
        "targets": {"module": 0.01, "sum_error": 0.001, "path": 0.97, "lost": 2, "lost_plain": 0, "rest_scrolls": 0, "torn_px": 1.0, "rotation": 0.05, "zoom": 0.02, "zoom_stream": 0.02, "zoom_stray_steps": 0, "turn_scroll_px": 3.0},
        "rows": rows,
        "zoom_rows": zoom_rows,
    })
}

/// Both tables of `rows` and `zoom_rows` (the main one with `before` beside).
pub fn tables(rows: &[Row], zoom_rows: &[zoom::ZoomRow], before: &[Row]) -> String {
    let mut md = table(rows, before);
    if !zoom_rows.is_empty() {
        md.push_str("\n### The zoom gesture (issue 16)\n\n");
        md.push_str(&zoom::table(zoom_rows));
    }
    md
}

/// `cargo bench --bench accuracy -- --stress [--only KEY,KEY] [--set K=V ...] [--baseline]`:
/// prints the table; writes stress.{md,json} into `out`. `--baseline` also writes
/// data/stress-baseline.json (the "before" column).
pub fn main_stress(args: &[String], out: &Path) {
    let mut sets = Vec::new();
    let mut only = None;
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--set" if i + 1 < args.len() => {
                sets.push(args[i + 1].clone());
                i += 1;
            }
            "--only" if i + 1 < args.len() => {
                only = Some(args[i + 1].clone());
                i += 1;
            }
            _ => {}
        }
        i += 1;
    }
    if args.iter().any(|a| a == "--dark") {
        // Only the dark rest table.
        let rows = dark::run(&sets, !args.iter().any(|a| a == "--default-estimator"));
        let md = dark::table(&rows);
        dark::write(out, &rows, &md);
        println!("{md}");
        return;
    }
    let rows = run(&sets, only.as_deref());
    let zoom_rows = zoom::run(&sets, only.as_deref(), &rows);
    let md = tables(&rows, &zoom_rows, &baseline());
    write_outputs(out, &rows, &zoom_rows, &sets, &md);
    if args.iter().any(|a| a == "--baseline") {
        // Replaces the rows measured now, keeps the others.
        let mut all = baseline();
        all.retain(|b| !rows.iter().any(|r| r.key == b.key));
        all.extend(rows.iter().cloned());
        let order: Vec<&str> = conditions().iter().map(|c| c.key).collect();
        all.sort_by_key(|r| order.iter().position(|k| *k == r.key));
        std::fs::write(
            data("stress-baseline.json"),
            serde_json::to_string_pretty(&to_json(&all, &[], &sets)).unwrap() + "\n",
        )
        .unwrap();
    }
    println!("{md}");
}

/// Writes stress.md (the documentation header, then the table) and stress.json into `out`.
pub fn write_outputs(
    out: &Path,
    rows: &[Row],
    zoom_rows: &[zoom::ZoomRow],
    sets: &[String],
    md: &str,
) {
    std::fs::create_dir_all(out).unwrap();
    let doc = format!(
        "{}\n## The table\n\nGenerator version {GENERATOR_VERSION}; estimator settings: {}.\n\n{md}",
        include_str!("stress/doc.md"),
        if sets.is_empty() {
            "the defaults".to_string()
        } else {
            sets.join(" ")
        }
    );
    std::fs::write(out.join("stress.md"), doc).unwrap();
    std::fs::write(
        out.join("stress.json"),
        serde_json::to_string_pretty(&to_json(rows, zoom_rows, sets)).unwrap() + "\n",
    )
    .unwrap();
}

/// The generator's own checks, as plain functions (run by the `it` tests and by
/// `cargo test --release --bench accuracy`).
pub mod checks {
    use super::*;

    /// A still camera renders a frame that is the previous one shifted by whole pixels when
    /// the camera moves by whole pixels (no blur, no noise).
    pub fn translation_is_a_shifted_window() {
        let mut c = Condition::base("t", "t", 1);
        c.camera = Camera::new(&[(1, 3.0, 2.0)], 1.0);
        c.frames = 2;
        c.exposure = 0.0;
        c.noise = Track::constant(0.0);
        c.jpeg = 100;
        let f = render(&c);
        let w = c.width as usize;
        let mut differ = 0;
        for y in 0..c.height as usize - 2 {
            for x in 0..w - 3 {
                let (a, b) = (f[1][y * w + x], f[0][(y + 2) * w + x + 3]);
                assert!(a.abs_diff(b) <= 1, "at {x},{y}: {a} {b}");
                differ += usize::from(a != b);
            }
        }
        assert!(differ < 10, "{differ} pixels differ by one grey level");
        assert_eq!(truth(&c).motion[1], (3.0, 2.0));
    }

    /// Roll and zoom about the centre move the centre point by nothing; their truth is the
    /// angle and the scale change.
    pub fn roll_and_zoom_leave_the_centre() {
        for c in conditions()
            .into_iter()
            .filter(|c| c.key == "pure_roll" || c.key == "pure_zoom")
        {
            let t = truth(&c);
            assert!(t.motion.iter().all(|m| m.0.hypot(m.1) < 1e-9), "{}", c.key);
            let rolled: f64 = t.rotation[..=50].iter().sum();
            let grown = t.zoom[..=50].iter().fold(1.0, |p, z| p * (1.0 + z));
            if c.key == "pure_roll" {
                assert!((rolled - 10.0 * DEG).abs() < 1e-12, "{rolled}");
            } else {
                assert!((grown - 1.25).abs() < 1e-12, "{grown}");
            }
        }
    }

    /// A roll of the camera turns the content counter-clockwise on screen for a positive
    /// rotation: a bright dot right of the centre moves up.
    pub fn positive_rotation_turns_the_content_counter_clockwise() {
        let mut canvas = GrayImage {
            width: 64,
            height: 64,
            data: vec![0; 64 * 64],
        };
        canvas.data[32 * 64 + 52] = 255;
        let mut c = Condition::base("r", "r", 1);
        c.width = 64;
        c.height = 64;
        c.frames = 2;
        c.exposure = 0.0;
        c.noise = Track::constant(0.0);
        c.camera = Camera::new(&[(2, 0.0, 0.0)], 1.0);
        c.camera.angle = Track::keys(&[(0.0, 0.0), (1.0, 20.0 * DEG)]);
        let scene = Scene {
            canvas,
            origin: (32.0, 32.0),
            object: None,
        };
        let mut rng = Rng::new(1);
        let bright_row = |f: &[u8]| {
            let i = f.iter().enumerate().max_by_key(|p| p.1).unwrap().0;
            (i % 64, i / 64)
        };
        let a = bright_row(&render_frame(&c, &scene, 0, &mut rng));
        let b = bright_row(&render_frame(&c, &scene, 1, &mut rng));
        assert!(b.1 < a.1 && a.0 > 32, "{a:?} -> {b:?}");
        assert!(truth(&c).rotation[1] > 0.0);
    }

    pub fn all() -> usize {
        translation_is_a_shifted_window();
        roll_and_zoom_leave_the_centre();
        positive_rotation_turns_the_content_counter_clockwise();
        super::zoom::zoom_steps_are_set_against_the_truth();
        4
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn translation_is_a_shifted_window() {
        super::checks::translation_is_a_shifted_window();
    }

    #[test]
    fn roll_and_zoom_leave_the_centre() {
        super::checks::roll_and_zoom_leave_the_centre();
    }

    #[test]
    fn positive_rotation_turns_the_content_counter_clockwise() {
        super::checks::positive_rotation_turns_the_content_counter_clockwise();
    }

    #[test]
    fn zoom_steps_are_set_against_the_truth() {
        super::zoom::zoom_steps_are_set_against_the_truth();
    }
}
