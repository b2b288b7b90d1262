//! Scoring a session from its cursor path, as the paper's section 4.2 does: for each target
//! j, t_hit_j (from its appearance to its hit) and t_prox_j (from the cursor's first entry
//! into its proximity zone to the hit); t_hit = sum t_hit_j, and the inaccuracy index
//! t_prox/t_hit = sum t_prox_j / sum t_hit_j. Variation against a baseline session as in
//! Tables 1 and 2, and a Fitts' law fit. Pure.

use super::task::{Geometry, Point};
use serde::Serialize;

/// One target's record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TargetRecord {
    pub index: usize,
    pub target: Point,
    /// The cursor when the target appeared.
    pub start: Point,
    /// From the target's appearance to its hit (or to the time limit, for a miss), seconds.
    pub t_hit_s: f64,
    /// From the first entry into the proximity zone to the hit (0 if never entered).
    pub t_prox_s: f64,
    /// False: the time limit passed first (a miss).
    pub hit: bool,
    /// Times the cursor left the proximity zone before the hit (overshoots).
    pub prox_exits: u32,
}

impl TargetRecord {
    /// The distance the cursor had to travel.
    pub fn distance(&self) -> f64 {
        self.start.distance(self.target)
    }

    /// The CSV columns of this target after the ones that say whose it is (`target,target_x,
    /// target_y,start_x,start_y,distance,width,id_bits,t_hit_s,t_prox_s,hit,prox_exits`), for a
    /// centre zone `width` wide.
    pub fn csv_fields(&self, width: f64) -> String {
        let d = self.distance();
        format!(
            "{},{:.1},{:.1},{:.1},{:.1},{:.1},{:.1},{:.3},{:.4},{:.4},{},{}",
            self.index,
            self.target.x,
            self.target.y,
            self.start.x,
            self.start.y,
            d,
            width,
            index_of_difficulty(d, width),
            self.t_hit_s,
            self.t_prox_s,
            self.hit,
            self.prox_exits
        )
    }
}

/// What a cursor sample did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    None,
    /// Target j was hit; the next one (if any) appears now.
    Hit(usize),
    /// Target j's time ran out; the next one (if any) appears now.
    Missed(usize),
    /// After a rest, target j appears now.
    Appeared(usize),
}

/// The scoring state machine: cursor samples in, target records out.
#[derive(Debug, Clone)]
pub struct Scorer {
    geometry: Geometry,
    targets: Vec<Point>,
    time_limit: f64,
    /// Seconds between a target's end and the next one's appearance.
    rest_s: f64,
    records: Vec<TargetRecord>,
    /// The current target's appearance (time, cursor); None before `begin` and at rest.
    shown: Option<(f64, Point)>,
    /// At rest until then: the next target appears then.
    resting_until: Option<f64>,
    entered: Option<f64>,
    inside: bool,
    exits: u32,
}

impl Scorer {
    /// Scores `targets` in order; a target not hit within `time_limit` seconds is a miss.
    pub fn new(geometry: Geometry, targets: Vec<Point>, time_limit: f64) -> Scorer {
        Scorer {
            geometry,
            targets,
            time_limit,
            rest_s: 0.0,
            records: Vec::new(),
            shown: None,
            resting_until: None,
            entered: None,
            inside: false,
            exits: 0,
        }
    }

    /// A rest of `rest_s` seconds before each target (the first too): the next target
    /// appears that long after the last one's end ([`Event::Appeared`]).
    pub fn with_rest(mut self, rest_s: f64) -> Scorer {
        self.rest_s = rest_s.max(0.0);
        self
    }

    /// The run starts at `t` with the cursor at `cursor`: the first target appears now, or
    /// after the rest.
    pub fn begin(&mut self, t: f64, cursor: Point) {
        if self.rest_s > 0.0 {
            self.resting_until = Some(t + self.rest_s);
        } else {
            self.shown = Some((t, cursor));
            self.sample(t, cursor);
        }
    }

    /// Between targets: the rest before the next one (none after the last).
    pub fn resting(&self) -> bool {
        self.resting_until.is_some()
    }

    /// The target shown now, if any.
    pub fn current(&self) -> Option<Point> {
        self.shown
            .and(self.targets.get(self.records.len()).copied())
    }

