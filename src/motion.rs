//! From per-feature movement vectors to one movement vector per frame, and the frame's quality.
//!
//! Pure code (no OpenCV): the tracker measures, this module decides. The paper's step 2 is
//! [`Aggregate::Mean`]; camscroll's default is [`Aggregate::Similarity`]: a robust fit of a 2-D
//! motion model ([`fit`]) to the features that pass the tracker's forward-backward check, with
//! inliers judged on their residuals to the model and thresholds that follow the frame's
//! measured noise. The scroll is the model's translation of the content at the frame centre.
//! The translation-only aggregates of before (`consensus`, `median`, `mean`) remain as options.

mod consensus;
mod fit;
mod precision;
mod readout;

pub use fit::{Fit, FitScratch, Model, ModelKind, Stretch, fb_limit, fit};
pub use precision::{significance, standard_error};
pub use readout::{Corrected, Readout, ReadoutSetting};

use serde::{Deserialize, Serialize};

/// How one movement vector is made from the features' vectors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Aggregate {
    /// The paper: the plain mean of every feature found again (no consistency check).
    Mean,
    /// Per-axis median of the features that pass the forward-backward check.
    Median,
    /// The largest group of forward-backward-checked features that move alike (every member
    /// within `inlier_radius` of one of them), re-centred on its median, then the per-axis
    /// interquartile mean (the mean of the middle half, by weight) of that group. With parallax
    /// (a near floor, objects before a wall) the features of one surface agree with each other
    /// and the rest spread out; the median of all of them lands between surfaces. Within the
    /// group the interquartile mean keeps the median's robustness at a lower noise: at rest it
    /// jitters about a fifth less than the median.
    ///
    /// The default before issue 12; translation only, with fixed thresholds: a rotation,
    /// a zoom or a rolling shutter's shear makes its frames `lost`.
    Consensus,
    /// A robust similarity fit (translation, rotation, uniform scale; see [`fit`]) to the
    /// forward-backward-checked features, the forward-backward threshold and the inlier
    /// radius following the frame's measured noise (the default).
    Similarity,
    /// As `Similarity` with a full affine map: also the shear of a rolling shutter and
    /// anisotropic scale.
    Affine,
}

impl Aggregate {
    pub fn name(self) -> &'static str {
        match self {
            Aggregate::Mean => "mean",
            Aggregate::Median => "median",
            Aggregate::Consensus => "consensus",
            Aggregate::Similarity => "similarity",
            Aggregate::Affine => "affine",
        }
    }

    /// The model this aggregate fits, if it fits one (else it is a translation-only rule).
    pub fn model(self) -> Option<ModelKind> {
        match self {
            Aggregate::Similarity => Some(ModelKind::Similarity),
            Aggregate::Affine => Some(ModelKind::Affine),
            Aggregate::Mean | Aggregate::Median | Aggregate::Consensus => None,
        }
    }
}

/// One tracked feature between two consecutive frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureVector {
    /// Position in the previous frame.
    pub x: f32,
    pub y: f32,
    /// Image motion of the feature (next minus previous position), pixels.
    pub dx: f32,
    pub dy: f32,
    /// Distance between the start point and the point tracked forward then back, pixels;
    /// `None` when the backward pass was not run (the `mean` aggregate).
    pub fb_error: Option<f32>,
    /// Found again in the next frame (LK status), and, when checked, consistent forward-backward.
    pub good: bool,
    /// How well the feature's window constrains its motion (the smaller eigenvalue of its
    /// gradient matrix); the consensus estimator weighs features by it. 1 when unknown.
    pub weight: f32,
    /// What the frames before say of the feature, 0 to 1: 1 when it has moved with the
    /// background's model (or is new), low when it has lately been an outlier to it (on an
    /// independently moving object). The model fits weigh it into the sample consensus and
    /// the reweighting (the tracker keeps it per feature; see `src/tracker/prior.rs`).
    pub prior: f32,
}

