//! The simulated panel: every session's settings tried by the same subjects on the same
//! targets (the paper's design: one target sequence per subject, the same in every
//! session), and the figures of a population: the median and quartiles of t_hit and
//! t_prox/t_hit over the subjects, the misses apart from the time of the hits, the variation
//! against a baseline session with its minimum and maximum over the subjects (the paper's
//! Tables 1 and 2), and the scroll at rest.

use super::TrialError;
use super::report::write_pair;
use super::score::{Summary, TargetRecord};
use super::sessions::SessionSpec;
use super::simulate::{SimOptions, simulate};
use super::subject::{Subject, panel};
use super::task::{Geometry, Point, sequence};
use crate::synth::GrayImage;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// How a panel runs.
#[derive(Debug, Clone, PartialEq)]
pub struct PanelOptions {
    pub seed: u64,
    pub subjects: usize,
    pub targets: usize,
    pub time_limit: f64,
    pub rest_s: f64,
    /// Subjects simulated at once (threads); the figures do not depend on it.
    pub jobs: usize,
    /// Keep the cursor path of the first subject (for plots).
    pub keep_path: bool,
}

impl PanelOptions {
    /// The paper's panel: 20 subjects, 20 targets each.
    pub fn new(seed: u64) -> PanelOptions {
        let defaults = SimOptions::new(0, Vec::new(), Geometry::SIMULATED);
        PanelOptions {
            seed,
            subjects: 20,
            targets: 20,
            time_limit: defaults.time_limit,
            rest_s: defaults.rest_s,
            jobs: 1,
            keep_path: false,
        }
    }
}

/// One subject's session.
#[derive(Debug, Clone, Serialize)]
pub struct SubjectRun {
    pub subject: usize,
    pub seed: u64,
    #[serde(flatten)]
    pub summary: Summary,
    /// The hit targets' times summed (misses apart), seconds, and their t_prox share.
    pub t_hit_hits_s: f64,
    pub t_prox_ratio_hits: f64,
    pub rest_s: f64,
    pub rest_px: f64,
    pub unintended_px: f64,
    pub clutches: u32,
    pub submovements: u32,
    pub per_target: Vec<TargetRecord>,
    #[serde(skip)]
    pub path: Vec<(f64, Point)>,
}

/// The median and quartiles of a figure over the subjects, and its extremes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    pub median: f64,
    pub q1: f64,
    pub q3: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    /// Of `values` (not empty): quartiles by linear interpolation between order statistics
    /// (type 7, as R's and numpy's default).
    pub fn of(values: &[f64]) -> Spread {
        let mut v: Vec<f64> = values.to_vec();
        v.sort_by(f64::total_cmp);
        let q = |p: f64| {
            if v.is_empty() {
                return f64::NAN;
            }
            let h = (v.len() - 1) as f64 * p;
            let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
            v[lo] + (v[hi] - v[lo]) * (h - h.floor())
        };
        Spread {
            median: q(0.5),
            q1: q(0.25),
            q3: q(0.75),
            min: q(0.0),
            max: q(1.0),
        }
    }
}

/// A session's variation against the baseline's, as the paper's Tables 1 and 2: of the
/// panel's figure (here the median), and the least and the most over the subjects (each
/// subject against its own baseline session).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Variation {
    pub variation: f64,
    pub min: f64,
    pub max: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Variations {
    pub t_hit: Variation,
    pub t_prox_ratio: Variation,
}

