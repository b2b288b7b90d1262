//! The motion model on real OpenCV with synthetic frames of known motion (issue 12): roll,
//! zoom, shear, a gain change, a torn frame, a noisy rest, a blank wall. Each test measures the
//! error against the exact truth.

use super::*;
use crate::motion::Aggregate;
use crate::synth::{GrayImage, Rng};
use std::path::Path;

fn photo(name: &str) -> GrayImage {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/photos")
        .join(name);
    GrayImage::load_pgm(&path).unwrap()
}

/// How one synthetic frame sees the photo: the photo point under the frame centre, the turn
/// of the content (counter-clockwise on screen positive, radians) and its scale, a shear
/// (x shifted by `shear` times the row's distance from the centre, as a rolling shutter
/// does), the light (gain, offset) and the sensor noise.
#[derive(Debug, Clone, Copy)]
struct View {
    centre: (f64, f64),
    angle: f64,
    scale: f64,
    shear: f64,
    gain: f64,
    offset: f64,
    noise: f64,
}

impl View {
    fn at(x: f64, y: f64) -> View {
        View {
            centre: (x, y),
            angle: 0.0,
            scale: 1.0,
            shear: 0.0,
            gain: 1.0,
            offset: 0.0,
            noise: 0.0,
        }
    }
}

const SIZE: (u32, u32) = (320, 240);

/// Renders `view` of `photo` as a 320 x 240 frame `seq`.
fn render(photo: &GrayImage, view: &View, seq: u64) -> Frame {
    let (w, h) = SIZE;
    let (cx, cy) = (f64::from(w - 1) / 2.0, f64::from(h - 1) / 2.0);
    // Counter-clockwise on screen is a negative angle in image coordinates (y down); the
    // photo point of frame pixel p is centre + R(-a_img) (p - c) / scale.
    let (s, c) = view.angle.sin_cos();
    let mut rng = Rng::new(seq + 1);
    let mut luma = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        for x in 0..w {
            let v = f64::from(y) - cy;
            let u = f64::from(x) - cx - view.shear * v;
            let (pu, pv) = ((c * u - s * v) / view.scale, (s * u + c * v) / view.scale);
            let g = photo.sample(view.centre.0 + pu, view.centre.1 + pv);
            let g = view.gain * g + view.offset + view.noise * rng.normal();
            luma.push(g.round().clamp(0.0, 255.0) as u8);
        }
    }
    Frame {
        seq,
        timestamp: Default::default(),
        width: w,
        height: h,
        luma,
    }
}

fn tracker(aggregate: Aggregate) -> Tracker {
    Tracker::new(TrackerParams {
        aggregate,
        ..TrackerParams::default()
    })
    .unwrap()
}

/// The estimates of `views` rendered from `photo`, after the first frame's.
fn run(t: &mut Tracker, photo: &GrayImage, views: &[View]) -> Vec<Estimate> {
    let mut out = Vec::new();
    for (k, v) in views.iter().enumerate() {
        let e = t.process(&render(photo, v, k as u64)).unwrap();
        if k == 0 {
            assert_eq!(e.verdict, Verdict::First);
        } else {
            out.push(e);
        }
    }
    out
}

#[test]
fn a_roll_about_the_centre_is_rotation_and_no_translation() {
    let coffee = photo("coffee.pgm").mirror_tiled(900, 700);
    // 0.03 rad (1.7 degrees) per frame counter-clockwise, the camera still over one point.
    let views: Vec<View> = (0..6)
        .map(|k| View {
            angle: 0.03 * k as f64,
            ..View::at(450.0, 350.0)
        })
        .collect();
    let es = run(&mut tracker(Aggregate::Similarity), &coffee, &views);
    for e in &es {
        assert_eq!(e.verdict, Verdict::Tracking, "{e:?}");
        assert!((e.rotation - 0.03).abs() < 0.0015, "{e:?}");
        assert!(e.zoom.abs() < 0.002, "{e:?}");
        assert!(e.vx.hypot(e.vy) < 0.1, "{e:?}");
        assert!(e.quality() > 0.8, "{e:?}");
    }
    // The translation-only consensus of before loses these frames.
    let before = run(&mut tracker(Aggregate::Consensus), &coffee, &views);
    assert!(before.iter().any(|e| !e.reliable()), "{before:?}");
}

