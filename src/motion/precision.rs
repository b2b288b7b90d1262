//! The precision of a frame's motion (issue 26): the covariance of the translation at the
//! frame centre, from the fit's residuals, its weights (the inliers) and the features'
//! geometry, and whether a motion is significant against it. Pure code.
//!
//! The covariance is the heteroscedasticity-consistent ("sandwich", HC1) one of the weighted
//! least-squares fit that the robust fit ends with: `A⁻¹ B A⁻¹ · N / (N - k)` with
//! `A = Σ wᵢ Jᵢᵀ Jᵢ` and `B = Σ wᵢ² Jᵢᵀ rᵢ rᵢᵀ Jᵢ` over the features (`Jᵢ` the model's
//! Jacobian at the feature, `rᵢ` its residual vector, `N` the observations, `k` the
//! parameters). It holds whatever the weights mean (the features' eigenvalues, their priors,
//! the Tukey weights), and it grows where the features are few, scattered in their motion, or
//! bunched together far from the centre (a rotation's share of the centre's motion is then
//! poorly known).

/// One feature's part in the fit: its position about the centre, its residual vector to the
/// model, and its weight in the fit's last step.
#[derive(Debug, Clone, Copy)]
pub(super) struct Residual {
    pub u: f64,
    pub v: f64,
    pub rx: f64,
    pub ry: f64,
    pub w: f64,
}

/// The model family whose parameters the covariance is of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Params {
    Translation,
    Similarity,
    Affine,
}

impl Params {
    fn count(self) -> usize {
        match self {
            Params::Translation => 2,
            Params::Similarity => 4,
            Params::Affine => 6,
        }
    }

