//! The centre of the `consensus` aggregate: the good feature with the most neighbours (features
//! whose vector lies within the inlier radius of its own), the first one on ties.
//!
//! Counting every feature's neighbours by comparing it with every other is O(n²): 3.8 ms at
//! 320 features, more than all of Lucas-Kanade. Here the vectors go into a 2-D tree whose
//! nodes know their bounding box and size; a count adds a whole node when its box lies inside
//! the disc, skips it when the box lies outside, and looks into it only when the disc's edge
//! crosses it. Nodes split their box's wider side at its middle (so that a coherent group of
//! vectors soon has a node of its own, whose tight box lies inside the disc of each of its
//! members), or at the median below [`MIDDLE_SPLITS`] levels, which bounds the depth. A
//! count then costs O(log n) plus the vectors near its disc's edge (features that agree are
//! well inside each other's discs, so few are); the pairwise comparison's O(n) is the worst
//! case, for vectors spread evenly over a disc's width. The counts are exactly
//! those of the pairwise comparison: the box tests use the same arithmetic on the box's
//! corners (f32 differences, then `hypot` in f64, both monotonic), with a margin of 1e-12 so
//! that a vector on the disc's edge is always compared itself.

use super::FeatureVector;

/// Leaves hold at most this many vectors (compared one by one).
const LEAF: usize = 8;
/// Relative margin of the box tests (see the module documentation).
const MARGIN: f64 = 1e-12;
/// Deeper nodes split at the median: the tree is at most this plus log2(n) deep.
const MIDDLE_SPLITS: usize = 40;

/// Reused buffers of [`best_centre`].
#[derive(Debug, Default)]
pub struct TreeScratch {
    /// The vectors, reordered so that every node's are contiguous.
    points: Vec<(f32, f32)>,
    nodes: Vec<Node>,
    /// The good features' vectors in order.
    order: Vec<(f32, f32)>,
    /// The nodes a count has still to look at.
    stack: Vec<usize>,
}

#[derive(Debug, Clone, Copy)]
struct Node {
    /// Bounding box: x from `lo.0` to `hi.0`, y from `lo.1` to `hi.1`.
    lo: (f32, f32),
    hi: (f32, f32),
    start: usize,
    end: usize,
    /// Children's indexes in `nodes`, `None` for a leaf.
    children: Option<(usize, usize)>,
}

/// Whether `b` counts as a neighbour of `a`: its vector within `radius(|a|)` of `a`'s (the
/// rule of the pairwise comparison, which this module must reproduce exactly).
pub fn near(a: (f32, f32), b: (f32, f32), r: f64) -> bool {
    f64::from(a.0 - b.0).hypot(f64::from(a.1 - b.1)) <= r
}

/// The index (among the good features, in order) of the good feature with the most
/// neighbours, the first on ties; `radius` gives the inlier radius around a vector of a length.
/// `None` when no feature is good.
pub fn best_centre(
    features: &[FeatureVector],
    radius: impl Fn(f64) -> f64,
    scratch: &mut TreeScratch,
) -> Option<usize> {
    let order = &mut scratch.order;
    order.clear();
    order.extend(features.iter().filter(|f| f.good).map(|f| (f.dx, f.dy)));
    let r_of = |a: (f32, f32)| radius(f64::from(a.0).hypot(f64::from(a.1)));
    if order.iter().any(|p| !(p.0.is_finite() && p.1.is_finite())) {
        // Box bounds mean nothing with NaN or infinity: the pairwise comparison.
        let count = |a: (f32, f32)| order.iter().filter(|b| near(a, **b, r_of(a))).count();
        return first_max(order.iter().map(|a| count(*a)));
    }
    scratch.points.clear();
    scratch.points.extend_from_slice(order);
    scratch.nodes.clear();
    if !scratch.points.is_empty() {
        let n = scratch.points.len();
        build(&mut scratch.points, &mut scratch.nodes, (0, n), 0);
    }
    let (points, nodes, stack) = (&scratch.points, &scratch.nodes, &mut scratch.stack);
    first_max(
        order
            .iter()
            .map(|a| count(points, nodes, stack, *a, r_of(*a))),
    )
}

/// The index of the first largest of `counts`.
fn first_max(counts: impl Iterator<Item = usize>) -> Option<usize> {
    let mut best: Option<(usize, usize)> = None;
    for (i, n) in counts.enumerate() {
        if best.is_none_or(|(_, m)| n > m) {
            best = Some((i, n));
        }
    }
    best.map(|(i, _)| i)
}

/// Builds the node of `points[start..end]` (and its subtree), `depth` levels down; returns its
/// index.
fn build(
    points: &mut [(f32, f32)],
    nodes: &mut Vec<Node>,
    (start, end): (usize, usize),
    depth: usize,
) -> usize {
    let slice = &points[start..end];
    let (mut lo, mut hi) = (slice[0], slice[0]);
    for p in slice {
        lo = (lo.0.min(p.0), lo.1.min(p.1));
        hi = (hi.0.max(p.0), hi.1.max(p.1));
    }
    let index = nodes.len();
    nodes.push(Node {
        lo,
        hi,
        start,
        end,
        children: None,
    });
    if end - start > LEAF && lo != hi {
        let mid = split(&mut points[start..end], lo, hi, depth) + start;
        let left = build(points, nodes, (start, mid), depth + 1);
        let right = build(points, nodes, (mid, end), depth + 1);
        nodes[index].children = Some((left, right));
    }
    index
}

