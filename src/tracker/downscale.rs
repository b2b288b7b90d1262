//! Reduced-resolution tracking: a frame wider than `max_width` is halved until it fits, and
//! tracked at that size; motion is scaled back to source pixels.
//!
//! One halving is a pyrDown. More are area averages (INTER_AREA by 2: each output pixel the
//! mean of a 2x2 block) for all but the last factor of two, then that pyrDown: the
//! image tracked has the Gaussian smoothing of the pyrDown chain's last step, and a 2x2 mean
//! costs less than a 5x5 Gaussian (`cargo bench --bench perf`, docs/bench/performance.md). A
//! frame of an odd size loses its last column or row at each area halving. The area
//! averages' block centres sit (factor - 1) / 2 source pixels right of and below the pyrDown
//! chain's (factor: the product of the area halvings): a constant offset that a translation
//! does not see, but a rotation or a zoom about the frame centre would (by the rotation times
//! the offset), so [`Downscale::to_tracking`] maps source coordinates with it.

use super::{TrackerError, cv};
use opencv::core::{_InputArrayTraitConst, Mat, Size, ToInputArray};
use opencv::imgproc;
use opencv::prelude::MatTraitConst;

/// Narrower frames are never halved (their pyramid would have nothing left to track).
const MIN_HALVED_WIDTH: u32 = 64;

/// The reduced copies of the current frame, reused from frame to frame.
pub(super) struct Downscale {
    /// The area averages (more than one halving).
    area: Mat,
    /// The image to track at.
    half: Mat,
    /// Source pixels per tracking pixel (a power of two).
    scale: f64,
}

/// How many times a frame `width` pixels wide is halved before tracking (0 when `max_width`
/// is 0: always full resolution).
pub(super) fn halvings(max_width: u32, width: u32) -> usize {
    let mut n = 0;
    let mut w = width;
    while max_width > 0 && w > max_width && w >= MIN_HALVED_WIDTH {
        w = w.div_ceil(2);
        n += 1;
    }
    n
}

impl Downscale {
    pub(super) fn new() -> Downscale {
        Downscale {
            area: Mat::default(),
            half: Mat::default(),
            scale: 1.0,
        }
    }

    /// Source pixels per tracking pixel of the last frame: 1 unless it was wider than
    /// `max_width`.
    pub(super) fn scale(&self) -> f64 {
        self.scale
    }

    /// The tracking-image coordinate of source pixel coordinate `x` (pixel centres) in the
    /// last frame: pyrDown's output pixel i is centred on its input's pixel 2i, an area
    /// average by `f` on the mean of its input's pixels f i .. f i + f - 1.
    pub(super) fn to_tracking(&self, x: f64) -> f64 {
        let area = (self.scale / 2.0).max(1.0);
        (x - (area - 1.0) / 2.0) / self.scale
    }

    /// Halves `image` (`width` pixels wide) while it is wider than `max_width`; returns the
    /// image to track at, or `None` when that is `image` itself.
    pub(super) fn apply(
        &mut self,
        image: &impl ToInputArray,
        width: u32,
        max_width: u32,
    ) -> Result<Option<&Mat>, TrackerError> {
        let n = halvings(max_width, width);
        self.scale = f64::from(1u32 << n);
        if n == 0 {
            return Ok(None);
        }
        // All but the last halving: 2x2 block means (INTER_AREA by 2 has a SIMD fast path; by
        // 4 or more OpenCV runs a scalar loop slower than the pyrDown chain).
        for i in 1..n {
            let size = if i == 1 {
                image.input_array().and_then(|a| a.size(-1))
            } else {
                self.area.size()
            }
            .map_err(cv("image size"))?;
            let dsize = Size::new((size.width / 2).max(1), (size.height / 2).max(1));
            let result = if i == 1 {
                imgproc::resize(image, &mut self.half, dsize, 0.0, 0.0, imgproc::INTER_AREA)
            } else {
                imgproc::resize(
                    &self.area,
                    &mut self.half,
                    dsize,
                    0.0,
                    0.0,
                    imgproc::INTER_AREA,
                )
            };
            result.map_err(cv("resize"))?;
            std::mem::swap(&mut self.area, &mut self.half);
        }
        if n > 1 {
            imgproc::pyr_down_def(&self.area, &mut self.half).map_err(cv("pyrDown"))?;
        } else {
            imgproc::pyr_down_def(image, &mut self.half).map_err(cv("pyrDown"))?;
        }
        Ok(Some(&self.half))
    }
}

