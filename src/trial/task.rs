//! The task: a page larger than the window, targets on it, and when a target counts as hit
//! (inside the window's centre zone) or near (inside its proximity zone). Pure.

use crate::synth::Rng;
use serde::Serialize;

/// A point on the page, in page pixels (x right, y down).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
}

impl Point {
    pub fn new(x: f64, y: f64) -> Point {
        Point { x, y }
    }

    pub fn distance(self, other: Point) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }
}

/// The page and the zones, in page pixels. The cursor is the window's centre; it may go
/// anywhere on the page (the window is not kept inside it), so that the target sequence does
/// not depend on the window's size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Geometry {
    pub page_width: f64,
    pub page_height: f64,
    /// The target's radius (a small circle).
    pub target_radius: f64,
    /// The centre zone's radius: the target is hit when it lies wholly inside it.
    pub zone_radius: f64,
    /// The proximity zone's radius around the target (the paper's invisible larger circle).
    pub prox_radius: f64,
    /// No target closer than this to the page's edge.
    pub margin: f64,
}

impl Geometry {
    /// The simulated trial's page: 4 x 4 windows of 320 x 240 (a camera frame's size).
    pub const SIMULATED: Geometry = Geometry {
        page_width: 1280.0,
        page_height: 960.0,
        target_radius: 8.0,
        zone_radius: 24.0,
        prox_radius: 64.0,
        margin: 64.0,
    };

    /// The terminal trial's page: 300 x 100 cells of 8 x 16 pixels.
    pub const TERMINAL: Geometry = Geometry {
        page_width: 2400.0,
        page_height: 1600.0,
        target_radius: 8.0,
        zone_radius: 32.0,
        prox_radius: 96.0,
        margin: 96.0,
    };

    /// Where every session starts: the page's centre.
    pub fn start(&self) -> Point {
        Point::new(self.page_width / 2.0, self.page_height / 2.0)
    }

    /// The target lies wholly inside the centre zone around `cursor`.
    pub fn hit(&self, cursor: Point, target: Point) -> bool {
        cursor.distance(target) + self.target_radius <= self.zone_radius
    }

    /// `cursor` is inside `target`'s proximity zone.
    pub fn near(&self, cursor: Point, target: Point) -> bool {
        cursor.distance(target) <= self.prox_radius
    }

    /// The tolerance Fitts' law calls the width: how far the cursor may be from the target's
    /// centre, across (2 x (zone radius - target radius)).
    pub fn width(&self) -> f64 {
        2.0 * (self.zone_radius - self.target_radius)
    }

    /// Keeps a cursor on the page.
    pub fn clamp(&self, p: Point) -> Point {
        Point::new(
            p.x.clamp(0.0, self.page_width),
            p.y.clamp(0.0, self.page_height),
        )
    }

    /// Checks the sizes make a task: positive, zones in order, room for targets.
    pub fn validate(&self) -> Result<(), String> {
        let g = self;
        if !(g.target_radius >= 0.0 && g.zone_radius > g.target_radius) {
            return Err("the centre zone must be larger than the target".into());
        }
        if g.prox_radius < g.zone_radius {
            return Err("the proximity zone must be at least the centre zone".into());
        }
        if g.page_width <= 2.0 * g.margin + 1.0 || g.page_height <= 2.0 * g.margin + 1.0 {
            return Err(format!(
                "the page ({}x{}) leaves no room for targets",
                g.page_width, g.page_height
            ));
        }
        Ok(())
    }
}

/// The targets of a run: `n` random positions from `seed`, each at least two proximity radii
/// from the one before (and from the start), so that every target takes a move to reach. The
/// same seed gives the same sequence for every session.
pub fn sequence(seed: u64, n: usize, g: &Geometry) -> Vec<Point> {
    let mut rng = Rng::new(seed ^ 0x7472_6961_6c00);
    let mut prev = g.start();
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let mut p = prev;
        // Rejection sampling; a page too small for the spacing takes the last draw.
        for _ in 0..64 {
            p = Point::new(
                g.margin + rng.uniform() * (g.page_width - 2.0 * g.margin),
                g.margin + rng.uniform() * (g.page_height - 2.0 * g.margin),
            );
            if p.distance(prev) >= 2.0 * g.prox_radius {
                break;
            }
        }
        out.push(p);
        prev = p;
    }
    out
}

/// A Fitts sequence: for each distance in `distances`, `per` targets at that distance from
/// the one before, in random directions that keep them on the page (`seed`). The distances
/// cycle, so that a session covers all of them.
pub fn fitts_sequence(seed: u64, distances: &[f64], per: usize, g: &Geometry) -> Vec<Point> {
    let mut rng = Rng::new(seed ^ 0x6669_7474_7300);
    let mut prev = g.start();
    let mut out = Vec::new();
    for _ in 0..per {
        for &d in distances {
            let mut p = prev;
            for _ in 0..256 {
                let a = rng.uniform() * std::f64::consts::TAU;
                let q = Point::new(prev.x + d * a.cos(), prev.y + d * a.sin());
                let inside = |v: f64, hi: f64| v >= g.margin && v <= hi - g.margin;
                if inside(q.x, g.page_width) && inside(q.y, g.page_height) {
                    p = q;
                    break;
                }
            }
            out.push(p);
            prev = p;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hit_means_the_target_lies_inside_the_centre_zone() {
        let g = Geometry::SIMULATED;
        let t = Point::new(500.0, 500.0);
        // Zone 24, target 8: the centre may be 16 px off.
        assert!(g.hit(Point::new(516.0, 500.0), t));
        assert!(!g.hit(Point::new(516.5, 500.0), t));
        assert!(g.near(Point::new(500.0, 564.0), t));
        assert!(!g.near(Point::new(500.0, 564.5), t));
        assert_eq!(g.width(), 32.0);
    }

    #[test]
    fn a_sequence_is_the_same_for_a_seed_on_the_page_and_spaced() {
        let g = Geometry::SIMULATED;
        let a = sequence(7, 20, &g);
        assert_eq!(a, sequence(7, 20, &g));
        assert_ne!(a, sequence(8, 20, &g));
        assert_eq!(a.len(), 20);
        let mut prev = g.start();
        for p in &a {
            assert!(p.x >= g.margin && p.x <= g.page_width - g.margin, "{p:?}");
            assert!(p.y >= g.margin && p.y <= g.page_height - g.margin, "{p:?}");
            assert!(
                p.distance(prev) >= 2.0 * g.prox_radius,
                "{p:?} after {prev:?}"
            );
            prev = *p;
        }
    }

    #[test]
    fn a_fitts_sequence_keeps_its_distances() {
        let g = Geometry::SIMULATED;
        let seq = fitts_sequence(3, &[100.0, 300.0], 3, &g);
        assert_eq!(seq.len(), 6);
        let mut prev = g.start();
        for (k, p) in seq.iter().enumerate() {
            let d = [100.0, 300.0][k % 2];
            assert!(
                (p.distance(prev) - d).abs() < 1e-9,
                "{k}: {}",
                p.distance(prev)
            );
            prev = *p;
        }
    }

    #[test]
    fn bad_geometry_is_named() {
        let mut g = Geometry::SIMULATED;
        g.zone_radius = 4.0;
        assert!(g.validate().unwrap_err().contains("centre zone"));
        let mut g = Geometry::SIMULATED;
        g.page_width = 100.0;
        assert!(g.validate().unwrap_err().contains("no room"));
        assert!(Geometry::TERMINAL.validate().is_ok());
    }
}