/// One session over the panel.
#[derive(Debug, Clone, Serialize)]
pub struct PanelSession {
    pub settings: String,
    pub set: Vec<String>,
    /// The settings in force (the tracker and scroll sections).
    pub config: serde_json::Value,
    pub subjects: usize,
    /// Targets over the panel (subjects x targets each), hit and missed.
    pub targets: usize,
    pub hits: usize,
    pub misses: usize,
    /// Per subject: the hit targets' times summed (misses apart), seconds.
    pub t_hit_s: Spread,
    /// Per subject: t_prox / t_hit over the hit targets.
    pub t_prox_ratio: Spread,
    /// Page pixels the window moved per minute of rest, over the whole panel, and its
    /// spread over the subjects.
    pub rest_px_per_min: f64,
    pub rest_px_per_min_subjects: Spread,
    /// Page pixels moved while the hand meant to hold still (rest, and the reaction time
    /// before a movement), per minute of the session's hand-still time.
    pub unintended_px: f64,
    /// Clutches (pause, reposition, resume) per target, over the panel.
    pub clutches_per_target: f64,
    pub submovements_per_target: f64,
    /// Overshoots (exits from a proximity zone before the hit) per target.
    pub overshoots_per_target: f64,
    /// Against the run's baseline session.
    pub variation: Option<Variations>,
    pub per_subject: Vec<SubjectRun>,
}

/// A panel run: every session on the same subjects.
#[derive(Debug, Clone, Serialize)]
pub struct PanelRun {
    pub seed: u64,
    pub geometry: Geometry,
    pub subjects: Vec<Subject>,
    pub targets_per_subject: usize,
    pub rest_s: f64,
    pub time_limit_s: f64,
    /// The session the variations are against.
    pub baseline: Option<String>,
    pub sessions: Vec<PanelSession>,
}

/// Runs each session of `specs` on the panel of `opts` over `photo`.
pub fn run_panel(
    specs: &[SessionSpec],
    photo: &GrayImage,
    opts: &PanelOptions,
) -> Result<PanelRun, TrialError> {
    let g = Geometry::SIMULATED;
    let subjects = panel(opts.seed, opts.subjects);
    let tasks: Vec<(usize, usize)> = (0..specs.len())
        .flat_map(|s| (0..subjects.len()).map(move |k| (s, k)))
        .collect();
    let run = |&(s, k): &(usize, usize)| {
        let subject = &subjects[k];
        let mut o = SimOptions::new(subject.seed, sequence(subject.seed, opts.targets, &g), g);
        o.hand = subject.hand;
        o.time_limit = opts.time_limit;
        o.rest_s = opts.rest_s;
        o.keep_path = opts.keep_path && k == 0;
        simulate(&specs[s], photo, &o).map(|r| subject_run(subject, r))
    };
    let results = parallel(&tasks, opts.jobs.max(1), run)?;
    let mut sessions = Vec::new();
    let mut results = results.into_iter();
    for spec in specs {
        let runs: Vec<SubjectRun> = results.by_ref().take(subjects.len()).collect();
        sessions.push(session(spec, runs));
    }
    Ok(PanelRun {
        seed: opts.seed,
        geometry: g,
        subjects,
        targets_per_subject: opts.targets,
        rest_s: opts.rest_s,
        time_limit_s: opts.time_limit,
        baseline: None,
        sessions,
    })
}

/// `f` over `items` on `jobs` threads, the results in the items' order.
fn parallel<T: Sync, R: Send>(
    items: &[T],
    jobs: usize,
    f: impl Fn(&T) -> Result<R, TrialError> + Sync,
) -> Result<Vec<R>, TrialError> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut done: Vec<(usize, Result<R, TrialError>)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..jobs.min(items.len()).max(1))
            .map(|_| {
                scope.spawn(|| {
                    let mut out = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some(item) = items.get(i) else { break };
                        let r = f(item);
                        let failed = r.is_err();
                        out.push((i, r));
                        if failed {
                            break;
                        }
                    }
                    out
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().expect("a panel thread panicked"))
            .collect()
    });
    done.sort_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, r)| r).collect()
}

