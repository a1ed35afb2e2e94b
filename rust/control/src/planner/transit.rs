//! Shortest transit paths through the leader's free space E between cells.
//!
//! E is sampled on the decomposition's rows (height δ) and columns of width δ; Dijkstra over
//! the 8-connected free nodes gives the distance from one point to every node (used to pick the
//! next cell of the tour), and the path to a chosen node is shortened by line of sight (string
//! pulling: a waypoint is dropped when the segment that skips it stays in E), which leaves the
//! waypoints at the buffered zones' corners, as on a visibility graph.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::decompose::Decomposition;

/// Distances from one source over the node grid.
#[derive(Clone, Debug)]
pub struct DistanceField {
    nx: usize,
    dist: Vec<f64>,
    parent: Vec<u32>,
}

const NONE: u32 = u32::MAX;

/// How far (in nodes) a goal outside E is moved to the nearest free node.
const GOAL_RINGS: usize = 64;

/// The node grid of a decomposition: columns over `[x_min, x_max]`.
pub fn grid_size(d: &Decomposition) -> (usize, usize) {
    let nx = (((d.x_max_m - d.x_min_m) / d.delta_m).ceil() as usize).max(1);
    (nx, d.rows.len())
}

fn node_xy(d: &Decomposition, nx: usize, n: usize) -> [f64; 2] {
    let (i, k) = (n % nx, n / nx);
    [d.x_min_m + (i as f64 + 0.5) * d.delta_m, d.row_top(k) - 0.5 * d.delta_m]
}

/// The free node nearest to `p` (Chebyshev rings around its node), if any within `max_rings`.
pub fn nearest_free_node(d: &Decomposition, p: [f64; 2], max_rings: usize) -> Option<usize> {
    let (nx, ny) = grid_size(d);
    if ny == 0 {
        return None;
    }
    let i0 = (((p[0] - d.x_min_m) / d.delta_m).floor().max(0.0) as usize).min(nx - 1);
    let k0 = d.row_of(p[1]);
    let mut best: Option<(f64, usize)> = None;
    for r in 0..=max_rings {
        let (ia, ib) = (i0.saturating_sub(r), (i0 + r).min(nx - 1));
        let (ka, kb) = (k0.saturating_sub(r), (k0 + r).min(ny - 1));
        for k in ka..=kb {
            for i in ia..=ib {
                if i.abs_diff(i0).max(k.abs_diff(k0)) != r {
                    continue;
                }
                let n = k * nx + i;
                let q = node_xy(d, nx, n);
                if d.free(q[0], q[1]) {
                    let dd = (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2);
                    if best.is_none_or(|(b, bn)| dd < b || (dd == b && n < bn)) {
                        best = Some((dd, n));
                    }
                }
            }
        }
        if best.is_some() {
            break;
        }
    }
    best.map(|b| b.1)
}

impl DistanceField {
    /// Dijkstra from the free node nearest to `from` (None if E is empty near it).
    pub fn new(d: &Decomposition, from: [f64; 2]) -> Option<DistanceField> {
        let (nx, ny) = grid_size(d);
        let src = nearest_free_node(d, from, nx.max(ny))?;
        let free: Vec<bool> = (0..nx * ny)
            .map(|n| {
                let q = node_xy(d, nx, n);
                d.free(q[0], q[1])
            })
            .collect();
        let mut dist = vec![f64::INFINITY; nx * ny];
        let mut parent = vec![NONE; nx * ny];
        let mut heap = BinaryHeap::new();
        dist[src] = 0.0;
        heap.push(Reverse((0u64, src)));
        let diag = std::f64::consts::SQRT_2 * d.delta_m;
        while let Some(Reverse((dk, n))) = heap.pop() {
            let dn = f64::from_bits(dk);
            if dn > dist[n] {
                continue;
            }
            let (i, k) = ((n % nx) as i64, (n / nx) as i64);
            for (di, dk2) in [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (1, -1), (-1, 1), (1, 1)] {
                let (a, b) = (i + di, k + dk2);
                if a < 0 || b < 0 || a >= nx as i64 || b >= ny as i64 {
                    continue;
                }
                let m = b as usize * nx + a as usize;
                if !free[m] {
                    continue;
                }
                // No corner cutting: both orthogonal neighbours of a diagonal move are free.
                if di != 0 && dk2 != 0 && !(free[k as usize * nx + a as usize] && free[b as usize * nx + i as usize]) {
                    continue;
                }
                let w = if di != 0 && dk2 != 0 { diag } else { d.delta_m };
                let nd = dn + w;
                if nd < dist[m] {
                    dist[m] = nd;
                    parent[m] = n as u32;
                    // Non-negative f64 bit patterns order as the values do.
                    heap.push(Reverse((nd.to_bits(), m)));
                }
            }
        }
        Some(DistanceField { nx, dist, parent })
    }