/// The size of a tracking image, pixels.
pub(super) fn size_of(m: &Mat) -> (u32, u32) {
    (m.cols() as u32, m.rows() as u32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_halved_while_wider_than_max_width() {
        assert_eq!(halvings(320, 160), 0);
        assert_eq!(halvings(320, 320), 0);
        assert_eq!(halvings(320, 321), 1);
        assert_eq!(halvings(320, 640), 1);
        assert_eq!(halvings(320, 1280), 2);
        assert_eq!(halvings(320, 1920), 3);
        // 0: full resolution always.
        assert_eq!(halvings(0, 1920), 0);
        // Tiny frames stay as they are, whatever max_width says.
        assert_eq!(halvings(16, 100), 1);
        assert_eq!(halvings(16, 63), 0);
    }

    #[test]
    fn halving_gives_the_tracking_size_and_scale() {
        let (w, h) = (1283u32, 721u32);
        let data: Vec<u8> = (0..w * h).map(|i| (i % 251) as u8).collect();
        let image = Mat::new_rows_cols_with_data::<u8>(h as i32, w as i32, &data).unwrap();
        let mut down = Downscale::new();
        let m = down.apply(&image, w, 320).unwrap().unwrap();
        // The area halvings drop an odd column (1283 -> 641 -> 320), pyrDown rounds up (160).
        assert_eq!(size_of(m), (160, 90));
        assert_eq!(down.scale(), 8.0);
        // 1920x1080: the mean of 4x4 blocks, then pyrDown's smoothing; a flat image stays flat.
        let flat = Mat::new_rows_cols_with_default(
            1080,
            1920,
            opencv::core::CV_8UC1,
            opencv::core::Scalar::all(77.0),
        )
        .unwrap();
        let m = down.apply(&flat, 1920, 320).unwrap().unwrap();
        assert_eq!(size_of(m), (240, 135));
        assert_eq!(*m.at_2d::<u8>(70, 120).unwrap(), 77);
        // One halving: a pyrDown (rounds up).
        let m = down.apply(&image, w, 700).unwrap().unwrap();
        assert_eq!(size_of(m), (642, 361));
        assert_eq!(down.scale(), 2.0);
        assert!(down.apply(&image, w, 0).unwrap().is_none());
        assert_eq!(down.scale(), 1.0);
    }

    /// The intensity-weighted centroid of `m` (one channel, u8), pixel-centre coordinates.
    fn centroid(m: &Mat) -> (f64, f64) {
        let (mut sx, mut sy, mut s) = (0.0, 0.0, 0.0);
        for y in 0..m.rows() {
            for x in 0..m.cols() {
                let v = f64::from(*m.at_2d::<u8>(y, x).unwrap());
                (sx, sy, s) = (sx + v * f64::from(x), sy + v * f64::from(y), s + v);
            }
        }
        (sx / s, sy / s)
    }

    #[test]
    fn source_coordinates_map_onto_the_halved_image_at_every_factor() {
        // A smooth blob centred on a source point that is not a multiple of any factor: after
        // 1, 2 and 3 halvings its centroid sits where `to_tracking` says (within 0.02 tracking
        // px), and the old mapping x / scale misses by (factor - 1) / 2 / scale.
        for (w, h, max_width) in [
            (640u32, 480u32, 320u32),
            (1280, 720, 320),
            (1920, 1080, 320),
        ] {
            let (cx, cy) = (f64::from(w) * 0.43 + 0.3, f64::from(h) * 0.57 + 0.1);
            let sigma = 24.0;
            let data: Vec<u8> = (0..w * h)
                .map(|i| {
                    let (x, y) = (f64::from(i % w) - cx, f64::from(i / w) - cy);
                    (250.0 * (-(x * x + y * y) / (2.0 * sigma * sigma)).exp()).round() as u8
                })
                .collect();
            let image = Mat::new_rows_cols_with_data::<u8>(h as i32, w as i32, &data).unwrap();
            let mut down = Downscale::new();
            let m = down.apply(&image, w, max_width).unwrap().unwrap().clone();
            let (gx, gy) = centroid(&m);
            let (tx, ty) = (down.to_tracking(cx), down.to_tracking(cy));
            let missed = (gx - tx).abs().max((gy - ty).abs());
            assert!(
                missed < 0.02,
                "{w}x{h}: blob at ({gx:.3}, {gy:.3}), mapped ({tx:.3}, {ty:.3})"
            );
            let area = down.scale() / 2.0;
            if area > 1.0 {
                let old = (gx - cx / down.scale()).abs();
                assert!(
                    old > 0.8 * (area - 1.0) / 2.0 / down.scale(),
                    "{w}x{h}: {old:.3}"
                );
            }
        }
    }
}
