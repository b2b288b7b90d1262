//! Replay of the bundled clips through the production pipeline: measured motion against the
//! generator's known motion.

use crate::support::*;
use camscroll::frame::{Frame, PixelFormat};
use camscroll::motion::Aggregate;
use camscroll::source::y4m::Y4mWriter;
use camscroll::tracker::{Tracker, TrackerParams};
use serde_json::Value;
use std::collections::HashSet;
use std::io::Write;
use std::time::Instant;

/// Frames whose true motion equals the previous frame's: not straddling a start, stop or
/// corner of the path (where motion blur makes the image move by a fraction of the step).
fn steady_frames(truth: &[(f64, f64)]) -> Vec<usize> {
    (1..truth.len())
        .filter(|&k| truth[k] == truth[k - 1])
        .collect()
}

fn motions(msgs: &[Value]) -> Vec<&Value> {
    of_type(msgs, "motion")
}

#[test]
fn the_robust_estimator_beats_the_papers_mean() {
    let truth = truth("rectangle");
    // The benchmark's index definitions (camscroll_testkit::cases), on the production pipeline.
    let clip = fixture("rectangle.y4m");
    let ix = |sets: &[&str]| {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let i = crate::cases::indexes(&crate::cases::measure(&clip, &sets), &truth);
        (i.module, i.direction)
    };
    let robust = ix(&[]);
    let mean = ix(&["tracker.aggregate=mean", "tracker.min_inlier_ratio=0"]);
    assert!(
        robust.0 < mean.0 / 2.0,
        "module: robust {:.4} vs mean {:.4}",
        robust.0,
        mean.0
    );
    assert!(
        robust.1 < mean.1 / 2.0,
        "direction: robust {:.4} vs mean {:.4}",
        robust.1,
        mean.1
    );
}

#[test]
fn rectangle_path_is_measured_in_direction_and_module() {
    let truth = truth("rectangle");
    let msgs = replay_messages(&TestSettings::fixture("rectangle.y4m").build());
    let motion = motions(&msgs);
    assert_eq!(motion.len(), truth.len(), "one motion message per frame");
    let scroll_seqs: HashSet<u64> = of_type(&msgs, "scroll").iter().map(|m| seq(m)).collect();
    let (mut moving, mut resting) = (0, 0);
    let (mut module_err_sum, mut dir_err_sum) = (0.0, 0.0);
    for k in steady_frames(&truth) {
        let m = motion[k];
        assert_eq!(seq(m) as usize, k);
        assert_eq!(m["state"], "tracking", "frame {k}: {m}");
        let (vx, vy) = (f(m, "vx"), f(m, "vy"));
        let (tx, ty) = truth[k];
        let t_mod = tx.hypot(ty);
        if t_mod > 0.0 {
            moving += 1;
            let module_err = (vx.hypot(vy) - t_mod).abs() / t_mod;
            let dir_err = angle_diff(vy.atan2(vx), ty.atan2(tx));
            assert!(
                module_err < 0.03,
                "frame {k}: module error {module_err:.4} ({vx}, {vy}) vs ({tx}, {ty})"
            );
            assert!(
                dir_err < 0.02,
                "frame {k}: direction error {dir_err:.4} rad"
            );
            module_err_sum += module_err;
            dir_err_sum += dir_err;
            assert!(
                scroll_seqs.contains(&(k as u64)),
                "frame {k} moved but did not scroll"
            );
        } else {
            resting += 1;
            assert!(
                vx.hypot(vy) < 0.05,
                "frame {k} at rest measured ({vx}, {vy})"
            );
            // The default smoothing may still scroll on the first frames of a stop (its
            // tail); from 0.2 s on, rest is still.
            let still_for = truth[..=k]
                .iter()
                .rev()
                .take_while(|t| t.0 == 0.0 && t.1 == 0.0)
                .count();
            assert!(
                still_for <= 6 || !scroll_seqs.contains(&(k as u64)),
                "frame {k} at rest (for {still_for} frames) scrolled"
            );
        }
    }
    assert!(
        moving >= 40 && resting >= 8,
        "{moving} moving, {resting} resting frames checked"
    );
    let (module_mean, dir_mean) = (module_err_sum / moving as f64, dir_err_sum / moving as f64);
    // The paper reports 5-7 % and 0.02-0.03 rad; on this planar clip we must do far better.
    assert!(module_mean < 0.01, "mean module error {module_mean:.4}");
    assert!(dir_mean < 0.005, "mean direction error {dir_mean:.4} rad");

    // The path is closed: the integrated motion returns near its start (drift).
    let end = motion
        .iter()
        .fold((0.0, 0.0), |(x, y), m| (x + f(m, "vx"), y + f(m, "vy")));
    let length: f64 = truth.iter().map(|(x, y)| x.hypot(*y)).sum();
    assert!(
        end.0.hypot(end.1) < 0.01 * length,
        "integrated path ends at {end:?} after {length} px"
    );
    // Moving right scrolls right, moving down scrolls down (positive dy).
    let scrolls = of_type(&msgs, "scroll");
    let right = scrolls.iter().find(|s| (8..20).contains(&seq(s))).unwrap();
    assert!(
        f(right, "dx") > 2.0 && f(right, "dy").abs() < 0.25,
        "{right}"
    );
    let down = scrolls.iter().find(|s| (24..32).contains(&seq(s))).unwrap();
    assert!(f(down, "dy") > 2.0 && f(down, "dx").abs() < 0.25, "{down}");
}

