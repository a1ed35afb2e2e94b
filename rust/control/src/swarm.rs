//! One control step of the whole swarm: every drone's NMPC problem, solved in priority order
//! (leader first, then the followers by distance to the leader; [`crate::separation`]).

use swarmcover::geometry::Rect;
use swarmcover::map::Map;

use crate::error::ControlError;
use crate::keep_out::{altitude_floor_m, keep_out_rows, KEEP_OUT_SOURCE};
use crate::nmpc::{NmpcProblem, NmpcSolution, QpStatus, Weights, DEFAULT_NORM_EPS};
use crate::separation::{collision_rows, max_slack_m, Obstacle, ObstacleKind, RowContext, Rows, SlackKind};
use crate::{graph, FormationAltitude, ReferenceController};

/// One drone's solve: its problem, the solution and the kinds of its slacks.
type Solved = (NmpcProblem, NmpcSolution, Vec<SlackKind>);

/// What every drone's problem of one step is built from.
pub(crate) struct StepInputs<'a> {
    /// The world index of each drone of this swarm (the drones in the mission, in order; every
    /// per-drone slice below is indexed like it).
    pub ids: &'a [usize],
    pub states: &'a [[f64; 3]],
    pub u_max: &'a [[f64; 3]],
    /// Each drone's predicted trajectory (its last plan shifted, [`ReferenceController::act`]).
    pub preds: &'a [Vec<[f64; 3]>],
    pub x_ref: &'a [[f64; 2]],
    pub z_refs: &'a [f64],
    pub bounds: Rect,
    pub tracking: bool,
    /// The episode's map (zones and outline for [`crate::keep_out`]).
    pub map: &'a Map,
    /// Per drone, whether it hears the leader through the range graph (`comm_range_m`; all
    /// true without it).
    pub leader_heard: &'a [bool],
    /// The drones flying home outside the formation (`[battery]`), committed obstacles of
    /// every drone of it, the leader's too (they are not in the paper's swarm).
    pub homing: &'a [crate::homing::HomingPlan],
    /// The followers' free space on a map ([`crate::detour`]; None on the rectangle).
    pub follower_space: Option<&'a crate::detour::FollowerSpace>,
    /// In Recovery on a map, each drone's path length to the leader through the followers'
    /// free space, metres ([`queue_lengths_m`]: the queue's order); None otherwise.
    pub queue_m: Option<&'a [f64]>,
    /// Whether the leader's current pass runs towards +x (the planner's flip parity; while
    /// turning, the pass just flown).
    pub rightward: bool,
    /// In Tracking with `nmpc.line_abreast_rho`, the line and its room
    /// ([`ReferenceController::line_plan`]); None otherwise.
    pub line: Option<&'a LinePlan>,
}

/// A line abreast of one step: each drone's offset below the leader and where the line hangs.
pub(crate) struct LinePlan {
    /// Per drone of the swarm, metres ([`ReferenceController::line_offsets_m`]).
    pub offsets_m: Vec<f64>,
    pub room: crate::planner::LineRoom,
}

impl LinePlan {
    /// How far the line reaches below the leader, metres.
    pub fn length_m(&self) -> f64 {
        line_length_m(&self.offsets_m)
    }

    /// Lifts the leader's reference so that the whole line stays in the room: the leader
    /// ignores (5), and would otherwise descend onto followers held at the room's bottom.
    pub fn lift_leader_reference(&self, x_ref: &mut [[f64; 2]]) {
        let y_low = (self.room.y_bot + self.length_m()).min(self.room.y_top);
        for p in x_ref.iter_mut().filter(|p| p[1] < y_low) {
            p[1] = y_low;
            p[0] = self.room.clamp_x(p[0], y_low);
        }
    }
}

fn line_length_m(offsets_m: &[f64]) -> f64 {
    offsets_m.iter().copied().fold(0.0, f64::max)
}

