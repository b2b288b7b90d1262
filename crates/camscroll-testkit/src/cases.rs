//! The accuracy benchmark's cases and indexes, shared by `benches/accuracy.rs` (the full
//! benchmark) and `tests/it/accuracy.rs` (a reduced run with asserted targets).
//!
//! - The rendered scene: data/scene/room.pov rendered by data/render.sh (POV-Ray), the camera
//!   on a closed rectangle, pure translation. The expected image motion is the background
//!   wall's: f * T / Z_wall, with f = (W / 2) / tan(30 deg) the focal length in pixels (the
//!   scene's 60 deg horizontal field of view), T the camera's step and Z_wall = 6. Nearer
//!   surfaces (floor, cube, sphere) move faster: that parallax is what a robust estimator must
//!   ignore.
//! - Planar cases with exact truth: a window moving over a photograph (motion blur, sensor
//!   noise, JPEG compression, pauses at rest).
//! - A near-uniform surface: a blank wall while the camera moves.

use crate::support::{TestSettings, angle_diff, data, replay_messages};
use camscroll::frame::PixelFormat;
use camscroll::source::y4m::Y4mWriter;
use camscroll::synth::{self, ClipSpec, GrayImage, Rng};
use std::collections::HashSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The scene's constants (data/scene/room.pov).
pub const SCENE_SPEED: f64 = 0.0433;
pub const WALL_Z: f64 = 6.0;
pub const HALF_FOV_TAN: f64 = 0.577_350_269_189_625_8; // tan(30 deg)

/// Camera position (world units) of frame `n` on the rectangle of `leg` frames per side.
pub fn scene_position(n: usize, leg: usize) -> (f64, f64) {
    let side = n / leg;
    let t = (n - side * leg) as f64 * SCENE_SPEED;
    let d = leg as f64 * SCENE_SPEED;
    match side {
        0 => (t, 0.0),
        1 => (d, -t),
        2 => (d - t, -d),
        _ => (0.0, -d + t),
    }
}

/// True image motion of the wall per kept frame, for frames 0, s, 2s, ... of a `frames`-long
/// render at `width` pixels: x right, y down (device-motion convention: camera right gives +x).
pub fn scene_truth(frames: usize, s: usize, width: u32) -> Vec<(f64, f64)> {
    let leg = frames / 4;
    let f = f64::from(width) / 2.0 / HALF_FOV_TAN;
    let kept: Vec<usize> = (0..frames).step_by(s).collect();
    let mut out = vec![(0.0, 0.0)];
    for w in kept.windows(2) {
        let (a, b) = (scene_position(w[0], leg), scene_position(w[1], leg));
        out.push(((b.0 - a.0) * f / WALL_Z, -(b.1 - a.1) * f / WALL_Z));
    }
    out
}

/// Reads a binary PPM (P6, 8-bit) as BT.601 luma.
pub fn read_ppm_luma(path: &Path) -> (u32, u32, Vec<u8>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut fields = Vec::new();
    let mut i = 0;
    while fields.len() < 4 {
        while bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        if bytes[i] == b'#' {
            while bytes[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        let start = i;
        while !bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        fields.push(String::from_utf8_lossy(&bytes[start..i]).into_owned());
    }
    assert_eq!(fields[0], "P6", "{}: not a binary PPM", path.display());
    let (w, h): (u32, u32) = (fields[1].parse().unwrap(), fields[2].parse().unwrap());
    let data = &bytes[i + 1..i + 1 + 3 * w as usize * h as usize];
    let luma = data
        .chunks_exact(3)
        .map(|p| {
            let y = 0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2]);
            y.round().clamp(0.0, 255.0) as u8
        })
        .collect();
    (w, h, luma)
}

