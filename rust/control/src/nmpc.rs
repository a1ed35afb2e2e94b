//! The per-drone NMPC (2)–(16), condensed to a small QP and solved by Gauss–Newton with Clarabel.
//!
//! # The problem one drone solves ([`NmpcProblem`])
//!
//! Decision: U = [u(0); …; u(N_c−1)] ∈ R^{3·N_c}; inputs after N_c are held at u(N_c−1), so the
//! predictions of (3) are affine in U:
//! s(k) = s(0) + T_s·Σ_{m<k} u(min(m, N_c−1)), k = 1…N_p.
//! Plus one slack σ ≥ 0 per linearised collision row (see below).
//!
//! Cost (all terms optional through their weight, Table I):
//! - w_p·J_p, (8): Σ_k ‖X(k) − X̄(k)‖² (leader, Tracking);
//! - w_z·J_z, (9): Σ_k (z(k) − z̄)²;
//! - w_u·J_u, (10): Σ_{m<N_c} ‖u(m)‖²;
//! - w_Δu·J_Δu, (11): Σ_{m<N_c} ‖u(m) − u(m−1)‖², u(−1) the input applied last step;
//! - w_l·J_l, (13): Σ_k (ν(X(k) − X_1(k)) − r·(R(k) + R_1(k)))² (followers);
//! - w_f·J_f, (16): Σ_{j∈N_i} Σ_k (ν(X(k) − X_j(k)) − r·(R(k) + R_j(k)))² (followers, Recovery);
//! - c_σ·Σ_j σ_j (L1 penalty keeping the QP feasible).
//!
//! with R = z·tan(φ/2) = L/2 (footprint half-side, own R affine in U) and the smooth norm
//! ν(d) = √(‖d‖² + ε²). **Departure:** the paper's ‖d‖ is not differentiable at d = 0; ν differs
//! from it by at most ε (default [`DEFAULT_NORM_EPS`] = 1 cm), which is far below the distances
//! involved (the collision constraint keeps ‖d‖ ≥ 4 m for followers).
//!
//! Constraints: (6) |u_a(m)| ≤ u_max,a; (4) z_min ≤ z(k) ≤ z_max and the area 0 ≤ x, y ≤ W, H
//! (the engine's border rule, so predictions stay true); (5) linearised as half-planes
//! n_{jk}ᵀX(k) ≥ c_{jk} − σ_j ([`HalfPlane`], built by [`crate::separation`]). Because ‖·‖ is convex,
//! nᵀd ≤ ‖d‖ for a unit n, so a point that satisfies a half-plane with σ = 0 is truly
//! collision-free (inner approximation). The QP is always feasible: U = 0 satisfies (4), (6) when
//! s(0) is within the limits, and σ absorbs the half-planes.
//!
//! # Solving
//! Gauss–Newton: the residuals are linearised at U_lin (the drone's previous solution, shifted),
//! giving a convex QP with P = 2·Σ w·∇r∇rᵀ (PSD by construction). One QP per step is the
//! real-time iteration (full step); more iterations re-linearise at the new solution, with a
//! backtracking line search on the exact cost from the second QP on. Each QP is first solved
//! without constraints (a 3N_c Cholesky); when that point satisfies every constraint it *is* the
//! QP's optimum (convex QP), and Clarabel is skipped; likewise the box-only QP's optimum
//! ([`box_active_set`], KKT-certified) when it meets the other rows; with
//! [`SolverSettings::active_set`] (default) the dense dual active-set solver
//! ([`crate::active_set`], warm-started from the drone's previous active set) takes the box-only
//! step's place and solves the QP with every row and σ = 0, accepted when KKT-certified and no
//! slack would pay. Otherwise Clarabel's `DefaultSolver`
//! (verbose off, presolve off, finite b) solves it. Solved/AlmostSolved are accepted; any other
//! status makes the solver return the **fallback input**: U_lin clipped to the input box (the
//! previous plan, continued), and the event is counted by the caller.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT,
    SolverStatus,
};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::active_set::{self, Row, MAX_N};
use crate::error::ControlError;

/// One row of the QP for the active-set solver ([`NmpcProblem::qp_rows`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QpRow {
    pub row: Row,
    /// Identity across control steps (the warm start matches rows by it).
    pub key: u64,
    /// The slack that relaxes the row in the full QP (collision rows).
    pub slack: Option<usize>,
}

/// ε of the smooth norm ν(d) = √(‖d‖² + ε²) in J_l and J_f, metres.
pub const DEFAULT_NORM_EPS: f64 = 0.01;

/// The weights of one cost (7), (12), (14) or (15) (the config's Table I rows); a zero weight
/// removes the term.
pub use swarmcover::config::CostWeights as Weights;

/// One linearised collision row: nᵀX(k) ≥ c − σ_slack (k is 1-based, 1…N_p; σ = 0 for a hard row).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HalfPlane {
    pub k: usize,
    /// The row's slack, or `None` for a hard row (one that U = 0 satisfies).
    pub slack: Option<usize>,
    pub n: [f64; 2],
    pub c: f64,
    /// What the row comes from (an obstacle's drone index + 1, or a keep-out edge), with `k`
    /// the row's identity across control steps: the active-set warm start matches rows by it.
    #[serde(default)]
    pub source: u32,
}

/// The complete data of one drone's NMPC at one step: everything the solution depends on.
/// Serialisable, so a problem can be recorded and rebuilt in another solver (CasADi test).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NmpcProblem {
    pub dt: f64,
    pub n_p: usize,
    pub n_c: usize,
    /// Measured state s(0) = (x, y, z).
    pub s0: [f64; 3],
    /// Input applied in the previous step (u(−1) of J_Δu).
    pub u_prev: [f64; 3],
    pub u_max: [f64; 3],
    /// State bounds s_min ≤ s(k) ≤ s_max: x, y the area (the engine clamps positions to it;
    /// keeping the prediction inside keeps the prediction true), z the altitude limits (4).
    pub s_min: [f64; 3],
    pub s_max: [f64; 3],
    /// tan(φ/2): R = z·tan(φ/2).
    pub tan_half_fov: f64,
    /// r of (13), (16).
    pub r: f64,
    /// ε of the smooth norm.
    pub norm_eps: f64,
    pub slack_penalty: f64,
    /// Per-slack multiplier of `slack_penalty` (length `n_slack`).
    pub slack_weight: Vec<f64>,
    pub weights: Weights,
    /// X̄(k), k = 1…N_p (used when w_p > 0).
    pub x_ref: Vec<[f64; 2]>,
    /// z̄ (constant over the horizon).
    pub z_ref: f64,
    /// Leader's predicted states (x, y, z), k = 1…N_p (used when w_l > 0).
    pub leader: Vec<[f64; 3]>,
    /// Chain neighbours' predicted states for J_f, each k = 1…N_p (used when w_f > 0).
    pub neighbours: Vec<Vec<[f64; 3]>>,
    /// Linearised collision rows and the number of slacks they use.
    pub collision: Vec<HalfPlane>,
    pub n_slack: usize,
    /// Own altitudes z(k) used for R in J_l/J_f, k = 1…N_p; empty: R follows the decision z(k)
    /// (the paper's (13), (16) literally). See [`crate::FormationAltitude`].
    #[serde(default)]
    pub formation_z: Vec<f64>,
    /// Linearisation point of the first Gauss–Newton iteration, length 3·N_c.
    pub u_lin: Vec<f64>,
}