impl StepInputs<'_> {
    /// Whether drone `i` hears drone `j` directly (`comm_range_m`, horizontal distance of the
    /// measured positions; always without a range).
    pub fn hears(&self, range_m: Option<f64>, i: usize, j: usize) -> bool {
        self.hears_at(range_m, i, self.states[j])
    }

    /// Whether drone `i` hears a drone measured at `b` (`comm_range_m`).
    pub fn hears_at(&self, range_m: Option<f64>, i: usize, b: [f64; 3]) -> bool {
        let a = self.states[i];
        range_m.is_none_or(|r| swarmcover::rules::comm_range::in_range([a[0], a[1]], [b[0], b[1]], r))
    }
}

/// Per drone, whether it hears the leader (drone 0) through the range graph of the measured
/// positions `states` (all true without a range).
pub fn leader_heard(states: &[[f64; 3]], range_m: Option<f64>) -> Vec<bool> {
    match range_m {
        None => vec![true; states.len()],
        Some(r) => swarmcover::rules::comm_range::reachable(&states.iter().map(|s| [s[0], s[1]]).collect::<Vec<_>>(), r, 0),
    }
}

/// The order in which the drones solve: the leader, then the followers by planar distance to
/// the leader's measured position (ties by index; deterministic).
pub fn solve_order(states: &[[f64; 3]]) -> Vec<usize> {
    let l = states[0];
    let d2 = |s: &[f64; 3]| (s[0] - l[0]).powi(2) + (s[1] - l[1]).powi(2);
    let mut order: Vec<usize> = (1..states.len()).collect();
    order.sort_by(|&a, &b| d2(&states[a]).total_cmp(&d2(&states[b])).then(a.cmp(&b)));
    order.insert(0, 0);
    order
}

/// In Recovery on a map (`tracking` false, a follower space), each drone's path length to the
/// leader (`states[0]`) through the followers' free space, metres: the order of the queue the
/// followers form ([`nearest_ahead`], [`solve_order_of`]). None otherwise.
pub(crate) fn queue_lengths_m(space: Option<&crate::detour::FollowerSpace>, states: &[[f64; 3]], tracking: bool) -> Option<Vec<f64>> {
    let space = space.filter(|_| !tracking)?;
    let l = [states[0][0], states[0][1]];
    Some(states.iter().map(|s| space.path_length_m(l, [s[0], s[1]])).collect())
}

/// [`solve_order`], except in a queue (Recovery on a map): there the followers solve by path
/// length to the leader ([`StepInputs::queue_m`]), so the head of a queue at a passage plans
/// first and the followers behind it make room, instead of the ones pressed against the wall
/// beside the passage (planar nearest, path farthest) committing to stay put and jamming the
/// mouth.
fn solve_order_of(inp: &StepInputs<'_>) -> Vec<usize> {
    let mut order = solve_order(inp.states);
    if let Some(key) = inp.queue_m {
        // Stable: ties (equal path lengths, or none) keep the planar order.
        order[1..].sort_by(|&a, &b| key[a].total_cmp(&key[b]));
    }
    order
}

impl ReferenceController {
    /// Solves every drone's NMPC (priority order) and returns the normalised actions; updates
    /// the plans, the solver counts and the recording. A follower that cannot meet a hard row at
    /// k = 1 (it is caught between drones solved before it) moves ahead of the earliest of the
    /// followers that caught it, or right after the leader, and the step is solved again
    /// ([`reorder`]), up to [`MAX_PASSES`] passes or until an order repeats; the pass with the
    /// least k = 1 slack is flown.
    pub(crate) fn solve_swarm(&mut self, inp: &StepInputs<'_>) -> Result<Vec<[f64; 3]>, ControlError> {
        let mut order = solve_order_of(inp);
        let mut tried = vec![order.clone()];
        let mut best: Option<(f64, Vec<Solved>)> = None;
        for pass in 0..MAX_PASSES {
            let (solved, caught) = self.solve_pass(inp, &order)?;
            let excess: f64 = caught.iter().map(|c| c.slack_m).sum();
            if best.as_ref().is_none_or(|b| excess < b.0) {
                best = Some((excess, solved));
            }
            if caught.is_empty() || pass + 1 == MAX_PASSES {
                break;
            }
            let next = reorder(&order, &caught);
            if tried.contains(&next) {
                break;
            }
            self.stats.reorders += 1;
            tried.push(next.clone());
            order = next;
        }
        let solved = best.expect("one pass at least").1;
        for (i, (_, sol, kinds)) in solved.iter().enumerate() {
            // A follower's hard rows took slack: the leader holds (`ReferenceController::act`).
            if self.count_slack(sol, kinds) && i > 0 {
                self.hold_left = crate::HOLD_STEPS;
            }
        }
        self.recorded.clear();
        let mut actions = Vec::with_capacity(self.n);
        for (i, (prob, sol, _)) in solved.into_iter().enumerate() {
            let u = self.inside_bounds(inp, i, &sol.u);
            let um = inp.u_max[i];
            // Under the wind observer the drone is commanded u − ŵ for the net velocity u.
            let c = match &mut self.wind {
                Some(w) => w.command(inp.ids[i], u, &um),
                None => u,
            };
            actions.push([c[0] / um[0], c[1] / um[1], c[2] / um[2]]);
            self.applied[i] = u;
            self.plans[i] = sol.u.clone();
            if self.record {
                self.recorded.push((prob, sol));
            }
        }
        Ok(actions)
    }

