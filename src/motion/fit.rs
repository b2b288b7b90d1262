//! The robust 2-D motion model (issue 12): a similarity (translation, rotation, uniform
//! scale) or an affine map (adding the shear a rolling shutter makes) fitted to the features'
//! vectors. Pure code: the tracker measures, this fits.
//!
//! The fit, on `n` good features, is O(n) per step: a sample consensus over a fixed number of
//! minimal samples (two features for a similarity, three for an affine map, drawn by a
//! deterministic generator, plus the per-axis median translation), each candidate's residual
//! scale its least quantile of squares and the winner the candidate of least truncated cost
//! (MSAC) at the radius the smallest scale implies, so that 30 % coherent inliers among
//! scattered outliers still win; then a few
//! iteratively reweighted least-squares steps with Tukey's biweight, whose radius follows the
//! measured residual scale (the median residual times `inlier_factor`, between a floor and a
//! ceiling). Inliers are the features within that radius of the model.

use super::precision::{self, Params, Residual};
use super::{FeatureVector, QualityRules, median};

/// A feature whose prior is below this is known to move on its own (see [`Fit::known`]).
const KNOWN_PRIOR: f64 = 0.5;
/// The reweighting steps after the sample consensus.
const IRLS_STEPS: usize = 4;
/// Below this mean squared distance of the features from their centroid (pixels²), rotation
/// and scale are not measurable and the model is a translation.
const MIN_SPREAD_SQ: f64 = 16.0;

/// The model's family.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelKind {
    /// Translation, rotation and uniform scale (4 parameters).
    Similarity,
    /// Any linear map and a translation (6 parameters): also shear and anisotropic scale.
    Affine,
}

impl ModelKind {
    /// Features in a minimal sample.
    fn sample_size(self) -> usize {
        match self {
            ModelKind::Similarity => 2,
            ModelKind::Affine => 3,
        }
    }

    fn parameters(self) -> usize {
        2 * self.sample_size()
    }
}

/// Image motion as a map about a centre `c`: the feature at `p` moves by
/// `t + L (p - c)`, where `L = A - I` for the map `A` of the content about `c`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Model {
    /// The centre (the frame's centre), pixels.
    pub cx: f64,
    pub cy: f64,
    /// Image motion of the content at the centre, pixels.
    pub tx: f64,
    pub ty: f64,
    /// `A - I`, row-major: `[a11 - 1, a12, a21, a22 - 1]` (x right, y down).
    pub l: [f64; 4],
}

impl Model {
    /// A pure translation by (`tx`, `ty`) about centre (`cx`, `cy`).
    pub fn translation((cx, cy): (f64, f64), tx: f64, ty: f64) -> Model {
        Model {
            cx,
            cy,
            tx,
            ty,
            l: [0.0; 4],
        }
    }

    /// The image motion of the content at (`x`, `y`).
    pub fn flow(&self, x: f64, y: f64) -> (f64, f64) {
        let (u, v) = (x - self.cx, y - self.cy);
        let l = &self.l;
        (self.tx + l[0] * u + l[1] * v, self.ty + l[2] * u + l[3] * v)
    }

    /// Rotation of the content, radians per frame: positive when it turns counter-clockwise on
    /// screen. The angle of the similarity nearest to `A`; image y points down, so a turn that
    /// is counter-clockwise on screen is a negative angle in image coordinates.
    pub fn rotation(&self) -> f64 {
        let l = &self.l;
        let (a11, a22) = (1.0 + l[0], 1.0 + l[3]);
        -(l[2] - l[1]).atan2(a11 + a22)
    }

    /// Relative scale change of the content per frame: 0.01 = it grew 1 % (the square root
    /// of the area change, for an affine map).
    pub fn zoom(&self) -> f64 {
        let l = &self.l;
        let det = (1.0 + l[0]) * (1.0 + l[3]) - l[1] * l[2];
        det.max(0.0).sqrt() - 1.0
    }

