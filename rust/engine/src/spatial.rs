//! A uniform bucket grid over the drones' planar positions, rebuilt every step, so that nearest-
//! drone queries (frontier ownership, nearest neighbours) and pair terms (overlap, separation)
//! look at the drones near a point instead of all N.
//!
//! Buckets are squares of side `cell_m` over the positions' bounding box; about one bucket per
//! drone. The drones of a bucket are
//! listed in increasing index. Every query returns exactly what a scan over all drones returns,
//! ties included (lexicographic on (squared distance, index), the distances computed by the same
//! expression), which the tests check against brute force.

/// From this many drones the queries go through the grid (pair terms, nearest neighbours,
/// frontier ownership); below it a scan over all drones is cheaper, and [`crate::sim::Sim`]
/// does not keep its grids.
pub const GRID_MIN_DRONES: usize = 17;

/// Drone positions bucketed on a uniform grid.
#[derive(Clone, Debug, Default)]
pub struct DroneGrid {
    pub cell_m: f64,
    pub nx: usize,
    pub ny: usize,
    /// South-west corner of bucket (0, 0): the positions' minimum x and y.
    origin: [f64; 2],
    inv_cell: f64,
    /// Drones of bucket b: `items[start[b]..start[b + 1]]`, increasing index.
    start: Vec<u32>,
    items: Vec<u32>,
    bucket_of: Vec<u32>,
}

/// Squared planar distance, the expression every scan uses.
#[inline]
pub fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1])
}

/// Keeps `order` the sorted (squared distance, index) list of the `order.len()` best candidates
/// seen so far (ties by index): inserts `cand` if it beats the last.
#[inline]
pub fn insert_nearest(order: &mut [(f64, usize)], cand: (f64, usize)) {
    let better = |a: (f64, usize), b: (f64, usize)| a.0 < b.0 || (a.0 == b.0 && a.1 < b.1);
    let Some(&last) = order.last() else { return };
    if !better(cand, last) {
        return;
    }
    let mut i = order.len() - 1;
    while i > 0 && better(cand, order[i - 1]) {
        order[i] = order[i - 1];
        i -= 1;
    }
    order[i] = cand;
}

