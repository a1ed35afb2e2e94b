"""Our per-drone NMPC against an independent solver: the identical problem in CasADi + IPOPT.

Problems are recorded from reference missions (N = 6 and N = 10, Tracking and forced Recovery
steps, leader and followers, with active collision rows). For each:

1. the CasADi model evaluated at *our* solution gives *our* cost (the two formulations are the
   same function, to 1e-9 relative);
2. our Gauss–Newton iterated to convergence reaches IPOPT's optimal cost to 1e-4 relative;
3. the real-time iteration (one QP, what the controller runs) is reported against the optimum
   and must stay within 1 % of it (it starts from the previous solution, shifted).
"""

from __future__ import annotations

import numpy as np
import pytest

from nmpc_casadi_model import build, record_problems, solve
from swarmcover._engine import ReferenceController

REL_TOL = 1e-4


@pytest.fixture(scope="module")
def problems():
    recs = record_problems(6, [40, 400, 1200, 2500], seed=1, recovery_steps=(400, 2500))
    recs += record_problems(10, [300, 1500], seed=2, recovery_steps=(1500,))
    return recs


def _x(problem, sol):
    return list(sol["u"]) + list(sol["slack"])


def test_problem_set_covers_all_cases(problems):
    kinds = {(r["drone"] == 0, r["state"]) for r in problems}
    assert kinds == {(True, "tracking"), (False, "tracking"), (True, "recovery"), (False, "recovery")}
    assert any(len(r["problem"]["collision"]) > 0 for r in problems), "no collision rows recorded"
    assert any(r["problem"]["neighbours"] for r in problems), "no J_f term recorded"


def test_casadi_model_is_our_cost_function(problems):
    for r in problems:
        p, s = r["problem"], r["solution"]
        solver, _, _ = build(p)
        nlp_f = solver.get_function("nlp_f")
        ca_cost = float(nlp_f(_x(p, s), [])[0])
        assert abs(ca_cost - s["cost"]) <= 1e-9 * max(1.0, abs(s["cost"])), (r["step"], r["drone"], ca_cost, s["cost"])


def test_converged_cost_matches_ipopt(problems):
    worst = 0.0
    rti_gap = []
    for r in problems:
        p = r["problem"]
        ours = ReferenceController.solve_problem(p, qp_iterations=50, tol=1e-10, max_iter=200)
        assert not ours["fallback"], ours
        f_ca, u_ca, status = solve(p)
        assert status == "Solve_Succeeded", (r["step"], r["drone"], status)
        rel = abs(ours["cost"] - f_ca) / max(abs(f_ca), 1e-6)
        worst = max(worst, rel)
        assert rel <= REL_TOL, (r["step"], r["drone"], r["state"], ours["cost"], f_ca, ours["u"], u_ca.tolist())
        rti = r["solution"]["cost"]
        rti_gap.append((rti - f_ca) / max(abs(f_ca), 1e-6))
    print(f"\n{len(problems)} problems: worst relative cost difference {worst:.2e}; "
          f"RTI (one QP) above the optimum by median {np.median(rti_gap):.2e}, max {np.max(rti_gap):.2e}")
    assert np.max(rti_gap) < 1e-2
