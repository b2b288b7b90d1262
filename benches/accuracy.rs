//! Accuracy benchmark: the paper's experiment reproduced, and beyond it.
//! `cargo bench --bench accuracy` (docs/bench/paper.md). Renders the POV-Ray scene at
//! the paper's five resolutions (cached in target/bench-cache/), runs every estimator through
//! the production pipeline, and writes accuracy.{md,json} and fig2/3/4.png into
//! target/bench-cache/accuracy/results/ (or docs/bench/ with `-- --publish`), and the stress
//! table of issue 12 (camscroll_testkit::stress) as stress.{md,json} beside them. Needs the Debian
//! packages povray and fonts-dejavu-core. `-- --stress` runs only the stress table (written to
//! target/bench-cache/stress/results/, or docs/bench/ with `--publish`); `cargo test --release
//! --bench accuracy` (no `--bench` argument) runs the stress generator's checks.

use camscroll_testkit::{cases, stress, support};

use cases::*;
use indicatif::{ProgressBar, ProgressStyle};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use serde_json::json;
use std::path::{Path, PathBuf};
use support::root;

const RESOLUTIONS: [(f64, u32, u32); 5] = [
    (1.0, 320, 240),
    (1.33, 240, 180),
    (2.0, 160, 120),
    (2.66, 120, 90),
    (4.0, 80, 60),
];
const SPEEDS: [usize; 5] = [1, 2, 3, 4, 5];
/// The check scene's cases: (r, s, width, height).
const CHECK_CASES: [(f64, usize, u32, u32); 4] = [
    (1.0, 1, 320, 240),
    (2.0, 1, 160, 120),
    (4.0, 1, 80, 60),
    (1.0, 5, 320, 240),
];
const FRAMES: usize = 100;
const ESTIMATORS: [(&str, &str); 5] = [
    ("similarity", "similarity (camscroll default)"),
    ("affine", "affine"),
    ("consensus", "consensus (before issue 12)"),
    ("median", "median"),
    ("mean", "mean (the paper)"),
];

/// Settings for one estimator. The paper's mean is run as the paper ran it: every feature
/// found again is averaged, with no consistency rule that could declare the frame lost.
fn estimator_sets(agg: &str) -> Vec<String> {
    let mut sets = vec![format!("tracker.aggregate={agg}")];
    if agg == "mean" {
        sets.push("tracker.min_inlier_ratio=0".into());
    }
    sets
}
/// The paper's published figures (section 4.1): per resolution, module 5-7 % and direction
/// 0.02-0.03 rad; module rising about linearly with s.
const PAPER_MODULE: &str = "5-7 %";
const PAPER_DIRECTION: &str = "0.02-0.03";

struct Row {
    case: String,
    estimator: &'static str,
    ix: Indexes,
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    // `cargo test --bench accuracy` runs this binary without `--bench`: the generator's checks.
    if !args.iter().any(|a| a == "--bench") {
        let n = stress::checks::all();
        println!("stress generator checks: {n} passed, 0 failed");
        return;
    }
    let cache = root().join("target/bench-cache/accuracy");
    // `-- --publish` writes the tables and plots where the README shows them (docs/bench/).
    let publish = args.iter().any(|a| a == "--publish");
    let out = if publish {
        root().join("docs/bench")
    } else {
        cache.join("results")
    };
    // `-- --stress`: only the stress table (camscroll_testkit::stress).
    if args.iter().any(|a| a == "--stress") {
        let stress_out = if publish {
            out.clone()
        } else {
            root().join("target/bench-cache/stress/results")
        };
        stress::main_stress(&args, &stress_out);
        return;
    }
    std::fs::create_dir_all(&cache).unwrap();
    std::fs::create_dir_all(&out).unwrap();
    let steps = RESOLUTIONS.len() + SPEEDS.len() + CHECK_CASES.len() + 4;
    let bar = ProgressBar::new(steps as u64)
        .with_style(ProgressStyle::with_template("{bar:40} {pos}/{len} {msg}").unwrap());
    let mut rows: Vec<Row> = Vec::new();
    let mut trajectories = Vec::new();
    let run = |clip: &Path, truth: &[(f64, f64)], case: String, rows: &mut Vec<Row>| {
        let mut measured = Vec::new();
        for (agg, _) in ESTIMATORS {
            let m = measure(clip, &estimator_sets(agg));
            rows.push(Row {
                case: case.clone(),
                estimator: agg,
                ix: indexes(&m, truth),
            });
            measured.push(m);
        }
        measured
    };