fn subject_run(subject: &Subject, r: super::simulate::SimResult) -> SubjectRun {
    let records = &r.session.per_target;
    let hit =
        |f: &dyn Fn(&TargetRecord) -> f64| -> f64 { records.iter().filter(|t| t.hit).map(f).sum() };
    let t_hit = hit(&|t| t.t_hit_s);
    let t_prox = hit(&|t| t.t_prox_s);
    SubjectRun {
        subject: subject.index,
        seed: subject.seed,
        summary: r.session.summary,
        t_hit_hits_s: t_hit,
        t_prox_ratio_hits: if t_hit > 0.0 { t_prox / t_hit } else { 0.0 },
        rest_s: r.rest_s,
        rest_px: r.rest_px,
        unintended_px: r.unintended_px,
        clutches: r.clutches,
        submovements: r.submovements,
        per_target: r.session.per_target,
        path: r.session.path,
    }
}

fn per_min(px: f64, s: f64) -> f64 {
    if s > 0.0 { px / s * 60.0 } else { 0.0 }
}

fn session(spec: &SessionSpec, runs: Vec<SubjectRun>) -> PanelSession {
    let sum = |f: &dyn Fn(&SubjectRun) -> f64| runs.iter().map(f).sum::<f64>();
    let targets = runs.iter().map(|r| r.summary.targets).sum::<usize>();
    let hits = runs.iter().map(|r| r.summary.hits).sum::<usize>();
    let per_target = |v: f64| if targets > 0 { v / targets as f64 } else { 0.0 };
    let spread =
        |f: &dyn Fn(&SubjectRun) -> f64| Spread::of(&runs.iter().map(f).collect::<Vec<_>>());
    PanelSession {
        settings: spec.name.clone(),
        set: spec.set.clone(),
        config: super::sessions::recorded(&spec.settings),
        subjects: runs.len(),
        targets,
        hits,
        misses: targets - hits,
        t_hit_s: spread(&|r| r.t_hit_hits_s),
        t_prox_ratio: spread(&|r| r.t_prox_ratio_hits),
        rest_px_per_min: per_min(sum(&|r| r.rest_px), sum(&|r| r.rest_s)),
        rest_px_per_min_subjects: spread(&|r| per_min(r.rest_px, r.rest_s)),
        unintended_px: sum(&|r| r.unintended_px),
        clutches_per_target: per_target(sum(&|r| f64::from(r.clutches))),
        submovements_per_target: per_target(sum(&|r| f64::from(r.submovements))),
        overshoots_per_target: per_target(sum(&|r| f64::from(r.summary.prox_exits))),
        variation: None,
        per_subject: runs,
    }
}

fn variation(v: f64, b: f64) -> f64 {
    if b > 0.0 { (v - b) / b } else { 0.0 }
}

impl PanelRun {
    /// Sets every session's variation against the session named `baseline` (else the
    /// first).
    pub fn compare(&mut self, baseline: &str) {
        let Some(b) = self
            .sessions
            .iter()
            .position(|s| s.settings == baseline)
            .or((!self.sessions.is_empty()).then_some(0))
        else {
            return;
        };
        let base = self.sessions[b].clone();
        self.baseline = Some(base.settings.clone());
        for s in &mut self.sessions {
            let each = |f: &dyn Fn(&SubjectRun) -> f64| {
                let v: Vec<f64> = s
                    .per_subject
                    .iter()
                    .zip(&base.per_subject)
                    .map(|(a, b)| variation(f(a), f(b)))
                    .collect();
                Spread::of(&v)
            };
            let (t, p) = (each(&|r| r.t_hit_hits_s), each(&|r| r.t_prox_ratio_hits));
            s.variation = Some(Variations {
                t_hit: Variation {
                    variation: variation(s.t_hit_s.median, base.t_hit_s.median),
                    min: t.min,
                    max: t.max,
                },
                t_prox_ratio: Variation {
                    variation: variation(s.t_prox_ratio.median, base.t_prox_ratio.median),
                    min: p.min,
                    max: p.max,
                },
            });
        }
    }

    pub fn json(&self) -> String {
        serde_json::to_string_pretty(self).expect("results serialize") + "\n"
    }

