//! The tracker's settings: also the `[tracker]` config section.

use crate::motion::{Aggregate, QualityRules, ReadoutSetting};
use crate::settings::{KeyError, Section};
use serde::{Deserialize, Serialize};

/// Tracker settings: also the `[tracker]` config section (config/camscroll.toml).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerParams {
    /// Features requested per frame (the paper: 40).
    #[serde(with = "crate::settings::usize_as_u32")]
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
    #[serde(with = "crate::settings::f32_as_f64")]
    pub fb_threshold: f32,
    /// Re-select features when fewer than this fraction of the requested ones survive.
    pub redetect_below: f64,
    /// The quality rules ([`QualityRules`], see [`TrackerParams::rules`]): fewer good features
    /// than this is `lost`.
    #[serde(with = "crate::settings::usize_as_u32")]
    pub min_tracked: usize,
    /// A feature within this distance (pixels) of the aggregate counts as an inlier...
    #[serde(with = "crate::settings::f32_as_f64")]
    pub inlier_radius: f32,
    /// ...or within this fraction of the aggregate's length, if that is larger.
    #[serde(with = "crate::settings::f32_as_f64")]
    pub inlier_relative: f32,
    /// Fewer inliers than this fraction of the good features is `lost`.
    #[serde(with = "crate::settings::f32_as_f64")]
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
    #[serde(with = "crate::settings::f32_as_f64")]
    pub fb_factor: f32,
    /// ...and no more than this, pixels.
    #[serde(with = "crate::settings::f32_as_f64")]
    pub fb_ceiling: f32,
    /// Model fits: the inlier radius is this many times the median residual to the model, no
    /// less than the floor of `inlier_radius` / `inlier_relative`...
    #[serde(with = "crate::settings::f32_as_f64")]
    pub inlier_factor: f32,
    /// ...and no more than this, pixels.
    #[serde(with = "crate::settings::f32_as_f64")]
    pub inlier_ceiling: f32,
    /// Model fits: minimal samples tried by the least-median-of-squares start.
    pub hypotheses: u32,
    /// The tracking image is divided by its row means, smoothed over this many rows (a
    /// Gaussian's sigma, tracking pixels): a gain change or flicker bands leave it unchanged.
    /// 0: not normalised (the default; see src/tracker/light.rs).
    pub normalise_sigma: f64,
    /// Rolling flicker bands are taken out of the tracking image when the row gain between
    /// two frames varies by at least this much (RMS over the rows, relative) on two frames in
    /// a row (see src/tracker/light.rs). 0: off; 0.1, the default, is the measured setting.
    pub deband: f64,
    /// The rolling readout (a rolling shutter's time from the first row to the last),
    /// milliseconds, or "auto" (estimated from the frames, the default): the motion of a
    /// frame is corrected for it (see src/motion/readout.rs). 0: a global shutter.
    pub readout_ms: ReadoutSetting,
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
            normalise_sigma: 0.0,
            deband: 0.1,
            readout_ms: ReadoutSetting::Auto,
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
    ///
    /// The ranges bound what one frame can cost, whatever is set live (`set`, SIGHUP), at any
    /// frame size: frames are halved to at most `MAX_WIDTH` pixels wide, features are
    /// selected on an image at most `MAX_DETECT_WIDTH` wide, and the Lucas-Kanade work
    /// ([`TrackerParams::lk_work`]) is at most `LK_WORK_BUDGET`. Measured with
    /// `examples/frame_cost.rs` (CPU time, noise, the worst input): at the budget a frame of
    /// noise and one of texture cost 21-31 ms together at 640x480, about one frame period at
    /// 30 fps (config/camscroll.toml gives each range's reason).
    pub fn validate(&self) -> Result<(), KeyError> {
        let s = Section("tracker");
        s.range("features", self.features as f64, 4.0, MAX_FEATURES as f64)?;
        s.range("window", f64::from(self.window), 5.0, f64::from(MAX_WINDOW))?;
        let levels = f64::from(MAX_PYRAMID_LEVELS);
        s.range(
            "pyramid_levels",
            f64::from(self.pyramid_levels),
            0.0,
            levels,
        )?;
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
        let iterations = f64::from(MAX_ITERATIONS);
        s.range(
            "max_iterations",
            f64::from(self.max_iterations),
            1.0,
            iterations,
        )?;
        s.range("epsilon", self.epsilon, MIN_EPSILON, 10.0)?;
        s.range("min_eigen", self.min_eigen, 0.0, 1.0)?;
        s.range_f32("fb_threshold", self.fb_threshold, 1e-3, 100.0)?;
        s.range("redetect_below", self.redetect_below, 0.0, 1.0)?;
        let features = self.features as f64;
        s.range("min_tracked", self.min_tracked as f64, 1.0, features)?;
        s.range_f32("inlier_radius", self.inlier_radius, 1e-3, 100.0)?;
        s.range_f32("inlier_relative", self.inlier_relative, 0.0, 1.0)?;
        s.range_f32("min_inlier_ratio", self.min_inlier_ratio, 0.0, 1.0)?;
        s.range("threads", f64::from(self.threads), 0.0, 16.0)?;
        s.range(
            "max_width",
            f64::from(self.max_width),
            64.0,
            f64::from(MAX_WIDTH),
        )?;
        s.range("spread_grid", f64::from(self.spread_grid), 0.0, 16.0)?;
        let levels = f64::from(self.pyramid_levels);
        s.range("detect_level", f64::from(self.detect_level), 0.0, levels)?;
        self.validate_model(s)?;
        self.check_budget(s)
    }

    /// The Lucas-Kanade work of one frame, in window pixels visited: per feature, per pyramid
    /// level, per iteration, the window plus a fixed overhead (measured: about 64 pixels' worth).
    pub fn lk_work(&self) -> u64 {
        let window = u64::from(self.window);
        self.features as u64
            * u64::from(self.pyramid_levels + 1)
            * u64::from(self.max_iterations)
            * (window * window + 64)
    }

    /// The checks that join several keys: the detection image's width and the LK work.
    fn check_budget(&self, s: Section) -> Result<(), KeyError> {
        let detect = self.max_width >> self.detect_level.min(31);
        if detect > MAX_DETECT_WIDTH {
            return Err(s.error(
                "detect_level",
                format!(
                    "{} selects features on an image {detect} pixels wide (max_width {} halved {} \
                     times), more than {MAX_DETECT_WIDTH}: raise detect_level (and pyramid_levels) \
                     or lower max_width",
                    self.detect_level, self.max_width, self.detect_level
                ),
            ));
        }
        let work = self.lk_work();
        if work > LK_WORK_BUDGET {
            return Err(s.error(
                "max_iterations",
                format!(
                    "features x (pyramid_levels + 1) x max_iterations x (window^2 + 64) is \
                     {} x {} x {} x {} = {work}, more than the budget of {LK_WORK_BUDGET} (one \
                     frame would take too long): lower one of them",
                    self.features,
                    self.pyramid_levels + 1,
                    self.max_iterations,
                    u64::from(self.window).pow(2) + 64
                ),
            ));
        }
        Ok(())
    }

    /// The model fit's keys (issue 12).
    fn validate_model(&self, s: Section) -> Result<(), KeyError> {
        s.range_f32("fb_factor", self.fb_factor, 1.0, 20.0)?;
        s.range_f32("fb_ceiling", self.fb_ceiling, 1e-3, 100.0)?;
        s.range_f32("inlier_factor", self.inlier_factor, 1.0, 20.0)?;
        s.range_f32("inlier_ceiling", self.inlier_ceiling, 1e-3, 100.0)?;
        s.range("hypotheses", f64::from(self.hypotheses), 0.0, 1000.0)?;
        s.range("normalise_sigma", self.normalise_sigma, 0.0, 100.0)?;
        s.range("deband", self.deband, 0.0, 1.0)?;
        match self.readout_ms {
            ReadoutSetting::Auto => Ok(()),
            ReadoutSetting::Millis(ms) => s.range("readout_ms", ms, -1000.0, 1000.0),
        }
    }
}