#[test]
fn camera_at_rest_gives_no_scroll() {
    let msgs = replay_messages(&TestSettings::fixture("rest.y4m").build());
    assert!(of_type(&msgs, "scroll").is_empty(), "scrolled at rest");
    let motion = motions(&msgs);
    assert_eq!(motion.len(), 24);
    assert_eq!(motion[0]["state"], "starting");
    for m in &motion[1..] {
        assert_eq!(m["state"], "tracking", "{m}");
        assert!(f(m, "vx").hypot(f(m, "vy")) < 0.05, "jitter at rest: {m}");
        assert!(f(m, "quality") > 0.5);
    }
}

#[test]
fn blank_wall_is_lost_and_never_scrolls() {
    let msgs = replay_messages(&TestSettings::fixture("uniform.y4m").build());
    assert!(
        of_type(&msgs, "scroll").is_empty(),
        "phantom scrolling on a blank wall"
    );
    let motion = motions(&msgs);
    assert!(motion.len() > 20);
    for m in &motion[1..] {
        assert_eq!(m["state"], "lost", "{m}");
        assert_eq!(
            (f(m, "vx"), f(m, "vy")),
            (0.0, 0.0),
            "motion guessed while lost: {m}"
        );
    }
    let lost = of_type(&msgs, "status")
        .into_iter()
        .find(|s| s["state"] == "lost")
        .expect("a status message announces 'lost'");
    assert!(
        lost["reason"].as_str().unwrap().contains("features"),
        "{lost}"
    );
}

#[test]
fn the_papers_mean_is_exactly_the_mean() {
    let frames = read_frames(&fixture("rectangle.y4m"));
    let params = TrackerParams {
        aggregate: Aggregate::Mean,
        ..TrackerParams::default()
    };
    let mut tracker = Tracker::new(params).unwrap();
    let mut direct = Vec::new();
    let mut checked = 0;
    for frame in &frames {
        let e = tracker.process(frame).unwrap();
        let good: Vec<_> = tracker.vectors().iter().filter(|v| v.good).collect();
        if e.measured() && e.reliable() {
            // The same sum in the same order, computed here independently.
            let n = good.len() as f64;
            let mx = good.iter().map(|v| f64::from(v.dx)).sum::<f64>() / n;
            let my = good.iter().map(|v| f64::from(v.dy)).sum::<f64>() / n;
            assert_eq!((e.vx, e.vy), (-mx, -my));
            assert_eq!(e.tracked, good.len());
            // No forward-backward check in the paper's method.
            assert!(tracker.vectors().iter().all(|v| v.fb_error.is_none()));
            checked += 1;
        }
        direct.push((e.vx, e.vy));
    }
    assert!(checked > 50);
    // The pipeline with aggregate = mean reports exactly these values.
    let msgs = replay_messages(
        &TestSettings::fixture("rectangle.y4m")
            .set(&["tracker.aggregate=mean"])
            .build(),
    );
    let piped: Vec<(f64, f64)> = motions(&msgs)
        .iter()
        .map(|m| (f(m, "vx"), f(m, "vy")))
        .collect();
    assert_eq!(piped, direct);
}