/// Thresholds that decide whether a frame's estimate is trustworthy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QualityRules {
    /// Fewer good features than this: `lost`.
    pub min_tracked: usize,
    /// A feature within this distance (pixels) of the aggregate counts as an inlier...
    pub inlier_radius: f32,
    /// ...or within this fraction of the aggregate's length, if that is larger (parallax
    /// separates surfaces by a ratio of their speeds, not by a fixed distance).
    pub inlier_relative: f32,
    /// Fewer inliers than this fraction of the good features: `lost` (the vectors disagree, as
    /// on noise or a blank wall).
    pub min_inlier_ratio: f32,
    /// Model fits only: the inlier radius is this many times the median residual (the frame's
    /// measured noise), no less than [`QualityRules::radius`] (the floor)...
    pub inlier_factor: f32,
    /// ...and no more than this, pixels (unless the floor is larger).
    pub inlier_ceiling: f32,
    /// Model fits only: minimal samples tried by the least-median-of-squares start.
    pub hypotheses: u32,
}

impl QualityRules {
    /// The inlier radius around a motion of length `len`.
    pub fn radius(&self, len: f64) -> f64 {
        f64::from(self.inlier_radius).max(f64::from(self.inlier_relative) * len)
    }
}

/// The verdict for one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameMotion {
    /// Image motion at the centre (not yet negated into device motion).
    pub mx: f64,
    pub my: f64,
    /// The image motion as a map about the centre (a translation for the translation-only
    /// aggregates).
    pub model: Model,
    /// Good features used.
    pub tracked: usize,
    /// Inliers around the aggregate.
    pub inliers: usize,
    /// Median distance of the good vectors from the aggregate (or the model), pixels.
    pub spread: f64,
    /// The inlier radius used, pixels: a feature farther from the model is an outlier.
    pub radius: f64,
    /// Whether the estimate passes the quality rules; when false, `mx`/`my` must not be used.
    pub reliable: bool,
    /// The anisotropic terms a rolling readout makes (model fits; zero otherwise).
    pub stretch: Stretch,
    /// The covariance `[xx, xy, yy]` (pixels²) of the measured translation at the centre
    /// (see src/motion/precision.rs); `None` when the features could not give one.
    pub cov: Option<[f64; 3]>,
    /// Not reliable because the motion could not be told from rest: not significant against
    /// its standard error, and that error larger than [`NOISE_SE`] (darkness, noise).
    pub noisy: bool,
    /// The squared standard errors of the translation ([`significance`]).
    pub z2: f64,
}

/// The chance (per frame) that a still frame's translation passes for motion: the level of
/// the significance test ([`critical`]).
pub const FALSE_MOTION: f64 = 1e-5;

/// The squared number of standard errors that a frame's translation must reach to count as
/// motion, with `inliers` behind its covariance and a model with (`linear`) or without a
/// linear part: Hotelling's T² for a 2-D mean at [`FALSE_MOTION`] with `ν` degrees of
/// freedom, `ν (p^(-2/(ν-1)) - 1)` (23 for many inliers; 36 for 31; 320 for 9), so that few
/// inliers, whose spread is itself uncertain, must show more. Below it the frame is at rest
/// (its translation is 0). At rest in noise and darkness the χ² is as due (median 1.1-1.7
/// where 1.39 is due, the `significance_survey` test) but a plain χ² threshold of 16 or 25 was
/// passed by frames of a dark still view with 9-19 inliers.
pub fn critical(inliers: usize, linear: bool) -> f64 {
    let nu = inliers.saturating_sub(if linear { 3 } else { 1 }).max(2) as f64;
    nu * (FALSE_MOTION.powf(-2.0 / (nu - 1.0)) - 1.0)
}

/// A frame whose translation is not significant and whose standard error (per axis, tracking
/// pixels) is above this is `lost`: it cannot tell rest from a slow move (pure noise, a dark
/// room). Measured on the dark rest clips (docs/bench).
pub const NOISE_SE: f64 = 0.15;

impl FrameMotion {
    /// The motion judged against its standard error: a translation that is not significant
    /// is rest (0; the rotation and zoom, tested by the fit's own F-test, are kept); with a
    /// large standard error the frame is not reliable (`noisy`): the fit's F-test is fooled by
    /// noise as its inliers are.
    ///
    /// The covariance from the inliers alone overstates the precision where the fit chose them
    /// out of many: in noise, the densest group of scattered vectors agrees within itself
    /// wherever it lies (measured on dark rest frames: a median χ² of 21 where 1.4 is due,
    /// with 12 inliers of 27). It is scaled by (`considered` / inliers)², `considered` the good
    /// features not known to move on their own.
    fn judged(mut self, considered: usize) -> FrameMotion {
        if !self.reliable {
            return self;
        }
        let Some(cov) = self.cov else {
            return self;
        };
        let chosen = (considered as f64 / self.inliers.max(1) as f64)
            .max(1.0)
            .powi(2);
        let cov = cov.map(|c| c * chosen);
        self.cov = Some(cov);
        self.z2 = significance((self.mx, self.my), &cov);
        if self.z2 >= critical(self.inliers, self.model.l != [0.0; 4]) {
            return self;
        }
        (self.mx, self.my, self.model.tx, self.model.ty) = (0.0, 0.0, 0.0, 0.0);
        if standard_error(&cov) > NOISE_SE {
            (self.reliable, self.noisy) = (false, true);
        }
        self
    }

