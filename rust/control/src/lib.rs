//! # swarmcover-control — the paper's reference controller
//!
//! The leader runs the bandwidth-aware lawnmower planner (Algorithm 1, [`planner`]); every drone
//! solves its own NMPC (2)–(16) ([`nmpc`]) with the others' predicted trajectories as parameters
//! ("partially distributed"); the swarm switches between Tracking and Recovery ([`machine`]) and
//! J_f runs over the chain graph ([`graph`]). [`ReferenceController::act`] turns a
//! [`swarmcover::World`] into the normalised actions a = u/u_max that `World::step` expects.
//!
//! | module | what | paper |
//! |---|---|---|
//! | [`nmpc`] | condensed Gauss–Newton QP, Clarabel, fallback | (2)–(16) |
//! | [`planner`] | union shape, explored polygon, p, d_x/d_y, turning, flip; cells, tour and transits on maps | Algorithm 1, §III |
//! | [`machine`] | Tracking/Recovery hysteresis | §II-C, SPEC §2 |
//! | [`graph`] | chain graph of J_f | §II-C, SPEC §2.3 |
//! | [`separation`] | (5) as linearised rows, priority order | (5) |
//! | [`keep_out`] | zones and outline as linearised rows, roof floor | (4), maps |
//!
//! ## Departures from the paper / SPEC
//!
//! R_i of J_l, J_f from the predicted altitude (a parameter, [`FormationAltitude::Decoupled`]);
//! a smooth norm √(‖d‖² + ε²), ε = 1 cm; detachment by the MST bottleneck of ρ over all pairs
//! with thresholds above the safety floor; (5) by prioritised planning (hard rows against the
//! committed plans of the drones solved earlier, [`separation`]); the map's zones as hard rows
//! ([`keep_out`]); the area as a state constraint;
//! γ = 15 as in the paper. The measurements behind each are in `docs/decisions.md`.
//!
//! The **bandwidth-blind** variant ([`Variant::Blind`]) is identical except that every drone's
//! reference altitude is fixed (`nmpc.blind_altitude_m`, default z_max) instead of H(b) (17).
//!
//! ```
//! use swarmcover::{ScenarioConfig, World};
//! use swarmcover_control::{ReferenceController, Variant};
//! let cfg = ScenarioConfig::default();
//! let mut world = World::new(cfg.clone()).unwrap();
//! world.reset(Some(1));
//! let mut ctl = ReferenceController::new(&cfg, Variant::BandwidthAware).unwrap();
//! for _ in 0..20 {
//!     let a = ctl.act(&world).unwrap();
//!     world.step(&a).unwrap();
//! }
//! assert!(ctl.stats().steps == 20 && ctl.stats().fallbacks == 0);
//! ```

pub mod active_set;
pub mod detour;
pub mod error;
pub mod graph;
pub mod homing;
pub mod keep_out;
pub mod machine;
pub mod nmpc;
pub mod planner;
pub mod separation;
mod swarm;
pub mod wind;

use serde::{Deserialize, Serialize};
use swarmcover::{ScenarioConfig, World};

pub use error::ControlError;
use machine::{detachment_excess, DetachmentPairs, StateMachine, SwarmState};
use nmpc::{NmpcProblem, NmpcSolution, SolverSettings};
use planner::Planner;

/// Steps the leader holds after a follower's hard rows took slack (1 s at the paper's T_s): a
/// hold of one step let the leader creep on at every other step into a queue of followers
/// that had no room to clear.
pub const HOLD_STEPS: u32 = 10;

/// Which reference altitude the drones track.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Variant {
    /// z̄_i = H(b_i) of (17): the paper's controller.
    BandwidthAware,
    /// z̄_i fixed (`nmpc.blind_altitude_m`, default z_max).
    Blind,
}

/// How the own footprint radius R_i enters J_l (13) and J_f (16).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum FormationAltitude {
    /// R_i(k) = z_i(k)·tan(φ/2) of the decision: the paper literally. The follower can then
    /// meet the formation distance by changing altitude instead of position.
    Coupled,
    /// R_i(k) from the drone's predicted altitude (the linearisation point), a parameter: the
    /// formation terms act on the position only and J_z alone sets the altitude (default).
    Decoupled,
}

