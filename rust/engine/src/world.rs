//! One environment: the simulation core ([`crate::sim`]) driven by the scenario rules
//! ([`crate::scenario`]): reward, observations, the episode's end and its metrics. The
//! PettingZoo shell and the batched engine drive it through [`World::reset`], [`World::step`]
//! and [`World::observe_all`].
//!
//! ```
//! use swarmcover::{config::ScenarioConfig, world::World};
//! let mut w = World::new(ScenarioConfig::default()).unwrap();
//! w.reset(Some(7));
//! let info = w.step(&[[1.0, 0.0, 1.0]; 3]).unwrap();
//! assert!(info.coverage_fraction > 0.0);
//! let mut obs = vec![0f32; 3 * w.obs_dim()];
//! w.observe_all(&mut obs);
//! assert!(obs.iter().all(|v| (-1.0..=1.0).contains(v)));
//! ```

use std::collections::BTreeMap;

use crate::bandwidth::{AltitudeMap, BandwidthField};
use crate::config::{RewardMode, ScenarioConfig};
use crate::coverage::CoverageRaster;
use crate::error::{Error, Result};
use crate::geometry::{Area, Rect};
use crate::map::Map;
use crate::metrics::{Metrics, MetricsReport};
use crate::overlap::SwarmGeometry;
use crate::scenario::{ObsFrame, Rules};
use crate::sim::{Advance, Sim};

/// Progress features in `state()` (coverage, time).
pub const PROGRESS_FEATURES: usize = 2;
/// Per-drone features in `state()`.
pub const STATE_DRONE_FEATURES: usize = 7;

/// Where the episode is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    NeedsReset,
    Running,
    Done,
}

/// What one step did (team-level; per-drone figures are read from the world).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepInfo {
    /// The shared team reward of this step (the sum of the rules' terms; see
    /// [`crate::rules::paper`]).
    pub reward: f64,
    pub new_area_m2: f64,
    pub quality_gain_m2: f64,
    pub coverage_fraction: f64,
    pub mean_quality: f64,
    pub stitchable: bool,
    pub min_distance_m: f64,
    pub unsafe_pairs: usize,
    /// RMS over drones of z − H(b) after this step, metres.
    pub altitude_rms_error_m: f64,
    /// Drones the geofence stopped in this step.
    pub geofence_hits: usize,
    pub terminated: bool,
    pub truncated: bool,
}

/// Fills `out` with each drone's reward: the team reward (shared), the rules' per-drone terms
/// (individual) or their blend (mixed).
fn assign_rewards(rules: &[Box<dyn Rules>], sim: &Sim, adv: &Advance, team: f64, out: &mut [f64]) {
    let w = &sim.cfg.reward;
    if w.mode == RewardMode::Shared {
        out.fill(team);
        return;
    }
    out.fill(0.0);
    for r in rules {
        r.agent_rewards(sim, adv, out);
    }
    if w.mode == RewardMode::Mixed {
        out.iter_mut().for_each(|o| *o = (1.0 - w.mix) * team + w.mix * *o);
    }
}

/// One block of the observation layout: `[start, start + len)` of every agent's vector.
#[derive(Clone, Debug, PartialEq)]
pub struct LayoutEntry {
    pub name: &'static str,
    pub start: usize,
    pub len: usize,
    pub description: String,
}

/// One simulated environment.
#[derive(Debug)]
pub struct World {
    pub(crate) sim: Sim,
    pub(crate) rules: Vec<Box<dyn Rules>>,
    layout: Vec<LayoutEntry>,
    /// Per rule, the span `[start, end)` of its blocks in an observation.
    rule_spans: Vec<(usize, usize)>,
    obs_dim: usize,
    pub(crate) max_cycles: u64,
    pub(crate) phase: Phase,
    pub(crate) metrics: Metrics,
    pub(crate) last: StepInfo,
    /// Per drone, the reward of the last step under `reward.mode` (all equal to
    /// `last.reward` in the shared mode).
    pub(crate) agent_rewards: Vec<f64>,
    /// The air's velocity at each drone this step ([`Rules::air_velocity`]).
    air: Vec<[f64; 3]>,
}

