//! The feel benchmark (`cargo bench --bench feel`): the paper's usability test (section 4.2)
//! with a simulated hand in the loop (`camscroll trial --simulate`), for the paper's rule, the
//! defaults, acceleration on and inertia on: t_hit and t_prox/t_hit on the random 20-target
//! task (several simulated subjects, as the paper averaged its 20), and a Fitts' law fit with
//! its throughput (bits/s) across target distances and sizes, as TinyMotion (Wang, Zhai and
//! Canny, UIST 2006) reported for camera-phone pointing. Prints the tables; writes them to
//! target/bench-cache/feel/ (or docs/bench/feel.md, feel.json and feel-trajectory.png with
//! `-- --publish`), with the trajectories of one session like the paper's Figure 5.

use camscroll::synth::GrayImage;
use camscroll::trial::sessions::{self, SessionSpec};
use camscroll::trial::{
    Fitts, Geometry, Point, SessionResult, SimOptions, Summary, fitts_sequence, score, sequence,
    simulate,
};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The sessions compared, the paper's rule first (the baseline of the variations).
const SESSIONS: [&str; 4] = ["paper", "default", "acceleration", "inertia"];
/// Simulated subjects: the seed of each one's targets and hand noise.
const SUBJECTS: [u64; 3] = [1, 2, 3];
const TARGETS: usize = 20;
/// Fitts' conditions: distances (page px) and centre-zone radii (W = 2 (zone - 8) = 16, 32, 64).
const DISTANCES: [f64; 3] = [120.0, 300.0, 600.0];
const ZONES: [f64; 3] = [16.0, 24.0, 40.0];
/// Targets per distance and size.
const PER: usize = 4;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// One session's figures: the random task over the subjects, and the Fitts fit.
struct Row {
    name: &'static str,
    t_hit: f64,
    ratio: f64,
    hits: usize,
    targets: usize,
    exits: f64,
    fitts: Option<Fitts>,
    /// Condition means (ID, MT), for the table.
    conditions: Vec<(f64, f64, f64)>,
}

