//! Per-feature priors (issue 12, an independently moving object): a textured object in front
//! of the surface can hold most of the features, and while it moves slowly a frame's fit
//! alone cannot tell it from the background. The frames before can: every tracked feature
//! keeps a score, 1 for a feature that has moved with the background's model (and for a new
//! one), cut to a quarter on every frame it is an outlier to the model (farther than twice the
//! inlier radius), and recovering slowly
//! (5 % of the way back per frame it is an inlier). The model fits weigh features by it
//! ([`FeatureVector::prior`]). Features selected anew inherit the score of the nearest
//! feature they replace (within [`INHERIT_RADIUS`]): the object is a region, and its new
//! corners are on it.

use crate::motion::{FeatureVector, Model};
use opencv::core::{Point2f, Vector};

/// A feature farther than this many inlier radii from the model is an outlier to it (in
/// noise, a feature just beyond the radius is more likely noise than an object).
const OUTLIER: f64 = 2.0;
/// An outlier's score is multiplied by this.
const DROP: f32 = 0.25;
/// An inlier's score moves this share of the way back to 1.
const RISE: f32 = 0.05;
/// A new feature inherits the score of the nearest old one within this (tracking pixels).
pub(super) const INHERIT_RADIUS: f32 = 16.0;

/// The scores of the features being tracked (in the order of the tracker's points).
#[derive(Default)]
pub(super) struct Priors {
    scores: Vec<f32>,
    /// The points and scores before a re-selection, to inherit from.
    old_pts: Vec<Point2f>,
    old_scores: Vec<f32>,
    /// The old points' indices in order of their x.
    by_x: Vec<usize>,
}

impl Priors {
    /// Sets each vector's prior from its feature's score (1 for one without a score).
    pub(super) fn apply(&self, vectors: &mut [FeatureVector]) {
        apply(&self.scores, vectors);
    }

    /// The scores, in the order of the points.
    pub(super) fn scores(&self) -> &[f32] {
        &self.scores
    }

    /// Updates the scores from a frame's fit: `model`, inlier radius `radius`.
    pub(super) fn update(&mut self, vectors: &[FeatureVector], model: &Model, radius: f64) {
        self.scores.resize(vectors.len(), 1.0);
        for (s, v) in self.scores.iter_mut().zip(vectors) {
            if !v.good {
                continue;
            }
            let (fx, fy) = model.flow(f64::from(v.x), f64::from(v.y));
            let r = (f64::from(v.dx) - fx).hypot(f64::from(v.dy) - fy);
            *s = if r > OUTLIER * radius {
                *s * DROP
            } else {
                *s + RISE * (1.0 - *s)
            };
        }
    }

    /// Keeps the scores of the features kept (`kept[i]`: feature `i` goes on).
    pub(super) fn keep(&mut self, kept: &[bool]) {
        self.scores.resize(kept.len(), 1.0);
        let mut i = 0;
        self.scores.retain(|_| {
            i += 1;
            kept[i - 1]
        });
    }

    /// Before features are selected anew: remembers the current ones (`pts`) and their scores.
    pub(super) fn before_select(&mut self, pts: &Vector<Point2f>) {
        self.old_pts.clear();
        self.old_pts.extend(pts.iter());
        self.old_scores.clear();
        self.old_scores
            .extend((0..self.old_pts.len()).map(|i| self.scores.get(i).copied().unwrap_or(1.0)));
    }

    /// After: each new feature (`pts`) inherits the score of the nearest old one within
    /// [`INHERIT_RADIUS`] (of equally near ones, the last), else 1.
    pub(super) fn after_select(&mut self, pts: &Vector<Point2f>) {
        self.by_x.clear();
        let old = &self.old_pts;
        // A point whose x is not finite is never within the radius.
        self.by_x
            .extend((0..old.len()).filter(|&i| old[i].x.is_finite()));
        self.by_x
            .sort_unstable_by(|&a, &b| old[a].x.total_cmp(&old[b].x));
        self.scores.clear();
        for p in pts.iter() {
            let score = inherit(p, old, &self.old_scores, &self.by_x);
            self.scores.push(score);
        }
    }

    /// Forgets every score (a new track).
    pub(super) fn reset(&mut self) {
        self.scores.clear();
    }
}

/// The score `p` inherits: that of the nearest of `old` within [`INHERIT_RADIUS`] (of equally
/// near ones, the last), else 1. `by_x`: the indices of `old` in order of their x; only those
/// within the radius in x are looked at (the whole re-selection is O(n log n), not O(n²)).
fn inherit(p: Point2f, old: &[Point2f], scores: &[f32], by_x: &[usize]) -> f32 {
    // A margin keeps every point the distance test could accept (the squares round).
    let reach = INHERIT_RADIUS + 1.0;
    let start = by_x.partition_point(|&i| old[i].x < p.x - reach);
    let mut best = (INHERIT_RADIUS * INHERIT_RADIUS, usize::MAX);
    for &i in by_x[start..]
        .iter()
        .take_while(|&&i| old[i].x <= p.x + reach)
    {
        let q = old[i];
        let d = (p.x - q.x).powi(2) + (p.y - q.y).powi(2);
        if d < best.0 || (d == best.0 && (best.1 == usize::MAX || i > best.1)) {
            best = (d, i);
        }
    }
    scores.get(best.1).copied().unwrap_or(1.0)
}