    /// The same map with a centre and translation `k` times as large (pixels `k` times as
    /// small): the map is unchanged by a change of pixel size.
    pub fn scaled(&self, k: f64) -> Model {
        Model {
            cx: self.cx * k,
            cy: self.cy * k,
            tx: self.tx * k,
            ty: self.ty * k,
            l: self.l,
        }
    }

    /// The motion over `n` frames at this rate, to first order (a prediction).
    pub fn times(&self, n: f64) -> Model {
        Model {
            tx: self.tx * n,
            ty: self.ty * n,
            l: self.l.map(|x| x * n),
            ..*self
        }
    }
}

/// One good feature about the centre: position relative to it and its vector, pixels.
#[derive(Debug, Clone, Copy)]
struct Point {
    u: f64,
    v: f64,
    dx: f64,
    dy: f64,
    /// How well the feature's window constrains its motion (its `weight`) times its `prior`.
    w: f64,
    /// What the frames before say of it (its `prior`).
    prior: f64,
}

/// Buffers of the fit, reused between frames.
#[derive(Debug, Default)]
pub struct FitScratch {
    points: Vec<Point>,
    residuals: Vec<f64>,
    sorted: Vec<f64>,
    weights: Vec<f64>,
    pairs: Vec<(f64, f64)>,
    /// The candidate models of the sample consensus.
    candidates: Vec<Model>,
    /// Their residuals, candidate after candidate (`points.len()` each), and their costs.
    candidate_residuals: Vec<f64>,
    costs: Vec<f64>,
    /// A minimal sample: its points' indices (ascending, distinct) and the points.
    sample: Vec<usize>,
    sample_points: Vec<Point>,
}

/// What the fit found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    pub model: Model,
    /// Features within `radius` of the model.
    pub inliers: usize,
    /// Outliers that the frames before already knew (prior below 0.5): features
    /// on an independently moving object, which say nothing against the frame's coherence.
    pub known: usize,
    /// The median distance of the features' vectors from the model, pixels.
    pub spread: f64,
    /// The inlier radius used, pixels.
    pub radius: f64,
    /// The frame's anisotropic terms, which a rolling readout makes (see [`Stretch`]).
    pub stretch: Stretch,
    /// The covariance `[xx, xy, yy]` (pixels²) of the translation at the centre, from the last
    /// reweighting step (see src/motion/precision.rs); `None` when the features cannot give one.
    pub cov: Option<[f64; 3]>,
}

/// The anisotropic part of a frame's motion, which the similarity cannot hold and a rolling
/// readout makes (issue 12): with rows read one after the other, a change of velocity `Δu`
/// (pixels per frame) between two frames adds `ρ Δu_x / H` to the affine map's `b` and
/// `ρ Δu_y / H` to its `d` (`L = [[a, b], [c, d]]`, `dx = a x + b y`, `dy = c x + d y`; `ρ`
/// the readout over the frame period, `H` the rows), while a rotation (`b = -c`) and a zoom
/// (`a = d`) cancel in `b + c` and `d - a`. Measured by least squares (not robustly: on a
/// frame whose readout spans a change of velocity the rows move by a kinked profile, and
/// only its mean slope adds up over frames to `ρ` times the change) over the features not
/// known to move on their own, gross outliers left out.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stretch {
    /// `H (b + c)` and `H (d - a)` of the least-squares affine map, pixels: `ρ Δu` for a
    /// rolling readout. Zero when not measured.
    pub skew: [f64; 2],
    /// The share of a row shift (`b`) and a vertical stretch (`d`) that the similarity fit took
    /// as its rotation and zoom (`Σ v² / Σ (u² + v²)` of its weighted features), 0 to 1.
    pub share: f64,
    /// Whether the features spread enough over the rows to measure it.
    pub measured: bool,
}

