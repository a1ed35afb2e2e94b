//! The collision avoidance (5) ‖X_i − X_j‖ ≥ 2·R_safe as linearised rows of a follower's QP,
//! solved in priority order (prioritised planning).
//!
//! Each step the leader solves first (it ignores (5), as in the paper), then the followers in
//! order of their distance to the leader. A follower treats every drone solved before it as
//! **committed**: that drone's plan of this step is known exactly (the single-integrator model
//! (3) is what the engine integrates), so the follower keeps the whole margin 2·R_safe from it
//! along the plan, with hard rows: n_kᵀX_i(k) ≥ n_kᵀX_j(k) + 2R_safe, n_k the unit vector from
//! X_j(k) to the follower's own predicted X̂_i(k). As ‖·‖ is convex, nᵀd ≤ ‖d‖ for a unit n, so a
//! plan that meets the k = 1 row is 2·R_safe clear of j at the next step (inner approximation).
//! Drones solved *after* it will yield to its plan; towards them the follower keeps to its side
//! of the buffered-Voronoi plane through the midpoint of the measured positions,
//! nᵀX_i(k) ≥ nᵀ(s_i + s_j)/2 + R_safe, but softly (slack weight [`YIELD_SLACK_WEIGHT`]): it
//! enters the other's cell only when the committed drones push it there, and the other then
//! moves away. Every pair has one hard full-margin constraint (in the later drone's QP), so the
//! swarm is safe whenever each follower can meet its hard rows at k = 1; a hard row that cannot
//! be met gets slack, counted as `slack_active` by the controller. With
//! `nmpc.separation_buffer_m` > 0 the k = 1 row is doubled by a buffer row that much further
//! out, priced below the zones' margin: a squeeze lands in the buffer, not under 2·R_safe.
//!
//! Without the priorities (static midpoint planes both ways, the previous design) a follower
//! boxed in by its neighbours' planes could not give way to the leader and the leader flew into
//! it: `docs/decisions.md`.

use crate::nmpc::HalfPlane;

/// Slack-penalty multiplier of the hard rows (against committed drones and zones). The penalty
/// is exact (linear in the slack), so a hard row is kept whenever its multiplier stays below
/// this weight × `slack_penalty`; it is far above [`YIELD_SLACK_WEIGHT`] because a row's price
/// is per metre along its own normal: at a ratio of 2, a follower whose hard row and a soft row
/// pointed apart gave up the hard one (0.455 m of it per metre moved against 0.972 m of the soft
/// one), 8–27 steps under 2·R_safe in N = 10 missions (`docs/decisions.md`).
pub const HARD_SLACK_WEIGHT: f64 = 100.0;

/// Slack-penalty multiplier of a follower's soft rows towards drones solved after it. Below
/// [`HARD_SLACK_WEIGHT`], so that a follower pushed by a committed drone gives way into the cell
/// of a later one instead of taking slack on the hard row; the measurements behind the value
/// are in `docs/decisions.md`.
pub const YIELD_SLACK_WEIGHT: f64 = 0.5;

/// Slack-penalty multiplier of the rows against a drone flying home (`[battery]`), between the
/// two above: a follower caught between a drone solved before it and a homing drone breaks the
/// homing row, never the committed one, and the homing drone, whose step is settled after the
/// formation's, gives way to the follower's next position
/// ([`crate::homing::yield_to_next_positions`]).
pub const HOMING_SLACK_WEIGHT: f64 = 10.0;

/// Extra margin added to 2·R_safe, metres: keeps a pair that meets its row exactly outside the
/// engine's strict `d < 2·R_safe` test after rounding (actions pass through a = u/u_max).
pub const MARGIN_EPS_M: f64 = 1e-6;

/// How another drone enters a follower's rows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObstacleKind {
    /// Solved earlier this step: `traj` is its committed plan; full margin, hard rows.
    Committed,
    /// Solved later: the soft midpoint plane (it yields to this drone's plan).
    Yields,
    /// A drone flying home: full margin along its plan, like [`ObstacleKind::Committed`], with
    /// the lower slack weight [`HOMING_SLACK_WEIGHT`].
    Homing,
}

/// Another drone, as an obstacle for (5).
#[derive(Clone, Debug)]
pub struct Obstacle<'a> {
    /// The obstacle's drone index (for the deterministic fallback direction).
    pub id: usize,
    /// Measured state now.
    pub pos: [f64; 3],
    /// Its trajectory X_j(k), k = 1…N_p: the committed plan ([`ObstacleKind::Committed`]);
    /// unused for [`ObstacleKind::Yields`].
    pub traj: &'a [[f64; 3]],
    pub kind: ObstacleKind,
}

/// Slack-penalty multiplier of the buffer rows (`nmpc.separation_buffer_m` beyond a hard row
/// (5)): above [`YIELD_SLACK_WEIGHT`], so a follower gives way into a later drone's cell before
/// it uses the buffer, and below the zones' weight ([`crate::keep_out::ZONE_SLACK_WEIGHT`]),
/// so a follower squeezed between a committed drone and a zone (two drones side by side in a
/// passage 2·R_safe wide after buffering) uses the buffer before the zone's margin.
pub const BUFFER_SLACK_WEIGHT: f64 = 5.0;

/// Rows of one QP with their slack variables: `slack_weight[s]` multiplies the slack penalty of
/// slack s, `kinds[s]` says what its rows stand for.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Rows {
    pub rows: Vec<HalfPlane>,
    pub slack_weight: Vec<f64>,
    pub kinds: Vec<SlackKind>,
}