/// First trial slack of [`NmpcProblem::active_set_qp_elastic`], metres.
pub const ELASTIC_FIRST_SLACK_M: f64 = 1e-3;
/// Secant steps of [`NmpcProblem::active_set_qp_elastic`] at most.
pub const ELASTIC_MAX_STEPS: usize = 60;
/// Relative duality gap at which [`NmpcProblem::active_set_qp_elastic`] accepts the upper end
/// of a bracket on σ.
pub const ELASTIC_OBJECTIVE_TOL: f64 = 1e-9;
/// Width of the bracket on σ at which [`NmpcProblem::active_set_qp_elastic`] checks the gap, m.
pub const ELASTIC_BRACKET_M: f64 = 1e-12;
/// Slacks tried by [`NmpcProblem::active_set_qp_elastic`] at most.
pub const ELASTIC_MAX_TRIES: usize = 3;

/// Clarabel settings derived from the config.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolverSettings {
    pub tol: f64,
    pub max_iter: u32,
    /// Gauss–Newton QPs per solve (1 = real-time iteration).
    pub qp_iterations: usize,
    /// Stop iterating when the step ‖ΔU‖∞ falls below this.
    pub step_tol: f64,
    /// Try the dense active-set solver ([`crate::active_set`]) before Clarabel. Off: the
    /// previous path (unconstrained and box-only shortcuts, then Clarabel).
    #[serde(default = "default_true")]
    pub active_set: bool,
}

fn default_true() -> bool {
    true
}

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings {
            tol: 1e-7,
            max_iter: 50,
            qp_iterations: 1,
            step_tol: 1e-9,
            active_set: true,
        }
    }
}

/// How one QP was solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum QpStatus {
    /// The unconstrained minimiser was feasible (Clarabel not called).
    Unconstrained,
    /// A small active-set iteration on the input box (6) alone found a KKT point (sufficient
    /// for a convex QP) that also meets every other row with σ = 0, hence the QP's optimum
    /// (Clarabel not called).
    BoxActiveSet,
    /// The dense active-set solver ([`crate::active_set`]) found a KKT-certified optimum of the
    /// QP with σ = 0 whose multipliers show that no slack would lower the cost (Clarabel not
    /// called).
    ActiveSet,
    Solved,
    AlmostSolved,
    /// Clarabel returned another status; the fallback input was used.
    Failed,
}

/// The result of [`NmpcProblem::solve`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NmpcSolution {
    pub u: Vec<f64>,
    pub slack: Vec<f64>,
    /// The (nonlinear) cost at (u, slack).
    pub cost: f64,
    /// Status of the last QP.
    pub status: QpStatus,
    /// Clarabel's status text when it failed.
    pub failure: Option<String>,
    pub fallback: bool,
    pub qp_solves: usize,
    pub clarabel_calls: usize,
    pub ipm_iterations: u32,
    /// Keys of the rows active at the last QP's solution ([`NmpcProblem::qp_rows`]): the warm
    /// start of the next step's active-set solve.
    #[serde(default)]
    pub active_set: Vec<u64>,
    /// Iterations of the active-set solver (factorisations), summed over the QPs.
    #[serde(default)]
    pub active_set_iterations: usize,
}

/// Coefficient of u(m) in s(k) − s(0) (without T_s): 1 when m < k for m < N_c−1; k−(N_c−1) for
/// the held last input.
#[inline]
fn coef(k: usize, m: usize, n_c: usize) -> f64 {
    if m + 1 < n_c {
        if m < k {
            1.0
        } else {
            0.0
        }
    } else {
        k.saturating_sub(n_c - 1) as f64
    }
}

impl NmpcProblem {
    /// Checks sizes and finiteness; every public entry point calls it.
    pub fn validate(&self) -> Result<(), ControlError> {
        let bad = |m: &str| Err(ControlError::Problem(m.to_string()));
        if self.n_c < 1 || self.n_c > 4 || self.n_c > self.n_p || self.n_p > 50 {
            return bad("need 1 <= n_c <= min(4, n_p) and n_p <= 50");
        }
        if self.u_lin.len() != 3 * self.n_c {
            return bad("u_lin must have 3*n_c entries");
        }
        if self.slack_weight.len() != self.n_slack
            || self
                .slack_weight
                .iter()
                .any(|&w| !(w > 0.0 && w.is_finite()))
        {
            return bad("slack_weight must have n_slack positive finite entries");
        }
        if !self.formation_z.is_empty() && self.formation_z.len() != self.n_p {
            return bad("formation_z must be empty or have n_p entries");
        }
        if self.weights.w_p > 0.0 && self.x_ref.len() != self.n_p {
            return bad("x_ref must have n_p entries");
        }
        if self.weights.w_l > 0.0 && self.leader.len() != self.n_p {
            return bad("leader prediction must have n_p entries");
        }
        if self.weights.w_f > 0.0 && self.neighbours.iter().any(|n| n.len() != self.n_p) {
            return bad("neighbour predictions must have n_p entries");
        }
        if self
            .collision
            .iter()
            .any(|h| h.k < 1 || h.k > self.n_p || h.slack.is_some_and(|s| s >= self.n_slack))
        {
            return bad("collision row with k outside 1..=n_p or slack index out of range");
        }
        let w = &self.weights;
        let mut nums = vec![
            self.dt,
            self.tan_half_fov,
            self.r,
            self.norm_eps,
            self.slack_penalty,
            self.z_ref,
            w.w_l,
            w.w_p,
            w.w_f,
            w.w_z,
            w.w_u,
            w.w_du,
        ];
        nums.extend(
            self.s0
                .iter()
                .chain(&self.u_prev)
                .chain(&self.u_max)
                .chain(&self.s_min)
                .chain(&self.s_max)
                .chain(&self.u_lin),
        );
        nums.extend(self.x_ref.iter().flatten());
        nums.extend(self.formation_z.iter());
        nums.extend(self.leader.iter().flatten());
        nums.extend(self.neighbours.iter().flatten().flatten());
        nums.extend(self.collision.iter().flat_map(|h| [h.n[0], h.n[1], h.c]));
        if nums.iter().any(|v| !v.is_finite()) {
            return bad("non-finite problem data");
        }
        if self.dt <= 0.0
            || self.u_max.iter().any(|&u| u <= 0.0)
            || (0..3).any(|a| self.s_min[a] >= self.s_max[a])
            || self.slack_penalty <= 0.0
        {
            return bad("need dt > 0, u_max > 0, s_min < s_max, slack_penalty > 0");
        }
        if [w.w_l, w.w_p, w.w_f, w.w_z, w.w_u, w.w_du]
            .iter()
            .any(|&v| v < 0.0)
        {
            return bad("weights must be >= 0");
        }
        Ok(())
    }

    fn nu(&self) -> usize {
        3 * self.n_c
    }

    /// Predicted state s(k), k = 0…N_p, for inputs `u` (length 3·N_c).
    pub fn predict(&self, u: &[f64], k: usize) -> [f64; 3] {
        let mut s = self.s0;
        for m in 0..self.n_c {
            let c = self.dt * coef(k, m, self.n_c);
            for a in 0..3 {
                s[a] += c * u[3 * m + a];
            }
        }
        s
    }

    /// The whole predicted trajectory s(1)…s(N_p).
    pub fn trajectory(&self, u: &[f64]) -> Vec<[f64; 3]> {
        (1..=self.n_p).map(|k| self.predict(u, k)).collect()
    }

    #[inline]
    fn snorm(&self, dx: f64, dy: f64) -> f64 {
        (dx * dx + dy * dy + self.norm_eps * self.norm_eps).sqrt()
    }

    /// The cost of the module docs, evaluated exactly (nonlinear terms included) at (u, σ).
    pub fn cost(&self, u: &[f64], slack: &[f64]) -> f64 {
        let mut j = 0.0;
        self.for_each_residual::<false>(u, |w, r0, _| j += w * r0 * r0);
        j + self.slack_penalty
            * slack
                .iter()
                .zip(&self.slack_weight)
                .map(|(s, w)| s * w)
                .sum::<f64>()
    }