/// Fits a `kind` model about `centre` to the good features, robustly (see the module docs).
/// `None` with fewer good features than a minimal sample.
pub fn fit(
    features: &[FeatureVector],
    kind: ModelKind,
    rules: &QualityRules,
    centre: (f64, f64),
    s: &mut FitScratch,
) -> Option<Fit> {
    // The frame's rows (the centre is at (rows - 1) / 2).
    let rows = 2.0 * centre.1 + 1.0;
    s.points.clear();
    s.points
        .extend(features.iter().filter(|f| f.good).map(|f| Point {
            u: f64::from(f.x) - centre.0,
            v: f64::from(f.y) - centre.1,
            dx: f64::from(f.dx),
            dy: f64::from(f.dy),
            w: f64::from(f.weight).max(1e-12) * f64::from(f.prior).clamp(1e-3, 1.0),
            prior: f64::from(f.prior).clamp(1e-3, 1.0),
        }));
    let n = s.points.len();
    if n < kind.sample_size() {
        return None;
    }
    let (mut model, ambiguity) = sample_consensus(kind, centre, rules, s);
    let mut radius = 0.0;
    for _ in 0..IRLS_STEPS {
        radius = inlier_radius(&model, kind, rules, s);
        s.weights.clear();
        let weighted = s.residuals.iter().zip(&s.points);
        s.weights
            .extend(weighted.map(|(&r, p)| tukey(r, radius) * p.w));
        match solve(kind, &s.points, &s.weights) {
            Some((tx, ty, l)) => model = Model { tx, ty, l, ..model },
            None => break,
        }
    }
    residuals(&model, s);
    if let Some(t) = plainer(&model, kind, radius, s) {
        model = t;
        residuals(&model, s);
    }
    let inliers = s.residuals.iter().filter(|&&r| r <= radius).count();
    let known = (s.residuals.iter().zip(&s.points))
        .filter(|(r, p)| **r > radius && p.prior < KNOWN_PRIOR)
        .count();
    s.sorted.clear();
    s.sorted.extend_from_slice(&s.residuals);
    let spread = median(&mut s.sorted);
    // The fit's own precision, and how far apart the candidates lie that explain the features
    // about as well (in noise, anywhere in the scatter).
    let cov = covariance(&model, kind, radius, s).map(|c| {
        [
            c[0] + ambiguity[0],
            c[1] + ambiguity[1],
            c[2] + ambiguity[2],
        ]
    });
    let stretch = stretch(&model, radius, rows, s);
    Some(Fit {
        model,
        inliers,
        known,
        spread,
        radius,
        stretch,
        cov,
    })
}

/// The covariance of `model`'s translation at the centre (its residuals in `s.residuals`,
/// radius `radius`), with the weights of its last reweighting step: a translation's when the
/// model has no linear part (the F-test or the geometry made it one).
fn covariance(model: &Model, kind: ModelKind, radius: f64, s: &FitScratch) -> Option<[f64; 3]> {
    let params = match kind {
        _ if model.l == [0.0; 4] => Params::Translation,
        ModelKind::Similarity => Params::Similarity,
        ModelKind::Affine => Params::Affine,
    };
    let features = s.points.iter().zip(&s.residuals).map(|(p, &r)| {
        let (fx, fy) = model.flow(p.u + model.cx, p.v + model.cy);
        Residual {
            u: p.u,
            v: p.v,
            rx: p.dx - fx,
            ry: p.dy - fy,
            w: tukey(r, radius) * p.w,
        }
    });
    precision::covariance(features, params)
}

/// A feature farther than this many inlier radii from the model (and [`STRETCH_GATE_PX`]
/// plus half its translation) is a gross outlier for [`Stretch`].
const STRETCH_GATE_FACTOR: f64 = 8.0;
/// See [`STRETCH_GATE_FACTOR`], pixels.
const STRETCH_GATE_PX: f64 = 3.0;

