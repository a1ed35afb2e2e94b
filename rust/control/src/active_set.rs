//! A dense dual active-set solver (Goldfarb–Idnani) for the NMPC's small strictly convex QPs,
//! warm-started from a guess of the active set, with a KKT certificate of its answer.
//!
//! # Problem
//! min ½xᵀPx + qᵀx  s.t.  a_iᵀx ≥ b_i, i = 1…m, with P ≻ 0 and n = dim x ≤ [`MAX_N`]
//! (the NMPC's 3·N_c ≤ 12 inputs; m is some 20 rows: the input box (6), the state bounds (4) that
//! can become active, the collision (5) and keep-out half-planes with σ = 0).
//!
//! # Method
//! The dual method of Goldfarb and Idnani: start from a point x that minimises the cost on the
//! equality manifold of a working set W with multipliers u_W ≥ 0 (dual feasible; with W = ∅, the
//! unconstrained minimiser −P⁻¹q), then repeatedly add the most violated row p. With P = LLᵀ and
//! B = L⁻¹A_Wᵀ = Q[R; 0] (Householder), the primal step direction is z = L⁻ᵀQ₂Q₂ᵀL⁻¹a_p and the
//! change of the multipliers r = R⁻¹Q₁ᵀL⁻¹a_p (GI's J = L⁻ᵀQ). The step t = min(t₁, t₂): t₂
//! makes row p active (full step, p joins W), t₁ is the largest step that keeps u_W ≥ 0 (partial
//! step, the row whose multiplier reaches zero leaves W). When z = 0 (a_p depends on the active
//! normals) only the dual step exists; when no step bounds it either, the rows are infeasible.
//! Every step raises the dual objective, so no working set repeats (finite termination in exact
//! arithmetic); an iteration cap guards against rounding.
//!
//! The QR is kept for the working set in order: adding a row appends one Householder reflector,
//! dropping the k-th row keeps the first k reflectors and appends the rest again (no Givens
//! downdates, as GI and quadprog use): the factors are those of a factorisation from scratch,
//! free of accumulated update error, and L⁻¹a_j is computed once per row.
//!
//! **Warm start.** The previous control step's active set (`warm`, row indices) is taken as W₀:
//! its rows are added while linearly independent, the equality-constrained minimiser is solved,
//! and rows with a negative multiplier are dropped (most negative first) until u ≥ 0. That point
//! is dual feasible, so the dual iteration proceeds from it; when the guess is right, it stops
//! at once (one factorisation instead of one per active row).
//!
//! **Certificate.** Whatever path the iteration took, the answer is accepted only when it meets
//! the KKT conditions to tolerance, checked from the problem data alone: primal feasibility
//! a_iᵀx − b_i ≥ −feas_tol for every row, multipliers ≥ −dual_tol, complementarity
//! |a_jᵀx − b_j| ≤ feas_tol on W and stationarity ‖Px + q − Σ_W u_j a_j‖∞ ≤ stat_tol·scale. For a
//! convex QP these are sufficient for optimality. Any other outcome (P not positive definite,
//! infeasible rows, the iteration cap, a failed certificate) is a [`Failure`]: the caller falls
//! back to its interior-point solver.
//!
//! # References
//! - D. Goldfarb, A. Idnani, "A numerically stable dual method for solving strictly convex
//!   quadratic programs", Mathematical Programming 27 (1983) 1–33.
//! - J. Nocedal, S. J. Wright, *Numerical Optimization*, 2nd ed., Springer 2006, §16.5 (active-set
//!   methods for convex QP) and §12.3 (KKT conditions).
//! - H. J. Ferreau et al., "qpOASES: a parametric active-set algorithm for quadratic
//!   programming", Mathematical Programming Computation 6 (2014): warm starts along a sequence of
//!   MPC problems. D. Arnström, A. Bemporad, D. Axehill, "A dual active-set solver for embedded
//!   quadratic programming using recursive LDLᵀ updates", IEEE TAC 67 (2022) (DAQP).

use nalgebra::{DMatrix, DVector};

/// Largest number of decision variables (3·N_c, N_c ≤ 4).
pub const MAX_N: usize = 12;

type Vn = [f64; MAX_N];