/// Renders the scene (variant 0: the benchmark; 1: the check scene) at `width` x `height`
/// (`frames` frames) into `cache`, once; returns the luma frames.
pub fn render_scene(
    cache: &Path,
    width: u32,
    height: u32,
    frames: usize,
    variant: u32,
) -> Vec<Vec<u8>> {
    let dir = cache.join(format!("scene{variant}-{width}x{height}-{frames}"));
    let done = dir.join("done");
    if !done.exists() {
        let _ = std::fs::remove_dir_all(&dir);
        let status = Command::new(data("render.sh"))
            .args([width.to_string(), height.to_string()])
            .arg(&dir)
            .arg(frames.to_string())
            .arg(variant.to_string())
            .status()
            .expect("crates/camscroll-testkit/data/render.sh runs");
        assert!(status.success(), "rendering the scene failed");
        std::fs::write(&done, b"").unwrap();
    }
    let mut files: Vec<(usize, PathBuf)> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let p = e.ok()?.path();
            let n = p.file_stem()?.to_str()?.strip_prefix('f')?.parse().ok()?;
            (p.extension()? == "ppm").then_some((n, p))
        })
        .collect();
    files.sort();
    assert_eq!(
        files.len(),
        frames,
        "{}: expected {frames} frames",
        dir.display()
    );
    files.iter().map(|(_, p)| read_ppm_luma(p).2).collect()
}

/// Resizes a luma plane to `dw` x `dh` as a smaller sensor seeing the same view would: an
/// anti-aliasing Gaussian (sigma 0.5 source pixels per unit of the scale factor), then bilinear
/// sampling at the output pixel centres. Unlike fractional box averaging, this responds the
/// same way whatever the sub-pixel phase of the content, so motion stays smooth.
pub fn resize_area(src: &[u8], w: u32, h: u32, dw: u32, dh: u32) -> Vec<u8> {
    let (wu, hu) = (w as usize, h as usize);
    let scale = f64::from(w) / f64::from(dw);
    let sigma = 0.5 * scale;
    let radius = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> = (-radius..=radius)
        .map(|k| (-(k * k) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let norm: f64 = kernel.iter().sum();
    let blur = |get: &dyn Fn(isize) -> f64, n: usize, i: usize| -> f64 {
        let mut acc = 0.0;
        for (t, kv) in kernel.iter().enumerate() {
            let j = (i as isize + t as isize - radius).clamp(0, n as isize - 1);
            acc += kv * get(j);
        }
        acc / norm
    };
    let mut tmp = vec![0.0; wu * hu];
    for y in 0..hu {
        for x in 0..wu {
            tmp[y * wu + x] = blur(&|j| f64::from(src[y * wu + j as usize]), wu, x);
        }
    }
    let mut smooth = vec![0.0; wu * hu];
    for y in 0..hu {
        for x in 0..wu {
            smooth[y * wu + x] = blur(&|j| tmp[j as usize * wu + x], hu, y);
        }
    }
    let sample = |x: f64, y: f64| {
        let x = x.clamp(0.0, (wu - 1) as f64);
        let y = y.clamp(0.0, (hu - 1) as f64);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(wu - 1), (y0 + 1).min(hu - 1));
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let p = |xx: usize, yy: usize| smooth[yy * wu + xx];
        let top = p(x0, y0) + (p(x1, y0) - p(x0, y0)) * fx;
        let bottom = p(x0, y1) + (p(x1, y1) - p(x0, y1)) * fx;
        top + (bottom - top) * fy
    };
    let sy = f64::from(h) / f64::from(dh);
    let mut out = Vec::with_capacity(dw as usize * dh as usize);
    for oy in 0..dh {
        for ox in 0..dw {
            let x = (f64::from(ox) + 0.5) * scale - 0.5;
            let y = (f64::from(oy) + 0.5) * sy - 0.5;
            out.push(sample(x, y).round().clamp(0.0, 255.0) as u8);
        }
    }
    out
}

/// Writes luma frames as a mono .y4m.
pub fn write_y4m(path: &Path, width: u32, height: u32, frames: &[&[u8]]) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = Y4mWriter::new(file, width, height, 30.0, PixelFormat::Gray).unwrap();
    for f in frames {
        w.write_luma(f).unwrap();
    }
    w.finish().unwrap().flush().unwrap();
}

/// What the production pipeline reported for one clip.
#[derive(Debug, Clone, Default)]
pub struct Measured {
    /// Device motion per frame.
    pub motion: Vec<(f64, f64)>,
    /// Frames reported `lost`.
    pub lost: HashSet<usize>,
    /// Frames that emitted a scroll event.
    pub scrolls: HashSet<usize>,
}