/// Up to this many frontier blocks (the default 100 m area has 400) a prefetch asks for all
/// their open bits (eight cache lines at most).
const PREFETCH_BLOCKS_MAX: usize = 4096;

impl World {
    /// Builds a world from a config (validated here once). The world needs [`World::reset`]
    /// before the first step.
    pub fn new(cfg: ScenarioConfig) -> Result<World> {
        cfg.validate()?;
        Ok(World::shared(std::sync::Arc::new(cfg)))
    }

    /// [`World::new`] over a validated config shared with other envs (a batch's).
    pub(crate) fn shared(cfg: std::sync::Arc<ScenarioConfig>) -> World {
        let n = cfg.n_drones;
        let rules = crate::scenario::build(&cfg);
        let mut layout = Vec::new();
        let mut rule_spans = Vec::with_capacity(rules.len());
        let mut start = 0;
        for rule in &rules {
            let first = start;
            for blk in rule.obs_blocks() {
                layout.push(LayoutEntry { name: blk.name, start, len: blk.len, description: blk.description });
                start += blk.len;
            }
            rule_spans.push((first, start));
        }
        let cfg_n = cfg.n_drones;
        World {
            max_cycles: cfg.max_cycles,
            sim: Sim::shared(cfg),
            rules,
            layout,
            rule_spans,
            obs_dim: start,
            phase: Phase::NeedsReset,
            metrics: Metrics::new(),
            last: StepInfo::default(),
            agent_rewards: vec![0.0; cfg_n],
            air: vec![[0.0; 3]; n],
        }
    }

    /// Starts an episode. With `Some(seed)` the RNG is re-seeded (same seed, same episode);
    /// with `None` the RNG stream continues, so consecutive episodes differ.
    pub fn reset(&mut self, seed: Option<u64>) {
        self.sim.begin_episode(seed);
        for r in self.rules.iter_mut() {
            r.on_reset(&mut self.sim);
        }
        let starts = self.rules.iter().find_map(|r| r.spawn(&self.sim)).expect("the paper rules spawn");
        let mut active = vec![true; starts.len()];
        for r in self.rules.iter_mut() {
            r.on_spawn(&self.sim, &starts, &mut active);
        }
        self.sim.place(&starts, &active);
        self.measure();
        self.metrics = Metrics::new();
        self.agent_rewards.fill(0.0);
        let sim = &self.sim;
        self.last = StepInfo {
            coverage_fraction: sim.raster.covered_fraction(),
            mean_quality: sim.raster.mean_quality(),
            stitchable: sim.geometry.stitchable,
            min_distance_m: sim.geometry.min_distance_m,
            unsafe_pairs: sim.geometry.unsafe_pairs,
            altitude_rms_error_m: sim.altitude_rms_error_m(),
            ..Default::default()
        };
        self.phase = Phase::Running;
    }

    /// Per drone, the reward of the last step under `reward.mode` (see
    /// [`crate::config::RewardMode`]); equal to the team reward in the shared mode.
    pub fn agent_rewards(&self) -> &[f64] {
        &self.agent_rewards
    }

    /// Drone `k`'s own part of the last step: the area it covered first and the quality it
    /// gained (m²; a cell two footprints reach first in the same step counts for the lower
    /// index), and whether the geofence stopped it.
    pub fn agent_terms(&self, k: usize) -> (f64, f64, bool) {
        let s = &self.sim;
        let cell_a = s.raster.cell_area_m2();
        let d = s.drone_delta[k];
        (d.new_cells as f64 * cell_a, d.quality_gain as f64 / crate::coverage::Q_FULL * cell_a, s.geofence_hit[k])
    }

    /// Checks a batch of normalised actions: right count, all finite.
    pub fn check_actions(&self, actions: &[[f64; 3]]) -> Result<()> {
        let n = self.sim.cfg.n_drones;
        if actions.len() != n {
            return Err(Error::argument("actions", format!("expected {n} actions, got {}", actions.len())));
        }
        for (k, a) in actions.iter().enumerate() {
            if let Some(c) = a.iter().position(|v| !v.is_finite()) {
                return Err(Error::Action { agent: k, message: format!("component {c} is {} (actions must be finite)", a[c]) });
            }
        }
        Ok(())
    }