/// One row aᵀx ≥ b (entries past n are ignored).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    pub a: Vn,
    pub b: f64,
}

/// Iteration cap and the tolerances of the certificate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Add/drop iterations at most (each one factorisation).
    pub max_iter: usize,
    /// Primal feasibility and complementarity, in the rows' units (m, m/s).
    pub feas_tol: f64,
    /// Multipliers ≥ −dual_tol.
    pub dual_tol: f64,
    /// Stationarity, relative to 1 + ‖q‖∞ + max|P|·‖x‖∞ + Σ u_j‖a_j‖∞.
    pub stat_tol: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings { max_iter: 40, feas_tol: 1e-9, dual_tol: 1e-9, stat_tol: 1e-9 }
    }
}

/// Why no certified answer was produced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Failure {
    /// P is not (numerically) positive definite, or n is 0 or above [`MAX_N`].
    NotPositiveDefinite,
    /// The rows have no common point (no step can reduce the violation of a row).
    Infeasible,
    IterationCap,
    /// The iteration stopped at a point that does not pass the KKT check (rounding, degeneracy).
    NotCertified,
}

/// A certified optimum: x, the active rows and their multipliers (same order).
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    pub x: Vec<f64>,
    pub active: Vec<usize>,
    pub multipliers: Vec<f64>,
    pub iterations: usize,
}

/// Lower Cholesky factor L of P (P = LLᵀ), row-major.
struct Chol {
    n: usize,
    l: [[f64; MAX_N]; MAX_N],
}

impl Chol {
    /// None when a pivot is not positive relative to the largest diagonal entry (not PD).
    fn new(p: &DMatrix<f64>) -> Option<Chol> {
        let n = p.nrows();
        if n == 0 || n > MAX_N || p.ncols() != n {
            return None;
        }
        let dmax = (0..n).map(|i| p[(i, i)]).fold(0.0, f64::max);
        let mut l = [[0.0; MAX_N]; MAX_N];
        for j in 0..n {
            let mut d = p[(j, j)];
            for k in 0..j {
                d -= l[j][k] * l[j][k];
            }
            if !(d > 1e-14 * dmax) || !d.is_finite() {
                return None;
            }
            let djj = d.sqrt();
            l[j][j] = djj;
            for i in j + 1..n {
                let mut s = p[(i, j)];
                for k in 0..j {
                    s -= l[i][k] * l[j][k];
                }
                l[i][j] = s / djj;
            }
        }
        Some(Chol { n, l })
    }

    /// v ← L⁻¹v.
    fn solve_l(&self, v: &mut Vn) {
        for i in 0..self.n {
            let mut s = v[i];
            for k in 0..i {
                s -= self.l[i][k] * v[k];
            }
            v[i] = s / self.l[i][i];
        }
    }

    /// v ← L⁻ᵀv.
    fn solve_lt(&self, v: &mut Vn) {
        for i in (0..self.n).rev() {
            let mut s = v[i];
            for k in i + 1..self.n {
                s -= self.l[k][i] * v[k];
            }
            v[i] = s / self.l[i][i];
        }
    }
}

/// Householder QR of the n × m matrix B = L⁻¹A_Wᵀ (columns = active rows).
struct Qr {
    n: usize,
    m: usize,
    /// Householder vectors: column j holds v_j in entries j..n (v_j[j] = 1 implied by beta).
    v: [[f64; MAX_N]; MAX_N],
    beta: Vn,
    /// R, upper triangular, r[i][j] for i ≤ j < m.
    r: [[f64; MAX_N]; MAX_N],
}

impl Qr {
    /// The QR of no columns.
    fn empty(n: usize) -> Qr {
        Qr { n, m: 0, v: [[0.0; MAX_N]; MAX_N], beta: [0.0; MAX_N], r: [[0.0; MAX_N]; MAX_N] }
    }

