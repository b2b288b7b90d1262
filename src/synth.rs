//! Deterministic synthetic camera clips: a window moving over a real photograph, with motion
//! blur, area sampling and sensor noise, so that the true motion of every frame is known.
//!
//! Used to make the bundled fixtures (`cargo run --example gen_fixtures`), and by tests and
//! benchmarks to make larger inputs on the fly. Only IEEE arithmetic is used (no
//! transcendental functions), so the bytes are the same on every machine.

use crate::frame::PixelFormat;
use crate::safe_write::{Options, SafeFile};
use crate::source::y4m::Y4mWriter;
use std::io::{self, BufWriter};
use std::path::Path;

/// The largest photograph file read: 64 MiB of pixels (8192 x 8192) and its header.
pub const MAX_PHOTO_BYTES: u64 = (64 << 20) + 4096;

/// An 8-bit greyscale image.
#[derive(Debug, Clone, PartialEq)]
pub struct GrayImage {
    pub width: u32,
    pub height: u32,
    pub data: Vec<u8>,
}

fn invalid(msg: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg)
}

impl GrayImage {
    /// Reads a binary PGM (P5, maxval 255) of at most [`MAX_PHOTO_BYTES`], a regular file,
    /// through the bounded reader.
    pub fn load_pgm(path: &Path) -> io::Result<GrayImage> {
        let bytes = crate::safe_read::read(path, MAX_PHOTO_BYTES, "a photograph")?;
        GrayImage::parse_pgm(&bytes, &path.display().to_string())
    }

    /// A binary 8-bit PGM held in memory; `name` names it in errors.
    pub fn parse_pgm(bytes: &[u8], name: &str) -> io::Result<GrayImage> {
        let bad = |what: &str| invalid(format!("{name}: {what}"));
        let mut fields = Vec::new();
        let mut i = 0;
        while fields.len() < 4 {
            while i < bytes.len() && bytes[i].is_ascii_whitespace() {
                i += 1;
            }
            if i < bytes.len() && bytes[i] == b'#' {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            let start = i;
            while i < bytes.len() && !bytes[i].is_ascii_whitespace() {
                i += 1;
            }
            if start == i {
                return Err(bad("truncated PGM header"));
            }
            fields.push(String::from_utf8_lossy(&bytes[start..i]).into_owned());
        }
        if fields[0] != "P5" {
            return Err(bad("not a binary PGM (P5)"));
        }
        let num = |s: &str| s.parse::<u32>().map_err(|_| bad("bad PGM header number"));
        let (width, height, maxval) = (num(&fields[1])?, num(&fields[2])?, num(&fields[3])?);
        if maxval != 255 {
            return Err(bad("only 8-bit PGM (maxval 255) is supported"));
        }
        if width == 0 || height == 0 {
            return Err(bad(&format!("the image has no pixels ({width}x{height})")));
        }
        let start = i + 1;
        let len = width as usize * height as usize;
        let data = start
            .checked_add(len)
            .and_then(|end| bytes.get(start..end))
            .ok_or_else(|| {
                bad(&format!(
                    "truncated PGM data ({width}x{height} needs {len} bytes, the file has {})",
                    bytes.len().saturating_sub(start)
                ))
            })?
            .to_vec();
        Ok(GrayImage {
            width,
            height,
            data,
        })
    }

    /// Bilinear sample at (x, y), coordinates clamped to the image.
    pub fn sample(&self, x: f64, y: f64) -> f64 {
        let maxx = f64::from(self.width - 1);
        let maxy = f64::from(self.height - 1);
        let x = x.clamp(0.0, maxx);
        let y = y.clamp(0.0, maxy);
        let x0 = x.floor();
        let y0 = y.floor();
        let fx = x - x0;
        let fy = y - y0;
        let (x0, y0) = (x0 as usize, y0 as usize);
        let x1 = (x0 + 1).min(self.width as usize - 1);
        let y1 = (y0 + 1).min(self.height as usize - 1);
        let w = self.width as usize;
        let p = |xx: usize, yy: usize| f64::from(self.data[yy * w + xx]);
        let top = p(x0, y0) + (p(x1, y0) - p(x0, y0)) * fx;
        let bottom = p(x0, y1) + (p(x1, y1) - p(x0, y1)) * fx;
        top + (bottom - top) * fy
    }

    /// A `width` x `height` image that repeats this one, mirrored at every edge so that the
    /// texture has no seams (for clips larger than the photograph).
    pub fn mirror_tiled(&self, width: u32, height: u32) -> GrayImage {
        let fold = |v: u32, n: u32| {
            let period = 2 * n;
            let m = v % period;
            if m < n { m } else { period - 1 - m }
        };
        let mut data = Vec::with_capacity(width as usize * height as usize);
        for y in 0..height {
            let sy = fold(y, self.height) as usize;
            for x in 0..width {
                let sx = fold(x, self.width) as usize;
                data.push(self.data[sy * self.width as usize + sx]);
            }
        }
        GrayImage {
            width,
            height,
            data,
        }
    }

    /// A near-uniform surface (a blank wall): a faint gradient and faint large blotches, about
    /// two grey levels in all.
    pub fn blank_wall(width: u32, height: u32, seed: u64) -> GrayImage {
        let mut rng = Rng::new(seed);
        // A coarse random grid, upsampled bilinearly: blotches about 64 pixels across.
        let gw = (width / 64 + 2) as usize;
        let gh = (height / 64 + 2) as usize;
        let grid: Vec<f64> = (0..gw * gh).map(|_| rng.uniform()).collect();
        let coarse = GrayImage {
            width: gw as u32,
            height: gh as u32,
            data: grid.iter().map(|v| (v * 255.0) as u8).collect(),
        };
        let mut data = Vec::with_capacity(width as usize * height as usize);
        for y in 0..height {
            for x in 0..width {
                let blotch = coarse.sample(f64::from(x) / 64.0, f64::from(y) / 64.0) / 255.0;
                let gradient = f64::from(x) / f64::from(width);
                let v = 120.0 + 1.0 * gradient + 1.0 * blotch;
                data.push(v.round() as u8);
            }
        }
        GrayImage {
            width,
            height,
            data,
        }
    }
}

/// xorshift64*: small, fast, deterministic.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Approximately standard normal (Irwin-Hall of four uniforms, rescaled to variance 1).
    pub fn normal(&mut self) -> f64 {
        let s = self.uniform() + self.uniform() + self.uniform() + self.uniform() - 2.0;
        s * 1.732_050_807_568_877_2
    }
}

