//! Batteries (`[battery]`), on when `battery.capacity_wh > 0`.
//!
//! **Power.** A flying drone draws, with V its horizontal speed and v_z its climb rate (the
//! velocity it flew in the step, so a wind rule's drift counts as airspeed-free ground speed),
//!
//! P(V, v_z) = P0·(1 + 3V²/U_tip²) + P_i·(√(1 + V⁴/(4v0⁴)) − V²/(2v0²))^½ + ½·d0·ρ·s·A·V³
//!             + m·g·max(v_z, 0),
//!
//! the rotary-wing model of Zeng, Xu & Zhang, "Energy Minimization for Wireless Communication
//! With Rotary-Wing UAV", IEEE Trans. Wireless Commun. 18(4), 2019, eq. (12) (blade profile,
//! induced and parasite power), plus the potential-energy rate of climbing (descending recovers
//! nothing). Defaults are that paper's Table I: hover power P0 + P_i = 168.5 W. A step of T_s
//! takes P·T_s/3600 Wh from the drone's charge.
//!
//! **Leaving the mission.** Before every step: a flying drone whose charge is below
//! `reserve_fraction·capacity_wh` and that is within `home_radius_m` (horizontally) of its launch
//! point (its start position) lands: it leaves the mission as a return home. A drone whose charge
//! reached 0 farther than that from home is lost (`drones_lost`, the score's penalty); at home it
//! lands. Either way the next spare launches. A drone below the reserve is *returning*: it no
//! longer leads (the leader's role, its bounds (6) and `role` flag, passes to the lowest-index
//! drone in the mission that is not returning, if any).
//!
//! **Spares.** With `spares = S` the last S drone slots start on the ground, out of the mission,
//! at their start positions; when a drone leaves the mission (lands, is lost, or another rule
//! takes it out), the lowest-index spare still on the ground launches with a full charge from its
//! start position, as soon as no drone in the mission can come within d_safe = 2·R_safe of that
//! point during the step (d_safe plus one step at its horizontal bound; until then the spare is
//! owed and waits). The episode ends (`terminated`) when no drone flies and none is left.
//!
//! **Observation.** One block, `battery`: state of charge, below-reserve flag, distance home over
//! the area's diagonal, fraction of the spares still on the ground. **Metrics.** `energy_used_wh`,
//! `returns_home`, `drones_lost`, `spares_launched`, `drones_active`.

use std::collections::BTreeMap;

use crate::config::{within, BatteryConfig, ScenarioConfig};
use crate::error::{Error, Result};
use crate::scenario::{ObsBlock, ObsFrame, Rules};
use crate::sim::{Advance, Sim};

/// Gravitational acceleration of the climb term, m/s².
pub const G_MPS2: f64 = 9.81;
/// Largest capacity, Wh (far beyond any drone battery; keeps the charge arithmetic exact enough).
pub const MAX_CAPACITY_WH: f64 = 1.0e6;
/// Largest reserve fraction (a reserve of the whole battery would land every drone at once).
pub const MAX_RESERVE_FRACTION: f64 = 0.9;

/// Checks the `[battery]` section (always, so a bad field is an error even while the rule is
/// off); errors name the field.
pub fn validate(cfg: &ScenarioConfig) -> Result<()> {
    let b = &cfg.battery;
    within("battery.capacity_wh", b.capacity_wh, 0.0, MAX_CAPACITY_WH)?;
    within("battery.reserve_fraction", b.reserve_fraction, 0.0, MAX_RESERVE_FRACTION)?;
    positive_within("battery.home_radius_m", b.home_radius_m, 1.0e4)?;
    if b.spares > 0 && !b.is_on() {
        return Err(Error::config("battery.spares", "spares need batteries: set battery.capacity_wh > 0"));
    }
    if b.spares >= cfg.n_drones {
        return Err(Error::config("battery.spares", format!("must leave at least one of the {} drones flying at the start, got {}", cfg.n_drones, b.spares)));
    }
    positive_within("battery.mass_kg", b.mass_kg, 1.0e3)?;
    within("battery.p0_w", b.p0_w, 0.0, 1.0e6)?;
    within("battery.pi_w", b.pi_w, 0.0, 1.0e6)?;
    if b.p0_w + b.pi_w <= 0.0 {
        return Err(Error::config("battery.p0_w", "the hover power p0_w + pi_w must be > 0"));
    }
    positive_within("battery.u_tip_mps", b.u_tip_mps, 1.0e3)?;
    positive_within("battery.v0_mps", b.v0_mps, 1.0e3)?;
    within("battery.d0", b.d0, 0.0, 10.0)?;
    positive_within("battery.rho_kg_m3", b.rho_kg_m3, 10.0)?;
    within("battery.solidity", b.solidity, 0.0, 1.0)?;
    positive_within("battery.disc_area_m2", b.disc_area_m2, 1.0e3)
}