    /// Appends column `col` (length n): one more Householder reflector. False, and nothing
    /// changes, when there are already n columns or `col` depends on the previous ones
    /// (|R_jj| ≤ 1e-10·‖col‖). The reflectors of the first k columns depend on those columns
    /// only, so appending one at a time gives the same factors as factoring all at once, and
    /// keeping the first k reflectors ([`Self::truncate`]) is the QR of the first k columns.
    fn push(&mut self, col: &Vn) -> bool {
        let (n, j) = (self.n, self.m);
        if j >= n {
            return false;
        }
        let norm_col: f64 = col[..n].iter().map(|x| x * x).sum::<f64>().sqrt();
        // Apply the previous reflectors to the column.
        let mut c = *col;
        for i in 0..j {
            self.reflect(i, &mut c);
        }
        let sigma: f64 = c[j..n].iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(sigma > 1e-10 * norm_col) {
            return false;
        }
        let alpha = if c[j] > 0.0 { -sigma } else { sigma };
        let mut v = [0.0; MAX_N];
        v[j] = c[j] - alpha;
        v[j + 1..n].copy_from_slice(&c[j + 1..n]);
        let vv: f64 = v[j..n].iter().map(|x| x * x).sum();
        self.v[j] = v;
        self.beta[j] = if vv > 0.0 { 2.0 / vv } else { 0.0 };
        for i in 0..j {
            self.r[i][j] = c[i];
        }
        self.r[j][j] = alpha;
        self.m += 1;
        true
    }

    /// Keeps the first `k` columns.
    fn truncate(&mut self, k: usize) {
        self.m = self.m.min(k);
    }

    /// c ← H_i c with H_i = I − β_i v_i v_iᵀ.
    fn reflect(&self, i: usize, c: &mut Vn) {
        let v = &self.v[i];
        let d: f64 = (i..self.n).map(|k| v[k] * c[k]).sum();
        let f = self.beta[i] * d;
        for k in i..self.n {
            c[k] -= f * v[k];
        }
    }

    /// c ← Qᵀc.
    fn qt(&self, c: &mut Vn) {
        for i in 0..self.m {
            self.reflect(i, c);
        }
    }

    /// c ← Qc.
    fn q(&self, c: &mut Vn) {
        for i in (0..self.m).rev() {
            self.reflect(i, c);
        }
    }

    /// Solves R y = rhs (first m entries).
    fn solve_r(&self, rhs: &Vn) -> Vn {
        let mut y = [0.0; MAX_N];
        for i in (0..self.m).rev() {
            let mut s = rhs[i];
            for k in i + 1..self.m {
                s -= self.r[i][k] * y[k];
            }
            y[i] = s / self.r[i][i];
        }
        y
    }

    /// Solves Rᵀ y = rhs (first m entries).
    fn solve_rt(&self, rhs: &Vn) -> Vn {
        let mut y = [0.0; MAX_N];
        for i in 0..self.m {
            let mut s = rhs[i];
            for k in 0..i {
                s -= self.r[k][i] * y[k];
            }
            y[i] = s / self.r[i][i];
        }
        y
    }
}

/// The working set and the state of the dual iteration.
struct State<'a> {
    n: usize,
    chol: Chol,
    rows: &'a [Row],
    /// L⁻¹a_j of the rows used so far (the columns of B; computed at a row's first use).
    la: Vec<Option<Vn>>,
    x: Vn,
    active: Vec<usize>,
    u: Vec<f64>,
    /// QR of B for the first `qr_valid` rows of `active` ([`State::factor`] brings it up to date).
    qr: Qr,
    qr_valid: usize,
}

fn dot(n: usize, a: &Vn, b: &Vn) -> f64 {
    (0..n).map(|i| a[i] * b[i]).sum()
}