/// Counts and figures of the controller, for callers and reports.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ControllerStats {
    pub steps: u64,
    pub steps_in_recovery: u64,
    /// Current state: true = Recovery (S), false = Tracking (T).
    pub recovery: bool,
    /// max ρ_ij seen by the state machine at the last step.
    pub max_rho: f64,
    pub solves: u64,
    /// QPs by outcome.
    pub qp_unconstrained: u64,
    pub qp_box_active_set: u64,
    /// Solved by the dense active-set solver ([`active_set`]; Clarabel not called).
    pub qp_active_set: u64,
    pub qp_solved: u64,
    pub qp_almost_solved: u64,
    pub qp_failed: u64,
    /// Solves that used the fallback input.
    pub fallbacks: u64,
    pub clarabel_calls: u64,
    pub ipm_iterations: u64,
    /// Factorisations of the active-set solver in its certified solves.
    pub active_set_iterations: u64,
    /// Solves in which the slack of a hard row ((5) against a committed drone, or a zone) was
    /// > 1e-6 m: the linearised constraint could not be met.
    pub slack_active: u64,
    pub max_slack_m: f64,
    /// Solves in which a follower entered the cell of a drone solved after it (soft row with
    /// slack; that drone then gives way, `separation` module docs).
    pub yields: u64,
    /// Solves in which a follower took slack on a buffer row (`nmpc.separation_buffer_m`): it
    /// came nearer a committed drone than 2·R_safe plus the buffer, not nearer than 2·R_safe.
    pub buffer_used: u64,
    /// Steps solved again because a follower was caught between drones solved before it and
    /// could not meet (5) at k = 1; it then solves ahead of the earliest of them (`swarm`
    /// module).
    pub reorders: u64,
    /// Steps in which the leader held its position because a follower's hard rows took slack
    /// within the last [`HOLD_STEPS`] steps (it was squeezed between the leader and a drone, a
    /// zone or the outline).
    pub leader_holds: u64,
    /// Steps of a drone flying home (`[battery]`) whose action was changed after the
    /// formation's step so as to keep d_safe from every drone's next position
    /// ([`homing::yield_to_next_positions`]).
    pub homing_yields: u64,
    /// Planner reference point X̄ for the next step and its last p / turning flag / flip count.
    pub reference_xy: [f64; 2],
    pub last_p_pct: f64,
    pub turning: bool,
    pub flip: u64,
    /// Explored-polygon area and vertex count (planner cost indicators; the count is refreshed
    /// every 50 steps).
    pub explored_area_m2: f64,
    pub explored_vertices: u64,
    /// The map planner's tour: cells of the decomposition, cells swept, cells skipped as
    /// unreachable, steps spent in transit between cells (all 0 on the plain rectangle).
    pub plan_cells: u64,
    pub plan_cells_done: u64,
    pub plan_cells_unreachable: u64,
    pub transit_steps: u64,
    /// Clean-up goals (the leader's frontier targets) flown to after the tour.
    pub cleanup_goals: u64,
    /// Clean-up goals given up (they repeated, ground the swarm could not finish from the free
    /// space, or lay out of its reach); their frontier blocks are skipped from then on.
    pub cleanup_skipped: u64,
    /// Wall time spent in the planner and in the NMPC solves, seconds (profiling only; never
    /// used in a decision).
    pub planner_time_s: f64,
    pub nmpc_time_s: f64,
    /// Smallest planar distance between two followers seen by `act` (∞ below two followers).
    pub min_follower_distance_m: f64,
    /// Smallest leader–follower distance seen (the leader ignores (5)).
    pub min_leader_distance_m: f64,
    /// Planner steps in Tracking outside the turning phase, and how many had L_p ≤ p ≤ H_p.
    pub p_samples: u64,
    pub p_in_band: u64,
    /// Altitude tracking after each drone's initial climb (first |z − z̄| < 0.1 m): RMS of
    /// z − z̄, and RMS of z − z*, where z* is the reference followed as fast as (6) allows
    /// (z* ← z* + clip(z̄ − z*, ±u_z,max·T_s), from the start altitude): the part of the error
    /// the controller is responsible for, since H(b) jumps by up to z_max − z_min between
    /// bandwidth cells and u_z ≤ 0.1 m/s.
    pub altitude_rmse_after_climb_m: f64,
    pub altitude_rmse_vs_rate_limited_m: f64,
    #[serde(skip)]
    alt_sq: f64,
    #[serde(skip)]
    alt_rl_sq: f64,
    #[serde(skip)]
    alt_n: u64,
    #[serde(skip)]
    z_star: Vec<f64>,
    #[serde(skip)]
    climbed: Vec<bool>,
}

