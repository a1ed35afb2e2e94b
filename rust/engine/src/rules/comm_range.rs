//! Communication range (`comm_range_m`), on when it is set.
//!
//! Two drones hear each other when their horizontal distance (measured positions, as the drones
//! know them) is at most `comm_range_m` (the altitudes differ by at most z_max − z_min, a few
//! metres against a range of tens). Then:
//!
//! - **Observations.** A neighbour slot whose drone is out of range is all zeros in the
//!   `neighbours` block (its valid flag too); this rule adds `neighbour_mask` (1 where the slot
//!   holds a drone in range) and `in_range` (the share of the other drones in range).
//! - **Reference controller** (`swarmcover-control`): a follower's J_f uses only the chain
//!   neighbours in range, J_l only a leader it hears through the range graph (relayed over any
//!   chain of links), and the collision rows of (5) only drones in range.
//! - **Metrics.** `range_connected_fraction`: the share of steps whose range graph (true
//!   positions) is connected; `frames_lost` and `frames_lost_fraction`: drone-steps (one video
//!   frame per drone and step) in which the drone's uplink has 0 kbit/s, which in the
//!   `cellular` field is a drone out of range of every base station (SNR below the −10 dB floor
//!   of TR 36.942). All of them count the drones in the mission only: a failed or landed drone
//!   neither hears, relays nor streams.

use std::collections::BTreeMap;

use crate::config::ScenarioConfig;
use crate::error::{Error, Result};
use crate::scenario::{ObsBlock, ObsFrame, Rules};
use crate::sim::{Advance, Sim};

/// Largest communication range, metres.
pub const MAX_COMM_RANGE_M: f64 = 1.0e6;

/// Checks `comm_range_m`: finite, above 2·R_safe (a drone must hear every drone it could
/// collide with) and at most [`MAX_COMM_RANGE_M`].
pub fn validate(cfg: &ScenarioConfig) -> Result<()> {
    let Some(r) = cfg.comm_range_m else { return Ok(()) };
    let lo = 2.0 * cfg.drones.r_safe_m;
    if !(r.is_finite() && r > lo && r <= MAX_COMM_RANGE_M) {
        return Err(Error::config("comm_range_m", format!("must lie in (2·drones.r_safe_m = {lo}, {MAX_COMM_RANGE_M}] m, got {r}")));
    }
    Ok(())
}

/// Whether a config gets the communication-range rule.
pub fn enabled(cfg: &ScenarioConfig) -> bool {
    cfg.comm_range_m.is_some()
}

/// Whether two planar points are within `range_m` of each other.
#[inline]
pub fn in_range(a: [f64; 2], b: [f64; 2], range_m: f64) -> bool {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) <= range_m * range_m
}

/// Per drone, whether it is reachable from drone `from` in the range graph of `xy` (links of
/// length ≤ `range_m`); O(N²).
pub fn reachable(xy: &[[f64; 2]], range_m: f64, from: usize) -> Vec<bool> {
    let n = xy.len();
    let mut seen = vec![false; n];
    let mut stack = vec![from];
    seen[from] = true;
    while let Some(i) = stack.pop() {
        for j in 0..n {
            if !seen[j] && in_range(xy[i], xy[j], range_m) {
                seen[j] = true;
                stack.push(j);
            }
        }
    }
    seen
}

/// Whether the range graph of the drones with `active` set is connected (true for none). Up to
/// 64 drones a search over bit masks (no allocation), else [`reachable`] over the active ones.
pub fn connected(xy: &[[f64; 2]], active: &[bool], range_m: f64) -> bool {
    let n = xy.len();
    let Some(first) = active.iter().position(|&a| a) else { return true };
    if n > 64 {
        let flying: Vec<[f64; 2]> = xy.iter().zip(active).filter(|(_, &a)| a).map(|(p, _)| *p).collect();
        return reachable(&flying, range_m, 0).iter().all(|&r| r);
    }
    let all: u64 = active.iter().enumerate().filter(|(_, &a)| a).fold(0, |m, (i, _)| m | 1 << i);
    let (mut seen, mut frontier) = (1u64 << first, 1u64 << first);
    while frontier != 0 {
        let i = frontier.trailing_zeros() as usize;
        frontier &= frontier - 1;
        let mut rest = all & !seen;
        while rest != 0 {
            let j = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            if in_range(xy[i], xy[j], range_m) {
                seen |= 1 << j;
                frontier |= 1 << j;
            }
        }
    }
    seen == all
}

/// The communication-range rule: observation blocks and metrics.
#[derive(Debug)]
pub struct CommRangeRules {
    range_m: f64,
    k: usize,
    connected_steps: u64,
    frames_lost: u64,
    steps: u64,
    /// Drone-steps of drones in the mission (frames sent or lost).
    frames: u64,
}

impl CommRangeRules {
    pub fn new(cfg: &ScenarioConfig) -> CommRangeRules {
        CommRangeRules { range_m: cfg.comm_range_m.unwrap_or(f64::INFINITY), k: cfg.observation.n_neighbours, connected_steps: 0, frames: 0, frames_lost: 0, steps: 0 }
    }
}

