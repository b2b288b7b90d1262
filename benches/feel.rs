//! The feel benchmark (`cargo bench --bench feel`): the paper's usability test (section 4.2)
//! with a simulated panel in the loop (`camscroll trial --simulate --subjects 20`): 20
//! simulated subjects x 20 targets for the paper's rule, the defaults and the candidates that
//! were tried for the defaults; per session the median and quartiles over the subjects of
//! t_hit and t_prox/t_hit, the misses, the paper's min..max variation columns, the scroll at
//! rest; and a Fitts' law fit with its throughput (bits/s) across target distances and sizes
//! for the panel's median subject, as TinyMotion (Wang, Zhai and Canny, UIST 2006) reported
//! for camera-phone pointing. Prints the tables; writes them to target/bench-cache/feel/ (or
//! docs/bench/feel.md, feel.json and feel-trajectory.png with `-- --publish`), with the
//! trajectories of one subject like the paper's Figure 5.

use camscroll::config::Settings;
use camscroll::synth::GrayImage;
use camscroll::trial::sessions::{self, SessionSpec};
use camscroll::trial::{
    Fitts, Geometry, PanelOptions, PanelRun, PanelSession, Point, SimOptions, fitts_sequence,
    run_panel, score, simulate,
};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The sessions compared, the paper's rule first (the baseline of the variations): the
/// built-in ones, then the candidates tried for the defaults (name, `--set` pairs over the
/// defaults).
const BUILT_IN: [&str; 3] = ["paper", "default", "linear"];
/// A candidate: its name, what it changes, and the change.
type Candidate = (&'static str, &'static str, fn(&mut Settings));
const CANDIDATES: [Candidate; 3] = [
    (
        "accel-2.5",
        "the acceleration curve before: gain 1 up to 150 px/s, 2.5 from 900 px/s",
        |s| {
            let a = &mut s.scroll.acceleration;
            (a.speed_low, a.speed_high, a.max_gain) = (150.0, 900.0, 2.5);
        },
    ),
    (
        "less-lag",
        "the 1-euro filter's rest cutoff 8 Hz (the defaults' 4)",
        |s| s.scroll.smoothing.min_cutoff = 8.0,
    ),
    ("no-axis-lock", "`scroll.axis_lock.enabled=false`", |s| {
        s.scroll.axis_lock.enabled = false
    }),
];
const SUBJECTS: usize = 20;
const TARGETS: usize = 20;
const SEED: u64 = 1;
/// Fitts' conditions: distances (page px) and centre-zone radii (W = 2 (zone - 8) = 16, 32, 64).
const DISTANCES: [f64; 3] = [120.0, 300.0, 600.0];
const ZONES: [f64; 3] = [16.0, 24.0, 40.0];
/// Targets per distance and size.
const PER: usize = 4;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// One session's Fitts fit, and its condition means (ID, W, MT).
struct FittsRow {
    fitts: Option<Fitts>,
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
    let specs = specs();
    let mut opts = PanelOptions::new(SEED);
    opts.subjects = SUBJECTS;
    opts.targets = TARGETS;
    opts.keep_path = true;
    opts.jobs = std::thread::available_parallelism().map_or(1, |n| n.get().min(4));
    let mut run = run_panel(&specs, &photo, &opts).unwrap();
    run.compare("paper");
    let fitts: Vec<FittsRow> = specs.iter().map(|s| bench_fitts(s, &photo)).collect();
    let seconds = started.elapsed().as_secs_f64();
    let md = markdown(&run, &fitts, seconds);
    print!("{md}");
    std::fs::write(out.join("feel.md"), &md).unwrap();
    std::fs::write(out.join("feel.json"), json(&run, &fitts) + "\n").unwrap();
    let figure: Vec<&PanelSession> = run
        .sessions
        .iter()
        .filter(|s| s.settings == "paper" || s.settings == "default")
        .collect();
    plot(&out.join("feel-trajectory.png"), &figure, run.rest_s);
    eprintln!("written to {}", out.display());
}

fn specs() -> Vec<SessionSpec> {
    let mut out: Vec<SessionSpec> = BUILT_IN
        .iter()
        .map(|n| sessions::built_in(n).unwrap())
        .collect();
    // Constants that are not settings are changed on the settings themselves.
    for (name, what, change) in CANDIDATES {
        let mut spec = sessions::built_in("default").unwrap();
        change(&mut spec.settings);
        spec.name = name.to_string();
        spec.set = vec![what.to_string()];
        out.push(spec);
    }
    out
}