    /// The Jacobian rows of the flow's x and y at (`u`, `v`) (parameters: the translation at
    /// the centre first).
    fn jacobian(self, u: f64, v: f64) -> ([f64; 6], [f64; 6]) {
        match self {
            Params::Translation => (
                [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
            ),
            // flow = t + [[a, -b], [b, a]] (u, v)
            Params::Similarity => ([1.0, 0.0, u, -v, 0.0, 0.0], [0.0, 1.0, v, u, 0.0, 0.0]),
            Params::Affine => ([1.0, 0.0, u, v, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0, u, v]),
        }
    }
}

/// The smallest variance per axis (pixels²): LK's own precision on clean texture is about
/// 0.01 px, and a fit with (near) exact residuals must not call every rounding error motion.
pub const VARIANCE_FLOOR: f64 = 1e-4;

/// The covariance `[xx, xy, yy]` (pixels²) of the translation at the centre of a `params`
/// fit to `features`; `None` when they cannot give one (fewer observations than parameters, or
/// a degenerate geometry).
pub(super) fn covariance(
    features: impl Iterator<Item = Residual> + Clone,
    params: Params,
) -> Option<[f64; 3]> {
    let k = params.count();
    let mut a = [[0.0f64; 6]; 6];
    let mut b = [[0.0f64; 6]; 6];
    let mut n = 0usize;
    for f in features.filter(|f| f.w > 0.0) {
        n += 1;
        let (jx, jy) = params.jacobian(f.u, f.v);
        let mut g = [0.0; 6];
        for p in 0..k {
            g[p] = jx[p] * f.rx + jy[p] * f.ry;
        }
        for p in 0..k {
            for q in 0..k {
                a[p][q] += f.w * (jx[p] * jx[q] + jy[p] * jy[q]);
                b[p][q] += f.w * f.w * g[p] * g[q];
            }
        }
    }
    let observations = 2 * n;
    if observations <= k {
        return None;
    }
    let m = invert(&a, k)?;
    let hc1 = observations as f64 / (observations - k) as f64;
    let entry = |i: usize, j: usize| {
        let mut s = 0.0;
        for p in 0..k {
            for q in 0..k {
                s += m[i][p] * b[p][q] * m[j][q];
            }
        }
        s * hc1
    };
    let cov = [
        entry(0, 0) + VARIANCE_FLOOR,
        entry(0, 1),
        entry(1, 1) + VARIANCE_FLOOR,
    ];
    cov.iter().all(|c| c.is_finite()).then_some(cov)
}

/// The inverse of the leading `k` x `k` block of `a` (Gauss-Jordan with partial pivoting);
/// `None` if it is singular.
fn invert(a: &[[f64; 6]; 6], k: usize) -> Option<[[f64; 6]; 6]> {
    let mut m = *a;
    let mut inv = [[0.0f64; 6]; 6];
    for (i, row) in inv.iter_mut().enumerate().take(k) {
        row[i] = 1.0;
    }
    let scale = (0..k).map(|i| a[i][i].abs()).fold(0.0, f64::max);
    if scale <= 0.0 {
        return None;
    }
    for col in 0..k {
        let pivot = (col..k).max_by(|&x, &y| m[x][col].abs().total_cmp(&m[y][col].abs()))?;
        if m[pivot][col].abs() <= 1e-12 * scale {
            return None;
        }
        m.swap(col, pivot);
        inv.swap(col, pivot);
        let d = m[col][col];
        for j in 0..k {
            m[col][j] /= d;
            inv[col][j] /= d;
        }
        for r in 0..k {
            if r != col {
                let f = m[r][col];
                if f != 0.0 {
                    for j in 0..k {
                        m[r][j] -= f * m[col][j];
                        inv[r][j] -= f * inv[col][j];
                    }
                }
            }
        }
    }
    Some(inv)
}

/// The squared Mahalanobis length of the translation (`tx`, `ty`) for covariance `cov`: how
/// many standard errors it is from rest (squared; a χ² of 2 degrees of freedom at rest).
pub fn significance((tx, ty): (f64, f64), cov: &[f64; 3]) -> f64 {
    let [xx, xy, yy] = *cov;
    let det = xx * yy - xy * xy;
    if det.is_nan() || det <= 0.0 {
        return 0.0;
    }
    (yy * tx * tx - 2.0 * xy * tx * ty + xx * ty * ty) / det
}

/// The standard error of one axis of the translation, the root mean of the two axes'
/// variances, pixels.
pub fn standard_error(cov: &[f64; 3]) -> f64 {
    ((cov[0] + cov[2]) / 2.0).max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic value in [-1, 1].
    fn jitter(i: usize, salt: u64) -> f64 {
        let mut z = (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ salt;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    fn grid(noise: f64) -> Vec<Residual> {
        (0..48)
            .map(|i| Residual {
                u: 40.0 * (i % 8) as f64 - 140.0,
                v: 40.0 * (i / 8) as f64 - 100.0,
                rx: noise * jitter(i, 1),
                ry: noise * jitter(i, 2),
                w: 1.0,
            })
            .collect()
    }

    #[test]
    fn a_translation_of_n_features_has_the_standard_error_of_their_mean() {
        let fs = grid(0.5);
        let cov = covariance(fs.iter().copied(), Params::Translation).unwrap();
        // The mean's variance: Σ r² / n² (times n / (n - 1) per axis, here 96 / 94).
        let n = fs.len() as f64;
        let sx: f64 = fs.iter().map(|f| f.rx * f.rx).sum::<f64>() / (n * n) * 96.0 / 94.0;
        assert!(
            (cov[0] - VARIANCE_FLOOR - sx).abs() < 1e-12,
            "{cov:?} vs {sx}"
        );
        // A model with more parameters on the same residuals is less sure of the centre.
        let sim = covariance(fs.iter().copied(), Params::Similarity).unwrap();
        let aff = covariance(fs.iter().copied(), Params::Affine).unwrap();
        assert!(
            sim[0] >= cov[0] && aff[0] >= cov[0],
            "{cov:?} {sim:?} {aff:?}"
        );
    }

    #[test]
    fn features_bunched_far_from_the_centre_know_its_motion_less() {
        let spread = grid(0.3);
        let bunched: Vec<_> = spread
            .iter()
            .map(|f| Residual {
                u: 120.0 + f.u / 10.0,
                v: 90.0 + f.v / 10.0,
                ..*f
            })
            .collect();
        let a = covariance(spread.iter().copied(), Params::Similarity).unwrap();
        let b = covariance(bunched.iter().copied(), Params::Similarity).unwrap();
        assert!(standard_error(&b) > 5.0 * standard_error(&a), "{a:?} {b:?}");
    }

    #[test]
    fn too_few_features_give_no_covariance_and_zero_weights_do_not_count() {
        let mut fs = grid(0.3);
        assert!(covariance(fs[..2].iter().copied(), Params::Affine).is_none());
        for f in fs.iter_mut().skip(3) {
            f.w = 0.0;
        }
        assert!(covariance(fs.iter().copied(), Params::Affine).is_none());
        assert!(covariance(fs.iter().copied(), Params::Translation).is_some());
    }

    #[test]
    fn significance_is_the_squared_mahalanobis_length() {
        let cov = [0.04, 0.0, 0.01];
        assert!((significance((0.2, 0.0), &cov) - 1.0).abs() < 1e-12);
        assert!((significance((0.0, 0.3), &cov) - 9.0).abs() < 1e-12);
        assert_eq!(significance((1.0, 1.0), &[0.0, 0.0, 0.0]), 0.0);
        assert!((standard_error(&cov) - 0.025f64.sqrt()).abs() < 1e-12);
    }
}
