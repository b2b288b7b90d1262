//! Pyramidal Lucas-Kanade: the pyramids, the forward pass from the previous frame, the
//! backward pass of the forward-backward consistency check, and the per-feature vectors.

use super::{TrackerError, TrackerParams, cv};
use crate::motion::{self, Aggregate, FeatureVector, Model};
use opencv::core::{
    Mat, Point2f, Size, TermCriteria, TermCriteria_COUNT, TermCriteria_EPS, ToInputArray, Vector,
};
use opencv::video;

/// Pyramid levels of the backward (consistency) pass, which starts at the answer.
const BACKWARD_LEVELS: u32 = 0;
/// Pyramid levels of the first forward pass, which starts at the prediction: each coarser
/// level costs about as much as the finest (the window is the same size), and from a
/// prediction they add little. A frame on which fewer than `redetect_below` of the features
/// come back from it within [`PREDICTED_REACH`] of the prediction (a motion the prediction did
/// not foresee) is tracked again on every level (noise, where nothing comes back, pays for
/// both: `examples/frame_cost.rs`).
const PREDICTED_LEVELS: u32 = 1;
/// How far (tracking pixels) from the prediction a feature of the first pass may end up and
/// still count as found by it: a quarter of what two levels of a 13-pixel window can follow.
const PREDICTED_REACH: f32 = 3.0;

/// Builds the LK pyramid (images and derivatives per level) of `image` into `pyramid`;
/// returns the number of levels built.
pub(super) fn build_pyramid(
    image: &impl ToInputArray,
    pyramid: &mut Vector<Mat>,
    win: Size,
    levels: i32,
) -> Result<i32, TrackerError> {
    video::build_optical_flow_pyramid(
        image,
        pyramid,
        win,
        levels,
        true,
        opencv::core::BORDER_REFLECT_101,
        opencv::core::BORDER_CONSTANT,
        // Never alias the source: the frame buffer is recycled once process() returns.
        false,
    )
    .map_err(cv("buildOpticalFlowPyramid"))
}

/// The LK window of `params`.
pub(super) fn window(params: &TrackerParams) -> Size {
    Size::new(params.window as i32, params.window as i32)
}

/// One pass's outputs: where the points went, whether each was found, its error (or minimum
/// eigenvalue).
struct Pass {
    pts: Vector<Point2f>,
    status: Vector<u8>,
    err: Vector<f32>,
}

impl Pass {
    fn with_capacity(n: usize) -> Pass {
        Pass {
            pts: Vector::with_capacity(n),
            status: Vector::with_capacity(n),
            err: Vector::with_capacity(n),
        }
    }
}

/// The LK passes' buffers, reused from frame to frame.
pub(super) struct Lk {
    criteria: TermCriteria,
    forward: Pass,
    backward: Pass,
    /// The forward-backward errors of the found features, for the adaptive threshold.
    errors: Vec<f64>,
}

impl Lk {
    pub(super) fn new(params: &TrackerParams) -> Result<Lk, TrackerError> {
        let criteria = TermCriteria::new(
            TermCriteria_COUNT + TermCriteria_EPS,
            params.max_iterations as i32,
            params.epsilon,
        )
        .map_err(cv("TermCriteria"))?;
        Ok(Lk {
            criteria,
            forward: Pass::with_capacity(params.features),
            backward: Pass::with_capacity(params.features),
            errors: Vec::with_capacity(params.features),
        })
    }

