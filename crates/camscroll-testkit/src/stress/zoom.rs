//! The zoom gesture's table of the stress benchmark (issue 16): the same clips run again with
//! `zoom.enabled=true`, the `zoom` stream's steps set against the truth.

use super::{Condition, Figures, Row, Truth, cell, clip, conditions, mark, measure, pct, runs};
use serde::{Deserialize, Serialize};

/// Frames after the end of a scale change that its smoothed zoom steps may still come in (the
/// default smoothing, 0.05 s, settles in about 1.5 frames): a step belongs to an approach from
/// its first frame to this many frames after its last; a frame is "not zooming" when the
/// scale has not changed for this many frames.
pub const SETTLE: usize = 5;

/// The zoom gesture's figures on one condition.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct ZoomRow {
    pub key: String,
    pub title: String,
    /// Zoom steps over the clip.
    pub steps: usize,
    /// Mean over approaches (maximal runs of one sign of the true scale change, at least 1 %
    /// in all) of |prod(factors of its steps) / prod(1 + true zoom) - 1|; a step belongs to the
    /// approach of its sign whose frames (plus `SETTLE`) contain it.
    pub approach: Option<f64>,
    /// The worst approach's error.
    pub approach_max: Option<f64>,
    /// |prod(every factor) / prod(1 + true zoom over the clip) - 1| (clips with approaches).
    pub clip: Option<f64>,
    /// The clip's true total scale change and the product of its factors.
    pub clip_truth: Option<f64>,
    pub clip_product: Option<f64>,
    /// Zoom steps on frames whose scale has not changed for `SETTLE` frames (only translating,
    /// only rolling, or at rest).
    pub stray_steps: Option<usize>,
    /// Page px scrolled (summed |delta|) over a clip whose centre never moves but whose roll or
    /// scale changes (only zooming or rolling): with the zoom gesture off (the main table's
    /// run) and on.
    pub scrolled_off: Option<f64>,
    pub scrolled_on: Option<f64>,
}

/// The zoom gesture's figures from the zoom stream `steps` ((frame, factor)).
pub fn zoom_figures(steps: &[(usize, f64)], t: &Truth) -> ZoomRow {
    let mut z = ZoomRow {
        steps: steps.len(),
        ..ZoomRow::default()
    };
    let prod = |v: &[f64]| v.iter().fold(1.0, |p, z| p * (1.0 + z));
    let approaches: Vec<_> = runs(&t.zoom)
        .into_iter()
        .filter(|&(a, b)| (prod(&t.zoom[a..b]) - 1.0).abs() >= 0.01)
        .collect();
    let errors: Vec<f64> = approaches
        .iter()
        .map(|&(a, b)| {
            let truth = prod(&t.zoom[a..b]);
            let grows = truth > 1.0;
            let got: f64 = steps
                .iter()
                .filter(|&&(k, f)| k >= a && k < b + SETTLE && (f > 1.0) == grows)
                .map(|s| s.1)
                .product();
            (got / truth - 1.0).abs()
        })
        .collect();
    if !errors.is_empty() {
        z.approach = Some(errors.iter().sum::<f64>() / errors.len() as f64);
        z.approach_max = errors.iter().copied().reduce(f64::max);
        let truth = prod(&t.zoom);
        let got: f64 = steps.iter().map(|s| s.1).product();
        z.clip = Some((got / truth - 1.0).abs());
        z.clip_truth = Some(truth);
        z.clip_product = Some(got);
    }
    // Frames whose scale has not changed for SETTLE frames (through the frame itself).
    let settled = |k: usize| k >= SETTLE && t.zoom[k - SETTLE..=k].iter().all(|z| z.abs() < 1e-12);
    let candidates = (0..t.zoom.len()).filter(|&k| settled(k)).count();
    z.stray_steps = (candidates > 0).then(|| steps.iter().filter(|&&(k, _)| settled(k)).count());
    z
}

/// Page px scrolled over a clip whose centre never moves but whose roll or scale changes
/// (None for any other clip).
pub fn turn_scroll_px(scroll: &[Option<(f64, f64)>], t: &Truth) -> Option<f64> {
    let still = t.motion.iter().all(|m| m.0.hypot(m.1) < 1e-9);
    let turns = t.rotation.iter().chain(&t.zoom).any(|v| v.abs() > 1e-9);
    // (+ 0.0: an empty sum is -0.0.)
    (still && turns).then(|| 0.0 + scroll.iter().flatten().map(|d| d.0.hypot(d.1)).sum::<f64>())
}