/// `v` finite, > 0 and at most `hi`.
fn positive_within(field: &str, v: f64, hi: f64) -> Result<()> {
    within(field, v, 0.0, hi)?;
    if v > 0.0 { Ok(()) } else { Err(Error::config(field, format!("must be > 0, got {v}"))) }
}

/// Whether a config gets the battery rule.
pub fn enabled(cfg: &ScenarioConfig) -> bool {
    cfg.battery.is_on()
}

/// The electrical power of a drone flying at horizontal speed `v_mps` and climb rate `vz_mps`,
/// watts: Zeng et al. 2019 eq. (12) plus m·g·max(v_z, 0).
pub fn power_w(b: &BatteryConfig, v_mps: f64, vz_mps: f64) -> f64 {
    let v2 = v_mps * v_mps;
    let v0_2 = b.v0_mps * b.v0_mps;
    let blade = b.p0_w * (1.0 + 3.0 * v2 / (b.u_tip_mps * b.u_tip_mps));
    // √(1 + V⁴/(4v0⁴)) − V²/(2v0²) > 0 for every V; the max guards rounding at huge V.
    let induced = b.pi_w * ((1.0 + v2 * v2 / (4.0 * v0_2 * v0_2)).sqrt() - v2 / (2.0 * v0_2)).max(0.0).sqrt();
    let parasite = 0.5 * b.d0 * b.rho_kg_m3 * b.solidity * b.disc_area_m2 * v2 * v_mps;
    blade + induced + parasite + b.mass_kg * G_MPS2 * vz_mps.max(0.0)
}

/// Where a drone is in its battery's life.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// A spare waiting on the ground.
    Ground,
    Flying,
    /// Landed at its launch point (a return home).
    Home,
    /// Ran dry away from home.
    Lost,
    /// Taken out of the mission by another rule (e.g. a failure).
    Out,
}

impl Phase {
    fn code(self) -> f64 {
        self as u8 as f64
    }

    fn from_code(v: f64) -> Phase {
        match v as i64 {
            0 => Phase::Ground,
            1 => Phase::Flying,
            2 => Phase::Home,
            3 => Phase::Lost,
            _ => Phase::Out,
        }
    }
}

/// The battery rule.
#[derive(Debug)]
pub struct BatteryRules {
    cfg: BatteryConfig,
    dt_s: f64,
    /// Per drone, its launch point (start position, x, y), metres.
    home_xy: Vec<[f64; 2]>,
    /// Per drone, the energy left, Wh.
    charge_wh: Vec<f64>,
    phase: Vec<Phase>,
    /// Per drone, whether it is below the reserve (the core's returning flag, set after each
    /// step's drain; kept here for snapshots).
    returning: Vec<bool>,
    /// Spares owed (drones that left while the next spare's launch point was not clear).
    owed: usize,
    /// Energy drawn by all drones this episode, Wh.
    energy_used_wh: f64,
    /// The area's diagonal (distance-home normaliser), metres.
    diag_m: f64,
}

impl BatteryRules {
    pub fn new(cfg: &ScenarioConfig) -> BatteryRules {
        let n = cfg.n_drones;
        let [w, h] = crate::map::validate::bounds(&cfg.area);
        BatteryRules {
            cfg: cfg.battery.clone(),
            dt_s: cfg.dt_s,
            home_xy: vec![[0.0; 2]; n],
            charge_wh: vec![cfg.battery.capacity_wh; n],
            phase: vec![Phase::Flying; n],
            returning: vec![false; n],
            owed: 0,
            energy_used_wh: 0.0,
            diag_m: w.hypot(h),
        }
    }