    /// Visits every residual of the cost at `u` with its weight, value and gradient ∂r/∂U
    /// (`GRAD = false`: the gradient is not filled in).
    fn for_each_residual<const GRAD: bool>(&self, u: &[f64], mut f: impl FnMut(f64, f64, &[f64; 12])) {
        let (n_c, dt) = (self.n_c, self.dt);
        let w = &self.weights;
        let mut g = [0.0f64; 12];
        // Gradient of one state axis at step k.
        let axis_grad = |k: usize, a: usize, g: &mut [f64; 12]| {
            if !GRAD {
                return;
            }
            g.fill(0.0);
            for m in 0..n_c {
                g[3 * m + a] = dt * coef(k, m, n_c);
            }
        };
        for k in 1..=self.n_p {
            let s = self.predict(u, k);
            if w.w_p > 0.0 {
                for a in 0..2 {
                    axis_grad(k, a, &mut g);
                    f(w.w_p, s[a] - self.x_ref[k - 1][a], &g);
                }
            }
            if w.w_z > 0.0 {
                axis_grad(k, 2, &mut g);
                f(w.w_z, s[2] - self.z_ref, &g);
            }
            let mut formation = |wt: f64, o: &[f64; 3], g: &mut [f64; 12]| {
                let (dx, dy) = (s[0] - o[0], s[1] - o[1]);
                let nu = self.snorm(dx, dy);
                let own_z = if self.formation_z.is_empty() {
                    s[2]
                } else {
                    self.formation_z[k - 1]
                };
                let rr = self.r * self.tan_half_fov * (own_z + o[2]);
                let dz = if self.formation_z.is_empty() {
                    -self.r * self.tan_half_fov
                } else {
                    0.0
                };
                let (ex, ey) = (dx / nu, dy / nu);
                if !GRAD {
                    return f(wt, nu - rr, g);
                }
                g.fill(0.0);
                for m in 0..n_c {
                    let c = dt * coef(k, m, n_c);
                    g[3 * m] = c * ex;
                    g[3 * m + 1] = c * ey;
                    g[3 * m + 2] = c * dz;
                }
                f(wt, nu - rr, g);
            };
            if w.w_l > 0.0 {
                formation(w.w_l, &self.leader[k - 1], &mut g);
            }
            if w.w_f > 0.0 {
                for nb in &self.neighbours {
                    formation(w.w_f, &nb[k - 1], &mut g);
                }
            }
        }
        for m in 0..n_c {
            for a in 0..3 {
                let i = 3 * m + a;
                if w.w_u > 0.0 {
                    if GRAD {
                        g.fill(0.0);
                        g[i] = 1.0;
                    }
                    f(w.w_u, u[i], &g);
                }
                if w.w_du > 0.0 {
                    if GRAD {
                        g.fill(0.0);
                        g[i] = 1.0;
                        if m > 0 {
                            g[i - 3] = -1.0;
                        }
                    }
                    let prev = if m == 0 { self.u_prev[a] } else { u[i - 3] };
                    f(w.w_du, u[i] - prev, &g);
                }
            }
        }
    }

    /// The Gauss–Newton QP at `u_lin`: P (dense, 3N_c square) and q such that the model cost
    /// is ½UᵀPU + qᵀU + const.
    pub fn gn_model(&self, u_lin: &[f64]) -> (DMatrix<f64>, DVector<f64>) {
        let nu = self.nu();
        let mut p = DMatrix::<f64>::zeros(nu, nu);
        let mut q = DVector::<f64>::zeros(nu);
        let pm = p.as_mut_slice();
        self.for_each_residual::<true>(u_lin, |w, r0, g| {
            // r(U) ≈ r0 + gᵀ(U − U_lin) = (r0 − gᵀU_lin) + gᵀU
            let gu: f64 = (0..nu).map(|i| g[i] * u_lin[i]).sum();
            let c = r0 - gu;
            // Only the gradient's nonzero entries change P and q (most residuals touch N_c or
            // fewer of the 3·N_c inputs).
            let mut nz = [0usize; 12];
            let mut n_nz = 0;
            for (i, &gi) in g[..nu].iter().enumerate() {
                if gi != 0.0 {
                    nz[n_nz] = i;
                    n_nz += 1;
                }
            }
            let nz = &nz[..n_nz];
            for &i in nz {
                q[i] += 2.0 * w * g[i] * c;
                for &jx in nz {
                    pm[jx * nu + i] += 2.0 * w * g[i] * g[jx];
                }
            }
        });
        (p, q)
    }

    /// Whether (u, σ = 0) satisfies every constraint to `tol`.
    fn feasible(&self, u: &[f64], tol: f64) -> bool {
        for m in 0..self.n_c {
            for a in 0..3 {
                if u[3 * m + a].abs() > self.u_max[a] + tol {
                    return false;
                }
            }
        }
        for k in 1..=self.n_p {
            let s = self.predict(u, k);
            if (0..3).any(|a| s[a] > self.s_max[a] + tol || s[a] < self.s_min[a] - tol) {
                return false;
            }
        }
        self.collision.iter().all(|h| {
            let s = self.predict(u, h.k);
            h.n[0] * s[0] + h.n[1] * s[1] >= h.c - tol
        })
    }

    /// Rows (k, axis, upper) of the state bounds that can become active within the input box
    /// (the others are implied by (6) and dropped).
    fn active_state_rows(&self) -> Vec<(usize, usize, bool)> {
        let mut rows = vec![];
        for k in 1..=self.n_p {
            for a in 0..3 {
                let reach = self.dt * k as f64 * self.u_max[a];
                if self.s0[a] + reach > self.s_max[a] {
                    rows.push((k, a, true));
                }
                if self.s0[a] - reach < self.s_min[a] {
                    rows.push((k, a, false));
                }
            }
        }
        rows
    }

    /// The rows of the QP with σ = 0 in the active-set solver's form aᵀU ≥ b, each with a key
    /// that identifies it across control steps (input box: axis and side; state bounds: k, axis
    /// and side; collision rows: source and k) and its slack.
    pub fn qp_rows(&self) -> Vec<QpRow> {
        let nu = self.nu();
        let mut rows = Vec::with_capacity(2 * nu + self.collision.len() + 4);
        for i in 0..nu {
            for upper in [false, true] {
                let mut a = [0.0; MAX_N];
                a[i] = if upper { -1.0 } else { 1.0 };
                rows.push(QpRow { row: Row { a, b: -self.u_max[i % 3] }, key: (i as u64) << 1 | upper as u64, slack: None });
            }
        }
        for (k, ax, upper) in self.active_state_rows() {
            let sg = if upper { -1.0 } else { 1.0 };
            let mut a = [0.0; MAX_N];
            for m in 0..self.n_c {
                a[3 * m + ax] = sg * self.dt * coef(k, m, self.n_c);
            }
            let b = if upper { self.s0[ax] - self.s_max[ax] } else { self.s_min[ax] - self.s0[ax] };
            let key = 1 << 56 | (k as u64) << 8 | (ax as u64) << 1 | upper as u64;
            rows.push(QpRow { row: Row { a, b }, key, slack: None });
        }
        for h in &self.collision {
            let mut a = [0.0; MAX_N];
            for m in 0..self.n_c {
                let c = self.dt * coef(h.k, m, self.n_c);
                a[3 * m] = c * h.n[0];
                a[3 * m + 1] = c * h.n[1];
            }
            let b = h.c - h.n[0] * self.s0[0] - h.n[1] * self.s0[1];
            let key = 2 << 56 | (h.source as u64) << 8 | h.k as u64;
            rows.push(QpRow { row: Row { a, b }, key, slack: h.slack });
        }
        rows
    }

