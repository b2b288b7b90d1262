//! A trial's results: JSON (everything, with the settings in force), CSV (one row per
//! target) and the table printed at the end.

use super::TrialError;
use super::hand::HandParams;
use super::score::{Summary, TargetRecord, Variation};
use super::task::{Geometry, Point};
use crate::safe_write::{Options, SafeFile};
use serde::Serialize;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// One session's results.
#[derive(Debug, Clone, Serialize)]
pub struct SessionResult {
    /// The session's name: its settings (`default`, `paper`...) or its input (`keyboard`).
    pub settings: String,
    /// What moved the window: `simulated`, `camera`, `keyboard`, `mouse`.
    pub input: String,
    #[serde(flatten)]
    pub summary: Summary,
    /// Against the run's baseline session (zero for the baseline itself).
    pub variation: Option<Variation>,
    /// The `--set` pairs this session applies over its base.
    pub set: Vec<String>,
    /// The settings in force (the tracker and scroll sections; for a camera session, the
    /// daemon's); null for the terminal's own inputs.
    pub config: serde_json::Value,
    pub per_target: Vec<TargetRecord>,
    /// The cursor path (t, position), for plots; not written.
    #[serde(skip)]
    pub path: Vec<(f64, Point)>,
}

/// A run's results.
#[derive(Debug, Clone, Serialize)]
pub struct TrialResult {
    pub seed: u64,
    pub geometry: Geometry,
    /// The session the variations are against.
    pub baseline: Option<String>,
    /// The simulated hand's constants (simulated runs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hand: Option<HandParams>,
    pub sessions: Vec<SessionResult>,
}

impl TrialResult {
    /// Sets every session's variation against `baseline` (the first session of that name, or
    /// of that input), or against the first session when none matches.
    pub fn compare(&mut self, baseline: &str) {
        let base = self
            .sessions
            .iter()
            .position(|s| s.settings == baseline)
            .or_else(|| self.sessions.iter().position(|s| s.input == baseline))
            .or(if self.sessions.is_empty() {
                None
            } else {
                Some(0)
            });
        let Some(b) = base else { return };
        let base = self.sessions[b].summary.clone();
        self.baseline = Some(self.sessions[b].settings.clone());
        for s in &mut self.sessions {
            s.variation = Some(Variation::of(&s.summary, &base));
        }
    }

    pub fn json(&self) -> String {
        serde_json::to_string_pretty(self).expect("results serialize") + "\n"
    }

    /// One row per target.
    pub fn csv(&self) -> String {
        let mut out = String::from(
            "session,input,target,target_x,target_y,start_x,start_y,distance,width,id_bits,t_hit_s,t_prox_s,hit,prox_exits\n",
        );
        let w = self.geometry.width();
        for s in &self.sessions {
            for r in &s.per_target {
                let _ = writeln!(out, "{},{},{}", s.settings, s.input, r.csv_fields(w));
            }
        }
        out
    }

    /// The table printed at the end, with the variation as in the paper's Tables 1 and 2.
    pub fn table(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{:<14} {:<9} {:>4} {:>6} {:>8} {:>7} {:>8} {:>8} {:>10}",
            "session",
            "input",
            "hits",
            "misses",
            "t_hit s",
            "prox %",
            "var t",
            "var prox",
            "TP bit/s"
        );
        let pct = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:+.0}%", v * 100.0));
        for s in &self.sessions {
            let m = &s.summary;
            let _ = writeln!(
                out,
                "{:<14} {:<9} {:>4} {:>6} {:>8.1} {:>7.1} {:>8} {:>8} {:>10}",
                s.settings,
                s.input,
                format!("{}/{}", m.hits, m.targets),
                m.misses,
                m.t_hit_s,
                m.t_prox_ratio * 100.0,
                pct(s.variation.map(|v| v.t_hit)),
                pct(s.variation.map(|v| v.t_prox_ratio)),
                m.fitts
                    .map_or("-".to_string(), |f| format!("{:.2}", f.throughput_bps)),
            );
        }
        if let Some(b) = &self.baseline {
            let _ = writeln!(
                out,
                "variation against {b} (the lower, the better); seed {}",
                self.seed
            );
        }
        out
    }

    /// Writes `PATH.json` and `PATH.csv` (an extension .json or .csv on `path` is dropped);
    /// returns the two paths.
    pub fn write(&self, path: &Path) -> Result<(PathBuf, PathBuf), TrialError> {
        write_pair(path, &self.json(), &self.csv())
    }
}

/// Writes `json` to `PATH.json` and `csv` to `PATH.csv` (an extension .json or .csv on
/// `path` is dropped); returns the two paths.
pub fn write_pair(path: &Path, json: &str, csv: &str) -> Result<(PathBuf, PathBuf), TrialError> {
    let stem = match path.extension().and_then(|e| e.to_str()) {
        Some("json" | "csv") => path.with_extension(""),
        _ => path.to_path_buf(),
    };
    let with = |ext: &str| {
        let mut p = stem.clone().into_os_string();
        p.push(ext);
        PathBuf::from(p)
    };
    let (json_path, csv_path) = (with(".json"), with(".csv"));
    // Both written before either takes its place, so that a full disk leaves neither.
    let mut files = Vec::new();
    for (p, text) in [(&json_path, json), (&csv_path, csv)] {
        let mut f = SafeFile::create(p, Options::rewrite(0o644))?;
        f.write_all(text.as_bytes())
            .map_err(|source| f.io_error(source))?;
        files.push(f);
    }
    for f in files {
        f.commit()?;
    }
    Ok((json_path, csv_path))
}
