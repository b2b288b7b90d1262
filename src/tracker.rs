//! KLT motion estimation with OpenCV: the only module that imports `opencv`.
//!
//! Per frame: one image pyramid (with derivatives) is built and serves the forward LK pass
//! from the previous frame, the backward pass of the consistency check, and the next frame's
//! forward pass. Features come from `goodFeaturesToTrack` and are tracked from frame to frame;
//! they are re-selected when too few survive. Deciding what the vectors mean is
//! [`crate::motion`]'s job. All OpenCV state stays on the thread that owns the tracker.

use crate::config::{KeyError, Section};
use crate::frame::Frame;
use crate::motion::{self, Aggregate, FeatureVector, FrameMotion, QualityRules};
use opencv::core::{
    Mat, Point2f, Size, TermCriteria, TermCriteria_COUNT, TermCriteria_EPS, Vector,
};
use opencv::prelude::MatTraitConst;
use opencv::{imgproc, video};
use serde::{Deserialize, Serialize};

/// Pyramid levels of the backward (consistency) pass, which starts at the answer.
const BACKWARD_LEVELS: u32 = 0;

/// Tracker settings: also the `[tracker]` config section (config/camscroll.toml).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerParams {
    /// Features requested per frame (the paper: 40).
    #[serde(with = "crate::config::usize_as_u32")]
    pub features: usize,
    /// LK window side, pixels.
    pub window: u32,
    /// Pyramid levels above the full-resolution image.
    pub pyramid_levels: u32,
    /// goodFeaturesToTrack quality level (relative to the best corner).
    pub quality: f64,
    /// Minimum distance between features, pixels.
    pub min_distance: f64,
    /// LK iterations and convergence epsilon.
    pub max_iterations: u32,
    pub epsilon: f64,
    /// LK minimum eigenvalue threshold: features in flatter windows are not tracked. This is
    /// what makes a blank wall 'lost' instead of noise.
    pub min_eigen: f64,
    /// How the per-frame vector is made.
    pub aggregate: Aggregate,
    /// Forward-backward error above which a feature is rejected (median aggregate), pixels.
    #[serde(with = "crate::config::f32_as_f64")]
    pub fb_threshold: f32,
    /// Re-select features when fewer than this fraction of the requested ones survive.
    pub redetect_below: f64,
    /// The quality rules ([`QualityRules`], see [`TrackerParams::rules`]): fewer good features
    /// than this is `lost`.
    #[serde(with = "crate::config::usize_as_u32")]
    pub min_tracked: usize,
    /// A feature within this distance (pixels) of the aggregate counts as an inlier...
    #[serde(with = "crate::config::f32_as_f64")]
    pub inlier_radius: f32,
    /// ...or within this fraction of the aggregate's length, if that is larger.
    #[serde(with = "crate::config::f32_as_f64")]
    pub inlier_relative: f32,
    /// Fewer inliers than this fraction of the good features is `lost`.
    #[serde(with = "crate::config::f32_as_f64")]
    pub min_inlier_ratio: f32,
    /// OpenCV worker threads (cv::setNumThreads); 1 keeps OpenCV on the tracker's thread.
    pub threads: u32,
    /// Frames wider than this are halved (pyrDown) until they fit, and tracked at that size;
    /// motion is scaled back to source pixels. 0 tracks at full resolution always.
    pub max_width: u32,
    /// Pyramid level on which features are selected (0 = full resolution); corners found on a
    /// coarser level are as good to track and cost a quarter per level.
    pub detect_level: u32,
    /// Features are spread over a `spread_grid` x `spread_grid` grid of cells (0 or 1: the
    /// strongest corners wherever they are).
    pub spread_grid: u32,
}

impl Default for TrackerParams {
    fn default() -> Self {
        TrackerParams {
            features: 40,
            window: 13,
            pyramid_levels: 3,
            quality: 0.01,
            min_distance: 8.0,
            max_iterations: 30,
            epsilon: 0.03,
            min_eigen: 1e-3,
            aggregate: Aggregate::Consensus,
            fb_threshold: 0.1,
            redetect_below: 0.75,
            min_tracked: 8,
            inlier_radius: 0.1,
            inlier_relative: 0.05,
            min_inlier_ratio: 0.3,
            threads: 1,
            max_width: 320,
            detect_level: 1,
            spread_grid: 0,
        }
    }
}