impl DroneGrid {
    /// Rebuilds the grid for `xy` over the positions' bounding box, about one drone per bucket
    /// (no allocation once sized for this N). Sized on the swarm, not the area, so a swarm
    /// clustered in a corner of a large area still spreads over many buckets.
    pub fn rebuild(&mut self, xy: &[[f64; 2]]) {
        let n = xy.len().max(1);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in xy {
            for a in 0..2 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        if xy.is_empty() {
            (lo, hi) = ([0.0; 2], [0.0; 2]);
        }
        let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
        // At most 1024 buckets per axis; a line of drones gets a row of buckets.
        let side = (w * h / n as f64).sqrt().max(w.max(h) / n as f64).max(w.max(h) / 1024.0).max(1e-6);
        self.origin = lo;
        self.cell_m = side;
        self.inv_cell = 1.0 / side;
        self.nx = ((w / side) as usize + 1).min(1024);
        self.ny = ((h / side) as usize + 1).min(1024);
        let nb = self.nx * self.ny;
        self.start.clear();
        self.start.resize(nb + 1, 0);
        self.bucket_of.clear();
        for p in xy {
            let b = self.bucket(*p);
            self.bucket_of.push(b as u32);
            self.start[b + 1] += 1;
        }
        for b in 0..nb {
            self.start[b + 1] += self.start[b];
        }
        self.items.clear();
        self.items.resize(xy.len(), 0);
        // Counting sort, stable: indices stay increasing within a bucket.
        let mut fill = std::mem::take(&mut self.start);
        for (k, &b) in self.bucket_of.iter().enumerate() {
            let slot = &mut fill[b as usize];
            self.items[*slot as usize] = k as u32;
            *slot += 1;
        }
        // `fill[b]` is now the end of bucket b, i.e. the start of b + 1: shift back.
        for b in (1..=nb).rev() {
            fill[b] = fill[b - 1];
        }
        fill[0] = 0;
        self.start = fill;
    }

    /// Bucket coordinates of a point, clamped into the grid. Clamping is the projection onto the
    /// grid's box, which brings a point no nearer to any bucket, so the ring gaps stay lower
    /// bounds for points outside the box too.
    #[inline]
    pub fn coords(&self, p: [f64; 2]) -> (usize, usize) {
        let i = (((p[0] - self.origin[0]) * self.inv_cell).max(0.0) as usize).min(self.nx - 1);
        let j = (((p[1] - self.origin[1]) * self.inv_cell).max(0.0) as usize).min(self.ny - 1);
        (i, j)
    }

    #[inline]
    fn bucket(&self, p: [f64; 2]) -> usize {
        let (i, j) = self.coords(p);
        j * self.nx + i
    }

    /// The drones of bucket (i, j).
    #[inline]
    pub fn in_bucket(&self, i: usize, j: usize) -> &[u32] {
        let b = j * self.nx + i;
        &self.items[self.start[b] as usize..self.start[b + 1] as usize]
    }

    /// Calls `f` with every drone of the buckets on the Chebyshev ring `r` around bucket
    /// `(bi, bj)` (r = 0: the bucket itself); false when the ring lies wholly outside the grid.
    pub fn ring(&self, bi: usize, bj: usize, r: usize, mut f: impl FnMut(usize)) -> bool {
        self.ring_until(bi, bj, r, |k| {
            f(k);
            false
        })
        .is_some()
    }

    /// [`DroneGrid::ring`] that stops at the first drone for which `f` returns true:
    /// `Some(stopped)`, or `None` when the ring lies wholly outside the grid.
    pub fn ring_until(&self, bi: usize, bj: usize, r: usize, mut f: impl FnMut(usize) -> bool) -> Option<bool> {
        let (i0, i1) = (bi as isize - r as isize, bi as isize + r as isize);
        let (j0, j1) = (bj as isize - r as isize, bj as isize + r as isize);
        if i0 < 0 && i1 >= self.nx as isize && j0 < 0 && j1 >= self.ny as isize {
            return None;
        }
        let (ci0, ci1) = (i0.max(0) as usize, i1.min(self.nx as isize - 1) as usize);
        let mut visit = |i: usize, j: usize| self.in_bucket(i, j).iter().any(|&k| f(k as usize));
        for j in j0.max(0)..=j1.min(self.ny as isize - 1) {
            let j = j as usize;
            let stopped = if j as isize == j0 || j as isize == j1 {
                (ci0..=ci1).any(|i| visit(i, j))
            } else {
                (i0 >= 0 && visit(i0 as usize, j)) || ((i1 as usize) < self.nx && visit(i1 as usize, j))
            };
            if stopped {
                return Some(true);
            }
        }
        Some(false)
    }

    /// Whether drone `k` is the drone nearest to `c` among those `keep` accepts (ties to the
    /// lowest index), `d2k` being its squared distance to `c`: [`DroneGrid::nearest`]`== k`,
    /// stopping at the first drone that beats it.
    pub fn is_nearest(&self, xy: &[[f64; 2]], c: [f64; 2], k: usize, d2k: f64, keep: impl Fn(usize) -> bool) -> bool {
        let (bi, bj) = self.coords(c);
        for r in 0.. {
            let gap = self.ring_gap_m(r);
            if r > 0 && gap * gap > d2k {
                return true;
            }
            let beaten = self.ring_until(bi, bj, r, |j| {
                if j == k || !keep(j) {
                    return false;
                }
                let d = dist2(c, xy[j]);
                d < d2k || (d == d2k && j < k)
            });
            match beaten {
                None => return true,
                Some(true) => return false,
                Some(false) => {}
            }
        }
        unreachable!("the rings leave the grid")
    }

    /// A lower bound of the distance from a point of bucket `(bi, bj)` to any point of a bucket on
    /// ring `r` (less a rounding margin), metres.
    #[inline]
    pub fn ring_gap_m(&self, r: usize) -> f64 {
        ((r as f64 - 1.0) * self.cell_m * (1.0 - 1e-12) - 1e-9).max(0.0)
    }

    /// The drone nearest to `c` among those `keep` accepts, ties to the lowest index, as
    /// (squared distance, index); `(∞, usize::MAX)` when none is accepted.
    pub fn nearest(&self, xy: &[[f64; 2]], c: [f64; 2], keep: impl Fn(usize) -> bool) -> (f64, usize) {
        let (bi, bj) = self.coords(c);
        let mut best = (f64::INFINITY, usize::MAX);
        let r_max = self.nx.max(self.ny);
        for r in 0..=r_max {
            let gap = self.ring_gap_m(r);
            if r > 0 && gap * gap > best.0 {
                break;
            }
            let any = self.ring(bi, bj, r, |k| {
                if keep(k) {
                    let d = dist2(c, xy[k]);
                    if d < best.0 || (d == best.0 && k < best.1) {
                        best = (d, k);
                    }
                }
            });
            if !any {
                break;
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        /// Nearest-drone queries equal a scan over all drones, ties and filters included.
        #[test]
        fn nearest_equals_scan(
            pts in prop::collection::vec((0u32..=20, 0u32..=10, 0.0f64..1.0), 1..60),
            queries in prop::collection::vec((0.0f64..1.0, 0.0f64..1.0), 1..20),
            skip in 0usize..4,
        ) {
            let (w, h) = (300.0, 150.0);
            // Half the points on a coarse lattice (ties and shared positions).
            let xy: Vec<[f64; 2]> = pts.iter().map(|&(i, j, f)| if f < 0.5 { [i as f64 * 15.0, j as f64 * 15.0] } else { [f * w, (1.0 - f) * h] }).collect();
            let mut g = DroneGrid::default();
            g.rebuild(&xy);
            for &(qx, qy) in &queries {
                let c = [qx * w, qy * h];
                let keep = |k: usize| k % 4 != skip;
                let mut want = (f64::INFINITY, usize::MAX);
                for k in (0..xy.len()).filter(|&k| keep(k)) {
                    let d = dist2(c, xy[k]);
                    if d < want.0 { want = (d, k); }
                }
                prop_assert_eq!(g.nearest(&xy, c, keep), want);
                for k in (0..xy.len()).filter(|&k| keep(k)) {
                    prop_assert_eq!(g.is_nearest(&xy, c, k, dist2(c, xy[k]), keep), k == want.1);
                }
            }
            let mut seen: Vec<usize> = (0..g.nx).flat_map(|i| (0..g.ny).map(move |j| (i, j))).flat_map(|(i, j)| g.in_bucket(i, j).to_vec()).map(|k| k as usize).collect();
            seen.sort_unstable();
            prop_assert_eq!(seen, (0..xy.len()).collect::<Vec<_>>());
        }
    }
}