/// The Fitts conditions for the panel's median subject.
fn bench_fitts(session: &SessionSpec, photo: &GrayImage) -> FittsRow {
    let mut records = Vec::new();
    let mut conditions = Vec::new();
    for &zone in &ZONES {
        let g = Geometry {
            zone_radius: zone,
            ..Geometry::SIMULATED
        };
        let opts = SimOptions::new(7, fitts_sequence(7, &DISTANCES, PER, &g), g);
        let r = simulate(session, photo, &opts).unwrap().session;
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
    FittsRow {
        fitts: fit(&records),
        conditions,
    }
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

const INTRO: &str = "# The feel benchmark

`cargo bench --bench feel` (`-- --publish` writes this file): the paper's usability test
(section 4.2) with a simulated panel in the loop (`camscroll trial --simulate --subjects 20`).
Each simulated subject's motor constants are drawn from published distributions (reaction time,
tremor amplitude and frequency, postural drift, submovement timing and endpoint noise, gain
learning, the wrist's reach, a key press; the sources beside the hand model, src/trial/subject.rs).
A subject moves a virtual camera over a photograph with Meyer et al.'s (1988) stochastic
optimized submovements (minimum-jerk profiles, a learnt gain); where a movement would take the
camera beyond the wrist's reach it clutches (pause key, camera back, pause key); between
targets it rests 2 s, holding still with its tremor and drift. 320x240 frames at 30 fps of
simulated time go through the real tracker and gesture stages. The page is 1280x960 px, the
window's centre zone 24 px, targets 8 px, proximity zones 64 px.";

fn markdown(run: &PanelRun, fitts: &[FittsRow], seconds: f64) -> String {
    let mut md = String::new();
    let pct = |v: f64| format!("{:+.0} %", v * 100.0);
    let _ = writeln!(
        md,
        "{INTRO}\n\n## The random task: {SUBJECTS} simulated subjects x {TARGETS} targets (seed {SEED})\n\n\
         Per session: hits of the {} targets; t_hit, the median over the subjects of the seconds to hit\n\
         their 20 targets (the hit ones; a miss counts apart) [first-third quartile]; its variation\n\
         against the paper's rule, of the median, and min..max: the least and the most over the\n\
         subjects, each against its own paper session (the paper's Tables 1 and 2, there against the\n\
         keyboard); the same for t_prox/t_hit (the inaccuracy index); rest: page pixels a minute the\n\
         window moved while the hand rested, over the panel (and the worst subject's); clutches per\n\
         target. The lower, the better.\n\n\
         | session | hits | t_hit s [IQR] | var | min..max | t_prox/t_hit [IQR] | var | min..max | rest px/min (worst) | clutches |\n\
         |---|---|---|---|---|---|---|---|---|---|",
        SUBJECTS * TARGETS
    );
    for s in &run.sessions {
        let v = s.variation.unwrap();
        let (t, p) = (&s.t_hit_s, &s.t_prox_ratio);
        let _ = writeln!(
            md,
            "| {} | {}/{} | {:.1} [{:.1}-{:.1}] | {} | {}..{} | {:.0} % [{:.0}-{:.0}] | {} | {}..{} | {:.1} ({:.1}) | {:.2} |",
            s.settings,
            s.hits,
            s.targets,
            t.median,
            t.q1,
            t.q3,
            pct(v.t_hit.variation),
            pct(v.t_hit.min),
            pct(v.t_hit.max),
            p.median * 100.0,
            p.q1 * 100.0,
            p.q3 * 100.0,
            pct(v.t_prox_ratio.variation),
            pct(v.t_prox_ratio.min),
            pct(v.t_prox_ratio.max),
            s.rest_px_per_min,
            s.rest_px_per_min_subjects.max,
            s.clutches_per_target,
        );
    }
    let _ = writeln!(md, "\nSessions:\n");
    for s in &run.sessions {
        let set = if s.set.is_empty() {
            "the defaults".to_string()
        } else if s.set[0].contains('=') && !s.set[0].contains(' ') {
            format!("`{}`", s.set.join(" "))
        } else {
            s.set.join(" ")
        };
        let _ = writeln!(md, "- {}: {set}", s.settings);
    }
    let _ = writeln!(
        md,
        "\nThe paper's subjects (Tables 1 and 2): keyboard 54 s / 18 %, mouse 14 s / 30 %, touchpad\n\
         19 s / 34 %, camera 43 then 41 s / 33-35 %.\n\n\
         ## Fitts' law: distances {DISTANCES:?} px, widths 16, 32, 64 px, {PER} targets each\n\n\
         The panel's median subject. MT = a + b ID, ID = log2(D / W + 1); throughput TP = mean ID / MT\n\
         over the targets (bits/s; MT includes the reaction time, as the paper's t_hit does).\n\n\
         | session | a (s) | b (s/bit) | r² | TP (bit/s) |\n|---|---|---|---|---|"
    );
    for (s, r) in run.sessions.iter().zip(fitts) {
        match r.fitts {
            Some(f) => {
                let _ = writeln!(
                    md,
                    "| {} | {:.3} | {:.3} | {:.2} | {:.2} |",
                    s.settings, f.a_s, f.b_s_per_bit, f.r2, f.throughput_bps
                );
            }
            None => {
                let _ = writeln!(md, "| {} | - | - | - | - |", s.settings);
            }
        }
    }
    let _ = writeln!(md, "\nMean movement time per condition (s):\n");
    let _ = write!(md, "| session |");
    for (id, w, _) in &fitts[0].conditions {
        let _ = write!(md, " W {w:.0}, ID {id:.2} |");
    }
    let _ = writeln!(md, "\n|---|{}", "---|".repeat(fitts[0].conditions.len()));
    for (s, r) in run.sessions.iter().zip(fitts) {
        let _ = write!(md, "| {} |", s.settings);
        for (_, _, mt) in &r.conditions {
            let _ = write!(md, " {mt:.2} |");
        }
        let _ = writeln!(md);
    }
    let _ = writeln!(
        md,
        "\n![The first 5 targets of subject 0](feel-trajectory.png)\n\n\
         The trajectory of the window's centre over the first 5 targets of subject 0, with the\n\
         paper's rule and the defaults (like the paper's Figure 5): targets as thick circles (the\n\
         centre zone's reach), proximity zones dashed.\n\n\
         {WHY}\n\n\
         Ran in {seconds:.0} s (wall; subjects on parallel threads)."
    );
    md
}

/// Why the defaults are what they are, from the table above.
const WHY: &str = "## Why these defaults

The candidates, each one change from the defaults: `linear` is the defaults before this round
(a constant gain), `accel-2.5` the acceleration curve they shipped switched off (gain 2.5 from
900 px/s), `less-lag` the 1-euro filter's rest cutoff doubled, `no-axis-lock` free panning.
Tried first on a smaller panel (8 subjects x 8 targets, seed 1) and left out: a movement onset
that holds back the motion below the dead zone and releases it once a movement is recognised
(no swallowed starts): +2 % t_hit beside the acceleration alone and twice its rest figure (1.3
against 0.6 px/min), so it is not a stage; a steeper curve (gain 6 from 800 px/s): -2 % t_hit
and 5.7 px/min at rest.

What decides it is the reach. A wrist turns a hand-held camera about 20 degrees either way,
about 100 camera pixels; at gain 1 a target across the 1280-pixel page takes three clutches
(pause, bring the camera back, resume), more than half of t_hit. The paper's rule and the
constant gain tie on time (`linear` +1 %); what the dead zone's hysteresis and the smoothing
buy is a still rest (0.4 px/min against the paper's rule's 146). A gain that grows with speed,
as libinput's pointer acceleration, reaches across the page with half the clutches, while slow
moves (the last pixels of an aim, tremor, drift) keep gain 1, so the rest stays still. The
curve the defaults shipped switched off (`accel-2.5`) is a third slower than the one chosen:
gain 1 up to 100 px/s, rising to 4 at 600 px/s. Less smoothing is 4 % faster but lets tremor
through at rest (3.4 px/min, one subject 43). Without the axis lock the panel is 6 % faster at
the same rest, within the spread; the lock stays on because the trial's targets lie anywhere
on the page while a reader scrolls along one axis, and the trial does not score the sideways
drift of reading. The price of the gain is accuracy: a larger share of t_hit is spent near the
target (t_prox/t_hit 20 % against 11 %), as with the paper's camera (33-35 %) against its
keyboard (18 %); the trajectories show it: a subject's first fast movements overshoot (to the
page's corner) until its hand has learnt the gain.";

fn json(run: &PanelRun, fitts: &[FittsRow]) -> String {
    let v: Vec<serde_json::Value> = run
        .sessions
        .iter()
        .zip(fitts)
        .map(|(s, f)| {
            serde_json::json!({
                "settings": s.settings,
                "set": s.set,
                "subjects": s.subjects,
                "targets": s.targets,
                "hits": s.hits,
                "t_hit_s": s.t_hit_s,
                "t_prox_ratio": s.t_prox_ratio,
                "variation": s.variation,
                "rest_px_per_min": s.rest_px_per_min,
                "unintended_px": s.unintended_px,
                "clutches_per_target": s.clutches_per_target,
                "fitts": f.fitts,
                "conditions": f.conditions.iter().map(|(id, w, mt)| serde_json::json!({"id_bits": id, "width": w, "mt_s": mt})).collect::<Vec<_>>(),
            })
        })
        .collect();
    serde_json::to_string_pretty(&serde_json::json!({ "seed": SEED, "sessions": v })).unwrap()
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
fn plot(path: &Path, sessions: &[&PanelSession], rest_s: f64) {
    font();
    let g = Geometry::SIMULATED;
    let root = BitMapBackend::new(path, (1000, 420)).into_drawing_area();
    root.fill(&WHITE).unwrap();
    let panels = root.split_evenly((1, sessions.len()));
    for (area, session) in panels.iter().zip(sessions) {
        let (name, s) = (&session.settings, &session.per_subject[0]);
        // Each target appears after the rest (at the next frame).
        let end = s.per_target[..5]
            .iter()
            .map(|r| r.t_hit_s + rest_s + 1.0 / 30.0)
            .sum::<f64>();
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
