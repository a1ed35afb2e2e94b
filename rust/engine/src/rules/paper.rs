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
//!
//! Individual reward of drone i (`reward.mode = "individual"`; `"mixed"` blends it with the
//! team reward), its own share of every term:
//!
//! r_i = scale·(w_area·ΔA_i + w_quality·ΔQ_i)/A − w_altitude·((z_i − H(b_i))/(z_max − z_min))²
//!       − w_stitch·[i's footprint not connected to the leader's] − w_separation·#{j : ‖X_i − X_j‖ < 2·R_safe}
//!       − w_geofence·[i stopped by the geofence]
//!
//! with ΔA_i, ΔQ_i what drone i's footprint added (a cell two footprints reach first in the
//! same step counts for the lower index), so Σ_i of the coverage terms is the team's, and the
//! leader's footprint component taken over the overlap graph of the footprints.

use crate::config::ScenarioConfig;
use crate::coverage::Q_FULL;
use crate::map::start_positions;
use crate::scenario::{ObsBlock, ObsFrame, Rules};
use crate::sim::{Advance, Sim};
use crate::spatial::{dist2, insert_nearest};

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
        // The mean altitude term runs over the drones in the mission (all of them in the paper).
        let n = sim.n_active().max(1) as f64;
        let cell_a = sim.raster.cell_area_m2();
        let new_area = step.delta.new_cells as f64 * cell_a;
        let q_gain = step.delta.quality_gain as f64 / Q_FULL * cell_a;
        let z_span = cfg.drones.z_max_m - cfg.drones.z_min_m;
        let act = &sim.active;
        let alt_sq: f64 = sim.states.iter().zip(&sim.ref_alt_m).enumerate().filter(|(k, _)| act[*k]).map(|(_, (s, z))| ((s[2] - z) / z_span).powi(2)).sum::<f64>() / n;
        let w = &cfg.reward;
        let r = w.scale * (w.w_area * new_area + w.w_quality * q_gain) / sim.coverable_area_m2
            - w.w_altitude * alt_sq
            - if sim.geometry.stitchable { 0.0 } else { w.w_stitch }
            - w.w_separation * sim.geometry.unsafe_pairs as f64;
        if w.w_geofence > 0.0 { r - w.w_geofence * step.geofence_hits as f64 } else { r }
    }

    fn agent_rewards(&self, sim: &Sim, _step: &Advance, out: &mut [f64]) {
        let cfg = &sim.cfg;
        let w = &cfg.reward;
        let cell_a = sim.raster.cell_area_m2();
        let z_span = cfg.drones.z_max_m - cfg.drones.z_min_m;
        let linked = leader_component(&sim.footprints, &sim.active, sim.leader);
        let d_safe2 = 4.0 * cfg.drones.r_safe_m * cfg.drones.r_safe_m;
        for (k, o) in out.iter_mut().enumerate() {
            if !sim.active[k] {
                continue; // out of the mission: no terms
            }
            let d = sim.drone_delta[k];
            let area = d.new_cells as f64 * cell_a;
            let q_gain = d.quality_gain as f64 / Q_FULL * cell_a;
            let alt = ((sim.states[k][2] - sim.ref_alt_m[k]) / z_span).powi(2);
            let close = sim.xy.iter().enumerate().filter(|&(j, p)| j != k && sim.active[j] && dist2(*p, sim.xy[k]) < d_safe2).count();
            let mut r = w.scale * (w.w_area * area + w.w_quality * q_gain) / sim.coverable_area_m2 - w.w_altitude * alt
                - if linked[k] { 0.0 } else { w.w_stitch }
                - w.w_separation * close as f64;
            if w.w_geofence > 0.0 && sim.geofence_hit[k] {
                r -= w.w_geofence;
            }
            *o += r;
        }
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
        out[3] = if k == sim.leader { 1.0 } else { 0.0 };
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
        sim.raster.patch_into_cached(k, s[0], s[1], pc, o.patch_cell_m, &mut out[p0 + 6..p0 + 6 + pc * pc]);
    }
}

/// Per drone, whether its footprint is linked to the leader's (drone 0) through a chain of
/// overlapping footprints (the overlap graph of (7)); O(N²), only in the individual modes.
fn leader_component(footprints: &[crate::geometry::Rect], active: &[bool], leader: usize) -> Vec<bool> {
    let n = footprints.len();
    let mut linked = vec![false; n];
    let mut stack = vec![leader];
    if n > 0 {
        linked[leader] = true;
    }
    while let Some(i) = stack.pop() {
        for j in 0..n {
            if !linked[j] && active[j] && crate::overlap::overlap_fraction(&footprints[i], &footprints[j]) > 0.0 {
                linked[j] = true;
                stack.push(j);
            }
        }
    }
    linked
}