    // The rendered scene at 320x240; the resolution sweep resizes it by r, as the paper did
    // ("r (linear resize)"), with area averaging: a smaller sensor seeing the same view.
    bar.set_message("rendering the scene with POV-Ray (cached)");
    let full = render_scene(&cache, 320, 240, FRAMES, 0);
    for (r, w, h) in RESOLUTIONS {
        bar.set_message(format!("scene r = {r} ({w}x{h})"));
        let frames: Vec<Vec<u8>> = full
            .iter()
            .map(|f| resize_area(f, 320, 240, w, h))
            .collect();
        let clip = cache.join(format!("scene-{w}x{h}.y4m"));
        let refs: Vec<&[u8]> = frames.iter().map(Vec::as_slice).collect();
        write_y4m(&clip, w, h, &refs);
        let truth = scene_truth(FRAMES, 1, w);
        let measured = run(&clip, &truth, format!("scene r={r}"), &mut rows);
        if w == 320 {
            trajectories.push(("true", integrate(&truth)));
            for ((agg, _), m) in ESTIMATORS.iter().zip(&measured) {
                trajectories.push((agg, integrate(&m.motion)));
            }
        }
        bar.inc(1);
    }
    // Speed sweep at r = 1: keep one frame in s.
    for s in SPEEDS {
        bar.set_message(format!("scene s = {s}"));
        let clip = cache.join(format!("scene-320x240-s{s}.y4m"));
        let refs: Vec<&[u8]> = full.iter().step_by(s).map(Vec::as_slice).collect();
        write_y4m(&clip, 320, 240, &refs);
        run(
            &clip,
            &scene_truth(FRAMES, s, 320),
            format!("scene s={s}"),
            &mut rows,
        );
        bar.inc(1);
    }
    // The check scene: other photographs, objects moved; no setting was tuned on it.
    bar.set_message("rendering the check scene (cached)");
    let check = render_scene(&cache, 320, 240, FRAMES, 1);
    for (r, s, w, h) in CHECK_CASES {
        bar.set_message(format!("check scene r = {r}, s = {s}"));
        let frames: Vec<Vec<u8>> = check
            .iter()
            .step_by(s)
            .map(|f| resize_area(f, 320, 240, w, h))
            .collect();
        let clip = cache.join(format!("check-{w}x{h}-s{s}.y4m"));
        let refs: Vec<&[u8]> = frames.iter().map(Vec::as_slice).collect();
        write_y4m(&clip, w, h, &refs);
        run(
            &clip,
            &scene_truth(FRAMES, s, w),
            format!("check r={r} s={s}"),
            &mut rows,
        );
        bar.inc(1);
    }
    // Planar cases with exact truth; astronaut was kept out of all tuning.
    for (name, photo, seed) in [
        ("coffee", "coffee.pgm", 1),
        ("gravel", "gravel.pgm", 2),
        ("astronaut (held out)", "astronaut.pgm", 3),
    ] {
        bar.set_message(format!("planar {name}"));
        let image =
            camscroll::synth::GrayImage::load_pgm(&root().join("fixtures/photos").join(photo))
                .unwrap();
        let clip = cache.join(format!("planar-{seed}.y4m"));
        let case = Planar {
            width: 320,
            height: 240,
            leg: 24,
            speed: 3.0,
            jpeg_quality: 80,
            seed,
        };
        let truth = planar_clip(&image, &clip, &case);
        run(&clip, &truth, format!("planar {name}"), &mut rows);
        bar.inc(1);
    }
    bar.set_message("near-uniform surface");
    let clip = cache.join("uniform.y4m");
    let truth = uniform_clip(&clip, 320, 240, 60, 2.0);
    let uniform: Vec<_> = ESTIMATORS
        .iter()
        .map(|(agg, _)| {
            let m = measure(&clip, &estimator_sets(agg));
            let false_motion = m.motion.iter().map(|v| v.0.hypot(v.1)).sum::<f64>() / m.motion.len() as f64;
            json!({"estimator": agg, "frames": m.motion.len(), "lost": m.lost.len(), "scrolls": m.scrolls.len(), "false_motion": false_motion})
        })
        .collect();
    let _ = truth;
    bar.inc(1);
    bar.finish_with_message("done");

    write_reports(&out, &rows, &uniform);
    // The stress table (issue 12), written beside the others: stress.{md,json}.
    let stress_rows = stress::run(&[], None);
    let zoom_rows = stress::zoom::run(&[], None, &stress_rows);
    let stress_md = stress::tables(&stress_rows, &zoom_rows, &stress::baseline());
    stress::write_outputs(&out, &stress_rows, &zoom_rows, &[], &stress_md);
    plot_trajectories(&out.join("fig2.png"), &trajectories);
    plot_sweep(
        &out.join("fig3.png"),
        &rows,
        "scene r=",
        "r (linear resize)",
        &RESOLUTIONS.map(|r| r.0),
    );
    plot_sweep(
        &out.join("fig4.png"),
        &rows,
        "scene s=",
        "s (one frame in s)",
        &SPEEDS.map(|s| s as f64),
    );
    println!(
        "{}",
        std::fs::read_to_string(out.join("accuracy.md")).unwrap()
    );
    println!("### Stress (issue 12; docs/bench/stress.md)\n\n{stress_md}");
}

