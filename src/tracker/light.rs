//! Light handling before tracking (issue 12).
//!
//! **Debanding** (`deband`, off by default; 0.1 is the measured setting): rolling flicker bands are a row gain that differs
//! between two frames (the bands roll), which biases LK. Each row of the tracking image is
//! scaled so that its mean matches the previous tracking image's at the row its content came
//! from (the predicted vertical motion, refined by registering the two row-mean profiles);
//! the ratio is smoothed over the rows, so content does not leak into it. It applies only
//! while the smoothed ratio varies by at least `deband` (RMS, relative) on two frames in a
//! row: a frame without bands is tracked as it came. The two images LK compares then differ
//! by the motion alone: the bands move with the content. Measured on the stress clips
//! (docs/bench/stress.md): flicker 1.39 % -> 1.22 % module error, which is the clip's floor
//! (its 30 ms rolling readout makes the image motion of a vertical pan 1-2 % shorter than the
//! camera's: the exact image motion scores 1.21 %); every other clip is untouched. Not the
//! default yet: with the cleaner fit, the rolling readout's stretch at the start of a vertical
//! move reads as a 0.9 % zoom with a low spread, and the zoom gesture makes one step of it.
//!
//! **Normalisation** (`normalise_sigma`, off by default): the tracking image is the frame
//! divided by its row means (smoothed over the rows by a Gaussian of `normalise_sigma` rows),
//! so that a global gain, an exposure step or flicker bands leave it nearly unchanged. It
//! divides out the content's own row structure too, which does not move with the content:
//! flicker 1.8 % -> 1.2 % module error, but low light 1.4 % -> 1.7 %, and vertical pans under
//! it read 1.5 % short.

use super::{TrackerError, cv};
use opencv::core::{self, Mat, Size, ToInputArray};
use opencv::imgproc;
use opencv::prelude::*;

/// The normalised image's grey level for a pixel at its row's mean.
const LEVEL: f64 = 96.0;

/// The Gaussian (sigma, rows) that smooths the row-gain ratio: the bands of a 100 Hz flicker
/// read out in 30 ms are 80 rows of 240 apart (sigma 8 keeps 82 % of them); a ratio whose
/// content rows are misaligned (a move starting under a rolling readout) is noise on a
/// shorter scale. Measured on the flicker clip, module error / the largest smoothed zoom rate
/// (at the start of a vertical move; the zoom gesture starts at 0.45 %): sigma 2 1.23 % /
/// -, 4 1.22 % / 0.46 % (one zoom step), 6 1.22 % / 0.41 %, 8 1.20 % / 0.32 %, 12 - / 0.32 %.
const DEBAND_SIGMA: f64 = 8.0;
/// Each frame, the correction lets this share of the accumulated row gain go, so that the
/// tracking images return to the frames as they came (measured: 0 and 0.2 give the same
/// module error on the flicker clip, 1.23 %).
const DEBAND_LEAK: f32 = 0.05;
/// Frames in a row whose row gain must vary by `deband` before the correction applies: one
/// frame of a fast vertical move can (measured on the fast-motion clip: 0.05 fired there).
const DEBAND_RUN: u32 = 2;
/// The registration of the row means searches this many rows either side of the prediction,
/// in steps of this many.
const REGISTER_RANGE: f64 = 4.0;
const REGISTER_STEP: f64 = 0.5;
/// The correction's range per row.
const DEBAND_GAIN: (f32, f32) = (0.5, 2.0);

/// The light handling of the tracking image: debanding, then normalisation.
pub(super) struct Light {
    deband: Deband,
    normalise: Normalise,
}

impl Light {
    pub(super) fn new() -> Light {
        Light {
            deband: Deband::default(),
            normalise: Normalise::new(),
        }
    }

    /// Forgets the previous frame.
    pub(super) fn reset(&mut self) {
        self.deband.raw.clear();
        self.deband.built.clear();
        self.deband.run = 0;
    }