fn main() {
    let publish = std::env::args().any(|a| a == "--publish");
    let out = if publish {
        root().join("docs/bench")
    } else {
        root().join("target/bench-cache/feel")
    };
    std::fs::create_dir_all(&out).unwrap();
    let photo = GrayImage::load_pgm(&root().join("fixtures/photos/coffee.pgm")).unwrap();
    let started = std::time::Instant::now();
    // Sessions run on their own threads (each its own flow worker and OpenCV state).
    let results: Vec<(Row, Vec<SessionResult>)> = std::thread::scope(|s| {
        let handles: Vec<_> = SESSIONS
            .iter()
            .map(|&name| {
                let photo = &photo;
                s.spawn(move || bench_session(name, photo))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let seconds = started.elapsed().as_secs_f64();
    let rows: Vec<&Row> = results.iter().map(|(r, _)| r).collect();
    let md = markdown(&rows, seconds);
    print!("{md}");
    std::fs::write(out.join("feel.md"), &md).unwrap();
    std::fs::write(out.join("feel.json"), json(&rows) + "\n").unwrap();
    let figure: Vec<(&str, &SessionResult)> = results
        .iter()
        .filter(|(r, _)| r.name == "paper" || r.name == "default")
        .map(|(r, s)| (r.name, &s[0]))
        .collect();
    plot(&out.join("feel-trajectory.png"), &figure);
    eprintln!("written to {}", out.display());
}

fn spec(name: &str) -> SessionSpec {
    sessions::built_in(name).unwrap()
}

/// The random task for every subject, then the Fitts conditions (subject 1).
fn bench_session(name: &'static str, photo: &GrayImage) -> (Row, Vec<SessionResult>) {
    let g = Geometry::SIMULATED;
    let session = spec(name);
    let mut runs = Vec::new();
    for &seed in &SUBJECTS {
        let mut opts = SimOptions::new(seed, sequence(seed, TARGETS, &g), g);
        opts.keep_path = seed == SUBJECTS[0];
        runs.push(simulate(&session, photo, &opts).unwrap());
    }
    let n = runs.len() as f64;
    let mean = |f: &dyn Fn(&Summary) -> f64| runs.iter().map(|r| f(&r.summary)).sum::<f64>() / n;
    let mut records = Vec::new();
    let mut conditions = Vec::new();
    for &zone in &ZONES {
        let g = Geometry {
            zone_radius: zone,
            ..Geometry::SIMULATED
        };
        let opts = SimOptions::new(7, fitts_sequence(7, &DISTANCES, PER, &g), g);
        let r = simulate(&session, photo, &opts).unwrap();
        for (k, &d) in DISTANCES.iter().enumerate() {
            let mts: Vec<f64> = r
                .per_target
                .iter()
                .skip(k)
                .step_by(DISTANCES.len())
                .map(|t| t.t_hit_s)
                .collect();
            let id = score::index_of_difficulty(d, g.width());
            conditions.push((id, g.width(), mts.iter().sum::<f64>() / mts.len() as f64));
        }
        // One pooled fit over every condition (each target's ID at its own width).
        for t in &r.per_target {
            let id = score::index_of_difficulty(t.distance(), g.width());
            records.push((id, t.t_hit_s, t.hit));
        }
    }
    let fitts = fit(&records);
    let row = Row {
        name,
        t_hit: mean(&|s| s.t_hit_s),
        ratio: mean(&|s| s.t_prox_ratio),
        hits: runs.iter().map(|r| r.summary.hits).sum(),
        targets: runs.iter().map(|r| r.summary.targets).sum(),
        exits: mean(&|s| f64::from(s.prox_exits)),
        fitts,
        conditions,
    };
    (row, runs)
}

/// MT = a + b ID over (ID, MT, hit) triples of hit targets; throughput the mean ID / MT.
fn fit(points: &[(f64, f64, bool)]) -> Option<Fitts> {
    // The records' own fit wants one width; a width of 1 and D = 2^ID - 1 gives the same ID.
    let records: Vec<score::TargetRecord> = points
        .iter()
        .map(|&(id, mt, hit)| score::TargetRecord {
            index: 0,
            target: Point::new(id.exp2() - 1.0, 0.0),
            start: Point::new(0.0, 0.0),
            t_hit_s: mt,
            t_prox_s: 0.0,
            hit,
            prox_exits: 0,
        })
        .collect();
    score::fitts(&records, 1.0)
}

fn markdown(rows: &[&Row], seconds: f64) -> String {
    let mut md = String::new();
    let base = rows.iter().find(|r| r.name == "paper").unwrap();
    let pct = |v: f64, b: f64| format!("{:+.0} %", (v - b) / b * 100.0);
    let _ = writeln!(
        md,
        "# The feel benchmark\n\n`cargo bench --bench feel` (`-- --publish` writes this file): the paper's usability test\n\
         (section 4.2) with a simulated hand in the loop (`camscroll trial --simulate`: Meyer et al.'s\n\
         1988 stochastic optimized-submovement model with minimum-jerk submovements, a reaction time,\n\
         tremor and a learnt gain) moving a virtual camera over a photograph; 320x240 frames at 30 fps\n\
         of simulated time through the real tracker and gesture stages. The page is 1280x960 px, the\n\
         window's centre zone 24 px, targets 8 px, proximity zones 64 px.\n\n\
         ## The random task: {TARGETS} targets, {} simulated subjects (means)\n\n\
         Variation against the paper's rule, as the paper's Tables 1 and 2 give it against the keyboard\n\
         (the lower, the better).\n\n\
         | session | hits | t_hit (s) | variation | t_prox/t_hit | variation | overshoots / session |\n\
         |---|---|---|---|---|---|---|",
        SUBJECTS.len()
    );
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {}/{} | {:.1} | {} | {:.0} % | {} | {:.1} |",
            r.name,
            r.hits,
            r.targets,
            r.t_hit,
            pct(r.t_hit, base.t_hit),
            r.ratio * 100.0,
            pct(r.ratio, base.ratio),
            r.exits
        );
    }
    let _ = writeln!(
        md,
        "\nThe paper's subjects (Tables 1 and 2): keyboard 54 s / 18 %, mouse 14 s / 30 %, touchpad\n\
         19 s / 34 %, camera 43 then 41 s / 33-35 %.\n\n\
         ## Fitts' law: distances {DISTANCES:?} px, widths 16, 32, 64 px, {PER} targets each\n\n\
         MT = a + b ID, ID = log2(D / W + 1); throughput TP = mean ID / MT over the targets (bits/s;\n\
         MT includes the reaction time, as the paper's t_hit does).\n\n\
         | session | a (s) | b (s/bit) | r² | TP (bit/s) |\n|---|---|---|---|---|"
    );
    for r in rows {
        match r.fitts {
            Some(f) => {
                let _ = writeln!(
                    md,
                    "| {} | {:.3} | {:.3} | {:.2} | {:.2} |",
                    r.name, f.a_s, f.b_s_per_bit, f.r2, f.throughput_bps
                );
            }
            None => {
                let _ = writeln!(md, "| {} | - | - | - | - |", r.name);
            }
        }
    }
    let _ = writeln!(md, "\nMean movement time per condition (s):\n");
    let _ = write!(md, "| session |");
    for (id, w, _) in &rows[0].conditions {
        let _ = write!(md, " W {w:.0}, ID {id:.2} |");
    }
    let _ = writeln!(md, "\n|---|{}", "---|".repeat(rows[0].conditions.len()));
    for r in rows {
        let _ = write!(md, "| {} |", r.name);
        for (_, _, mt) in &r.conditions {
            let _ = write!(md, " {mt:.2} |");
        }
        let _ = writeln!(md);
    }
    let _ = writeln!(
        md,
        "\n![The first 5 targets of subject 1](feel-trajectory.png)\n\n\
         The trajectory of the window's centre over the first 5 targets of subject 1, with the\n\
         paper's rule and the defaults (like the paper's Figure 5): targets as thick circles (the\n\
         centre zone's reach), proximity zones dashed.\n\n\
         Ran in {seconds:.0} s (wall; sessions on parallel threads)."
    );
    md
}

fn json(rows: &[&Row]) -> String {
    let v: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            serde_json::json!({
                "settings": r.name,
                "targets": r.targets,
                "hits": r.hits,
                "t_hit_s": r.t_hit,
                "t_prox_ratio": r.ratio,
                "prox_exits": r.exits,
                "fitts": r.fitts,
                "conditions": r.conditions.iter().map(|(id, w, mt)| serde_json::json!({"id_bits": id, "width": w, "mt_s": mt})).collect::<Vec<_>>(),
            })
        })
        .collect();
    serde_json::to_string_pretty(&serde_json::json!({ "sessions": v })).unwrap()
}

