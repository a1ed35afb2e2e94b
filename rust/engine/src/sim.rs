//! The simulation core of one environment: drone dynamics with the geofence, the map, the
//! bandwidth field, the coverage raster and the pair geometry. It knows nothing of rewards,
//! observations or episodes' ends; those are scenario rules ([`crate::scenario`]).

use std::sync::Arc;
use crate::bandwidth::{make_episode_field, AltitudeMap, BandwidthField};
use crate::config::ScenarioConfig;
use crate::coverage::{CoverageDelta, CoverageRaster};
use crate::dynamics::{input_bounds, integrate, integrate_on_map, scale_action, Role};
use crate::geometry::{footprint_side_m, Area, Rect};
use crate::map::{mask, Map};
use crate::overlap::{analyze_with, SwarmGeometry};
use crate::quality::QualityModel;
use crate::rng::SimRng;
use crate::spatial::{DroneGrid, GRID_MIN_DRONES};

/// What the core did in one step, besides the state it keeps.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Advance {
    /// Summed 3-D path length of the drones this step, metres.
    pub path_m: f64,
    /// Coverage gained this step.
    pub delta: CoverageDelta,
    /// Drones stopped by the geofence this step.
    pub geofence_hits: usize,
}

/// The simulation core.
#[derive(Debug)]
pub struct Sim {
    /// The config, one copy shared by a batch's envs (a step reads it in every env).
    pub(crate) cfg: Arc<ScenarioConfig>,
    /// The map as configured; `map` is this episode's (with procedural zones). Boxed, like
    /// the other fields a step does not read (`rng`), to keep the world's own bytes few.
    pub(crate) base_map: Box<Map>,
    pub(crate) map: Map,
    pub(crate) area: Area,
    pub(crate) fov_rad: f64,
    /// tan(φ/2), so a footprint side is 2·z·tan(φ/2) without a `tan` per drone and step.
    pub(crate) tan_half_fov: f64,
    /// L(z_max) (observation normaliser).
    pub(crate) side_at_z_max_m: f64,
    pub(crate) altmap: AltitudeMap,
    pub(crate) quality: QualityModel,
    pub(crate) field: Box<dyn BandwidthField>,
    pub(crate) raster: CoverageRaster,
    /// Boxed with `episode_rng`, as a step seldom draws: the world's own bytes, which a batch
    /// step asks the cache for, stay those a step reads.
    pub(crate) rng: Box<SimRng>,
    /// The RNG as it was when this episode began (before the field was drawn): a snapshot
    /// rebuilds the episode's field, map and rules from it (see [`crate::snapshot`]).
    pub(crate) episode_rng: Box<SimRng>,
    /// Per drone, the input bounds (6) of its role now.
    pub(crate) u_max: Vec<[f64; 3]>,
    /// The bounds the current step's actions were chosen under (`u_max` before the rules'
    /// `before_step`): a role that passes in that hook (a leader failing or turning home) applies
    /// from the next step, so a drone flies the velocity its controller normalised.
    pub(crate) step_u_max: Vec<[f64; 3]>,
    /// Whether each drone is in the mission (flying); rules take drones out (failures, batteries)
    /// through [`Sim::set_active`]. An inactive drone does not move, cover, or count in the pair
    /// geometry, the neighbour blocks and the frontier ownership.
    pub(crate) active: Vec<bool>,
    /// Whether every drone is active (the paper's case: the fast paths stay bit-identical).
    pub(crate) all_active: bool,
    /// Whether each drone is flying home (`[battery]`: below the reserve); such a drone leads
    /// only when every active drone is returning. All `false` without batteries.
    pub(crate) returning: Vec<bool>,
    /// The leader: the lowest-index active drone not returning home (else the lowest-index
    /// active one; drone 0 unless it left the mission; 0 when none is left). Its input bounds are
    /// the leader's of (6).
    pub(crate) leader: usize,
    pub(crate) states: Vec<[f64; 3]>,
    pub(crate) velocities: Vec<[f64; 3]>,
    pub(crate) footprints: Vec<Rect>,
    pub(crate) xy: Vec<[f64; 2]>,
    /// Positions as observations and controllers see them (the true ones plus the rules'
    /// measurement errors, [`crate::scenario::Rules::measure`]) and their (x, y).
    pub(crate) measured: Vec<[f64; 3]>,
    pub(crate) measured_xy: Vec<[f64; 2]>,
    pub(crate) bandwidth_kbps: Vec<f64>,
    pub(crate) ref_alt_m: Vec<f64>,
    pub(crate) qualities: Vec<f64>,
    pub(crate) geometry: SwarmGeometry,
    /// Per drone, the coverage it added in the last step (cells reached by two footprints first
    /// in the same step count for the lower index) and whether the geofence stopped it.
    pub(crate) drone_delta: Vec<CoverageDelta>,
    pub(crate) geofence_hit: Vec<bool>,
    /// The drones' planar positions bucketed for neighbour and ownership queries; kept from
    /// [`GRID_MIN_DRONES`] drones on (below, the queries scan all drones and never read it).
    pub(crate) grid: DroneGrid,
    /// The drone grid of the measured positions, kept only under GPS error (else `grid`).
    measured_grid: Box<DroneGrid>,
    /// Reused buffers of the active drones' geometry (`refresh_geometry_of_active`).
    active_scratch: Box<ActiveScratch>,
    pub(crate) step_count: u64,
    /// Exact coverable area of this episode's map, m².
    pub(crate) coverable_area_m2: f64,
}