    /// The QP at `p`, `q` by the dense active-set solver with σ = 0, warm-started from the rows
    /// whose keys are in `warm`. Returns U and the solver's answer only when it is certified and
    /// no slack would lower the cost: every slack's rows have multipliers summing to at most its
    /// price c_σ·w_s (the optimality condition of σ_s = 0 in the full QP, whose cost is strictly
    /// convex in U, so that U is its unique optimum).
    pub fn active_set_qp(&self, p: &DMatrix<f64>, q: &DVector<f64>, rows: &[QpRow], warm: &[u64]) -> Result<active_set::Solution, active_set::Failure> {
        let plain: Vec<Row> = rows.iter().map(|r| r.row).collect();
        let warm_ix: Vec<usize> = warm.iter().filter_map(|k| rows.iter().position(|r| r.key == *k)).collect();
        let sol = active_set::solve(p, q, &plain, &warm_ix, &active_set::Settings::default())?;
        let price = self.slack_prices(rows, &sol);
        let cheap = price
            .iter()
            .zip(&self.slack_weight)
            .all(|(u, w)| *u <= self.slack_penalty * w);
        if cheap {
            Ok(sol)
        } else {
            Err(active_set::Failure::NotCertified)
        }
    }

    /// Per slack, the sum of the multipliers of its rows in `sol` (what σ_s = 0 costs at the
    /// margin; σ_s = 0 is optimal while it is at most the slack's price).
    fn slack_prices(&self, rows: &[QpRow], sol: &active_set::Solution) -> Vec<f64> {
        let mut price = vec![0.0; self.n_slack];
        for (&j, &u) in sol.active.iter().zip(&sol.multipliers) {
            if let Some(s) = rows[j].slack {
                price[s] += u;
            }
        }
        price
    }

    /// [`Self::active_set_qp`] where one slack may pay. When the rows of exactly one slack s
    /// hold multipliers above its price c = c_σ·w_s at σ = 0 (or the rows have no point with
    /// σ = 0 and s is the one cheapest slack), the optimum has σ_s > 0 with the multipliers of
    /// s's rows summing to c (the optimality condition of σ_s). That sum is a non-increasing,
    /// piecewise-linear function of σ_s in the QP with s's rows relaxed by σ_s (unbounded where
    /// that QP becomes infeasible), so safeguarded secant steps on it (inside a bracket, else
    /// bisection or growth), each QP solved by the active-set solver warm-started from the
    /// last, find σ_s. The answer is accepted when the solver certified the relaxed QP, every
    /// other slack's rows stay within their price, and either the sum is c to 1e-9 relative
    /// (then these are the KKT conditions of the full QP in (U, σ)) or, where the sum jumps
    /// across c (degenerate rows) or σ* is where the relaxed QP starts to have a point, hi of a
    /// bracket (lo, hi] of width [`ELASTIC_BRACKET_M`] has a relative duality gap ≤
    /// [`ELASTIC_OBJECTIVE_TOL`] against multipliers built from both ends
    /// ([`Self::elastic_multipliers`], [`Self::duality_gap`]). Anything else (two slacks
    /// needed, no certificate) goes to Clarabel. Returns the solution and the slacks.
    pub fn active_set_qp_elastic(&self, p: &DMatrix<f64>, q: &DVector<f64>, rows: &[QpRow], warm: &[u64]) -> Result<(active_set::Solution, Vec<f64>), active_set::Failure> {
        use active_set::Failure;
        let settings = active_set::Settings::default();
        let solve_at = |sigma: f64, slack: usize, warm_ix: &[usize]| {
            let relaxed: Vec<Row> = rows
                .iter()
                .map(|r| Row { b: if r.slack == Some(slack) { r.row.b - sigma } else { r.row.b }, ..r.row })
                .collect();
            active_set::solve_with_ray(p, q, &relaxed, warm_ix, &settings)
        };
        let prices = |sol: &active_set::Solution| self.slack_prices(rows, sol);
        let cap = |s: usize| self.slack_penalty * self.slack_weight[s];
        let warm_ix: Vec<usize> = warm.iter().filter_map(|k| rows.iter().position(|r| r.key == *k)).collect();
        // The slacks to try freeing, each with what is known at σ = 0: its multipliers (the
        // slack's price is exceeded) or the Farkas ray (no point). A certified answer is the
        // optimum whichever slack found it.
        type Start = Result<active_set::Solution, Vec<(usize, f64)>>;
        let (tries, start): (Vec<usize>, Start) = match solve_at(0.0, usize::MAX, &warm_ix) {
            Ok(sol0) => {
                let price0 = prices(&sol0);
                let over: Vec<usize> = (0..self.n_slack).filter(|&s| price0[s] > cap(s)).collect();
                if over.is_empty() {
                    return Ok((sol0, vec![0.0; self.n_slack]));
                }
                (over, Ok(sol0))
            }
            // Only a slack whose rows carry the ray's weight can make a point appear; the
            // cheapest first.
            Err((Failure::Infeasible, ray)) => {
                let mut on_ray: Vec<usize> = (0..self.n_slack).filter(|&s| ray.iter().any(|&(j, y)| y > 0.0 && rows[j].slack == Some(s))).collect();
                on_ray.sort_by(|&a, &b| self.slack_weight[a].total_cmp(&self.slack_weight[b]));
                (on_ray, Err(ray))
            }
            Err((e, _)) => return Err(e),
        };
        let mut failure = Failure::NotCertified;
        for &slack in tries.iter().take(ELASTIC_MAX_TRIES) {
            match self.elastic_search((p, q, rows), slack, &start, &solve_at, &prices) {
                Ok(found) => return Ok(found),
                Err(e) => failure = e,
            }
        }
        Err(failure)
    }

