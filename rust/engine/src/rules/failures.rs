//! Drone failures (`[failures]`), on when the section has a schedule or a hazard rate.
//!
//! A failed drone stops where it is and leaves the mission: it no longer moves, covers, counts
//! in the reward's pair and altitude terms, the overlap graph, the separation count, the
//! neighbour blocks or the frontier ownership (see [`crate::sim::Sim::set_active`]). If the
//! leader fails, the leader's role (its input bounds (6), the `role` flag) passes to the
//! lowest-index drone still flying. The episode ends (`terminated`) when no drone is left.
//!
//! **When.** A scheduled failure `{agent, time_s}` takes the drone out before the first step that
//! starts at or after `time_s` (step ⌈time_s / T_s⌉). With a hazard rate λ per drone and flight
//! hour each drone also fails after an exponential time T_i = −ln(1 − U_i)·3600/λ s, U_i uniform,
//! drawn at reset from the episode's RNG (one draw per drone, so the episode seed fixes them all;
//! a constant hazard is the usual first model of component failures, e.g. MIL-HDBK-217F's
//! constant failure rates); the earlier of the two times wins.
//!
//! **Observation.** One block, `fleet`: own in-mission flag and the fraction of the fleet flying.
//! **Metrics.** `drones_failed` and `drones_active` at the end. A failure is imposed on the
//! policy, so it is not a `drones_lost` (the score's "a drone lost" means a loss the policy
//! caused, as a battery run dry away from home would be).

use std::collections::BTreeMap;

use crate::config::{finite, ScenarioConfig};
use crate::error::{Error, Result};
use crate::scenario::{ObsBlock, ObsFrame, Rules};
use crate::sim::Sim;

/// Largest hazard rate, per drone-hour (one failure a second).
pub const MAX_HAZARD_PER_HOUR: f64 = 3600.0;

/// Checks the `[failures]` section; errors name the field.
pub fn validate(cfg: &ScenarioConfig) -> Result<()> {
    let f = &cfg.failures;
    let horizon_s = cfg.max_cycles as f64 * cfg.dt_s;
    let mut seen = vec![false; cfg.n_drones];
    for (i, e) in f.schedule.iter().enumerate() {
        if e.agent >= cfg.n_drones {
            return Err(Error::config(format!("failures.schedule[{i}].agent"), format!("must be a drone index in [0, {}), got {}", cfg.n_drones, e.agent)));
        }
        if std::mem::replace(&mut seen[e.agent], true) {
            return Err(Error::config(format!("failures.schedule[{i}].agent"), format!("drone {} is scheduled to fail twice", e.agent)));
        }
        let field = format!("failures.schedule[{i}].time_s");
        finite(&field, e.time_s)?;
        if !(0.0..=horizon_s).contains(&e.time_s) {
            return Err(Error::config(field, format!("must lie within the mission [0, max_cycles·dt_s = {horizon_s}] s, got {}", e.time_s)));
        }
    }
    finite("failures.hazard_per_hour", f.hazard_per_hour)?;
    if !(0.0..=MAX_HAZARD_PER_HOUR).contains(&f.hazard_per_hour) {
        return Err(Error::config("failures.hazard_per_hour", format!("must lie in [0, {MAX_HAZARD_PER_HOUR}] per drone-hour, got {}", f.hazard_per_hour)));
    }
    Ok(())
}

/// Whether a config gets the failures rule.
pub fn enabled(cfg: &ScenarioConfig) -> bool {
    !cfg.failures.is_off()
}

/// The first step whose start time t = k·T_s is at or after `time_s` (a hair of tolerance so
/// that 300 s at 0.1 s is step 3000 despite rounding).
fn step_at(time_s: f64, dt_s: f64) -> u64 {
    let k = (time_s / dt_s - 1e-9).ceil();
    if k <= 0.0 { 0 } else if k >= u64::MAX as f64 { u64::MAX } else { k as u64 }
}

/// The failures rule.
#[derive(Debug)]
pub struct FailureRules {
    /// Per drone, the scheduled failure step (`u64::MAX`: none).
    scheduled: Vec<u64>,
    hazard_per_hour: f64,
    /// This episode's failure step per drone (the schedule and the hazard draw).
    fail_step: Vec<u64>,
    /// Per drone, whether it has failed this episode.
    failed: Vec<bool>,
}

impl FailureRules {
    pub fn new(cfg: &ScenarioConfig) -> FailureRules {
        let n = cfg.n_drones;
        let mut scheduled = vec![u64::MAX; n];
        for e in &cfg.failures.schedule {
            scheduled[e.agent] = step_at(e.time_s, cfg.dt_s);
        }
        FailureRules { fail_step: scheduled.clone(), scheduled, hazard_per_hour: cfg.failures.hazard_per_hour, failed: vec![false; n] }
    }