/// The active drones' indices, positions and footprints, and their geometry.
#[derive(Clone, Debug, Default)]
struct ActiveScratch {
    idx: Vec<usize>,
    xy: Vec<[f64; 2]>,
    fp: Vec<Rect>,
    geometry: SwarmGeometry,
}

impl Sim {
    /// The core of a validated config.
    pub fn new(cfg: ScenarioConfig) -> Sim {
        Sim::shared(Arc::new(cfg))
    }

    /// [`Sim::new`] over a config shared with other envs.
    pub(crate) fn shared(cfg: Arc<ScenarioConfig>) -> Sim {
        let n = cfg.n_drones;
        let base_map = Map::from_config(&cfg);
        let b = base_map.bounds();
        let area = Area::Rectangle { width_m: b.x1, height_m: b.y1 };
        let mut rng = SimRng::seed_from_u64(0);
        let field = make_episode_field(&cfg, &area, &mut rng);
        let raster = CoverageRaster::new(&area, cfg.coverage.cell_m, cfg.coverage.map_cell_m, n)
            .with_blocks(cfg.observation.frontier_cell_m, cfg.observation.frontier_open_below);
        let u_max: Vec<[f64; 3]> = (0..n).map(|i| input_bounds(&cfg.drones, Role::of(i))).collect();
        let mut sim = Sim {
            fov_rad: cfg.drones.fov_deg.to_radians(),
            tan_half_fov: (0.5 * cfg.drones.fov_deg.to_radians()).tan(),
            side_at_z_max_m: footprint_side_m(cfg.drones.z_max_m, cfg.drones.fov_deg.to_radians()),
            altmap: AltitudeMap::new(&cfg.bandwidth, &cfg.drones),
            quality: QualityModel::from_config(&cfg.quality),
            coverable_area_m2: area.area_m2(),
            map: base_map.clone(),
            base_map: Box::new(base_map),
            area,
            field,
            raster,
            episode_rng: Box::new(rng.clone()),
            rng: Box::new(rng),
            step_u_max: u_max.clone(),
            u_max,
            active: vec![true; n],
            all_active: true,
            returning: vec![false; n],
            leader: 0,
            states: vec![[0.0; 3]; n],
            velocities: vec![[0.0; 3]; n],
            footprints: vec![Rect { x0: 0.0, y0: 0.0, x1: 0.0, y1: 0.0 }; n],
            xy: vec![[0.0; 2]; n],
            measured: vec![[0.0; 3]; n],
            measured_xy: vec![[0.0; 2]; n],
            bandwidth_kbps: vec![0.0; n],
            ref_alt_m: vec![0.0; n],
            qualities: vec![0.0; n],
            geometry: SwarmGeometry::default(),
            drone_delta: vec![CoverageDelta::default(); n],
            geofence_hit: vec![false; n],
            grid: DroneGrid::default(),
            measured_grid: Box::default(),
            active_scratch: Box::default(),
            step_count: 0,
            cfg,
        };
        if !sim.map.plain {
            sim.set_map((*sim.base_map).clone());
        }
        sim
    }

