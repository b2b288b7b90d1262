//! Feature selection: `goodFeaturesToTrack`'s Shi-Tomasi corners on one level of the current
//! pyramid, optionally spread over a grid of cells so that features cover the whole view.
//!
//! OpenCV computes the corner response (`cornerMinEigenVal`); the rest of
//! `goodFeaturesToTrack` (threshold, 3x3 local maxima, strongest first, minimum distance) is
//! done here, step for step as OpenCV 4 does it, in reused buffers: the same corners in the
//! same order (a test compares the two on real frames, bit for bit). Measured per call (thread
//! CPU, median of 300, the 160x120 level of a 320x240 frame of gravel, 40 features): OpenCV's
//! whole call 0.60 ms, of which the response 0.32 ms; here 0.43 ms (the local maxima 0.07 ms,
//! the sort 0.02 ms). What remains is the response: OpenCV's Sobel, box filter and
//! eigenvalues, whose float arithmetic (fused multiply-adds in its dispatched SIMD code) a
//! copy would have to repeat exactly to give the same corners.

use super::{TrackerError, TrackerParams, cv};
#[cfg(test)]
use opencv::core::Size;
use opencv::core::{BORDER_DEFAULT, Mat, Point2f, Vector};
use opencv::imgproc;
use opencv::prelude::{MatTraitConst, MatTraitConstManual};

/// Candidates asked of `goodFeaturesToTrack` per feature wanted, with a spread grid.
const GRID_CANDIDATES: usize = 3;

/// Feature candidates, the spread grid's cells and the corner search's buffers, reused from
/// frame to frame.
pub(super) struct Features {
    candidates: Vector<Point2f>,
    cells: Vec<Vec<Point2f>>,
    corners: Corners,
}

impl Features {
    pub(super) fn new() -> Features {
        Features {
            candidates: Vector::new(),
            cells: Vec::new(),
            corners: Corners::default(),
        }
    }

    /// Selects features on `image`, pyramid level `level` of the tracking image, into `out`
    /// in level-0 (tracking-resolution) coordinates.
    pub(super) fn select(
        &mut self,
        image: &Mat,
        level: usize,
        params: &TrackerParams,
        out: &mut Vector<Point2f>,
    ) -> Result<(), TrackerError> {
        let factor = (1u32 << level) as f32;
        let grid = params.spread_grid as usize;
        // With a spread grid, ask for more candidates and keep the best of each cell in turn,
        // so that features cover the whole view instead of its most textured surface.
        let candidates = if grid > 1 {
            params.features * GRID_CANDIDATES
        } else {
            params.features
        };
        let min_distance = params.min_distance / f64::from(factor);
        self.corners.find(
            image,
            (candidates, params.quality, min_distance),
            &mut self.candidates,
        )?;
        out.clear();
        if grid > 1 {
            let size = (image.cols().max(1) as f32, image.rows().max(1) as f32);
            self.spread(size, grid, params.features, factor, out);
        } else {
            for p in self.candidates.iter() {
                out.push(Point2f::new(p.x * factor, p.y * factor));
            }
        }
        Ok(())
    }

    /// Deals the candidates (strongest first) of an image of `size` into `grid` x `grid` cells,
    /// then takes them round-robin, strongest of each cell first, until `wanted` are in `out`.
    fn spread(
        &mut self,
        (w, h): (f32, f32),
        grid: usize,
        wanted: usize,
        factor: f32,
        out: &mut Vector<Point2f>,
    ) {
        self.cells.resize_with(grid * grid, Vec::new);
        for cell in &mut self.cells {
            cell.clear();
        }
        for p in self.candidates.iter() {
            let cx = ((p.x / w * grid as f32) as usize).min(grid - 1);
            let cy = ((p.y / h * grid as f32) as usize).min(grid - 1);
            self.cells[cy * grid + cx].push(p);
        }
        let mut round = 0;
        while out.len() < wanted {
            let mut any = false;
            for cell in &self.cells {
                if let Some(p) = cell.get(round) {
                    any = true;
                    if out.len() < wanted {
                        out.push(Point2f::new(p.x * factor, p.y * factor));
                    }
                }
            }
            if !any {
                break;
            }
            round += 1;
        }
    }
}