/// Largest NMPC weight the controller accepts: with weights up to this, the QP's Hessian and
/// gradient stay finite for every state the engine allows (area side ≤ 1e6 m).
pub const MAX_WEIGHT: f64 = 1e6;
/// Largest slack penalty the controller accepts (the L1 price of one metre of slack).
pub const MAX_SLACK_PENALTY: f64 = 1e9;

/// The controller's own limits on a config the engine accepted, each error naming the field:
/// N_c ≤ 4; the leader has no leader, so J_l (w_l) is not one of its costs; weights and the
/// slack penalty bounded so that every QP stays finite.
pub fn check_nmpc_config(m: &swarmcover::config::NmpcConfig) -> Result<(), ControlError> {
    let bad = |f: &str, why: &str| Err(ControlError::Config(format!("nmpc.{f}: {why}")));
    if m.n_c > 4 {
        return bad("n_c", "the controller supports n_c <= 4");
    }
    for (name, w, leader) in [
        ("leader_tracking", &m.leader_tracking, true),
        ("leader_recovery", &m.leader_recovery, true),
        ("follower_tracking", &m.follower_tracking, false),
        ("follower_recovery", &m.follower_recovery, false),
    ] {
        if leader && w.w_l != 0.0 {
            return bad(&format!("{name}.w_l"), "must be 0: the leader has no leader to keep a distance to (J_l is a follower cost)");
        }
        for (f, v) in [("w_l", w.w_l), ("w_p", w.w_p), ("w_f", w.w_f), ("w_z", w.w_z), ("w_u", w.w_u), ("w_du", w.w_du)] {
            if v > MAX_WEIGHT {
                return bad(&format!("{name}.{f}"), &format!("must be at most {MAX_WEIGHT:e} (got {v})"));
            }
        }
    }
    if m.slack_penalty > MAX_SLACK_PENALTY {
        return bad("slack_penalty", &format!("must be at most {MAX_SLACK_PENALTY:e} (got {})", m.slack_penalty));
    }
    Ok(())
}

/// The paper's reference controller for one world.
#[derive(Debug)]
pub struct ReferenceController {
    cfg: ScenarioConfig,
    variant: Variant,
    n: usize,
    tan_half: f64,
    settings: SolverSettings,
    planner: Planner,
    machine: StateMachine,
    /// Each drone's last solution U (3·N_c), the source of its predicted trajectory.
    plans: Vec<Vec<f64>>,
    /// Input each drone applied last step (u(−1) of J_Δu).
    applied: Vec<[f64; 3]>,
    /// Each drone's active rows at its last solve (keys, [`NmpcSolution::active_set`]): the warm
    /// start of its next active-set solve.
    active_sets: Vec<Vec<u64>>,
    /// Steps the leader still holds: [`HOLD_STEPS`] from the last step at which a follower's
    /// hard rows took slack.
    hold_left: u32,
    last_world_step: Option<u64>,
    stats: ControllerStats,
    record: bool,
    recorded: Vec<(NmpcProblem, NmpcSolution)>,
    detachment: DetachmentPairs,
    force_next: Option<SwarmState>,
    formation_altitude: FormationAltitude,
    /// Wind feed-forward (`nmpc.wind_observer_tau_s`; off in the paper).
    wind: Option<wind::WindObserver>,
}