    /// The search of [`Self::active_set_qp_elastic`] for σ of `slack`, from what is known at
    /// σ = 0 (`start`: the multipliers there, or the Farkas ray of "no point").
    fn elastic_search(
        &self,
        (p, q, rows): (&DMatrix<f64>, &DVector<f64>, &[QpRow]),
        slack: usize,
        start: &Result<active_set::Solution, Vec<(usize, f64)>>,
        solve_at: &dyn Fn(f64, usize, &[usize]) -> Result<active_set::Solution, (active_set::Failure, Vec<(usize, f64)>)>,
        prices: &dyn Fn(&active_set::Solution) -> Vec<f64>,
    ) -> Result<(active_set::Solution, Vec<f64>), active_set::Failure> {
        use active_set::Failure;
        let cap = |s: usize| self.slack_penalty * self.slack_weight[s];
        let c = cap(slack);
        // f(σ) = Σ multipliers of the slack's rows − c is non-increasing: a bracket lo < σ* ≤ hi
        // with f(hi) < 0 and lo's certificate (its multipliers, f(lo) > 0, or a Farkas ray: no
        // point at lo), hi's solution, and the last feasible point for secant steps.
        let mut lo: (f64, Option<Result<active_set::Solution, Vec<(usize, f64)>>>) = (0.0, Some(start.clone()));
        let mut hi: Option<(f64, active_set::Solution)> = None;
        let (mut last, mut warm_b) = match start {
            Ok(sol0) => (Some((0.0, prices(sol0)[slack] - c)), sol0.active.clone()),
            Err(_) => (None, vec![]),
        };
        let mut sigma = ELASTIC_FIRST_SLACK_M;
        if let Err(ray) = start {
            if let Some((bound, _)) = self.ray_bound(rows, slack, ray, 0.0) {
                lo = (bound, Some(Err(ray.clone())));
                sigma = bound + 0.5 * ELASTIC_BRACKET_M;
            }
        }
        for _ in 0..ELASTIC_MAX_STEPS {
            let mut secant = None;
            let mut after_ray = None;
            match solve_at(sigma, slack, &warm_b) {
                Err((Failure::Infeasible, ray)) => match self.ray_bound(rows, slack, &ray, sigma) {
                    Some((bound, true)) => {
                        lo = (bound, Some(Err(ray)));
                        after_ray = Some(bound + 0.5 * ELASTIC_BRACKET_M);
                    }
                    _ => lo = (sigma, Some(Err(ray))),
                },
                Err((e, _)) => return Err(e),
                Ok(sol) => {
                    let price = prices(&sol);
                    let f = price[slack] - c;
                    if f.abs() <= 1e-9 * (1.0 + c) {
                        // The KKT conditions of the full QP, when the other slacks' rows keep
                        // within their price.
                        if (0..self.n_slack).any(|t| t != slack && price[t] > cap(t)) {
                            return Err(Failure::NotCertified);
                        }
                        let mut sigmas = vec![0.0; self.n_slack];
                        sigmas[slack] = sigma;
                        return Ok((sol, sigmas));
                    }
                    secant = last.and_then(|(sp, fp)| {
                        let slope = (f - fp) / (sigma - sp);
                        (slope < 0.0).then(|| sigma - f / slope)
                    });
                    last = Some((sigma, f));
                    warm_b = sol.active.clone();
                    if f > 0.0 {
                        lo = (sigma, Some(Ok(sol)));
                    } else {
                        hi = Some((sigma, sol));
                    }
                }
            }
            // σ* where the sum jumps across c (degenerate rows) or where the relaxed QP starts
            // to have a point: accept hi's point as soon as a duality gap certifies it.
            if let (Some(lo_cert), Some((h, hi_sol))) = (&lo.1, &hi) {
                let mut sigmas = vec![0.0; self.n_slack];
                sigmas[slack] = *h;
                let lam = self.elastic_multipliers(rows, slack, lo_cert, hi_sol);
                let cost = self.qp_objective(p, q, &hi_sol.x, &sigmas);
                if lam.and_then(|lam| self.duality_gap(p, q, rows, &lam, cost)).is_some_and(|gap| gap <= ELASTIC_OBJECTIVE_TOL * (1.0 + cost.abs())) {
                    let (_, sol) = hi.expect("checked");
                    return Ok((sol, sigmas));
                }
                if h - lo.0 <= ELASTIC_BRACKET_M {
                    return Err(Failure::NotCertified);
                }
            }
            let h = hi.as_ref().map(|(h, _)| *h);
            sigma = match (secant, h) {
                _ if after_ray.is_some_and(|x| h.is_none_or(|h| x < h)) => after_ray.expect("checked"),
                (Some(x), _) if x > lo.0 && h.is_none_or(|h| x < h) => x,
                (_, Some(h)) => 0.5 * (lo.0 + h),
                _ => 4.0 * sigma,
            };
        }
        Err(Failure::IterationCap)
    }

    /// The least σ of the freed slack that Farkas ray `ray` (found at σ = `at`) does not rule
    /// out: it proves "no point" wherever Σ y_j (b_j − σ [j ∈ slack]) > 0, i.e. for
    /// σ < bᵀy / Σ_slack y. Returns (that bound, whether it lies beyond `at`); None when the
    /// slack's rows carry none of the ray.
    fn ray_bound(&self, rows: &[QpRow], slack: usize, ray: &[(usize, f64)], at: f64) -> Option<(f64, bool)> {
        let s_y: f64 = ray.iter().filter(|(j, _)| rows[*j].slack == Some(slack)).map(|(_, y)| y).sum();
        let b_y: f64 = ray.iter().map(|&(j, y)| y * rows[j].row.b).sum();
        (s_y > 0.0).then(|| (b_y / s_y, b_y / s_y > at))
    }

    /// Multipliers of the full QP from the two ends of a bracket on the freed slack's σ, such
    /// that that slack's rows sum to its price c: hi's multipliers (sum below c) mixed with lo's
    /// (sum above c), or moved along lo's Farkas ray (lo had no point). None when no mix reaches
    /// c or another slack's rows would exceed their price.
    fn elastic_multipliers(&self, rows: &[QpRow], slack: usize, lo: &Result<active_set::Solution, Vec<(usize, f64)>>, hi: &active_set::Solution) -> Option<Vec<f64>> {
        let dense = |pairs: &mut dyn Iterator<Item = (usize, f64)>| {
            let mut lam = vec![0.0; rows.len()];
            for (j, m) in pairs {
                lam[j] += m;
            }
            lam
        };
        let group_sum = |lam: &[f64], s: usize| -> f64 { rows.iter().zip(lam).filter(|(r, _)| r.slack == Some(s)).map(|(_, l)| l).sum() };
        let cap = |s: usize| self.slack_penalty * self.slack_weight[s];
        let l_hi = dense(&mut hi.active.iter().copied().zip(hi.multipliers.iter().copied()));
        let s_hi = group_sum(&l_hi, slack);
        let lam: Vec<f64> = match lo {
            Ok(sol) => {
                let l_lo = dense(&mut sol.active.iter().copied().zip(sol.multipliers.iter().copied()));
                let s_lo = group_sum(&l_lo, slack);
                if !(s_lo > cap(slack) && cap(slack) > s_hi) {
                    return None;
                }
                let theta = (cap(slack) - s_hi) / (s_lo - s_hi);
                l_lo.iter().zip(&l_hi).map(|(a, b)| theta * a + (1.0 - theta) * b).collect()
            }
            Err(ray) => {
                let y = dense(&mut ray.iter().copied());
                let s_y = group_sum(&y, slack);
                if !(s_y > 0.0) {
                    return None;
                }
                let t = (cap(slack) - s_hi) / s_y;
                l_hi.iter().zip(&y).map(|(a, b)| a + t * b).collect()
            }
        };
        let within = (0..self.n_slack).all(|s| group_sum(&lam, s) <= cap(s) * (1.0 + 1e-12)) && lam.iter().all(|&l| l >= 0.0);
        within.then_some(lam)
    }

    /// cost − g(λ) for dual-feasible multipliers λ ≥ 0 of the full QP (every slack's rows within
    /// their price), g(λ) = −½(q − Aᵀλ)ᵀP⁻¹(q − Aᵀλ) + bᵀλ ≤ the optimum: a bound on how far a
    /// point of cost `cost` is from optimal.
    fn duality_gap(&self, p: &DMatrix<f64>, q: &DVector<f64>, rows: &[QpRow], lam: &[f64], cost: f64) -> Option<f64> {
        let mut r = q.clone();
        for (row, l) in rows.iter().zip(lam) {
            for i in 0..self.nu() {
                r[i] -= l * row.row.a[i];
            }
        }
        let pr = p.clone().cholesky()?.solve(&r);
        let g = -0.5 * r.dot(&pr) + rows.iter().zip(lam).map(|(row, l)| l * row.row.b).sum::<f64>();
        Some(cost - g)
    }

    /// The QP at `p`, `q` by Clarabel alone with tolerance `tol` (tests): x = [U; σ] and the
    /// status.
    pub fn clarabel_reference(&self, p: &DMatrix<f64>, q: &DVector<f64>, tol: f64) -> Result<(Vec<f64>, SolverStatus), String> {
        let cl = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .max_iter(200)
            .tol_gap_abs(tol)
            .tol_gap_rel(tol)
            .tol_feas(tol)
            .build()
            .map_err(|e| format!("{e:?}"))?;
        self.clarabel_qp(p, q, &cl).map(|(x, st, _)| (x, st))
    }

