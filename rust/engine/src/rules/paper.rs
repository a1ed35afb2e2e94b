//! The paper's task: drones start on a grid at the top-left, one shared team reward, the
//! episode ends at the coverage target; the base observation blocks.
//!
//! Reward (shared by all drones):
//!
//! r = scale·(w_area·ΔA + w_quality·ΔQ)/A − w_altitude·(1/N)·Σ_i ((z_i − H(b_i))/(z_max − z_min))²
//!     − w_stitch·[overlap graph not connected] − w_separation·#{pairs with ‖X_i − X_j‖ < 2·R_safe}
//!     − w_geofence·#{drones stopped by the geofence}
//!
//! with ΔA the newly covered area, ΔQ = Σ_cells Δq_best·h² the area-weighted quality gained (a
//! first visit gains its quality, a better revisit the difference) and A the coverable area.

use crate::config::ScenarioConfig;
use crate::coverage::Q_FULL;
use crate::map::start_positions;
use crate::scenario::{ObsBlock, ObsFrame, Rules};
use crate::sim::{Advance, Sim};

/// The paper's rules.
#[derive(Debug)]
pub struct PaperRules {
    starts: Vec<[f64; 2]>,
    blocks: Vec<ObsBlock>,
}

impl PaperRules {
    pub fn new(cfg: &ScenarioConfig) -> PaperRules {
        PaperRules { starts: start_positions(cfg), blocks: blocks(cfg) }
    }
}

/// The base observation blocks, in order (`write_obs` writes them in this order).
fn blocks(cfg: &ScenarioConfig) -> Vec<ObsBlock> {
    let o = &cfg.observation;
    let (k, p) = (o.n_neighbours, o.patch_cells);
    vec![
        ObsBlock::new("position", 2, "own x / W, y / H (W × H: the area's bounding box)"),
        ObsBlock::new("altitude", 1, "(z − z_min) / (z_max − z_min)"),
        ObsBlock::new("role", 1, "1 for the leader, 0 for followers"),
        ObsBlock::new("velocity", 3, "last applied velocity / own u_max, per axis (x, y, z)"),
        ObsBlock::new("bandwidth", 1, "local bandwidth (b − b_min) / (b_max − b_min), in [0, 1]"),
        ObsBlock::new("reference_altitude", 1, "reference altitude H(b) of (17), normalised like z"),
        ObsBlock::new("altitude_error", 1, "(z − H(b)) / (z_max − z_min)"),
        ObsBlock::new("footprint", 1, "footprint side L / L(z_max)"),
        ObsBlock::new("overlap", 1, "largest overlap fraction with another footprint"),
        ObsBlock::new(
            "neighbours",
            NEIGHBOUR_FEATURES * k,
            format!(
                "{k} nearest neighbours, 6 each: valid flag, Δx / {r} m, Δy / {r} m (clipped), Δz / (z_max − z_min), overlap fraction of the smaller footprint, is-leader flag (zeros when N − 1 < {k})",
                r = o.neighbour_range_m
            ),
        ),
        ObsBlock::new("progress", 2, "covered fraction of the coverable area, step / max_cycles"),
        ObsBlock::new(
            "frontier",
            4,
            format!(
                "frontier target: valid flag, unit direction (x, y), distance / area diagonal (zeros once nothing is open); the nearest unfinished {m} m cell of the nearest unfinished {b} m block this drone owns (its Voronoi cell; the nearest overall if it owns none), unfinished = covered fraction below {t}",
                m = cfg.coverage.map_cell_m,
                b = o.frontier_cell_m,
                t = o.frontier_open_below
            ),
        ),
        ObsBlock::new(
            "patch",
            p * p,
            format!(
                "{p} × {p} egocentric coverage patch of {c} m cells, row 0 north: covered fraction per cell (ground that needs no cover counts as covered), −1 outside the map's bounding box",
                c = o.patch_cell_m
            ),
        ),
    ]
}

#[inline]
fn c(v: f64) -> f32 {
    v.clamp(-1.0, 1.0) as f32
}

/// Features per observed neighbour.
pub const NEIGHBOUR_FEATURES: usize = 6;
/// The own-state features (position … overlap) at the start of every observation.
const OWN_FEATURES: usize = 12;