/// The buffers of `goodFeaturesToTrack`'s steps after the corner response.
#[derive(Default)]
struct Corners {
    /// The minimal eigenvalue of each pixel's 3x3 gradient covariance (`cornerMinEigenVal`).
    eig: Mat,
    /// The response with everything not above the quality threshold set to 0.
    kept: Vec<f32>,
    /// Its maximum over each pixel and its neighbours in the row.
    wide: Vec<f32>,
    /// A row's local maxima.
    flags: Vec<bool>,
    /// The local maxima, as sort keys: response (order-preserving bits) above, index below.
    keys: Vec<u64>,
    /// The accepted corners by cell of the minimum-distance grid.
    grid: Vec<Vec<Point2f>>,
}

impl Corners {
    /// `goodFeaturesToTrack(image, out, max, quality, min_distance)` with a 3x3 block and
    /// 3x3 Sobel, no mask, no Harris, in OpenCV 4's steps: the response's maximum, zero at or
    /// below `max response x quality`, the pixels (not on the image's edge) that are nonzero
    /// and the maximum of their 3x3 neighbourhood, strongest first (of equal ones the later in
    /// raster order first), then each taken unless a taken one lies nearer than `min_distance`
    /// within the neighbouring cells of a grid of `round(min_distance)` (from 1 px; below,
    /// no distance rule), until `max` are taken (0: no limit).
    fn find(
        &mut self,
        image: &Mat,
        (max, quality, min_distance): (usize, f64, f64),
        out: &mut Vector<Point2f>,
    ) -> Result<(), TrackerError> {
        out.clear();
        if image.empty() {
            return Ok(());
        }
        imgproc::corner_min_eigen_val(image, &mut self.eig, 3, 3, BORDER_DEFAULT)
            .map_err(cv("cornerMinEigenVal"))?;
        let (w, h) = (self.eig.cols() as usize, self.eig.rows() as usize);
        let eig = self
            .eig
            .data_typed::<f32>()
            .map_err(cv("corner response"))?;
        maxima(
            eig,
            (w, h),
            quality,
            (&mut self.kept, &mut self.wide, &mut self.flags),
            &mut self.keys,
        );
        // A total order (the keys are distinct): as OpenCV's sort of pointers into the map.
        self.keys.sort_unstable_by(|a, b| b.cmp(a));
        let index = |key: u64| (key & u64::from(u32::MAX)) as usize;
        if min_distance < 1.0 {
            for &key in &self.keys {
                out.push(Point2f::new(
                    (index(key) % w) as f32,
                    (index(key) / w) as f32,
                ));
                if out.len() == max {
                    break;
                }
            }
            return Ok(());
        }
        // cvRound: to the nearest, ties to even.
        let cell = (min_distance.round_ties_even() as usize).max(1);
        let (gw, gh) = (w.div_ceil(cell), h.div_ceil(cell));
        self.grid.resize_with(gw * gh, Vec::new);
        self.grid.iter_mut().for_each(Vec::clear);
        let limit = min_distance * min_distance;
        for &key in &self.keys {
            let (x, y) = (index(key) % w, index(key) / w);
            let (cx, cy) = (x / cell, y / cell);
            let p = Point2f::new(x as f32, y as f32);
            let near = (cy.saturating_sub(1)..=(cy + 1).min(gh - 1)).any(|gy| {
                (cx.saturating_sub(1)..=(cx + 1).min(gw - 1)).any(|gx| {
                    self.grid[gy * gw + gx].iter().any(|q| {
                        let (dx, dy) = (p.x - q.x, p.y - q.y);
                        f64::from(dx * dx + dy * dy) < limit
                    })
                })
            });
            if !near {
                self.grid[cy * gw + cx].push(p);
                out.push(p);
                if out.len() == max {
                    break;
                }
            }
        }
        Ok(())
    }
}