    /// One pass over the drones in `order`: the solves by drone index, and the followers whose
    /// hard rows at k = 1 took slack ([`Caught`]).
    fn solve_pass(&mut self, inp: &StepInputs<'_>, order: &[usize]) -> Result<(Vec<Solved>, Vec<Caught>), ControlError> {
        let n = self.n;
        let mut committed: Vec<Option<Vec<[f64; 3]>>> = vec![None; n];
        let mut solved: Vec<Option<Solved>> = vec![None; n];
        let mut caught = vec![];
        for &i in order {
            let (rows, z_floor_m) = self.rows(i, inp, &committed);
            let prob = self.problem(i, inp, rows.rows, z_floor_m);
            let prob = NmpcProblem { n_slack: rows.slack_weight.len(), slack_weight: rows.slack_weight, ..prob };
            let t_nmpc = std::time::Instant::now();
            let warm = std::mem::take(&mut self.active_sets[i]);
            let sol = prob.solve_warm(&self.settings, &warm)?;
            self.active_sets[i] = sol.active_set.clone();
            self.stats.nmpc_time_s += t_nmpc.elapsed().as_secs_f64();
            self.count_solve(&sol);
            let traj = prob.trajectory(&sol.u);
            if let Some(c) = Caught::of(i, n, &prob, &sol, &rows.kinds, traj[0]) {
                caught.push(c);
            }
            committed[i] = Some(traj);
            solved[i] = Some((prob, sol, rows.kinds));
        }
        Ok((solved.into_iter().map(|s| s.expect("every drone solved")).collect(), caught))
    }

    /// The rows of drone i and its altitude floor: the keep-out rows of the map, committed rows
    /// against the homing drones, and for a follower (5) (committed rows against the drones
    /// already solved, soft yield rows against the others); the leader ignores (5) within the
    /// swarm.
    fn rows(&self, i: usize, inp: &StepInputs<'_>, committed: &[Option<Vec<[f64; 3]>>]) -> (Rows, f64) {
        let mut rows = Rows::default();
        let d = &self.cfg.drones;
        let ctx = RowContext {
            s0: inp.states[i],
            own_pred: &inp.preds[i],
            dt: self.cfg.dt_s,
            u_max: inp.u_max[i],
            n_c: self.cfg.nmpc.n_c,
            id: i,
        };
        let z = inp.states[i][2];
        keep_out_rows(&ctx, inp.map, z, d.r_safe_m, &mut rows);
        let z_floor_m = altitude_floor_m(&ctx, inp.map, z, d.r_safe_m, d.z_min_m);
        if d.r_safe_m <= 0.0 {
            return (rows, z_floor_m);
        }
        // Under `comm_range_m` only the drones it hears (the others are farther than 2·R_safe).
        let range = self.cfg.comm_range_m;
        let swarm = (0..self.n).filter(|&j| i != 0 && j != i && inp.hears(range, i, j)).map(|j| match &committed[j] {
            Some(t) => Obstacle { id: j, pos: inp.states[j], traj: t, kind: ObstacleKind::Committed },
            None => Obstacle { id: j, pos: inp.states[j], traj: &[], kind: ObstacleKind::Yields },
        });
        // Homing drones carry ids after the swarm's (world index offset by the swarm size).
        let homing = inp.homing.iter().filter(|h| inp.hears_at(range, i, h.pos)).map(|h| Obstacle {
            id: self.n + h.drone,
            pos: h.pos,
            traj: &h.traj,
            kind: ObstacleKind::Homing,
        });
        let obstacles: Vec<Obstacle<'_>> = swarm.chain(homing).collect();
        collision_rows(&ctx, &obstacles, d.r_safe_m, self.cfg.nmpc.separation_buffer_m, &mut rows);
        (rows, z_floor_m)
    }