    /// How many targets are done (hit or missed).
    pub fn done(&self) -> usize {
        self.records.len()
    }

    pub fn finished(&self) -> bool {
        self.records.len() >= self.targets.len()
    }

    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The cursor is at `cursor` at time `t` (times never go back).
    pub fn sample(&mut self, t: f64, cursor: Point) -> Event {
        if let Some(until) = self.resting_until {
            if t < until - 1e-9 {
                return Event::None;
            }
            self.resting_until = None;
            self.shown = Some((t, cursor));
            let j = self.records.len();
            self.sample(t, cursor);
            return Event::Appeared(j);
        }
        let (Some(target), Some((t0, start))) = (self.current(), self.shown) else {
            return Event::None;
        };
        let near = self.geometry.near(cursor, target);
        if near && self.entered.is_none() {
            self.entered = Some(t);
        }
        if self.inside && !near {
            self.exits += 1;
        }
        self.inside = near;
        let hit = self.geometry.hit(cursor, target);
        if !hit && t - t0 < self.time_limit {
            return Event::None;
        }
        let j = self.records.len();
        self.records.push(TargetRecord {
            index: j,
            target,
            start,
            t_hit_s: t - t0,
            t_prox_s: self.entered.map_or(0.0, |e| t - e),
            hit,
            prox_exits: self.exits,
        });
        self.entered = None;
        self.exits = 0;
        self.inside = false;
        let more = j + 1 < self.targets.len();
        if self.rest_s > 0.0 {
            self.shown = None;
            self.resting_until = more.then_some(t + self.rest_s);
        } else {
            self.shown = Some((t, cursor));
            // The next target may already be near (never hit: targets are spaced).
            if more {
                self.sample(t, cursor);
            }
        }
        if hit { Event::Hit(j) } else { Event::Missed(j) }
    }

    pub fn records(&self) -> &[TargetRecord] {
        &self.records
    }
}

/// A Fitts' law fit, MT = a + b * ID with ID = log2(D / W + 1) (the Shannon form, MacKenzie
/// 1992), over the hit targets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fitts {
    pub a_s: f64,
    pub b_s_per_bit: f64,
    pub r2: f64,
    /// The mean of ID_j / MT_j over the hit targets, bits/s (the throughput TinyMotion and
    /// ISO 9241-9 report).
    pub throughput_bps: f64,
    /// The targets fitted.
    pub n: usize,
}

/// A target's index of difficulty, bits.
pub fn index_of_difficulty(distance: f64, width: f64) -> f64 {
    (distance / width + 1.0).log2()
}

/// The fit of `records` for a tolerance `width`; None with fewer than two hit targets or no
/// spread of difficulty.
pub fn fitts(records: &[TargetRecord], width: f64) -> Option<Fitts> {
    let pts: Vec<(f64, f64)> = records
        .iter()
        .filter(|r| r.hit && r.t_hit_s > 0.0)
        .map(|r| (index_of_difficulty(r.distance(), width), r.t_hit_s))
        .collect();
    let n = pts.len();
    if n < 2 {
        return None;
    }
    let nf = n as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / nf,
        pts.iter().map(|p| p.1).sum::<f64>() / nf,
    );
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
    if sxx <= 1e-12 {
        return None;
    }
    let b = sxy / sxx;
    let r2 = if syy > 0.0 {
        sxy * sxy / (sxx * syy)
    } else {
        1.0
    };
    Some(Fitts {
        a_s: my - b * mx,
        b_s_per_bit: b,
        r2,
        throughput_bps: pts.iter().map(|p| p.0 / p.1).sum::<f64>() / nf,
        n,
    })
}

/// A session's indexes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub targets: usize,
    pub hits: usize,
    /// Targets whose time limit passed.
    pub misses: usize,
    /// The time to hit every target (the sum of the t_hit_j), seconds.
    pub t_hit_s: f64,
    /// The sum of the t_prox_j, seconds.
    pub t_prox_s: f64,
    /// t_prox / t_hit: the share of the session spent refining near targets (inaccuracy).
    pub t_prox_ratio: f64,
    /// Overshoots: exits from a proximity zone before its hit, over all targets.
    pub prox_exits: u32,
    pub fitts: Option<Fitts>,
}