    /// Advances one step with normalised actions a_i ∈ [−1, 1]³ (finite values outside are
    /// clipped; NaN or ±∞ is an error naming the agent and leaves the world unchanged). The
    /// velocity is u_i = a_i ⊙ u_max(role) (6), the role as observed before the step (a leader's
    /// role that passes during it applies from the next step), integrated by (3) with the limits (4) and the
    /// geofence; the reward is the sum of the rules' terms ([`crate::rules::paper`] has the
    /// paper's).
    pub fn step(&mut self, actions: &[[f64; 3]]) -> Result<&StepInfo> {
        match self.phase {
            Phase::NeedsReset => return Err(Error::State("step() called before reset()".into())),
            Phase::Done => return Err(Error::State("the episode has ended (terminated or truncated): call reset()".into())),
            Phase::Running => {}
        }
        self.check_actions(actions)?;
        self.sim.step_u_max.copy_from_slice(&self.sim.u_max);
        for r in self.rules.iter_mut() {
            r.before_step(&mut self.sim);
        }
        let adv = self.advance(actions);
        let sim = &self.sim;
        let mut reward = self.rules[0].reward(sim, &adv);
        for r in &self.rules[1..] {
            reward += r.reward(sim, &adv);
        }
        assign_rewards(&self.rules, sim, &adv, reward, &mut self.agent_rewards);
        let coverage = sim.raster.covered_fraction();
        let terminated = self.rules.iter().any(|r| r.terminated(sim));
        let truncated = !terminated && sim.step_count >= self.max_cycles;
        self.metrics.record(sim, &adv, coverage, sim.cfg.coverage_target);
        for r in self.rules.iter_mut() {
            r.on_step(&self.sim, &adv);
        }
        for r in self.rules.iter_mut() {
            r.after_step(&mut self.sim);
        }
        self.measure();
        let sim = &self.sim;
        let cell_a = sim.raster.cell_area_m2();
        self.last = StepInfo {
            reward,
            new_area_m2: adv.delta.new_cells as f64 * cell_a,
            quality_gain_m2: adv.delta.quality_gain as f64 / crate::coverage::Q_FULL * cell_a,
            coverage_fraction: coverage,
            mean_quality: sim.raster.mean_quality(),
            stitchable: sim.geometry.stitchable,
            min_distance_m: sim.geometry.min_distance_m,
            unsafe_pairs: sim.geometry.unsafe_pairs,
            altitude_rms_error_m: sim.altitude_rms_error_m(),
            geofence_hits: adv.geofence_hits,
            terminated,
            truncated,
        };
        if terminated || truncated {
            self.phase = Phase::Done;
        }
        Ok(&self.last)
    }

    /// The core's step under the air's velocity of the rules ([`Rules::air_velocity`]).
    fn advance(&mut self, actions: &[[f64; 3]]) -> crate::sim::Advance {
        self.air.fill([0.0; 3]);
        let mut moved = false;
        for r in self.rules.iter_mut() {
            moved |= r.air_velocity(&self.sim, &mut self.air);
        }
        self.sim.advance(actions, if moved { Some(&self.air) } else { None })
    }

    /// The measured positions: the true ones plus each rule's measurement error.
    pub(crate) fn measure(&mut self) {
        self.sim.reset_measured();
        for r in &self.rules {
            r.measure(&mut self.sim.measured);
        }
        self.sim.finish_measured();
    }

    /// [`World::step`] from a flat `[a_0x, a_0y, a_0z, a_1x, …]` slice.
    pub fn step_flat(&mut self, actions: &[f32]) -> Result<&StepInfo> {
        let n = self.sim.cfg.n_drones;
        if actions.len() != 3 * n {
            return Err(Error::argument("actions", format!("expected {} values ({} agents × 3), got {}", 3 * n, n, actions.len())));
        }
        crate::with_scratch(n, [0.0f64; 3], |a| {
            for (k, ak) in a.iter_mut().enumerate() {
                *ak = [actions[3 * k] as f64, actions[3 * k + 1] as f64, actions[3 * k + 2] as f64];
            }
            self.step(a).map(|_| ())
        })?;
        Ok(&self.last)
    }