#[test]
fn moving_closer_is_zoom_and_moving_sideways_is_translation() {
    let gravel = photo("gravel.pgm").mirror_tiled(900, 700);
    // The content grows 1.5 % a frame while the camera moves 2 px right a frame.
    let views: Vec<View> = (0..6)
        .map(|k| View {
            scale: 1.015f64.powi(k),
            ..View::at(450.0 + 2.0 * k as f64 / 1.015f64.powi(k), 350.0)
        })
        .collect();
    let es = run(&mut tracker(Aggregate::Similarity), &gravel, &views);
    for e in &es {
        assert_eq!(e.verdict, Verdict::Tracking, "{e:?}");
        assert!((e.zoom - 0.015).abs() < 0.0015, "{e:?}");
        assert!(e.rotation.abs() < 0.0015, "{e:?}");
    }
    // The scene point under the centre of frame k - 1 moved 2 (k - 1) photo px at scale
    // 1.015^(k-1) to 2 k at 1.015^k: it is seen to move by 2 - 0.03 (k - 1) px.
    for (k, e) in (1..).zip(&es) {
        let truth = 2.0 - 0.03 * f64::from(k - 1);
        assert!(
            (e.vx - truth).abs() < 0.05 && e.vy.abs() < 0.05,
            "{k}: {e:?}"
        );
    }
}

#[test]
fn the_affine_model_absorbs_a_rolling_shutter_shear() {
    let gravel = photo("gravel.pgm").mirror_tiled(900, 700);
    // A pan speeding up: the skew of the rows changes from frame to frame.
    let views: Vec<View> = (0..5)
        .map(|k| View {
            shear: 0.01 * k as f64,
            ..View::at(450.0 + 6.0 * k as f64, 350.0)
        })
        .collect();
    for agg in [Aggregate::Affine, Aggregate::Similarity] {
        let es = run(&mut tracker(agg), &gravel, &views);
        for e in &es {
            assert_eq!(e.verdict, Verdict::Tracking, "{agg:?}: {e:?}");
            // At the centre row the shear moves nothing: the truth is the pan. The affine map
            // models the shear; a similarity only approximates it (by a roll and a zoom).
            let (tolerance, spread) = match agg {
                Aggregate::Affine => (0.05, 0.1),
                _ => (0.25, 1.0),
            };
            assert!((e.vx - 6.0).abs() < tolerance, "{agg:?}: {e:?}");
            assert!(
                e.vy.abs() < tolerance && e.spread < spread,
                "{agg:?}: {e:?}"
            );
        }
    }
}

#[test]
fn a_gain_and_offset_change_keeps_tracking() {
    let coffee = photo("coffee.pgm").mirror_tiled(900, 700);
    let views = [
        View::at(450.0, 350.0),
        View {
            gain: 1.3,
            offset: -20.0,
            ..View::at(453.0, 351.0)
        },
        View {
            gain: 0.75,
            offset: 15.0,
            ..View::at(456.0, 352.0)
        },
    ];
    let es = run(&mut tracker(Aggregate::Similarity), &coffee, &views);
    for e in &es {
        assert_eq!(e.verdict, Verdict::Tracking, "{e:?}");
        assert!(
            (e.vx - 3.0).abs() < 0.1 && (e.vy - 1.0).abs() < 0.1,
            "{e:?}"
        );
    }
}

#[test]
fn a_torn_frame_at_rest_scrolls_nothing_and_the_next_is_measured_against_the_last_good() {
    let coffee = photo("coffee.pgm").mirror_tiled(900, 700);
    let still = View {
        noise: 2.0,
        ..View::at(450.0, 350.0)
    };
    let mut t = tracker(Aggregate::Similarity);
    let mut total = (0.0, 0.0);
    let mut glitches = 0;
    for k in 0..8u64 {
        let mut f = render(&coffee, &still, k);
        if k == 4 {
            // Its rows wrapped by 40 px.
            for row in f.luma.chunks_mut(SIZE.0 as usize) {
                row.rotate_right(40);
            }
        }
        let e = t.process(&f).unwrap();
        if k > 0 {
            assert_eq!(e.verdict, Verdict::Tracking, "frame {k}: {e:?}");
        }
        assert_eq!(e.released, (0.0, 0.0), "frame {k}: {e:?}");
        glitches += usize::from(e.glitch);
        total = (total.0 + e.vx, total.1 + e.vy);
    }
    assert_eq!(glitches, 1);
    assert!(total.0.hypot(total.1) < 0.1, "{total:?}");
}

