//! The SPEC §4 benchmark metrics, accumulated step by step. One definition, used by the
//! environment's `metrics()`, the `swarmcover bench` command and the leaderboard.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::geometry::footprint_side_m;
use crate::sim::{Advance, Sim};

/// Running sums behind [`MetricsReport`].
#[derive(Clone, Debug, Default)]
pub struct Metrics {
    pub(crate) coverage_curve: Vec<f32>,
    pub(crate) t_90_s: Option<f64>,
    pub(crate) t_95_s: Option<f64>,
    pub(crate) t_99_s: Option<f64>,
    pub(crate) t_target_s: Option<f64>,
    pub(crate) alt_sq_sum: f64,
    pub(crate) alt_count: u64,
    pub(crate) stitch_steps: u64,
    pub(crate) overlap_sum: f64,
    pub(crate) min_distance_m: f64,
    pub(crate) unsafe_steps: u64,
    pub(crate) path_length_m: f64,
    pub(crate) geofence_hits: u64,
    pub(crate) leader_turns: u64,
    /// Heading of the leader's path since its last turn, radians (`None` before it moved).
    pub(crate) leader_heading_ref: Option<f64>,
}

/// The SPEC §4 metrics of an episode so far.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MetricsReport {
    /// Steps taken and simulated time, seconds.
    pub steps: u64,
    pub sim_time_s: f64,
    /// Covered fraction of the area now.
    pub coverage: f64,
    /// Area under the coverage curve over the horizon max_cycles·T_s, normalised to [0, 1]
    /// (coverage is held at its final value after an early end).
    pub coverage_auc: f64,
    /// Times to 90 / 95 / 99 % coverage and to the configured target, seconds (`None`: not yet).
    pub time_to_90_s: Option<f64>,
    pub time_to_95_s: Option<f64>,
    pub time_to_99_s: Option<f64>,
    pub time_to_target_s: Option<f64>,
    /// Mean best quality over the covered area.
    pub mean_quality: f64,
    /// RMSE of z − H(b) over all drones after the first `altitude_rmse_after_s` seconds, metres.
    pub altitude_rmse_m: Option<f64>,
    pub altitude_rmse_after_s: f64,
    /// Fraction of steps whose footprint overlap graph was connected.
    pub stitchable_fraction: f64,
    /// Mean over steps and drones of the largest overlap fraction with another drone.
    pub mean_neighbour_overlap: f64,
    /// Smallest planar distance between any two drones over the episode, metres.
    pub min_distance_m: Option<f64>,
    /// Steps in which some pair was closer than 2·R_safe.
    pub unsafe_steps: u64,
    /// Summed 3-D path length of all drones, metres, and its mean per drone.
    pub path_length_m: f64,
    pub path_length_per_drone_m: f64,
    /// Lower bound T_LB = A / (N · L(z_max) · v_max) on the mission time, seconds, with v_max the
    /// leader's speed bound (the swarm moves with its leader).
    pub t_lower_bound_s: f64,
    /// T_LB / T with T the time to the coverage target (`None` until it is reached).
    pub efficiency: Option<f64>,
    /// Coverage after every step (index k: after step k + 1).
    pub coverage_curve: Vec<f32>,
    /// The coverable area of the episode's map (outline − holes − no-fly zones), m²; every
    /// fraction above is of this area.
    pub coverable_area_m2: f64,
    /// Drone-steps in which the geofence stopped a drone (the border, a zone or a building).
    pub geofence_hits: u64,
    /// Turns of the leader's (agent 0) horizontal path: see [`LEADER_TURN_RAD`].
    pub leader_turns: u64,
    /// Coverable area seen more than once / coverable area: the cells that entered a drone's
    /// footprint at a step after the step they were first covered at (a second pass, or another
    /// drone arriving later; hovering over covered ground is not a second sighting). In [0, 1].
    pub redundant_coverage: f64,
    /// Metrics of the scenario rules beyond the paper's (e.g. `zones`), by name.
    #[serde(flatten)]
    pub extra: BTreeMap<String, f64>,
}

/// Time after which altitude errors count toward the RMSE (SPEC §4: the first 20 s are the climb).
pub const ALTITUDE_RMSE_AFTER_S: f64 = 20.0;