    /// Per drone, the energy left, Wh.
    pub fn charge_wh(&self) -> &[f64] {
        &self.charge_wh
    }

    /// Per drone, its phase.
    pub fn phases(&self) -> &[Phase] {
        &self.phase
    }

    fn reserve_wh(&self) -> f64 {
        self.cfg.reserve_fraction * self.cfg.capacity_wh
    }

    fn distance_home_m(&self, sim: &Sim, k: usize) -> f64 {
        let (p, h) = (sim.states[k], self.home_xy[k]);
        (p[0] - h[0]).hypot(p[1] - h[1])
    }

    fn count(&self, ph: Phase) -> usize {
        self.phase.iter().filter(|&&p| p == ph).count()
    }

    /// Takes drone `k` out of the mission in phase `ph`; a spare is owed.
    fn leave(&mut self, sim: &mut Sim, k: usize, ph: Phase) {
        self.phase[k] = ph;
        self.returning[k] = false;
        sim.set_active(k, false);
        self.owed += 1;
    }

    /// Launches the owed spares, lowest index first, each once no drone in the mission can come
    /// within d_safe = 2·R_safe of its launch point during this step (d_safe plus one step at
    /// the drone's horizontal bound: the step's actions were chosen before the spare was in the
    /// mission, so no controller could have given way to it yet).
    fn launch_owed(&mut self, sim: &mut Sim) {
        let d_safe = 2.0 * sim.cfg.drones.r_safe_m;
        let dt = sim.cfg.dt_s;
        while self.owed > 0 {
            let Some(s) = self.phase.iter().position(|&p| p == Phase::Ground) else {
                self.owed = 0;
                return;
            };
            let h = self.home_xy[s];
            let clear = (0..self.phase.len()).all(|j| {
                let reach = dt * sim.u_max[j][0].hypot(sim.u_max[j][1]);
                !sim.is_active(j) || (sim.states[j][0] - h[0]).hypot(sim.states[j][1] - h[1]) >= d_safe + reach
            });
            if !clear {
                return;
            }
            self.phase[s] = Phase::Flying;
            self.charge_wh[s] = self.cfg.capacity_wh;
            self.owed -= 1;
            sim.set_active(s, true);
        }
    }
}