    /// Drone i's NMPC problem with these rows and altitude floor (slacks filled in by the
    /// caller).
    fn problem(&self, i: usize, inp: &StepInputs<'_>, collision: Vec<crate::nmpc::HalfPlane>, z_floor_m: f64) -> NmpcProblem {
        let (cfg, m, d, b) = (&self.cfg, &self.cfg.nmpc, &self.cfg.drones, inp.bounds);
        let leader = i == 0;
        let mut w: Weights = match (leader, inp.tracking) {
            (true, true) => m.leader_tracking,
            (true, false) => m.leader_recovery,
            (false, true) => m.follower_tracking,
            (false, false) => m.follower_recovery,
        };
        // A follower that does not hear the leader (`comm_range_m`) has no J_l.
        if !leader && !inp.leader_heard[i] {
            w.w_l = 0.0;
        }
        let neighbours = if !leader && w.w_f > 0.0 {
            let range = cfg.comm_range_m;
            let pulling: Vec<usize> = match inp.queue_m {
                Some(queue) => nearest_ahead(i, inp, queue, range).into_iter().collect(),
                None => graph::chain_neighbours(i, self.n).into_iter().filter(|&j| inp.hears(range, i, j)).collect(),
            };
            // A follower with a follower ahead queues behind it; only the head of the queue
            // pulls towards the leader (see [`nearest_ahead`]).
            if inp.queue_m.is_some() && !pulling.is_empty() {
                w.w_l = 0.0;
            }
            pulling.into_iter().map(|j| self.formation_target(i, j, inp)).collect()
        } else {
            vec![]
        };

        // A line abreast (`nmpc.line_abreast_rho`) replaces J_l in Tracking by tracking the
        // follower's place in the line, with J_l's weight.
        let slot = match inp.line {
            Some(line) if !leader && w.w_l > 0.0 => {
                w.w_p = w.w_l;
                w.w_l = 0.0;
                Some(self.line_slot(i, line, inp))
            }
            _ => None,
        };
        let s = inp.states[i];
        let s0 = [s[0].clamp(b.x0, b.x1), s[1].clamp(b.y0, b.y1), s[2].clamp(z_floor_m, d.z_max_m)];
        let decoupled = !leader && self.formation_altitude == FormationAltitude::Decoupled;
        NmpcProblem {
            dt: cfg.dt_s,
            n_p: m.n_p,
            n_c: m.n_c,
            s0,
            u_prev: self.applied[i],
            u_max: inp.u_max[i],
            s_min: [b.x0, b.y0, z_floor_m],
            s_max: [b.x1, b.y1, d.z_max_m],
            tan_half_fov: self.tan_half,
            r: m.r,
            norm_eps: DEFAULT_NORM_EPS,
            slack_penalty: m.slack_penalty,
            weights: w,
            x_ref: match slot {
                Some(slot) => slot,
                None if w.w_p > 0.0 => inp.x_ref.to_vec(),
                None => vec![],
            },
            z_ref: inp.z_refs[i],
            leader: if !leader && w.w_l > 0.0 { self.formation_target(i, 0, inp) } else { vec![] },
            neighbours,
            formation_z: if decoupled {
                inp.preds[i].iter().map(|p| p[2].clamp(d.z_min_m, d.z_max_m)).collect()
            } else {
                vec![]
            },
            collision,
            n_slack: 0,
            slack_weight: vec![],
            u_lin: self.shifted(&self.plans[i]),
        }
    }