/// A turn of the leader's path: while the leader moves (horizontal speed at least
/// [`LEADER_MOVING_FRACTION`] of its u_max), its heading is compared with the heading it had
/// after its last turn (its first moving heading at the start); a difference above 45° is one
/// turn and becomes the new reference. A 90° corner is one turn, a sharp reversal one, a smooth
/// 180° arc three or four; a wobble below 45° around a straight line none.
pub const LEADER_TURN_RAD: f64 = std::f64::consts::FRAC_PI_4;
/// Below this fraction of its horizontal u_max the leader counts as not moving (no heading).
pub const LEADER_MOVING_FRACTION: f64 = 0.1;

/// Counts a turn when `heading` differs from `reference` by more than [`LEADER_TURN_RAD`].
fn turn_step(reference: &mut Option<f64>, heading: f64) -> bool {
    let Some(r) = *reference else {
        *reference = Some(heading);
        return false;
    };
    let d = (heading - r + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    let turned = d.abs() > LEADER_TURN_RAD;
    if turned {
        *reference = Some(heading);
    }
    turned
}

impl Metrics {
    pub(crate) fn new() -> Self {
        Metrics { min_distance_m: f64::INFINITY, ..Default::default() }
    }

    /// Adds the step just taken (`coverage` after it, `target` the configured coverage target).
    pub(crate) fn record(&mut self, sim: &Sim, step: &Advance, coverage: f64, target: f64) {
        let t = sim.time_s();
        self.coverage_curve.push(coverage as f32);
        for (thr, slot) in [(0.90, &mut self.t_90_s), (0.95, &mut self.t_95_s), (0.99, &mut self.t_99_s), (target, &mut self.t_target_s)] {
            if slot.is_none() && coverage >= thr {
                *slot = Some(t);
            }
        }
        if t > ALTITUDE_RMSE_AFTER_S {
            self.alt_sq_sum += sim.altitude_sq_sum_m2();
            self.alt_count += sim.n_active() as u64;
        }
        let g = &sim.geometry;
        self.stitch_steps += g.stitchable as u64;
        self.overlap_sum += g.mean_neighbour_overlap;
        self.min_distance_m = self.min_distance_m.min(g.min_distance_m);
        self.unsafe_steps += (g.unsafe_pairs > 0) as u64;
        self.path_length_m += step.path_m;
        self.geofence_hits += step.geofence_hits as u64;
        let v = sim.velocities[sim.leader];
        if v[0].hypot(v[1]) >= LEADER_MOVING_FRACTION * sim.u_max[sim.leader][0] {
            self.leader_turns += turn_step(&mut self.leader_heading_ref, v[1].atan2(v[0])) as u64;
        }
    }

    /// The report after `sim.step_count` steps of an episode truncated at `max_cycles`.
    pub(crate) fn report(&self, sim: &Sim, max_cycles: u64, extra: BTreeMap<String, f64>) -> MetricsReport {
        let cfg = &sim.cfg;
        let steps = sim.step_count;
        let coverage = sim.raster.covered_fraction();
        let horizon = max_cycles.max(steps) as f64;
        let auc = if steps == 0 {
            0.0
        } else {
            (self.coverage_curve.iter().map(|&v| v as f64).sum::<f64>() + (horizon - steps as f64) * coverage) / horizon
        };
        let n = cfg.n_drones as f64;
        let t_lb = sim.coverable_area_m2 / (n * footprint_side_m(cfg.drones.z_max_m, sim.fov_rad) * cfg.drones.leader_u_max_xy_mps);
        let per_step = |v: f64| if steps == 0 { 0.0 } else { v / steps as f64 };
        MetricsReport {
            steps,
            sim_time_s: sim.time_s(),
            coverage,
            coverage_auc: auc,
            time_to_90_s: self.t_90_s,
            time_to_95_s: self.t_95_s,
            time_to_99_s: self.t_99_s,
            time_to_target_s: self.t_target_s,
            mean_quality: sim.raster.mean_quality(),
            altitude_rmse_m: (self.alt_count > 0).then(|| (self.alt_sq_sum / self.alt_count as f64).sqrt()),
            altitude_rmse_after_s: ALTITUDE_RMSE_AFTER_S,
            stitchable_fraction: per_step(self.stitch_steps as f64),
            mean_neighbour_overlap: per_step(self.overlap_sum),
            min_distance_m: self.min_distance_m.is_finite().then_some(self.min_distance_m),
            unsafe_steps: self.unsafe_steps,
            path_length_m: self.path_length_m,
            path_length_per_drone_m: self.path_length_m / n,
            t_lower_bound_s: t_lb,
            efficiency: self.t_target_s.map(|t| t_lb / t),
            coverage_curve: self.coverage_curve.clone(),
            coverable_area_m2: sim.coverable_area_m2,
            geofence_hits: self.geofence_hits,
            leader_turns: self.leader_turns,
            redundant_coverage: sim.raster.seen_again_cells() as f64 / sim.raster.total_cells() as f64,
            extra,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ScenarioConfig;
    use crate::world::World;

    fn turns(headings_deg: &[f64]) -> u64 {
        let mut r = None;
        headings_deg.iter().map(|h| turn_step(&mut r, h.to_radians()) as u64).sum()
    }

    #[test]
    fn turns_count_heading_changes_over_45_degrees() {
        assert_eq!(turns(&[0.0, 0.0, 30.0, -30.0, 0.0]), 0, "wobble");
        assert_eq!(turns(&[0.0, 90.0, 90.0]), 1, "corner");
        assert_eq!(turns(&[0.0, 90.0, 180.0, 180.0]), 2, "lawnmower U-turn of two corners");
        assert_eq!(turns(&[170.0, -170.0, -100.0]), 1, "across ±180°");
        assert_eq!(turns(&[0.0, 180.0]), 1, "reversal");
        let arc: Vec<f64> = (0..=180).map(f64::from).collect();
        assert_eq!(turns(&arc), 3, "a smooth half circle");
    }

    /// Drives the leader along a square path; followers hover. Four legs: three turns.
    #[test]
    fn leader_turns_and_redundant_coverage_in_metrics() {
        let mut w = World::new(ScenarioConfig::default()).unwrap();
        w.reset(Some(3));
        let legs = [[1.0, 0.0], [0.0, -1.0], [-1.0, 0.0], [0.0, 1.0]];
        for leg in legs {
            for _ in 0..60 {
                w.step(&[[leg[0], leg[1], 0.0], [0.0; 3], [0.0; 3]]).unwrap();
            }
        }
        let m = w.metrics();
        assert_eq!(m.leader_turns, 3);
        // The square closes on its start: the last leg re-enters ground of the first.
        assert!(m.redundant_coverage > 0.0 && m.redundant_coverage < m.coverage, "{} {}", m.redundant_coverage, m.coverage);
    }

    /// Hovering (and sweeping new ground once) sees nothing twice; a return pass over the same
    /// strip sees exactly that strip again.
    #[test]
    fn redundant_coverage_counts_second_passes_exactly() {
        let cfg = ScenarioConfig { n_drones: 1, ..Default::default() };
        let mut w = World::new(cfg).unwrap();
        w.reset(Some(1));
        for _ in 0..50 {
            w.step(&[[0.0; 3]]).unwrap();
        }
        assert_eq!(w.raster().seen_again_cells(), 0, "hovering");
        for _ in 0..40 {
            w.step(&[[1.0, 0.0, 0.0]]).unwrap();
        }
        assert_eq!(w.raster().seen_again_cells(), 0, "one straight pass");
        let covered = w.raster().covered_cells();
        // Moving back monotonically, a cell enters the footprint once: the cells seen again are
        // those of the return footprints outside the footprint at the reversal.
        let (nx, ny) = w.raster().dims();
        let mut mark = vec![0u8; nx * ny];
        let mut paint = |w: &World, v: u8| {
            let r = w.raster().cell_range(&w.footprints()[0]);
            for j in r.j0..r.j1 {
                for i in r.i0..r.i1 {
                    mark[j * nx + i] |= v;
                }
            }
        };
        paint(&w, 1);
        for _ in 0..40 {
            w.step(&[[-1.0, 0.0, 0.0]]).unwrap();
            paint(&w, 2);
        }
        let again = w.raster().seen_again_cells();
        assert_eq!(w.raster().covered_cells(), covered, "the return pass covers nothing new");
        let brute = mark.iter().filter(|&&m| m == 2).count() as u64;
        assert_eq!(again, brute);
        assert!(again > 0);
    }
}