    /// This episode's failure step of every drone.
    pub fn fail_steps(&self) -> &[u64] {
        &self.fail_step
    }
}

impl Rules for FailureRules {
    fn name(&self) -> &'static str {
        "failures"
    }

    fn on_reset(&mut self, sim: &mut Sim) {
        self.failed.fill(false);
        self.fail_step.copy_from_slice(&self.scheduled);
        if self.hazard_per_hour > 0.0 {
            let dt = sim.cfg.dt_s;
            for k in 0..self.fail_step.len() {
                let life_s = -(1.0 - sim.rng.uniform()).ln() * 3600.0 / self.hazard_per_hour;
                self.fail_step[k] = self.fail_step[k].min(step_at(life_s, dt));
            }
        }
    }

    fn before_step(&mut self, sim: &mut Sim) {
        let now = sim.step_count;
        for k in 0..self.fail_step.len() {
            if !self.failed[k] && self.fail_step[k] <= now && sim.is_active(k) {
                self.failed[k] = true;
                sim.set_active(k, false);
            }
        }
    }

    fn terminated(&self, sim: &Sim) -> bool {
        sim.n_active() == 0
    }

    fn obs_blocks(&self) -> Vec<ObsBlock> {
        vec![ObsBlock::new("fleet", 2, "1 while this drone is in the mission (0 once it failed or left), fraction of the fleet in the mission")]
    }

    fn write_obs(&self, f: &ObsFrame<'_>, k: usize, out: &mut [f32]) {
        let sim = f.sim;
        out[0] = if sim.is_active(k) { 1.0 } else { 0.0 };
        out[1] = (sim.n_active() as f64 / sim.cfg.n_drones as f64) as f32;
    }

    fn metrics(&self, sim: &Sim, out: &mut BTreeMap<String, f64>) {
        let failed = self.failed.iter().filter(|&&f| f).count() as f64;
        out.insert("drones_failed".into(), failed);
        out.insert("drones_active".into(), sim.n_active() as f64);
    }

    fn episode_state_len(&self) -> usize {
        self.failed.len()
    }

    fn save_episode_state(&self, out: &mut Vec<f64>) {
        out.extend(self.failed.iter().map(|&f| f as u8 as f64));
    }

    fn load_episode_state(&mut self, values: &[f64]) {
        for (f, v) in self.failed.iter_mut().zip(values) {
            *f = *v != 0.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{FailureEvent, FailuresConfig};
    use crate::world::World;

    fn cfg(n: usize, schedule: &[(usize, f64)], hazard: f64) -> ScenarioConfig {
        let mut c = ScenarioConfig { n_drones: n, max_cycles: 2000, ..Default::default() };
        c.coverage.cell_m = 0.5;
        c.failures = FailuresConfig { schedule: schedule.iter().map(|&(agent, time_s)| FailureEvent { agent, time_s }).collect(), hazard_per_hour: hazard };
        c
    }

    #[test]
    fn off_by_default_and_the_paper_is_unchanged() {
        let w = World::new(ScenarioConfig::default()).unwrap();
        assert!(!w.rule_names().contains(&"failures"));
    }

    #[test]
    fn a_scheduled_failure_stops_the_drone_and_removes_its_terms() {
        let mut w = World::new(cfg(3, &[(1, 1.0)], 0.0)).unwrap();
        w.reset(Some(1));
        let a = [[0.5, -0.5, 0.0]; 3];
        for _ in 0..10 {
            w.step(&a).unwrap();
            assert!(w.sim.is_active(1));
        }
        w.step(&a).unwrap(); // the step that starts at t = 1 s
        assert!(!w.sim.is_active(1));
        let p = w.states()[1];
        for _ in 0..20 {
            w.step(&a).unwrap();
        }
        assert_eq!(w.states()[1], p, "a failed drone stops");
        assert_eq!(w.velocities()[1], [0.0; 3]);
        assert_eq!(w.geometry().max_overlap[1], 0.0);
        assert_eq!(w.agent_terms(1).0, 0.0);
        let m = w.metrics();
        assert_eq!(m.extra["drones_failed"], 1.0);
        assert!(!m.extra.contains_key("drones_lost"));
        assert_eq!(m.extra["drones_active"], 2.0);
        let mut obs = vec![0f32; 3 * w.obs_dim()];
        w.observe_all(&mut obs);
        let b = w.layout_block("fleet").unwrap().start;
        let d = w.obs_dim();
        assert_eq!((obs[b], obs[d + b], obs[b + 1]), (1.0, 0.0, 2.0 / 3.0));
    }

    #[test]
    fn the_leader_role_passes_on_and_the_last_failure_ends_the_episode() {
        let mut w = World::new(cfg(2, &[(0, 0.5), (1, 1.0)], 0.0)).unwrap();
        w.reset(Some(2));
        assert_eq!(w.u_max()[1][0], 1.0);
        for _ in 0..6 {
            w.step(&[[1.0, 0.0, 0.0]; 2]).unwrap();
        }
        assert_eq!(w.sim.leader(), 1);
        assert_eq!(w.u_max()[1][0], 0.7, "the new leader has the leader's bound");
        let mut obs = vec![0f32; 2 * w.obs_dim()];
        w.observe_all(&mut obs);
        assert_eq!(obs[w.obs_dim() + 3], 1.0, "role flag");
        let mut ended = false;
        for _ in 0..10 {
            ended |= w.step(&[[1.0, 0.0, 0.0]; 2]).unwrap().terminated;
            if ended {
                break;
            }
        }
        assert!(ended);
        assert_eq!(w.metrics().extra["drones_failed"], 2.0);
    }

    /// The step in which the leader fails was chosen under the old roles: the new leader flies
    /// it at its follower bound, and at the leader's bound from the next step on.
    #[test]
    fn a_role_that_passes_in_a_step_applies_from_the_next() {
        let mut w = World::new(cfg(2, &[(0, 0.5)], 0.0)).unwrap();
        w.reset(Some(2));
        let a = [[1.0, 0.0, 0.0]; 2];
        for _ in 0..5 {
            w.step(&a).unwrap();
        }
        let x = w.states()[1][0];
        w.step(&a).unwrap(); // the step that starts at t = 0.5 s: drone 0 fails in it
        assert_eq!(w.sim.leader(), 1);
        assert!((w.states()[1][0] - x - 0.1 * 1.0).abs() < 1e-12, "follower bound in the step of the handover");
        let x = w.states()[1][0];
        w.step(&a).unwrap();
        assert!((w.states()[1][0] - x - 0.1 * 0.7).abs() < 1e-12, "leader bound after it");
    }

    #[test]
    fn hazard_failures_follow_the_seed() {
        let run = |seed| {
            let mut w = World::new(cfg(6, &[], 120.0)).unwrap();
            w.reset(Some(seed));
            for _ in 0..300 {
                if w.step(&[[0.3, -0.3, 0.0]; 6]).unwrap().terminated {
                    break;
                }
            }
            (w.sim.active.clone(), w.states().to_vec())
        };
        let (a, b) = (run(3), run(3));
        assert_eq!(a, b);
        // λ = 1/30 s⁻¹ over 30 s: a drone fails with probability 1 − e⁻¹.
        assert!(a.0.iter().filter(|&&x| !x).count() >= 1, "{:?}", a.0);
        assert_ne!(run(3).0, run(4).0);
    }

    #[test]
    fn a_snapshot_keeps_the_failures() {
        let c = cfg(4, &[(2, 0.3)], 200.0);
        let mut w = World::new(c.clone()).unwrap();
        w.reset(Some(5));
        let a = [[0.2, -0.4, 0.1]; 4];
        for _ in 0..20 {
            w.step(&a).unwrap();
        }
        let blob = w.snapshot(b"");
        let mut copy = World::new(c).unwrap();
        copy.restore(&blob).unwrap();
        for _ in 0..200 {
            w.step(&a).unwrap();
            copy.step(&a).unwrap();
        }
        assert_eq!(copy.states(), w.states());
        assert_eq!(copy.sim.active, w.sim.active);
        assert_eq!(copy.metrics(), w.metrics());
    }

    #[test]
    fn bad_fields_are_named() {
        let field = |json: &str| match ScenarioConfig::from_json_str(json) {
            Err(Error::Config { field, .. }) => field,
            other => panic!("{json}: {other:?}"),
        };
        assert_eq!(field(r#"{"failures": {"schedule": [{"agent": 3, "time_s": 1}]}}"#), "failures.schedule[0].agent");
        assert_eq!(field(r#"{"failures": {"schedule": [{"agent": 1, "time_s": 1}, {"agent": 1, "time_s": 2}]}}"#), "failures.schedule[1].agent");
        assert_eq!(field(r#"{"failures": {"schedule": [{"agent": 1, "time_s": -1}]}}"#), "failures.schedule[0].time_s");
        assert_eq!(field(r#"{"max_cycles": 100, "failures": {"schedule": [{"agent": 1, "time_s": 11}]}}"#), "failures.schedule[0].time_s");
        assert_eq!(field(r#"{"failures": {"hazard_per_hour": -1}}"#), "failures.hazard_per_hour");
        let e = ScenarioConfig::from_json_str(r#"{"failures": {"schedule": [{"agent": 1}]}}"#).unwrap_err().to_string();
        assert!(e.contains("failures") && e.contains("time_s"), "{e}");
    }
}