    /// The tracking image of `image` (8-bit grey), or `None` to track `image` itself. `dy`: the
    /// predicted vertical image motion from the previous frame (tracking pixels).
    pub(super) fn apply<'a, I: MatTraitConst + ToInputArray>(
        &'a mut self,
        image: &'a I,
        (sigma, deband_at): (f64, f64),
        dy: f64,
    ) -> Result<Option<&'a Mat>, TrackerError> {
        let Light { deband, normalise } = self;
        let mut cur: Option<&Mat> = None;
        if deband_at > 0.0 {
            cur = deband.apply(image, dy, deband_at)?;
        }
        if sigma > 0.0 {
            cur = Some(match cur {
                Some(m) => normalise.apply(m, sigma)?,
                None => normalise.apply(image, sigma)?,
            });
        }
        Ok(cur)
    }
}

/// Rolling flicker bands removed as a row gain relative to the previous tracking image.
#[derive(Default)]
struct Deband {
    /// Row means of the previous frame, as it came (`raw`) and as it was tracked (`built`,
    /// after its correction).
    raw: Vec<f32>,
    built: Vec<f32>,
    rows: Vec<f32>,
    scratch: Scratch,
    /// Frames in a row whose raw ratio showed bands.
    run: u32,
    out: Mat,
}

impl Deband {
    fn apply(
        &mut self,
        image: &(impl MatTraitConst + ToInputArray),
        dy: f64,
        threshold: f64,
    ) -> Result<Option<&Mat>, TrackerError> {
        let (w, h) = (image.cols() as usize, image.rows() as usize);
        if !image.is_continuous() || w == 0 || h < 8 {
            return Ok(None);
        }
        let data = image.data_bytes().map_err(cv("light: data"))?;
        self.rows.clear();
        for row in data.chunks_exact(w).take(h) {
            let sum: u32 = row.iter().map(|&p| u32::from(p)).sum();
            self.rows.push(sum as f32 / w as f32);
        }
        let fresh = self.raw.len() != h || !dy.is_finite();
        let banded = !fresh && {
            let rms = ratio_rms(&self.rows, &self.raw, dy, &mut self.scratch);
            rms.is_some_and(|r| f64::from(r) >= threshold)
        };
        self.run = if banded { self.run + 1 } else { 0 };
        std::mem::swap(&mut self.raw, &mut self.rows);
        // self.raw: this frame's row means now; self.rows: the previous frame's (unused).
        if self.run < DEBAND_RUN || self.built.len() != h {
            self.built.clone_from(&self.raw);
            return Ok(None);
        }
        let registered = register(&self.raw, &self.built, dy, &mut self.scratch);
        let gain = ratio(&self.raw, &self.built, registered, &mut self.scratch);
        let Some(mean) = gain else {
            self.built.clone_from(&self.raw);
            return Ok(None);
        };
        ensure_like(&mut self.out, image)?;
        let out = self.out.data_bytes_mut().map_err(cv("light: data"))?;
        let keep = 1.0 - DEBAND_LEAK;
        for y in 0..h {
            let f = (mean / self.scratch.smooth[y]).powf(keep);
            let f = f.clamp(DEBAND_GAIN.0, DEBAND_GAIN.1);
            let (src, dst) = (&data[y * w..(y + 1) * w], &mut out[y * w..(y + 1) * w]);
            for (d, &s) in dst.iter_mut().zip(src) {
                *d = (f32::from(s) * f + 0.5).min(255.0) as u8;
            }
            self.built[y] = self.raw[y] * f;
        }
        Ok(Some(&self.out))
    }
}

/// The ratio's buffers.
#[derive(Default)]
struct Scratch {
    ratio: Vec<f32>,
    smooth: Vec<f32>,
    kernel: Vec<f32>,
}

/// How far the content of the rows moved from `prev` to `cur`, within
/// [`REGISTER_RANGE`] rows of the prediction `dy`: the shift whose row-mean ratio is
/// smoothest (bands are smooth over the rows; misaligned content is not).
fn register(cur: &[f32], prev: &[f32], dy: f64, d: &mut Scratch) -> f64 {
    let h = cur.len();
    let last = (h - 1) as f64;
    let mut best = (f64::INFINITY, dy);
    let steps = (REGISTER_RANGE / REGISTER_STEP).round() as i32;
    for i in -steps..=steps {
        let shift = dy + f64::from(i) * REGISTER_STEP;
        d.ratio.clear();
        for (y, &c) in cur.iter().enumerate() {
            let s = y as f64 - shift;
            if (0.0..=last).contains(&s) {
                let (i, f) = (s.floor() as usize, (s - s.floor()) as f32);
                let p = prev[i] * (1.0 - f) + prev[(i + 1).min(h - 1)] * f;
                d.ratio.push((c + 1.0) / (p + 1.0));
            }
        }
        let n = d.ratio.len();
        if n < h / 2 {
            continue;
        }
        let rough: f64 = (2..n - 2)
            .map(|y| {
                let r = &d.ratio;
                f64::from(r[y] - 0.5 * (r[y - 2] + r[y + 2])).powi(2)
            })
            .sum::<f64>()
            / (n - 4) as f64;
        if rough < best.0 {
            best = (rough, shift);
        }
    }
    best.1
}

