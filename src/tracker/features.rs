//! Feature selection: `goodFeaturesToTrack` on one level of the current pyramid, optionally
//! spread over a grid of cells so that features cover the whole view.

use super::{TrackerError, TrackerParams, cv};
use opencv::core::{Mat, Point2f, Vector};
use opencv::imgproc;
use opencv::prelude::MatTraitConst;

/// Candidates asked of `goodFeaturesToTrack` per feature wanted, with a spread grid.
const GRID_CANDIDATES: usize = 3;

/// Feature candidates and the spread grid's cells, reused from frame to frame.
pub(super) struct Features {
    candidates: Vector<Point2f>,
    cells: Vec<Vec<Point2f>>,
}

impl Features {
    pub(super) fn new() -> Features {
        Features {
            candidates: Vector::new(),
            cells: Vec::new(),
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
        imgproc::good_features_to_track(
            image,
            &mut self.candidates,
            candidates as i32,
            params.quality,
            params.min_distance / f64::from(factor),
            &opencv::core::no_array(),
            3,
            false,
            0.04,
        )
        .map_err(cv("goodFeaturesToTrack"))?;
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
