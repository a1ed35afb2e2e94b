//! One environment: N drones over the area, the bandwidth field, the coverage raster, reward,
//! observations and metrics. Framework-free; the PettingZoo shell and the batched engine drive
//! it through [`World::reset`], [`World::step`] and [`World::observe_all`].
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

use crate::bandwidth::{make_field, AltitudeMap, BandwidthField};
use crate::config::ScenarioConfig;
use crate::coverage::{CoverageRaster, Q_FULL};
use crate::dynamics::{input_bounds, integrate, scale_action, Role};
use crate::error::{Error, Result};
use crate::geometry::{footprint_side_m, Area, Rect};
use crate::metrics::{Metrics, MetricsReport, ALTITUDE_RMSE_AFTER_S};
use crate::overlap::{analyze_into, SwarmGeometry};
use crate::quality::QualityModel;
use crate::rng::SimRng;

/// Per-drone features at the start of every observation (see [`World::observe`]).
pub const OWN_FEATURES: usize = 12;
/// Features per observed neighbour.
pub const NEIGHBOUR_FEATURES: usize = 6;
/// Progress features (coverage, time).
pub const PROGRESS_FEATURES: usize = 2;
/// Frontier features: valid flag, unit direction (2), distance / area diagonal.
pub const FRONTIER_FEATURES: usize = 4;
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
    /// The shared team reward of this step (see [`World::step`]).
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
    pub terminated: bool,
    pub truncated: bool,
}

/// One simulated environment.
#[derive(Debug)]
pub struct World {
    cfg: ScenarioConfig,
    area: Area,
    fov_rad: f64,
    /// tan(φ/2), so a footprint side is 2·z·tan(φ/2) without a `tan` per drone and step.
    tan_half_fov: f64,
    /// L(z_max) (observation normaliser).
    side_at_z_max_m: f64,
    altmap: AltitudeMap,
    quality: QualityModel,
    field: Box<dyn BandwidthField>,
    raster: CoverageRaster,
    rng: SimRng,
    u_max: Vec<[f64; 3]>,
    active: Vec<bool>,
    states: Vec<[f64; 3]>,
    velocities: Vec<[f64; 3]>,
    footprints: Vec<Rect>,
    xy: Vec<[f64; 2]>,
    bandwidth_kbps: Vec<f64>,
    ref_alt_m: Vec<f64>,
    qualities: Vec<f64>,
    geometry: SwarmGeometry,
    step_count: u64,
    max_cycles: u64,
    phase: Phase,
    metrics: Metrics,
    last: StepInfo,
}

impl World {
    /// Builds a world from a config (validated here once). The world needs [`World::reset`]
    /// before the first step.
    pub fn new(cfg: ScenarioConfig) -> Result<World> {
        cfg.validate()?;
        let n = cfg.n_drones;
        let area = Area::from_config(&cfg.area);
        let mut rng = SimRng::seed_from_u64(0);
        let field = make_field(&cfg.bandwidth, &area, &mut rng);
        let raster = CoverageRaster::new(&area, cfg.coverage.cell_m, cfg.coverage.map_cell_m, n).with_blocks(cfg.observation.frontier_cell_m, cfg.observation.frontier_open_below);
        let u_max = (0..n).map(|i| input_bounds(&cfg.drones, Role::of(i))).collect();
        Ok(World {
            fov_rad: cfg.drones.fov_deg.to_radians(),
            tan_half_fov: (0.5 * cfg.drones.fov_deg.to_radians()).tan(),
            side_at_z_max_m: footprint_side_m(cfg.drones.z_max_m, cfg.drones.fov_deg.to_radians()),
            altmap: AltitudeMap::new(&cfg.bandwidth, &cfg.drones),
            quality: QualityModel::from_config(&cfg.quality),
            max_cycles: cfg.max_cycles,
            area,
            field,
            raster,
            rng,
            u_max,
            active: vec![true; n],
            states: vec![[0.0; 3]; n],
            velocities: vec![[0.0; 3]; n],
            footprints: vec![Rect { x0: 0.0, y0: 0.0, x1: 0.0, y1: 0.0 }; n],
            xy: vec![[0.0; 2]; n],
            bandwidth_kbps: vec![0.0; n],
            ref_alt_m: vec![0.0; n],
            qualities: vec![0.0; n],
            geometry: SwarmGeometry::default(),
            step_count: 0,
            phase: Phase::NeedsReset,
            metrics: Metrics::new(),
            last: StepInfo::default(),
            cfg,
        })
    }