/// Fills `d.smooth` with the smoothed ratio of `cur`'s row means to `prev`'s at the row each
/// row's content came from (`dy` rows above); rows whose content was not in `prev` take the
/// nearest valid ratio. Returns the mean ratio, or `None` when too few rows are valid.
fn ratio(cur: &[f32], prev: &[f32], dy: f64, d: &mut Scratch) -> Option<f32> {
    let h = cur.len();
    let last = (h - 1) as f64;
    d.ratio.clear();
    let (mut first, mut end) = (None, 0);
    for (y, &c) in cur.iter().enumerate() {
        let s = y as f64 - dy;
        if (0.0..=last).contains(&s) {
            let (i, f) = (s.floor() as usize, (s - s.floor()) as f32);
            let j = (i + 1).min(h - 1);
            let p = prev[i] * (1.0 - f) + prev[j] * f;
            d.ratio.push((c + 1.0) / (p + 1.0));
            first.get_or_insert(y);
            end = y + 1;
        } else {
            d.ratio.push(f32::NAN);
        }
    }
    let first = first?;
    if end - first < h / 2 {
        return None;
    }
    let (a, b) = (d.ratio[first], d.ratio[end - 1]);
    for (y, q) in d.ratio.iter_mut().enumerate() {
        if q.is_nan() {
            *q = if y < first { a } else { b };
        }
    }
    smooth(&d.ratio, &mut d.smooth, &mut d.kernel, DEBAND_SIGMA);
    let n = (end - first) as f32;
    Some(d.smooth[first..end].iter().sum::<f32>() / n)
}

/// The RMS relative deviation of the smoothed ratio (see [`ratio`]) from its mean over the
/// valid rows: how much the row gain differs between the two frames beyond a global gain.
fn ratio_rms(cur: &[f32], prev: &[f32], dy: f64, d: &mut Scratch) -> Option<f32> {
    let mean = ratio(cur, prev, dy, d)?;
    let lo = (dy.max(0.0).ceil() as usize).min(cur.len());
    let hi = cur.len() - ((-dy).max(0.0).ceil() as usize).min(cur.len() - lo);
    let n = (hi - lo).max(1) as f32;
    let sum: f32 = d.smooth[lo..hi]
        .iter()
        .map(|q| (q / mean - 1.0).powi(2))
        .sum();
    Some((sum / n).sqrt())
}

fn ensure_like(out: &mut Mat, like: &impl MatTraitConst) -> Result<(), TrackerError> {
    if out.size().ok() != like.size().ok() || out.typ() != like.typ() {
        *out = Mat::new_rows_cols_with_default(
            like.rows(),
            like.cols(),
            like.typ(),
            core::Scalar::all(0.0),
        )
        .map_err(cv("light: alloc"))?;
    }
    Ok(())
}

/// `out` = `v` smoothed by a Gaussian of `sigma` samples (edges clamped).
fn smooth(v: &[f32], out: &mut Vec<f32>, kernel: &mut Vec<f32>, sigma: f64) {
    let r = (3.0 * sigma).ceil() as isize;
    kernel.clear();
    for i in -r..=r {
        kernel.push((-(i as f64).powi(2) / (2.0 * sigma * sigma)).exp() as f32);
    }
    let total: f32 = kernel.iter().sum();
    out.clear();
    let n = v.len() as isize;
    for y in 0..n {
        let mut acc = 0.0;
        for (i, &kw) in kernel.iter().enumerate() {
            let j = (y + i as isize - r).clamp(0, n - 1);
            acc += kw * v[j as usize];
        }
        out.push(acc / total);
    }
}

/// Scratch images, reused from frame to frame.
struct Normalise {
    float: Mat,
    column: Mat,
    mean: Mat,
    denominator: Mat,
    ratio: Mat,
    out: Mat,
}