/// Replays `clip` through the production pipeline (camscroll::daemon::replay), with the
/// auto-pause off: the benchmark reports the estimator's own `lost` verdicts (with it on, a
/// blank wall is `lost` for a second, then `auto_paused`).
pub fn measure(clip: &Path, sets: &[String]) -> Measured {
    let settings = TestSettings::replay(clip)
        .set(&["scroll.auto_pause.enabled=false"])
        .set(sets)
        .build();
    let mut m = Measured::default();
    for v in replay_messages(&settings) {
        let seq = v["seq"].as_u64().unwrap_or(0) as usize;
        match v["type"].as_str() {
            Some("motion") => {
                m.motion
                    .push((v["vx"].as_f64().unwrap(), v["vy"].as_f64().unwrap()));
                if v["state"] == "lost" {
                    m.lost.insert(seq);
                }
            }
            Some("scroll") => {
                m.scrolls.insert(seq);
            }
            _ => {}
        }
    }
    m
}

/// The paper's indexes and ours for one clip.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Indexes {
    /// Mean relative error of |v| against the expected module (steady moving steps).
    pub module: f64,
    /// Mean absolute direction error, radians (steady moving steps).
    pub direction: f64,
    /// End-point error of the integrated path over the path length.
    pub drift: f64,
    /// Mean |v| on steps at rest (None when the clip never rests).
    pub jitter_at_rest: Option<f64>,
    /// Scroll events emitted on steps at rest, once the camera has stood still for
    /// [`SETTLE`] frames (before that, the smoothing's tail of the last move may still scroll).
    pub scrolls_at_rest: usize,
    /// Mean number of frames that still scrolled after the camera stopped (the smoothing's
    /// lag; None when the clip never stops).
    pub scroll_after_stop: Option<f64>,
    /// Steps used for module and direction; steps left out because the motion changed across
    /// them (a start, stop or corner of the path).
    pub steps_used: usize,
    pub steps_left_out: usize,
    /// Frames reported lost.
    pub lost: usize,
    /// Mean absolute error |v - truth| over steady moving steps, pixels per frame.
    pub abs_error: f64,
}

/// Frames (0.2 s at 30 fps) after a stop before a scroll counts as a scroll at rest.
pub const SETTLE: usize = 6;

pub fn indexes(m: &Measured, truth: &[(f64, f64)]) -> Indexes {
    assert_eq!(m.motion.len(), truth.len(), "one motion per frame");
    let mut ix = Indexes {
        lost: m.lost.len(),
        ..Indexes::default()
    };
    // How long the camera has stood still at each frame.
    let still: Vec<usize> = truth
        .iter()
        .scan(0usize, |run, t| {
            *run = if t.0 == 0.0 && t.1 == 0.0 {
                *run + 1
            } else {
                0
            };
            Some(*run)
        })
        .collect();
    // Per stop (a moving frame followed by a still one): how many frames still scrolled.
    let tails: Vec<usize> = (1..truth.len())
        .filter(|&k| still[k] == 1 && k >= 1 && still[k - 1] == 0)
        .map(|k| {
            (k..truth.len())
                .take_while(|j| still[*j] > 0 && m.scrolls.contains(j))
                .count()
        })
        .collect();
    ix.scroll_after_stop =
        (!tails.is_empty()).then(|| tails.iter().sum::<usize>() as f64 / tails.len() as f64);
    let (mut rest_sum, mut rest_n) = (0.0, 0usize);
    for k in 1..truth.len() {
        let (tx, ty) = truth[k];
        let (vx, vy) = m.motion[k];
        let (px, py) = truth[k - 1];
        if (tx - px).abs() > 1e-9 * (1.0 + tx.abs()) || (ty - py).abs() > 1e-9 * (1.0 + ty.abs()) {
            ix.steps_left_out += 1;
            continue;
        }
        if tx == 0.0 && ty == 0.0 {
            rest_sum += vx.hypot(vy);
            rest_n += 1;
            ix.scrolls_at_rest += usize::from(still[k] > SETTLE && m.scrolls.contains(&k));
            continue;
        }
        let t_mod = tx.hypot(ty);
        ix.module += (vx.hypot(vy) - t_mod).abs() / t_mod;
        ix.direction += angle_diff(vy.atan2(vx), ty.atan2(tx));
        ix.abs_error += (vx - tx).hypot(vy - ty);
        ix.steps_used += 1;
    }
    let n = ix.steps_used.max(1) as f64;
    ix.module /= n;
    ix.direction /= n;
    ix.abs_error /= n;
    ix.jitter_at_rest = (rest_n > 0).then(|| rest_sum / rest_n as f64);
    let sum = |v: &[(f64, f64)]| v.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mx, my) = sum(&m.motion);
    let (tx, ty) = sum(truth);
    let length: f64 = truth.iter().map(|p| p.0.hypot(p.1)).sum();
    ix.drift = (mx - tx).hypot(my - ty) / length.max(1e-9);
    ix
}