    /// Length of one agent's observation vector (the sum of the layout's blocks).
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// The observation layout: named blocks in order, each with its start, length and
    /// description. Every value of every block lies in [−1, 1].
    pub fn observation_layout(&self) -> &[LayoutEntry] {
        &self.layout
    }

    /// The layout entry named `name`.
    pub fn layout_block(&self, name: &str) -> Option<&LayoutEntry> {
        self.layout.iter().find(|e| e.name == name)
    }

    /// Length of the global state vector.
    pub fn state_dim(&self) -> usize {
        let s = self.sim.cfg.observation.state_map_cells;
        STATE_DRONE_FEATURES * self.sim.cfg.n_drones + PROGRESS_FEATURES + s * s
    }

    /// Writes agent `k`'s observation into `out` (length [`World::obs_dim`]); see
    /// [`World::observation_layout`] for what each block holds.
    pub fn observe(&self, k: usize, out: &mut [f32]) {
        let targets = self.frontier_targets();
        let frame = ObsFrame { sim: &self.sim, frontier: &targets, max_cycles: self.max_cycles };
        self.observe_with(&frame, k, out);
    }

    /// Every drone's frontier target (x, y) in metres, `None` when no block is open; see
    /// [`crate::frontier`].
    pub fn frontier_targets(&self) -> Vec<Option<[f64; 2]>> {
        let mut t = vec![None; self.sim.cfg.n_drones];
        crate::frontier::targets_into(&self.sim.raster, &self.sim.measured_xy, &self.sim.active, self.sim.measured_grid(), &mut t);
        t
    }

    fn observe_with(&self, frame: &ObsFrame<'_>, k: usize, out: &mut [f32]) {
        for (rule, &(start, end)) in self.rules.iter().zip(&self.rule_spans) {
            rule.write_obs(frame, k, &mut out[start..end]);
        }
    }

    /// Asks the cache for the raster cells the next step with `actions` (N × 3, as
    /// [`World::step_flat`] takes them) and its observation will read: per drone the cells its
    /// footprint would add moving by (3) with the action (the border rule, no air or geofence)
    /// ([`CoverageRaster::prefetch_update`](crate::coverage::CoverageRaster::prefetch_update)),
    /// the map rows under its patch there, its bandwidth cell, the cached patches and frontier
    /// targets. A prediction: it changes nothing, and a wrong one costs only misses.
    pub fn prefetch_step(&self, actions: &[f32]) {
        let (sim, o) = (&self.sim, &self.sim.cfg.observation);
        for k in (0..sim.cfg.n_drones.min(actions.len() / 3)).filter(|&k| sim.active[k]) {
            let a = [actions[3 * k] as f64, actions[3 * k + 1] as f64, actions[3 * k + 2] as f64];
            let u = crate::dynamics::scale_action(&a, &sim.step_u_max[k]);
            let mut next = sim.states[k];
            crate::dynamics::integrate(&mut next, &u, sim.cfg.dt_s, &sim.cfg.drones, &sim.area);
            sim.raster.prefetch_update(&sim.footprints[k], &sim.footprint_at(&next));
            sim.raster.prefetch_patch_rows(next[0], next[1], o.patch_cells, o.patch_cell_m);
            sim.field.prefetch(next[0], next[1]);
        }
        sim.raster.prefetch_patches();
        sim.raster.frontier_cache().prefetch(|_| ());
        // The frontier search reads the open-block bits around each drone; all when they are few.
        let bits = sim.raster.blocks().open_bits();
        if bits.len() <= PREFETCH_BLOCKS_MAX / 64 {
            crate::prefetch::slice(bits);
        }
    }