/// The frame's [`Stretch`] about `model` (its residuals in `s.residuals`, its inlier radius
/// `radius`), for a frame of `rows` rows.
fn stretch(model: &Model, radius: f64, rows: f64, s: &mut FitScratch) -> Stretch {
    let gate = (STRETCH_GATE_FACTOR * radius).max(STRETCH_GATE_PX + 0.5 * model.tx.hypot(model.ty));
    s.weights.clear();
    let weighted = s.residuals.iter().zip(&s.points);
    s.weights.extend(weighted.map(|(&r, p)| {
        if r <= gate && p.prior >= KNOWN_PRIOR {
            p.w
        } else {
            0.0
        }
    }));
    let Some(m) = Moments::of(&s.points, &s.weights) else {
        return Stretch::default();
    };
    let det = m.uu * m.vv - m.uv * m.uv;
    if (m.uu + m.vv) / m.w < MIN_SPREAD_SQ || det < 0.05 * (m.uu * m.vv) || det <= 0.0 {
        return Stretch::default();
    }
    let inv = |p: f64, q: f64| ((m.vv * p - m.uv * q) / det, (m.uu * q - m.uv * p) / det);
    let (a, b) = inv(m.ux, m.vx);
    let (c, d) = inv(m.uy, m.vy);
    // The similarity's own weights give the share it absorbed.
    s.weights.clear();
    let weighted = s.residuals.iter().zip(&s.points);
    s.weights
        .extend(weighted.map(|(&r, p)| tukey(r, radius) * p.w));
    let share = Moments::of(&s.points, &s.weights).map_or(0.0, |m| m.vv / (m.uu + m.vv));
    Stretch {
        skew: [rows * (b + c), rows * (d - a)],
        share: if share.is_finite() { share } else { 0.0 },
        measured: true,
    }
}

/// The F statistic above which rotation and scale (or the affine map's linear part) count as
/// measured: below it, the frame's residuals do not show them apart from its noise.
/// Measured on the stress clips (low light: 1.44 % module error with the similarity always,
/// 1.18 % at 6, 1.00 % at 10 and 20; tremor, roll, zoom unchanged).
const F_CRITICAL: f64 = 10.0;

/// Model selection: the translation that `model`'s own robust weights (from the residuals in
/// `s.residuals`, radius `radius`) give, if the linear part is not significant for the frame's
/// noise (an F-test on the weighted residual sums of squares); `None` to keep `model`.
fn plainer(model: &Model, kind: ModelKind, radius: f64, s: &mut FitScratch) -> Option<Model> {
    if model.l == [0.0; 4] {
        return None;
    }
    s.weights.clear();
    let weighted = s.residuals.iter().zip(&s.points);
    s.weights
        .extend(weighted.map(|(&r, p)| tukey(r, radius) * p.w));
    let (mut w, mut sx, mut sy, mut rss, mut n) = (0.0, 0.0, 0.0, 0.0, 0usize);
    for ((p, &wi), &r) in s.points.iter().zip(&s.weights).zip(&s.residuals) {
        if wi > 0.0 {
            (w, sx, sy, rss, n) = (
                w + wi,
                sx + wi * p.dx,
                sy + wi * p.dy,
                rss + wi * r * r,
                n + 1,
            );
        }
    }
    let k = kind.parameters();
    if w <= 0.0 || 2 * n <= k {
        return None;
    }
    let (tx, ty) = (sx / w, sy / w);
    let rss_t: f64 = s
        .points
        .iter()
        .zip(&s.weights)
        .map(|(p, wi)| wi * ((p.dx - tx).powi(2) + (p.dy - ty).powi(2)))
        .sum();
    let f = ((rss_t - rss) / (k - 2) as f64) / (rss / (2 * n - k) as f64);
    // As for the translation's precision (see `FrameMotion::judged`): inliers chosen out of
    // many agree among themselves by their choosing, so the test asks more of fewer.
    let chosen = (s.points.len() as f64 / n as f64).powi(2);
    (f < F_CRITICAL * chosen).then_some(Model {
        tx,
        ty,
        l: [0.0; 4],
        ..*model
    })
}

/// Tukey's biweight of residual `r` for radius `c`.
fn tukey(r: f64, c: f64) -> f64 {
    if r >= c {
        0.0
    } else {
        let q = 1.0 - (r / c) * (r / c);
        q * q
    }
}