impl ReferenceController {
    /// A controller for worlds of this config (validated here).
    pub fn new(cfg: &ScenarioConfig, variant: Variant) -> Result<Self, ControlError> {
        cfg.validate()?;
        let n = cfg.n_drones;
        let m = &cfg.nmpc;
        check_nmpc_config(m)?;
        Ok(ReferenceController {
            variant,
            n,
            tan_half: (0.5 * cfg.drones.fov_deg.to_radians()).tan(),
            settings: SolverSettings {
                tol: m.solver_tol,
                max_iter: m.solver_max_iter,
                qp_iterations: m.qp_iterations,
                step_tol: 1e-9,
                active_set: true,
            },
            // Built for the static map; procedural zones are drawn at reset, and `act` rebuilds
            // the planner when the world's map differs.
            planner: Planner::new(cfg, &swarmcover::map::Map::from_config(cfg))?,
            machine: StateMachine::new(m.rho_enter, m.rho_exit),
            plans: vec![vec![0.0; 3 * m.n_c]; n],
            applied: vec![[0.0; 3]; n],
            active_sets: vec![vec![]; n],
            hold_left: 0,
            last_world_step: None,
            stats: ControllerStats::default(),
            record: false,
            recorded: vec![],
            detachment: DetachmentPairs::SpanningTree,
            force_next: None,
            formation_altitude: FormationAltitude::Decoupled,
            wind: m.wind_observer_tau_s.map(|tau| wind::WindObserver::new(n, cfg.dt_s, tau)),
            cfg: cfg.clone(),
        })
    }

    /// Chooses the pairs of the detachment rule (default [`DetachmentPairs::SpanningTree`]).
    pub fn set_detachment_pairs(&mut self, pairs: DetachmentPairs) {
        self.detachment = pairs;
    }

    /// Chooses how R_i enters the formation costs (default [`FormationAltitude::Decoupled`]).
    pub fn set_formation_altitude(&mut self, f: FormationAltitude) {
        self.formation_altitude = f;
    }

    pub fn variant(&self) -> Variant {
        self.variant
    }
    pub fn config(&self) -> &ScenarioConfig {
        &self.cfg
    }

    /// Forgets everything of the episode (call after `World::reset`; `act` also does it when the
    /// world's step counter went backwards). A reset after fewer than one world step cannot be
    /// detected: call this explicitly then.
    pub fn reset(&mut self) {
        self.planner.reset();
        self.machine.reset();
        self.plans.iter_mut().for_each(|p| p.fill(0.0));
        self.applied.iter_mut().for_each(|a| *a = [0.0; 3]);
        self.active_sets.iter_mut().for_each(|a| a.clear());
        self.hold_left = 0;
        self.last_world_step = None;
        self.stats = ControllerStats::default();
        self.recorded.clear();
        if let Some(w) = &mut self.wind {
            w.reset();
        }
    }

    /// Keep the NMPC problems and solutions of the last `act` (for the CasADi comparison).
    pub fn set_recording(&mut self, on: bool) {
        self.record = on;
        if !on {
            self.recorded.clear();
        }
    }
    /// The problems and solutions of the last `act` (empty unless recording).
    pub fn recorded(&self) -> &[(NmpcProblem, NmpcSolution)] {
        &self.recorded
    }

    pub fn stats(&self) -> &ControllerStats {
        &self.stats
    }
    pub fn planner(&self) -> &Planner {
        &self.planner
    }
    pub fn state(&self) -> SwarmState {
        self.machine.state
    }
    /// Forces the Tracking/Recovery state for the next `act` (tests and benchmarks); the
    /// hysteresis resumes from there.
    pub fn set_state(&mut self, state: SwarmState) {
        self.force_next = Some(state);
    }
    /// Whether the NMPC tries the dense active-set solver before Clarabel (default on; off: the
    /// previous path, for comparisons).
    pub fn set_active_set(&mut self, on: bool) {
        self.settings.active_set = on;
    }

    /// Solver settings used for every drone's NMPC.
    pub fn solver_settings(&self) -> SolverSettings {
        self.settings
    }