/// Runs every condition (those in `only`, if given) again with `sets` and `zoom.enabled=true`
/// (a second or two more each: no Python reference); `rows` (the main table's) give the
/// zoom-off scroll figures.
pub fn run(sets: &[String], only: Option<&str>, rows: &[Row]) -> Vec<ZoomRow> {
    let mut sets = sets.to_vec();
    sets.push("zoom.enabled=true".into());
    let conds: Vec<Condition> = conditions()
        .into_iter()
        .filter(|c| only.is_none_or(|o| o.split(',').any(|k| k == c.key)))
        .collect();
    conds
        .iter()
        .map(|c| {
            eprintln!("stress: measuring {} with the zoom gesture on", c.key);
            let (path, t) = clip(c);
            let r = measure(&path, c.auto_pause, &sets);
            let off: Option<&Figures> = rows.iter().find(|r| r.key == c.key).map(|r| &r.camscroll);
            ZoomRow {
                key: c.key.into(),
                title: c.title.into(),
                scrolled_off: off.and_then(|f| f.turn_scroll_px),
                scrolled_on: turn_scroll_px(&r.scroll, &t),
                ..zoom_figures(&r.zoom_steps, &t)
            }
        })
        .collect()
}

fn px_cell(v: Option<f64>) -> String {
    cell(v, v.map_or("n/a".into(), |v| format!("{v:.1} px")), |v| {
        v < 3.0
    })
}

/// The zoom gesture's markdown table.
pub fn table(rows: &[ZoomRow]) -> String {
    let mut md = String::from(
        "| condition (zoom.enabled=true) | zoom steps | zoom stream per approach (≤ 2 %): mean · worst | over the clip (≤ 2 %): truth → product | zoom steps while not zooming (0) | scrolled while only zooming or rolling (< 3 px): zoom off · on |\n|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let approach = match (r.approach, r.approach_max) {
            (Some(m), Some(w)) => format!("{} · {}{}", pct(Some(m)), pct(Some(w)), mark(w <= 0.02)),
            _ => "n/a".into(),
        };
        let clip = match (r.clip, r.clip_truth, r.clip_product) {
            (Some(e), Some(t), Some(p)) => cell(
                Some(e),
                format!("{} ({t:.3} → {p:.3})", pct(Some(e))),
                |e| e <= 0.02,
            ),
            _ => "n/a".into(),
        };
        let stray = r.stray_steps.map(|v| v as f64);
        let cells = [
            r.title.clone(),
            r.steps.to_string(),
            approach,
            clip,
            cell(
                stray,
                r.stray_steps.map_or("n/a".into(), |v| v.to_string()),
                |v| v == 0.0,
            ),
            if r.scrolled_off.is_none() && r.scrolled_on.is_none() {
                "n/a".into()
            } else {
                format!("{} · {}", px_cell(r.scrolled_off), px_cell(r.scrolled_on))
            },
        ];
        md.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    md
}

/// The zoom table's own check: steps are set against the approach of their sign (late ones
/// included), over the clip, and counted as stray only where the scale has rested.
pub fn zoom_steps_are_set_against_the_truth() {
    // 30 frames: rest 5, grow 1 % a frame for 10, rest 15.
    let mut t = Truth {
        zoom: vec![0.0; 30],
        motion: vec![(0.0, 0.0); 30],
        rotation: vec![0.0; 30],
        ..Truth::default()
    };
    t.zoom[5..15].iter_mut().for_each(|z| *z = 0.01);
    let truth = 1.01f64.powi(10);
    // The steps come two frames late; one stray step at rest, long after.
    let mut steps: Vec<(usize, f64)> = (7..17).map(|k| (k, 1.01)).collect();
    let z = zoom_figures(&steps, &t);
    assert_eq!(z.steps, 10);
    assert!(
        z.approach.unwrap() < 1e-12 && z.clip.unwrap() < 1e-12,
        "{z:?}"
    );
    assert_eq!(z.stray_steps, Some(0));
    steps.push((27, 1.02));
    let z = zoom_figures(&steps, &t);
    assert_eq!(z.stray_steps, Some(1));
    assert!(z.approach.unwrap() < 1e-12, "outside the approach: {z:?}");
    assert!((z.clip.unwrap() - 0.02).abs() < 1e-9, "{z:?}");
    assert!((z.clip_truth.unwrap() - truth).abs() < 1e-12);
    // Only translating: the scroll over a still centre is not measured there.
    let scroll = vec![Some((1.0, 0.0)); 30];
    assert_eq!(turn_scroll_px(&scroll, &t), Some(30.0));
    t.motion[3] = (1.0, 0.0);
    assert_eq!(turn_scroll_px(&scroll, &t), None);
}