/// Reorders `slice` (its box from `lo` to `hi`, not a point) into two non-empty parts along
/// the box's wider side: below its middle and the rest, or (deeper than [`MIDDLE_SPLITS`], or
/// when that leaves a part empty) the halves about the median. Returns the first part's length.
fn split(slice: &mut [(f32, f32)], lo: (f32, f32), hi: (f32, f32), depth: usize) -> usize {
    let along_x = hi.0 - lo.0 >= hi.1 - lo.1;
    let key = |p: &(f32, f32)| if along_x { p.0 } else { p.1 };
    if depth < MIDDLE_SPLITS {
        let middle = if along_x {
            lo.0 + (hi.0 - lo.0) / 2.0
        } else {
            lo.1 + (hi.1 - lo.1) / 2.0
        };
        let mut below = 0;
        for j in 0..slice.len() {
            if key(&slice[j]) < middle {
                slice.swap(below, j);
                below += 1;
            }
        }
        if below > 0 && below < slice.len() {
            return below;
        }
    }
    let mid = slice.len() / 2;
    slice.select_nth_unstable_by(mid, |a, b| key(a).total_cmp(&key(b)));
    mid
}

/// How many of the points are near `a` (within `r`).
fn count(
    points: &[(f32, f32)],
    nodes: &[Node],
    stack: &mut Vec<usize>,
    a: (f32, f32),
    r: f64,
) -> usize {
    let mut total = 0;
    stack.clear();
    stack.push(0);
    while let Some(i) = stack.pop() {
        let node = nodes[i];
        // Per axis, the largest and the smallest |a - b| over the box, in the rule's arithmetic.
        let far = |a: f32, lo: f32, hi: f32| f64::from((a - lo).abs().max((a - hi).abs()));
        let close = |a: f32, lo: f32, hi: f32| f64::from((a - a.clamp(lo, hi)).abs());
        let far = far(a.0, node.lo.0, node.hi.0).hypot(far(a.1, node.lo.1, node.hi.1));
        if far * (1.0 + MARGIN) <= r {
            total += node.end - node.start;
            continue;
        }
        let close = close(a.0, node.lo.0, node.hi.0).hypot(close(a.1, node.lo.1, node.hi.1));
        if close * (1.0 - MARGIN) > r {
            continue;
        }
        match node.children {
            Some((left, right)) => stack.extend([left, right]),
            None => {
                let leaf = &points[node.start..node.end];
                total += leaf.iter().filter(|b| near(a, **b, r)).count();
            }
        }
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    fn features(vs: &[(f32, f32)]) -> Vec<FeatureVector> {
        vs.iter()
            .map(|&(dx, dy)| crate::motion::tests::v(dx, dy))
            .collect()
    }

    /// The pairwise comparison this module replaces.
    fn pairwise(vs: &[(f32, f32)], radius: impl Fn(f64) -> f64) -> Option<usize> {
        let r = |a: (f32, f32)| radius(f64::from(a.0).hypot(f64::from(a.1)));
        first_max(
            vs.iter()
                .map(|a| vs.iter().filter(|b| near(*a, **b, r(*a))).count()),
        )
    }

    /// A deterministic pseudo-random sequence in [0, 1).
    fn lcg(state: &mut u64) -> f32 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*state >> 40) as f32 / (1u64 << 24) as f32
    }

    #[test]
    fn the_centre_is_the_pairwise_comparisons_on_clusters_ties_and_edges() {
        let radius = |len: f64| 0.1f64.max(0.05 * len);
        let mut state = 7;
        let mut scratch = TreeScratch::default();
        for case in 0..400 {
            let n = 1 + case % 97 * 4;
            let mut vs = Vec::new();
            for i in 0..n {
                let u = lcg(&mut state);
                let v = lcg(&mut state);
                vs.push(match case % 4 {
                    // One tight group and a spread of outliers.
                    0 if i % 5 != 0 => (2.0 + 0.1 * u, -1.0 + 0.1 * v),
                    // Two groups of equal size: a tie, the first must win.
                    1 => (if i % 2 == 0 { 1.0 } else { -3.0 } + 0.05 * u, 0.05 * v),
                    // A lattice on multiples of 0.05: many vectors exactly on a disc's edge.
                    2 => ((u * 8.0).floor() * 0.05, (v * 8.0).floor() * 0.05),
                    _ => (20.0 * u - 10.0, 20.0 * v - 10.0),
                });
            }
            let got = best_centre(&features(&vs), radius, &mut scratch);
            assert_eq!(got, pairwise(&vs, radius), "case {case}: {vs:?}");
        }
        assert_eq!(best_centre(&[], radius, &mut scratch), None);
        // Non-finite vectors: the pairwise comparison's answer.
        let vs = [
            (f32::NAN, 0.0),
            (1.0, 1.0),
            (1.0, 1.05),
            (f32::INFINITY, 0.0),
        ];
        let got = best_centre(&features(&vs), radius, &mut scratch);
        assert_eq!(got, pairwise(&vs, radius));
        assert_eq!(got, Some(1));
    }
}