fn find<'a>(rows: &'a [Row], case: &str, est: &str) -> &'a Indexes {
    &rows
        .iter()
        .find(|r| r.case == case && r.estimator == est)
        .unwrap()
        .ix
}

/// One case's indexes for the three estimators: the default (similarity), median, mean.
fn by_estimator<'a>(rows: &'a [Row], case: &str) -> (&'a Indexes, &'a Indexes, &'a Indexes) {
    (
        find(rows, case, "similarity"),
        find(rows, case, "median"),
        find(rows, case, "mean"),
    )
}

fn write_reports(out: &Path, rows: &[Row], uniform: &[serde_json::Value]) {
    let mut md = String::new();
    let pct = |v: f64| format!("{:.2} %", v * 100.0);
    md.push_str("### The rendered scene, by resolution (s = 1)\n\n");
    md.push_str("| r | size | paper (mean): module | paper (mean): direction | similarity (default): module | direction | median: module | direction | mean here: module | direction | steps used / left out |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (r, w, h) in RESOLUTIONS {
        let case = format!("scene r={r}");
        let (a, m, b) = by_estimator(rows, &case);
        md.push_str(&format!(
            "| {r} | {w}x{h} | {PAPER_MODULE} | {PAPER_DIRECTION} | {} | {:.4} | {} | {:.4} | {} | {:.4} | {} / {} |\n",
            pct(a.module), a.direction, pct(m.module), m.direction, pct(b.module), b.direction, a.steps_used, a.steps_left_out
        ));
    }
    md.push_str("\n### The rendered scene, by speed (r = 1, 320x240)\n\n");
    md.push_str("| s | frames | similarity (default): module | direction | abs error (px/frame) | median: module | direction | mean here: module | direction | steps used / left out |\n|---|---|---|---|---|---|---|---|---|---|\n");
    for s in SPEEDS {
        let case = format!("scene s={s}");
        let (a, m, b) = by_estimator(rows, &case);
        md.push_str(&format!(
            "| {s} | {} | {} | {:.4} | {:.4} | {} | {:.4} | {} | {:.4} | {} / {} |\n",
            FRAMES.div_ceil(s),
            pct(a.module),
            a.direction,
            a.abs_error,
            pct(m.module),
            m.direction,
            pct(b.module),
            b.direction,
            a.steps_used,
            a.steps_left_out
        ));
    }
    md.push_str("\n(The paper: module rises about linearly with s; direction falls at low s, then stays flat.)\n");
    md.push_str(
        "\n### The check scene (other photographs, objects moved; not used for tuning)\n\n",
    );
    md.push_str("| r | s | similarity (default): module | direction | median: module | direction | mean here: module | direction |\n|---|---|---|---|---|---|---|---|\n");
    for (r, s, _, _) in CHECK_CASES {
        let case = format!("check r={r} s={s}");
        let (a, m, b) = by_estimator(rows, &case);
        md.push_str(&format!(
            "| {r} | {s} | {} | {:.4} | {} | {:.4} | {} | {:.4} |\n",
            pct(a.module),
            a.direction,
            pct(m.module),
            m.direction,
            pct(b.module),
            b.direction
        ));
    }
    md.push_str("\n### Planar cases with exact truth (320x240, blur, noise, JPEG quality 80, pauses at rest)\n\n");
    md.push_str("| photo | estimator | module | direction | drift | jitter at rest (px/frame) | scroll events at rest (after 0.2 s) | frames scrolling after a stop | lost frames |\n|---|---|---|---|---|---|---|---|---|\n");
    for r in rows.iter().filter(|r| r.case.starts_with("planar")) {
        md.push_str(&format!(
            "| {} | {} | {} | {:.4} | {:.3} % | {:.4} | {} | {:.1} | {} |\n",
            r.case.trim_start_matches("planar "),
            r.estimator,
            pct(r.ix.module),
            r.ix.direction,
            r.ix.drift * 100.0,
            r.ix.jitter_at_rest.unwrap_or(0.0),
            r.ix.scrolls_at_rest,
            r.ix.scroll_after_stop.unwrap_or(0.0),
            r.ix.lost
        ));
    }
    md.push_str("\n### Near-uniform surface (a blank wall, the camera moving 2 px/frame)\n\n| estimator | frames | lost | scroll events | false motion (px/frame) |\n|---|---|---|---|---|\n");
    for u in uniform {
        md.push_str(&format!(
            "| {} | {} | {} | {} | {:.4} |\n",
            u["estimator"].as_str().unwrap(),
            u["frames"],
            u["lost"],
            u["scrolls"],
            u["false_motion"].as_f64().unwrap()
        ));
    }
    md.push_str("\nSteps whose true motion differs from the previous step's (a start, stop or corner of the path) are left out of module and direction, and counted in \"left out\"; drift integrates every step.\n");
    std::fs::write(out.join("accuracy.md"), md).unwrap();
    let json = json!({
        "cases": rows.iter().map(|r| json!({"case": r.case, "estimator": r.estimator, "indexes": r.ix})).collect::<Vec<_>>(),
        "uniform": uniform,
        "paper": {"module": PAPER_MODULE, "direction": PAPER_DIRECTION},
    });
    std::fs::write(
        out.join("accuracy.json"),
        serde_json::to_string_pretty(&json).unwrap(),
    )
    .unwrap();
}

