//! `camscroll trial`: the simulated session end to end through the binary (every target hit,
//! the same figures for a seed), bad input, and the interactive trial in a real terminal
//! (tmux): a camera session driven by a daemon replaying a clip, then a keyboard session
//! driven by arrow keys, the results written and read back.

use crate::support::*;
use camscroll::frame::PixelFormat;
use camscroll::synth::{ClipSpec, GrayImage, write_clip};
use camscroll::trial::{Geometry, Point, sessions::PAPER};
use serde_json::Value;
use std::time::{Duration, Instant};

fn trial_json(args: &[&str]) -> Value {
    let mut all = vec!["trial", "--simulate", "--json"];
    all.extend_from_slice(args);
    let out = run_bin(&all);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{all:?}: {err}");
    serde_json::from_slice(&out.stdout).expect("trial --json prints JSON")
}

#[test]
fn a_simulated_panel_hits_every_target_and_repeats_for_a_seed() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sim");
    let args = ["--subjects", "3", "--targets", "4", "--seed", "5"];
    let a = trial_json(&[&args[..], &["--output", out.to_str().unwrap()]].concat());
    let sessions = a["sessions"].as_array().unwrap();
    let names: Vec<&str> = sessions
        .iter()
        .map(|s| s["settings"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["default", "paper"]);
    assert_eq!(a["subjects"].as_array().unwrap().len(), 3);
    for s in sessions {
        assert_eq!(
            (&s["subjects"], &s["targets"]),
            (&3.into(), &12.into()),
            "{s}"
        );
        assert_eq!(s["hits"], 12, "every target hit: {s}");
        assert_eq!(s["misses"], 0);
        let spread = |key: &str| {
            let v = &s[key];
            let q = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{key}.{k}: {v}"));
            let (q1, m, q3) = (q("q1"), q("median"), q("q3"));
            assert!(q1 <= m && m <= q3, "{key}: {v}");
            m
        };
        let t_hit = spread("t_hit_s");
        assert!(
            t_hit > 4.0 * 0.17,
            "at least a reaction time a target: {t_hit}"
        );
        assert!((0.0..1.0).contains(&spread("t_prox_ratio")));
        assert!(s["rest_px_per_min"].as_f64().unwrap() >= 0.0, "{s}");
        // Each subject's time is the sum of its hit targets' times.
        for run in s["per_subject"].as_array().unwrap() {
            let sum: f64 = run["per_target"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|r| r["hit"] == true)
                .map(|r| r["t_hit_s"].as_f64().unwrap())
                .sum();
            assert!((sum - run["t_hit_hits_s"].as_f64().unwrap()).abs() < 1e-9);
        }
        assert!(
            s["config"]["scroll"]["scale_x"].is_number(),
            "settings recorded: {s}"
        );
    }
    assert_eq!(
        sessions[1]["config"]["scroll"]["smoothing"]["enabled"],
        false
    );
    assert_eq!(a["baseline"], "default");
    assert_eq!(sessions[0]["variation"]["t_hit"]["variation"], 0.0);
    // The same seed, the same figures (on one thread or several); another seed, others.
    assert_eq!(a, trial_json(&args));
    assert_eq!(a, trial_json(&[&args[..], &["--jobs", "1"]].concat()));
    let other = trial_json(&[
        "--subjects",
        "3",
        "--targets",
        "4",
        "--seed",
        "6",
        "--sessions",
        "paper",
    ]);
    assert_ne!(other["sessions"][0]["t_hit_s"], sessions[1]["t_hit_s"]);
    // The files: the same JSON, and one CSV row per target of every subject.
    let written: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("sim.json")).unwrap())
            .unwrap();
    assert_eq!(written, a);
    let csv = std::fs::read_to_string(dir.path().join("sim.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 12, "{csv}");
    assert!(csv.starts_with("session,subject,target,"));
}

#[test]
fn the_table_and_the_help_explain_the_figures() {
    let out = run_bin(&[
        "trial",
        "--simulate",
        "--subjects",
        "2",
        "--targets",
        "2",
        "--sessions",
        "paper",
    ]);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        table.contains("t_hit") && table.contains("paper"),
        "{table}"
    );
    assert!(table.contains("var: against paper"), "{table}");
    let help = run_bin(&["trial", "--help"]);
    let help = String::from_utf8_lossy(&help.stdout);
    for word in [
        "t_prox/t_hit",
        "inaccuracy",
        "Tables 1 and 2",
        "throughput",
        "Meyer",
        "--subjects",
        "quartile",
        "rest",
        "clutch",
    ] {
        assert!(help.contains(word), "{word} not in:\n{help}");
    }
}