impl State<'_> {
    /// The QR of B = L⁻¹A_Wᵀ for the working set: the valid prefix kept, the rest appended.
    /// Not certified when a column depends on the previous ones.
    fn factor(&mut self) -> Result<(), Failure> {
        self.qr.truncate(self.qr_valid);
        for k in self.qr_valid..self.active.len() {
            let c = self.la(self.active[k]);
            if !self.qr.push(&c) {
                return Err(Failure::NotCertified);
            }
            self.qr_valid = k + 1;
        }
        Ok(())
    }

    /// Adds row `j` to the working set when its column is independent of the working set's
    /// (its QR is extended on the way).
    fn try_add(&mut self, j: usize) -> bool {
        if self.factor().is_err() {
            return false;
        }
        let c = self.la(j);
        if !self.qr.push(&c) {
            return false;
        }
        self.active.push(j);
        self.qr_valid = self.active.len();
        true
    }

    /// L⁻¹a_j, computed at its first use.
    fn la(&mut self, j: usize) -> Vn {
        if let Some(c) = self.la[j] {
            return c;
        }
        let mut c = self.rows[j].a;
        self.chol.solve_l(&mut c);
        self.la[j] = Some(c);
        c
    }

    /// Removes the `k`-th row of the working set.
    fn remove(&mut self, k: usize) {
        self.active.remove(k);
        self.qr_valid = self.qr_valid.min(k);
    }

    /// The minimiser on the working set's equality manifold and its multipliers:
    /// RᵀR u = b_W − A_W x₀, x = x₀ + L⁻ᵀQ₁Ru, with x₀ = −P⁻¹q.
    fn equality_point(&self, qr: &Qr, x0: &Vn) -> (Vn, Vec<f64>) {
        let n = self.n;
        let mut rhs = [0.0; MAX_N];
        for (k, &j) in self.active.iter().enumerate() {
            rhs[k] = self.rows[j].b - dot(n, &self.rows[j].a, x0);
        }
        let y = qr.solve_rt(&rhs);
        let u = qr.solve_r(&y);
        let mut w = [0.0; MAX_N];
        w[..qr.m].copy_from_slice(&y[..qr.m]);
        qr.q(&mut w);
        self.chol.solve_lt(&mut w);
        let mut x = *x0;
        for i in 0..n {
            x[i] += w[i];
        }
        (x, u[..qr.m].to_vec())
    }

    /// GI's directions for adding row p, `la_p` = L⁻¹a_p: (z, r, whether z = 0 because a_p
    /// depends on W).
    fn directions(&self, qr: &Qr, la_p: Vn) -> (Vn, Vn, bool) {
        let n = self.n;
        let mut d = la_p;
        let dn: f64 = d[..n].iter().map(|x| x * x).sum::<f64>().sqrt();
        qr.qt(&mut d);
        let r = qr.solve_r(&d);
        let tail: f64 = d[qr.m..n].iter().map(|x| x * x).sum::<f64>().sqrt();
        let dependent = !(tail > 1e-9 * dn);
        let mut z = [0.0; MAX_N];
        if !dependent {
            z[qr.m..n].copy_from_slice(&d[qr.m..n]);
            qr.q(&mut z);
            self.chol.solve_lt(&mut z);
        }
        (z, r, dependent)
    }

    /// The most violated row (by violation over ‖a‖), if any violates by more than `tol`.
    fn most_violated(&self, tol: f64) -> Option<usize> {
        let n = self.n;
        let mut best: Option<(usize, f64)> = None;
        for (i, row) in self.rows.iter().enumerate() {
            let s = dot(n, &row.a, &self.x) - row.b;
            if s >= -tol {
                continue;
            }
            let norm = row.a[..n].iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
            let v = s / norm;
            if best.is_none_or(|(_, bv)| v < bv) {
                best = Some((i, v));
            }
        }
        best.map(|b| b.0)
    }
}

/// min ½xᵀPx + qᵀx s.t. rows (module docs), warm-started from the row indices `warm`.
pub fn solve(p: &DMatrix<f64>, q: &DVector<f64>, rows: &[Row], warm: &[usize], s: &Settings) -> Result<Solution, Failure> {
    solve_with_ray(p, q, rows, warm, s).map_err(|(f, _)| f)
}

