//! The tracker's settings: also the `[tracker]` config section.

use crate::config::{KeyError, Section};
use crate::motion::{Aggregate, QualityRules};
use serde::{Deserialize, Serialize};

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
    /// Forward-backward error above which a feature is rejected (median and consensus
    /// aggregates; the mean checks none), pixels.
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
    /// Model fits (`similarity`, `affine`): the forward-backward threshold is this many times
    /// the frame's median forward-backward error, no less than `fb_threshold`...
    #[serde(with = "crate::config::f32_as_f64")]
    pub fb_factor: f32,
    /// ...and no more than this, pixels.
    #[serde(with = "crate::config::f32_as_f64")]
    pub fb_ceiling: f32,
    /// Model fits: the inlier radius is this many times the median residual to the model, no
    /// less than the floor of `inlier_radius` / `inlier_relative`...
    #[serde(with = "crate::config::f32_as_f64")]
    pub inlier_factor: f32,
    /// ...and no more than this, pixels.
    #[serde(with = "crate::config::f32_as_f64")]
    pub inlier_ceiling: f32,
    /// Model fits: minimal samples tried by the least-median-of-squares start.
    pub hypotheses: u32,
    /// Model fits: a frame whose motion differs from the last frame's by more than this many
    /// source pixels (and by more than the last motion itself), or that is incoherent right
    /// after a tracked frame, is taken for a glitch (a torn frame): it scrolls nothing and the
    /// next frame is tracked against the frame before it. 0 turns the rule off.
    pub glitch_jump: f64,
    /// The tracking image is divided by its row means, smoothed over this many rows (a
    /// Gaussian's sigma, tracking pixels): a gain change or flicker bands leave it unchanged.
    /// 0: not normalised (the default; see src/tracker/light.rs).
    pub normalise_sigma: f64,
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
            aggregate: Aggregate::Similarity,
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
            fb_factor: 3.0,
            fb_ceiling: 1.0,
            inlier_factor: 3.0,
            inlier_ceiling: 1.5,
            hypotheses: 24,
            glitch_jump: 12.0,
            normalise_sigma: 0.0,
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
            inlier_factor: self.inlier_factor,
            inlier_ceiling: self.inlier_ceiling,
            hypotheses: self.hypotheses,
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
        self.validate_model(s)?;
        let levels = f64::from(self.pyramid_levels);
        s.range("detect_level", f64::from(self.detect_level), 0.0, levels)
    }

    /// The model fit's keys (issue 12).
    fn validate_model(&self, s: Section) -> Result<(), KeyError> {
        s.range_f32("fb_factor", self.fb_factor, 1.0, 20.0)?;
        s.range_f32("fb_ceiling", self.fb_ceiling, 1e-3, 100.0)?;
        s.range_f32("inlier_factor", self.inlier_factor, 1.0, 20.0)?;
        s.range_f32("inlier_ceiling", self.inlier_ceiling, 1e-3, 100.0)?;
        s.range("hypotheses", f64::from(self.hypotheses), 0.0, 1000.0)?;
        s.range("glitch_jump", self.glitch_jump, 0.0, 10000.0)?;
        s.range("normalise_sigma", self.normalise_sigma, 0.0, 100.0)
    }
}