/// How a clip is rendered.
#[derive(Debug, Clone, PartialEq)]
pub struct ClipSpec {
    /// Output frame size.
    pub width: u32,
    pub height: u32,
    /// Photo pixels per output pixel (2 renders a 2x larger region, area-averaged).
    pub zoom: f64,
    /// Top-left corner of the window on the photo, per frame, in photo pixels.
    pub path: Vec<(f64, f64)>,
    /// Positions averaged along the motion during one exposure (1 = no motion blur).
    pub blur_samples: u32,
    /// Fraction of the frame interval the shutter is open (motion blur length).
    pub exposure: f64,
    /// Standard deviation of the sensor noise, grey levels.
    pub noise_sigma: f64,
    pub seed: u64,
    pub fps: f64,
}

impl ClipSpec {
    /// True device motion of each frame in output pixels per frame: the window's displacement
    /// from the previous frame (zero for the first frame). The camera moving right gives +x.
    pub fn truth(&self) -> Vec<(f64, f64)> {
        let mut out = Vec::with_capacity(self.path.len());
        let mut prev = self.path.first().copied().unwrap_or_default();
        for &p in &self.path {
            out.push(((p.0 - prev.0) / self.zoom, (p.1 - prev.1) / self.zoom));
            prev = p;
        }
        out
    }
}

/// Renders frame `index` of `spec` over `photo` into `out` (`width * height` bytes).
pub fn render_frame(
    photo: &GrayImage,
    spec: &ClipSpec,
    index: usize,
    rng: &mut Rng,
    out: &mut [u8],
) {
    let (w, h) = (spec.width as usize, spec.height as usize);
    let cur = spec.path[index];
    let prev = if index > 0 { spec.path[index - 1] } else { cur };
    // Area sampling: ss x ss sub-samples per output pixel, spread over `zoom` photo pixels.
    let ss = (spec.zoom.ceil() as usize).max(1);
    let blur = spec.blur_samples.max(1) as usize;
    let norm = 1.0 / (ss * ss * blur) as f64;
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for b in 0..blur {
                // Shutter open over the last `exposure` of the frame interval, ending at `cur`.
                let f = if blur == 1 {
                    1.0
                } else {
                    1.0 - spec.exposure * (1.0 - b as f64 / (blur - 1) as f64)
                };
                let ox = prev.0 + (cur.0 - prev.0) * f;
                let oy = prev.1 + (cur.1 - prev.1) * f;
                for sy in 0..ss {
                    for sx in 0..ss {
                        let px = ox + (x as f64 + (sx as f64 + 0.5) / ss as f64) * spec.zoom - 0.5;
                        let py = oy + (y as f64 + (sy as f64 + 0.5) / ss as f64) * spec.zoom - 0.5;
                        acc += photo.sample(px, py);
                    }
                }
            }
            let v = acc * norm + spec.noise_sigma * rng.normal();
            out[y * w + x] = v.round().clamp(0.0, 255.0) as u8;
        }
    }
}