    /// Starts an episode. With `Some(seed)` the RNG is re-seeded (same seed, same episode);
    /// with `None` the RNG stream continues, so consecutive episodes differ.
    pub fn reset(&mut self, seed: Option<u64>) {
        if let Some(s) = seed {
            self.rng = SimRng::seed_from_u64(s);
        }
        self.field = make_field(&self.cfg.bandwidth, &self.area, &mut self.rng);
        self.raster.reset();
        let d = &self.cfg.drones;
        let n = self.cfg.n_drones;
        let cols = (n as f64).sqrt().ceil() as usize;
        let b = self.area.bounds();
        for k in 0..n {
            let (c, r) = (k % cols, k / cols);
            self.states[k] = [b.x0 + d.start_margin_m + c as f64 * d.start_spacing_m, b.y1 - d.start_margin_m - r as f64 * d.start_spacing_m, d.z_start_m];
            self.velocities[k] = [0.0; 3];
            self.active[k] = true;
        }
        self.step_count = 0;
        self.metrics = Metrics::new();
        self.refresh_and_cover();
        self.last = StepInfo {
            coverage_fraction: self.raster.covered_fraction(),
            mean_quality: self.raster.mean_quality(),
            stitchable: self.geometry.stitchable,
            min_distance_m: self.geometry.min_distance_m,
            unsafe_pairs: self.geometry.unsafe_pairs,
            altitude_rms_error_m: self.altitude_rms_error_m(),
            ..Default::default()
        };
        self.phase = Phase::Running;
    }

    /// Recomputes footprints, bandwidth, H and quality at the current positions, applies the
    /// footprints to the raster and updates the swarm geometry.
    fn refresh_and_cover(&mut self) -> crate::coverage::CoverageDelta {
        let t = self.step_count as f64 * self.cfg.dt_s;
        let mut delta = crate::coverage::CoverageDelta::default();
        for k in 0..self.cfg.n_drones {
            let s = self.states[k];
            // = geometry::footprint(&s, fov), bit for bit: 2·z·tan(φ/2) in the same order.
            let fp = Rect::square(s[0], s[1], 2.0 * s[2] * self.tan_half_fov);
            let b = self.field.bandwidth_kbps(s[0], s[1], t);
            self.footprints[k] = fp;
            self.xy[k] = [s[0], s[1]];
            self.bandwidth_kbps[k] = b;
            self.ref_alt_m[k] = self.altmap.reference_altitude_m(b);
            self.qualities[k] = self.quality.quality(b, fp.width());
            if self.active[k] {
                delta.add(self.raster.update(k, &fp, self.qualities[k], self.step_count as u32));
            }
        }
        analyze_into(&self.xy, &self.footprints, self.cfg.drones.r_safe_m, &mut self.geometry);
        delta
    }

    fn altitude_rms_error_m(&self) -> f64 {
        let n = self.cfg.n_drones as f64;
        (self.states.iter().zip(&self.ref_alt_m).map(|(s, z)| (s[2] - z).powi(2)).sum::<f64>() / n).sqrt()
    }