    /// Drone j's predicted states s_j(t+k), k = 1…N_p: its last solution shifted one step
    /// (u(1), …, u(N_c−1) then held) and re-anchored at its measured state.
    fn prediction(&self, s: &[f64; 3], plan: &[f64]) -> Vec<[f64; 3]> {
        let m = &self.cfg.nmpc;
        let dt = self.cfg.dt_s;
        let mut out = Vec::with_capacity(m.n_p);
        let mut x = *s;
        for k in 0..m.n_p {
            let idx = (k + 1).min(m.n_c - 1);
            for a in 0..3 {
                x[a] += dt * plan[3 * idx + a];
            }
            out.push(x);
        }
        out
    }

    /// The shifted plan (linearisation point): [u(1), …, u(N_c−1), u(N_c−1)].
    fn shifted(&self, plan: &[f64]) -> Vec<f64> {
        let n_c = self.cfg.nmpc.n_c;
        let mut v = Vec::with_capacity(3 * n_c);
        for m in 0..n_c {
            let idx = (m + 1).min(n_c - 1);
            v.extend_from_slice(&plan[3 * idx..3 * idx + 3]);
        }
        v
    }

    /// One control step: the normalised actions (u(0)/u_max per drone) for `world`'s current state.
    pub fn act(&mut self, world: &World) -> Result<Vec<[f64; 3]>, ControlError> {
        if world.n_drones() != self.n {
            return Err(ControlError::World(format!(
                "world has {} drones, controller was built for {}",
                world.n_drones(),
                self.n
            )));
        }
        if world.phase() == swarmcover::world::Phase::NeedsReset {
            return Err(ControlError::World(
                "the world needs reset() before act()".into(),
            ));
        }
        let ws = world.step_count();
        // The world's step counter went back: a new episode (`World::reset`). Calling `act`
        // twice on the same step is not a reset (the planner then simply steps twice).
        if let Some(last) = self.last_world_step {
            if ws < last || (ws == 0 && last > 0) {
                self.reset();
            }
        }
        self.last_world_step = Some(ws);
        if !self.planner.is_for(world.map()) {
            self.planner = Planner::new(&self.cfg, world.map())?;
            self.reset();
            self.last_world_step = Some(ws);
        }
        // The swarm the controller flies: the drones in the mission, in index order (all of
        // them in the paper). Drones out of the mission (`[failures]`) get zero actions; the
        // rest re-form as a swarm of their own: the lowest index leads (the engine gives it the
        // leader's bounds), the chain graph runs over them, and the planner goes on from its
        // explored polygon and tour with the new leader's position.
        // Under `[battery]` a drone below the reserve (`World::returning`) leaves the formation
        // and flies home on its own ([`homing`]); the engine already passed the leader's role on.
        let (act, ret) = (world.active(), world.returning());
        let ids: Vec<usize> = (0..self.n).filter(|&k| act[k] && !ret[k]).collect();
        if let Some(w) = &mut self.wind {
            w.observe(ws, world.measured_states());
        }
        let mut homing = homing::plans(world, self.cfg.nmpc.n_p);
        if ids.is_empty() {
            let mut out = vec![[0.0; 3]; self.n];
            homing::add_actions(&homing, &mut out);
            return Ok(out);
        }
        let pick = |v: &[[f64; 3]]| -> Vec<[f64; 3]> { ids.iter().map(|&k| v[k]).collect() };
        let cfg = &self.cfg;
        let m = &cfg.nmpc;
        let d = &cfg.drones;
        // The controller sees measured positions only (GPS error under `[wind]`), and the
        // footprints they imply.
        let states_v = pick(world.measured_states());
        let states = &states_v[..];
        let fps: Vec<swarmcover::geometry::Rect> = states
            .iter()
            .map(|s| swarmcover::geometry::footprint(s, world.fov_rad()))
            .collect();
        let u_max_v = pick(world.u_max());
        let u_max = &u_max_v[..];

        // State machine on the current geometry.
        let xy: Vec<[f64; 2]> = states.iter().map(|s| [s[0], s[1]]).collect();
        let half: Vec<f64> = fps.iter().map(|r| 0.5 * r.width()).collect();
        let (rho, en, ex) = detachment_excess(
            &xy,
            &half,
            self.detachment,
            m.rho_enter,
            m.rho_exit,
            d.r_safe_m,
        );
        let st = match self.force_next.take() {
            Some(s) => {
                self.machine.state = s;
                self.machine.last_rho = rho;
                s
            }
            None => self.machine.update_excess(rho, en, ex),
        };
        let tracking = st == SwarmState::Tracking;

        // Planner (the leader's step; frozen in Recovery, and while a follower is squeezed:
        // the leader, which ignores (5), holds until the follower has got out of its way).
        let t_plan = std::time::Instant::now();
        let s1 = states[0];
        let hold = tracking && self.hold_left > 0;
        self.hold_left = self.hold_left.saturating_sub(1);
        self.stats.leader_holds += hold as u64;
        let goal = self.planner.cleanup_goal(world, [s1[0], s1[1]], ids[0]);
        let po = self.planner.step([s1[0], s1[1]], &fps, tracking && !hold, goal);
        let mut x_ref = self.planner.reference([s1[0], s1[1]], &po, m.n_p);
        self.stats.planner_time_s += t_plan.elapsed().as_secs_f64();
        let b = world.area().bounds();
        let leader_heard = swarm::leader_heard(states, self.cfg.comm_range_m);
        let line = self.line_plan(states, &leader_heard, tracking);
        if let Some(line) = &line {
            line.lift_leader_reference(&mut x_ref);
        }

        // Reference altitudes, raised over the buildings the planner overflies.
        let mut z_refs: Vec<f64> = match self.variant {
            Variant::BandwidthAware => ids.iter().map(|&k| world.reference_altitudes_m()[k]).collect(),
            Variant::Blind => vec![m.blind_altitude_m.unwrap_or(d.z_max_m); ids.len()],
        };
        if !world.map().plain {
            let vel = pick(world.velocities());
            for (i, z) in z_refs.iter_mut().enumerate() {
                let speed = vel[i][0].hypot(vel[i][1]);
                let floor = planner::altitude::roof_floor_m(world.map(), &states[i], speed, d.u_max_z_mps, d.z_max_m);
                *z = z.max(floor).min(d.z_max_m);
            }
        }

        let preds: Vec<Vec<[f64; 3]>> = ids
            .iter()
            .enumerate()
            .map(|(j, &k)| self.prediction(&states[j], &self.plans[k]))
            .collect();
        let follow = self.planner.follower_space();
        let queue = swarm::queue_lengths_m(follow.as_deref(), states, tracking);
        let inputs = swarm::StepInputs {
            ids: &ids,
            states,
            u_max,
            preds: &preds,
            x_ref: &x_ref,
            z_refs: &z_refs,
            bounds: b,
            tracking,
            map: world.map(),
            leader_heard: &leader_heard,
            homing: &homing,
            follower_space: follow.as_deref(),
            queue_m: queue.as_deref(),
            rightward: po.flip.is_multiple_of(2),
            line: line.as_ref(),
        };
        let mut actions = self.solve_compacted(&inputs)?;
        self.stats.homing_yields += homing::yield_to_next_positions(&mut homing, &actions, world);
        homing::add_actions(&homing, &mut actions);
        let (cfg, d) = (&self.cfg, &self.cfg.drones);
        let s = &mut self.stats;
        // Figures of the state this step acted on.
        if s.z_star.len() != self.n {
            s.z_star = vec![d.z_start_m; self.n];
            s.climbed = vec![false; self.n];
            s.min_follower_distance_m = f64::INFINITY;
            s.min_leader_distance_m = f64::INFINITY;
        }
        for i in 0..ids.len() {
            for j in i + 1..ids.len() {
                let dd = ((states[i][0] - states[j][0]).powi(2)
                    + (states[i][1] - states[j][1]).powi(2))
                .sqrt();
                if i == 0 {
                    s.min_leader_distance_m = s.min_leader_distance_m.min(dd);
                } else {
                    s.min_follower_distance_m = s.min_follower_distance_m.min(dd);
                }
            }
            let (e, k) = (states[i][2] - z_refs[i], ids[i]);
            s.climbed[k] |= e.abs() < 0.1;
            if s.climbed[k] {
                s.alt_sq += e * e;
                s.alt_rl_sq += (states[i][2] - s.z_star[k]).powi(2);
                s.alt_n += 1;
            }
            let step = d.u_max_z_mps * cfg.dt_s;
            s.z_star[k] += (z_refs[i] - s.z_star[k]).clamp(-step, step);
        }
        if s.alt_n > 0 {
            s.altitude_rmse_after_climb_m = (s.alt_sq / s.alt_n as f64).sqrt();
            s.altitude_rmse_vs_rate_limited_m = (s.alt_rl_sq / s.alt_n as f64).sqrt();
        }
        if tracking && !po.turning && po.p.is_finite() {
            s.p_samples += 1;
            s.p_in_band += (po.p >= cfg.planner.l_p_pct && po.p <= cfg.planner.h_p_pct) as u64;
        }
        s.steps += 1;
        s.steps_in_recovery += (!tracking) as u64;
        s.recovery = !tracking;
        s.max_rho = rho;
        s.reference_xy = x_ref[0];
        s.last_p_pct = po.p;
        s.turning = po.turning;
        s.flip = po.flip;
        s.explored_area_m2 = self.planner.explored().area_m2();
        let tour = self.planner.tour();
        s.plan_cells = tour.cells as u64;
        s.plan_cells_done = tour.cells_done as u64;
        s.plan_cells_unreachable = tour.cells_unreachable as u64;
        s.transit_steps = tour.transit_steps;
        s.cleanup_goals = tour.cleanup_goals;
        s.cleanup_skipped = tour.cleanup_skipped;
        if s.steps % 50 == 1 {
            s.explored_vertices = self.planner.explored().vertex_count() as u64;
        }
        Ok(actions)
    }