/// [`solve`], with a Farkas certificate when the rows are infeasible: weights y ≥ 0 on rows
/// (row index, weight) with Σ y_j a_j = 0 and Σ y_j b_j > 0 (no x meets them all). From GI's
/// dual step: the row p to add depends on the working set, a_p = Σ r_k a_k with every r_k ≤ 0,
/// so y_p = 1, y_k = −r_k.
pub fn solve_with_ray(p: &DMatrix<f64>, q: &DVector<f64>, rows: &[Row], warm: &[usize], s: &Settings) -> Result<Solution, (Failure, Vec<(usize, f64)>)> {
    let fail = |f: Failure| (f, vec![]);
    let chol = Chol::new(p).ok_or(fail(Failure::NotPositiveDefinite))?;
    let n = chol.n;
    if q.len() != n {
        return Err(fail(Failure::NotPositiveDefinite));
    }
    let mut x0 = [0.0; MAX_N];
    for i in 0..n {
        x0[i] = -q[i];
    }
    chol.solve_l(&mut x0);
    chol.solve_lt(&mut x0);
    let la = vec![None; rows.len()];
    let mut st = State { n, chol, rows, la, x: x0, active: Vec::with_capacity(n), u: Vec::with_capacity(n), qr: Qr::empty(n), qr_valid: 0 };
    let mut iterations = 0;
    warm_start(&mut st, &x0, warm, s, &mut iterations).map_err(fail)?;
    // Dual iteration (module docs).
    while let Some(p) = st.most_violated(1e-3 * s.feas_tol) {
        let mut u_p = 0.0;
        loop {
            iterations += 1;
            if iterations > s.max_iter {
                return Err(fail(Failure::IterationCap));
            }
            st.factor().map_err(fail)?;
            let la_p = st.la(p);
            let (z, r, dependent) = st.directions(&st.qr, la_p);
            // Partial step: the first multiplier of W to reach zero.
            let mut t1 = f64::INFINITY;
            let mut drop = None;
            for k in 0..st.active.len() {
                if r[k] > 1e-12 {
                    let t = st.u[k] / r[k];
                    if t < t1 {
                        t1 = t;
                        drop = Some(k);
                    }
                }
            }
            let s_p = dot(n, &rows[p].a, &st.x) - rows[p].b;
            let t2 = if dependent { f64::INFINITY } else { -s_p / dot(n, &z, &rows[p].a) };
            let t = t1.min(t2);
            if !t.is_finite() {
                let mut ray = vec![(p, 1.0)];
                ray.extend(st.active.iter().zip(&r).map(|(&j, &rk)| (j, (-rk).max(0.0))));
                return Err((Failure::Infeasible, ray));
            }
            for k in 0..st.active.len() {
                st.u[k] = (st.u[k] - t * r[k]).max(0.0);
            }
            u_p += t;
            if !dependent {
                for i in 0..n {
                    st.x[i] += t * z[i];
                }
            }
            if t2 <= t1 {
                st.active.push(p);
                st.u.push(u_p);
                break;
            }
            let k = drop.expect("a partial step drops a row");
            st.remove(k);
            st.u.remove(k);
        }
    }
    let sol = Solution { x: st.x[..n].to_vec(), active: st.active, multipliers: st.u, iterations };
    if certify(p, q, rows, &sol, s) {
        Ok(sol)
    } else {
        Err(fail(Failure::NotCertified))
    }
}

/// Sets the working set from the guess `warm` (module docs, "Warm start").
fn warm_start(st: &mut State<'_>, x0: &Vn, warm: &[usize], s: &Settings, iterations: &mut usize) -> Result<(), Failure> {
    for &j in warm {
        if j < st.rows.len() && !st.active.contains(&j) && st.active.len() < st.n {
            st.try_add(j);
        }
    }
    while !st.active.is_empty() {
        *iterations += 1;
        if *iterations > s.max_iter {
            return Err(Failure::IterationCap);
        }
        st.factor()?;
        let (x, u) = st.equality_point(&st.qr, x0);
        let worst = (0..u.len()).filter(|&k| u[k] < 0.0).min_by(|&a, &b| u[a].total_cmp(&u[b]));
        match worst {
            Some(k) => {
                st.remove(k);
            }
            None => {
                st.x = x;
                st.u = u;
                return Ok(());
            }
        }
    }
    st.x = *x0;
    st.u.clear();
    Ok(())
}

