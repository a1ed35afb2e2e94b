//! Pairwise footprint overlap, stitchability of the overlap graph and separation (the paper's
//! stitching requirement and the safety constraint (5)).

use crate::geometry::Rect;
use crate::spatial::{dist2, DroneGrid, GRID_MIN_DRONES};

/// Exact overlap area of two axis-aligned squares of sides `l_i`, `l_j` whose centres differ by
/// `(dx, dy)`: (½L_i + ½L_j − |Δx|)⁺ · (½L_i + ½L_j − |Δy|)⁺ when neither contains the other
/// along an axis; in general the 1-D interval intersections, which this computes.
///
/// ```
/// use swarmcover::overlap::overlap_area_m2;
/// use swarmcover::geometry::Rect;
/// let a = Rect::square(0.0, 0.0, 10.0);
/// let b = Rect::square(6.0, 2.0, 10.0);
/// assert_eq!(overlap_area_m2(&a, &b), 4.0 * 8.0);
/// ```
#[inline]
pub fn overlap_area_m2(a: &Rect, b: &Rect) -> f64 {
    let w = (a.x1.min(b.x1) - a.x0.max(b.x0)).max(0.0);
    let h = (a.y1.min(b.y1) - a.y0.max(b.y0)).max(0.0);
    w * h
}

/// Overlap as a fraction of the smaller footprint, in [0, 1].
#[inline]
pub fn overlap_fraction(a: &Rect, b: &Rect) -> f64 {
    let m = a.area_m2().min(b.area_m2());
    if m <= 0.0 { 0.0 } else { (overlap_area_m2(a, b) / m).min(1.0) }
}

/// Geometry of the swarm at one instant.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SwarmGeometry {
    /// `overlap[i * n + j]`: overlap fraction of footprints i and j (1 on the diagonal).
    pub overlap: Vec<f64>,
    /// Whether the graph with an edge for every overlapping pair is connected.
    pub stitchable: bool,
    /// Smallest planar distance ‖X_i − X_j‖ over all pairs (∞ for one drone), metres.
    pub min_distance_m: f64,
    /// Number of pairs closer than 2·R_safe.
    pub unsafe_pairs: usize,
    /// Per drone, the largest overlap fraction with any other drone.
    pub max_overlap: Vec<f64>,
    /// Mean over drones of `max_overlap`.
    pub mean_neighbour_overlap: f64,
    /// The union-find's parents, kept so a step allocates nothing.
    parent: Scratch,
}

impl SwarmGeometry {
    /// Asks the cache for the vectors [`analyze_with`] rewrites; changes nothing.
    pub fn prefetch(&self) {
        crate::prefetch::slice(&self.overlap);
        crate::prefetch::slice(&self.max_overlap);
        crate::prefetch::slice(&self.parent.0);
    }
}

/// Working memory of [`analyze_with`]: not part of the geometry (equal whatever it holds).
#[derive(Clone, Debug, Default)]
struct Scratch(Vec<usize>);

impl PartialEq for Scratch {
    fn eq(&self, _: &Scratch) -> bool {
        true
    }
}

/// Computes [`SwarmGeometry`] for positions `xy` and footprints `rects` (same order).
pub fn analyze(xy: &[[f64; 2]], rects: &[Rect], r_safe_m: f64) -> SwarmGeometry {
    let mut g = SwarmGeometry::default();
    analyze_into(xy, rects, r_safe_m, &mut g);
    g
}

/// [`analyze`] writing into an existing value (no allocation after the first call).
pub fn analyze_into(xy: &[[f64; 2]], rects: &[Rect], r_safe_m: f64, g: &mut SwarmGeometry) {
    analyze_with(xy, rects, r_safe_m, None, g)
}

/// [`analyze_into`]; with a `grid` of the same positions and at least [`GRID_MIN_DRONES`]
/// drones, pair terms visit only pairs within the largest footprint side or 2·R_safe of each
/// other (no other pair overlaps or is unsafe) and the minimum distance comes from each drone's
/// nearest neighbour: the same values, without the N² pair loop.
pub fn analyze_with(xy: &[[f64; 2]], rects: &[Rect], r_safe_m: f64, grid: Option<&DroneGrid>, g: &mut SwarmGeometry) {
    let n = xy.len();
    g.overlap.clear();
    g.overlap.resize(n * n, 0.0);
    g.max_overlap.clear();
    g.max_overlap.resize(n, 0.0);
    g.min_distance_m = f64::INFINITY;
    g.unsafe_pairs = 0;
    let d_safe2 = 4.0 * r_safe_m * r_safe_m;
    // Union-find over the overlap edges for connectivity.
    let mut parent = std::mem::take(&mut g.parent.0);
    parent.clear();
    parent.extend(0..n);
    let mut components = n;
    if let Some(dg) = grid.filter(|_| n >= GRID_MIN_DRONES) {
        (0..n).for_each(|i| g.overlap[i * n + i] = 1.0);
        let mut pair = |i: usize, j: usize, parent: &mut [usize]| {
            let f = overlap_fraction(&rects[i], &rects[j]);
            g.overlap[i * n + j] = f;
            g.overlap[j * n + i] = f;
            if f > g.max_overlap[i] { g.max_overlap[i] = f; }
            if f > g.max_overlap[j] { g.max_overlap[j] = f; }
            if dist2(xy[i], xy[j]) < d_safe2 { g.unsafe_pairs += 1; }
            if f > 0.0 {
                let (a, b) = (find(parent, i), find(parent, j));
                if a != b {
                    parent[a] = b;
                    components -= 1;
                }
            }
        };
        // Squares of sides ≤ L_max overlap only within L_max of each other (Chebyshev).
        let reach_m = rects.iter().map(|r| r.width().max(r.height())).fold(2.0 * r_safe_m, f64::max);
        let rings = (reach_m / dg.cell_m).floor() as usize + 2;
        let mut min_d2 = f64::INFINITY;
        for i in 0..n {
            let (bi, bj) = dg.coords(xy[i]);
            for r in 0..=rings {
                if !dg.ring(bi, bj, r, |j| if j > i { pair(i, j, &mut parent) }) {
                    break;
                }
            }
            min_d2 = min_d2.min(dg.nearest(xy, xy[i], |j| j != i).0);
        }
        g.min_distance_m = min_d2.sqrt();
    } else {
        pair_loop(xy, rects, d_safe2, g, &mut parent, &mut components);
    }
    g.parent.0 = parent;
    g.stitchable = components <= 1;
    g.mean_neighbour_overlap = if n > 1 { g.max_overlap.iter().sum::<f64>() / n as f64 } else { 0.0 };
}

