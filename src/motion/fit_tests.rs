//! The model fit's tests (src/motion/fit.rs).

use super::*;

const RULES: QualityRules = QualityRules {
    min_tracked: 3,
    inlier_radius: 0.05,
    inlier_relative: 0.0,
    min_inlier_ratio: 0.5,
    inlier_factor: 3.0,
    inlier_ceiling: 2.0,
    hypotheses: 32,
};

/// Features on a grid over a 320 x 240 frame moved by `model` (centre 159.5, 119.5), with
/// deterministic noise of amplitude `noise`.
/// The similarity fit of `fs` about the centre of a 320x240 frame.
fn fit_similarity(fs: &[FeatureVector]) -> Fit {
    let centre = (159.5, 119.5);
    fit(
        fs,
        ModelKind::Similarity,
        &RULES,
        centre,
        &mut FitScratch::default(),
    )
    .unwrap()
}

fn moved(model: &Model, noise: f64) -> Vec<FeatureVector> {
    let mut out = Vec::new();
    let mut rng = SplitMix(7);
    for i in 0..8 {
        for j in 0..6 {
            let (x, y) = (20.0 + 40.0 * i as f64, 20.0 + 40.0 * j as f64);
            let (fx, fy) = model.flow(x, y);
            let mut jitter = || noise * ((rng.next() % 2001) as f64 / 1000.0 - 1.0);
            out.push(FeatureVector {
                x: x as f32,
                y: y as f32,
                dx: (fx + jitter()) as f32,
                dy: (fy + jitter()) as f32,
                fb_error: Some(0.0),
                good: true,
                weight: 1.0,
                prior: 1.0,
            });
        }
    }
    out
}

/// The similarity that turns the content by `angle` (counter-clockwise on screen
/// positive) and scales it by `1 + zoom` about the centre, then moves it by `t`.
fn similarity(angle: f64, zoom: f64, t: (f64, f64)) -> Model {
    // Counter-clockwise on screen is a negative angle in image coordinates (y down).
    let (s, c) = (-angle).sin_cos();
    let k = 1.0 + zoom;
    Model {
        cx: 159.5,
        cy: 119.5,
        tx: t.0,
        ty: t.1,
        l: [k * c - 1.0, -k * s, k * s, k * c - 1.0],
    }
}

#[test]
fn a_minimal_sample_fits_as_all_the_points_with_the_others_at_weight_zero() {
    for kind in [ModelKind::Similarity, ModelKind::Affine] {
        let mut s = FitScratch::default();
        let centre = (159.5, 119.5);
        for n in [2, 3, 5, 48] {
            let fs = moved(&similarity(0.01, 0.02, (2.0, -1.0)), 0.3);
            s.points.clear();
            s.points.extend(fs.iter().take(n).map(|f| Point {
                u: f64::from(f.x) - centre.0,
                v: f64::from(f.y) - centre.1,
                dx: f64::from(f.dx),
                dy: f64::from(f.dy),
                w: 1.0,
                prior: 1.0,
            }));
            let (mut fast, mut slow) = (SplitMix(n as u64), SplitMix(n as u64));
            for _ in 0..200 {
                let got = solve_sample(kind, &mut fast, &mut s);
                let mut weights = vec![0.0; n];
                for _ in 0..kind.sample_size() {
                    weights[(slow.next() % n as u64) as usize] = 1.0;
                }
                assert_eq!(got, solve(kind, &s.points, &weights), "{kind:?}, {n}");
            }
        }
    }
}

#[test]
fn rotation_sign_follows_the_screen() {
    // The point right of the centre moves up the screen (y decreases): counter-clockwise.
    let m = similarity(0.02, 0.0, (0.0, 0.0));
    let (_, dy) = m.flow(259.5, 119.5);
    assert!(dy < 0.0, "{dy}");
    assert!((m.rotation() - 0.02).abs() < 1e-12, "{}", m.rotation());
    let grow = similarity(0.0, 0.01, (0.0, 0.0));
    assert!((grow.zoom() - 0.01).abs() < 1e-12);
    assert!(
        grow.flow(259.5, 119.5).0 > 0.0,
        "growing content moves outwards"
    );
}

