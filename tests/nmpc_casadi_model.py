"""The per-drone NMPC problem of ``swarmcover-control`` rebuilt in CasADi (IPOPT), from the
problem data the Rust controller records (``ReferenceController.recorded()``).

Shared by ``tests/test_nmpc_casadi.py`` (cost agreement) and ``benchmarks/nmpc_vs_casadi.py``
(timing). The model is written from the formulation in ``rust/control/src/nmpc.rs``'s module
docs, term by term:

- decision U = [u(0); …; u(N_c−1)] and one slack per soft collision row;
- s(k) = s(0) + T_s·Σ_{m<k} u(min(m, N_c−1));
- cost w_p·Σ‖X−X̄‖² + w_z·Σ(z−z̄)² + w_u·Σ‖u‖² + w_Δu·Σ‖Δu‖² + w_l·Σ(ν(X−X_1) − r(R+R_1))²
  + w_f·Σ_j Σ_k (ν(X−X_j) − r(R+R_j))² + c_σ·Σ w_s·σ_s, ν(d) = √(‖d‖²+ε²), R = z·tan(φ/2);
- |u| ≤ u_max, s_min ≤ s(k) ≤ s_max for every k, nᵀX(k) ≥ c − σ, σ ≥ 0.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from swarmcover import coverage_v0
from swarmcover._engine import ReferenceController


def _coef(k: int, m: int, n_c: int) -> float:
    if m + 1 < n_c:
        return 1.0 if m < k else 0.0
    return float(max(0, k - (n_c - 1)))


def build(problem: dict, tol: float = 1e-10):
    """Returns ``(solver, args, n_u)``: an IPOPT ``nlpsol`` of the problem and its call arguments."""
    p = problem
    n_p, n_c, dt = p["n_p"], p["n_c"], p["dt"]
    nu, ns = 3 * n_c, p["n_slack"]
    w = p["weights"]
    x = ca.SX.sym("x", nu + ns)
    u = [x[3 * m : 3 * m + 3] for m in range(n_c)]
    sig = x[nu:]
    s0 = ca.DM(p["s0"])
    tan, r, eps = p["tan_half_fov"], p["r"], p["norm_eps"]

    def state(k):
        s = s0
        for m in range(n_c):
            c = dt * _coef(k, m, n_c)
            if c:
                s = s + c * u[m]
        return s

    def formation(s, o):
        d = s[0:2] - ca.DM(o[0:2])
        nrm = ca.sqrt(ca.dot(d, d) + eps * eps)
        return nrm - r * tan * (s[2] + o[2])

    J = 0
    g, lbg, ubg = [], [], []
    for k in range(1, n_p + 1):
        s = state(k)
        if w["w_p"] > 0:
            e = s[0:2] - ca.DM(p["x_ref"][k - 1])
            J += w["w_p"] * ca.dot(e, e)
        if w["w_z"] > 0:
            J += w["w_z"] * (s[2] - p["z_ref"]) ** 2
        if w["w_l"] > 0:
            J += w["w_l"] * formation(s, p["leader"][k - 1]) ** 2
        if w["w_f"] > 0:
            for nb in p["neighbours"]:
                J += w["w_f"] * formation(s, nb[k - 1]) ** 2
        g.append(s)
        lbg += list(p["s_min"])
        ubg += list(p["s_max"])
    prev = ca.DM(p["u_prev"])
    for m in range(n_c):
        if w["w_u"] > 0:
            J += w["w_u"] * ca.dot(u[m], u[m])
        if w["w_du"] > 0:
            d = u[m] - (prev if m == 0 else u[m - 1])
            J += w["w_du"] * ca.dot(d, d)
    for i in range(ns):
        J += p["slack_penalty"] * p["slack_weight"][i] * sig[i]
    for h in p["collision"]:
        s = state(h["k"])
        row = h["n"][0] * s[0] + h["n"][1] * s[1] - h["c"]
        if h["slack"] is not None:
            row = row + sig[h["slack"]]
        g.append(row)
        lbg.append(0.0)
        ubg.append(ca.inf)
    umax = list(p["u_max"]) * n_c
    lbx = [-v for v in umax] + [0.0] * ns
    ubx = umax + [ca.inf] * ns
    nlp = {"x": x, "f": J, "g": ca.vertcat(*g)}
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": tol, "ipopt.sb": "yes"}
    solver = ca.nlpsol("nmpc", "ipopt", nlp, opts)
    x0 = list(np.clip(p["u_lin"], -np.array(umax), np.array(umax))) + [0.0] * ns
    args = {"x0": x0, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
    return solver, args, nu


def solve(problem: dict, tol: float = 1e-10) -> tuple[float, np.ndarray, str]:
    """IPOPT's optimal cost, inputs U and return status."""
    solver, args, nu = build(problem, tol)
    res = solver(**args)
    return float(res["f"]), np.array(res["x"]).ravel()[:nu], solver.stats()["return_status"]


def record_problems(n_drones: int, record_steps: list[int], seed: int = 0, recovery_steps: tuple[int, ...] = ()):
    """Runs the reference controller on ``n_drones`` and returns the per-drone problems (and our
    solutions) recorded at ``record_steps``; at ``recovery_steps`` the Recovery state is forced
    for that step so S problems are included."""
    env = coverage_v0.parallel_env(n_drones=n_drones)
    env.reset(seed=seed)
    engine = env.unwrapped.engine
    ctl = ReferenceController(engine)
    out = []
    last = max(record_steps)
    for t in range(last + 1):
        rec = t in record_steps
        if t in recovery_steps:
            ctl.set_state("recovery")
        ctl.set_recording(rec)
        a = ctl.act(engine)
        if rec:
            for i, item in enumerate(ctl.recorded()):
                out.append({"step": t, "drone": i, "state": ctl.state, **item})
        engine.step(a)
    return out