/// The luma plane of `frames` written in another container or pixel format must give exactly
/// the same motion.
#[test]
fn every_input_format_gives_the_same_motion() {
    let dir = tempfile::tempdir().unwrap();
    let frames = read_frames(&fixture("rectangle.y4m"));
    let (w, h) = (frames[0].width, frames[0].height);
    let reference: Vec<Value> = motions(&replay_messages(
        &TestSettings::fixture("rectangle.y4m").build(),
    ))
    .into_iter()
    .cloned()
    .collect();
    // y4m in three chroma layouts.
    for (pf, name) in [
        (PixelFormat::Yuv420p, "c420.y4m"),
        (PixelFormat::Yuv422p, "c422.y4m"),
        (PixelFormat::Yuv444p, "c444.y4m"),
    ] {
        let path = dir.path().join(name);
        let file = std::fs::File::create(&path).unwrap();
        let mut wtr = Y4mWriter::new(std::io::BufWriter::new(file), w, h, 30.0, pf).unwrap();
        for f in &frames {
            wtr.write_luma(&f.luma).unwrap();
        }
        wtr.finish().unwrap().flush().unwrap();
        let got = replay_messages(&TestSettings::replay(&path).build());
        assert_eq!(
            motions(&got),
            reference.iter().collect::<Vec<_>>(),
            "{name}"
        );
    }
    // Raw files in every packed layout.
    let (wu, hu) = (w as usize, h as usize);
    for pf in ["gray", "yuyv", "uyvy", "nv12", "yuv420p", "yvu420p"] {
        let path = dir.path().join(format!("clip-{pf}.yuv"));
        let mut bytes = Vec::new();
        for f in &frames {
            match pf {
                "yuyv" => f.luma.iter().for_each(|&y| bytes.extend([y, 128])),
                "uyvy" => f.luma.iter().for_each(|&y| bytes.extend([128, y])),
                "gray" => bytes.extend(&f.luma),
                _ => {
                    bytes.extend(&f.luma);
                    bytes.extend(std::iter::repeat_n(
                        128u8,
                        2 * wu.div_ceil(2) * hu.div_ceil(2),
                    ));
                }
            }
        }
        std::fs::write(&path, &bytes).unwrap();
        let settings = TestSettings::replay(&path).with(|o| {
            o.size = Some(format!("{w}x{h}"));
            o.pixel_format = Some(pf.parse().unwrap());
            o.fps = Some(30.0);
        });
        let got = replay_messages(&settings.build());
        let got_motion: Vec<&Value> = motions(&got);
        assert_eq!(got_motion.len(), reference.len(), "{pf}");
        for (a, b) in got_motion.iter().zip(&reference) {
            assert_eq!(
                (a["vx"].clone(), a["vy"].clone()),
                (b["vx"].clone(), b["vy"].clone()),
                "{pf}"
            );
        }
        assert_eq!(got[0]["source"]["pixel_format"], pf, "{pf}");
    }
}

#[test]
fn realtime_replay_is_paced_at_the_files_rate() {
    // 24 frames at 30 fps: at least 23 frame intervals must pass (a lower bound only).
    let start = Instant::now();
    let msgs = replay_messages(&TestSettings::fixture("rest.y4m").realtime().build());
    assert!(
        start.elapsed().as_secs_f64() >= 23.0 / 30.0 - 0.01,
        "{:?}",
        start.elapsed()
    );
    assert_eq!(motions(&msgs).len(), 24);
}