    /// Asks the cache for this world's own bytes, the per-drone vectors (those
    /// [`World::prefetch_step`] reads first among them) and the other small buffers a step
    /// reads: each is its own allocation, so a cold env costs a miss per vector otherwise.
    pub fn prefetch_fields(&self) {
        crate::prefetch::object(self);
        self.sim.prefetch_per_drone();
        crate::prefetch::slice(&self.agent_rewards);
        crate::prefetch::slice(&self.air);
        // The coverage curve's tail, where the step appends.
        let curve = &self.metrics.coverage_curve;
        crate::prefetch::slice(&curve[curve.len().saturating_sub(1)..]);
    }

    /// Observations of all agents, agent-major, into `out` (length N·obs_dim).
    pub fn observe_all(&self, out: &mut [f32]) {
        let d = self.obs_dim;
        let n = self.sim.cfg.n_drones;
        crate::with_scratch(n, None, |targets| {
            crate::frontier::targets_into(&self.sim.raster, &self.sim.measured_xy, &self.sim.active, self.sim.measured_grid(), targets);
            let frame = ObsFrame { sim: &self.sim, frontier: targets, max_cycles: self.max_cycles };
            for k in 0..n {
                self.observe_with(&frame, k, &mut out[k * d..(k + 1) * d]);
            }
        });
    }

    /// The global state for centralised critics (length [`World::state_dim`], values in [−1, 1]):
    /// per drone x/W, y/H, normalised z, velocity / u_max (3), normalised bandwidth; then covered
    /// fraction and step/max_cycles; then an S × S map of covered fractions (row 0 north).
    pub fn state_into(&self, out: &mut [f32]) {
        let sim = &self.sim;
        let cfg = &sim.cfg;
        let b = sim.area.bounds();
        let c = |v: f64| v.clamp(-1.0, 1.0) as f32;
        for k in 0..cfg.n_drones {
            sim.drone_features(k, &mut out[k * STATE_DRONE_FEATURES..(k + 1) * STATE_DRONE_FEATURES]);
        }
        let p0 = STATE_DRONE_FEATURES * cfg.n_drones;
        out[p0] = c(sim.raster.covered_fraction());
        out[p0 + 1] = c(sim.step_count as f64 / self.max_cycles as f64);
        let sm = cfg.observation.state_map_cells;
        let (cw, ch) = (b.width() / sm as f64, b.height() / sm as f64);
        for r in 0..sm {
            for col in 0..sm {
                let rect = Rect { x0: b.x0 + col as f64 * cw, x1: b.x0 + (col + 1) as f64 * cw, y1: b.y1 - r as f64 * ch, y0: b.y1 - (r + 1) as f64 * ch };
                out[p0 + 2 + r * sm + col] = sim.raster.map_fraction(&rect).unwrap_or(0.0) as f32;
            }
        }
    }

    /// The SPEC §4 metrics so far, plus the rules' extra metrics.
    pub fn metrics(&self) -> MetricsReport {
        let mut extra = BTreeMap::new();
        for r in &self.rules {
            r.metrics(&self.sim, &mut extra);
        }
        self.metrics.report(&self.sim, self.max_cycles, extra)
    }