/// The residuals of `model` into `s.residuals`, then the inlier radius they imply: the residual
/// scale (from the residual at the [`SCALE_QUANTILE`], as the median it would be for a
/// Gaussian 2-D noise, with the small-sample correction of least median of squares) times
/// `inlier_factor`, no less than the floor and no more than the ceiling. A low quantile keeps a
/// large independent object (or parallax) from inflating the scale.
fn inlier_radius(model: &Model, kind: ModelKind, rules: &QualityRules, s: &mut FitScratch) -> f64 {
    let scale = quantile_scale(model, kind, s);
    radius_for(model, scale, rules)
}

/// The quantile of the residuals that gives their scale: the smallest share of features
/// that may be a frame's inliers (`min_inlier_ratio`'s default).
const SCALE_QUANTILE: f64 = 0.3;

/// The distance of every point's vector from `model`'s flow there, into `s.residuals`.
fn residuals(model: &Model, s: &mut FitScratch) {
    s.residuals.clear();
    let origin = Model {
        cx: 0.0,
        cy: 0.0,
        ..*model
    };
    s.residuals.extend(s.points.iter().map(|p| {
        let (fx, fy) = origin.flow(p.u, p.v);
        (p.dx - fx).hypot(p.dy - fy)
    }));
}

/// The robust start of the fit, over the per-axis median translation and `hypotheses` minimal
/// samples. Each candidate's residual scale is its residual at the [`SCALE_QUANTILE`] (a least
/// quantile of squares: it survives 70 % of outliers where a median breaks down at 50 %); the
/// smallest scale gives this frame's noise, hence one inlier radius (as [`inlier_radius`]
/// makes it, about that tightest candidate); the candidate with the least truncated squared residual
/// (MSAC: every feature costs its squared residual, at most the radius squared) wins, so the
/// largest coherent group does, not merely the tightest. Also the winner's ambiguity: the
/// mean square `[xx, xy, yy]` of the translation's distance to the candidates about as good.
fn sample_consensus(
    kind: ModelKind,
    centre: (f64, f64),
    rules: &QualityRules,
    s: &mut FitScratch,
) -> (Model, [f64; 3]) {
    let n = s.points.len();
    let mx = prior_median(s, |p| p.dx);
    let my = prior_median(s, |p| p.dy);
    let start = Model::translation(centre, mx, my);
    s.candidates.clear();
    s.candidates.push(start);
    let mut rng = SplitMix(0x9e37_79b9_7f4a_7c15 ^ n as u64);
    for _ in 0..rules.hypotheses {
        if let Some((tx, ty, l)) = solve_sample(kind, &mut rng, s) {
            s.candidates.push(Model { tx, ty, l, ..start });
        }
    }
    // The tightest candidate gives the noise and the radius every candidate is judged at (a
    // radius of each candidate's own would favour the slow ones, whose floor is smaller).
    let mut tightest = (start, f64::INFINITY);
    s.candidate_residuals.clear();
    for i in 0..s.candidates.len() {
        let c = s.candidates[i];
        let scale = quantile_scale(&c, kind, s);
        s.candidate_residuals.extend_from_slice(&s.residuals);
        if scale < tightest.1 {
            tightest = (c, scale);
        }
    }
    let r = radius_for(&tightest.0, tightest.1, rules);
    let mut best = (start, f64::INFINITY);
    s.costs.clear();
    for (c, residuals) in s.candidates.iter().zip(s.candidate_residuals.chunks(n)) {
        let weighted = residuals.iter().zip(&s.points);
        let cost: f64 = weighted.map(|(&e, p)| p.prior * e.min(r).powi(2)).sum();
        s.costs.push(cost);
        if cost < best.1 {
            best = (*c, cost);
        }
    }
    // The candidates about as good as the best (within [`AMBIGUOUS_COST`] outliers' cost):
    // the mean square of their translations' distance from the best's.
    let (mut amb, mut count) = ([0.0f64; 3], 0usize);
    for (c, &cost) in s.candidates.iter().zip(&s.costs) {
        if cost <= best.1 + AMBIGUOUS_COST * r * r {
            let (dx, dy) = (c.tx - best.0.tx, c.ty - best.0.ty);
            amb = [amb[0] + dx * dx, amb[1] + dx * dy, amb[2] + dy * dy];
            count += 1;
        }
    }
    (best.0, amb.map(|a| a / count.max(1) as f64))
}