/// Renders the whole clip as a `.y4m` file; returns the true motion per frame.
pub fn write_clip(
    photo: &GrayImage,
    spec: &ClipSpec,
    pixel_format: PixelFormat,
    path: &Path,
) -> io::Result<Vec<(f64, f64)>> {
    let file = BufWriter::new(create(path)?);
    let mut writer = Y4mWriter::new(file, spec.width, spec.height, spec.fps, pixel_format)?;
    let mut rng = Rng::new(spec.seed);
    let mut luma = vec![0u8; spec.width as usize * spec.height as usize];
    for i in 0..spec.path.len() {
        render_frame(photo, spec, i, &mut rng, &mut luma);
        writer.write_luma(&luma)?;
    }
    commit(writer.finish()?)?;
    Ok(spec.truth())
}

/// A path that rests, then moves at `speed` photo pixels per frame along each of `legs`
/// (dx, dy in frames: the sign gives the direction), then rests again.
pub fn path_with_legs(
    start: (f64, f64),
    speed: f64,
    legs: &[(i32, i32)],
    rest: usize,
) -> Vec<(f64, f64)> {
    let mut p = start;
    let mut path = vec![p; rest + 1];
    for &(lx, ly) in legs {
        let frames = lx.unsigned_abs().max(ly.unsigned_abs());
        let step = (
            f64::from(lx.signum()) * speed * f64::from(u32::from(lx != 0)),
            f64::from(ly.signum()) * speed * f64::from(u32::from(ly != 0)),
        );
        for _ in 0..frames {
            p = (p.0 + step.0, p.1 + step.1);
            path.push(p);
        }
    }
    path.extend(std::iter::repeat_n(p, rest));
    path
}

/// The bundled fixtures: name, photo (None for the blank wall), spec, pixel format.
pub fn fixture_specs() -> Vec<(&'static str, Option<&'static str>, ClipSpec, PixelFormat)> {
    let base = ClipSpec {
        width: 160,
        height: 120,
        zoom: 2.0,
        path: Vec::new(),
        blur_samples: 4,
        exposure: 0.5,
        noise_sigma: 2.0,
        seed: 1,
        fps: 30.0,
    };
    vec![
        (
            // Right, down, left, up: a closed rectangle at 2.5 px/frame, with rests.
            "rectangle",
            Some("coffee.pgm"),
            ClipSpec {
                path: path_with_legs(
                    (60.0, 40.0),
                    5.0,
                    &[(15, 0), (0, 12), (-15, 0), (0, -12)],
                    5,
                ),
                seed: 11,
                ..base.clone()
            },
            PixelFormat::Gray,
        ),
        (
            // The camera held still: noise only.
            "rest",
            Some("chelsea.pgm"),
            ClipSpec {
                path: vec![(60.0, 30.0); 24],
                seed: 12,
                ..base.clone()
            },
            PixelFormat::Yuv420p,
        ),
        (
            // A blank wall while the camera moves right: nothing can be measured.
            "uniform",
            None,
            ClipSpec {
                path: path_with_legs((20.0, 20.0), 3.0, &[(22, 0)], 0),
                seed: 13,
                ..base
            },
            PixelFormat::Gray,
        ),
    ]
}

/// Writes every bundled fixture (`NAME.y4m` and `NAME.truth.json`) into `out_dir`, reading
/// photos from `photo_dir`.
pub fn write_fixtures(photo_dir: &Path, out_dir: &Path) -> io::Result<()> {
    for (name, photo, spec, format) in fixture_specs() {
        let image = match photo {
            Some(p) => GrayImage::load_pgm(&photo_dir.join(p))?,
            None => GrayImage::blank_wall(400, 300, spec.seed),
        };
        let truth = write_clip(&image, &spec, format, &out_dir.join(format!("{name}.y4m")))?;
        let json = serde_json::json!({
            "clip": format!("{name}.y4m"),
            "photo": photo,
            "fps": spec.fps,
            "zoom": spec.zoom,
            "noise_sigma": spec.noise_sigma,
            "motion": truth.iter().map(|(x, y)| [*x, *y]).collect::<Vec<_>>(),
        });
        let text = serde_json::to_string_pretty(&json)? + "\n";
        crate::safe_write::write(
            &out_dir.join(format!("{name}.truth.json")),
            text.as_bytes(),
            Options::replace(0o644),
        )
        .map_err(io::Error::other)?;
    }
    Ok(())
}