    /// The names of the active scenario rules, in hook order.
    pub fn rule_names(&self) -> Vec<&'static str> {
        self.rules.iter().map(|r| r.name()).collect()
    }

    // ----- read access for controllers, renderers and bindings -----

    pub fn config(&self) -> &ScenarioConfig {
        &self.sim.cfg
    }
    pub fn area(&self) -> &Area {
        &self.sim.area
    }
    pub fn n_drones(&self) -> usize {
        self.sim.cfg.n_drones
    }
    pub fn phase(&self) -> Phase {
        self.phase
    }
    pub fn step_count(&self) -> u64 {
        self.sim.step_count
    }
    pub fn max_cycles(&self) -> u64 {
        self.max_cycles
    }
    /// Changes the truncation step (the Python shell's `max_cycles` attribute).
    pub fn set_max_cycles(&mut self, max_cycles: u64) -> Result<()> {
        if max_cycles < 1 {
            return Err(Error::config("max_cycles", "must be at least 1"));
        }
        self.max_cycles = max_cycles;
        Ok(())
    }
    /// Positions s_i = (x, y, z), metres.
    pub fn states(&self) -> &[[f64; 3]] {
        &self.sim.states
    }
    /// Positions as measured (GPS): what observations and the reference controller see; equal
    /// to [`World::states`] unless `[wind]` adds a GPS error.
    pub fn measured_states(&self) -> &[[f64; 3]] {
        &self.sim.measured
    }
    /// Per drone, whether it is in the mission (all true unless a rule such as `[failures]`
    /// took drones out).
    pub fn active(&self) -> &[bool] {
        &self.sim.active
    }
    /// The current leader: the lowest-index drone in the mission not returning home (drone 0
    /// unless it left or, under `[battery]`, is below the reserve).
    pub fn leader(&self) -> usize {
        self.sim.leader
    }
    /// Per drone, whether it is flying home (`[battery]`: below the reserve; all false without).
    pub fn returning(&self) -> &[bool] {
        &self.sim.returning
    }
    /// Per drone, its launch point (x, y) in metres, where it must return (`[battery]`; `None`
    /// without batteries).
    pub fn launch_points(&self) -> Option<&[[f64; 2]]> {
        self.rules.iter().find_map(|r| r.launch_points())
    }
    /// Velocities applied in the last step, m/s.
    pub fn velocities(&self) -> &[[f64; 3]] {
        &self.sim.velocities
    }
    pub fn footprints(&self) -> &[Rect] {
        &self.sim.footprints
    }
    /// Available bandwidth b_i at each drone, kbit/s.
    pub fn bandwidth_kbps(&self) -> &[f64] {
        &self.sim.bandwidth_kbps
    }
    /// H(b_i) of (17) at each drone, metres.
    pub fn reference_altitudes_m(&self) -> &[f64] {
        &self.sim.ref_alt_m
    }
    /// Quality each drone streams at now.
    pub fn qualities(&self) -> &[f64] {
        &self.sim.qualities
    }
    pub fn u_max(&self) -> &[[f64; 3]] {
        &self.sim.u_max
    }
    pub fn geometry(&self) -> &SwarmGeometry {
        &self.sim.geometry
    }
    pub fn raster(&self) -> &CoverageRaster {
        &self.sim.raster
    }
    pub fn field(&self) -> &dyn BandwidthField {
        self.sim.field.as_ref()
    }
    pub fn altitude_map(&self) -> &AltitudeMap {
        &self.sim.altmap
    }
    pub fn fov_rad(&self) -> f64 {
        self.sim.fov_rad
    }
    pub fn last_info(&self) -> &StepInfo {
        &self.last
    }
    /// This episode's map (outline, holes, zones including procedural ones).
    pub fn map(&self) -> &Map {
        &self.sim.map
    }
    /// Simulated time, seconds.
    pub fn time_s(&self) -> f64 {
        self.sim.step_count as f64 * self.sim.cfg.dt_s
    }
    /// Bandwidth sampled on a `ny × nx` grid of cell centres (row 0 at y = 0) at altitude z_min,
    /// for rendering.
    pub fn bandwidth_grid(&self, nx: usize, ny: usize) -> Vec<f64> {
        self.bandwidth_grid_at(nx, ny, self.sim.cfg.drones.z_min_m)
    }

    /// [`World::bandwidth_grid`] at altitude `z_m` (the `cellular` field depends on it).
    pub fn bandwidth_grid_at(&self, nx: usize, ny: usize, z_m: f64) -> Vec<f64> {
        let b = self.sim.area.bounds();
        let t = self.time_s();
        let mut out = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let x = b.x0 + (i as f64 + 0.5) * b.width() / nx as f64;
                let y = b.y0 + (j as f64 + 0.5) * b.height() / ny as f64;
                out.push(self.sim.field.bandwidth_kbps(x, y, z_m, t));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SimRng;

    fn run(seed: u64, steps: usize) -> (Vec<[f64; 3]>, Vec<f32>, f64) {
        let mut w = World::new(ScenarioConfig { n_drones: 4, ..Default::default() }).unwrap();
        w.reset(Some(seed));
        let mut rng = SimRng::seed_from_u64(seed ^ 0xabc);
        let mut rsum = 0.0;
        for _ in 0..steps {
            let a: Vec<[f64; 3]> = (0..4).map(|_| [rng.uniform_in(-1.0, 1.0), rng.uniform_in(-1.0, 1.0), rng.uniform_in(-1.0, 1.0)]).collect();
            rsum += w.step(&a).unwrap().reward;
        }
        let mut obs = vec![0f32; 4 * w.obs_dim()];
        w.observe_all(&mut obs);
        (w.states().to_vec(), obs, rsum)
    }

    #[test]
    fn determinism_same_seed_same_bits_other_seed_differs() {
        let a = run(5, 300);
        let b = run(5, 300);
        assert_eq!(a.0, b.0);
        assert_eq!(a.1, b.1);
        assert_eq!(a.2.to_bits(), b.2.to_bits());
        let c = run(6, 300);
        assert_ne!(a.1, c.1);
    }

    #[test]
    fn bad_actions_are_errors_and_leave_the_world_usable() {
        let mut w = World::new(ScenarioConfig::default()).unwrap();
        assert!(matches!(w.step(&[[0.0; 3]; 3]), Err(Error::State(_))));
        w.reset(Some(1));
        let before = w.states().to_vec();
        let e = w.step(&[[0.0; 3], [f64::NAN, 0.0, 0.0], [0.0; 3]]).unwrap_err();
        assert!(matches!(e, Error::Action { agent: 1, .. }));
        assert_eq!(w.states(), &before[..]);
        assert!(w.step(&[[0.0; 3]; 2]).is_err());
        w.step(&[[5.0, -5.0, 0.5]; 3]).unwrap();
        assert!((w.velocities()[0][0] - 0.7).abs() < 1e-12, "clipped to the leader's bound");
        assert!((w.velocities()[1][0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn cached_footprints_equal_geometry_footprint_bit_for_bit() {
        let mut w = World::new(ScenarioConfig::default()).unwrap();
        w.reset(Some(2));
        for t in 0..50 {
            w.step(&[[1.0, -0.5, if t % 7 < 3 { 1.0 } else { -0.3 }]; 3]).unwrap();
            for k in 0..3 {
                assert_eq!(w.footprints()[k], crate::geometry::footprint(&w.states()[k], w.fov_rad()));
            }
        }
    }

    #[test]
    fn truncation_and_termination() {
        let mut w = World::new(ScenarioConfig { max_cycles: 5, ..Default::default() }).unwrap();
        w.reset(Some(0));
        for k in 0..5 {
            let i = w.step(&[[0.0; 3]; 3]).unwrap().clone();
            assert_eq!(i.truncated, k == 4);
        }
        assert!(w.step(&[[0.0; 3]; 3]).is_err());
        let mut w = World::new(ScenarioConfig { coverage_target: 0.001, ..Default::default() }).unwrap();
        w.reset(Some(0));
        assert!(w.step(&[[0.0; 3]; 3]).unwrap().terminated);
        let m = w.metrics();
        assert!(m.time_to_target_s.is_some() && m.efficiency.is_some());
    }

    #[test]
    fn observations_and_state_stay_in_bounds() {
        let mut w = World::new(ScenarioConfig { n_drones: 10, ..Default::default() }).unwrap();
        w.reset(Some(2));
        let mut rng = SimRng::seed_from_u64(9);
        let mut obs = vec![0f32; 10 * w.obs_dim()];
        let mut st = vec![0f32; w.state_dim()];
        for _ in 0..200 {
            let a: Vec<[f64; 3]> = (0..10).map(|_| [rng.uniform_in(-2.0, 2.0), rng.uniform_in(-2.0, 2.0), 1.0]).collect();
            w.step(&a).unwrap();
            w.observe_all(&mut obs);
            w.state_into(&mut st);
            assert!(obs.iter().chain(&st).all(|v| v.is_finite() && (-1.0..=1.0).contains(v)));
        }
    }
}