    /// The standard error of one axis of the translation (pixels; see
    /// [`standard_error`]), infinite when unknown.
    pub fn se(&self) -> f64 {
        self.cov.map_or(f64::INFINITY, |c| standard_error(&c))
    }
}

/// Aggregates the good vectors in `features` of a frame whose centre is `centre`. `scratch` is
/// reused between calls so that no allocation happens per frame.
pub fn aggregate(
    features: &[FeatureVector],
    method: Aggregate,
    rules: &QualityRules,
    centre: (f64, f64),
    scratch: &mut Scratch,
) -> FrameMotion {
    let tracked = features.iter().filter(|f| f.good).count();
    let nothing = FrameMotion {
        mx: 0.0,
        my: 0.0,
        model: Model::translation(centre, 0.0, 0.0),
        tracked,
        inliers: 0,
        spread: 0.0,
        radius: 0.0,
        reliable: false,
        stretch: Stretch::default(),
        cov: None,
        noisy: false,
        z2: 0.0,
    };
    if tracked == 0 {
        return nothing;
    }
    let Some(kind) = method.model() else {
        let m = translation(features, method, rules, centre, scratch);
        // The paper's mean stays the paper's: its motion is the mean, significant or not (its
        // standard error is reported all the same).
        if method == Aggregate::Mean {
            return m;
        }
        return m.judged(tracked);
    };
    let Some(f) = fit(features, kind, rules, centre, &mut scratch.fit) else {
        return nothing;
    };
    FrameMotion {
        mx: f.model.tx,
        my: f.model.ty,
        model: f.model,
        tracked,
        inliers: f.inliers,
        spread: f.spread,
        radius: f.radius,
        stretch: f.stretch,
        cov: f.cov,
        noisy: false,
        z2: 0.0,
        // Features known to move on their own (an object) do not count against coherence.
        reliable: model_verdict(tracked - f.known, f.inliers, rules),
    }
    .judged(tracked - f.known)
}

/// Whether `inliers` of `tracked` good features pass the quality rules (for a model fit, the
/// inliers must also be `min_tracked` at least: a model on fewer is no evidence).
fn model_verdict(tracked: usize, inliers: usize, rules: &QualityRules) -> bool {
    inliers >= rules.min_tracked && verdict(tracked, inliers, rules)
}

/// Whether `inliers` of `tracked` good features pass the quality rules.
fn verdict(tracked: usize, inliers: usize, rules: &QualityRules) -> bool {
    tracked >= rules.min_tracked
        && inliers as f64 >= f64::from(rules.min_inlier_ratio) * tracked as f64
}