/// See [`sample_consensus`]: a candidate whose truncated cost is within this many outliers'
/// cost (each the radius squared) of the best's explains the features about as well.
const AMBIGUOUS_COST: f64 = 1.0;

/// The least-squares fit of one minimal sample of `kind` drawn by `rng` from `s.points`: the
/// points drawn (a point drawn twice counts once), with weight 1, in the order of the points,
/// so that the fit is the one of all the points with the others at weight 0, in O(1).
fn solve_sample(
    kind: ModelKind,
    rng: &mut SplitMix,
    s: &mut FitScratch,
) -> Option<(f64, f64, [f64; 4])> {
    let n = s.points.len() as u64;
    s.sample.clear();
    s.sample
        .extend((0..kind.sample_size()).map(|_| (rng.next() % n) as usize));
    s.sample.sort_unstable();
    s.sample.dedup();
    s.sample_points.clear();
    s.sample_points
        .extend(s.sample.iter().map(|&i| s.points[i]));
    const ONES: [f64; 3] = [1.0; 3];
    solve(kind, &s.sample_points, &ONES[..s.sample_points.len()])
}

/// The median of `value` over the points, each counted by its prior.
fn prior_median(s: &mut FitScratch, value: fn(&Point) -> f64) -> f64 {
    let FitScratch { points, pairs, .. } = s;
    weighted_median(points.iter().map(|p| (value(p), p.prior)), pairs)
}

/// The weighted median of (value, weight) pairs (`pairs` is reused): the plain median when the
/// weights are equal (exactly half the weight below: the midpoint with the next value).
fn weighted_median(values: impl Iterator<Item = (f64, f64)>, pairs: &mut Vec<(f64, f64)>) -> f64 {
    pairs.clear();
    pairs.extend(values);
    pairs.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = pairs.iter().map(|p| p.1).sum();
    let mut acc = 0.0;
    for (i, &(x, w)) in pairs.iter().enumerate() {
        acc += w;
        if acc >= total / 2.0 * (1.0 - 1e-12) {
            if (acc - total / 2.0).abs() <= 1e-12 * total && i + 1 < pairs.len() {
                return (x + pairs[i + 1].0) / 2.0;
            }
            return x;
        }
    }
    pairs.last().map_or(0.0, |p| p.0)
}

/// The residual scale of `model` (its residuals left in `s.residuals`): the residual at the
/// [`SCALE_QUANTILE`], as the median it would be for a Gaussian 2-D noise, with the
/// small-sample correction of least median of squares.
fn quantile_scale(model: &Model, kind: ModelKind, s: &mut FitScratch) -> f64 {
    residuals(model, s);
    s.sorted.clear();
    s.sorted.extend_from_slice(&s.residuals);
    let n = s.sorted.len();
    let correction = 1.0 + 5.0 / (n.saturating_sub(kind.parameters()).max(1)) as f64;
    let at = ((n as f64 * SCALE_QUANTILE) as usize).min(n - 1);
    let (_, q, _) = s.sorted.select_nth_unstable_by(at, f64::total_cmp);
    // The Rayleigh distribution's median over its SCALE_QUANTILE quantile.
    let to_median =
        (2.0 * std::f64::consts::LN_2).sqrt() / (-2.0 * (1.0 - SCALE_QUANTILE).ln()).sqrt();
    *q * to_median * correction
}

/// The inlier radius about `model` for a residual scale `scale`: `inlier_factor` times it, no
/// less than the floor (which grows with the speed) and no more than the ceiling.
fn radius_for(model: &Model, scale: f64, rules: &QualityRules) -> f64 {
    let floor = rules.radius(model.tx.hypot(model.ty));
    let ceiling = f64::from(rules.inlier_ceiling).max(floor);
    (f64::from(rules.inlier_factor) * scale).clamp(floor, ceiling)
}