/// What the rows of one slack stand for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SlackKind {
    /// Hard rows: their slack means (5) or a zone may be broken.
    Hard,
    /// A follower's soft rows towards a drone solved after it ([`YIELD_SLACK_WEIGHT`]).
    Yield,
    /// Buffer rows, `nmpc.separation_buffer_m` beyond a hard row (5) ([`BUFFER_SLACK_WEIGHT`]):
    /// their slack breaks nothing.
    Buffer,
}

/// The largest of `slack` among the slacks of `kind` (`kinds` as in [`Rows`]), metres.
pub fn max_slack_m(slack: &[f64], kinds: &[SlackKind], kind: SlackKind) -> f64 {
    slack.iter().zip(kinds).filter(|(_, &k)| k == kind).map(|(v, _)| *v).fold(0.0, f64::max)
}

impl Rows {
    /// A new slack with this weight for rows of this kind; returns its index.
    pub fn new_slack(&mut self, weight: f64, kind: SlackKind) -> usize {
        self.slack_weight.push(weight);
        self.kinds.push(kind);
        self.slack_weight.len() - 1
    }
}

/// The geometry the rows of one follower are built from.
#[derive(Clone, Copy, Debug)]
pub struct RowContext<'a> {
    /// Measured state s(0) and the follower's own predicted trajectory (linearisation point).
    pub s0: [f64; 3],
    pub own_pred: &'a [[f64; 3]],
    pub dt: f64,
    pub u_max: [f64; 3],
    pub n_c: usize,
    /// The follower's drone index (the fallback direction depends on the pair).
    pub id: usize,
}

impl RowContext<'_> {
    /// Whether the row nᵀX(k) ≥ c cannot become active within the input box from s(0)
    /// (exactly redundant, so it is dropped).
    pub fn out_of_reach(&self, n: [f64; 2], c: f64, k: usize) -> bool {
        let reach = self.dt * k as f64 * (n[0].abs() * self.u_max[0] + n[1].abs() * self.u_max[1]);
        n[0] * self.s0[0] + n[1] * self.s0[1] - reach >= c
    }

    /// Unit vector from `xj` to `xi`; for coincident points the measured offset to `pos_j`,
    /// then a fixed direction that depends on the pair (deterministic).
    fn unit(&self, xi: [f64; 3], xj: [f64; 3], pos_j: [f64; 3], id_j: usize) -> [f64; 2] {
        for (a, b) in [(xi, xj), (self.s0, pos_j)] {
            let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
            let d = dx.hypot(dy);
            if d >= 1e-6 {
                return [dx / d, dy / d];
            }
        }
        let (lo, hi) = (self.id.min(id_j), self.id.max(id_j));
        let ang = 2.399963229728653 * (lo * 257 + hi) as f64;
        let sg = if self.id < id_j { 1.0 } else { -1.0 };
        [sg * ang.cos(), sg * ang.sin()]
    }
}

/// Adds the rows (5) of one follower against `obstacles` to `out` (module docs). Committed
/// drones: one row and one hard slack per k (with one slack per obstacle a row at k = N_p that
/// cannot be met would relax the k = 1 row for free), and with `buffer_m` > 0 the k = 1 row
/// once more, `buffer_m` further out, with a buffer slack ([`BUFFER_SLACK_WEIGHT`]; at every k
/// it doubled the rows and cost 1.5–2× the NMPC time, `docs/decisions.md`). Later drones: the
/// static midpoint plane, linear in X(k), which is piecewise linear in k with breaks at
/// k = 1…N_c, so the rows at k = 1…N_c and N_p imply the others; they share one soft slack per
/// obstacle, and keep half the buffer.
pub fn collision_rows(ctx: &RowContext<'_>, obstacles: &[Obstacle<'_>], r_safe: f64, buffer_m: f64, out: &mut Rows) {
    let n_p = ctx.own_pred.len();
    let margin = 2.0 * r_safe + MARGIN_EPS_M;
    for ob in obstacles {
        let mut shared: Option<usize> = None;
        let source = ob.id as u32 + 1;
        for k in 1..=n_p {
            match ob.kind {
                ObstacleKind::Committed | ObstacleKind::Homing => {
                    let xj = ob.traj[k - 1];
                    let n = ctx.unit(ctx.own_pred[k - 1], xj, ob.pos, ob.id);
                    let c = n[0] * xj[0] + n[1] * xj[1] + margin;
                    if ctx.out_of_reach(n, c + buffer_m, k) {
                        continue;
                    }
                    let weight = if ob.kind == ObstacleKind::Committed { HARD_SLACK_WEIGHT } else { HOMING_SLACK_WEIGHT };
                    let slack = out.new_slack(weight, SlackKind::Hard);
                    out.rows.push(HalfPlane { k, slack: Some(slack), n, c, source });
                    if buffer_m > 0.0 && k == 1 {
                        let slack = out.new_slack(BUFFER_SLACK_WEIGHT, SlackKind::Buffer);
                        out.rows.push(HalfPlane { k, slack: Some(slack), n, c: c + buffer_m, source });
                    }
                }
                ObstacleKind::Yields => {
                    if k > ctx.n_c && k < n_p {
                        continue;
                    }
                    let n = ctx.unit(ctx.s0, ob.pos, ob.pos, ob.id);
                    let mid = [0.5 * (ctx.s0[0] + ob.pos[0]), 0.5 * (ctx.s0[1] + ob.pos[1])];
                    let c = n[0] * mid[0] + n[1] * mid[1] + 0.5 * (margin + buffer_m);
                    if ctx.out_of_reach(n, c, k) {
                        continue;
                    }
                    let slack = *shared.get_or_insert_with(|| out.new_slack(YIELD_SLACK_WEIGHT, SlackKind::Yield));
                    out.rows.push(HalfPlane { k, slack: Some(slack), n, c, source });
                }
            }
        }
    }
}