/// Fills `keys` with the local maxima of `eig` (`w` x `h`) above the quality threshold
/// (`kept`: the thresholded response; `wide`: its maximum over each pixel and its left and
/// right neighbours).
fn maxima(
    eig: &[f32],
    (w, h): (usize, usize),
    quality: f64,
    (kept, wide, flags): (&mut Vec<f32>, &mut Vec<f32>, &mut Vec<bool>),
    keys: &mut Vec<u64>,
) {
    keys.clear();
    if w < 3 || h < 3 {
        return;
    }
    // minMaxLoc's maximum (a double), then threshold's float threshold (THRESH_TOZERO).
    let threshold = (f64::from(largest(eig)) * quality) as f32;
    kept.clear();
    kept.extend(eig.iter().map(|&v| if v > threshold { v } else { 0.0 }));
    // The dilation (3x3 maximum) in two passes: along the rows, then across three rows.
    wide.clear();
    wide.resize(w * h, 0.0);
    for (row, out) in kept.chunks_exact(w).zip(wide.chunks_exact_mut(w)) {
        let (left, mid, right) = (&row[..w - 2], &row[1..w - 1], &row[2..]);
        for (((o, &a), &b), &c) in out[1..w - 1].iter_mut().zip(left).zip(mid).zip(right) {
            *o = larger(larger(a, b), c);
        }
    }
    for y in 1..h - 1 {
        let rows = |k: usize| &wide[(y + k - 1) * w + 1..(y + k) * w - 1];
        let (above, here, below) = (rows(0), rows(1), rows(2));
        let row = &kept[y * w + 1..(y + 1) * w - 1];
        // Nonzero and the maximum's equal (nothing around is larger): flagged without a
        // branch, then the few flagged ones taken.
        flags.clear();
        flags.extend(
            row.iter()
                .zip(above)
                .zip(here)
                .zip(below)
                .map(|(((&v, &a), &b), &c)| (v != 0.0) & (v >= larger(larger(a, b), c))),
        );
        for (x, _) in flags.iter().enumerate().filter(|(_, f)| **f) {
            keys.push(u64::from(order_bits(row[x])) << 32 | (y * w + x + 1) as u64);
        }
    }
}

/// The larger of two floats (neither NaN).
fn larger(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// The largest of `values` (none NaN; minus infinity for none), eight lanes at a time.
fn largest(values: &[f32]) -> f32 {
    let mut lanes = [f32::NEG_INFINITY; 8];
    let chunks = values.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for (l, &v) in lanes.iter_mut().zip(c) {
            *l = larger(*l, v);
        }
    }
    lanes
        .into_iter()
        .chain(rest.iter().copied())
        .fold(f32::NEG_INFINITY, larger)
}