/// K nearest neighbours in the mission by planar distance, ties by index (deterministic).
fn write_neighbours(sim: &Sim, k: usize, out: &mut [f32]) {
    let o = &sim.cfg.observation;
    let d = &sim.cfg.drones;
    let z_span = d.z_max_m - d.z_min_m;
    let n = sim.cfg.n_drones;
    let s = sim.measured[k];
    let kk = o.n_neighbours.min(n.saturating_sub(1));
    crate::with_scratch(kk, (f64::INFINITY, usize::MAX), |order| {
        let found = nearest_others(sim, k, order);
        let order = &order[..found];
        for slot in 0..o.n_neighbours {
            let f = &mut out[slot * NEIGHBOUR_FEATURES..(slot + 1) * NEIGHBOUR_FEATURES];
            match order.get(slot) {
                // Under `comm_range_m` a drone out of range is not seen (`rules::comm_range`).
                Some(&(_, j)) if sim.cfg.comm_range_m.is_none_or(|r| crate::rules::comm_range::in_range(sim.measured_xy[k], sim.measured_xy[j], r)) => {
                    let sj = sim.measured[j];
                    f[0] = 1.0;
                    f[1] = c((sj[0] - s[0]) / o.neighbour_range_m);
                    f[2] = c((sj[1] - s[1]) / o.neighbour_range_m);
                    f[3] = c((sj[2] - s[2]) / z_span);
                    f[4] = c(sim.geometry.overlap[k * n + j]);
                    f[5] = if j == sim.leader { 1.0 } else { 0.0 };
                }
                _ => f.fill(0.0),
            }
        }
    });
}

/// The `order.len()` drones other than `k` nearest to it, as (squared distance, index) in
/// increasing order (ties by index): a sort of all others for small swarms, the drone grid's
/// rings for large ones (the same result).
/// Neighbours are chosen by measured positions (GPS error under `[wind]`).
pub(crate) fn nearest_others(sim: &Sim, k: usize, order: &mut [(f64, usize)]) -> usize {
    fill_nearest_others(sim, k, order);
    // Slots stay at the scratch's (∞, usize::MAX) when fewer drones fly than slots; found ones
    // come first (the list is sorted by distance).
    order.partition_point(|e| e.1 != usize::MAX)
}

fn fill_nearest_others(sim: &Sim, k: usize, order: &mut [(f64, usize)]) {
    let n = sim.cfg.n_drones;
    let xy = &sim.measured_xy;
    let p = xy[k];
    let act = &sim.active;
    if n < crate::spatial::GRID_MIN_DRONES {
        (0..n).filter(|&j| j != k && act[j]).for_each(|j| insert_nearest(order, (dist2(xy[j], p), j)));
        return;
    }
    let g = sim.measured_grid();
    let (bi, bj) = g.coords(p);
    for r in 0.. {
        // Drones of ring r are farther than its gap: stop once the K-th is nearer.
        let gap = g.ring_gap_m(r);
        if r > 0 && order.last().is_none_or(|l| gap * gap > l.0) {
            break;
        }
        if !g.ring(bi, bj, r, |j| if j != k && act[j] { insert_nearest(order, (dist2(xy[j], p), j)) }) {
            break;
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ScenarioConfig;
    use crate::rng::SimRng;
    use crate::world::World;

    /// Through the drone grid (40 drones, some on one spot) the neighbours are those of a full sort.
    #[test]
    fn grid_neighbours_equal_a_sort() {
        let n = 40;
        let mut w = World::new(ScenarioConfig { n_drones: n, ..Default::default() }).unwrap();
        w.reset(Some(4));
        let mut rng = SimRng::seed_from_u64(4);
        for t in 0..60 {
            let a: Vec<[f64; 3]> = (0..n).map(|k| if k < 3 { [0.0; 3] } else { [rng.uniform_in(-1.0, 1.0), rng.uniform_in(-1.0, 1.0), 0.0] }).collect();
            w.step(&a).unwrap();
            if t % 3 == 0 {
                // Drones 1 and 2 share drone 0's spot (exact ties).
                let p = w.sim.xy[0];
                w.sim.xy[1] = p;
                w.sim.xy[2] = p;
                w.sim.measured_xy[1] = p;
                w.sim.measured_xy[2] = p;
                w.sim.refresh_geometry();
            }
            for k in 0..n {
                let mut want: Vec<(f64, usize)> = (0..n).filter(|&j| j != k).map(|j| (dist2(w.sim.xy[j], w.sim.xy[k]), j)).collect();
                want.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                let mut got = [(f64::INFINITY, usize::MAX); 4];
                nearest_others(&w.sim, k, &mut got);
                assert_eq!(&got[..], &want[..4], "drone {k} step {t}");
            }
        }
    }
}