impl TrackerParams {
    /// The thresholds that decide whether a frame's estimate is trustworthy.
    pub fn rules(&self) -> QualityRules {
        QualityRules {
            min_tracked: self.min_tracked,
            inlier_radius: self.inlier_radius,
            inlier_relative: self.inlier_relative,
            min_inlier_ratio: self.min_inlier_ratio,
        }
    }

    /// Checks every key of the `[tracker]` section; an error names the key.
    pub fn validate(&self) -> Result<(), KeyError> {
        let s = Section("tracker");
        s.range("features", self.features as f64, 4.0, 2000.0)?;
        s.range("window", f64::from(self.window), 5.0, 101.0)?;
        s.range("pyramid_levels", f64::from(self.pyramid_levels), 0.0, 8.0)?;
        if !(self.quality > 0.0 && self.quality < 1.0) {
            return Err(s.error(
                "quality",
                format!(
                    "{} is out of range (expected more than 0 and less than 1)",
                    self.quality
                ),
            ));
        }
        s.range("min_distance", self.min_distance, 0.0, 1000.0)?;
        s.range(
            "max_iterations",
            f64::from(self.max_iterations),
            1.0,
            1000.0,
        )?;
        s.range("epsilon", self.epsilon, 1e-9, 10.0)?;
        s.range("min_eigen", self.min_eigen, 0.0, 1.0)?;
        s.range_f32("fb_threshold", self.fb_threshold, 1e-3, 100.0)?;
        s.range("redetect_below", self.redetect_below, 0.0, 1.0)?;
        let features = self.features as f64;
        s.range("min_tracked", self.min_tracked as f64, 1.0, features)?;
        s.range_f32("inlier_radius", self.inlier_radius, 1e-3, 100.0)?;
        s.range_f32("inlier_relative", self.inlier_relative, 0.0, 1.0)?;
        s.range_f32("min_inlier_ratio", self.min_inlier_ratio, 0.0, 1.0)?;
        s.range("threads", f64::from(self.threads), 0.0, 64.0)?;
        if self.max_width != 0 && self.max_width < 64 {
            return Err(s.error(
                "max_width",
                format!(
                    "{} is out of range (expected 0 for full resolution, or at least 64)",
                    self.max_width
                ),
            ));
        }
        s.range("spread_grid", f64::from(self.spread_grid), 0.0, 16.0)?;
        let levels = f64::from(self.pyramid_levels);
        s.range("detect_level", f64::from(self.detect_level), 0.0, levels)
    }
}

/// Errors of the tracker: OpenCV refused an operation.
#[derive(Debug, thiserror::Error)]
pub enum TrackerError {
    #[error("OpenCV {what} failed: {source}")]
    OpenCv {
        what: &'static str,
        #[source]
        source: opencv::Error,
    },
    #[error("frame size changed from {old_w}x{old_h} to {new_w}x{new_h}")]
    SizeChanged {
        old_w: u32,
        old_h: u32,
        new_w: u32,
        new_h: u32,
    },
}

fn cv(what: &'static str) -> impl FnOnce(opencv::Error) -> TrackerError {
    move |source| TrackerError::OpenCv { what, source }
}

/// What the tracker measured on one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Device motion (the negated image motion), source pixels per frame. Zero when not reliable.
    pub vx: f64,
    pub vy: f64,
    /// Good features behind the estimate.
    pub tracked: usize,
    pub requested: usize,
    /// Median distance of the features' vectors from the estimate, source pixels.
    pub spread: f64,
    /// Whether motion was measured: false on the first frame of a track (nothing to compare
    /// with yet), which is neither `tracking` nor `lost`.
    pub measured: bool,
    /// Whether the estimate can be trusted (state `tracking`); `false` means `lost`.
    pub reliable: bool,
    /// Whether features were selected anew on this frame.
    pub redetected: bool,
    /// Why the estimate is not reliable, if it is not.
    pub lost_reason: Option<LostReason>,
}

impl Estimate {
    /// `tracked / requested`, at most 1.
    pub fn quality(&self) -> f64 {
        if self.requested == 0 {
            0.0
        } else {
            (self.tracked as f64 / self.requested as f64).min(1.0)
        }
    }
}

/// Why a frame is `lost`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LostReason {
    /// Too few trackable features (blank wall, darkness, blur).
    TooFewFeatures,
    /// The features' vectors disagree (noise, independent motion everywhere).
    Inconsistent,
}

impl LostReason {
    pub fn describe(self) -> &'static str {
        match self {
            LostReason::TooFewFeatures => "too few trackable features",
            LostReason::Inconsistent => "feature motions disagree",
        }
    }
}