/// The bits of a float (not NaN) as an unsigned integer in the same order.
fn order_bits(v: f32) -> u32 {
    let b = v.to_bits();
    if b >> 31 == 1 { !b } else { b | 1 << 31 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{GrayImage, Rng};

    fn points(v: &Vector<Point2f>) -> Vec<(f32, f32)> {
        v.iter().map(|p| (p.x, p.y)).collect()
    }

    #[test]
    fn the_grid_takes_the_strongest_of_each_cell_in_turn() {
        let mut f = Features::new();
        // Strongest first: three in the top-left cell, then one in the bottom-right.
        for (x, y) in [(1.0, 1.0), (2.0, 2.0), (3.0, 3.0), (9.0, 9.0), (4.0, 4.0)] {
            f.candidates.push(Point2f::new(x, y));
        }
        let mut out = Vector::new();
        f.spread((10.0, 10.0), 2, 4, 2.0, &mut out);
        // Round 0: the best of the top-left and bottom-right cells; then the top-left's next.
        assert_eq!(
            points(&out),
            [(2.0, 2.0), (18.0, 18.0), (4.0, 4.0), (6.0, 6.0)]
        );
        // Fewer candidates than wanted: all of them, each once.
        out.clear();
        f.spread((10.0, 10.0), 2, 40, 1.0, &mut out);
        assert_eq!(out.len(), 5);
    }

    #[test]
    fn corners_are_found_on_the_level_and_scaled_to_level_zero() {
        // A white square on black: four corners at (20, 20), (39, 20), (20, 39), (39, 39).
        let (w, h) = (64, 64);
        let mut data = vec![0u8; w * h];
        for y in 20..40 {
            data[y * w + 20..y * w + 40].fill(255);
        }
        let image = Mat::new_rows_cols_with_data::<u8>(h as i32, w as i32, &data)
            .unwrap()
            .try_clone()
            .unwrap();
        let params = TrackerParams::default();
        let mut f = Features::new();
        let mut out = Vector::new();
        f.select(&image, 0, &params, &mut out).unwrap();
        assert!((4..=params.features).contains(&out.len()), "{out:?}");
        for p in out.iter() {
            let near = |c: f32, v: f32| (v - c).abs() <= 2.0;
            assert!(
                (near(20.0, p.x) || near(39.0, p.x)) && (near(20.0, p.y) || near(39.0, p.y)),
                "{p:?}"
            );
        }
        // The same image as level 1 of a pyramid: coordinates twice as large.
        let mut twice = Vector::new();
        f.select(&image, 1, &params, &mut twice).unwrap();
        assert!(!twice.is_empty());
        for p in twice.iter() {
            assert!(p.x >= 38.0 && p.y >= 38.0, "{p:?}");
        }
    }

    /// OpenCV's own goodFeaturesToTrack, as the selection called it before.
    fn opencv_corners(
        image: &Mat,
        (max, quality, min_distance): (usize, f64, f64),
    ) -> Vec<(f32, f32)> {
        let mut v = Vector::new();
        imgproc::good_features_to_track(
            image,
            &mut v,
            max as i32,
            quality,
            min_distance,
            &opencv::core::no_array(),
            3,
            false,
            0.04,
        )
        .unwrap();
        points(&v)
    }

    /// A `w` x `h` window at (`x`, `y`) of `photo`, with Gaussian noise of `sigma` grey levels.
    fn frame_of(
        photo: &GrayImage,
        (x, y): (usize, usize),
        (w, h): (usize, usize),
        sigma: f64,
        seed: u64,
    ) -> Mat {
        let mut rng = Rng::new(seed);
        let mut data = Vec::with_capacity(w * h);
        for row in y..y + h {
            for col in x..x + w {
                let v = f64::from(photo.data[row * photo.width as usize + col]);
                data.push((v + sigma * rng.normal()).round().clamp(0.0, 255.0) as u8);
            }
        }
        Mat::new_rows_cols_with_data::<u8>(h as i32, w as i32, &data)
            .unwrap()
            .try_clone()
            .unwrap()
    }

    #[test]
    fn the_corners_are_opencvs_own_bit_for_bit() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/photos");
        let settings = [
            (40, 0.01, 4.0),
            (120, 0.01, 4.0),
            (320, 0.001, 2.0),
            (0, 0.01, 4.0),
            (40, 0.1, 8.0),
            (40, 0.01, 0.0),
            (40, 0.01, 0.5),
            (60, 0.01, 2.5),
            (60, 0.01, 4.4),
            (60, 0.05, 1.0),
        ];
        let (mut compared, mut corners) = (0, 0);
        for name in ["gravel", "coffee", "brick", "astronaut", "chelsea"] {
            let photo = GrayImage::load_pgm(&root.join(format!("{name}.pgm"))).unwrap();
            for (k, (w, h, sigma)) in [
                (320, 240, 2.0),
                (640, 480, 0.0),
                (320, 240, 14.0),
                (160, 120, 0.0),
            ]
            .into_iter()
            .enumerate()
            {
                let w = w.min(photo.width as usize - 8);
                let h = h.min(photo.height as usize - 8);
                let image = frame_of(&photo, (k + 1, 2 * k + 3), (w, h), sigma, k as u64);
                // As the tracker selects: on a level of the LK pyramid (a view into a bordered
                // image), and on level 0.
                let mut pyramid = Vector::new();
                let levels =
                    super::super::lk::build_pyramid(&image, &mut pyramid, Size::new(13, 13), 3)
                        .unwrap();
                let mut f = Corners::default();
                for level in 0..=(levels as usize).min(2) {
                    let level_image = pyramid.get(2 * level).unwrap();
                    for s in settings {
                        let mut ours = Vector::new();
                        f.find(&level_image, s, &mut ours).unwrap();
                        let want = opencv_corners(&level_image, s);
                        assert_eq!(points(&ours), want, "{name} {w}x{h} level {level} {s:?}");
                        compared += 1;
                        corners += want.len();
                    }
                }
            }
        }
        eprintln!("{compared} selections, {corners} corners, all OpenCV's");
        // Flat and tiny images: nothing, or what OpenCV finds.
        let mut f = Corners::default();
        for (w, h, v) in [(64, 48, 128u8), (2, 2, 7), (3, 3, 0), (1, 40, 9)] {
            let flat = Mat::new_rows_cols_with_data::<u8>(h, w, &vec![v; (w * h) as usize])
                .unwrap()
                .try_clone()
                .unwrap();
            let mut ours = Vector::new();
            f.find(&flat, (40, 0.01, 4.0), &mut ours).unwrap();
            assert_eq!(points(&ours), opencv_corners(&flat, (40, 0.01, 4.0)));
        }
    }
}