    /// Tracks `pts` from pyramid `prev` into `cur`, each started where `prediction` (the
    /// last image motion) would put it, checks each back (unless the aggregate is the plain
    /// mean), and writes one vector per point into `vectors`. `full`: on every level at once
    /// (frames apart, where the prediction is a guess).
    pub(super) fn track(
        &mut self,
        (prev, cur): (&Vector<Mat>, &Vector<Mat>),
        pts: &Vector<Point2f>,
        (prediction, full): (&Model, bool),
        params: &TrackerParams,
        vectors: &mut Vec<FeatureVector>,
    ) -> Result<(), TrackerError> {
        // The consensus and the model fits weigh features by their minimum eigenvalue, which LK
        // reports instead of its patch error on request.
        let weigh = params.aggregate == Aggregate::Consensus || params.aggregate.model().is_some();
        let check_fb = params.aggregate != Aggregate::Mean;
        let mut limit = f32::INFINITY;
        let all = params.pyramid_levels;
        // The plain mean checks nothing, so it cannot tell a failed first pass: every level.
        let first = if check_fb && !full {
            PREDICTED_LEVELS.min(all)
        } else {
            all
        };
        for levels in [first, all] {
            self.forward_pass((prev, cur), pts, (prediction, levels), params, weigh)?;
            if check_fb {
                self.backward_pass((cur, prev), pts, params)?;
                limit = self.fb_limit(pts, params)?;
            }
            if levels == all {
                break;
            }
            let back = self.found(pts, check_fb, limit, prediction)?;
            if back as f64 >= params.redetect_below * pts.len() as f64 {
                break;
            }
        }
        self.vectors(pts, check_fb, weigh, limit, vectors)
    }

    /// How many of `pts` the passes found within [`PREDICTED_REACH`] of where `prediction`
    /// puts them (and, if `check_fb`, found again within `limit`).
    fn found(
        &self,
        pts: &Vector<Point2f>,
        check_fb: bool,
        limit: f32,
        prediction: &Model,
    ) -> Result<usize, TrackerError> {
        let mut n = 0;
        for i in 0..pts.len() {
            let (p, q, _, good) = self.outcome(pts, i, check_fb, limit)?;
            let (px, py) = prediction.flow(f64::from(p.x), f64::from(p.y));
            let off = (q.x - p.x - px as f32).hypot(q.y - p.y - py as f32);
            n += usize::from(good && off <= PREDICTED_REACH);
        }
        Ok(n)
    }

    /// Feature `i` of `pts` after the passes: where it was, where the forward pass put it, its
    /// forward-backward error (if `check_fb`), and whether the passes found it (and found it
    /// again within `fb_threshold`).
    fn outcome(
        &self,
        pts: &Vector<Point2f>,
        i: usize,
        check_fb: bool,
        fb_threshold: f32,
    ) -> Result<(Point2f, Point2f, Option<f32>, bool), TrackerError> {
        let (fwd, back) = (&self.forward, &self.backward);
        let p = pts.get(i).map_err(cv("points"))?;
        let q = fwd.pts.get(i).map_err(cv("points"))?;
        let found = fwd.status.get(i).map_err(cv("status"))? == 1;
        if !check_fb {
            return Ok((p, q, None, found));
        }
        let b = back.pts.get(i).map_err(cv("points"))?;
        let back_ok = back.status.get(i).map_err(cv("status"))? == 1;
        let e = (b.x - p.x).hypot(b.y - p.y);
        Ok((p, q, Some(e), found && back_ok && e <= fb_threshold))
    }

    /// The forward-backward threshold of this frame: `fb_threshold`, or for the model fits
    /// the frame's measured limit ([`motion::fb_limit`]).
    fn fb_limit(
        &mut self,
        pts: &Vector<Point2f>,
        params: &TrackerParams,
    ) -> Result<f32, TrackerError> {
        if params.aggregate.model().is_none() {
            return Ok(params.fb_threshold);
        }
        self.errors.clear();
        for i in 0..pts.len() {
            let found = self.forward.status.get(i).map_err(cv("status"))? == 1
                && self.backward.status.get(i).map_err(cv("status"))? == 1;
            if found {
                let (p, b) = (
                    pts.get(i).map_err(cv("points"))?,
                    self.backward.pts.get(i).map_err(cv("points"))?,
                );
                let e = f64::from((b.x - p.x).hypot(b.y - p.y));
                if e.is_finite() {
                    self.errors.push(e);
                }
            }
        }
        let floor = f64::from(params.fb_threshold);
        let (factor, ceiling) = (f64::from(params.fb_factor), f64::from(params.fb_ceiling));
        Ok(motion::fb_limit(&mut self.errors, floor, factor, ceiling) as f32)
    }