/// Weighted least squares of a `kind` model to `points` (positions about the centre):
/// `(tx, ty, L)`, or `None` when the weights are all zero or the sample is degenerate for
/// even a translation. Points too close together for rotation and scale give a translation; an
/// affine map that the points cannot determine falls back to a similarity.
fn solve(kind: ModelKind, points: &[Point], weights: &[f64]) -> Option<(f64, f64, [f64; 4])> {
    let m = Moments::of(points, weights)?;
    let spread = (m.uu + m.vv) / m.w;
    let l = if spread < MIN_SPREAD_SQ {
        [0.0; 4]
    } else {
        let similarity = || {
            let (a, b) = ((m.ux + m.vy) / (m.uu + m.vv), (m.uy - m.vx) / (m.uu + m.vv));
            [a, -b, b, a]
        };
        match kind {
            ModelKind::Similarity => similarity(),
            ModelKind::Affine => {
                let det = m.uu * m.vv - m.uv * m.uv;
                if det < 0.05 * (m.uu * m.vv) || det <= 0.0 {
                    similarity()
                } else {
                    let inv =
                        |p: f64, q: f64| ((m.vv * p - m.uv * q) / det, (m.uu * q - m.uv * p) / det);
                    let (l11, l12) = inv(m.ux, m.vx);
                    let (l21, l22) = inv(m.uy, m.vy);
                    [l11, l12, l21, l22]
                }
            }
        }
    };
    // The translation at the centre: the centroid's flow less the linear part's share.
    let tx = m.mdx - (l[0] * m.mu + l[1] * m.mv);
    let ty = m.mdy - (l[2] * m.mu + l[3] * m.mv);
    Some((tx, ty, l))
}

/// Weighted first and centred second moments of points and vectors.
struct Moments {
    w: f64,
    mu: f64,
    mv: f64,
    mdx: f64,
    mdy: f64,
    uu: f64,
    uv: f64,
    vv: f64,
    ux: f64,
    vx: f64,
    uy: f64,
    vy: f64,
}

impl Moments {
    fn of(points: &[Point], weights: &[f64]) -> Option<Moments> {
        let pw = || points.iter().zip(weights).filter(|(_, w)| **w > 0.0);
        let w: f64 = pw().map(|(_, w)| w).sum();
        if w <= 0.0 {
            return None;
        }
        let mean = |f: fn(&Point) -> f64| pw().map(|(p, w)| w * f(p)).sum::<f64>() / w;
        let (mu, mv, mdx, mdy) = (mean(|p| p.u), mean(|p| p.v), mean(|p| p.dx), mean(|p| p.dy));
        let mut m = Moments {
            w,
            mu,
            mv,
            mdx,
            mdy,
            uu: 0.0,
            uv: 0.0,
            vv: 0.0,
            ux: 0.0,
            vx: 0.0,
            uy: 0.0,
            vy: 0.0,
        };
        for (p, w) in pw() {
            let (u, v, dx, dy) = (p.u - mu, p.v - mv, p.dx - mdx, p.dy - mdy);
            m.uu += w * u * u;
            m.uv += w * u * v;
            m.vv += w * v * v;
            m.ux += w * u * dx;
            m.vx += w * v * dx;
            m.uy += w * u * dy;
            m.vy += w * v * dy;
        }
        Some(m)
    }
}

/// A small deterministic generator (SplitMix64) for the minimal samples: the same frame gives
/// the same fit.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

/// The forward-backward threshold of a frame whose found features came back with `errors`
/// (reordered in place): `factor` times their median, no less than `floor` and no more than
/// `ceiling` pixels.
pub fn fb_limit(errors: &mut [f64], floor: f64, factor: f64, ceiling: f64) -> f64 {
    if errors.is_empty() {
        return floor;
    }
    (factor * median(errors)).clamp(floor, ceiling.max(floor))
}

#[cfg(test)]
#[path = "fit_tests.rs"]
mod tests;