    /// Checks a batch of normalised actions: right count, all finite.
    pub fn check_actions(&self, actions: &[[f64; 3]]) -> Result<()> {
        if actions.len() != self.cfg.n_drones {
            return Err(Error::argument("actions", format!("expected {} actions, got {}", self.cfg.n_drones, actions.len())));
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
    /// velocity is u_i = a_i ⊙ u_max(role) (6), integrated by (3) with the limits (4) and the
    /// border clamp.
    ///
    /// The shared team reward is
    ///
    /// r = scale·(w_area·ΔA + w_quality·ΔQ)/A − w_altitude·(1/N)·Σ_i ((z_i − H(b_i))/(z_max − z_min))²
    ///     − w_stitch·[overlap graph not connected] − w_separation·#{pairs with ‖X_i − X_j‖ < 2·R_safe}
    ///
    /// with ΔA the newly covered area, ΔQ = Σ_cells Δq_best·h² the area-weighted quality gained
    /// (a first visit gains its quality, a better revisit the difference) and A the area.
    pub fn step(&mut self, actions: &[[f64; 3]]) -> Result<&StepInfo> {
        match self.phase {
            Phase::NeedsReset => return Err(Error::State("step() called before reset()".into())),
            Phase::Done => return Err(Error::State("the episode has ended (terminated or truncated): call reset()".into())),
            Phase::Running => {}
        }
        self.check_actions(actions)?;
        let cfg = &self.cfg;
        let dt = cfg.dt_s;
        let mut path = 0.0;
        for k in 0..cfg.n_drones {
            if !self.active[k] {
                self.velocities[k] = [0.0; 3];
                continue;
            }
            let u = scale_action(&actions[k], &self.u_max[k]);
            let applied = integrate(&mut self.states[k], &u, dt, &cfg.drones, &self.area);
            path += dt * (applied[0] * applied[0] + applied[1] * applied[1] + applied[2] * applied[2]).sqrt();
            self.velocities[k] = applied;
        }
        self.step_count += 1;
        let delta = self.refresh_and_cover();
        let cfg = &self.cfg;
        let n = cfg.n_drones as f64;
        let area_m2 = self.area.area_m2();
        let cell_a = self.raster.cell_area_m2();
        let new_area = delta.new_cells as f64 * cell_a;
        let q_gain = delta.quality_gain as f64 / Q_FULL * cell_a;
        let z_span = cfg.drones.z_max_m - cfg.drones.z_min_m;
        let alt_sq: f64 = self.states.iter().zip(&self.ref_alt_m).map(|(s, z)| ((s[2] - z) / z_span).powi(2)).sum::<f64>() / n;
        let w = &cfg.reward;
        let reward = w.scale * (w.w_area * new_area + w.w_quality * q_gain) / area_m2
            - w.w_altitude * alt_sq
            - if self.geometry.stitchable { 0.0 } else { w.w_stitch }
            - w.w_separation * self.geometry.unsafe_pairs as f64;
        let coverage = self.raster.covered_fraction();
        let terminated = coverage >= cfg.coverage_target;
        let truncated = !terminated && self.step_count >= self.max_cycles;

        // Metrics (SPEC §4).
        let t = self.step_count as f64 * dt;
        let m = &mut self.metrics;
        m.coverage_curve.push(coverage as f32);
        for (thr, slot) in [(0.90, &mut m.t_90_s), (0.95, &mut m.t_95_s), (0.99, &mut m.t_99_s), (cfg.coverage_target, &mut m.t_target_s)] {
            if slot.is_none() && coverage >= thr {
                *slot = Some(t);
            }
        }
        if t > ALTITUDE_RMSE_AFTER_S {
            m.alt_sq_sum += self.states.iter().zip(&self.ref_alt_m).map(|(s, z)| (s[2] - z).powi(2)).sum::<f64>();
            m.alt_count += cfg.n_drones as u64;
        }
        m.stitch_steps += self.geometry.stitchable as u64;
        m.overlap_sum += self.geometry.mean_neighbour_overlap;
        m.min_distance_m = m.min_distance_m.min(self.geometry.min_distance_m);
        m.unsafe_steps += (self.geometry.unsafe_pairs > 0) as u64;
        m.path_length_m += path;

        let altitude_rms_error_m = self.altitude_rms_error_m();
        self.last = StepInfo {
            reward,
            new_area_m2: new_area,
            quality_gain_m2: q_gain,
            coverage_fraction: coverage,
            mean_quality: self.raster.mean_quality(),
            stitchable: self.geometry.stitchable,
            min_distance_m: self.geometry.min_distance_m,
            unsafe_pairs: self.geometry.unsafe_pairs,
            altitude_rms_error_m,
            terminated,
            truncated,
        };
        if terminated || truncated {
            self.phase = Phase::Done;
        }
        Ok(&self.last)
    }

    /// [`World::step`] from a flat `[a_0x, a_0y, a_0z, a_1x, …]` slice.
    pub fn step_flat(&mut self, actions: &[f32]) -> Result<&StepInfo> {
        let n = self.cfg.n_drones;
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

    /// Length of one agent's observation vector.
    pub fn obs_dim(&self) -> usize {
        let o = &self.cfg.observation;
        OWN_FEATURES + NEIGHBOUR_FEATURES * o.n_neighbours + PROGRESS_FEATURES + FRONTIER_FEATURES + o.patch_cells * o.patch_cells
    }

    /// Index of the first frontier feature in an observation (valid flag, then u_x, u_y,
    /// distance; see [`World::observe`]).
    pub fn frontier_index(&self) -> usize {
        OWN_FEATURES + NEIGHBOUR_FEATURES * self.cfg.observation.n_neighbours + PROGRESS_FEATURES
    }

    /// Length of the global state vector.
    pub fn state_dim(&self) -> usize {
        let s = self.cfg.observation.state_map_cells;
        STATE_DRONE_FEATURES * self.cfg.n_drones + PROGRESS_FEATURES + s * s
    }

    /// Features shared by observations and `state()`: x/W, y/H, normalised z, velocity / u_max
    /// (3 values) and normalised bandwidth, written to `f[0..7]`.
    fn drone_features(&self, k: usize, f: &mut [f32]) {
        let cfg = &self.cfg;
        let d = &cfg.drones;
        let b = self.area.bounds();
        let s = self.states[k];
        let c = |v: f64| v.clamp(-1.0, 1.0) as f32;
        f[0] = c((s[0] - b.x0) / b.width());
        f[1] = c((s[1] - b.y0) / b.height());
        f[2] = c((s[2] - d.z_min_m) / (d.z_max_m - d.z_min_m));
        for a in 0..3 {
            f[3 + a] = c(self.velocities[k][a] / self.u_max[k][a]);
        }
        f[6] = ((self.bandwidth_kbps[k] - cfg.bandwidth.b_min_kbps) / (cfg.bandwidth.b_max_kbps - cfg.bandwidth.b_min_kbps)).clamp(0.0, 1.0) as f32;
    }

    /// Writes agent `k`'s observation into `out` (length [`World::obs_dim`]); every value lies
    /// in [−1, 1]. Layout:
    ///
    /// | index | feature |
    /// |---|---|
    /// | 0, 1 | x/W, y/H |
    /// | 2 | (z − z_min)/(z_max − z_min) |
    /// | 3 | 1 for the leader, 0 for a follower |
    /// | 4–6 | last applied velocity / own u_max, per axis |
    /// | 7 | local bandwidth (b − b_min)/(b_max − b_min), clipped to [0, 1] |
    /// | 8 | reference altitude (H(b) − z_min)/(z_max − z_min) |
    /// | 9 | altitude error (z − H(b))/(z_max − z_min) |
    /// | 10 | footprint side L/L(z_max) |
    /// | 11 | largest overlap fraction with another footprint |
    /// | 12 … 12+6K−1 | K nearest neighbours: valid, Δx/range, Δy/range, Δz/(z_max − z_min), overlap fraction, is-leader |
    /// | then 2 | covered fraction of the area, step/max_cycles |
    /// | then 4 | frontier target ([`crate::frontier`]): valid flag, unit direction (x, y), distance / area diagonal; zeros when nothing is open |
    /// | then P² | egocentric coverage patch, row-major from the top-left (north-west), covered fraction per cell, −1 outside the area |
    pub fn observe(&self, k: usize, out: &mut [f32]) {
        let targets = self.frontier_targets();
        self.observe_with(k, targets[k], out);
    }

    /// Every drone's frontier target (x, y) in metres, `None` when no block is open; see
    /// [`crate::frontier`].
    pub fn frontier_targets(&self) -> Vec<Option<[f64; 2]>> {
        let mut t = vec![None; self.cfg.n_drones];
        crate::frontier::targets_into(&self.raster, &self.xy, &self.active, &mut t);
        t
    }

    fn observe_with(&self, k: usize, target: Option<[f64; 2]>, out: &mut [f32]) {
        let cfg = &self.cfg;
        let d = &cfg.drones;
        let o = &cfg.observation;
        let z_span = d.z_max_m - d.z_min_m;
        let s = self.states[k];
        let c = |v: f64| v.clamp(-1.0, 1.0) as f32;
        // Shared features land at 0, 1, 2 and 4..8; index 3 is the role flag.
        let mut f = [0f32; STATE_DRONE_FEATURES];
        self.drone_features(k, &mut f);
        out[0..3].copy_from_slice(&f[0..3]);
        out[3] = if k == 0 { 1.0 } else { 0.0 };
        out[4..8].copy_from_slice(&f[3..7]);
        out[8] = c((self.ref_alt_m[k] - d.z_min_m) / z_span);
        out[9] = c((s[2] - self.ref_alt_m[k]) / z_span);
        out[10] = c(self.footprints[k].width() / self.side_at_z_max_m);
        out[11] = c(self.geometry.max_overlap.get(k).copied().unwrap_or(0.0));

        // K nearest neighbours by planar distance, ties by index (deterministic).
        let n = cfg.n_drones;
        let base = OWN_FEATURES;
        crate::with_scratch(n.saturating_sub(1), (0.0f64, 0usize), |order| {
            for (slot, j) in order.iter_mut().zip((0..n).filter(|&j| j != k)) {
                let (dx, dy) = (self.xy[j][0] - s[0], self.xy[j][1] - s[1]);
                *slot = (dx * dx + dy * dy, j);
            }
            order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for slot in 0..o.n_neighbours {
                let f = &mut out[base + slot * NEIGHBOUR_FEATURES..base + (slot + 1) * NEIGHBOUR_FEATURES];
                match order.get(slot) {
                    Some(&(_, j)) => {
                        let sj = self.states[j];
                        f[0] = 1.0;
                        f[1] = c((sj[0] - s[0]) / o.neighbour_range_m);
                        f[2] = c((sj[1] - s[1]) / o.neighbour_range_m);
                        f[3] = c((sj[2] - s[2]) / z_span);
                        f[4] = c(self.geometry.overlap[k * n + j]);
                        f[5] = if j == 0 { 1.0 } else { 0.0 };
                    }
                    None => f.fill(0.0),
                }
            }
        });
        let f0 = self.frontier_index();
        let p0 = f0 - PROGRESS_FEATURES;
        out[p0] = c(self.raster.covered_fraction());
        out[p0 + 1] = c(self.step_count as f64 / self.max_cycles as f64);
        match target {
            Some([tx, ty]) => {
                let b = self.area.bounds();
                let (dx, dy) = (tx - s[0], ty - s[1]);
                let dist = (dx * dx + dy * dy).sqrt();
                let (ux, uy) = if dist > 1e-9 { (dx / dist, dy / dist) } else { (0.0, 0.0) };
                out[f0..f0 + FRONTIER_FEATURES].copy_from_slice(&[1.0, c(ux), c(uy), c(dist / b.width().hypot(b.height()))]);
            }
            None => out[f0..f0 + FRONTIER_FEATURES].fill(0.0),
        }
        let patch0 = f0 + FRONTIER_FEATURES;
        let pc = o.patch_cells;
        self.raster.patch_into(s[0], s[1], pc, o.patch_cell_m, &mut out[patch0..patch0 + pc * pc]);
    }

    /// Observations of all agents, agent-major, into `out` (length N·obs_dim).
    pub fn observe_all(&self, out: &mut [f32]) {
        let d = self.obs_dim();
        let n = self.cfg.n_drones;
        crate::with_scratch(n, None, |targets| {
            crate::frontier::targets_into(&self.raster, &self.xy, &self.active, targets);
            for k in 0..n {
                self.observe_with(k, targets[k], &mut out[k * d..(k + 1) * d]);
            }
        });
    }

    /// The global state for centralised critics (length [`World::state_dim`], values in [−1, 1]):
    /// per drone x/W, y/H, normalised z, velocity / u_max (3), normalised bandwidth; then covered
    /// fraction and step/max_cycles; then an S × S map of covered fractions (row 0 north).
    pub fn state_into(&self, out: &mut [f32]) {
        let cfg = &self.cfg;
        let b = self.area.bounds();
        let c = |v: f64| v.clamp(-1.0, 1.0) as f32;
        for k in 0..cfg.n_drones {
            self.drone_features(k, &mut out[k * STATE_DRONE_FEATURES..(k + 1) * STATE_DRONE_FEATURES]);
        }
        let p0 = STATE_DRONE_FEATURES * cfg.n_drones;
        out[p0] = c(self.raster.covered_fraction());
        out[p0 + 1] = c(self.step_count as f64 / self.max_cycles as f64);
        let sm = cfg.observation.state_map_cells;
        let (cw, ch) = (b.width() / sm as f64, b.height() / sm as f64);
        for r in 0..sm {
            for col in 0..sm {
                let rect = Rect { x0: b.x0 + col as f64 * cw, x1: b.x0 + (col + 1) as f64 * cw, y1: b.y1 - r as f64 * ch, y0: b.y1 - (r + 1) as f64 * ch };
                out[p0 + 2 + r * sm + col] = self.raster.map_fraction(&rect).unwrap_or(0.0) as f32;
            }
        }
    }

    /// The SPEC §4 metrics so far.
    pub fn metrics(&self) -> MetricsReport {
        let cfg = &self.cfg;
        let m = &self.metrics;
        let steps = self.step_count;
        let dt = cfg.dt_s;
        let coverage = self.raster.covered_fraction();
        let horizon = self.max_cycles.max(steps) as f64;
        let auc = if steps == 0 {
            0.0
        } else {
            (m.coverage_curve.iter().map(|&v| v as f64).sum::<f64>() + (horizon - steps as f64) * coverage) / horizon
        };
        let n = cfg.n_drones as f64;
        let t_lb = self.area.area_m2() / (n * footprint_side_m(cfg.drones.z_max_m, self.fov_rad) * cfg.drones.leader_u_max_xy_mps);
        MetricsReport {
            steps,
            sim_time_s: steps as f64 * dt,
            coverage,
            coverage_auc: auc,
            time_to_90_s: m.t_90_s,
            time_to_95_s: m.t_95_s,
            time_to_99_s: m.t_99_s,
            time_to_target_s: m.t_target_s,
            mean_quality: self.raster.mean_quality(),
            altitude_rmse_m: (m.alt_count > 0).then(|| (m.alt_sq_sum / m.alt_count as f64).sqrt()),
            altitude_rmse_after_s: ALTITUDE_RMSE_AFTER_S,
            stitchable_fraction: if steps == 0 { 0.0 } else { m.stitch_steps as f64 / steps as f64 },
            mean_neighbour_overlap: if steps == 0 { 0.0 } else { m.overlap_sum / steps as f64 },
            min_distance_m: m.min_distance_m.is_finite().then_some(m.min_distance_m),
            unsafe_steps: m.unsafe_steps,
            path_length_m: m.path_length_m,
            path_length_per_drone_m: m.path_length_m / n,
            t_lower_bound_s: t_lb,
            efficiency: m.t_target_s.map(|t| t_lb / t),
            coverage_curve: m.coverage_curve.clone(),
        }
    }

    // ----- read access for controllers, renderers and bindings -----

    pub fn config(&self) -> &ScenarioConfig {
        &self.cfg
    }
    pub fn area(&self) -> &Area {
        &self.area
    }
    pub fn n_drones(&self) -> usize {
        self.cfg.n_drones
    }
    pub fn phase(&self) -> Phase {
        self.phase
    }
    pub fn step_count(&self) -> u64 {
        self.step_count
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
        &self.states
    }
    /// Velocities applied in the last step, m/s.
    pub fn velocities(&self) -> &[[f64; 3]] {
        &self.velocities
    }
    pub fn footprints(&self) -> &[Rect] {
        &self.footprints
    }
    /// Available bandwidth b_i at each drone, kbit/s.
    pub fn bandwidth_kbps(&self) -> &[f64] {
        &self.bandwidth_kbps
    }
    /// H(b_i) of (17) at each drone, metres.
    pub fn reference_altitudes_m(&self) -> &[f64] {
        &self.ref_alt_m
    }
    /// Quality each drone streams at now.
    pub fn qualities(&self) -> &[f64] {
        &self.qualities
    }
    pub fn u_max(&self) -> &[[f64; 3]] {
        &self.u_max
    }
    pub fn geometry(&self) -> &SwarmGeometry {
        &self.geometry
    }
    pub fn raster(&self) -> &CoverageRaster {
        &self.raster
    }
    pub fn field(&self) -> &dyn BandwidthField {
        self.field.as_ref()
    }
    pub fn altitude_map(&self) -> &AltitudeMap {
        &self.altmap
    }
    pub fn fov_rad(&self) -> f64 {
        self.fov_rad
    }
    pub fn last_info(&self) -> &StepInfo {
        &self.last
    }
    /// Simulated time, seconds.
    pub fn time_s(&self) -> f64 {
        self.step_count as f64 * self.cfg.dt_s
    }
    /// Bandwidth sampled on a `ny × nx` grid of cell centres (row 0 at y = 0), for rendering.
    pub fn bandwidth_grid(&self, nx: usize, ny: usize) -> Vec<f64> {
        let b = self.area.bounds();
        let t = self.time_s();
        let mut out = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let x = b.x0 + (i as f64 + 0.5) * b.width() / nx as f64;
                let y = b.y0 + (j as f64 + 0.5) * b.height() / ny as f64;
                out.push(self.field.bandwidth_kbps(x, y, t));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