/// The translation-only aggregates (`mean`, `median`, `consensus`), as before issue 12.
fn translation(
    features: &[FeatureVector],
    method: Aggregate,
    rules: &QualityRules,
    centre: (f64, f64),
    scratch: &mut Scratch,
) -> FrameMotion {
    let good = || features.iter().filter(|f| f.good);
    let tracked = good().count();
    let (mx, my) = match method {
        Aggregate::Mean => {
            let (sx, sy) = good().fold((0.0f64, 0.0f64), |(sx, sy), f| {
                (sx + f64::from(f.dx), sy + f64::from(f.dy))
            });
            (sx / tracked as f64, sy / tracked as f64)
        }
        Aggregate::Median => {
            let values = &mut scratch.values;
            values.clear();
            values.extend(good().map(|f| f64::from(f.dx)));
            let mx = median(values);
            values.clear();
            values.extend(good().map(|f| f64::from(f.dy)));
            let my = median(values);
            (mx, my)
        }
        Aggregate::Consensus | Aggregate::Similarity | Aggregate::Affine => {
            let near = |a: &FeatureVector, b: &FeatureVector| {
                let r = rules.radius(f64::from(a.dx).hypot(f64::from(a.dy)));
                consensus::near((a.dx, a.dy), (b.dx, b.dy), r)
            };
            // The feature with the most neighbours; the first one on ties (deterministic).
            let best = consensus::best_centre(features, |len| rules.radius(len), &mut scratch.tree);
            let centre = good()
                .nth(best.expect("tracked > 0"))
                .expect("a good feature");
            let pairs = &mut scratch.pairs;
            let (mx, my) = weighted_median_2d(good().filter(|b| near(centre, b)), pairs);
            // Re-centre once: the group around its own median, not around one noisy member.
            let r = rules.radius(mx.hypot(my));
            let close =
                |f: &&FeatureVector| (f64::from(f.dx) - mx).hypot(f64::from(f.dy) - my) <= r;
            if good().any(|f| close(&f)) {
                weighted_trimmed_mean_2d(good().filter(close), pairs)
            } else {
                (mx, my)
            }
        }
    };
    let values = &mut scratch.values;
    values.clear();
    values.extend(good().map(|f| (f64::from(f.dx) - mx).hypot(f64::from(f.dy) - my)));
    let radius = rules.radius(mx.hypot(my));
    let inliers = values.iter().filter(|d| **d <= radius).count();
    // The mean weighs every good feature; the other rules their inliers.
    let near = |f: &FeatureVector| {
        method == Aggregate::Mean || (f64::from(f.dx) - mx).hypot(f64::from(f.dy) - my) <= radius
    };
    let cov = precision::covariance(
        good().map(|f| precision::Residual {
            u: 0.0,
            v: 0.0,
            rx: f64::from(f.dx) - mx,
            ry: f64::from(f.dy) - my,
            w: if near(f) { 1.0 } else { 0.0 },
        }),
        precision::Params::Translation,
    );
    let spread = median(values);
    FrameMotion {
        mx,
        my,
        model: Model::translation(centre, mx, my),
        reliable: verdict(tracked, inliers, rules),
        tracked,
        inliers,
        spread,
        radius,
        stretch: Stretch::default(),
        cov,
        noisy: false,
        z2: 0.0,
    }
}

/// Buffers reused between calls of [`aggregate`], so that no allocation happens per frame.
#[derive(Debug, Default)]
pub struct Scratch {
    values: Vec<f64>,
    pairs: Vec<(f64, f64)>,
    tree: consensus::TreeScratch,
    fit: FitScratch,
}

/// Per-axis median of the features' vectors, each weighted by its `weight`.
fn weighted_median_2d<'a>(
    features: impl Iterator<Item = &'a FeatureVector> + Clone,
    v: &mut Vec<(f64, f64)>,
) -> (f64, f64) {
    per_axis(features, v, |v, total| {
        let mut acc = 0.0;
        for (i, (x, w)) in v.iter().enumerate() {
            acc += w;
            if acc >= total / 2.0 {
                // Exactly half: the midpoint with the next value, as the plain median does.
                if (acc - total / 2.0).abs() < 1e-12 * total && i + 1 < v.len() {
                    return (x + v[i + 1].0) / 2.0;
                }
                return *x;
            }
        }
        v.last().map_or(0.0, |p| p.0)
    })
}

/// Per-axis interquartile mean: the weighted mean of the middle half (by weight) of the
/// features' vectors, a weight straddling a quartile counting with the part inside.
fn weighted_trimmed_mean_2d<'a>(
    features: impl Iterator<Item = &'a FeatureVector> + Clone,
    v: &mut Vec<(f64, f64)>,
) -> (f64, f64) {
    per_axis(features, v, |v, total| {
        let (lo, hi) = (total * TRIM, total * (1.0 - TRIM));
        let (mut acc, mut sum, mut wsum) = (0.0, 0.0, 0.0);
        for (x, w) in v.iter() {
            // The part of this weight's interval [acc, acc + w] inside [lo, hi].
            let part = (acc + w).min(hi) - acc.max(lo);
            if part > 0.0 {
                sum += x * part;
                wsum += part;
            }
            acc += w;
        }
        if wsum > 0.0 {
            sum / wsum
        } else {
            v.first().map_or(0.0, |p| p.0)
        }
    })
}