    /// The QP's objective ½UᵀPU + qᵀU + c_σ·Σ w_s σ_s (without the model's constant).
    pub fn qp_objective(&self, p: &DMatrix<f64>, q: &DVector<f64>, u: &[f64], slack: &[f64]) -> f64 {
        let n = u.len();
        let quad: f64 = (0..n).map(|i| u[i] * (0.5 * (0..n).map(|j| p[(i, j)] * u[j]).sum::<f64>() + q[i])).sum();
        quad + self.slack_penalty * slack.iter().zip(&self.slack_weight).map(|(s, w)| s * w).sum::<f64>()
    }

    /// One QP with Clarabel at `u_lin`. Returns (x = [U; σ], status, iterations).
    fn clarabel_qp(
        &self,
        p: &DMatrix<f64>,
        q: &DVector<f64>,
        settings: &DefaultSettings<f64>,
    ) -> Result<(Vec<f64>, SolverStatus, u32), String> {
        let nu = self.nu();
        let ns = self.n_slack;
        let n = nu + ns;
        // P: upper triangle of the U block (σ enters linearly).
        let mut colptr = Vec::with_capacity(n + 1);
        let mut rowval = vec![];
        let mut nzval = vec![];
        colptr.push(0);
        for j in 0..n {
            if j < nu {
                for i in 0..=j {
                    rowval.push(i);
                    nzval.push(p[(i, j)]);
                }
            }
            colptr.push(rowval.len());
        }
        let pm = CscMatrix::new(n, n, colptr, rowval, nzval);
        let mut qv: Vec<f64> = q.iter().copied().collect();
        qv.extend(self.slack_weight.iter().map(|w| self.slack_penalty * w));
        // A x ≤ b rows (all NonnegativeCone).
        let (mut ri, mut ci, mut vv, mut b) = (vec![], vec![], vec![], vec![]);
        let mut row = 0usize;
        for i in 0..nu {
            let a = i % 3;
            ri.push(row);
            ci.push(i);
            vv.push(1.0);
            b.push(self.u_max[a]);
            row += 1;
            ri.push(row);
            ci.push(i);
            vv.push(-1.0);
            b.push(self.u_max[a]);
            row += 1;
        }
        for (k, a, upper) in self.active_state_rows() {
            let sg = if upper { 1.0 } else { -1.0 };
            for m in 0..self.n_c {
                let c = self.dt * coef(k, m, self.n_c);
                if c != 0.0 {
                    ri.push(row);
                    ci.push(3 * m + a);
                    vv.push(sg * c);
                }
            }
            b.push(if upper {
                self.s_max[a] - self.s0[a]
            } else {
                self.s0[a] - self.s_min[a]
            });
            row += 1;
        }
        for h in &self.collision {
            // nᵀ(X0 + dt·ΣcU) ≥ c − σ  ⇔  −dt·Σc nᵀu_m − σ ≤ nᵀX0 − c
            for m in 0..self.n_c {
                let c = self.dt * coef(h.k, m, self.n_c);
                if c != 0.0 {
                    for a in 0..2 {
                        ri.push(row);
                        ci.push(3 * m + a);
                        vv.push(-c * h.n[a]);
                    }
                }
            }
            if let Some(sl) = h.slack {
                ri.push(row);
                ci.push(nu + sl);
                vv.push(-1.0);
            }
            b.push(h.n[0] * self.s0[0] + h.n[1] * self.s0[1] - h.c);
            row += 1;
        }
        for s in 0..ns {
            ri.push(row);
            ci.push(nu + s);
            vv.push(-1.0);
            b.push(0.0);
            row += 1;
        }
        let am = CscMatrix::new_from_triplets(row, n, ri, ci, vv);
        let cones = [NonnegativeConeT(row)];
        let mut solver = DefaultSolver::new(&pm, &qv, &am, &b, &cones, settings.clone())
            .map_err(|e| format!("{e:?}"))?;
        solver.solve();
        let sol = &solver.solution;
        Ok((sol.x.clone(), sol.status, sol.iterations))
    }

    /// Solves the problem (Gauss–Newton, `settings.qp_iterations` QPs at most), the active-set
    /// solver starting cold.
    pub fn solve(&self, settings: &SolverSettings) -> Result<NmpcSolution, ControlError> {
        self.solve_warm(settings, &[])
    }

