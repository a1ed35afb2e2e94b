//! Connectivity of the free space and reachability of the coverable ground, on the coarse map
//! grid (`coverage.map_cell_m`, default 1 m) at the highest altitude z_max, where the least is
//! blocked:
//!
//! 1. free cells (obstacle height ≤ z_max) reachable from the leader's start cell through
//!    4-neighbours must be all the free cells (one connected free space);
//! 2. every coverable cell must lie within ⌊L(z_max)/2 / cell⌋ − 1 cells (Chebyshev) of a
//!    reachable one, so some footprint at z_max can be put over it.
//!
//! Both are judged at cell centres, so passages narrower than about two cells count as closed.

use super::{mask, Map};
use crate::config::ScenarioConfig;
use crate::geometry::footprint_side_m;

/// The grid of one map.
#[derive(Clone, Debug)]
pub struct Reach {
    nx: usize,
    ny: usize,
    cell_m: f64,
    free: Vec<bool>,
    coverable: Vec<bool>,
    radius_cells: usize,
}

impl Reach {
    pub fn new(map: &Map, cfg: &ScenarioConfig) -> Reach {
        let b = map.bounds();
        let cell_m = cfg.coverage.map_cell_m;
        let nx = ((b.width() / cell_m).ceil() as usize).max(1);
        let ny = ((b.height() / cell_m).ceil() as usize).max(1);
        let z_max = cfg.drones.z_max_m;
        let heights = mask::obstacle_heights(map, nx, ny, cell_m);
        let free = heights.iter().map(|&h| (h as f64) <= z_max).collect();
        let blocked = mask::blocked_cells(map, nx, ny, cell_m);
        let coverable = (0..nx * ny).map(|i| !blocked.get(i)).collect();
        let half = 0.5 * footprint_side_m(z_max, cfg.drones.fov_deg.to_radians());
        let radius_cells = ((half / cell_m).floor() as usize).saturating_sub(1);
        Reach { nx, ny, cell_m, free, coverable, radius_cells }
    }

    fn centre(&self, idx: usize) -> [f64; 2] {
        [((idx % self.nx) as f64 + 0.5) * self.cell_m, ((idx / self.nx) as f64 + 0.5) * self.cell_m]
    }

    /// Free cells reachable from `start` (4-neighbours).
    fn flood(&self, start: usize) -> Vec<bool> {
        let mut seen = vec![false; self.free.len()];
        let mut stack = vec![start];
        seen[start] = true;
        while let Some(c) = stack.pop() {
            let (i, j) = (c % self.nx, c / self.nx);
            let mut push = |n: usize| {
                if self.free[n] && !seen[n] {
                    seen[n] = true;
                    stack.push(n);
                }
            };
            if i > 0 { push(c - 1); }
            if i + 1 < self.nx { push(c + 1); }
            if j > 0 { push(c - self.nx); }
            if j + 1 < self.ny { push(c + self.nx); }
        }
        seen
    }

    /// Chebyshev dilation by `r` cells (separable: rows, then columns, by prefix counts).
    fn dilate(&self, set: &[bool], r: usize) -> Vec<bool> {
        let (nx, ny) = (self.nx, self.ny);
        let pass = |src: &[bool], len: usize, lines: usize, at: &dyn Fn(usize, usize) -> usize| {
            let mut out = vec![false; src.len()];
            let mut pre = vec![0u32; len + 1];
            for l in 0..lines {
                for k in 0..len {
                    pre[k + 1] = pre[k] + src[at(l, k)] as u32;
                }
                for k in 0..len {
                    let (a, b) = (k.saturating_sub(r), (k + r + 1).min(len));
                    out[at(l, k)] = pre[b] > pre[a];
                }
            }
            out
        };
        let rows = pass(set, nx, ny, &|l, k| l * nx + k);
        pass(&rows, ny, nx, &|l, k| k * nx + l)
    }

    /// Checks both rules from the leader's start; the message says where a rule fails.
    pub fn check(&self, start: &[f64; 2]) -> Result<(), String> {
        let (i, j) = ((start[0] / self.cell_m) as usize, (start[1] / self.cell_m) as usize);
        let s = j.min(self.ny - 1) * self.nx + i.min(self.nx - 1);
        if !self.free[s] {
            return Err(format!("the leader's start {start:?} is not in the free space"));
        }
        let seen = self.flood(s);
        if let Some(c) = (0..seen.len()).find(|&c| self.free[c] && !seen[c]) {
            return Err(format!("the free space is disconnected: {:?} cannot be reached from the start", self.centre(c)));
        }
        let near = self.dilate(&seen, self.radius_cells);
        if let Some(c) = (0..near.len()).find(|&c| self.coverable[c] && !near[c]) {
            return Err(format!("coverable ground at {:?} cannot be reached by a footprint", self.centre(c)));
        }
        Ok(())
    }
}