fn font() {
    let path = PathBuf::from("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf");
    let bytes: &'static [u8] = Box::leak(
        std::fs::read(&path)
            .expect("fonts-dejavu-core is installed")
            .into_boxed_slice(),
    );
    let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
}

/// The paper's Figure 5: the first five targets' trajectories, one panel per session.
fn plot(path: &Path, sessions: &[(&str, &SessionResult)]) {
    font();
    let g = Geometry::SIMULATED;
    let root = BitMapBackend::new(path, (1000, 420)).into_drawing_area();
    root.fill(&WHITE).unwrap();
    let panels = root.split_evenly((1, sessions.len()));
    for (area, (name, s)) in panels.iter().zip(sessions) {
        let end = s.per_target[..5].iter().map(|r| r.t_hit_s).sum::<f64>();
        let pts: Vec<(f64, f64)> = s
            .path
            .iter()
            .filter(|(t, _)| *t <= end)
            .map(|(_, p)| (p.x, -p.y))
            .collect();
        let mut chart = ChartBuilder::on(area)
            .caption(format!("({name})"), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(0.0..g.page_width, -g.page_height..0.0)
            .unwrap();
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x (page px)")
            .y_desc("y (page px, down)")
            .y_label_formatter(&|v: &f64| format!("{:.0}", -v))
            .draw()
            .unwrap();
        chart
            .draw_series(LineSeries::new(pts, BLUE.stroke_width(1)))
            .unwrap();
        for r in &s.per_target[..5] {
            // Up is -y: the page's y grows downwards.
            let c = (r.target.x, -r.target.y);
            let reach = g.zone_radius - g.target_radius;
            chart
                .draw_series(std::iter::once(circle_at(c, reach, RED.stroke_width(3))))
                .unwrap();
            chart.draw_series(dashed_circle(c, g.prox_radius)).unwrap();
        }
    }
    root.present().unwrap();
}

fn circle_at(c: (f64, f64), r: f64, style: ShapeStyle) -> PathElement<(f64, f64)> {
    let pts: Vec<(f64, f64)> = (0..=48)
        .map(|k| {
            let a = k as f64 / 48.0 * std::f64::consts::TAU;
            (c.0 + r * a.cos(), c.1 + r * a.sin())
        })
        .collect();
    PathElement::new(pts, style)
}

fn dashed_circle(c: (f64, f64), r: f64) -> Vec<PathElement<(f64, f64)>> {
    (0..24)
        .map(|k| {
            let a0 = k as f64 / 24.0 * std::f64::consts::TAU;
            let a1 = a0 + 0.5 / 24.0 * std::f64::consts::TAU;
            PathElement::new(
                vec![
                    (c.0 + r * a0.cos(), c.1 + r * a0.sin()),
                    (c.0 + r * a1.cos(), c.1 + r * a1.sin()),
                ],
                BLACK.stroke_width(1),
            )
        })
        .collect()
}