impl Summary {
    pub fn of(records: &[TargetRecord], g: &Geometry) -> Summary {
        let t_hit: f64 = records.iter().map(|r| r.t_hit_s).sum();
        let t_prox: f64 = records.iter().map(|r| r.t_prox_s).sum();
        let hits = records.iter().filter(|r| r.hit).count();
        Summary {
            targets: records.len(),
            hits,
            misses: records.len() - hits,
            t_hit_s: t_hit,
            t_prox_s: t_prox,
            t_prox_ratio: if t_hit > 0.0 { t_prox / t_hit } else { 0.0 },
            prox_exits: records.iter().map(|r| r.prox_exits).sum(),
            fitts: fitts(records, g.width()),
        }
    }
}

/// A session's indexes against the baseline's, as the paper's tables give them:
/// (index - baseline) / baseline (the lower, the better).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Variation {
    pub t_hit: f64,
    pub t_prox_ratio: f64,
}

impl Variation {
    pub fn of(s: &Summary, baseline: &Summary) -> Variation {
        let rel = |v: f64, b: f64| if b > 0.0 { (v - b) / b } else { 0.0 };
        Variation {
            t_hit: rel(s.t_hit_s, baseline.t_hit_s),
            t_prox_ratio: rel(s.t_prox_ratio, baseline.t_prox_ratio),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Targets on a line, a 100 x 100 page: zone 10, target 2 (hit within 8), prox 20.
    fn geometry() -> Geometry {
        Geometry {
            page_width: 200.0,
            page_height: 100.0,
            target_radius: 2.0,
            zone_radius: 10.0,
            prox_radius: 20.0,
            margin: 0.0,
        }
    }

    /// Plays a recorded path (t, x) along y = 50.
    fn play(s: &mut Scorer, path: &[(f64, f64)]) -> Vec<Event> {
        let p = |x| Point::new(x, 50.0);
        s.begin(path[0].0, p(path[0].1));
        path[1..].iter().map(|&(t, x)| s.sample(t, p(x))).collect()
    }

    #[test]
    fn a_recorded_path_gives_the_known_hit_and_proximity_times() {
        // Target 0 at x = 100, target 1 at x = 40. The cursor starts at 0.
        let targets = vec![Point::new(100.0, 50.0), Point::new(40.0, 50.0)];
        let mut s = Scorer::new(geometry(), targets, 60.0);
        let path = [
            (0.0, 0.0),
            (1.0, 50.0),
            (2.0, 85.0),  // enters the proximity zone (15 away)
            (3.0, 125.0), // overshoots: leaves it (25 away)
            (4.0, 115.0), // back in (15 away), not hit (> 8)
            (5.0, 107.0), // hit (7 away): t_hit 5, t_prox 3
            (6.0, 70.0),  // target 1 at 40: 30 away
            (6.5, 55.0),  // near (15)
            (7.5, 47.0),  // hit (7): t_hit 2.5, t_prox 1
        ];
        let events = play(&mut s, &path);
        assert_eq!(events[4], Event::Hit(0));
        assert_eq!(events[7], Event::Hit(1));
        assert!(s.finished());
        let r = s.records();
        assert_eq!(
            (r[0].t_hit_s, r[0].t_prox_s, r[0].prox_exits),
            (5.0, 3.0, 1)
        );
        assert_eq!(
            (r[1].t_hit_s, r[1].t_prox_s, r[1].prox_exits),
            (2.5, 1.0, 0)
        );
        assert_eq!(r[1].start, Point::new(107.0, 50.0));
        let sum = Summary::of(r, &geometry());
        assert_eq!((sum.targets, sum.hits, sum.misses), (2, 2, 0));
        assert_eq!((sum.t_hit_s, sum.t_prox_s), (7.5, 4.0));
        assert!((sum.t_prox_ratio - 4.0 / 7.5).abs() < 1e-12);
        assert_eq!(sum.prox_exits, 1);
        // After the last target nothing more happens.
        assert_eq!(s.sample(9.0, Point::new(40.0, 50.0)), Event::None);
    }

    #[test]
    fn a_target_not_hit_in_time_is_a_miss_and_the_next_appears() {
        let targets = vec![Point::new(100.0, 50.0), Point::new(10.0, 50.0)];
        let mut s = Scorer::new(geometry(), targets, 3.0);
        let events = play(&mut s, &[(0.0, 0.0), (1.0, 90.0), (3.0, 90.0), (4.0, 12.0)]);
        assert_eq!(events, vec![Event::None, Event::Missed(0), Event::Hit(1)]);
        let r = s.records();
        assert!(!r[0].hit);
        assert_eq!((r[0].t_hit_s, r[0].t_prox_s), (3.0, 2.0));
        assert_eq!(r[1].t_hit_s, 1.0);
        let sum = Summary::of(r, &geometry());
        assert_eq!((sum.hits, sum.misses), (1, 1));
    }

    #[test]
    fn with_a_rest_the_next_target_appears_after_it_and_the_rest_is_not_timed() {
        let targets = vec![Point::new(100.0, 50.0), Point::new(40.0, 50.0)];
        let mut s = Scorer::new(geometry(), targets, 60.0).with_rest(1.0);
        let events = play(
            &mut s,
            &[
                (0.0, 0.0),
                (0.5, 100.0), // resting: nothing counts
                (1.0, 0.0),   // target 0 appears
                (3.0, 100.0), // hit after 2 s
                (3.5, 40.0),  // resting: not a hit of target 1
                (4.0, 40.0),  // target 1 appears on the cursor: hit at once
            ],
        );
        assert_eq!(
            events,
            [
                Event::None,
                Event::Appeared(0),
                Event::Hit(0),
                Event::None,
                Event::Appeared(1)
            ]
        );
        assert!(s.finished() && !s.resting());
        let r = s.records();
        assert_eq!((r[0].t_hit_s, r[1].t_hit_s), (2.0, 0.0));
        assert_eq!(r[1].start, Point::new(40.0, 50.0));
    }

    #[test]
    fn a_hit_straight_away_spends_no_time_near() {
        // Passing through the zone within one sample: t_prox = 0.
        let mut s = Scorer::new(geometry(), vec![Point::new(100.0, 50.0)], 60.0);
        let events = play(&mut s, &[(0.0, 0.0), (0.5, 101.0)]);
        assert_eq!(events, vec![Event::Hit(0)]);
        assert_eq!(s.records()[0].t_prox_s, 0.0);
    }

    #[test]
    fn variation_is_relative_to_the_baseline_as_in_the_papers_tables() {
        // Table 1 and 2's means: keyboard 54 s / 18 %, mouse 14 s / 30 %.
        let summary = |t: f64, r: f64| Summary {
            targets: 20,
            hits: 20,
            misses: 0,
            t_hit_s: t,
            t_prox_s: t * r,
            t_prox_ratio: r,
            prox_exits: 0,
            fitts: None,
        };
        let v = Variation::of(&summary(14.0, 0.30), &summary(54.0, 0.18));
        assert!((v.t_hit - (-0.7407)).abs() < 1e-3, "{v:?}");
        assert!((v.t_prox_ratio - 0.6667).abs() < 1e-3, "{v:?}");
        let same = Variation::of(&summary(54.0, 0.18), &summary(54.0, 0.18));
        assert_eq!((same.t_hit, same.t_prox_ratio), (0.0, 0.0));
    }

    #[test]
    fn fitts_fit_recovers_a_known_law() {
        // MT = 0.2 + 0.15 ID exactly, for distances 24, 56, 120 at W = 8 (ID 2, 3, 4).
        let rec = |d: f64, mt: f64| TargetRecord {
            index: 0,
            target: Point::new(d, 0.0),
            start: Point::new(0.0, 0.0),
            t_hit_s: mt,
            t_prox_s: 0.0,
            hit: true,
            prox_exits: 0,
        };
        let rs = [rec(24.0, 0.5), rec(56.0, 0.65), rec(120.0, 0.8)];
        let f = fitts(&rs, 8.0).unwrap();
        assert!((f.a_s - 0.2).abs() < 1e-9 && (f.b_s_per_bit - 0.15).abs() < 1e-9);
        assert!((f.r2 - 1.0).abs() < 1e-9);
        let tp = (2.0 / 0.5 + 3.0 / 0.65 + 4.0 / 0.8) / 3.0;
        assert!((f.throughput_bps - tp).abs() < 1e-9);
        assert_eq!(fitts(&rs[..1], 8.0), None);
    }
}