#[test]
fn an_abrupt_start_is_scored_on_its_own_frame() {
    let gravel = photo("gravel.pgm").mirror_tiled(900, 700);
    // At rest, then 16 px/frame right at once (a flick): under 1/16 of the width.
    let xs = [450.0, 450.0, 450.0, 466.0, 482.0, 498.0, 514.0];
    let views: Vec<View> = xs.iter().map(|&x| View::at(x, 350.0)).collect();
    let es = run(&mut tracker(Aggregate::Similarity), &gravel, &views);
    for e in &es[2..] {
        assert!(!e.glitch && e.released == (0.0, 0.0), "{e:?}");
        assert_eq!(e.verdict, Verdict::Tracking, "{e:?}");
        assert!((e.vx - 16.0).abs() < 0.1 && e.vy.abs() < 0.1, "{e:?}");
    }
}

#[test]
fn a_larger_abrupt_start_is_set_aside_for_one_frame_then_released_whole() {
    let gravel = photo("gravel.pgm").mirror_tiled(900, 700);
    // At rest, then 26 px/frame right at once: more than 1/16 of the width.
    let xs = [450.0, 450.0, 450.0, 476.0, 502.0, 528.0, 554.0];
    let views: Vec<View> = xs.iter().map(|&x| View::at(x, 350.0)).collect();
    let es = run(&mut tracker(Aggregate::Similarity), &gravel, &views);
    assert!(
        es[2].glitch && (es[2].vx, es[2].vy) == (0.0, 0.0),
        "{:?}",
        es[2]
    );
    let e = &es[3];
    assert!(
        (e.released.0 - 26.0).abs() < 0.1 && e.released.1.abs() < 0.1,
        "{e:?}"
    );
    for e in &es[3..] {
        assert_eq!(e.verdict, Verdict::Tracking, "{e:?}");
        assert!((e.vx - 26.0).abs() < 0.1 && e.vy.abs() < 0.1, "{e:?}");
    }
    let scrolled: f64 = es.iter().map(|e| e.vx + e.released.0).sum();
    assert!((scrolled - 104.0).abs() < 0.3, "{scrolled}");
}

#[test]
fn a_stall_keeps_the_motion_across_its_gap() {
    let coffee = photo("coffee.pgm").mirror_tiled(1400, 900);
    // A pan of 4 px/frame right and 1 down; frames 10 to 37 never reach the tracker (a
    // second's stall drops 27 frames); then the pan goes on, and later stops.
    let at = |k: usize| View::at(300.0 + 4.0 * k as f64, 300.0 + k as f64);
    let seqs: Vec<usize> = (0..10).chain(38..46).collect();
    let mut t = tracker(Aggregate::Similarity);
    let mut es = Vec::new();
    for &k in &seqs {
        es.push((k, t.process(&render(&coffee, &at(k), k as u64)).unwrap()));
    }
    let (k, e) = es.iter().find(|(k, _)| *k == 38).unwrap();
    assert_eq!(e.verdict, Verdict::Tracking, "frame {k}: {e:?}");
    // 29 frames' motion in one (from frame 9): 116 px right, 29 down.
    assert!(
        (e.vx - 116.0).abs() < 0.5 && (e.vy - 29.0).abs() < 0.5,
        "{e:?}"
    );
    let total: (f64, f64) = es
        .iter()
        .fold((0.0, 0.0), |a, (_, e)| (a.0 + e.vx, a.1 + e.vy));
    assert!(
        (total.0 - 180.0).abs() < 1.0 && (total.1 - 45.0).abs() < 1.0,
        "{total:?}"
    );
    // A stall that ends with the hand at rest: the guess from the last motion is wrong; from
    // rest it is found.
    let mut t = tracker(Aggregate::Similarity);
    let mut last = None;
    for k in (0..10).chain([40]) {
        let view = at(k.min(20));
        last = Some(t.process(&render(&coffee, &view, k as u64)).unwrap());
    }
    let e = last.unwrap();
    assert_eq!(e.verdict, Verdict::Tracking, "{e:?}");
    assert!(
        (e.vx - 44.0).abs() < 0.5 && (e.vy - 11.0).abs() < 0.5,
        "{e:?}"
    );
}

#[test]
fn a_still_camera_in_the_dark_measures_no_motion() {
    let coffee = photo("coffee.pgm").mirror_tiled(900, 700);
    for (gain, noise) in [(1.0 / 8.0, 2.5), (1.0 / 16.0, 4.6), (1.0 / 32.0, 9.2)] {
        let dark = View {
            gain,
            noise,
            ..View::at(450.0, 350.0)
        };
        let es = run(
            &mut tracker(Aggregate::Similarity),
            &coffee,
            &vec![dark; 40],
        );
        for e in &es {
            assert_eq!(
                (e.vx, e.vy),
                (0.0, 0.0),
                "luma x {gain}, noise {noise}: {e:?}"
            );
        }
    }
}

