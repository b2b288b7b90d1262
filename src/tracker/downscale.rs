//! Reduced-resolution tracking: a frame wider than `max_width` is halved (pyrDown) until it
//! fits, and tracked at that size; motion is scaled back to source pixels.

use super::{TrackerError, cv};
use opencv::core::{Mat, ToInputArray};
use opencv::imgproc;
use opencv::prelude::MatTraitConst;

/// Narrower frames are never halved (their pyramid would have nothing left to track).
const MIN_HALVED_WIDTH: u32 = 64;

/// The halved copies of the current frame, reused from frame to frame.
pub(super) struct Downscale {
    halves: Vec<Mat>,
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
            halves: Vec::new(),
            scale: 1.0,
        }
    }

    /// Source pixels per tracking pixel of the last frame: 1 unless it was wider than
    /// `max_width`.
    pub(super) fn scale(&self) -> f64 {
        self.scale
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
        if self.halves.len() < n {
            self.halves.resize_with(n, Mat::default);
        }
        for i in 0..n {
            let (done, rest) = self.halves.split_at_mut(i);
            let dst = &mut rest[0];
            let result = match done.last() {
                None => imgproc::pyr_down_def(image, dst),
                Some(src) => imgproc::pyr_down_def(src, dst),
            };
            result.map_err(cv("pyrDown"))?;
        }
        self.scale = f64::from(1u32 << n);
        Ok(n.checked_sub(1).map(|last| &self.halves[last]))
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
    fn halving_gives_the_pyr_down_size_and_scale() {
        let (w, h) = (1283u32, 721u32);
        let data: Vec<u8> = (0..w * h).map(|i| (i % 251) as u8).collect();
        let image = Mat::new_rows_cols_with_data::<u8>(h as i32, w as i32, &data).unwrap();
        let mut down = Downscale::new();
        let m = down.apply(&image, w, 320).unwrap().unwrap();
        // pyrDown rounds up: 1283 -> 642 -> 321 -> 161.
        assert_eq!(size_of(m), (161, 91));
        assert_eq!(down.scale(), 8.0);
        assert!(down.apply(&image, w, 0).unwrap().is_none());
        assert_eq!(down.scale(), 1.0);
    }
}