#[test]
fn a_similarity_is_recovered_with_its_rotation_zoom_and_centre_translation() {
    let truth = similarity(0.03, -0.02, (2.5, -1.25));
    let fs = moved(&truth, 0.05);
    let f = fit_similarity(&fs);
    assert!((f.model.tx - 2.5).abs() < 0.02, "{f:?}");
    assert!((f.model.ty + 1.25).abs() < 0.02, "{f:?}");
    assert!((f.model.rotation() - 0.03).abs() < 2e-4, "{f:?}");
    assert!((f.model.zoom() + 0.02).abs() < 2e-4, "{f:?}");
    assert_eq!(f.inliers, fs.len());
    assert!(f.spread > 0.01 && f.spread < 0.08, "{f:?}");
}

#[test]
fn outliers_and_an_independent_object_do_not_move_the_fit() {
    let truth = similarity(-0.01, 0.005, (-3.0, 1.0));
    let mut fs = moved(&truth, 0.02);
    // A third of the features on an object moving on its own.
    for f in fs.iter_mut().step_by(3) {
        f.dx += 6.0;
        f.dy -= 4.0;
    }
    let f = fit_similarity(&fs);
    assert!((f.model.tx + 3.0).abs() < 0.02, "{f:?}");
    assert!((f.model.ty - 1.0).abs() < 0.02, "{f:?}");
    assert!((f.model.rotation() + 0.01).abs() < 2e-4, "{f:?}");
    assert_eq!(f.inliers, fs.len() - fs.len().div_ceil(3), "{f:?}");
}

#[test]
fn a_coherent_minority_among_scattered_outliers_wins() {
    // 40 % of the features follow the camera; the rest were lost by LK (parallax, an
    // occlusion, a failed prediction) and point anywhere within 10 px. A least median of
    // squares breaks down here (its median residual lies among the outliers).
    let truth = similarity(0.0, 0.0, (6.0, 0.0));
    let mut fs = moved(&truth, 0.02);
    let mut rng = SplitMix(11);
    for (i, f) in fs.iter_mut().enumerate() {
        if i % 5 >= 2 {
            f.dx = ((rng.next() % 2001) as f64 / 100.0 - 10.0) as f32;
            f.dy = ((rng.next() % 2001) as f64 / 100.0 - 10.0) as f32;
        }
    }
    let f = fit_similarity(&fs);
    assert!((f.model.tx - 6.0).abs() < 0.05, "{f:?}");
    assert!(f.model.ty.abs() < 0.05, "{f:?}");
    let coherent = fs.len().div_ceil(5) * 2;
    assert!(
        f.inliers >= coherent - 1 && f.inliers <= coherent + 2,
        "{f:?}"
    );
}

#[test]
fn an_affine_fit_absorbs_rolling_shutter_shear() {
    // A pan of 10 px/frame read out over the frame's rows: x shift grows with the row.
    let truth = Model {
        cx: 159.5,
        cy: 119.5,
        tx: 10.0,
        ty: 0.0,
        l: [0.0, 0.02, 0.0, 0.0],
    };
    let fs = moved(&truth, 0.05);
    let mut s = FitScratch::default();
    let a = fit(&fs, ModelKind::Affine, &RULES, (159.5, 119.5), &mut s).unwrap();
    assert!((a.model.tx - 10.0).abs() < 0.02, "{a:?}");
    assert!((a.model.l[1] - 0.02).abs() < 2e-4, "{a:?}");
    assert_eq!(a.inliers, fs.len());
    // A similarity cannot: its residuals are larger, though its centre translation holds.
    let sim = fit(&fs, ModelKind::Similarity, &RULES, (159.5, 119.5), &mut s).unwrap();
    assert!(sim.spread > 3.0 * a.spread, "{sim:?} vs {a:?}");
    assert!((sim.model.tx - 10.0).abs() < 0.1, "{sim:?}");
}