    /// The line abreast's offsets (`nmpc.line_abreast_rho` = ρ): per drone of the swarm, how far
    /// below the leader its place is, metres (0 for the leader and for a follower that does not
    /// hear it): Σ ρ·(R_a + R_b) over the neighbours of the line from the leader to it (at
    /// least the machine's band above (5), 2·R_safe + 0.1·(R_a + R_b)), the followers that hear
    /// the leader ranked by their measured y (highest first, ties to the lower index), so the
    /// line keeps its order and nobody has to pass anybody.
    ///
    /// **Departure.** The paper's J_l (13) pulls every follower to the same ring round the
    /// leader, and (5) keeps them 2·R_safe apart, so the swarm flies as a compact blob whose
    /// height V, which sets the pass spacing, grows as about √N (`docs/decisions.md`,
    /// "Scaling with N"); the line makes V grow with N.
    pub(crate) fn line_offsets_m(&self, states: &[[f64; 3]], leader_heard: &[bool], rho: f64) -> Vec<f64> {
        let half = |j: usize| self.half_side_m(states[j][2]);
        let mut line: Vec<usize> = (1..states.len()).filter(|&j| leader_heard[j]).collect();
        line.sort_by(|&a, &b| states[b][1].total_cmp(&states[a][1]).then(a.cmp(&b)));
        let floor_m = 2.0 * self.cfg.drones.r_safe_m;
        let mut offsets = vec![0.0; states.len()];
        let (mut offset_m, mut ahead) = (0.0, 0);
        for &j in &line {
            let r_sum = half(ahead) + half(j);
            offset_m += (rho * r_sum).max(floor_m + crate::machine::SAFETY_BAND * r_sum);
            offsets[j] = offset_m;
            ahead = j;
        }
        offsets
    }

    /// Follower i's place in the line abreast: the leader's predicted positions moved towards
    /// −y (the side still to cover: the sweep moves down) by its offset; along x, its
    /// footprint's leading edge (in the pass's direction) level with the leader's, so that the
    /// whole line reaches the lateral border together (a smaller footprint level with the
    /// leader's centre would leave a strip along the border). Clipped to the room (the area, or
    /// on a map the rows of the cell being swept).
    fn line_slot(&self, i: usize, line: &LinePlan, inp: &StepInputs<'_>) -> Vec<[f64; 2]> {
        let dir = if inp.rightward { 1.0 } else { -1.0 };
        let lead_m = dir * (self.half_side_m(inp.states[0][2]) - self.half_side_m(inp.states[i][2]));
        let (offset_m, room) = (line.offsets_m[i], &line.room);
        inp.preds[0]
            .iter()
            .map(|p| {
                let y = (p[1] - offset_m).max(room.y_bot);
                [room.clamp_x(p[0] + lead_m, y), y]
            })
            .collect()
    }

    /// The line of this step (`nmpc.line_abreast_rho`, in Tracking, where the planner gives it
    /// room); None otherwise, and the followers keep the paper's ring.
    pub(crate) fn line_plan(&self, states: &[[f64; 3]], leader_heard: &[bool], tracking: bool) -> Option<LinePlan> {
        let rho = self.cfg.nmpc.line_abreast_rho.filter(|_| tracking)?;
        let offsets_m = self.line_offsets_m(states, leader_heard, rho);
        let room = self.planner.line_room(line_length_m(&offsets_m))?;
        Some(LinePlan { offsets_m, room })
    }

    /// A footprint's half side R = z·tan(φ/2) at altitude `z_m` (0 below the ground), metres.
    fn half_side_m(&self, z_m: f64) -> f64 {
        self.tan_half * z_m.max(0.0)
    }

    /// Drone j's predicted trajectory as follower i's formation target; in Recovery on a map,
    /// around the zones when one stands between them ([`crate::detour`]), at ring distance
    /// r·tan(θ/2)·(z_i + z_j) past the path's first corner (kept clear of the zones). Tracking keeps the straight pull:
    /// there the leader moves on, and a follower routed round a zone into a narrow gap was
    /// caught there by the leader, which ignores (5) (`docs/decisions.md`).
    fn formation_target(&self, i: usize, j: usize, inp: &StepInputs<'_>) -> Vec<[f64; 3]> {
        let pred = &inp.preds[j];
        let Some(space) = inp.follower_space.filter(|_| !inp.tracking) else { return pred.clone() };
        let (si, sj) = (inp.states[i], inp.states[j]);
        let ring = self.cfg.nmpc.r * self.tan_half * (si[2] + sj[2]).max(0.0);
        crate::detour::around_zones(space, [si[0], si[1]], pred, ring).unwrap_or_else(|| pred.clone())
    }