impl Rules for BatteryRules {
    fn name(&self) -> &'static str {
        "battery"
    }

    fn launch_points(&self) -> Option<&[[f64; 2]]> {
        Some(&self.home_xy)
    }

    fn on_spawn(&mut self, _sim: &Sim, starts: &[[f64; 2]], active: &mut [bool]) {
        let n = self.phase.len();
        self.home_xy.copy_from_slice(starts);
        self.charge_wh.fill(self.cfg.capacity_wh);
        self.returning.fill(false);
        self.owed = 0;
        self.energy_used_wh = 0.0;
        for k in 0..n {
            let spare = k >= n - self.cfg.spares;
            self.phase[k] = if spare { Phase::Ground } else { Phase::Flying };
            active[k] &= !spare;
        }
    }

    fn before_step(&mut self, sim: &mut Sim) {
        let reserve = self.reserve_wh();
        for k in 0..self.phase.len() {
            if self.phase[k] != Phase::Flying {
                continue;
            }
            if !sim.is_active(k) {
                self.leave(sim, k, Phase::Out);
                continue;
            }
            let charge = self.charge_wh[k];
            if charge > 0.0 && charge >= reserve {
                continue;
            }
            let home = self.distance_home_m(sim, k) <= self.cfg.home_radius_m;
            if charge <= 0.0 {
                self.leave(sim, k, if home { Phase::Home } else { Phase::Lost });
            } else if home {
                self.leave(sim, k, Phase::Home);
            }
        }
        self.launch_owed(sim);
    }

    fn on_restore(&mut self, sim: &mut Sim) {
        for k in 0..self.phase.len() {
            let ret = self.phase[k] == Phase::Flying && sim.is_active(k) && self.returning[k];
            sim.set_returning(k, ret);
        }
    }

    fn on_step(&mut self, sim: &Sim, _step: &Advance) {
        for k in 0..self.phase.len() {
            if self.phase[k] != Phase::Flying || !sim.is_active(k) {
                continue;
            }
            let v = sim.velocities[k];
            let e_wh = power_w(&self.cfg, v[0].hypot(v[1]), v[2]) * self.dt_s / 3600.0;
            let drawn = e_wh.min(self.charge_wh[k]);
            self.charge_wh[k] -= drawn;
            self.energy_used_wh += drawn;
        }
    }

    fn after_step(&mut self, sim: &mut Sim) {
        let reserve = self.reserve_wh();
        for k in 0..self.phase.len() {
            if self.phase[k] == Phase::Flying && sim.is_active(k) {
                self.returning[k] = self.charge_wh[k] < reserve;
                sim.set_returning(k, self.returning[k]);
            }
        }
    }

    fn terminated(&self, sim: &Sim) -> bool {
        sim.n_active() == 0
    }

    fn obs_blocks(&self) -> Vec<ObsBlock> {
        vec![ObsBlock::new(
            "battery",
            4,
            "state of charge (energy left / battery.capacity_wh), 1 while below the reserve, distance to the launch point / the area's diagonal, fraction of the spares still on the ground",
        )]
    }

    fn write_obs(&self, f: &ObsFrame<'_>, k: usize, out: &mut [f32]) {
        let c = self.charge_wh[k];
        out[0] = (c / self.cfg.capacity_wh).clamp(0.0, 1.0) as f32;
        out[1] = if c < self.reserve_wh() { 1.0 } else { 0.0 };
        let (p, h) = (f.sim.measured_xy[k], self.home_xy[k]);
        out[2] = ((p[0] - h[0]).hypot(p[1] - h[1]) / self.diag_m).clamp(0.0, 1.0) as f32;
        out[3] = if self.cfg.spares == 0 { 0.0 } else { (self.count(Phase::Ground) as f64 / self.cfg.spares as f64) as f32 };
    }

    fn metrics(&self, sim: &Sim, out: &mut BTreeMap<String, f64>) {
        out.insert("energy_used_wh".into(), self.energy_used_wh);
        out.insert("returns_home".into(), self.count(Phase::Home) as f64);
        out.insert("drones_lost".into(), self.count(Phase::Lost) as f64);
        out.insert("spares_launched".into(), self.cfg.spares.saturating_sub(self.count(Phase::Ground)) as f64);
        out.insert("drones_active".into(), sim.n_active() as f64);
    }

    fn episode_state_len(&self) -> usize {
        3 * self.phase.len() + 2
    }

    fn save_episode_state(&self, out: &mut Vec<f64>) {
        out.extend_from_slice(&self.charge_wh);
        out.extend(self.phase.iter().map(|p| p.code()));
        out.extend(self.returning.iter().map(|&r| r as u8 as f64));
        out.push(self.energy_used_wh);
        out.push(self.owed as f64);
    }

    fn load_episode_state(&mut self, values: &[f64]) {
        let n = self.phase.len();
        for k in 0..n {
            self.charge_wh[k] = values[k].clamp(0.0, self.cfg.capacity_wh);
            self.phase[k] = Phase::from_code(values[n + k]);
            self.returning[k] = values[2 * n + k] != 0.0;
        }
        self.energy_used_wh = values[3 * n].max(0.0);
        self.owed = values[3 * n + 1].clamp(0.0, n as f64) as usize;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::World;

    fn cfg(n: usize, capacity_wh: f64, reserve: f64, spares: usize) -> ScenarioConfig {
        let mut c = ScenarioConfig { n_drones: n, max_cycles: 2000, ..Default::default() };
        c.coverage.cell_m = 0.5;
        c.battery.capacity_wh = capacity_wh;
        c.battery.reserve_fraction = reserve;
        c.battery.spares = spares;
        c
    }

    /// The battery rule's state of `w`, read through its snapshot state: (charge, phases).
    fn battery_state(w: &World) -> (Vec<f64>, Vec<Phase>) {
        let r = w.rules.iter().find(|r| r.name() == "battery").expect("battery rule");
        let mut v = Vec::new();
        r.save_episode_state(&mut v);
        let n = w.n_drones();
        (v[..n].to_vec(), v[n..2 * n].iter().map(|&c| Phase::from_code(c)).collect())
    }

    #[test]
    fn the_power_model_is_zeng_eq_12_plus_the_climb_term() {
        let b = BatteryConfig::default();
        // Hover: P0 + P_i.
        assert!((power_w(&b, 0.0, 0.0) - 168.4842).abs() < 1e-9);
        // V = 10 m/s by hand: blade 79.8563·(1 + 300/14400) = 81.5200; induced
        // 88.6279·(√(1 + 10⁴/(4·4.03⁴)) − 100/(2·4.03²))^½ = 88.6279·(3.23699 − 3.07865)^½ = 35.267;
        // parasite ½·0.6·1.225·0.05·0.503·10³ = 9.2424; sum 126.029.
        assert!((power_w(&b, 10.0, 0.0) - 126.029074).abs() < 1e-5);
        assert!((power_w(&b, 1.0, 0.0) - 167.156468).abs() < 1e-5);
        assert!((power_w(&b, 20.0, 0.0) - 178.295836).abs() < 1e-5);
        // Climbing at 1 m/s adds m·g = 20 N · 1 m/s; descending adds nothing.
        assert!((power_w(&b, 0.0, 1.0) - 188.4842).abs() < 1e-9);
        assert_eq!(power_w(&b, 0.0, -1.0), power_w(&b, 0.0, 0.0));
        assert!(power_w(&b, 1.0e3, 0.0).is_finite());
    }

    #[test]
    fn off_by_default_and_the_paper_is_unchanged() {
        let w = World::new(ScenarioConfig::default()).unwrap();
        assert!(!w.rule_names().contains(&"battery"));
        assert!(w.layout_block("battery").is_none());
    }

    #[test]
    fn hovering_drains_the_hover_energy() {
        let mut w = World::new(cfg(3, 10.0, 0.1, 0)).unwrap();
        w.reset(Some(1));
        for _ in 0..100 {
            w.step(&[[0.0; 3]; 3]).unwrap();
        }
        // 10 s at 168.4842 W per drone.
        let e = 3.0 * 168.4842 * 10.0 / 3600.0;
        assert!((w.metrics().extra["energy_used_wh"] - e).abs() < 1e-9);
        assert!(battery_state(&w).0.iter().all(|&c| (c - (10.0 - e / 3.0)).abs() < 1e-9));
        let mut obs = vec![0f32; 3 * w.obs_dim()];
        w.observe_all(&mut obs);
        let b = w.layout_block("battery").unwrap().start;
        assert!((obs[b] as f64 - (1.0 - e / 30.0)).abs() < 1e-6);
        assert_eq!((obs[b + 1], obs[b + 2], obs[b + 3]), (0.0, 0.0, 0.0));
    }

    #[test]
    fn a_drone_run_dry_away_from_home_is_lost() {
        // 0.3 Wh last 6.4 s: drone 1 flies 6 m away at 1 m/s and is below the reserve away
        // from home, so it flies on until it is empty.
        let mut w = World::new(cfg(3, 0.3, 0.1, 0)).unwrap();
        w.reset(Some(2));
        let a = [[0.0; 3], [1.0, 0.0, 0.0], [0.0; 3]];
        let mut left = None;
        for t in 0..200 {
            let ended = w.step(&a).unwrap().terminated;
            if left.is_none() && !w.sim.is_active(1) {
                left = Some(t);
            }
            if ended {
                break;
            }
        }
        assert!(left.is_some_and(|t| (60..70).contains(&t)), "{left:?}");
        let m = w.metrics();
        assert_eq!(m.extra["drones_lost"], 1.0);
        // The hovering drones reached the reserve at home and landed.
        assert_eq!(m.extra["returns_home"], 2.0);
        assert_eq!(battery_state(&w).1, [Phase::Home, Phase::Lost, Phase::Home]);
        assert_eq!(m.extra["drones_active"], 0.0);
    }

    #[test]
    fn a_drone_below_the_reserve_at_home_lands_and_the_last_one_ends_the_episode() {
        let mut w = World::new(cfg(2, 0.3, 0.5, 0)).unwrap();
        w.reset(Some(3));
        let mut steps = 0;
        loop {
            steps += 1;
            if w.step(&[[0.0; 3]; 2]).unwrap().terminated {
                break;
            }
        }
        // Half of 0.3 Wh at 168.4842 W lasts 3.205 s: both are below the reserve after 33 steps
        // and land at the start of step 34, which ends the episode.
        assert_eq!(steps, 34);
        let m = w.metrics();
        assert_eq!((m.extra["returns_home"], m.extra["drones_lost"]), (2.0, 0.0));
    }

    #[test]
    fn spares_wait_on_the_ground_and_launch_when_a_drone_leaves() {
        let mut w = World::new(cfg(4, 0.3, 0.1, 2)).unwrap();
        w.reset(Some(4));
        assert_eq!(w.sim.active, vec![true, true, false, false]);
        let mut obs = vec![0f32; 4 * w.obs_dim()];
        w.observe_all(&mut obs);
        let b = w.layout_block("battery").unwrap().start;
        assert_eq!(obs[b + 3], 1.0);
        // Drone 0 (the leader) flies away and is lost; drone 1 hovers and lands at the reserve.
        let a = [[1.0, 0.0, 0.0], [0.0; 3], [0.0; 3], [0.0; 3]];
        let start = w.states().to_vec();
        while w.sim.active[..2] != [false, false] {
            w.step(&a).unwrap();
        }
        assert_eq!(w.sim.active, vec![false, false, true, true]);
        assert_eq!(w.sim.leader(), 2, "the lowest-index flying drone leads");
        assert_eq!(&w.states()[2..], &start[2..], "spares launch from their start positions");
        // Spare 3 launched at the start of the last step and hovered through it.
        assert_eq!(battery_state(&w).0[3], 0.3 - power_w(&BatteryConfig::default(), 0.0, 0.0) * 0.1 / 3600.0);
        let m = w.metrics();
        assert_eq!((m.extra["spares_launched"], m.extra["drones_lost"], m.extra["returns_home"]), (2.0, 1.0, 1.0));
        w.observe_all(&mut obs);
        assert_eq!(obs[2 * w.obs_dim() + b + 3], 0.0);
        // The spares fly their own batteries down; the episode ends when they have landed.
        let mut ended = false;
        for _ in 0..100 {
            if w.step(&a).unwrap().terminated {
                ended = true;
                break;
            }
        }
        assert!(ended);
        assert_eq!(w.metrics().extra["returns_home"], 3.0);
    }

    #[test]
    fn a_leader_below_the_reserve_hands_over_its_role_and_a_snapshot_keeps_it() {
        let mut c = cfg(3, 0.3, 0.5, 0);
        c.battery.home_radius_m = 1.0;
        let mut w = World::new(c.clone()).unwrap();
        w.reset(Some(7));
        // Drone 0 climbs too, so it reaches the reserve first.
        let a = [[1.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0; 3]];
        while !w.sim.is_returning(0) {
            assert_eq!(w.sim.leader(), 0);
            w.step(&a).unwrap();
        }
        // Drone 0 is away from home, below the reserve: it flies on but no longer leads.
        assert!(w.sim.is_active(0));
        assert_eq!(w.sim.leader(), 1);
        assert_eq!((w.u_max()[0][0], w.u_max()[1][0]), (1.0, 0.7));
        let mut obs = vec![0f32; 3 * w.obs_dim()];
        w.observe_all(&mut obs);
        let b = w.layout_block("battery").unwrap().start;
        assert_eq!((obs[b + 1], obs[w.obs_dim() + b + 1]), (1.0, 0.0), "only drone 0 is below the reserve");
        let blob = w.snapshot(b"");
        let mut copy = World::new(c).unwrap();
        copy.restore(&blob).unwrap();
        assert_eq!(copy.sim.leader(), 1);
        let mut obs2 = vec![0f32; 3 * w.obs_dim()];
        copy.observe_all(&mut obs2);
        assert_eq!(obs, obs2);
    }

    #[test]
    fn a_drone_another_rule_takes_out_launches_a_spare() {
        let mut c = cfg(3, 10.0, 0.1, 1);
        c.failures.schedule = vec![crate::config::FailureEvent { agent: 1, time_s: 1.0 }];
        let mut w = World::new(c).unwrap();
        w.reset(Some(5));
        for _ in 0..11 {
            w.step(&[[0.0; 3]; 3]).unwrap();
        }
        assert_eq!(w.sim.active, vec![true, false, true]);
        assert_eq!(battery_state(&w).1[1], Phase::Out);
        let m = w.metrics();
        assert_eq!((m.extra["spares_launched"], m.extra["drones_lost"], m.extra["drones_failed"]), (1.0, 0.0, 1.0));
    }

    #[test]
    fn same_seed_same_episode_and_a_snapshot_keeps_the_batteries() {
        let c = cfg(4, 0.4, 0.2, 1);
        let a = [[0.6, -0.2, 0.3], [0.2, 0.9, -0.1], [0.0; 3], [-0.4, 0.5, 0.2]];
        let run = || {
            let mut w = World::new(c.clone()).unwrap();
            w.reset(Some(6));
            for _ in 0..40 {
                w.step(&a).unwrap();
            }
            w
        };
        let mut w = run();
        let blob = w.snapshot(b"");
        let mut copy = World::new(c.clone()).unwrap();
        copy.restore(&blob).unwrap();
        assert_eq!(battery_state(&copy).0, battery_state(&w).0);
        for _ in 0..200 {
            let (x, y) = (w.step(&a).map(|i| i.terminated), copy.step(&a).map(|i| i.terminated));
            assert_eq!(x.is_ok(), y.is_ok());
            if x.is_err() || x.unwrap() {
                break;
            }
        }
        assert_eq!(copy.states(), w.states());
        assert_eq!(copy.sim.active, w.sim.active);
        assert_eq!(copy.metrics(), w.metrics());
        assert_eq!(battery_state(&copy).1, battery_state(&w).1);
        let v = run();
        assert_eq!(battery_state(&v).0, battery_state(&run()).0);
    }

    #[test]
    fn bad_fields_are_named() {
        let field = |json: &str| match ScenarioConfig::from_json_str(json) {
            Err(Error::Config { field, .. }) => field,
            other => panic!("{json}: {other:?}"),
        };
        for (json, name) in [
            (r#"{"battery": {"capacity_wh": -1}}"#, "battery.capacity_wh"),
            (r#"{"battery": {"capacity_wh": 2e6}}"#, "battery.capacity_wh"),
            (r#"{"battery": {"capacity_wh": 40, "reserve_fraction": 0.95}}"#, "battery.reserve_fraction"),
            (r#"{"battery": {"capacity_wh": 40, "reserve_fraction": -0.1}}"#, "battery.reserve_fraction"),
            (r#"{"battery": {"capacity_wh": 40, "home_radius_m": 0}}"#, "battery.home_radius_m"),
            (r#"{"battery": {"spares": 1}}"#, "battery.spares"),
            (r#"{"battery": {"capacity_wh": 40, "spares": 3}}"#, "battery.spares"),
            (r#"{"battery": {"capacity_wh": 40, "spares": -1}}"#, "battery.spares"),
            (r#"{"battery": {"capacity_wh": 40, "mass_kg": 0}}"#, "battery.mass_kg"),
            (r#"{"battery": {"capacity_wh": 40, "p0_w": -1}}"#, "battery.p0_w"),
            (r#"{"battery": {"capacity_wh": 40, "p0_w": 0, "pi_w": 0}}"#, "battery.p0_w"),
            (r#"{"battery": {"capacity_wh": 40, "pi_w": 1e7}}"#, "battery.pi_w"),
            (r#"{"battery": {"capacity_wh": 40, "u_tip_mps": 0}}"#, "battery.u_tip_mps"),
            (r#"{"battery": {"capacity_wh": 40, "v0_mps": -4}}"#, "battery.v0_mps"),
            (r#"{"battery": {"capacity_wh": 40, "d0": 11}}"#, "battery.d0"),
            (r#"{"battery": {"capacity_wh": 40, "rho_kg_m3": 0}}"#, "battery.rho_kg_m3"),
            (r#"{"battery": {"capacity_wh": 40, "solidity": 2}}"#, "battery.solidity"),
            (r#"{"battery": {"capacity_wh": 40, "disc_area_m2": 0}}"#, "battery.disc_area_m2"),
            (r#"{"battery": {"capacity_wh": 40, "wattage": 1}}"#, "battery.wattage"),
        ] {
            assert_eq!(field(json), name, "{json}");
        }
    }
}