/// Builds the LK pyramid (images and derivatives per level) of `image` into `pyramid`;
/// returns the number of levels built.
fn build_pyramid(
    image: &impl opencv::core::ToInputArray,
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

/// KLT tracker state: pyramids, points and scratch buffers, all reused across frames.
pub struct Tracker {
    params: TrackerParams,
    size: Option<(u32, u32)>,
    /// Halved copies of the frame for reduced-resolution tracking, reused.
    down: Vec<Mat>,
    /// Source pixels per tracking pixel (a power of two).
    scale: f64,
    /// The last reliable image motion (tracking pixels), for the forward pass's prediction.
    last_motion: Option<(f32, f32)>,
    /// Feature candidates and the spread grid's cells, reused.
    candidates: Vector<Point2f>,
    cells: Vec<Vec<Point2f>>,
    prev_pyr: Vector<Mat>,
    cur_pyr: Vector<Mat>,
    prev_pts: Vector<Point2f>,
    next_pts: Vector<Point2f>,
    back_pts: Vector<Point2f>,
    status: Vector<u8>,
    back_status: Vector<u8>,
    err: Vector<f32>,
    back_err: Vector<f32>,
    vectors: Vec<FeatureVector>,
    scratch: motion::Scratch,
    criteria: TermCriteria,
}

impl Tracker {
    pub fn new(params: TrackerParams) -> Result<Tracker, TrackerError> {
        opencv::core::set_num_threads(params.threads as i32).map_err(cv("setNumThreads"))?;
        let criteria = TermCriteria::new(
            TermCriteria_COUNT + TermCriteria_EPS,
            params.max_iterations as i32,
            params.epsilon,
        )
        .map_err(cv("TermCriteria"))?;
        Ok(Tracker {
            prev_pts: Vector::with_capacity(params.features),
            next_pts: Vector::with_capacity(params.features),
            back_pts: Vector::with_capacity(params.features),
            status: Vector::with_capacity(params.features),
            back_status: Vector::with_capacity(params.features),
            err: Vector::with_capacity(params.features),
            back_err: Vector::with_capacity(params.features),
            vectors: Vec::with_capacity(params.features),
            scratch: motion::Scratch::default(),
            params,
            size: None,
            down: Vec::new(),
            scale: 1.0,
            last_motion: None,
            candidates: Vector::new(),
            cells: Vec::new(),
            prev_pyr: Vector::new(),
            cur_pyr: Vector::new(),
            criteria,
        })
    }

    pub fn params(&self) -> &TrackerParams {
        &self.params
    }

    /// The per-feature vectors of the last processed frame (empty after the first frame), in
    /// tracking pixels: multiply by [`Tracker::scale`] for source pixels.
    pub fn vectors(&self) -> &[FeatureVector] {
        &self.vectors
    }

    /// Source pixels per tracking pixel: 1 unless frames are wider than `max_width`.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// How many times a frame `width` pixels wide is halved before tracking.
    fn halvings(&self, width: u32) -> usize {
        let mut n = 0;
        let mut w = width;
        while self.params.max_width > 0 && w > self.params.max_width && w >= 64 {
            w = w.div_ceil(2);
            n += 1;
        }
        n
    }

    /// Forgets the previous frame: the next frame starts a new track (after a gap or a rewind).
    pub fn reset(&mut self) {
        self.size = None;
        self.last_motion = None;
        self.prev_pts.clear();
        self.vectors.clear();
    }

    fn win(&self) -> Size {
        Size::new(self.params.window as i32, self.params.window as i32)
    }

    /// Selects features on pyramid level `level` of the current pyramid (whose pyramid holds
    /// image and derivatives per level), in tracking-resolution coordinates.
    fn detect(&mut self, level: usize) -> Result<(), TrackerError> {
        let image = self.cur_pyr.get(2 * level).map_err(cv("pyramid level"))?;
        let factor = (1u32 << level) as f32;
        let grid = self.params.spread_grid as usize;
        // With a spread grid, ask for more candidates and keep the best of each cell in turn,
        // so that features cover the whole view instead of its most textured surface.
        let candidates = if grid > 1 {
            self.params.features * 3
        } else {
            self.params.features
        };
        imgproc::good_features_to_track(
            &image,
            &mut self.candidates,
            candidates as i32,
            self.params.quality,
            self.params.min_distance / f64::from(factor),
            &opencv::core::no_array(),
            3,
            false,
            0.04,
        )
        .map_err(cv("goodFeaturesToTrack"))?;
        self.prev_pts.clear();
        if grid > 1 {
            // Corners come strongest first: deal them into cells, then take round-robin.
            let (w, h) = (image.cols().max(1) as f32, image.rows().max(1) as f32);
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
            while self.prev_pts.len() < self.params.features {
                let mut any = false;
                for cell in &self.cells {
                    if let Some(p) = cell.get(round) {
                        any = true;
                        if self.prev_pts.len() < self.params.features {
                            self.prev_pts.push(Point2f::new(p.x * factor, p.y * factor));
                        }
                    }
                }
                if !any {
                    break;
                }
                round += 1;
            }
        } else {
            for p in self.candidates.iter() {
                self.prev_pts.push(Point2f::new(p.x * factor, p.y * factor));
            }
        }
        Ok(())
    }

    #[allow(clippy::too_many_arguments)]
    fn lk(
        &self,
        from: &Vector<Mat>,
        to: &Vector<Mat>,
        pts: &Vector<Point2f>,
        out: &mut Vector<Point2f>,
        status: &mut Vector<u8>,
        err: &mut Vector<f32>,
        flags: i32,
        levels: u32,
    ) -> Result<(), TrackerError> {
        video::calc_optical_flow_pyr_lk(
            from,
            to,
            pts,
            out,
            status,
            err,
            self.win(),
            levels as i32,
            self.criteria,
            flags,
            self.params.min_eigen,
        )
        .map_err(cv("calcOpticalFlowPyrLK"))
    }

    /// Estimates the device motion between the previous frame and `frame`.
    pub fn process(&mut self, frame: &Frame) -> Result<Estimate, TrackerError> {
        let (w, h) = (frame.width, frame.height);
        let image = Mat::new_rows_cols_with_data::<u8>(h as i32, w as i32, &frame.luma)
            .map_err(cv("Mat from frame"))?;
        let halvings = self.halvings(w);
        if self.down.len() < halvings {
            self.down.resize_with(halvings, Mat::default);
        }
        for i in 0..halvings {
            let (done, rest) = self.down.split_at_mut(i);
            let dst = &mut rest[0];
            let result = match done.last() {
                None => imgproc::pyr_down_def(&image, dst),
                Some(src) => imgproc::pyr_down_def(src, dst),
            };
            result.map_err(cv("pyrDown"))?;
        }
        self.scale = f64::from(1u32 << halvings);
        let (tw, th) = if halvings == 0 {
            (w, h)
        } else {
            let m = &self.down[halvings - 1];
            (m.cols() as u32, m.rows() as u32)
        };
        let win = self.win();
        let levels = self.params.pyramid_levels as i32;
        let built = if halvings == 0 {
            build_pyramid(&image, &mut self.cur_pyr, win, levels)?
        } else {
            build_pyramid(&self.down[halvings - 1], &mut self.cur_pyr, win, levels)?
        };
        let detect_level = (self.params.detect_level as usize).min(built.max(0) as usize);

        let requested = self.params.features;
        let first = match self.size {
            None => true,
            Some((pw, ph)) if (pw, ph) != (w, h) => {
                return Err(TrackerError::SizeChanged {
                    old_w: pw,
                    old_h: ph,
                    new_w: w,
                    new_h: h,
                });
            }
            Some(_) => false,
        };
        self.vectors.clear();
        let mut estimate = Estimate {
            vx: 0.0,
            vy: 0.0,
            tracked: 0,
            requested,
            spread: 0.0,
            measured: !first,
            reliable: false,
            redetected: false,
            lost_reason: Some(LostReason::TooFewFeatures),
        };
        if !first && !self.prev_pts.is_empty() {
            let motion = self.track()?;
            self.last_motion = motion
                .reliable
                .then_some((motion.mx as f32, motion.my as f32));
            estimate.tracked = motion.tracked;
            estimate.reliable = motion.reliable;
            estimate.spread = motion.spread * self.scale;
            if motion.reliable {
                estimate.vx = -motion.mx * self.scale;
                estimate.vy = -motion.my * self.scale;
                estimate.lost_reason = None;
            } else if motion.tracked >= self.params.min_tracked {
                estimate.lost_reason = Some(LostReason::Inconsistent);
            }
            self.keep_good_points(tw, th);
        }

        let survivors = self.prev_pts.len();
        if first
            || !estimate.reliable
            || (survivors as f64) < self.params.redetect_below * requested as f64
        {
            self.detect(detect_level)?;
            estimate.redetected = true;
        }
        if first {
            // Nothing to compare with yet: no motion, no verdict.
            estimate.lost_reason = None;
        }
        self.size = Some((w, h));
        std::mem::swap(&mut self.prev_pyr, &mut self.cur_pyr);
        Ok(estimate)
    }

    /// Tracks `prev_pts` into the current pyramid and aggregates their vectors.
    fn track(&mut self) -> Result<FrameMotion, TrackerError> {
        let mut next = std::mem::take(&mut self.next_pts);
        let mut status = std::mem::take(&mut self.status);
        let mut err = std::mem::take(&mut self.err);
        // Constant-velocity prediction: start each feature where the last motion would put it.
        // Fewer iterations, and motion faster than the pyramid alone could follow.
        let (px, py) = self.last_motion.unwrap_or((0.0, 0.0));
        next.clear();
        for p in self.prev_pts.iter() {
            next.push(Point2f::new(p.x + px, p.y + py));
        }
        // The consensus weighs features by their minimum eigenvalue, which LK reports instead
        // of its patch error on request.
        let weigh = self.params.aggregate == Aggregate::Consensus;
        let eigen_flag = if weigh {
            video::OPTFLOW_LK_GET_MIN_EIGENVALS
        } else {
            0
        };
        let forward = self.lk(
            &self.prev_pyr,
            &self.cur_pyr,
            &self.prev_pts,
            &mut next,
            &mut status,
            &mut err,
            video::OPTFLOW_USE_INITIAL_FLOW | eigen_flag,
            self.params.pyramid_levels,
        );
        self.next_pts = next;
        self.status = status;
        forward?;
        let check_fb = self.params.aggregate != Aggregate::Mean;
        if check_fb {
            // Start the backward pass where a consistent feature must end: its start point.
            let mut back = std::mem::take(&mut self.back_pts);
            back.clear();
            for p in self.prev_pts.iter() {
                back.push(p);
            }
            let mut back_status = std::mem::take(&mut self.back_status);
            let mut back_err = std::mem::take(&mut self.back_err);
            let backward = self.lk(
                &self.cur_pyr,
                &self.prev_pyr,
                &self.next_pts,
                &mut back,
                &mut back_status,
                &mut back_err,
                video::OPTFLOW_USE_INITIAL_FLOW,
                // Seeded at the answer, a consistent feature needs no coarse levels; an
                // inconsistent one fails to converge and is rejected, as it should be.
                BACKWARD_LEVELS,
            );
            self.back_pts = back;
            self.back_status = back_status;
            self.back_err = back_err;
            backward?;
        }
        self.err = err;
        for i in 0..self.prev_pts.len() {
            let p = self.prev_pts.get(i).map_err(cv("points"))?;
            let q = self.next_pts.get(i).map_err(cv("points"))?;
            let found = self.status.get(i).map_err(cv("status"))? == 1;
            let (fb_error, good) = if check_fb {
                let b = self.back_pts.get(i).map_err(cv("points"))?;
                let back_ok = self.back_status.get(i).map_err(cv("status"))? == 1;
                let e = (b.x - p.x).hypot(b.y - p.y);
                (Some(e), found && back_ok && e <= self.params.fb_threshold)
            } else {
                (None, found)
            };
            self.vectors.push(FeatureVector {
                x: p.x,
                y: p.y,
                dx: q.x - p.x,
                dy: q.y - p.y,
                fb_error,
                good: good && q.x.is_finite() && q.y.is_finite(),
                weight: if weigh {
                    self.err.get(i).map_err(cv("min eigenvalues"))?
                } else {
                    1.0
                },
            });
        }
        Ok(motion::aggregate(
            &self.vectors,
            self.params.aggregate,
            &self.params.rules(),
            &mut self.scratch,
        ))
    }

    /// Keeps the tracked positions of the good features (inside the image) for the next frame.
    fn keep_good_points(&mut self, w: u32, h: u32) {
        self.prev_pts.clear();
        let (w, h) = (w as f32, h as f32);
        for (i, v) in self.vectors.iter().enumerate() {
            if !v.good {
                continue;
            }
            if let Ok(q) = self.next_pts.get(i)
                && q.x >= 0.0
                && q.y >= 0.0
                && q.x <= w - 1.0
                && q.y <= h - 1.0
            {
                self.prev_pts.push(q);
            }
        }
    }
}