fn font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let path = PathBuf::from("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf");
        let bytes: &'static [u8] = Box::leak(
            std::fs::read(&path)
                .expect("fonts-dejavu-core is installed")
                .into_boxed_slice(),
        );
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

fn plot_trajectories(path: &Path, series: &[(&str, Vec<(f64, f64)>)]) {
    font();
    let root = BitMapBackend::new(path, (640, 480)).into_drawing_area();
    root.fill(&WHITE).unwrap();
    let all = series.iter().flat_map(|(_, s)| s.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in all {
        x0 = x0.min(p.0);
        x1 = x1.max(p.0);
        y0 = y0.min(-p.1);
        y1 = y1.max(-p.1);
    }
    let pad = 0.1 * (x1 - x0).max(y1 - y0);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Trajectory, r = 1, s = 1 (image pixels of the wall)",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(x0 - pad..x1 + pad, y0 - pad..y1 + pad)
        .unwrap();
    chart
        .configure_mesh()
        .x_desc("x (px)")
        .y_desc("up (px)")
        .draw()
        .unwrap();
    let lines = series
        .iter()
        .zip([BLACK, BLUE, GREEN, RED])
        .map(|((name, s), colour)| (*name, s.iter().map(|p| (p.0, -p.1)).collect(), colour));
    draw_lines(&mut chart, lines, 0);
    root.present().unwrap();
}

/// Draws each (label, points, colour) as a line (with dots of `point_size`, 0 for none) and
/// the legend.
fn draw_lines<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    lines: impl Iterator<Item = (&'a str, Vec<(f64, f64)>, RGBColor)>,
    point_size: u32,
) {
    for (label, points, colour) in lines {
        chart
            .draw_series(LineSeries::new(points, colour.stroke_width(2)).point_size(point_size))
            .unwrap()
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .unwrap();
}

fn plot_sweep(path: &Path, rows: &[Row], prefix: &str, xlabel: &str, xs: &[f64]) {
    font();
    let root = BitMapBackend::new(path, (900, 380)).into_drawing_area();
    root.fill(&WHITE).unwrap();
    let (left, right) = root.split_horizontally(450);
    for (area, title, pick) in [
        (
            left,
            "module (%)",
            (|ix: &Indexes| ix.module * 100.0) as fn(&Indexes) -> f64,
        ),
        (right, "direction (rad)", |ix: &Indexes| ix.direction),
    ] {
        let values: Vec<Vec<(f64, f64)>> = ESTIMATORS
            .iter()
            .map(|(agg, _)| {
                rows.iter()
                    .filter(|r| r.case.starts_with(prefix) && r.estimator == *agg)
                    .zip(xs)
                    .map(|(r, x)| (*x, pick(&r.ix)))
                    .collect()
            })
            .collect();
        let ymax = values.iter().flatten().map(|p| p.1).fold(0.0, f64::max) * 1.15 + 1e-6;
        let mut chart = ChartBuilder::on(&area)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(xs[0] - 0.2..xs[xs.len() - 1] + 0.2, 0.0..ymax)
            .unwrap();
        chart.configure_mesh().x_desc(xlabel).draw().unwrap();
        let lines = ESTIMATORS
            .iter()
            .zip(values)
            .zip([BLUE, GREEN, RED])
            .map(|(((_, label), v), colour)| (*label, v, colour));
        draw_lines(&mut chart, lines, 4);
    }
    root.present().unwrap();
}