#[test]
fn pure_noise_is_lost_never_tracking_with_motion() {
    let black = GrayImage {
        width: 900,
        height: 700,
        data: vec![16; 900 * 700],
    };
    for aggregate in [
        Aggregate::Similarity,
        Aggregate::Affine,
        Aggregate::Consensus,
    ] {
        let noise = View {
            noise: 9.2,
            ..View::at(450.0, 350.0)
        };
        let es = run(&mut tracker(aggregate), &black, &vec![noise; 40]);
        let lost = es.iter().filter(|e| !e.reliable()).count();
        for e in &es {
            assert_eq!((e.vx, e.vy), (0.0, 0.0), "{aggregate:?}: {e:?}");
        }
        assert!(
            lost >= es.len() - 2,
            "{aggregate:?}: {lost} of {} lost",
            es.len()
        );
    }
}

#[test]
fn a_noisy_rest_is_tracking_with_no_motion() {
    let chelsea = photo("chelsea.pgm").mirror_tiled(900, 700);
    let dim = View {
        gain: 0.6,
        noise: 12.0,
        ..View::at(450.0, 350.0)
    };
    let views = vec![dim; 20];
    let es = run(&mut tracker(Aggregate::Similarity), &chelsea, &views);
    // About 30 features whose vectors scatter by 0.45 px (the spread): the fit's noise is near
    // 0.45 / sqrt(30), and no frame's motion stands out of it. A frame is `tracking` at rest,
    // or `lost` to the noise; never set aside.
    for e in &es {
        assert_eq!((e.vx, e.vy), (0.0, 0.0), "{e:?}");
        assert!(!e.glitch, "{e:?}");
        if e.reliable() {
            assert!(e.se > 0.02 && e.se < 0.3, "{e:?}");
        } else {
            assert_eq!(e.lost_reason(), Some(LostReason::Noise), "{e:?}");
        }
    }
    let lost = es.iter().filter(|e| !e.reliable()).count();
    assert!(lost <= es.len() / 4, "{lost} of {} lost", es.len());
    assert!(
        es.iter().all(|e| e.spread > 0.02),
        "the noise shows in the spread"
    );
}

#[test]
fn a_noisy_blank_wall_is_lost_for_want_of_texture() {
    let wall = GrayImage::blank_wall(900, 700, 3);
    let views: Vec<View> = (0..5)
        .map(|k| View {
            noise: 3.0,
            ..View::at(450.0 + 2.0 * k as f64, 350.0)
        })
        .collect();
    let es = run(&mut tracker(Aggregate::Similarity), &wall, &views);
    for e in &es {
        assert!(!e.reliable(), "{e:?}");
        assert_eq!((e.vx, e.vy, e.rotation, e.zoom), (0.0, 0.0, 0.0, 0.0));
    }
}

#[test]
fn a_textured_object_moving_over_a_still_view_scrolls_nothing() {
    let coffee = photo("coffee.pgm").mirror_tiled(900, 700);
    let cat = photo("chelsea.pgm");
    // The object covers 180 x 130 px (30 % of the frame) and is more textured than the
    // background, so it holds most of the strongest corners. It moves 4 px a frame, then
    // slows to a crawl that one frame's fit cannot tell from the still background.
    let mut x = 40.0;
    let mut out = Vec::new();
    let mut t = tracker(Aggregate::Similarity);
    for k in 0..30u64 {
        let mut f = render(&coffee, &View::at(450.0, 350.0), k);
        for y in 0..130usize {
            for dx in 0..180usize {
                let g = cat.sample(60.0 + dx as f64 - x, 60.0 + y as f64);
                f.luma[(60 + y) * SIZE.0 as usize + 50 + dx] = g.round().clamp(0.0, 255.0) as u8;
            }
        }
        x += if k < 12 { 4.0 } else { 0.4 };
        let e = t.process(&f).unwrap();
        if k > 0 {
            out.push(e);
        }
    }
    for e in &out {
        assert_eq!(e.verdict, Verdict::Tracking, "{e:?}");
        assert!(e.vx.hypot(e.vy) < 0.05, "{e:?}");
    }
}