    /// Re-seeds (with `Some`) and draws this episode's bandwidth field.
    pub(crate) fn begin_episode(&mut self, seed: Option<u64>) {
        if let Some(s) = seed {
            *self.rng = SimRng::seed_from_u64(s);
        }
        self.episode_rng.clone_from(&self.rng);
        self.field = make_episode_field(&self.cfg, &self.area, &mut self.rng);
    }

    /// Makes `map` this episode's map: the raster's coverable cells and the coverable area
    /// follow it. Clears the raster.
    pub(crate) fn set_map(&mut self, map: Map) {
        let (nx, ny) = self.raster.dims();
        self.raster.set_blocked(Some(mask::blocked_cells(&map, nx, ny, self.raster.cell_m())));
        self.coverable_area_m2 = map.coverable_area_m2();
        self.map = map;
    }

    /// Puts the drones at `starts` (x, y) at the start altitude, at rest, in the mission or not
    /// as `active` says, and covers the first footprints of those in it.
    pub(crate) fn place(&mut self, starts: &[[f64; 2]], active: &[bool]) {
        self.raster.reset();
        for (k, p) in starts.iter().enumerate() {
            self.states[k] = [p[0], p[1], self.cfg.drones.z_start_m];
            self.velocities[k] = [0.0; 3];
            self.active[k] = active[k];
            self.returning[k] = false;
        }
        self.refresh_roles();
        self.step_count = 0;
        self.refresh_and_cover();
    }

    /// Recomputes footprints, bandwidth, H and quality at the current positions, applies the
    /// footprints to the raster and updates the swarm geometry.
    pub(crate) fn refresh_and_cover(&mut self) -> CoverageDelta {
        let t = self.step_count as f64 * self.cfg.dt_s;
        let mut delta = CoverageDelta::default();
        self.drone_delta.fill(CoverageDelta::default());
        self.field.bandwidth_many_kbps(&self.states, t, &mut self.bandwidth_kbps);
        for k in 0..self.cfg.n_drones {
            let s = self.states[k];
            let fp = self.footprint_at(&s);
            let b = self.bandwidth_kbps[k];
            self.footprints[k] = fp;
            self.xy[k] = [s[0], s[1]];
            self.ref_alt_m[k] = self.altmap.reference_altitude_m(b);
            self.qualities[k] = self.quality.quality(b, fp.width());
            if self.active[k] && !crate::phases::skipped(crate::phases::Skip::FOOTPRINT_UPDATE) {
                // Drones update in index order: a cell two footprints reach first in the same
                // step is credited to the lower index.
                let d = self.raster.update(k, &fp, self.qualities[k], self.step_count as u32);
                self.drone_delta[k] = d;
                delta.add(d);
            }
        }
        self.raster.finish_step();
        self.refresh_geometry();
        delta
    }

    /// Rebuilds the drone grid and the swarm geometry from the current positions and footprints.
    /// With drones out of the mission the geometry is that of the active ones (their pair terms,
    /// overlap graph and minimum distance), spread back to all indices (zeros for the others).
    pub(crate) fn refresh_geometry(&mut self) {
        if self.keeps_grids() {
            self.grid.rebuild(&self.xy);
        }
        if self.all_active {
            analyze_with(&self.xy, &self.footprints, self.cfg.drones.r_safe_m, Some(&self.grid), &mut self.geometry);
        } else {
            self.refresh_geometry_of_active();
        }
    }

    fn refresh_geometry_of_active(&mut self) {
        let n = self.cfg.n_drones;
        let sc = &mut self.active_scratch;
        sc.idx.clear();
        sc.idx.extend((0..n).filter(|&k| self.active[k]));
        sc.xy.clear();
        sc.xy.extend(sc.idx.iter().map(|&k| self.xy[k]));
        sc.fp.clear();
        sc.fp.extend(sc.idx.iter().map(|&k| self.footprints[k]));
        let g = &mut sc.geometry;
        analyze_with(&sc.xy, &sc.fp, self.cfg.drones.r_safe_m, None, g);
        let m = sc.idx.len();
        let out = &mut self.geometry;
        out.overlap.clear();
        out.overlap.resize(n * n, 0.0);
        out.max_overlap.clear();
        out.max_overlap.resize(n, 0.0);
        for (a, &i) in sc.idx.iter().enumerate() {
            out.max_overlap[i] = g.max_overlap[a];
            for (b, &j) in sc.idx.iter().enumerate() {
                out.overlap[i * n + j] = g.overlap[a * m + b];
            }
        }
        (out.stitchable, out.min_distance_m, out.unsafe_pairs, out.mean_neighbour_overlap) = (g.stitchable, g.min_distance_m, g.unsafe_pairs, g.mean_neighbour_overlap);
    }