impl Normalise {
    fn new() -> Normalise {
        Normalise {
            float: Mat::default(),
            column: Mat::default(),
            mean: Mat::default(),
            denominator: Mat::default(),
            ratio: Mat::default(),
            out: Mat::default(),
        }
    }

    /// The tracking image of `image` (8-bit grey), or `None` when `sigma` is 0 (track `image`
    /// itself).
    fn apply(&mut self, image: &impl MatTraitConst, sigma: f64) -> Result<&Mat, TrackerError> {
        image
            .convert_to(&mut self.float, core::CV_32F, 1.0, 0.0)
            .map_err(cv("light: to float"))?;
        row_means(&self.float, &mut self.column, &mut self.mean, sigma)?;
        // + 1: a black frame stays black rather than dividing by zero.
        core::add_def(&self.mean, &core::Scalar::all(1.0), &mut self.denominator)
            .map_err(cv("light: offset"))?;
        core::divide2(
            &self.float,
            &self.denominator,
            &mut self.ratio,
            LEVEL,
            core::CV_32F,
        )
        .map_err(cv("light: divide"))?;
        self.ratio
            .convert_to(&mut self.out, core::CV_8U, 1.0, 0.0)
            .map_err(cv("light: to 8 bits"))?;
        Ok(&self.out)
    }
}