#[test]
fn a_cluster_of_features_gives_a_translation() {
    let mut fs = moved(&Model::translation((159.5, 119.5), 1.0, 2.0), 0.0);
    for f in fs.iter_mut() {
        (f.x, f.y) = (100.0 + f.x / 100.0, 100.0 + f.y / 100.0);
    }
    let f = fit(
        &fs,
        ModelKind::Affine,
        &RULES,
        (159.5, 119.5),
        &mut FitScratch::default(),
    )
    .unwrap();
    assert_eq!(f.model.l, [0.0; 4]);
    assert!((f.model.tx - 1.0).abs() < 1e-9 && (f.model.ty - 2.0).abs() < 1e-9);
}

#[test]
fn a_turn_below_the_noise_is_a_translation_and_one_above_it_is_kept() {
    let mut s = FitScratch::default();
    let c = (159.5, 119.5);
    // 0.0005 rad (0.08 px at the corners) in 0.3 px of noise: not measurable.
    let f = fit(
        &moved(&similarity(0.0005, 0.0, (2.0, 1.0)), 0.3),
        ModelKind::Similarity,
        &RULES,
        c,
        &mut s,
    )
    .unwrap();
    assert_eq!(f.model.l, [0.0; 4], "{f:?}");
    assert!(
        (f.model.tx - 2.0).abs() < 0.1 && (f.model.ty - 1.0).abs() < 0.1,
        "{f:?}"
    );
    // 0.01 rad (1.6 px at the corners) in the same noise: kept.
    let f = fit(
        &moved(&similarity(0.01, 0.0, (2.0, 1.0)), 0.3),
        ModelKind::Similarity,
        &RULES,
        c,
        &mut s,
    )
    .unwrap();
    assert!((f.model.rotation() - 0.01).abs() < 1e-3, "{f:?}");
}

#[test]
fn features_known_to_move_on_their_own_do_not_take_the_fit() {
    let truth = Model::translation((159.5, 119.5), 0.0, 0.0);
    let mut fs = moved(&truth, 0.02);
    // Two thirds of the features on an object moving 0.5 px: a majority that one frame
    // alone would follow; the frames before marked them (low prior).
    for (i, f) in fs.iter_mut().enumerate() {
        if i % 3 != 0 {
            f.dx += 0.5;
            f.prior = 0.01;
        }
    }
    let mut s = FitScratch::default();
    let f = fit(&fs, ModelKind::Similarity, &RULES, (159.5, 119.5), &mut s).unwrap();
    assert!(f.model.tx.abs() < 0.02 && f.model.ty.abs() < 0.02, "{f:?}");
    assert_eq!(f.inliers, fs.len().div_ceil(3), "{f:?}");
    assert_eq!(f.known, fs.len() - f.inliers, "{f:?}");
    // Without the priors the object wins.
    for f in fs.iter_mut() {
        f.prior = 1.0;
    }
    let f = fit(&fs, ModelKind::Similarity, &RULES, (159.5, 119.5), &mut s).unwrap();
    assert!((f.model.tx - 0.5).abs() < 0.05, "{f:?}");
    assert_eq!(f.known, 0);
}

#[test]
fn the_forward_backward_limit_follows_the_noise_within_bounds() {
    assert_eq!(fb_limit(&mut [0.01, 0.02, 0.03], 0.1, 3.0, 1.0), 0.1);
    assert!((fb_limit(&mut [0.1, 0.2, 0.3], 0.1, 3.0, 1.0) - 0.6).abs() < 1e-12);
    assert_eq!(fb_limit(&mut [1.0, 2.0, 3.0], 0.1, 3.0, 1.0), 1.0);
    assert_eq!(fb_limit(&mut [], 0.1, 3.0, 1.0), 0.1);
}