    /// One row per target of every subject.
    pub fn csv(&self) -> String {
        let mut out = String::from(
            "session,subject,target,target_x,target_y,start_x,start_y,distance,width,id_bits,t_hit_s,t_prox_s,hit,prox_exits\n",
        );
        let w = self.geometry.width();
        for s in &self.sessions {
            for run in &s.per_subject {
                for r in &run.per_target {
                    let _ = writeln!(out, "{},{},{}", s.settings, run.subject, r.csv_fields(w));
                }
            }
        }
        out
    }

    /// The table printed at the end: per session the panel's figures, with the variation
    /// as in the paper's Tables 1 and 2.
    pub fn table(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{:<14} {:>7} {:>6} {:>20} {:>8} {:>14} {:>16} {:>14} {:>8} {:>8}",
            "session",
            "hits",
            "misses",
            "t_hit s [IQR]",
            "var t",
            "min..max",
            "prox % [IQR]",
            "var prox",
            "rest",
            "clutch"
        );
        let pct = |v: f64| format!("{:+.0}%", v * 100.0);
        for s in &self.sessions {
            let (t, p) = (&s.t_hit_s, &s.t_prox_ratio);
            let (vt, range, vp) = match s.variation {
                Some(v) => (
                    pct(v.t_hit.variation),
                    format!("{}..{}", pct(v.t_hit.min), pct(v.t_hit.max)),
                    pct(v.t_prox_ratio.variation),
                ),
                None => ("-".into(), "-".into(), "-".into()),
            };
            let _ = writeln!(
                out,
                "{:<14} {:>7} {:>6} {:>20} {:>8} {:>14} {:>16} {:>14} {:>8.1} {:>8.2}",
                s.settings,
                format!("{}/{}", s.hits, s.targets),
                s.misses,
                format!("{:.1} [{:.1}-{:.1}]", t.median, t.q1, t.q3),
                vt,
                range,
                format!(
                    "{:.0} [{:.0}-{:.0}]",
                    p.median * 100.0,
                    p.q1 * 100.0,
                    p.q3 * 100.0
                ),
                vp,
                s.rest_px_per_min,
                s.clutches_per_target,
            );
        }
        let _ = writeln!(
            out,
            "{} simulated subjects x {} targets, seed {}; t_hit: the median over the subjects of the hit targets' times summed, [quartiles]; rest: page px/min moved at rest; clutch: clutches per target",
            self.subjects.len(),
            self.targets_per_subject,
            self.seed
        );
        if let Some(b) = &self.baseline {
            let _ = writeln!(
                out,
                "var: against {b}, of the median, and the least..most over the subjects (the lower, the better)"
            );
        }
        out
    }

    /// Writes `PATH.json` and `PATH.csv`; returns the two paths.
    pub fn write(&self, path: &Path) -> Result<(PathBuf, PathBuf), TrialError> {
        write_pair(path, &self.json(), &self.csv())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_gives_the_quartiles_of_type_7() {
        let s = Spread::of(&[4.0, 1.0, 3.0, 2.0, 5.0]);
        assert_eq!(
            (s.median, s.q1, s.q3, s.min, s.max),
            (3.0, 2.0, 4.0, 1.0, 5.0)
        );
        let s = Spread::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!((s.median, s.q1, s.q3), (2.5, 1.75, 3.25));
        assert_eq!(Spread::of(&[7.0]).q3, 7.0);
    }

    #[test]
    fn parallel_keeps_the_order_whatever_the_threads() {
        let items: Vec<u32> = (0..37).collect();
        let one = parallel(&items, 1, |x| Ok(x * 2)).unwrap();
        let three = parallel(&items, 3, |x| Ok(x * 2)).unwrap();
        assert_eq!(one, three);
        assert_eq!(one[36], 72);
        let failed = parallel(&items, 2, |x| {
            if *x == 5 {
                Err(TrialError::Usage("five".into()))
            } else {
                Ok(*x)
            }
        });
        assert!(failed.is_err());
    }
}