/// The KKT conditions of the module docs at `sol`, from the problem data alone.
pub fn certify(p: &DMatrix<f64>, q: &DVector<f64>, rows: &[Row], sol: &Solution, s: &Settings) -> bool {
    let n = q.len();
    let x = &sol.x;
    if x.len() != n || sol.active.len() != sol.multipliers.len() || x.iter().any(|v| !v.is_finite()) {
        return false;
    }
    let slack = |row: &Row| (0..n).map(|i| row.a[i] * x[i]).sum::<f64>() - row.b;
    if rows.iter().any(|r| !(slack(r) >= -s.feas_tol)) {
        return false;
    }
    let mut res: Vec<f64> = (0..n).map(|i| q[i] + (0..n).map(|j| p[(i, j)] * x[j]).sum::<f64>()).collect();
    let mut scale = 1.0 + q.amax() + p.amax() * x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (&j, &u) in sol.active.iter().zip(&sol.multipliers) {
        let row = rows.get(j);
        match row {
            Some(row) if u >= -s.dual_tol && slack(row).abs() <= s.feas_tol && u.is_finite() => {
                for i in 0..n {
                    res[i] -= u * row.a[i];
                }
                scale += u.abs() * row.a[..n].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            }
            _ => return false,
        }
    }
    res.iter().all(|r| r.abs() <= s.stat_tol * scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(a: &[f64], b: f64) -> Row {
        let mut r = Row { a: [0.0; MAX_N], b };
        r.a[..a.len()].copy_from_slice(a);
        r
    }

    fn diag(d: &[f64]) -> DMatrix<f64> {
        DMatrix::from_diagonal(&DVector::from_row_slice(d))
    }

    #[test]
    fn known_active_set_on_a_box() {
        // min ½‖x − (2, −3, 0.5)‖² s.t. |x_i| ≤ 1: x = (1, −1, 0.5), active x1 ≤ 1 and x2 ≥ −1
        // with multipliers 1 and 2.
        let p = diag(&[1.0, 1.0, 1.0]);
        let q = DVector::from_row_slice(&[-2.0, 3.0, -0.5]);
        let mut rows = vec![];
        for i in 0..3 {
            let mut e = [0.0; 3];
            e[i] = 1.0;
            rows.push(row(&e, -1.0)); // x_i ≥ −1
            e[i] = -1.0;
            rows.push(row(&e, -1.0)); // −x_i ≥ −1
        }
        for warm in [vec![], vec![1, 2], vec![4, 5, 0]] {
            let s = solve(&p, &q, &rows, &warm, &Settings::default()).unwrap();
            assert!((s.x[0] - 1.0).abs() < 1e-12 && (s.x[1] + 1.0).abs() < 1e-12 && (s.x[2] - 0.5).abs() < 1e-12, "{s:?}");
            let mut act: Vec<(usize, f64)> = s.active.iter().copied().zip(s.multipliers.iter().copied()).collect();
            act.sort_by_key(|a| a.0);
            assert_eq!(act.len(), 2, "{warm:?}: {act:?}");
            assert_eq!((act[0].0, act[1].0), (1, 2));
            assert!((act[0].1 - 1.0).abs() < 1e-12 && (act[1].1 - 2.0).abs() < 1e-12, "{act:?}");
        }
        // The right guess stops at once (one factorisation).
        let s = solve(&p, &q, &rows, &[1, 2], &Settings::default()).unwrap();
        assert_eq!(s.iterations, 1);
    }

    #[test]
    fn coupled_rows() {
        // min ½‖x‖² − x₀ − x₁ (optimum (1, 1)) s.t. x₀ + x₁ ≤ 1 and x₀ ≤ 0.2: x = (0.2, 0.8),
        // both active with multipliers from P x + q = Σ u a: u₀ = 0.2, u₁ = 0.6.
        let p = diag(&[1.0, 1.0]);
        let q = DVector::from_row_slice(&[-1.0, -1.0]);
        let rows = vec![row(&[-1.0, -1.0], -1.0), row(&[-1.0, 0.0], -0.2), row(&[0.0, -1.0], -5.0)];
        for warm in [vec![], vec![2], vec![0, 1, 2]] {
            let s = solve(&p, &q, &rows, &warm, &Settings::default()).unwrap();
            assert!((s.x[0] - 0.2).abs() < 1e-12 && (s.x[1] - 0.8).abs() < 1e-12, "{s:?}");
            let mut act: Vec<(usize, f64)> = s.active.iter().copied().zip(s.multipliers.iter().copied()).collect();
            act.sort_by_key(|a| a.0);
            assert_eq!(act.iter().map(|a| a.0).collect::<Vec<_>>(), vec![0, 1], "{warm:?}");
            assert!((act[0].1 - 0.2).abs() < 1e-12 && (act[1].1 - 0.6).abs() < 1e-12, "{act:?}");
        }
    }

    #[test]
    fn a_partial_step_drops_the_warm_row() {
        // min ½‖x − (2, 0)‖² s.t. A: x₀ ≤ 1.5 and B: x₀ + 0.1·x₁ ≤ 1. The optimum is the
        // projection onto B, x = (2, 0) − t(1, 0.1) with t = 1/1.01, where A is inactive. Warm
        // started from {A}, adding B takes a partial step that drops A, then a full one.
        let p = diag(&[1.0, 1.0]);
        let q = DVector::from_row_slice(&[-2.0, 0.0]);
        let rows = vec![row(&[-1.0, 0.0], -1.5), row(&[-1.0, -0.1], -1.0)];
        let t = 1.0 / 1.01;
        for warm in [vec![], vec![0]] {
            let s = solve(&p, &q, &rows, &warm, &Settings::default()).unwrap();
            assert!((s.x[0] - (2.0 - t)).abs() < 1e-12 && (s.x[1] + 0.1 * t).abs() < 1e-12, "{s:?}");
            assert_eq!(s.active, vec![1]);
            assert!((s.multipliers[0] - t).abs() < 1e-12);
        }
        assert_eq!(solve(&p, &q, &rows, &[0], &Settings::default()).unwrap().iterations, 3);
    }

    #[test]
    fn degenerate_rows_are_handled() {
        // Three rows through the optimum (0.5, 0.5) of two variables, one of them twice:
        // x₀ + x₁ ≥ 1, x₀ ≥ 0.5, x₁ ≥ 0.5, x₀ + x₁ ≥ 1 (duplicate); min ½‖x‖².
        let p = diag(&[1.0, 1.0]);
        let q = DVector::from_row_slice(&[0.0, 0.0]);
        let rows = vec![row(&[1.0, 1.0], 1.0), row(&[1.0, 0.0], 0.5), row(&[0.0, 1.0], 0.5), row(&[1.0, 1.0], 1.0)];
        for warm in [vec![], vec![1, 2, 0, 3], vec![3]] {
            let s = solve(&p, &q, &rows, &warm, &Settings::default()).unwrap();
            assert!((s.x[0] - 0.5).abs() < 1e-12 && (s.x[1] - 0.5).abs() < 1e-12, "{warm:?} {s:?}");
            assert!(s.active.len() <= 2 && s.multipliers.iter().all(|&u| u >= 0.0));
            assert!(certify(&p, &q, &rows, &s, &Settings::default()));
        }
    }

    #[test]
    fn infeasible_rows_and_bad_hessians_are_failures() {
        let p = diag(&[1.0, 1.0]);
        let q = DVector::from_row_slice(&[0.0, 0.0]);
        // x₀ ≥ 1 and x₀ ≤ 0.
        let rows = vec![row(&[1.0, 0.0], 1.0), row(&[-1.0, 0.0], 0.0)];
        assert_eq!(solve(&p, &q, &rows, &[], &Settings::default()), Err(Failure::Infeasible));
        assert_eq!(solve(&p, &q, &rows, &[1, 0], &Settings::default()), Err(Failure::Infeasible));
        // Positive semidefinite only: not this solver's problem.
        let semi = diag(&[1.0, 0.0]);
        assert_eq!(solve(&semi, &q, &rows[..1], &[], &Settings::default()), Err(Failure::NotPositiveDefinite));
        // The cap: no iteration allowed.
        let s = Settings { max_iter: 0, ..Default::default() };
        assert_eq!(solve(&p, &q, &rows[..1], &[], &s), Err(Failure::IterationCap));
    }

    #[test]
    fn certificate_rejects_a_wrong_point() {
        let p = diag(&[1.0, 1.0]);
        let q = DVector::from_row_slice(&[-1.0, -1.0]);
        let rows = vec![row(&[-1.0, -1.0], -1.0)];
        let good = solve(&p, &q, &rows, &[], &Settings::default()).unwrap();
        assert!(certify(&p, &q, &rows, &good, &Settings::default()));
        let mut bad = good.clone();
        bad.x[0] += 1e-6;
        bad.x[1] -= 1e-6; // still on the row, but not stationary
        assert!(!certify(&p, &q, &rows, &bad, &Settings::default()));
        let mut neg = good.clone();
        neg.multipliers[0] = -1e-3;
        assert!(!certify(&p, &q, &rows, &neg, &Settings::default()));
    }
}