    /// u(0) of drone i, clipped so that s(1) stays inside the area's bounds: the QP meets its
    /// state bounds only to the solver's tolerance, and a position a hair outside would be
    /// clamped by the engine (a geofence hit). The clip keeps [`BORDER_MARGIN_M`] inside, as
    /// the action's round trip through u/u_max (in float32 where it passes through Python) and
    /// s + T_s·u round.
    fn inside_bounds(&self, inp: &StepInputs<'_>, i: usize, u: &[f64]) -> [f64; 3] {
        let (s, b, dt) = (inp.states[i], inp.bounds, self.cfg.dt_s);
        let mut u0 = [u[0], u[1], u[2]];
        for (a, (lo, hi)) in [(b.x0, b.x1), (b.y0, b.y1)].into_iter().enumerate() {
            u0[a] = clip_to_interval(s[a], u0[a], lo, hi, dt);
        }
        u0
    }

    /// Adds one solve to the solver counts.
    fn count_solve(&mut self, sol: &NmpcSolution) {
        let s = &mut self.stats;
        s.solves += 1;
        match sol.status {
            QpStatus::Unconstrained => s.qp_unconstrained += 1,
            QpStatus::BoxActiveSet => s.qp_box_active_set += 1,
            QpStatus::ActiveSet => s.qp_active_set += 1,
            QpStatus::Solved => s.qp_solved += 1,
            QpStatus::AlmostSolved => s.qp_almost_solved += 1,
            QpStatus::Failed => s.qp_failed += 1,
        }
        s.fallbacks += sol.fallback as u64;
        s.clarabel_calls += sol.clarabel_calls as u64;
        s.ipm_iterations += sol.ipm_iterations as u64;
        s.active_set_iterations += sol.active_set_iterations as u64;
    }

    /// Adds the slacks of one applied solution (`kinds` as in [`Rows`]) to the stats. Returns
    /// whether the hard slacks were active.
    fn count_slack(&mut self, sol: &NmpcSolution, kinds: &[SlackKind]) -> bool {
        let s = &mut self.stats;
        let max_of = |kind| max_slack_m(&sol.slack, kinds, kind);
        let (hard_max, soft_max) = (max_of(SlackKind::Hard), max_of(SlackKind::Yield));
        s.buffer_used += (max_of(SlackKind::Buffer) > SLACK_TOL_M) as u64;
        let active = hard_max > SLACK_TOL_M;
        s.slack_active += active as u64;
        s.max_slack_m = s.max_slack_m.max(hard_max);
        s.yields += (soft_max > SLACK_TOL_M) as u64;
        active
    }
}

/// Who pulls follower i through J_f in a queue (Recovery on a map; its chain neighbours
/// otherwise): only the follower nearest to it (planar; ties to the lower index) among those
/// it hears that are nearer the leader along the followers' free space than i (`queue`,
/// [`StepInputs::queue_m`]), any follower, not only a chain neighbour; a follower with none
/// ahead (the head of the queue, None) pulls towards the leader. Every pull then points
/// forwards along the paths to the leader, and J_f's ring r·(R_i + R_j) keeps each follower a
/// ring behind the one ahead: in a jam at a passage the followers behind back off and the one
/// at the mouth gets room to enter. Two earlier rules jammed: mutual pulls between chain
/// neighbours held a corridor's swarm around a passage, in Recovery for good; pulls only
/// towards chain neighbours ahead left several heads pressing into the mouth at once, ten
/// followers packed 2·R_safe apart against the wall (`docs/decisions.md`).
fn nearest_ahead(i: usize, inp: &StepInputs<'_>, queue: &[f64], range_m: Option<f64>) -> Option<usize> {
    let p = xy(inp, i);
    (1..inp.states.len())
        .filter(|&j| j != i && inp.hears(range_m, i, j) && queue[j] < queue[i])
        .map(|j| ((inp.states[j][0] - p[0]).hypot(inp.states[j][1] - p[1]), j))
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
        .map(|(_, j)| j)
}