fn find(p: &mut [usize], mut a: usize) -> usize {
    while p[a] != a {
        p[a] = p[p[a]];
        a = p[a];
    }
    a
}

/// Every pair, in order.
fn pair_loop(xy: &[[f64; 2]], rects: &[Rect], d_safe2: f64, g: &mut SwarmGeometry, parent: &mut [usize], components: &mut usize) {
    let n = xy.len();
    for i in 0..n {
        g.overlap[i * n + i] = 1.0;
        for j in i + 1..n {
            let f = overlap_fraction(&rects[i], &rects[j]);
            g.overlap[i * n + j] = f;
            g.overlap[j * n + i] = f;
            if f > g.max_overlap[i] { g.max_overlap[i] = f; }
            if f > g.max_overlap[j] { g.max_overlap[j] = f; }
            let (dx, dy) = (xy[i][0] - xy[j][0], xy[i][1] - xy[j][1]);
            let d2 = dx * dx + dy * dy;
            if d2 < d_safe2 { g.unsafe_pairs += 1; }
            let d = d2.sqrt();
            if d < g.min_distance_m { g.min_distance_m = d; }
            if f > 0.0 {
                let (a, b) = (find(parent, i), find(parent, j));
                if a != b {
                    parent[a] = b;
                    *components -= 1;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The closed form agrees with counting a fine grid of points in both squares.
        #[test]
        fn overlap_matches_brute_force(ax in -5.0f64..5.0, ay in -5.0f64..5.0, la in 2.0f64..10.0,
                                       bx in -5.0f64..5.0, by in -5.0f64..5.0, lb in 2.0f64..10.0) {
            let (a, b) = (Rect::square(ax, ay, la), Rect::square(bx, by, lb));
            let h = 0.02;
            let mut n = 0u64;
            let (x0, y0) = (a.x0.max(b.x0), a.y0.max(b.y0));
            let (x1, y1) = (a.x1.min(b.x1), a.y1.min(b.y1));
            let mut x = -15.0 + h / 2.0;
            while x < 15.0 {
                let mut y = -15.0 + h / 2.0;
                while y < 15.0 {
                    if x >= x0 && x <= x1 && y >= y0 && y <= y1 { n += 1; }
                    y += h;
                }
                x += h;
            }
            let brute = n as f64 * h * h;
            let exact = overlap_area_m2(&a, &b);
            prop_assert!((brute - exact).abs() <= 4.0 * h * (la + lb) + 1e-9, "{brute} vs {exact}");
            // Against the paper's closed form when the squares are not nested along an axis.
            let (dx, dy) = ((ax - bx).abs(), (ay - by).abs());
            let s = 0.5 * (la + lb);
            if dx >= 0.5 * (la - lb).abs() && dy >= 0.5 * (la - lb).abs() {
                let closed = (s - dx).max(0.0) * (s - dy).max(0.0);
                prop_assert!((closed - exact).abs() < 1e-9);
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        /// Through the drone grid, every value equals the all-pairs loop.
        #[test]
        fn grid_pairs_equal_all_pairs(pts in prop::collection::vec((0.0f64..1.0, 0.0f64..1.0, 3.0f64..17.0, 0u8..4), 17..80), side in 20.0f64..400.0) {
            // A quarter of the drones on a 4 m lattice: shared spots and exact distances.
            let xy: Vec<[f64; 2]> = pts.iter().map(|&(x, y, _, t)| if t == 0 { [(x * 10.0).floor() * 4.0 % side, (y * 10.0).floor() * 4.0 % side] } else { [x * side, y * side] }).collect();
            let rects: Vec<Rect> = xy.iter().zip(&pts).map(|(p, q)| Rect::square(p[0], p[1], q.2)).collect();
            let want = analyze(&xy, &rects, 2.0);
            let mut grid = DroneGrid::default();
            grid.rebuild(&xy);
            let mut got = SwarmGeometry::default();
            analyze_with(&xy, &rects, 2.0, Some(&grid), &mut got);
            prop_assert_eq!(got, want);
        }
    }

    #[test]
    fn stitchability_and_separation() {
        let xy = [[0.0, 0.0], [5.0, 0.0], [30.0, 0.0]];
        let rects: Vec<Rect> = xy.iter().map(|p| Rect::square(p[0], p[1], 8.0)).collect();
        let g = analyze(&xy, &rects, 2.0);
        assert!(!g.stitchable);
        assert_eq!(g.unsafe_pairs, 0);
        assert_eq!(g.min_distance_m, 5.0);
        let g2 = analyze(&xy[..2], &rects[..2], 3.0);
        assert!(g2.stitchable);
        assert_eq!(g2.unsafe_pairs, 1);
        assert!((g2.overlap[1] - 3.0 / 8.0).abs() < 1e-12);
    }
}