/// Integrated path (x, y per frame) of per-frame motions.
pub fn integrate(v: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut p = (0.0, 0.0);
    v.iter()
        .map(|d| {
            p = (p.0 + d.0, p.1 + d.1);
            p
        })
        .collect()
}

/// A planar case: a window over a photograph on a closed rectangle with pauses.
pub struct Planar {
    pub width: u32,
    pub height: u32,
    /// Frames per side and pixels per frame.
    pub leg: i32,
    pub speed: f64,
    /// JPEG quality each frame goes through (as from an MJPEG webcam).
    pub jpeg_quality: u8,
    pub seed: u64,
}

/// Renders `case` over `photo` into `out` (motion blur, noise, JPEG); returns the true motion.
pub fn planar_clip(photo: &GrayImage, out: &Path, case: &Planar) -> Vec<(f64, f64)> {
    let Planar {
        width,
        height,
        leg,
        speed,
        jpeg_quality,
        seed,
    } = *case;
    let legs = [(leg, 0), (0, leg), (-leg, 0), (0, -leg)];
    // Pauses: at the start, after each side, at the end.
    let mut path = vec![(16.0, 16.0); 6];
    let mut p = (16.0, 16.0);
    for (lx, ly) in legs {
        for _ in 0..leg.abs() {
            p = (
                p.0 + f64::from(lx.signum()) * speed,
                p.1 + f64::from(ly.signum()) * speed,
            );
            path.push(p);
        }
        path.extend(std::iter::repeat_n(p, 4));
    }
    let spec = ClipSpec {
        width,
        height,
        zoom: 1.0,
        path,
        blur_samples: 4,
        exposure: 0.5,
        noise_sigma: 2.0,
        seed,
        fps: 30.0,
    };
    let mut rng = Rng::new(seed);
    let mut luma = vec![0u8; width as usize * height as usize];
    let mut frames = Vec::new();
    for i in 0..spec.path.len() {
        synth::render_frame(photo, &spec, i, &mut rng, &mut luma);
        frames.push(jpeg_round_trip(&luma, width, height, jpeg_quality));
    }
    let refs: Vec<&[u8]> = frames.iter().map(Vec::as_slice).collect();
    write_y4m(out, width, height, &refs);
    spec.truth()
}

/// Compresses and decompresses a luma plane as a webcam's MJPEG would.
pub fn jpeg_round_trip(luma: &[u8], width: u32, height: u32, quality: u8) -> Vec<u8> {
    let mut bytes = Vec::new();
    jpeg_encoder::Encoder::new(&mut bytes, quality)
        .encode(
            luma,
            width as u16,
            height as u16,
            jpeg_encoder::ColorType::Luma,
        )
        .unwrap();
    let mut decoder = jpeg_decoder::Decoder::new(bytes.as_slice());
    let pixels = decoder.decode().unwrap();
    assert_eq!(pixels.len(), luma.len());
    pixels
}

/// A blank wall while the camera moves right at `speed` px/frame.
pub fn uniform_clip(
    out: &Path,
    width: u32,
    height: u32,
    frames: usize,
    speed: f64,
) -> Vec<(f64, f64)> {
    let wall = GrayImage::blank_wall(width + (frames as f64 * speed) as u32 + 32, height + 32, 7);
    let spec = ClipSpec {
        width,
        height,
        zoom: 1.0,
        path: (0..frames).map(|i| (8.0 + i as f64 * speed, 8.0)).collect(),
        blur_samples: 4,
        exposure: 0.5,
        noise_sigma: 2.0,
        seed: 5,
        fps: 30.0,
    };
    synth::write_clip(&wall, &spec, PixelFormat::Gray, out).unwrap()
}