    /// The forward pass of `pts` from `prediction` on `levels` pyramid levels, reporting
    /// minimum eigenvalues if `eigen`.
    fn forward_pass(
        &mut self,
        pyramids: (&Vector<Mat>, &Vector<Mat>),
        pts: &Vector<Point2f>,
        (prediction, levels): (&Model, u32),
        params: &TrackerParams,
        eigen: bool,
    ) -> Result<(), TrackerError> {
        // Constant-velocity prediction: start each feature where the last motion would put it.
        // Fewer iterations, and motion faster than the pyramid alone could follow.
        self.forward.pts.clear();
        for p in pts.iter() {
            let (px, py) = prediction.flow(f64::from(p.x), f64::from(p.y));
            self.forward
                .pts
                .push(Point2f::new(p.x + px as f32, p.y + py as f32));
        }
        let eigen_flag = if eigen {
            video::OPTFLOW_LK_GET_MIN_EIGENVALS
        } else {
            0
        };
        let how = (
            self.criteria,
            video::OPTFLOW_USE_INITIAL_FLOW | eigen_flag,
            levels,
        );
        lk(pyramids, pts, &mut self.forward, params, how)
    }

    /// The backward pass of the forward pass's answers, to where they started (`pts`).
    fn backward_pass(
        &mut self,
        pyramids: (&Vector<Mat>, &Vector<Mat>),
        pts: &Vector<Point2f>,
        params: &TrackerParams,
    ) -> Result<(), TrackerError> {
        // Start the backward pass where a consistent feature must end: its start point.
        self.backward.pts.clear();
        for p in pts.iter() {
            self.backward.pts.push(p);
        }
        // Seeded at the answer, a consistent feature needs no coarse levels; an inconsistent
        // one fails to converge and is rejected, as it should be.
        let how = (
            self.criteria,
            video::OPTFLOW_USE_INITIAL_FLOW,
            BACKWARD_LEVELS,
        );
        lk(pyramids, &self.forward.pts, &mut self.backward, params, how)
    }

    /// One vector per point of `pts` from the passes' outputs.
    fn vectors(
        &self,
        pts: &Vector<Point2f>,
        check_fb: bool,
        weigh: bool,
        fb_threshold: f32,
        vectors: &mut Vec<FeatureVector>,
    ) -> Result<(), TrackerError> {
        for i in 0..pts.len() {
            let (p, q, fb_error, good) = self.outcome(pts, i, check_fb, fb_threshold)?;
            vectors.push(FeatureVector {
                x: p.x,
                y: p.y,
                dx: q.x - p.x,
                dy: q.y - p.y,
                fb_error,
                good: good && q.x.is_finite() && q.y.is_finite(),
                weight: if weigh {
                    self.forward.err.get(i).map_err(cv("min eigenvalues"))?
                } else {
                    1.0
                },
                prior: 1.0,
            });
        }
        Ok(())
    }

    /// The tracked positions of the good features (per `vectors`) that are inside a `w` x `h`
    /// image, into `out`: the next frame's features. `kept[i]` says whether feature `i` was.
    pub(super) fn keep_good(
        &self,
        vectors: &[FeatureVector],
        (w, h): (u32, u32),
        out: &mut Vector<Point2f>,
        kept: &mut Vec<bool>,
    ) {
        out.clear();
        kept.clear();
        let (w, h) = (w as f32, h as f32);
        for (i, v) in vectors.iter().enumerate() {
            let q =
                self.forward.pts.get(i).ok().filter(|q| {
                    v.good && q.x >= 0.0 && q.y >= 0.0 && q.x <= w - 1.0 && q.y <= h - 1.0
                });
            kept.push(q.is_some());
            if let Some(q) = q {
                out.push(q);
            }
        }
    }
}