/// Sets each vector's prior from `scores` (1 past its end).
pub(super) fn apply(scores: &[f32], vectors: &mut [FeatureVector]) {
    for (i, v) in vectors.iter_mut().enumerate() {
        v.prior = scores.get(i).copied().unwrap_or(1.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vector(x: f32, dx: f32) -> FeatureVector {
        FeatureVector {
            x,
            y: 10.0,
            dx,
            dy: 0.0,
            fb_error: Some(0.0),
            good: true,
            weight: 1.0,
            prior: 1.0,
        }
    }

    #[test]
    fn outliers_lose_their_score_fast_and_regain_it_slowly() {
        let mut p = Priors::default();
        let still = Model::translation((0.0, 0.0), 0.0, 0.0);
        let vs = [vector(0.0, 0.0), vector(50.0, 3.0), vector(100.0, 0.15)];
        p.update(&vs, &still, 0.1);
        // Within twice the radius (0.15 of 0.2) is not an outlier.
        assert_eq!(p.scores(), [1.0, 0.25, 1.0]);
        let inliers = [vector(0.0, 0.0), vector(50.0, 0.0), vector(100.0, 0.0)];
        for _ in 0..10 {
            p.update(&inliers, &still, 0.1);
        }
        assert!(
            p.scores()[1] > 0.5 && p.scores()[1] < 0.6,
            "{:?}",
            p.scores()
        );
        let mut out = vs;
        p.apply(&mut out);
        assert_eq!(out.map(|v| v.prior), [1.0, p.scores()[1], 1.0]);
    }

    #[test]
    fn kept_features_keep_their_scores_and_new_ones_inherit_from_neighbours() {
        let mut p = Priors::default();
        let still = Model::translation((0.0, 0.0), 0.0, 0.0);
        p.update(
            &[vector(0.0, 0.0), vector(50.0, 3.0), vector(100.0, 0.0)],
            &still,
            0.1,
        );
        p.keep(&[false, true, true]);
        assert_eq!(p.scores(), [0.25, 1.0]);
        let pts: Vector<Point2f> = [Point2f::new(50.0, 10.0), Point2f::new(100.0, 10.0)]
            .into_iter()
            .collect();
        p.before_select(&pts);
        let new: Vector<Point2f> = [
            Point2f::new(60.0, 12.0),
            Point2f::new(98.0, 10.0),
            Point2f::new(200.0, 10.0),
        ]
        .into_iter()
        .collect();
        p.after_select(&new);
        assert_eq!(p.scores(), [0.25, 1.0, 1.0]);
        p.reset();
        assert!(p.scores().is_empty());
    }

    /// The search over every old point, as it was written first.
    fn inherit_pairwise(p: Point2f, old: &[Point2f], scores: &[f32]) -> f32 {
        let mut best = (INHERIT_RADIUS * INHERIT_RADIUS, 1.0);
        for (q, &s) in old.iter().zip(scores) {
            let d = (p.x - q.x).powi(2) + (p.y - q.y).powi(2);
            if d <= best.0 {
                best = (d, s);
            }
        }
        best.1
    }

    #[test]
    fn the_windowed_search_inherits_as_the_pairwise_one() {
        let mut state = 99u64;
        let mut rand = move |k: u64| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) % k
        };
        for round in 0..300 {
            // Coarse lattices make exact ties and points at exactly the radius (16 = 4 x 4).
            let step = [0.25f32, 1.0, 4.0, 0.37][round % 4];
            let (n_old, n_new) = (rand(120), rand(120));
            let mut point = || {
                let x = rand(80) as f32 * step;
                let y = rand(60) as f32 * step;
                Point2f::new(x, y)
            };
            let old: Vec<Point2f> = (0..n_old).map(|_| point()).collect();
            let new: Vec<Point2f> = (0..n_new).map(|_| point()).collect();
            let mut odd = old.clone();
            if round % 5 == 0 && !odd.is_empty() {
                odd[0] = Point2f::new(f32::NAN, 3.0);
                let last = odd.len() - 1;
                odd[last] = Point2f::new(f32::INFINITY, f32::NAN);
            }
            let mut p = Priors {
                scores: (0..odd.len()).map(|i| i as f32 / 1000.0).collect(),
                ..Priors::default()
            };
            p.before_select(&odd.iter().copied().collect());
            p.after_select(&new.iter().copied().collect());
            let want: Vec<f32> = new
                .iter()
                .map(|&q| inherit_pairwise(q, &odd, &p.old_scores))
                .collect();
            assert_eq!(p.scores(), want, "round {round}");
        }
    }
}