fn xy(inp: &StepInputs<'_>, k: usize) -> [f64; 2] {
    [inp.states[k][0], inp.states[k][1]]
}

/// Passes of [`ReferenceController::solve_swarm`] at most (1 + promotions).
pub const MAX_PASSES: usize = 4;

/// How far inside the area's bounds the border clip keeps s(1), m: far below what any metric
/// resolves, above what a float32 action (relative error 6e-8) moves a drone of u_max ≤ 100 m/s
/// in one step of T_s ≤ 0.1 s.
const BORDER_MARGIN_M: f64 = 1e-6;

/// The velocity nearest `u` that moves a coordinate `x` by `dt·u` to inside
/// [lo + BORDER_MARGIN_M, hi − BORDER_MARGIN_M] (`u` itself when that interval is empty).
fn clip_to_interval(x: f64, u: f64, lo: f64, hi: f64, dt: f64) -> f64 {
    let (ulo, uhi) = ((lo + BORDER_MARGIN_M - x) / dt, (hi - BORDER_MARGIN_M - x) / dt);
    if ulo <= uhi { u.clamp(ulo, uhi) } else { u }
}

/// A slack above this counts as active, metres.
pub const SLACK_TOL_M: f64 = 1e-6;

/// A follower whose hard rows at k = 1 took slack in a pass.
#[derive(Clone, Debug, PartialEq)]
struct Caught {
    drone: usize,
    /// Its largest k = 1 hard slack, m.
    slack_m: f64,
    /// The followers whose committed plans its k = 1 hard rows keep it from, among the rows
    /// that took slack or hold with equality (the slack lands on one row of a squeeze, the
    /// others are just as much to blame).
    trappers: Vec<usize>,
}

/// A k = 1 row within this of equality counts as binding, m.
const BINDING_TOL_M: f64 = 1e-6;

impl Caught {
    /// Drone i's k = 1 hard slacks in `sol` (a swarm of `n` drones) with its next position
    /// `x1`, if any is active.
    fn of(i: usize, n: usize, prob: &NmpcProblem, sol: &NmpcSolution, kinds: &[SlackKind], x1: [f64; 3]) -> Option<Caught> {
        let mut c = Caught { drone: i, slack_m: 0.0, trappers: vec![] };
        for h in &prob.collision {
            let Some(s) = h.slack.filter(|&s| h.k == 1 && kinds[s] == SlackKind::Hard) else { continue };
            let slack = sol.slack[s];
            c.slack_m = c.slack_m.max(slack);
            let binding = h.n[0] * x1[0] + h.n[1] * x1[1] + slack - h.c <= BINDING_TOL_M;
            // Drone rows carry the obstacle's index + 1 (zone rows have KEEP_OUT_SOURCE set,
            // homing drones an index ≥ n): the trappers are the followers among them.
            let j = h.source as usize;
            if (binding || slack > SLACK_TOL_M) && h.source & KEEP_OUT_SOURCE == 0 && (2..=n).contains(&j) && !c.trappers.contains(&(j - 1)) {
                c.trappers.push(j - 1);
            }
        }
        (c.slack_m > SLACK_TOL_M).then_some(c)
    }
}

/// The next pass's order: each caught follower (in `order`'s sequence) moved just ahead of the
/// earliest follower that caught it, so that one plans around it instead; a follower caught by
/// the leader, a zone or the border alone moves right after the leader (the drones solved
/// before it then yield to it).
fn reorder(order: &[usize], caught: &[Caught]) -> Vec<usize> {
    let mut out = order.to_vec();
    let pos = |o: &[usize], i: usize| o.iter().position(|&x| x == i).expect("every drone in the order");
    let mut by_position: Vec<&Caught> = caught.iter().collect();
    by_position.sort_by_key(|c| pos(order, c.drone));
    for c in by_position {
        let at = pos(&out, c.drone);
        let first = c.trappers.iter().map(|&j| pos(&out, j)).min().unwrap_or(1);
        if first < at {
            let d = out.remove(at);
            out.insert(first, d);
        }
    }
    out
}

