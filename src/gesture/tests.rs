//! The gesture stages and the pipeline on synthetic motion.

use super::*;

const DT: f64 = 1.0 / 30.0;

/// The paper's mapping only: threshold and scale, nothing else.
fn papers() -> ScrollParams {
    let mut p = ScrollParams {
        hysteresis: 0.0,
        ..ScrollParams::default()
    };
    p.smoothing.enabled = false;
    p.acceleration.enabled = false;
    p.axis_lock.enabled = false;
    p.inertia.enabled = false;
    p
}

fn pipeline(f: impl FnOnce(&mut ScrollParams)) -> GesturePipeline {
    let mut p = papers();
    f(&mut p);
    GesturePipeline::new(&p)
}

/// Runs `input` at 30 fps; a missing scroll is zero.
fn run(g: &mut GesturePipeline, input: &[Vec2]) -> Vec<Vec2> {
    input
        .iter()
        .enumerate()
        .map(|(i, v)| g.step(*v, true, i as f64 * DT).unwrap_or(Vec2::ZERO))
        .collect()
}

fn sum(v: &[Vec2]) -> Vec2 {
    v.iter()
        .fold(Vec2::ZERO, |s, d| Vec2::new(s.x + d.x, s.y + d.y))
}

/// A deterministic noise in [-1, 1].
fn noise(i: usize) -> f64 {
    let x = (i as u64 + 1)
        .wrapping_mul(6364136223846793005)
        .rotate_left(29);
    (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

#[test]
fn the_papers_rule_per_axis() {
    let mut g = pipeline(|p| {
        p.scale_x = 2.0;
        p.scale_y = 3.0;
        p.threshold_x = 1.0;
        p.threshold_y = 0.5;
    });
    // |vx| <= delta_x: no x scroll; vy above its own threshold scrolls.
    assert_eq!(
        g.step(Vec2::new(1.0, 0.625), true, 0.0),
        Some(Vec2::new(0.0, 1.875))
    );
    assert_eq!(
        g.step(Vec2::new(-1.5, 0.5), true, DT),
        Some(Vec2::new(-3.0, 0.0))
    );
    assert_eq!(g.step(Vec2::new(0.9, -0.4), true, 2.0 * DT), None);
    assert_eq!(
        g.step(Vec2::new(4.0, -2.0), true, 3.0 * DT),
        Some(Vec2::new(8.0, -6.0))
    );
}

#[test]
fn inversion_flips_one_axis() {
    let mut g = pipeline(|p| {
        p.invert_y = true;
        p.threshold_x = 0.0;
        p.threshold_y = 0.0;
    });
    assert_eq!(
        g.step(Vec2::new(1.0, 2.0), true, 0.0),
        Some(Vec2::new(1.0, -2.0))
    );
    let mut g = pipeline(|p| p.invert_x = true);
    assert_eq!(
        g.step(Vec2::new(1.0, 2.0), true, 0.0),
        Some(Vec2::new(-1.0, 2.0))
    );
}

#[test]
fn nothing_scrolls_while_lost() {
    let mut g = GesturePipeline::new(&ScrollParams::default());
    assert_eq!(g.step(Vec2::new(10.0, 10.0), false, 0.0), None);
    assert!(g.step(Vec2::new(10.0, 10.0), true, DT).is_some());
}

#[test]
fn rest_with_noise_is_still_with_the_defaults() {
    // Hand tremor and estimation noise up to 0.3 px/frame, above the threshold at times.
    let mut g = GesturePipeline::new(&ScrollParams::default());
    let input: Vec<_> = (0..600)
        .map(|i| Vec2::new(0.3 * noise(i), 0.3 * noise(i + 1000)))
        .collect();
    assert_eq!(sum(&run(&mut g, &input)), Vec2::ZERO);
    // The paper's rule lets the same noise through.
    let mut paper = pipeline(|_| {});
    assert!(sum(&run(&mut paper, &input)).norm() > 0.0);
}

#[test]
fn one_euro_passes_a_constant_and_keeps_the_distance() {
    let p = ScrollParams::default().smoothing;
    let mut f = OneEuro::new(p);
    // Rest, a 1 s move at 3 px/frame, rest: the output converges to the input and the
    // distance comes out nearly whole (a low-pass filter's gain at zero frequency is 1;
    // the cutoff that varies with speed makes it not exactly 1).
    let input: Vec<_> = (0..100)
        .map(|i| {
            if (10..40).contains(&i) {
                Vec2::new(3.0, -1.0)
            } else {
                Vec2::ZERO
            }
        })
        .collect();
    let out: Vec<_> = input.iter().map(|v| f.apply(*v, DT)).collect();
    assert!((out[39].x - 3.0).abs() < 0.01, "{:?}", out[39]);
    let total = sum(&out);
    assert!((total.x - 90.0).abs() < 1.8, "{total:?}");
    assert!((total.y + 30.0).abs() < 0.6, "{total:?}");
    assert!(out[99].norm() < 1e-6);
}

#[test]
fn one_euro_steadies_slow_motion_and_follows_fast_motion() {
    let p = ScrollParams::default().smoothing;
    // Slow: 0.5 px/frame with +-0.3 noise. The noise's spread drops by more than half.
    let mut f = OneEuro::new(p);
    let out: Vec<f64> = (0..300)
        .map(|i| f.apply(Vec2::new(0.5 + 0.3 * noise(i), 0.0), DT).x)
        .collect();
    let spread = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    };
    let raw: Vec<f64> = (0..300).map(|i| 0.5 + 0.3 * noise(i)).collect();
    assert!(
        spread(&out[30..]) < 0.5 * spread(&raw[30..]),
        "{} vs {}",
        spread(&out[30..]),
        spread(&raw[30..])
    );
    // Fast: a jump from 0 to 20 px/frame is followed within 3 frames to 90 %, faster than
    // the same filter without its speed term (beta = 0).
    let reach = |beta: f64| {
        let mut f = OneEuro::new(SmoothingParams { beta, ..p });
        f.apply(Vec2::ZERO, DT);
        (1..30)
            .find(|_| f.apply(Vec2::new(20.0, 0.0), DT).x >= 18.0)
            .unwrap()
    };
    assert!(reach(p.beta) <= 3, "{}", reach(p.beta));
    assert!(
        reach(p.beta) < reach(0.0),
        "{} {}",
        reach(p.beta),
        reach(0.0)
    );
}

#[test]
fn dead_zone_hysteresis_starts_high_and_stops_low() {
    let mut d = DeadZone::new(Vec2::new(1.0, 1.0), 0.5);
    let xs = [1.2, 1.4, 1.6, 1.2, 1.01, 1.0, 1.2, 1.4];
    let out: Vec<f64> = xs
        .iter()
        .map(|x| d.apply(Vec2::new(*x, 0.0), DT).x)
        .collect();
    // Not above 1.5 yet; engaged at 1.6 and held down to 1.01; released at 1.0; 1.2 and
    // 1.4 are below the engage level again.
    assert_eq!(out, [0.0, 0.0, 1.6, 1.2, 1.01, 0.0, 0.0, 0.0]);
    // Per axis, and negative values alike.
    let mut d = DeadZone::new(Vec2::new(1.0, 0.1), 0.5);
    assert_eq!(d.apply(Vec2::new(-2.0, 0.12), DT), Vec2::new(-2.0, 0.0));
    assert_eq!(d.apply(Vec2::new(-1.1, 0.2), DT), Vec2::new(-1.1, 0.2));
    d.reset();
    assert_eq!(d.apply(Vec2::new(-1.1, 0.12), DT), Vec2::ZERO);
}

#[test]
fn axis_lock_snaps_nearly_straight_motion() {
    let mut a = AxisLock::new(12.0);
    // 10 degrees off x: snapped; 10 degrees off y (negative): snapped; 30 degrees: kept.
    let (s, c) = (10f64.to_radians().sin(), 10f64.to_radians().cos());
    assert_eq!(
        a.apply(Vec2::new(5.0 * c, 5.0 * s), DT),
        Vec2::new(5.0 * c, 0.0)
    );
    assert_eq!(
        a.apply(Vec2::new(-5.0 * s, -5.0 * c), DT),
        Vec2::new(0.0, -5.0 * c)
    );
    let v = Vec2::new(30f64.to_radians().cos(), 30f64.to_radians().sin());
    assert_eq!(a.apply(v, DT), v);
    // A wobbly vertical sweep scrolls straight down with the lock, sideways without it.
    let sweep: Vec<_> = (0..60).map(|i| Vec2::new(0.4 * noise(i), 4.0)).collect();
    let mut locked = pipeline(|p| p.axis_lock.enabled = true);
    let mut free = pipeline(|_| {});
    assert_eq!(sum(&run(&mut locked, &sweep)).x, 0.0);
    assert!(sum(&run(&mut free, &sweep)).x.abs() > 0.0);
}

#[test]
fn acceleration_is_one_when_slow_and_grows_with_speed() {
    let a = Acceleration {
        params: ScrollParams::default().acceleration,
    };
    assert_eq!(a.gain(0.0), 1.0);
    assert_eq!(a.gain(100.0), 1.0);
    assert!((a.gain(350.0) - 2.5).abs() < 1e-12);
    assert_eq!(a.gain(600.0), 4.0);
    assert_eq!(a.gain(5000.0), 4.0);
    // The same 60 px travelled slowly (2 px/frame = 60 px/s) and fast (20 px/frame =
    // 600 px/s): the fast one scrolls further.
    let mut g = pipeline(|p| p.acceleration.enabled = true);
    let slow = sum(&run(&mut g, &[Vec2::new(0.0, 2.0); 30])).y;
    g.reset();
    let fast = sum(&run(&mut g, &[Vec2::new(0.0, 20.0); 3])).y;
    assert!((slow - 60.0).abs() < 1e-9, "{slow}");
    assert!((fast - 60.0 * a.gain(600.0)).abs() < 1e-9, "{fast}");
}

#[test]
fn inertia_flings_after_a_quick_release_and_stops_with_friction() {
    let p = InertiaParams {
        enabled: true,
        ..ScrollParams::default().inertia
    };
    let mut g = pipeline(|s| s.inertia = p);
    // A quick flick: 30 px/frame (900 px/s) for 5 frames, then the camera stops.
    let mut input = vec![Vec2::new(0.0, 30.0); 5];
    input.extend(vec![Vec2::ZERO; 120]);
    let out = run(&mut g, &input);
    // The fling goes on after the release and slows down every frame.
    assert!(out[5].y > 25.0 && out[5].y < 30.0, "{:?}", out[5]);
    assert!(
        out[5..40]
            .windows(2)
            .all(|w| w[1].y < w[0].y || w[1].y == 0.0)
    );
    // It ends (below the stop speed), and travels about speed / friction.
    assert_eq!(out[119], Vec2::ZERO);
    let fling = sum(&out[5..]).y;
    assert!((fling - 900.0 / p.friction).abs() < 30.0, "{fling}");
    // A slow stop (3 px/frame = 90 px/s) does not fling.
    g.reset();
    let mut slow = vec![Vec2::new(0.0, 3.0); 30];
    slow.extend(vec![Vec2::ZERO; 10]);
    let out = run(&mut g, &slow);
    assert!(out[30..].iter().all(|v| v.is_zero()));
    // Moving again cancels a fling, and so does losing track.
    let mut g = pipeline(|s| s.inertia = p);
    let mut input = vec![Vec2::new(0.0, 30.0); 5];
    input.extend(vec![Vec2::ZERO; 3]);
    let out = run(&mut g, &input);
    assert!(out[7].y > 0.0);
    assert_eq!(
        g.step(Vec2::new(0.0, 2.0), true, 8.0 * DT),
        Some(Vec2::new(0.0, 2.0))
    );
    assert_eq!(g.step(Vec2::ZERO, true, 9.0 * DT), None);
    let mut g = pipeline(|s| s.inertia = p);
    run(&mut g, &input[..6]);
    assert_eq!(g.step(Vec2::ZERO, false, 6.0 * DT), None);
    assert_eq!(g.step(Vec2::ZERO, true, 7.0 * DT), None);
}

#[test]
fn time_steps_come_from_the_timestamps() {
    // At 15 fps the same speed in px/s is twice the px/frame: acceleration sees px/s.
    let mut g = pipeline(|p| p.acceleration.enabled = true);
    let a = Acceleration {
        params: ScrollParams::default().acceleration,
    };
    assert_eq!(
        g.step(Vec2::new(20.0, 0.0), true, 0.0).unwrap().x,
        20.0 * a.gain(600.0)
    );
    let d = g.step(Vec2::new(20.0, 0.0), true, 1.0 / 15.0).unwrap().x;
    assert!((d - 20.0 * a.gain(300.0)).abs() < 1e-9, "{d}");
}

#[test]
fn the_defaults_follow_a_sweep_and_stop_soon_after() {
    let mut g = GesturePipeline::new(&ScrollParams::default());
    // Rest, a 1 s vertical sweep at 3 px/frame with a little sideways wobble, rest (at
    // most 99 px/s: below the acceleration's knee, gain 1).
    let mut input = vec![Vec2::ZERO; 15];
    input.extend((0..30).map(|i| Vec2::new(0.3 * noise(i), 3.0 + 0.3 * noise(i + 50))));
    input.extend(vec![Vec2::ZERO; 30]);
    let out = run(&mut g, &input);
    let total = sum(&out);
    // Nearly all the distance, all of it vertical; nothing before the sweep, and scrolling
    // stops within 6 frames (0.2 s) of its end.
    assert!((total.y - 90.0).abs() < 2.0, "{total:?}");
    assert_eq!(total.x, 0.0);
    assert!(out[..15].iter().all(|v| v.is_zero()));
    assert!(out[51..].iter().all(|v| v.is_zero()), "{:?}", &out[45..55]);
}

#[test]
fn auto_pause_holds_after_a_long_loss_until_tracking_is_stable() {
    let mut c = AutoPause::new(ScrollParams::default().auto_pause);
    let frames = |c: &mut AutoPause, tracking: bool, from: usize, n: usize| {
        (from..from + n)
            .filter_map(|i| c.update(tracking, i as f64 * DT).map(|s| (i, s)))
            .collect::<Vec<_>>()
    };
    // A short loss (0.5 s) does not hold.
    assert!(frames(&mut c, false, 0, 15).is_empty());
    assert!(frames(&mut c, true, 15, 10).is_empty());
    // 1 s lost holds, at the frame that completes the second.
    assert_eq!(frames(&mut c, false, 25, 40), [(55, AutoPauseState::Held)]);
    // Tracking flickers back for 0.3 s: still held. Then 0.5 s stable: engaged.
    assert!(frames(&mut c, true, 65, 9).is_empty());
    assert!(frames(&mut c, false, 74, 2).is_empty());
    assert_eq!(
        frames(&mut c, true, 76, 30),
        [(91, AutoPauseState::Engaged)]
    );
    // Off: never holds.
    let mut off = AutoPause::new(AutoPauseParams {
        enabled: false,
        ..ScrollParams::default().auto_pause
    });
    assert!(frames(&mut off, false, 0, 300).is_empty());
}