    /// Path length to the free node nearest `to` (∞ if unreachable or `to` is not in E).
    pub fn distance_to(&self, d: &Decomposition, to: [f64; 2]) -> f64 {
        match nearest_free_node(d, to, 4) {
            Some(n) => self.dist[n],
            None => f64::INFINITY,
        }
    }

    /// Waypoints from the source to `to` (ending at `to`, or at the free node nearest to it
    /// when `to` is not in E), shortened by line of sight.
    pub fn path_to(&self, d: &Decomposition, from: [f64; 2], to: [f64; 2]) -> Option<Vec<[f64; 2]>> {
        let mut pts = self.nodes_back_from(d, to)?;
        let to = if d.free(to[0], to[1]) { to } else { pts[0] };
        pts.reverse();
        pts.push(to);
        Some(string_pull(d, from, &pts))
    }

    /// The node centres from the free node nearest `to` back to the source, following the
    /// shortest-path tree (not shortened); None if `to` has no free node near it or is cut off.
    pub fn nodes_back_from(&self, d: &Decomposition, to: [f64; 2]) -> Option<Vec<[f64; 2]>> {
        let mut n = nearest_free_node(d, to, GOAL_RINGS)?;
        if !self.dist[n].is_finite() {
            return None;
        }
        let mut out = vec![node_xy(d, self.nx, n)];
        while self.parent[n] != NONE {
            n = self.parent[n] as usize;
            out.push(node_xy(d, self.nx, n));
        }
        Some(out)
    }
}

/// Whether the segment `a`–`b` stays in E (sampled every δ/4).
pub fn visible(d: &Decomposition, a: [f64; 2], b: [f64; 2]) -> bool {
    let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    let n = (len / (0.25 * d.delta_m)).ceil() as usize;
    (0..=n).all(|s| {
        let t = if n == 0 { 0.0 } else { s as f64 / n as f64 };
        d.free(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
    })
}

/// Keeps only the points of `pts` where the line of sight from the last kept point breaks.
fn string_pull(d: &Decomposition, from: [f64; 2], pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out = vec![];
    let mut anchor = from;
    let mut i = 0;
    while i < pts.len() {
        // The farthest point visible from the anchor (at least the next one).
        let mut j = i;
        while j + 1 < pts.len() && visible(d, anchor, pts[j + 1]) {
            j += 1;
        }
        out.push(pts[j]);
        anchor = pts[j];
        i = j + 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::decompose::{Decomposition, Obstacles};
    use super::*;
    use swarmcover::map::Ring;

    #[test]
    fn paths_go_around_a_wall_through_its_passage() {
        // A wall at x = 48..52 with a passage at y = 40..52 (β = 2 leaves y = 42..50).
        let obs = Obstacles {
            outline: Ring::rect(0.0, 0.0, 100.0, 60.0),
            zones: vec![Ring::rect(48.0, 0.0, 52.0, 40.0), Ring::rect(48.0, 52.0, 52.0, 60.0)],
            beta_m: 2.0,
        };
        let d = Decomposition::new(&obs, 60.0, 0.5);
        let f = DistanceField::new(&d, [10.0, 10.0]).unwrap();
        let path = f.path_to(&d, [10.0, 10.0], [90.0, 10.0]).unwrap();
        assert!(path.iter().all(|p| d.free(p[0], p[1])));
        let mut a = [10.0, 10.0];
        for &b in &path {
            assert!(visible(&d, a, b));
            a = b;
        }
        assert!(path.len() <= 4, "{path:?}");
        assert!(path.iter().any(|p| p[1] > 41.0 && p[0] > 45.0 && p[0] < 55.0), "{path:?}");
        // ≈ 2·√(40² + 32²) (corner to corner), well above the straight 80 m.
        let l = f.distance_to(&d, [90.0, 10.0]);
        assert!(l > 95.0 && l < 110.0, "{l}");
    }
}