/// The most features per frame.
pub const MAX_FEATURES: usize = 320;
/// The largest LK window side, pixels.
pub const MAX_WINDOW: u32 = 31;
/// The most pyramid levels above full resolution.
pub const MAX_PYRAMID_LEVELS: u32 = 5;
/// The most LK iterations per level.
pub const MAX_ITERATIONS: u32 = 100;
/// The smallest LK convergence epsilon.
pub const MIN_EPSILON: f64 = 1e-4;
/// The widest tracking image: wider frames are halved until they fit.
pub const MAX_WIDTH: u32 = 640;
/// The widest image features are selected on (`max_width` halved `detect_level` times).
pub const MAX_DETECT_WIDTH: u32 = 160;
/// The most LK work per frame ([`TrackerParams::lk_work`]); the defaults use 1 118 400, and
/// [`MAX_FEATURES`] with the other defaults 8 947 200 (issue 18: 320 features). What a frame at
/// it costs is measured (see [`TrackerParams::validate`]).
pub const LK_WORK_BUDGET: u64 = 9_000_000;

#[cfg(test)]
mod tests {
    use super::*;

    fn with(change: impl FnOnce(&mut TrackerParams)) -> TrackerParams {
        let mut p = TrackerParams::default();
        change(&mut p);
        p
    }

    #[test]
    fn the_most_features_fit_the_lk_budget_with_the_other_defaults() {
        let most = with(|p| p.features = MAX_FEATURES);
        assert_eq!(most.lk_work(), 8_947_200);
        assert!(most.validate().is_ok(), "{:?}", most.validate());
        let e = with(|p| p.features = MAX_FEATURES + 1)
            .validate()
            .unwrap_err();
        assert!(e.to_string().contains("features"), "{e}");
        assert_eq!(TrackerParams::default().lk_work(), 1_118_400);
    }

    #[test]
    fn lk_work_past_the_budget_is_refused_naming_the_product() {
        // 320 x 6 x 52 x (25 + 64) = 8 885 760: allowed; one iteration more is not.
        let edge = with(|p| {
            (p.features, p.window, p.pyramid_levels) = (MAX_FEATURES, 5, 5);
            p.max_iterations = 52;
        });
        assert!(edge.lk_work() <= LK_WORK_BUDGET && edge.validate().is_ok());
        let over = TrackerParams {
            max_iterations: 53,
            ..edge
        };
        assert!(over.lk_work() > LK_WORK_BUDGET);
        let e = over.validate().unwrap_err().to_string();
        assert!(
            e.contains("tracker.max_iterations") && e.contains("320 x 6 x 53 x 89 = 9056640"),
            "{e}"
        );
    }
}
