//! The tracker's settings.

use crate::motion::{Aggregate, QualityRules};

/// Tracker settings (validated by the config module).
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerParams {
    /// Features requested per frame (the paper: 40).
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
    pub fb_threshold: f32,
    /// Re-select features when fewer than this fraction of the requested ones survive.
    pub redetect_below: f64,
    pub rules: QualityRules,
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
            rules: QualityRules {
                min_tracked: 8,
                inlier_radius: 0.1,
                inlier_relative: 0.05,
                min_inlier_ratio: 0.3,
            },
            threads: 1,
            max_width: 320,
            detect_level: 1,
            spread_grid: 0,
        }
    }
}