    /// [`Self::solve`], with the active-set solver warm-started from the rows of keys `warm`
    /// (the previous step's [`NmpcSolution::active_set`]).
    pub fn solve_warm(&self, settings: &SolverSettings, warm: &[u64]) -> Result<NmpcSolution, ControlError> {
        self.validate()?;
        let rows = if settings.active_set { self.qp_rows() } else { vec![] };
        let mut warm: Vec<u64> = warm.to_vec();
        let nu = self.nu();
        // Clarabel's settings are built at its first call (most solves never reach it).
        let mut cl: Option<DefaultSettings<f64>> = None;
        let mut u = self.u_lin.clone();
        let mut slack = vec![0.0; self.n_slack];
        let mut sol = NmpcSolution {
            u: vec![],
            slack: vec![],
            cost: 0.0,
            status: QpStatus::Unconstrained,
            failure: None,
            fallback: false,
            qp_solves: 0,
            clarabel_calls: 0,
            ipm_iterations: 0,
            active_set: vec![],
            active_set_iterations: 0,
        };
        for _ in 0..settings.qp_iterations.max(1) {
            let (p, q) = self.gn_model(&u);
            sol.qp_solves += 1;
            // Unconstrained minimiser: P U = −q.
            let mut candidate = None;
            if let Some(ch) = p.clone().cholesky() {
                let x = ch.solve(&(-&q));
                let x: Vec<f64> = x.iter().copied().collect();
                if x.iter().all(|v| v.is_finite()) && self.feasible(&x, 1e-12) {
                    candidate = Some((x, vec![0.0; self.n_slack]));
                    sol.status = QpStatus::Unconstrained;
                }
            }
            if candidate.is_none() && settings.active_set {
                // Declined (slack of more than one group, infeasible with σ = 0, singular P, cap,
                // no certificate): Clarabel below.
                if let Ok((a, sigma)) = self.active_set_qp_elastic(&p, &q, &rows, &warm) {
                    sol.active_set_iterations += a.iterations;
                    warm = a.active.iter().map(|&j| rows[j].key).collect();
                    candidate = Some((a.x, sigma));
                    sol.status = QpStatus::ActiveSet;
                }
            }
            if candidate.is_none() && !settings.active_set {
                // Relaxation: the box-only QP's optimum, when it meets every other row with
                // σ = 0, is the optimum of the full QP (its feasible set is a subset and the
                // slack penalty is positive).
                if let Some(x) = box_active_set(&p, &q, &self.u_max) {
                    if self.feasible(&x, 1e-12) {
                        candidate = Some((x, vec![0.0; self.n_slack]));
                        sol.status = QpStatus::BoxActiveSet;
                    }
                }
            }
            if candidate.is_none() {
                sol.clarabel_calls += 1;
                if cl.is_none() {
                    cl = Some(
                        DefaultSettingsBuilder::default()
                            .verbose(false)
                            .presolve_enable(false)
                            .max_iter(settings.max_iter)
                            .tol_gap_abs(settings.tol)
                            .tol_gap_rel(settings.tol)
                            .tol_feas(settings.tol)
                            .build()
                            .map_err(|e| ControlError::Problem(format!("clarabel settings: {e:?}")))?,
                    );
                }
                match self.clarabel_qp(&p, &q, cl.as_ref().expect("built above")) {
                    Ok((x, status, it)) => {
                        sol.ipm_iterations += it;
                        match status {
                            SolverStatus::Solved | SolverStatus::AlmostSolved
                                if x.iter().all(|v| v.is_finite()) =>
                            {
                                sol.status = if status == SolverStatus::Solved {
                                    QpStatus::Solved
                                } else {
                                    QpStatus::AlmostSolved
                                };
                                let mut uu = x[..nu].to_vec();
                                for (i, v) in uu.iter_mut().enumerate() {
                                    *v = v.clamp(-self.u_max[i % 3], self.u_max[i % 3]);
                                }
                                let ss = x[nu..].iter().map(|v| v.max(0.0)).collect();
                                candidate = Some((uu, ss));
                            }
                            other => {
                                sol.failure = Some(format!("{other:?}"));
                            }
                        }
                    }
                    Err(e) => sol.failure = Some(e),
                }
            }
            match candidate {
                Some((mut x, mut s)) => {
                    // From the second QP on, the current point is feasible, so every point
                    // between it and the QP solution is (the constraints are linear): backtrack
                    // on the exact cost. A full Gauss–Newton step can overshoot when the
                    // formation residual's curvature is large (docs/decisions.md).
                    if sol.qp_solves > 1 {
                        let c0 = self.cost(&u, &slack);
                        let mut lambda = 1.0;
                        let (x_full, s_full) = (x.clone(), s.clone());
                        while lambda > 1e-3 && self.cost(&x, &s) > c0 {
                            lambda *= 0.5;
                            x = u
                                .iter()
                                .zip(&x_full)
                                .map(|(a, b)| a + lambda * (b - a))
                                .collect();
                            s = slack
                                .iter()
                                .zip(&s_full)
                                .map(|(a, b)| a + lambda * (b - a))
                                .collect();
                        }
                        if self.cost(&x, &s) > c0 {
                            break;
                        }
                    }
                    let step = x
                        .iter()
                        .zip(&u)
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0, f64::max);
                    u = x;
                    slack = s;
                    if step < settings.step_tol {
                        break;
                    }
                }
                None => {
                    // Fallback: the linearisation point (previous plan, shifted), clipped to (6).
                    sol.status = QpStatus::Failed;
                    sol.fallback = true;
                    u = self
                        .u_lin
                        .iter()
                        .enumerate()
                        .map(|(i, v)| v.clamp(-self.u_max[i % 3], self.u_max[i % 3]))
                        .collect();
                    slack = self.min_slack(&u);
                    break;
                }
            }
        }
        sol.cost = self.cost(&u, &slack);
        sol.active_set = match sol.status {
            QpStatus::ActiveSet => warm,
            // Another path: the rows (nearly) active or violated at its solution, as the guess.
            _ => rows
                .iter()
                .filter(|r| (0..nu).map(|i| r.row.a[i] * u[i]).sum::<f64>() - r.row.b <= 1e-6)
                .map(|r| r.key)
                .collect(),
        };
        sol.u = u;
        sol.slack = slack;
        Ok(sol)
    }

    /// The smallest slacks that make `u` satisfy the collision rows.
    pub fn min_slack(&self, u: &[f64]) -> Vec<f64> {
        let mut s = vec![0.0f64; self.n_slack];
        for h in &self.collision {
            let x = self.predict(u, h.k);
            if let Some(sl) = h.slack {
                let viol = h.c - (h.n[0] * x[0] + h.n[1] * x[1]);
                s[sl] = s[sl].max(viol);
            }
        }
        s
    }
}