#[test]
fn the_replay_command_prints_json_lines_and_a_summary() {
    let out = run_bin(&["replay", fixture("rectangle.y4m").to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let msgs = parse_lines(&out.stdout);
    assert_eq!(msgs[0]["type"], "hello");
    assert_eq!(msgs[0]["protocol"], 1);
    assert_eq!(msgs[0]["source"]["width"], 160);
    assert_eq!(motions(&msgs).len(), 65);
    let last = msgs.last().unwrap();
    assert_eq!(
        (last["type"].as_str(), last["state"].as_str()),
        (Some("status"), Some("ended"))
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("65 frames") && stderr.contains("scroll events"),
        "{stderr}"
    );
    // The same messages as the in-process pipeline, in the same order.
    let in_process = replay_messages(&TestSettings::fixture("rectangle.y4m").build());
    assert_eq!(msgs.len(), in_process.len());
    assert_eq!(msgs[1..], in_process[1..]);
}

/// A sudden start at speed (from rest to 20 px/frame, then a turn) at 320x240: the pyramid
/// must catch what the constant-velocity prediction cannot.
#[test]
fn fast_sudden_motion_is_followed() {
    use camscroll::synth::{self, ClipSpec, GrayImage};
    let dir = tempfile::tempdir().unwrap();
    let photo = GrayImage::load_pgm(&fixture("photos/coffee.pgm"))
        .unwrap()
        .mirror_tiled(1200, 900);
    let spec = ClipSpec {
        width: 320,
        height: 240,
        zoom: 1.0,
        path: synth::path_with_legs((40.0, 40.0), 20.0, &[(12, 0), (0, 12), (-12, 0)], 3),
        blur_samples: 4,
        exposure: 0.5,
        noise_sigma: 2.0,
        seed: 99,
        fps: 30.0,
    };
    let clip = dir.path().join("fast.y4m");
    let truth = synth::write_clip(&photo, &spec, PixelFormat::Gray, &clip).unwrap();
    let msgs = replay_messages(&TestSettings::replay(&clip).build());
    let motion = motions(&msgs);
    let mut checked = 0;
    for k in steady_frames(&truth) {
        let (tx, ty) = truth[k];
        if tx == 0.0 && ty == 0.0 {
            continue;
        }
        let m = motion[k];
        assert_eq!(m["state"], "tracking", "frame {k}: {m}");
        let (vx, vy) = (f(m, "vx"), f(m, "vy"));
        let module_err = (vx.hypot(vy) - 20.0).abs() / 20.0;
        assert!(module_err < 0.02, "frame {k}: ({vx}, {vy}) vs ({tx}, {ty})");
        assert!(
            angle_diff(vy.atan2(vx), ty.atan2(tx)) < 0.01,
            "frame {k}: ({vx}, {vy})"
        );
        checked += 1;
    }
    assert!(checked >= 30, "{checked}");
}

/// `tracker.spread_grid` spreads features over the view instead of crowding the most textured
/// part of it.
#[test]
fn the_spread_grid_covers_the_view() {
    use camscroll::synth::GrayImage;
    // Strong texture in the top-left quarter, weaker texture elsewhere.
    let gravel = GrayImage::load_pgm(&fixture("photos/gravel.pgm")).unwrap();
    let astro = GrayImage::load_pgm(&fixture("photos/astronaut.pgm")).unwrap();
    let (w, h) = (320u32, 240u32);
    let mut luma = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        for x in 0..w {
            let v = if x < w / 2 && y < h / 2 {
                f64::from(gravel.data[(y * gravel.width + x) as usize])
            } else {
                128.0 + 0.6 * (f64::from(astro.data[(y * astro.width + x) as usize]) - 128.0)
            };
            luma.push(v as u8);
        }
    }
    let cells = |grid: u32| {
        let params = TrackerParams {
            spread_grid: grid,
            ..TrackerParams::default()
        };
        let mut tracker = Tracker::new(params).unwrap();
        let frame = Frame {
            seq: 0,
            timestamp: Default::default(),
            width: w,
            height: h,
            luma: luma.clone(),
        };
        tracker.process(&frame).unwrap();
        tracker.process(&Frame { seq: 1, ..frame }).unwrap();
        let used: HashSet<(u32, u32)> = tracker
            .vectors()
            .iter()
            .map(|v| ((v.x / w as f32 * 4.0) as u32, (v.y / h as f32 * 4.0) as u32))
            .collect();
        used.len()
    };
    let (plain, spread) = (cells(0), cells(4));
    assert!(
        spread >= 12 && spread > plain,
        "cells covered: {plain} plain, {spread} spread"
    );
}