    /// Takes drone `k` into (`true`) or out of the mission; the leader's role passes to the
    /// lowest-index active drone.
    pub(crate) fn set_active(&mut self, k: usize, on: bool) {
        if self.active[k] != on {
            self.active[k] = on;
            self.returning[k] = false;
            if !on {
                self.velocities[k] = [0.0; 3];
            }
            self.refresh_roles();
        }
    }

    /// Marks drone `k` as flying home (or not); the leader's role passes to the lowest-index
    /// active drone not returning.
    pub(crate) fn set_returning(&mut self, k: usize, on: bool) {
        if self.returning[k] != on {
            self.returning[k] = on;
            self.refresh_roles();
        }
    }

    /// Whether drone `k` is flying home (`[battery]`: below the reserve).
    pub fn is_returning(&self, k: usize) -> bool {
        self.returning[k]
    }

    /// `all_active`, the leader and the per-role input bounds (6) from `active`.
    pub(crate) fn refresh_roles(&mut self) {
        self.all_active = self.active.iter().all(|&a| a);
        let (act, ret) = (&self.active, &self.returning);
        self.leader = (0..act.len()).find(|&k| act[k] && !ret[k]).or_else(|| act.iter().position(|&a| a)).unwrap_or(0);
        for k in 0..self.cfg.n_drones {
            let role = if k == self.leader { Role::Leader } else { Role::Follower };
            self.u_max[k] = input_bounds(&self.cfg.drones, role);
        }
    }

    /// Number of drones in the mission.
    pub fn n_active(&self) -> usize {
        if self.all_active { self.cfg.n_drones } else { self.active.iter().filter(|&&a| a).count() }
    }

    /// Whether drone `k` is in the mission.
    pub fn is_active(&self, k: usize) -> bool {
        self.active[k]
    }

    /// The camera footprint of a drone at `s`: = `geometry::footprint(s, fov)` bit for bit
    /// (2·z·tan(φ/2) in the same order), with tan(φ/2) computed once.
    #[inline]
    pub(crate) fn footprint_at(&self, s: &[f64; 3]) -> Rect {
        Rect::square(s[0], s[1], 2.0 * s[2] * self.tan_half_fov)
    }

    /// Asks the cache for the per-drone vectors a step reads and writes (the footprints,
    /// activity and states first: the next env's prefetch reads them), the boxed field's own
    /// bytes and the raster's small vectors
    /// ([`World::prefetch_fields`](crate::world::World::prefetch_fields)).
    pub(crate) fn prefetch_per_drone(&self) {
        crate::prefetch::slice(&self.footprints);
        crate::prefetch::slice(&self.active);
        crate::prefetch::slice(&self.states);
        crate::prefetch::object(&*self.field);
        for v in [&self.u_max, &self.step_u_max, &self.velocities, &self.measured] {
            crate::prefetch::slice(v);
        }
        for v in [&self.xy, &self.measured_xy] {
            crate::prefetch::slice(v);
        }
        for v in [&self.bandwidth_kbps, &self.ref_alt_m, &self.qualities] {
            crate::prefetch::slice(v);
        }
        crate::prefetch::slice(&self.returning);
        crate::prefetch::slice(&self.geofence_hit);
        crate::prefetch::slice(&self.drone_delta);
        self.geometry.prefetch();
        self.raster.prefetch_bookkeeping();
    }

    /// The current leader (lowest-index active drone).
    pub fn leader(&self) -> usize {
        self.leader
    }