/// `dst` = each row's mean of `src`, smoothed over the rows by a Gaussian of `sigma` rows, as
/// an image of `src`'s size (every pixel of a row the same).
fn row_means(src: &Mat, column: &mut Mat, dst: &mut Mat, sigma: f64) -> Result<(), TrackerError> {
    core::reduce(src, dst, 1, core::REDUCE_AVG, core::CV_32F).map_err(cv("light: reduce"))?;
    imgproc::gaussian_blur(
        &*dst,
        column,
        Size::new(1, 0),
        0.0,
        sigma,
        core::BORDER_REFLECT_101,
    )
    .map_err(cv("light: GaussianBlur"))?;
    *dst = core::repeat(&*column, 1, src.cols()).map_err(cv("light: repeat"))?;
    Ok(())
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    fn image(w: usize, h: usize, gain: impl Fn(usize) -> f64) -> Vec<u8> {
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let v = 100.0 + 40.0 * ((x as f64 * 0.7).sin() * (y as f64 * 0.45).cos());
                (v * gain(y)).round().clamp(0.0, 255.0) as u8
            })
            .collect()
    }

    /// Row `y` of frame `k` of a 160x120 window of the coffee photo moving `step` rows a
    /// frame, under rolling bands of `amplitude` (three per 240 rows, a third of a period
    /// further each frame, as 100 Hz flicker read out in 30 ms at 30 fps).
    pub(in crate::tracker) fn banded_frame(k: usize, step: usize, amplitude: f64) -> Vec<u8> {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/photos/coffee.pgm");
        let photo = crate::synth::GrayImage::load_pgm(&path).unwrap();
        let (w, h) = (160usize, 120usize);
        let mut out = Vec::with_capacity(w * h);
        for y in 0..h {
            let band = 1.0
                + amplitude * (std::f64::consts::TAU * (y as f64 / 80.0 + k as f64 / 3.0)).sin();
            let row = (y + 20 + k * step) * photo.width as usize + 40;
            for &p in &photo.data[row..row + w] {
                out.push((f64::from(p) * band).round().clamp(0.0, 255.0) as u8);
            }
        }
        out
    }

    /// Row means of a 160-wide image.
    fn row_means(data: &[u8]) -> Vec<f32> {
        data.chunks(160)
            .map(|r| r.iter().map(|&p| f32::from(p)).sum::<f32>() / 160.0)
            .collect()
    }

    #[test]
    fn the_ratio_is_smooth_over_rows_and_registration_finds_the_shift() {
        let frames: Vec<_> = (0..2).map(|k| banded_frame(k, 3, 0.2)).collect();
        let (prev, cur) = (row_means(&frames[0]), row_means(&frames[1]));
        let mut scratch = Scratch::default();
        // The content moved up 3 rows (the camera down): its image motion is -3 rows.
        for guess in [-3.0, -1.0, -5.0, 0.0] {
            let dy = register(&cur, &prev, guess, &mut scratch);
            assert!((dy + 3.0).abs() <= 0.5, "from {guess}: {dy}");
        }
        // The smoothed ratio carries the bands' change (about ±0.2 x 1.7), not the content.
        let rms = ratio_rms(&cur, &prev, -3.0, &mut scratch).unwrap();
        assert!((0.15..0.4).contains(&rms), "{rms}");
        let still = row_means(&banded_frame(1, 0, 0.0));
        let rms = ratio_rms(&still, &still, 0.0, &mut scratch).unwrap();
        assert!(rms < 1e-6, "{rms}");
        // Too few rows in common: no ratio.
        assert!(ratio(&cur, &prev, 100.0, &mut scratch).is_none());
        let mut out = Vec::new();
        smooth(&[2.0; 30], &mut out, &mut scratch.kernel, DEBAND_SIGMA);
        assert!(out.iter().all(|&v| (v - 2.0).abs() < 1e-5), "{out:?}");
    }

    #[test]
    fn rolling_bands_on_real_frames_move_with_the_content_once_debanded() {
        let mut light = Light::new();
        let (mut raw_rms, mut fixed_rms) = (Vec::new(), Vec::new());
        let mut prev: Option<(Vec<f32>, Vec<f32>)> = None;
        let mut scratch = Scratch::default();
        for k in 0..6 {
            let data = banded_frame(k, 2, 0.23);
            let m = Mat::new_rows_cols_with_data::<u8>(120, 160, &data).unwrap();
            let out = light.apply(&m, (0.0, 0.1), -2.0).unwrap();
            assert_eq!(
                out.is_some(),
                k >= 2,
                "frame {k}: the second banded ratio turns it on"
            );
            let tracked = out.map_or(data.clone(), |m| m.data_bytes().unwrap().to_vec());
            let (raw, fixed) = (row_means(&data), row_means(&tracked));
            if let Some((p_raw, p_fixed)) = &prev {
                raw_rms.push(ratio_rms(&raw, p_raw, -2.0, &mut scratch).unwrap());
                fixed_rms.push(ratio_rms(&fixed, p_fixed, -2.0, &mut scratch).unwrap());
            }
            prev = Some((raw, fixed));
        }
        // As they came, the frames' row gains differ by about 20 % (smoothed); as tracked,
        // from the third frame on, by a few percent (the leak, the rows that came into view).
        assert!(raw_rms.iter().all(|&r| r > 0.15), "{raw_rms:?}");
        assert!(fixed_rms[2..].iter().all(|&r| r < 0.05), "{fixed_rms:?}");
        // Without bands, the frames are tracked as they came.
        let mut light = Light::new();
        for k in 0..4 {
            let data = banded_frame(k, 2, 0.0);
            let m = Mat::new_rows_cols_with_data::<u8>(120, 160, &data).unwrap();
            assert!(light.apply(&m, (0.0, 0.1), -2.0).unwrap().is_none());
        }
    }

    #[test]
    fn row_bands_and_a_gain_step_leave_the_tracking_image_nearly_unchanged() {
        let (w, h) = (160, 120);
        let plain = image(w, h, |_| 1.0);
        let banded = image(w, h, |y| 0.6 * (1.0 + 0.23 * (y as f64 / 13.0).sin()));
        let mut light = Light::new();
        let norm = |data: &[u8], light: &mut Light| {
            let m = Mat::new_rows_cols_with_data::<u8>(h as i32, w as i32, data).unwrap();
            light
                .apply(&m, (2.0, 0.0), 0.0)
                .unwrap()
                .unwrap()
                .data_bytes()
                .unwrap()
                .to_vec()
        };
        let (a, b) = (norm(&plain, &mut light), norm(&banded, &mut light));
        let diff = |p: &[u8], q: &[u8]| {
            p.iter()
                .zip(q)
                .map(|(&p, &q)| (f64::from(p) - f64::from(q)).abs())
                .sum::<f64>()
                / p.len() as f64
        };
        // Raw, the banded frame differs by tens of grey levels; normalised, by about one.
        assert!(diff(&plain, &banded) > 20.0);
        assert!(diff(&a, &b) < 2.0, "{}", diff(&a, &b));
        let m = Mat::new_rows_cols_with_data::<u8>(h as i32, w as i32, &plain).unwrap();
        assert!(light.apply(&m, (0.0, 0.0), 0.0).unwrap().is_none());
    }
}