/// `statistic` of the features' x and of their y components: it gets the (value, weight)
/// pairs of one axis sorted by value (in `v`, reused), and their total weight.
fn per_axis<'a>(
    features: impl Iterator<Item = &'a FeatureVector> + Clone,
    v: &mut Vec<(f64, f64)>,
    statistic: impl Fn(&[(f64, f64)], f64) -> f64,
) -> (f64, f64) {
    let mut axis = |pick: fn(&FeatureVector) -> f32| {
        v.clear();
        v.extend(
            features
                .clone()
                .map(|f| (f64::from(pick(f)), f64::from(f.weight).max(1e-12))),
        );
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        let total: f64 = v.iter().map(|p| p.1).sum();
        statistic(v, total)
    };
    let x = axis(|f| f.dx);
    (x, axis(|f| f.dy))
}

/// The fraction of the weight trimmed at each end by [`weighted_trimmed_mean_2d`].
const TRIM: f64 = 0.25;

/// Median of `values` (reordered in place); the mean of the two middle values for an even count.
pub fn median(values: &mut [f64]) -> f64 {
    let n = values.len();
    if n == 0 {
        return 0.0;
    }
    let mid = n / 2;
    let (lower, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    let m = *m;
    if n % 2 == 1 {
        m
    } else {
        let below = lower.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (below + m) / 2.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RULES: QualityRules = QualityRules {
        min_tracked: 3,
        inlier_radius: 0.5,
        inlier_relative: 0.0,
        min_inlier_ratio: 0.5,
        inlier_factor: 3.0,
        inlier_ceiling: 2.0,
        hypotheses: 32,
    };

    /// A good feature at the origin moving by (`dx`, `dy`).
    pub(super) fn v(dx: f32, dy: f32) -> FeatureVector {
        FeatureVector {
            x: 0.0,
            y: 0.0,
            dx,
            dy,
            fb_error: None,
            good: true,
            weight: 1.0,
            prior: 1.0,
        }
    }

    #[test]
    fn mean_is_the_plain_mean_of_good_features() {
        let mut fs = vec![v(1.0, 2.0), v(2.0, 4.0), v(6.0, -3.0)];
        fs.push(FeatureVector {
            good: false,
            ..v(100.0, 100.0)
        });
        let m = aggregate(
            &fs,
            Aggregate::Mean,
            &RULES,
            (0.0, 0.0),
            &mut Scratch::default(),
        );
        assert_eq!(m.mx, 3.0);
        assert_eq!(m.my, 1.0);
        assert_eq!(m.tracked, 3);
    }

    #[test]
    fn median_ignores_a_minority_of_outliers() {
        let mut fs: Vec<_> = (0..7).map(|i| v(2.0 + 0.01 * i as f32, -1.0)).collect();
        fs.extend([v(40.0, 40.0), v(-30.0, 10.0), v(15.0, -9.0)]);
        let m = aggregate(
            &fs,
            Aggregate::Median,
            &RULES,
            (0.0, 0.0),
            &mut Scratch::default(),
        );
        assert!((m.mx - 2.035).abs() < 1e-6, "{m:?}");
        assert_eq!(m.my, -1.0);
        assert_eq!(m.inliers, 7);
        assert!(m.reliable);
        // The mean is dragged away by the same outliers: the paper's weakness.
        let mean = aggregate(
            &fs,
            Aggregate::Mean,
            &RULES,
            (0.0, 0.0),
            &mut Scratch::default(),
        );
        assert!((mean.mx - 2.0).abs() > 1.0);
    }

    #[test]
    fn consensus_finds_the_largest_coherent_group() {
        // A wall (12 features at 1.0 px) and a near floor whose features spread from 1.2 to
        // 2.6 px (16 of them): the median of all lands on the floor; the consensus on the wall.
        let mut fs: Vec<_> = (0..12)
            .map(|i| v(1.0 + 0.01 * (i % 3) as f32, 0.0))
            .collect();
        fs.extend((0..16).map(|i| v(1.2 + 0.09 * i as f32, 0.0)));
        let rules = QualityRules {
            min_inlier_ratio: 0.3,
            ..RULES
        };
        let c = aggregate(
            &fs,
            Aggregate::Consensus,
            &rules,
            (0.0, 0.0),
            &mut Scratch::default(),
        );
        assert!((c.mx - 1.01).abs() < 0.02, "{c:?}");
        assert!(c.reliable);
        let m = aggregate(
            &fs,
            Aggregate::Median,
            &rules,
            (0.0, 0.0),
            &mut Scratch::default(),
        );
        assert!(m.mx > 1.2, "{m:?}");
    }

    #[test]
    fn consensus_weighs_features_by_how_well_they_are_constrained() {
        // Ten agreeing features: six weak ones at 1.04, four strong ones at 1.00 (enough for
        // the motion to be significant).
        let mut fs: Vec<_> = (0..6)
            .map(|_| FeatureVector {
                weight: 0.1,
                prior: 1.0,
                ..v(1.04, 0.0)
            })
            .collect();
        fs.extend((0..4).map(|_| FeatureVector {
            weight: 10.0,
            prior: 1.0,
            ..v(1.0, 0.0)
        }));
        let c = aggregate(
            &fs,
            Aggregate::Consensus,
            &RULES,
            (0.0, 0.0),
            &mut Scratch::default(),
        );
        assert!((c.mx - 1.0).abs() < 1e-6, "{c:?}");
        // Unweighted, the median is a weak feature's value.
        let m = aggregate(
            &fs,
            Aggregate::Median,
            &RULES,
            (0.0, 0.0),
            &mut Scratch::default(),
        );
        assert!((m.mx - 1.04).abs() < 1e-6, "{m:?}");
    }

    #[test]
    fn disagreeing_vectors_are_not_reliable() {
        let fs: Vec<_> = (0..10)
            .map(|i| v((i as f32 * 2.3) % 5.0 - 2.5, (i as f32 * 1.7) % 4.0 - 2.0))
            .collect();
        let m = aggregate(
            &fs,
            Aggregate::Median,
            &RULES,
            (0.0, 0.0),
            &mut Scratch::default(),
        );
        assert!(!m.reliable, "{m:?}");
        assert!(m.spread > 0.5);
    }

    #[test]
    fn too_few_features_are_not_reliable() {
        let m = aggregate(
            &[v(1.0, 1.0), v(1.0, 1.0)],
            Aggregate::Median,
            &RULES,
            (0.0, 0.0),
            &mut Scratch::default(),
        );
        assert!(!m.reliable);
        let none = aggregate(
            &[],
            Aggregate::Median,
            &RULES,
            (0.0, 0.0),
            &mut Scratch::default(),
        );
        assert_eq!(
            (none.mx, none.my, none.tracked, none.reliable),
            (0.0, 0.0, 0, false)
        );
    }

    #[test]
    fn median_of_even_and_odd_counts() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&mut []), 0.0);
    }

    #[test]
    fn interquartile_mean_trims_a_quarter_of_the_weight_at_each_end() {
        let mut pairs = Vec::new();
        // Equal weights: the mean of the middle four of eight values.
        let fs: Vec<_> = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0]
            .iter()
            .map(|&x| v(x, -x))
            .collect();
        let (x, y) = weighted_trimmed_mean_2d(fs.iter(), &mut pairs);
        assert!(
            (x - 3.5).abs() < 1e-12 && (y + 3.5).abs() < 1e-12,
            "{x} {y}"
        );
        // A weight straddling a quartile counts with its part inside: weights 1, 2, 1 give the
        // middle value 2 of total 4 the interval [1, 3], exactly the middle half.
        let mut fs = [v(0.0, 0.0), v(10.0, 0.0), v(20.0, 0.0)];
        fs[1].weight = 2.0;
        let (x, _) = weighted_trimmed_mean_2d(fs.iter(), &mut pairs);
        assert!((x - 10.0).abs() < 1e-12, "{x}");
        // With three equal weights the middle half is [0.75, 2.25]: a quarter of the first
        // and last, all of the middle one.
        fs[1].weight = 1.0;
        let (x, _) = weighted_trimmed_mean_2d(fs.iter(), &mut pairs);
        let expected = (0.25 * 0.0 + 1.0 * 10.0 + 0.25 * 20.0) / 1.5;
        assert!((x - expected).abs() < 1e-12, "{x} vs {expected}");
        // One feature: itself.
        let (x, y) = weighted_trimmed_mean_2d([v(1.5, -2.5)].iter(), &mut pairs);
        assert_eq!((x, y), (1.5, -2.5));
    }
}