#[test]
fn bad_trial_input_is_named_with_exit_2() {
    let cases: [(&[&str], &str); 5] = [
        (&["--set", "scroll.nope=1"], "scroll.nope"),
        (&["--seed", "abc"], "--seed"),
        (&["--sessions", "bogus"], "bogus"),
        (&["--session", "x=tracker.features=-3"], "tracker.features"),
        (&["--photo", "/no/such/photo.pgm"], "/no/such/photo.pgm"),
    ];
    for (args, named) in cases {
        let mut all = vec!["trial", "--simulate", "--subjects", "1", "--targets", "1"];
        all.extend_from_slice(args);
        let out = run_bin(&all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(named), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?}");
    }
    let out = run_bin(&["trial", "--sessions", "joystick"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("joystick"));
}

/// The two numbers after `label` ("view 1200,800") in the status line.
fn pair_after(pane: &str, label: &str) -> Point {
    let at = pane
        .find(label)
        .unwrap_or_else(|| panic!("no {label:?} in {pane}"))
        + label.len();
    let word = pane[at..].split_whitespace().next().unwrap();
    let (x, y) = word.split_once(',').unwrap();
    Point::new(x.parse().unwrap(), y.parse().unwrap())
}

/// A seed whose first target lies 250 to 450 page pixels from the start.
fn near_seed(g: &Geometry) -> (u64, Point) {
    (1..1000)
        .map(|s| (s, camscroll::trial::sequence(s, 1, g)[0]))
        .find(|(_, t)| (250.0..450.0).contains(&t.distance(g.start())))
        .unwrap()
}

/// A clip whose camera moves in a straight line by `by` camera pixels (and 30 % beyond),
/// after a rest: 160x120 at zoom 2 over a photograph large enough.
fn straight_clip(path: &std::path::Path, by: Point) {
    let photo = GrayImage::load_pgm(&root().join("fixtures/photos/coffee.pgm")).unwrap();
    let photo = photo.mirror_tiled(1400, 1200);
    let start = (500.0, 450.0);
    let n = 90;
    let mut p: Vec<(f64, f64)> = vec![start; 10];
    for k in 1..=n {
        let f = 1.3 * k as f64 / n as f64;
        p.push((start.0 + 2.0 * by.x * f, start.1 + 2.0 * by.y * f));
    }
    p.extend(std::iter::repeat_n(*p.last().unwrap(), 10));
    let spec = ClipSpec {
        width: 160,
        height: 120,
        zoom: 2.0,
        path: p,
        blur_samples: 2,
        exposure: 0.5,
        noise_sigma: 2.0,
        seed: 4,
        fps: 30.0,
    };
    write_clip(&photo, &spec, PixelFormat::Gray, path).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_interactive_trial_runs_a_camera_then_a_keyboard_session_and_records_them() {
    let dir = tempfile::tempdir().unwrap();
    let g = Geometry::TERMINAL;
    let (seed, target) = near_seed(&g);
    // The paper's rule at scale 4: the camera moves a quarter of the page distance.
    let start = g.start();
    let clip = dir.path().join("aim.y4m");
    straight_clip(
        &clip,
        Point::new((target.x - start.x) / 4.0, (target.y - start.y) / 4.0),
    );
    let sock = dir.path().join("cs.sock");
    let mut sets: Vec<&str> = PAPER.to_vec();
    sets.extend([
        "scroll.scale_x=4",
        "scroll.scale_y=4",
        "replay.realtime=true",
    ]);
    let daemon = TestDaemon::start(
        TestSettings::replay(&clip)
            .socket(&sock)
            .paused()
            .set(&sets)
            .build(),
    )
    .await;
    let relay = Relay::start(&sock, &dir.path().join("relay.sock"));
    let results = dir.path().join("results");
    let cmd = format!(
        "{} trial --sessions camera,keyboard --targets 1 --seed {seed} --time-limit 30 --socket {} --output {}",
        bin().display(),
        relay.path().display(),
        results.display()
    );
    let tmux = Tmux::new(format!("camscroll-trial-{}", std::process::id()), "trial");
    let out = tmux.cmd(&[
        "new-session",
        "-d",
        "-s",
        "trial",
        "-x",
        "160",
        "-y",
        "40",
        &cmd,
    ]);
    assert!(out.status.success(), "{out:?}");
    tmux.wait_for("Session 1/2: camera");
    relay.wait_for_subscriptions(1).await;
    tmux.cmd(&["send-keys", "-t", "trial", "Space"]);
    tmux.wait_for("target 1/1");
    // The clip plays: the window moves onto the target and the keyboard session comes.
    resume(&sock).await;
    tmux.wait_for("Session 2/2: keyboard");
    tmux.cmd(&["send-keys", "-t", "trial", "Space"]);
    let pane = tmux.wait_for("target 1/1");
    let status = pane.lines().find(|l| l.contains(" view ")).unwrap();
    let view = pair_after(status, " view ");
    let shown = pair_after(&status[status.find(" view ").unwrap()..], " target ");
    assert_eq!(view, start);
    assert!(shown.distance(target) < 1.0, "{shown:?} vs {target:?}");
    let cols = ((target.x - view.x) / 8.0).round() as i64;
    let rows = ((target.y - view.y) / 16.0).round() as i64;
    let key = |n: i64, pos: &str, neg: &str| {
        let name = if n >= 0 { pos } else { neg };
        tmux.cmd(&["send-keys", "-t", "trial", "-N", &n.abs().to_string(), name]);
    };
    key(cols, "Right", "Left");
    key(rows, "Down", "Up");
    // The run ends by itself and writes the results.
    let json = results.with_extension("json");
    let deadline = Instant::now() + WAIT;
    while !json.exists() {
        assert!(
            Instant::now() < deadline,
            "no results; pane:\n{}",
            tmux.pane()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(200));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(r["seed"], seed);
    assert_eq!(r["baseline"], "keyboard");
    let s = r["sessions"].as_array().unwrap();
    assert_eq!(s.len(), 2, "{r}");
    assert_eq!(
        (s[0]["input"].as_str(), s[1]["input"].as_str()),
        (Some("camera"), Some("keyboard"))
    );
    assert_eq!(
        s[0]["hits"], 1,
        "the clip moved the window onto the target: {r}"
    );
    assert_eq!(s[1]["hits"], 1, "{r}");
    // The daemon's settings in force are recorded with the camera session.
    assert_eq!(s[0]["config"]["scroll"]["scale_x"], 4.0);
    assert_eq!(s[0]["config"]["scroll"]["smoothing"]["enabled"], false);
    assert!(s[1]["config"].is_null());
    assert_eq!(s[1]["variation"]["t_hit"], 0.0);
    assert!(s[0]["variation"]["t_hit"].is_number());
    let csv = std::fs::read_to_string(results.with_extension("csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    daemon.stop().await;
}
