//! Light normalisation before tracking (issue 12), off by default: with `normalise_sigma` > 0
//! the tracking image is the frame divided by its row means (smoothed over the rows by a
//! Gaussian of `normalise_sigma` rows), so that a global gain, an exposure step or rolling
//! flicker bands (a gain that varies slowly over the rows) leave it nearly unchanged. Measured
//! on the stress clips (docs/bench/stress.md): flicker bands 1.8 % -> 1.2 % module error, low
//! light 1.4 % -> 1.7 %, so it is not the default.

use super::{TrackerError, cv};
use opencv::core::{self, Mat, Size, ToInputArray};
use opencv::imgproc;
use opencv::prelude::*;

/// The normalised image's grey level for a pixel at its row's mean.
const LEVEL: f64 = 96.0;

/// Scratch images, reused from frame to frame.
pub(super) struct Light {
    float: Mat,
    column: Mat,
    mean: Mat,
    denominator: Mat,
    ratio: Mat,
    out: Mat,
}

impl Light {
    pub(super) fn new() -> Light {
        Light {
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
    pub(super) fn apply(
        &mut self,
        image: &impl ToInputArray,
        sigma: f64,
    ) -> Result<Option<&Mat>, TrackerError> {
        if sigma <= 0.0 {
            return Ok(None);
        }
        image
            .input_array()
            .and_then(|a| a.get_mat_def())
            .and_then(|m| m.convert_to(&mut self.float, core::CV_32F, 1.0, 0.0))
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
        Ok(Some(&self.out))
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
mod tests {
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

    #[test]
    fn row_bands_and_a_gain_step_leave_the_tracking_image_nearly_unchanged() {
        let (w, h) = (160, 120);
        let plain = image(w, h, |_| 1.0);
        let banded = image(w, h, |y| 0.6 * (1.0 + 0.23 * (y as f64 / 13.0).sin()));
        let mut light = Light::new();
        let norm = |data: &[u8], light: &mut Light| {
            let m = Mat::new_rows_cols_with_data::<u8>(h as i32, w as i32, data).unwrap();
            light
                .apply(&m, 2.0)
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
        assert!(light.apply(&m, 0.0).unwrap().is_none());
    }
}