#[cfg(test)]
mod reorder_tests {
    use super::*;

    fn caught(drone: usize, trappers: &[usize]) -> Caught {
        Caught { drone, slack_m: 0.01, trappers: trappers.to_vec() }
    }

    #[test]
    fn a_caught_follower_moves_ahead_of_its_earliest_trapper() {
        let order = [0, 3, 1, 6, 2, 5];
        assert_eq!(reorder(&order, &[caught(5, &[6, 2])]), vec![0, 3, 1, 5, 6, 2]);
        // Caught by the leader, a zone or the border only: right after the leader.
        assert_eq!(reorder(&order, &[caught(3, &[])]), order.to_vec());
        assert_eq!(reorder(&order, &[caught(6, &[])]), vec![0, 6, 3, 1, 2, 5]);
        // Two caught, taken in the order's sequence: 2 before 1, then 5 before 3.
        assert_eq!(reorder(&order, &[caught(5, &[3]), caught(2, &[1])]), vec![0, 5, 3, 2, 1, 6]);
        // A trapper behind it (solved later) is no reason to move.
        assert_eq!(reorder(&order, &[caught(1, &[5])]), order.to_vec());
    }
}

#[cfg(test)]
mod border_tests {
    use super::*;
    use proptest::prelude::*;
    use swarmcover::config::ScenarioConfig;
    use swarmcover::dynamics::{integrate, scale_action};

    proptest! {
        /// The clipped velocity, normalised by u_max as the action is (and rounded to float32,
        /// as on the Python path) and integrated by the engine, never reaches the border (no
        /// geofence hit), from any point near it.
        #[test]
        fn the_clip_never_makes_a_geofence_hit(x in 99.0f64..100.0, y in 0.0f64..1.0, ux in -8.0f64..8.0, uy in -8.0f64..8.0, f32_action: bool) {
            let cfg = ScenarioConfig::default();
            let area = swarmcover::geometry::Area::from_config(&cfg.area);
            let (dt, um) = (cfg.dt_s, [7.0, 7.0, 1.0]);
            let b = area.bounds();
            let u = [clip_to_interval(x, ux, b.x0, b.x1, dt), clip_to_interval(y, uy, b.y0, b.y1, dt), 0.0];
            let mut a = [u[0] / um[0], u[1] / um[1], 0.0];
            if f32_action {
                a = a.map(|v| v as f32 as f64);
            }
            let mut s = [x, y, 10.0];
            let (_, hit) = integrate(&mut s, &scale_action(&a, &um), dt, &cfg.drones, &area);
            prop_assert!(!hit, "{s:?}");
        }
    }
}

#[cfg(test)]
mod line_tests {
    use swarmcover::config::ScenarioConfig;

    use crate::{ReferenceController, Variant};

    #[test]
    fn the_line_ranks_followers_by_y_and_keeps_the_safety_band() {
        let cfg = ScenarioConfig { n_drones: 5, ..Default::default() };
        let c = ReferenceController::new(&cfg, Variant::BandwidthAware).unwrap();
        // Leader at y = 80; followers at y = 60, 75, 70 and one that does not hear the leader.
        let states = [[50.0, 80.0, 10.0], [50.0, 60.0, 10.0], [50.0, 75.0, 6.0], [20.0, 70.0, 8.0], [90.0, 10.0, 10.0]];
        let heard = [true, true, true, true, false];
        let off = c.line_offsets_m(&states, &heard, 0.6);
        assert_eq!((off[0], off[4]), (0.0, 0.0));
        // Ranked by y from the top: 2, then 3, then 1.
        assert!(0.0 < off[2] && off[2] < off[3] && off[3] < off[1], "{off:?}");
        let half = |j: usize| (0.5 * cfg.drones.fov_deg.to_radians()).tan() * states[j][2];
        for (a, b, step) in [(0, 2, off[2]), (2, 3, off[3] - off[2]), (3, 1, off[1] - off[3])] {
            let r_sum = half(a) + half(b);
            let want = (0.6 * r_sum).max(2.0 * cfg.drones.r_safe_m + 0.1 * r_sum);
            assert!((step - want).abs() < 1e-12, "{a}-{b}: {step} vs {want}");
        }
    }
}