/// Renders the view of `photo` a camera held above `centre` (photo pixels) sees at `scale`
/// (content magnification about the frame centre; 1: one photo pixel per output pixel) into
/// `out` (`width * height` bytes): the frames of a clip approaching the surface.
pub fn render_scaled(
    photo: &GrayImage,
    (width, height): (u32, u32),
    centre: (f64, f64),
    scale: f64,
    out: &mut [u8],
) {
    let (cx, cy) = (f64::from(width - 1) / 2.0, f64::from(height - 1) / 2.0);
    for y in 0..height {
        for x in 0..width {
            let (u, v) = ((f64::from(x) - cx) / scale, (f64::from(y) - cy) / scale);
            let g = photo.sample(centre.0 + u, centre.1 + v);
            out[(y * width + x) as usize] = g.round().clamp(0.0, 255.0) as u8;
        }
    }
}

/// Writes a mono `.y4m` clip of `photo` seen from `centres` at `scales` (one frame each, see
/// [`render_scaled`]) at `fps`.
pub fn write_scaled_clip(
    photo: &GrayImage,
    size: (u32, u32),
    fps: f64,
    views: &[((f64, f64), f64)],
    path: &Path,
) -> io::Result<()> {
    let file = BufWriter::new(create(path)?);
    let mut writer = Y4mWriter::new(file, size.0, size.1, fps, PixelFormat::Gray)?;
    let mut luma = vec![0u8; size.0 as usize * size.1 as usize];
    for &(centre, scale) in views {
        render_scaled(photo, size, centre, scale, &mut luma);
        writer.write_luma(&luma)?;
    }
    commit(writer.finish()?)
}

/// A clip file through the safe writer (an existing file or link there is replaced).
fn create(path: &Path) -> io::Result<SafeFile> {
    SafeFile::create(path, Options::replace(0o644)).map_err(io::Error::other)
}

/// The clip written whole, in its place.
fn commit(file: BufWriter<SafeFile>) -> io::Result<()> {
    let file = file.into_inner().map_err(|e| e.into_error())?;
    file.commit().map_err(io::Error::other)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_is_the_window_displacement() {
        let spec = ClipSpec {
            width: 16,
            height: 16,
            zoom: 2.0,
            path: path_with_legs((0.0, 0.0), 4.0, &[(2, 0), (0, -1)], 1),
            blur_samples: 1,
            exposure: 0.0,
            noise_sigma: 0.0,
            seed: 0,
            fps: 30.0,
        };
        assert_eq!(
            spec.truth(),
            vec![
                (0.0, 0.0),
                (0.0, 0.0),
                (2.0, 0.0),
                (2.0, 0.0),
                (0.0, -2.0),
                (0.0, 0.0)
            ]
        );
    }

    #[test]
    fn noise_has_unit_variance() {
        let mut rng = Rng::new(5);
        let n = 20000;
        let xs: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }

    #[test]
    fn bilinear_sampling_interpolates() {
        let img = GrayImage {
            width: 2,
            height: 2,
            data: vec![0, 100, 100, 200],
        };
        assert_eq!(img.sample(0.5, 0.5), 100.0);
        assert_eq!(img.sample(1.0, 0.0), 100.0);
        assert_eq!(img.sample(-3.0, 9.0), 100.0);
    }

    #[test]
    fn mirror_tiling_reflects_at_the_edges() {
        let img = GrayImage {
            width: 2,
            height: 1,
            data: vec![1, 2],
        };
        let big = img.mirror_tiled(7, 2);
        assert_eq!(big.data, vec![1, 2, 2, 1, 1, 2, 2, 1, 2, 2, 1, 1, 2, 2]);
    }

    #[test]
    fn the_blank_wall_is_nearly_flat() {
        let wall = GrayImage::blank_wall(200, 100, 3);
        let (lo, hi) = wall
            .data
            .iter()
            .fold((255u8, 0u8), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        assert!(hi - lo <= 2, "{lo}..{hi}");
    }
}