    /// [`Self::solve_swarm`] on the drones `inp.ids` (every drone in the paper): their plans and
    /// last inputs are gathered into a swarm of `ids.len()` drones, solved, and scattered back;
    /// the others get zero actions.
    fn solve_compacted(&mut self, inp: &swarm::StepInputs<'_>) -> Result<Vec<[f64; 3]>, ControlError> {
        let n = self.n;
        let ids = inp.ids;
        if ids.len() == n {
            return self.solve_swarm(inp);
        }
        let mut plans = std::mem::take(&mut self.plans);
        let mut applied = std::mem::take(&mut self.applied);
        let mut warm = std::mem::take(&mut self.active_sets);
        self.plans = ids.iter().map(|&k| std::mem::take(&mut plans[k])).collect();
        self.applied = ids.iter().map(|&k| applied[k]).collect();
        self.active_sets = ids.iter().map(|&k| std::mem::take(&mut warm[k])).collect();
        self.n = ids.len();
        let out = self.solve_swarm(inp);
        for (j, &k) in ids.iter().enumerate() {
            plans[k] = std::mem::take(&mut self.plans[j]);
            applied[k] = self.applied[j];
            warm[k] = std::mem::take(&mut self.active_sets[j]);
        }
        for (k, p) in plans.iter_mut().enumerate() {
            if p.is_empty() {
                *p = vec![0.0; 3 * self.cfg.nmpc.n_c];
                applied[k] = [0.0; 3]; // a drone out of the mission holds still
            }
        }
        (self.n, self.plans, self.applied, self.active_sets) = (n, plans, applied, warm);
        let compact = out?;
        let mut actions = vec![[0.0; 3]; n];
        for (j, &k) in ids.iter().enumerate() {
            actions[k] = compact[j];
        }
        Ok(actions)
    }

    /// Vertex count of the explored polygon (walks the tiles; not per step).
    pub fn explored_vertices(&self) -> usize {
        self.planner.explored().vertex_count()
    }
}