/// min ½xᵀPx + qᵀx s.t. |x_i| ≤ u_max[i mod 3], by a primal active-set iteration on the box.
/// Returns a point only when it satisfies the KKT conditions (free variables strictly inside the
/// box with zero gradient, bound variables with multipliers ≥ 0), which for a convex QP certify
/// the optimum; `None` (→ Clarabel) when the reduced Hessian is not positive definite or the
/// iteration does not settle within 4n steps.
pub fn box_active_set(p: &DMatrix<f64>, q: &DVector<f64>, u_max: &[f64; 3]) -> Option<Vec<f64>> {
    let n = q.len();
    let ub: Vec<f64> = (0..n).map(|i| u_max[i % 3]).collect();
    // side[i]: 0 free, +1 at upper, −1 at lower bound.
    let mut side = vec![0i8; n];
    let scale = 1.0 + q.amax() + p.amax();
    for _ in 0..4 * n + 2 {
        let free: Vec<usize> = (0..n).filter(|&i| side[i] == 0).collect();
        let mut x: Vec<f64> = (0..n).map(|i| side[i] as f64 * ub[i]).collect();
        if !free.is_empty() {
            let nf = free.len();
            let mut a = DMatrix::<f64>::zeros(nf, nf);
            let mut r = DVector::<f64>::zeros(nf);
            for (fi, &i) in free.iter().enumerate() {
                r[fi] = -q[i]
                    - (0..n)
                        .filter(|&j| side[j] != 0)
                        .map(|j| p[(i, j)] * x[j])
                        .sum::<f64>();
                for (fj, &j) in free.iter().enumerate() {
                    a[(fi, fj)] = p[(i, j)];
                }
            }
            let xf = a.cholesky()?.solve(&r);
            for (fi, &i) in free.iter().enumerate() {
                x[i] = xf[fi];
            }
            // Most violated free variable joins the active set.
            let worst = free
                .iter()
                .map(|&i| (i, x[i].abs() - ub[i]))
                .filter(|&(_, v)| v > 1e-12)
                .max_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((i, _)) = worst {
                side[i] = if x[i] > 0.0 { 1 } else { -1 };
                continue;
            }
        }
        // Multipliers of the active bounds: λ_i = −side_i·(Px + q)_i ≥ 0.
        let g: Vec<f64> = (0..n)
            .map(|i| q[i] + (0..n).map(|j| p[(i, j)] * x[j]).sum::<f64>())
            .collect();
        let worst = (0..n)
            .filter(|&i| side[i] != 0)
            .map(|i| (i, -(side[i] as f64) * g[i]))
            .filter(|&(_, l)| l < -1e-10 * scale)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match worst {
            Some((i, _)) => side[i] = 0,
            None => return Some(x),
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::separation::{collision_rows, Obstacle, ObstacleKind, RowContext, Rows};
    use proptest::prelude::*;

    fn base() -> NmpcProblem {
        NmpcProblem {
            dt: 0.1,
            n_p: 5,
            n_c: 2,
            s0: [10.0, 10.0, 8.0],
            u_prev: [0.0; 3],
            u_max: [1.0, 1.0, 0.1],
            s_min: [0.0, 0.0, 6.0],
            s_max: [100.0, 100.0, 15.0],
            tan_half_fov: (30f64).to_radians().tan(),
            r: 0.4,
            norm_eps: DEFAULT_NORM_EPS,
            slack_penalty: 1e4,
            slack_weight: vec![],
            weights: Weights {
                w_p: 15.0,
                w_z: 2.0,
                w_u: 0.001,
                w_du: 0.001,
                ..Default::default()
            },
            x_ref: (1..=5).map(|k| [10.0 + 0.1 * k as f64, 10.0]).collect(),
            z_ref: 12.0,
            leader: vec![],
            neighbours: vec![],
            collision: vec![],
            n_slack: 0,
            u_lin: vec![0.0; 6],
            formation_z: vec![],
        }
    }

    /// Finite-difference gradient of the exact cost at `u`.
    fn num_grad(p: &NmpcProblem, u: &[f64]) -> Vec<f64> {
        (0..u.len())
            .map(|i| {
                let h = 1e-6;
                let (mut a, mut b) = (u.to_vec(), u.to_vec());
                a[i] += h;
                b[i] -= h;
                (p.cost(&a, &[]) - p.cost(&b, &[])) / (2.0 * h)
            })
            .collect()
    }

    #[test]
    fn leader_tracks_a_slow_reference_exactly() {
        let mut p = base();
        p.u_max = [0.7, 0.7, 0.1];
        p.x_ref = (1..=5).map(|k| [10.0 + 0.05 * k as f64, 10.0]).collect();
        p.z_ref = 8.0;
        let s = p.solve(&SolverSettings::default()).unwrap();
        assert!(
            (s.u[0] - 0.5).abs() < 5e-3 && (s.u[3] - 0.5).abs() < 5e-3,
            "{:?}",
            s.u
        );
        assert_eq!(s.status, QpStatus::Unconstrained);
        // Fast reference: the box (6) binds (certified by the dense active set; on the previous
        // path by the box-only active set).
        p.x_ref = (1..=5).map(|k| [10.0 + 0.1 * k as f64, 10.0]).collect();
        let old = p.solve(&SolverSettings { active_set: false, ..Default::default() }).unwrap();
        assert_eq!(old.status, QpStatus::BoxActiveSet);
        let s = p.solve(&SolverSettings::default()).unwrap();
        assert_eq!(s.status, QpStatus::ActiveSet);
        assert!(s.u.iter().zip(&old.u).all(|(a, b)| (a - b).abs() < 1e-9), "{:?} vs {:?}", s.u, old.u);
        assert!(
            (s.u[0] - 0.7).abs() < 1e-6 && (s.u[3] - 0.7).abs() < 1e-6,
            "{:?}",
            s.u
        );
    }

    #[test]
    fn collision_rows_hold_and_are_collision_free() {
        // Follower heading for a committed drone parked ahead: the rows stop it 2·R_safe short.
        let mut p = base();
        p.weights = Weights {
            w_l: 15.0,
            w_z: 3.0,
            w_u: 0.001,
            w_du: 0.001,
            ..Default::default()
        };
        p.s0 = [10.0, 10.0, 6.0];
        p.leader = vec![[20.0, 10.0, 6.0]; 5];
        p.z_ref = 6.0;
        let other = vec![[14.05, 10.0, 6.0]; 5];
        let own: Vec<[f64; 3]> = vec![p.s0; 5];
        let ctx = RowContext { s0: p.s0, own_pred: &own, dt: p.dt, u_max: p.u_max, n_c: 2, id: 1 };
        let obs = [Obstacle { id: 2, pos: other[0], traj: &other, kind: ObstacleKind::Committed }];
        let mut rows = Rows::default();
        collision_rows(&ctx, &obs, 2.0, 0.0, &mut rows);
        assert!(!rows.rows.is_empty() && rows.kinds.iter().all(|&k| k == crate::separation::SlackKind::Hard));
        p.collision = rows.rows;
        p.n_slack = rows.slack_weight.len();
        p.slack_weight = rows.slack_weight;
        let s = p
            .solve(&SolverSettings {
                qp_iterations: 5,
                ..Default::default()
            })
            .unwrap();
        assert!(matches!(
            s.status,
            QpStatus::ActiveSet | QpStatus::Solved | QpStatus::AlmostSolved
        ));
        for k in 1..=5 {
            let x = p.predict(&s.u, k);
            assert!(x[0] <= 14.05 - 4.0 + 1e-6, "k={k} x={}", x[0]);
        }
        assert!(s.slack.iter().all(|&v| v < 1e-6));
    }

    #[test]
    fn infeasible_half_planes_use_the_slack() {
        let mut p = base();
        p.slack_weight = vec![1.0];
        p.collision = vec![HalfPlane {
            k: 1,
            slack: Some(0),
            n: [1.0, 0.0],
            c: 20.0,
            source: 1,
        }];
        p.n_slack = 1;
        // The elastic active-set path (one slack freed) and Clarabel alone agree.
        let s = p.solve(&SolverSettings::default()).unwrap();
        assert_eq!(s.status, QpStatus::ActiveSet);
        let alone = p.solve(&SolverSettings { active_set: false, ..SolverSettings::default() }).unwrap();
        assert!(matches!(alone.status, QpStatus::Solved | QpStatus::AlmostSolved));
        for sol in [&s, &alone] {
            assert!((sol.u[0] - 1.0).abs() < 1e-5);
            assert!((sol.slack[0] - (20.0 - 10.1)).abs() < 1e-4, "{:?}", sol.slack);
        }
    }

    #[test]
    fn box_active_set_matches_clarabel() {
        let mut p = base();
        p.u_max = [0.7, 0.7, 0.1];
        p.z_ref = 12.0;
        p.s0 = [50.0, 50.0, 9.0];
        let s = p.solve(&SolverSettings { active_set: false, ..Default::default() }).unwrap();
        assert_eq!(s.status, QpStatus::BoxActiveSet);
        let (pm, q) = p.gn_model(&p.u_lin);
        let (x, st, _) = p
            .clarabel_qp(
                &pm,
                &q,
                &DefaultSettingsBuilder::default()
                    .verbose(false)
                    .presolve_enable(false)
                    .build()
                    .unwrap(),
            )
            .unwrap();
        assert_eq!(st, SolverStatus::Solved);
        for i in 0..6 {
            assert!((x[i] - s.u[i]).abs() < 1e-6, "{i}: {} vs {}", x[i], s.u[i]);
        }
    }

    #[test]
    fn bad_data_is_an_error() {
        let mut p = base();
        p.s0[0] = f64::NAN;
        assert!(p.solve(&SolverSettings::default()).is_err());
        let mut p = base();
        p.u_lin = vec![0.0; 3];
        assert!(p.solve(&SolverSettings::default()).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// The residual gradients are the derivatives of the cost (checked by finite differences),
        /// and the converged Gauss–Newton solution is no worse than the start and than U = 0.
        #[test]
        fn gradients_and_descent(dx in -10.0f64..10.0, dy in -10.0f64..10.0, z in 6.0f64..15.0, zl in 6.0f64..15.0,
                                 u in prop::collection::vec(-1.0f64..1.0, 6), follower in any::<bool>()) {
            let mut p = base();
            p.s0 = [50.0, 50.0, z];
            if follower {
                p.weights = Weights { w_l: 3.0, w_f: 7.0, w_z: 3.0, ..Default::default() };
                p.leader = (1..=5).map(|k| [50.0 + dx + 0.07 * k as f64, 50.0 + dy, zl]).collect();
                p.neighbours = vec![(1..=5).map(|_| [50.0 - dy, 50.0 + dx, zl]).collect()];
            }
            let mut uu = u.clone();
            for i in 0..6 { uu[i] *= p.u_max[i % 3]; }
            let g = num_grad(&p, &uu);
            let (pm, q) = p.gn_model(&uu);
            // ∇J = P·U + q at the linearisation point (GN model is exact to first order).
            for i in 0..6 {
                let model: f64 = (0..6).map(|j| pm[(i, j)] * uu[j]).sum::<f64>() + q[i];
                prop_assert!((model - g[i]).abs() <= 1e-4 * (1.0 + g[i].abs()), "i={i} {model} vs {}", g[i]);
            }
            p.u_lin = uu.clone();
            let s = p.solve(&SolverSettings { qp_iterations: 20, ..Default::default() }).unwrap();
            prop_assert!(s.cost <= p.cost(&uu, &[]) + 1e-9);
            prop_assert!(s.cost <= p.cost(&[0.0; 6], &[]) + 1e-6);
            for i in 0..6 { prop_assert!(s.u[i].abs() <= p.u_max[i % 3] + 1e-9); }
        }
    }
}