/// One LK pass of `pts` from pyramid `from` into `to`, starting at `out.pts`, with `how`:
/// termination criteria, flags, pyramid levels.
fn lk(
    (from, to): (&Vector<Mat>, &Vector<Mat>),
    pts: &Vector<Point2f>,
    out: &mut Pass,
    params: &TrackerParams,
    (criteria, flags, levels): (TermCriteria, i32, u32),
) -> Result<(), TrackerError> {
    video::calc_optical_flow_pyr_lk(
        from,
        to,
        pts,
        &mut out.pts,
        &mut out.status,
        &mut out.err,
        window(params),
        levels as i32,
        criteria,
        flags,
        params.min_eigen,
    )
    .map_err(cv("calcOpticalFlowPyrLK"))
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::GrayImage;
    use std::path::Path;

    /// The pyramid of the 160 x 120 window of the gravel photo at (`x`, `y`).
    fn pyramid(photo: &GrayImage, (x, y): (usize, usize)) -> Vector<Mat> {
        let (w, h) = (160usize, 120usize);
        let mut luma = Vec::with_capacity(w * h);
        for row in y..y + h {
            let start = row * photo.width as usize + x;
            luma.extend_from_slice(&photo.data[start..start + w]);
        }
        let image = Mat::new_rows_cols_with_data::<u8>(h as i32, w as i32, &luma).unwrap();
        let params = TrackerParams::default();
        let mut pyr = Vector::new();
        build_pyramid(
            &image,
            &mut pyr,
            window(&params),
            params.pyramid_levels as i32,
        )
        .unwrap();
        pyr
    }

    #[test]
    fn features_follow_a_shift_forward_and_back() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/photos/gravel.pgm");
        let gravel = GrayImage::load_pgm(&path).unwrap();
        // The image content moves 2 px left and 1 px down.
        let (prev, cur) = (pyramid(&gravel, (50, 50)), pyramid(&gravel, (52, 49)));
        let mut pts = Vector::new();
        for (x, y) in [(40.0, 30.0), (80.0, 60.0), (120.0, 90.0), (60.0, 100.0)] {
            pts.push(Point2f::new(x, y));
        }
        let params = TrackerParams {
            aggregate: Aggregate::Consensus,
            ..TrackerParams::default()
        };
        let mut lk = Lk::new(&params).unwrap();
        let mut vectors = Vec::new();
        let still = Model::translation((80.0, 60.0), 0.0, 0.0);
        lk.track((&prev, &cur), &pts, (&still, false), &params, &mut vectors)
            .unwrap();
        assert_eq!(vectors.len(), pts.len());
        for v in &vectors {
            assert!(v.good, "{v:?}");
            assert!(
                (v.dx + 2.0).abs() < 0.05 && (v.dy - 1.0).abs() < 0.05,
                "{v:?}"
            );
            assert!(v.fb_error.unwrap() < 0.05, "{v:?}");
            assert!(
                v.weight > 0.0,
                "consensus weighs by the minimum eigenvalue: {v:?}"
            );
        }
        let mut kept = Vector::new();
        lk.keep_good(&vectors, (160, 120), &mut kept, &mut Vec::new());
        assert_eq!(kept.len(), pts.len());
        // Points tracked out of a 100 x 80 image are not kept.
        let mut mask = Vec::new();
        lk.keep_good(&vectors, (100, 80), &mut kept, &mut mask);
        assert_eq!(mask, [true, true, false, false]);
        let kept: Vec<_> = kept.iter().map(|p| (p.x.round(), p.y.round())).collect();
        assert_eq!(kept, [(38.0, 31.0), (78.0, 61.0)]);
    }

    #[test]
    fn a_motion_beyond_the_predicted_levels_reach_is_tracked_on_every_level() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/photos/gravel.pgm");
        let gravel = GrayImage::load_pgm(&path).unwrap();
        // 24 px left, unpredicted: beyond what the finest two levels can follow.
        let (prev, cur) = (pyramid(&gravel, (50, 50)), pyramid(&gravel, (74, 50)));
        let pts: Vector<Point2f> = [(80.0, 60.0), (120.0, 90.0), (100.0, 40.0), (60.0, 100.0)]
            .into_iter()
            .map(|(x, y)| Point2f::new(x, y))
            .collect();
        let params = TrackerParams::default();
        let mut lk = Lk::new(&params).unwrap();
        let mut vectors = Vec::new();
        let still = Model::translation((80.0, 60.0), 0.0, 0.0);
        lk.track((&prev, &cur), &pts, (&still, false), &params, &mut vectors)
            .unwrap();
        for v in &vectors {
            assert!(v.good, "{v:?}");
            assert!((v.dx + 24.0).abs() < 0.05 && v.dy.abs() < 0.05, "{v:?}");
        }
    }
}