#[test]
fn heavy_noise_without_a_turn_is_fitted_as_a_translation() {
    let chelsea = photo("chelsea.pgm").mirror_tiled(900, 700);
    let views: Vec<View> = (0..8)
        .map(|k| View {
            gain: 0.5,
            noise: 14.0,
            ..View::at(450.0 + 3.0 * k as f64, 350.0)
        })
        .collect();
    let es = run(&mut tracker(Aggregate::Similarity), &chelsea, &views);
    // The rotation and scale a similarity would fit to the noise are not significant: the
    // frames are translations (rotation and zoom exactly 0), and the motion is measured.
    for e in &es {
        assert_eq!(e.verdict, Verdict::Tracking, "{e:?}");
        assert_eq!((e.rotation, e.zoom), (0.0, 0.0), "{e:?}");
        assert!((e.vx - 3.0).abs() < 0.3 && e.vy.abs() < 0.3, "{e:?}");
    }
}

/// Calibration (issue 26): the significance of every frame's translation at rest and moving, in
/// noise and darkness. `cargo test --release --lib -- --ignored significance_survey --nocapture`
#[test]
#[ignore = "a calibration survey that prints figures, run by hand"]
fn significance_survey() {
    let coffee = photo("coffee.pgm").mirror_tiled(900, 700);
    let chelsea = photo("chelsea.pgm").mirror_tiled(900, 700);
    let black = GrayImage {
        width: 900,
        height: 700,
        data: vec![16; 900 * 700],
    };
    let cases: Vec<(&str, &GrayImage, f64, f64, f64)> = vec![
        ("noisy rest g0.6 n12", &chelsea, 0.6, 12.0, 0.0),
        ("dark /8 n2.5", &coffee, 1.0 / 8.0, 2.5, 0.0),
        ("dark /8 n9.2", &coffee, 1.0 / 8.0, 9.2, 0.0),
        ("dark /16 n4.6", &coffee, 1.0 / 16.0, 4.6, 0.0),
        ("dark /32 n9.2", &coffee, 1.0 / 32.0, 9.2, 0.0),
        ("pure noise n9.2", &black, 1.0, 9.2, 0.0),
        ("low light move 5", &chelsea, 0.4, 13.5, 5.0),
        ("low light move 1", &chelsea, 0.4, 13.5, 1.0),
        ("low light move 0.5", &chelsea, 0.4, 13.5, 0.5),
        ("dark /8 n2.5 move 2", &coffee, 1.0 / 8.0, 2.5, 2.0),
        ("clean move 0.3", &coffee, 1.0, 2.0, 0.3),
    ];
    for ((name, img, gain, noise, speed), deband) in
        cases.iter().flat_map(|c| [(*c, 0.1), (*c, 0.0)])
    {
        let views: Vec<View> = (0..60)
            .map(|k| View {
                gain,
                noise,
                ..View::at(300.0 + speed * k as f64, 350.0)
            })
            .collect();
        let img: &GrayImage = img;
        let mut t = Tracker::new(TrackerParams {
            deband,
            ..TrackerParams::default()
        })
        .unwrap();
        let es = run(&mut t, img, &views);
        let tracked = es.iter().map(|e| e.tracked).sum::<usize>() / es.len();
        let inliers = es.iter().map(|e| e.inliers).sum::<usize>() / es.len();
        let mut z: Vec<f64> = es.iter().map(|e| e.z2).collect();
        z.sort_by(f64::total_cmp);
        let q = |p: f64| z[((z.len() - 1) as f64 * p) as usize];
        let se: Vec<f64> = es.iter().map(|e| e.se).filter(|s| s.is_finite()).collect();
        let mse = se.iter().sum::<f64>() / se.len().max(1) as f64;
        let lost = es.iter().filter(|e| !e.reliable()).count();
        let moved: f64 = es.iter().map(|e| e.vx).sum();
        if speed == 0.0 && lost < es.len() / 2 {
            // At rest the χ² is as due (1.39 its median), give or take.
            assert!(q(0.5) < 3.0, "{name}: median χ² {}", q(0.5));
        }
        if speed >= 1.0 {
            let inliers = es.iter().map(|e| e.inliers).sum::<usize>() / es.len();
            let z2 = crate::motion::critical(inliers, false);
            assert!(q(0.5) > z2, "{name}: median χ² {} under {z2}", q(0.5));
        }
        eprintln!(
            "{name:24} deband {deband} z2 q50 {:8.2} q90 {:8.2} max {:8.2}  se {mse:.3}  lost {lost}  vx sum {moved:.2} (true {:.2}) {inliers}/{tracked}",
            q(0.5),
            q(0.9),
            q(1.0),
            speed * es.len() as f64
        );
    }
}