impl Rules for CommRangeRules {
    fn name(&self) -> &'static str {
        "comm_range"
    }

    fn on_reset(&mut self, _sim: &mut Sim) {
        (self.connected_steps, self.frames_lost, self.steps, self.frames) = (0, 0, 0, 0);
    }

    fn obs_blocks(&self) -> Vec<ObsBlock> {
        vec![
            ObsBlock::new("neighbour_mask", self.k, format!("per neighbour slot, 1 when it holds a drone within comm_range_m = {} m (else its slot is zeros)", self.range_m)),
            ObsBlock::new("in_range", 1, "share of the other drones within comm_range_m"),
        ]
    }

    fn write_obs(&self, f: &ObsFrame<'_>, k: usize, out: &mut [f32]) {
        let sim = f.sim;
        let n = sim.cfg.n_drones;
        let xy = &sim.measured_xy;
        let kk = self.k.min(n.saturating_sub(1));
        crate::with_scratch(kk, (f64::INFINITY, usize::MAX), |order| {
            let found = crate::rules::paper::nearest_others(sim, k, order);
            let order = &order[..found];
            for slot in 0..self.k {
                out[slot] = match order.get(slot) {
                    Some(&(_, j)) if in_range(xy[k], xy[j], self.range_m) => 1.0,
                    _ => 0.0,
                };
            }
        });
        // The other drones in the mission (failed and landed ones have left it).
        let others = (0..n).filter(|&j| j != k && sim.active[j]);
        let (heard, of) = others.fold((0usize, 0usize), |(h, o), j| (h + in_range(xy[k], xy[j], self.range_m) as usize, o + 1));
        out[self.k] = if of > 0 { heard as f32 / of as f32 } else { 0.0 };
    }

    /// Connectivity and lost frames of the drones in the mission (a failed or landed drone
    /// neither relays nor streams).
    fn on_step(&mut self, sim: &Sim, _step: &Advance) {
        self.steps += 1;
        self.connected_steps += connected(&sim.xy, &sim.active, self.range_m) as u64;
        self.frames_lost += sim.bandwidth_kbps.iter().zip(&sim.active).filter(|(&b, &a)| a && b <= 0.0).count() as u64;
        self.frames += sim.active.iter().filter(|&&a| a).count() as u64;
    }

    fn metrics(&self, _sim: &Sim, out: &mut BTreeMap<String, f64>) {
        let frames = self.frames.max(1) as f64;
        out.insert("range_connected_fraction".into(), if self.steps > 0 { self.connected_steps as f64 / self.steps as f64 } else { 1.0 });
        out.insert("frames_lost".into(), self.frames_lost as f64);
        out.insert("frames_lost_fraction".into(), self.frames_lost as f64 / frames);
    }

    fn episode_state_len(&self) -> usize {
        4
    }

    fn save_episode_state(&self, out: &mut Vec<f64>) {
        out.extend([self.connected_steps as f64, self.frames_lost as f64, self.steps as f64, self.frames as f64]);
    }

    fn load_episode_state(&mut self, v: &[f64]) {
        (self.connected_steps, self.frames_lost, self.steps, self.frames) = (v[0] as u64, v[1] as u64, v[2] as u64, v[3] as u64);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::World;

    fn ranged(r: Option<f64>) -> ScenarioConfig {
        let mut c = ScenarioConfig::default();
        c.comm_range_m = r;
        c
    }

    /// The start grid puts drones 1 and 2 √50 ≈ 7.07 m apart, each 5 m from the leader.
    #[test]
    fn out_of_range_neighbours_are_zeros_with_a_mask() {
        let (mut a, mut b) = (World::new(ranged(None)).unwrap(), World::new(ranged(Some(6.0))).unwrap());
        a.reset(Some(2));
        b.reset(Some(2));
        assert_eq!(b.obs_dim(), a.obs_dim() + 4 + 1);
        let (mut oa, mut ob) = (vec![0f32; 3 * a.obs_dim()], vec![0f32; 3 * b.obs_dim()]);
        a.observe_all(&mut oa);
        b.observe_all(&mut ob);
        let nb = a.layout_block("neighbours").unwrap().clone();
        let mask = b.layout_block("neighbour_mask").unwrap().clone();
        let frac = b.layout_block("in_range").unwrap().start;
        let (da, db) = (a.obs_dim(), b.obs_dim());
        // Drone 1: the leader (5 m) in range, drone 2 (7.07 m) not.
        let slots_a = &oa[da + nb.start..da + nb.start + nb.len];
        let slots_b = &ob[db + nb.start..db + nb.start + nb.len];
        assert_eq!(&slots_b[0..6], &slots_a[0..6], "the leader is seen");
        assert_eq!(slots_a[6], 1.0);
        assert!(slots_b[6..12].iter().all(|&v| v == 0.0), "drone 2 is out of range: {:?}", &slots_b[6..12]);
        assert_eq!(&ob[db + mask.start..db + mask.start + 4], &[1.0, 0.0, 0.0, 0.0]);
        assert_eq!(ob[db + frac], 0.5);
        // The leader hears both.
        assert_eq!(&ob[mask.start..mask.start + 4], &[1.0, 1.0, 0.0, 0.0]);
        assert_eq!(ob[frac], 1.0);
        // Everything else is the paper's observation.
        assert_eq!(&ob[..nb.start], &oa[..nb.start]);
        assert_eq!(&ob[nb.start + nb.len..mask.start], &oa[nb.start + nb.len..da]);
    }

    #[test]
    fn the_range_graph_and_lost_frames_are_measured() {
        let mut w = World::new(ranged(Some(6.0))).unwrap();
        w.reset(Some(1));
        // Drone 2 flies south away from the others: the graph breaks after a while.
        let a = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, -1.0, 0.0]];
        for _ in 0..40 {
            w.step(&a).unwrap();
        }
        let m = w.metrics().extra;
        let f = m["range_connected_fraction"];
        assert!(f > 0.0 && f < 1.0, "{f}");
        assert_eq!(m["frames_lost"], 0.0, "the uniform grid has b ≥ b_min everywhere");
        let blob = w.snapshot(b"");
        let mut copy = World::new(ranged(Some(6.0))).unwrap();
        copy.restore(&blob).unwrap();
        for _ in 0..10 {
            w.step(&a).unwrap();
            copy.step(&a).unwrap();
        }
        assert_eq!(copy.metrics().extra, w.metrics().extra);
    }

    /// A failed drone leaves the range terms: unfilled neighbour slots are zeros, the share in
    /// range counts the drones still flying, and so do the metrics.
    #[test]
    fn failed_drones_leave_the_range_terms() {
        let mut c = ranged(Some(30.0));
        c.failures.schedule = vec![crate::config::FailureEvent { agent: 2, time_s: 0.5 }];
        let mut w = World::new(c).unwrap();
        w.reset(Some(1));
        let mut obs = vec![0f32; 3 * w.obs_dim()];
        for _ in 0..10 {
            w.step(&[[0.0, 0.0, 0.0]; 3]).unwrap();
            w.observe_all(&mut obs);
        }
        let (d, mask, frac) = (w.obs_dim(), w.layout_block("neighbour_mask").unwrap().clone(), w.layout_block("in_range").unwrap().start);
        // Drone 0 hears drone 1 only, the one other drone flying.
        assert_eq!(&obs[mask.start..mask.start + 4], &[1.0, 0.0, 0.0, 0.0]);
        assert_eq!(obs[frac], 1.0);
        assert_eq!(obs[d + frac], 1.0);
        let m = w.metrics().extra;
        assert_eq!(m["range_connected_fraction"], 1.0);
        assert_eq!(m["frames_lost"], 0.0);
    }

    #[test]
    fn reachability_relays_over_links() {
        let xy = [[0.0, 0.0], [5.0, 0.0], [10.0, 0.0], [30.0, 0.0]];
        assert_eq!(reachable(&xy, 6.0, 0), vec![true, true, true, false]);
        assert_eq!(reachable(&xy, 20.0, 0), vec![true; 4]);
        assert!(!connected(&xy, &[true; 4], 6.0));
        assert!(connected(&xy, &[true, true, true, false], 6.0), "the far drone is out of the mission");
        assert!(!connected(&xy, &[true, false, true, false], 6.0), "without the relay");
        assert!(connected(&xy, &[false; 4], 6.0));
    }

    /// The bit-mask search agrees with the search over lists, for random swarms and masks on
    /// both sides of 64 drones.
    #[test]
    fn connected_matches_reachable() {
        let mut rng = crate::rng::SimRng::seed_from_u64(4);
        for case in 0..400 {
            let n = [1, 2, 5, 20, 64, 65, 90][case % 7];
            let xy: Vec<[f64; 2]> = (0..n).map(|_| [rng.uniform_in(0.0, 60.0), rng.uniform_in(0.0, 60.0)]).collect();
            let active: Vec<bool> = (0..n).map(|_| rng.uniform() < 0.8).collect();
            let flying: Vec<[f64; 2]> = xy.iter().zip(&active).filter(|(_, &a)| a).map(|(p, _)| *p).collect();
            let want = flying.is_empty() || reachable(&flying, 12.0, 0).iter().all(|&r| r);
            assert_eq!(connected(&xy, &active, 12.0), want, "case {case}");
        }
    }

    #[test]
    fn bad_ranges_are_named() {
        for r in ["4", "-1", "1e9"] {
            let e = ScenarioConfig::from_json_str(&format!(r#"{{"comm_range_m": {r}}}"#)).unwrap_err();
            assert!(matches!(e, Error::Config { ref field, .. } if field == "comm_range_m"), "{r}: {e}");
        }
        ScenarioConfig::from_json_str(r#"{"comm_range_m": 4.5}"#).unwrap();
    }
}