    /// Moves every active drone by its normalised action (checked finite by the caller): the
    /// velocity u_i = a_i ⊙ u_max(role) (6), plus the air's velocity `air[i]` when given,
    /// integrated by (3) with the limits (4) and the geofence; then covers the new footprints.
    pub(crate) fn advance(&mut self, actions: &[[f64; 3]], air: Option<&[[f64; 3]]>) -> Advance {
        let dt = self.cfg.dt_s;
        let mut out = Advance::default();
        for k in 0..self.cfg.n_drones {
            self.geofence_hit[k] = false;
            if !self.active[k] {
                self.velocities[k] = [0.0; 3];
                continue;
            }
            let mut u = scale_action(&actions[k], &self.step_u_max[k]);
            if let Some(w) = air {
                u = [u[0] + w[k][0], u[1] + w[k][1], u[2] + w[k][2]];
            }
            let (applied, hit) = if self.map.plain {
                integrate(&mut self.states[k], &u, dt, &self.cfg.drones, &self.area)
            } else {
                integrate_on_map(&mut self.states[k], &u, dt, &self.cfg.drones, &self.map)
            };
            out.path_m += dt * (applied[0] * applied[0] + applied[1] * applied[1] + applied[2] * applied[2]).sqrt();
            out.geofence_hits += hit as usize;
            self.geofence_hit[k] = hit;
            self.velocities[k] = applied;
        }
        self.step_count += 1;
        out.delta = self.refresh_and_cover();
        out
    }

    /// RMS over the active drones of z − H(b), metres (0 when none is active).
    pub(crate) fn altitude_rms_error_m(&self) -> f64 {
        let n = self.n_active();
        if n == 0 {
            return 0.0;
        }
        (self.altitude_sq_sum_m2() / n as f64).sqrt()
    }

    /// Σ over the active drones of (z − H(b))², m².
    pub(crate) fn altitude_sq_sum_m2(&self) -> f64 {
        let act = &self.active;
        self.states.iter().zip(&self.ref_alt_m).enumerate().filter(|(k, _)| act[*k]).map(|(_, (s, z))| (s[2] - z).powi(2)).sum::<f64>()
    }

    /// Sets the measured positions to the true ones (the rules then add their errors).
    pub(crate) fn reset_measured(&mut self) {
        self.measured.copy_from_slice(&self.states);
    }

    /// The (x, y) of the measured positions, after the rules have measured.
    pub(crate) fn finish_measured(&mut self) {
        for (xy, m) in self.measured_xy.iter_mut().zip(&self.measured) {
            *xy = [m[0], m[1]];
        }
        if self.cfg.wind.has_gps_error() && self.keeps_grids() {
            self.measured_grid.rebuild(&self.measured_xy);
        }
    }

    /// Whether the drone grids are kept: from [`GRID_MIN_DRONES`] drones on, where the queries
    /// read them.
    fn keeps_grids(&self) -> bool {
        self.cfg.n_drones >= GRID_MIN_DRONES
    }

    /// The drone grid of `measured_xy`.
    pub(crate) fn measured_grid(&self) -> &DroneGrid {
        if self.cfg.wind.has_gps_error() { &self.measured_grid } else { &self.grid }
    }

    /// Features shared by observations and `state()`: measured x/W, y/H, normalised z, velocity / u_max
    /// (3 values) and normalised bandwidth, written to `f[0..7]`.
    pub(crate) fn drone_features(&self, k: usize, f: &mut [f32]) {
        let cfg = &self.cfg;
        let d = &cfg.drones;
        let b = self.area.bounds();
        let s = self.measured[k];
        let c = |v: f64| v.clamp(-1.0, 1.0) as f32;
        f[0] = c((s[0] - b.x0) / b.width());
        f[1] = c((s[1] - b.y0) / b.height());
        f[2] = c((s[2] - d.z_min_m) / (d.z_max_m - d.z_min_m));
        for a in 0..3 {
            f[3 + a] = c(self.velocities[k][a] / self.u_max[k][a]);
        }
        f[6] = ((self.bandwidth_kbps[k] - cfg.bandwidth.b_min_kbps) / (cfg.bandwidth.b_max_kbps - cfg.bandwidth.b_min_kbps)).clamp(0.0, 1.0) as f32;
    }

    /// Simulated time, seconds.
    pub fn time_s(&self) -> f64 {
        self.step_count as f64 * self.cfg.dt_s
    }
}