impl Rules for PaperRules {
    fn name(&self) -> &'static str {
        "paper"
    }

    fn spawn(&self, _sim: &Sim) -> Option<Vec<[f64; 2]>> {
        Some(self.starts.clone())
    }

    fn reward(&self, sim: &Sim, step: &Advance) -> f64 {
        let cfg = &sim.cfg;
        let n = cfg.n_drones as f64;
        let cell_a = sim.raster.cell_area_m2();
        let new_area = step.delta.new_cells as f64 * cell_a;
        let q_gain = step.delta.quality_gain as f64 / Q_FULL * cell_a;
        let z_span = cfg.drones.z_max_m - cfg.drones.z_min_m;
        let alt_sq: f64 = sim.states.iter().zip(&sim.ref_alt_m).map(|(s, z)| ((s[2] - z) / z_span).powi(2)).sum::<f64>() / n;
        let w = &cfg.reward;
        let r = w.scale * (w.w_area * new_area + w.w_quality * q_gain) / sim.coverable_area_m2
            - w.w_altitude * alt_sq
            - if sim.geometry.stitchable { 0.0 } else { w.w_stitch }
            - w.w_separation * sim.geometry.unsafe_pairs as f64;
        if w.w_geofence > 0.0 { r - w.w_geofence * step.geofence_hits as f64 } else { r }
    }

    fn terminated(&self, sim: &Sim) -> bool {
        sim.raster.covered_fraction() >= sim.cfg.coverage_target
    }

    fn obs_blocks(&self) -> Vec<ObsBlock> {
        self.blocks.clone()
    }

    fn write_obs(&self, f: &ObsFrame<'_>, k: usize, out: &mut [f32]) {
        let sim = f.sim;
        let d = &sim.cfg.drones;
        let o = &sim.cfg.observation;
        let z_span = d.z_max_m - d.z_min_m;
        let s = sim.measured[k];
        // position (2), altitude, role, velocity (3), bandwidth: the features shared with state().
        let mut g = [0f32; 7];
        sim.drone_features(k, &mut g);
        out[0..3].copy_from_slice(&g[0..3]);
        out[3] = if k == 0 { 1.0 } else { 0.0 };
        out[4..8].copy_from_slice(&g[3..7]);
        out[8] = c((sim.ref_alt_m[k] - d.z_min_m) / z_span);
        out[9] = c((s[2] - sim.ref_alt_m[k]) / z_span);
        out[10] = c(sim.footprints[k].width() / sim.side_at_z_max_m);
        out[11] = c(sim.geometry.max_overlap.get(k).copied().unwrap_or(0.0));
        let n0 = OWN_FEATURES;
        let p0 = n0 + NEIGHBOUR_FEATURES * o.n_neighbours;
        write_neighbours(sim, k, &mut out[n0..p0]);
        out[p0] = c(sim.raster.covered_fraction());
        out[p0 + 1] = c(sim.step_count as f64 / f.max_cycles as f64);
        write_frontier(sim, k, f.frontier[k], &mut out[p0 + 2..p0 + 6]);
        let pc = o.patch_cells;
        sim.raster.patch_into(s[0], s[1], pc, o.patch_cell_m, &mut out[p0 + 6..p0 + 6 + pc * pc]);
    }
}

/// K nearest neighbours by planar distance, ties by index (deterministic).
fn write_neighbours(sim: &Sim, k: usize, out: &mut [f32]) {
    let o = &sim.cfg.observation;
    let d = &sim.cfg.drones;
    let z_span = d.z_max_m - d.z_min_m;
    let n = sim.cfg.n_drones;
    let s = sim.measured[k];
    crate::with_scratch(n.saturating_sub(1), (0.0f64, 0usize), |order| {
        for (slot, j) in order.iter_mut().zip((0..n).filter(|&j| j != k)) {
            let (dx, dy) = (sim.measured_xy[j][0] - s[0], sim.measured_xy[j][1] - s[1]);
            *slot = (dx * dx + dy * dy, j);
        }
        order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for slot in 0..o.n_neighbours {
            let f = &mut out[slot * NEIGHBOUR_FEATURES..(slot + 1) * NEIGHBOUR_FEATURES];
            match order.get(slot) {
                Some(&(_, j)) => {
                    let sj = sim.measured[j];
                    f[0] = 1.0;
                    f[1] = c((sj[0] - s[0]) / o.neighbour_range_m);
                    f[2] = c((sj[1] - s[1]) / o.neighbour_range_m);
                    f[3] = c((sj[2] - s[2]) / z_span);
                    f[4] = c(sim.geometry.overlap[k * n + j]);
                    f[5] = if j == 0 { 1.0 } else { 0.0 };
                }
                None => f.fill(0.0),
            }
        }
    });
}

fn write_frontier(sim: &Sim, k: usize, target: Option<[f64; 2]>, out: &mut [f32]) {
    let s = sim.measured[k];
    match target {
        Some([tx, ty]) => {
            let b = sim.area.bounds();
            let (dx, dy) = (tx - s[0], ty - s[1]);
            let dist = (dx * dx + dy * dy).sqrt();
            let (ux, uy) = if dist > 1e-9 { (dx / dist, dy / dist) } else { (0.0, 0.0) };
            out.copy_from_slice(&[1.0, c(ux), c(uy), c(dist / b.width().hypot(b.height()))]);
        }
        None => out.fill(0.0),
    }
}
