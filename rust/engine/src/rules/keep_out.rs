//! Keep-out observation blocks, on when the map has more than the plain rectangle (or when
//! `observation.keep_out` says so):
//!
//! - `keep_out`: unit direction (x, y) to the nearest point of the boundary of the free space
//!   at the drone's altitude (the outline, and the zones that block at that altitude), and its
//!   distance / `observation.keep_out_range_m`, clipped to 1;
//! - `keep_out_patch`: beside the coverage patch, on the same cells: 1 where a drone at its
//!   current altitude may not be over the cell's centre (outside the outline, a no-fly zone, a
//!   building taller than the drone), else 0.
//!
//! Metric: `zones`, the number of keep-out zones in the episode's map.

use std::collections::BTreeMap;

use crate::config::ScenarioConfig;
use crate::map::mask;
use crate::scenario::{ObsBlock, ObsFrame, Rules};
use crate::sim::Sim;

/// Whether a config gets the keep-out blocks.
pub fn enabled(cfg: &ScenarioConfig) -> bool {
    cfg.observation.keep_out.unwrap_or_else(|| !crate::map::Map::from_config(cfg).plain)
}

/// The keep-out rules; the obstacle heights are sampled on the coarse map grid.
#[derive(Debug)]
pub struct KeepOutRules {
    range_m: f64,
    patch_cells: usize,
    patch_cell_m: f64,
    grid_cell_m: f64,
    nx: usize,
    ny: usize,
    /// Lowest allowed altitude over each grid cell (∞ where no drone may be).
    heights: Vec<f32>,
}

impl KeepOutRules {
    pub fn new(cfg: &ScenarioConfig) -> KeepOutRules {
        let o = &cfg.observation;
        KeepOutRules {
            range_m: o.keep_out_range_m,
            patch_cells: o.patch_cells,
            patch_cell_m: o.patch_cell_m,
            grid_cell_m: cfg.coverage.map_cell_m,
            nx: 0,
            ny: 0,
            heights: Vec::new(),
        }
    }
}

impl Rules for KeepOutRules {
    fn name(&self) -> &'static str {
        "keep_out"
    }

    fn on_reset(&mut self, sim: &mut Sim) {
        let b = sim.map.bounds();
        self.nx = ((b.width() / self.grid_cell_m).ceil() as usize).max(1);
        self.ny = ((b.height() / self.grid_cell_m).ceil() as usize).max(1);
        self.heights = mask::obstacle_heights(&sim.map, self.nx, self.ny, self.grid_cell_m);
    }

    fn obs_blocks(&self) -> Vec<ObsBlock> {
        let p = self.patch_cells;
        vec![
            ObsBlock::new(
                "keep_out",
                3,
                format!(
                    "nearest keep-out boundary at the drone's altitude (outline, no-fly zones, taller buildings): unit direction (x, y), distance / {} m clipped to 1",
                    self.range_m
                ),
            ),
            ObsBlock::new(
                "keep_out_patch",
                p * p,
                format!("{p} × {p} keep-out channel on the patch's cells: 1 where the drone at its altitude may not be over the cell's centre, else 0"),
            ),
        ]
    }

    fn write_obs(&self, f: &ObsFrame<'_>, k: usize, out: &mut [f32]) {
        let s = f.sim.measured[k];
        let (q, dist) = f.sim.map.nearest_keep_out(s[0], s[1], s[2]);
        let (ux, uy) = if dist > 1e-9 { ((q[0] - s[0]) / dist, (q[1] - s[1]) / dist) } else { (0.0, 0.0) };
        out[..3].copy_from_slice(&[ux.clamp(-1.0, 1.0) as f32, uy.clamp(-1.0, 1.0) as f32, (dist / self.range_m).min(1.0) as f32]);
        let (p, h) = (self.patch_cells, self.patch_cell_m);
        let half = (p / 2) as f64;
        let z = s[2] as f32;
        let patch = &mut out[3..3 + p * p];
        // Grid column of each patch column and grid row of each patch row, once per drone
        // (`usize::MAX` off the grid, where no drone may be).
        let index = |v: f64, n: usize| if v >= 0.0 && ((v / self.grid_cell_m) as usize) < n { (v / self.grid_cell_m) as usize } else { usize::MAX };
        crate::with_scratch(2 * p, 0usize, |idx| {
            let (cols, rows) = idx.split_at_mut(p);
            for k in 0..p {
                cols[k] = index(s[0] + h * (k as f64 - half), self.nx);
                rows[k] = index(s[1] + h * (half - k as f64), self.ny);
            }
            for (r, &j) in rows.iter().enumerate() {
                let row = &mut patch[r * p..(r + 1) * p];
                if j == usize::MAX {
                    row.fill(1.0);
                    continue;
                }
                let line = &self.heights[j * self.nx..(j + 1) * self.nx];
                for (v, &i) in row.iter_mut().zip(cols.iter()) {
                    *v = if i == usize::MAX || z < line[i] { 1.0 } else { 0.0 };
                }
            }
        });
    }

    fn metrics(&self, sim: &Sim, out: &mut BTreeMap<String, f64>) {
        out.insert("zones".into(), sim.map.zones.len() as f64);
    }
}
