"""Per-solve time of our NMPC (Rust, Clarabel) against CasADi + IPOPT on the identical problems.

Problems are recorded from reference missions (N = 6 and N = 10; Tracking and forced Recovery
steps; leader and followers), then solved by both in one run:

- ours, RTI: one Gauss–Newton QP from the shifted previous solution (what the controller runs),
  timed natively in Rust (``ReferenceController.time_solves``, median of 50 repeats; the dense
  active-set solver starts cold here, the controller warm-starts it);
- ours, RTI by the previous path (``active_set=False``: box-only shortcut, then Clarabel);
- ours, converged: Gauss–Newton iterated to a 1e-9 step (the solution the CasADi test compares);
- CasADi + IPOPT: the same NLP (``tests/nmpc_casadi_model.py``), built once per problem and timed
  per call (median of 5 calls, wall clock around ``solver(...)``, which includes CasADi's call
  overhead); the "IPOPT eval" column is the part spent in CasADi's function evaluations
  (``t_wall_nlp_*``), a lower bound that excludes IPOPT's own linear algebra.

    python benchmarks/nmpc_vs_casadi.py            # prints the table and the ratio
"""

from __future__ import annotations

import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))

from nmpc_casadi_model import build, record_problems  # noqa: E402
from swarmcover._engine import ReferenceController  # noqa: E402


def main() -> None:
    recs = record_problems(6, [300, 900, 1800], seed=1, recovery_steps=(900,))
    recs += record_problems(10, [500, 1500], seed=2, recovery_steps=(1500,))
    probs = [r["problem"] for r in recs]
    ours_rti = ReferenceController.time_solves(probs, qp_iterations=1, repeats=50)
    ours_prev = ReferenceController.time_solves(probs, qp_iterations=1, repeats=50, active_set=False)
    ours_conv = ReferenceController.time_solves(probs, qp_iterations=30, repeats=20)
    ca_wall, ca_ipopt = [], []
    for p in probs:
        solver, args, _ = build(p, tol=1e-8)
        solver(**args)  # warm the JIT-free function objects once
        walls, internal = [], []
        for _ in range(5):
            t0 = time.perf_counter()
            solver(**args)
            walls.append(time.perf_counter() - t0)
            st = solver.stats()
            internal.append(sum(v for k, v in st.items() if k.startswith("t_wall_nlp_")))
        ca_wall.append(statistics.median(walls))
        ca_ipopt.append(statistics.median(internal))
    groups: dict[str, list[int]] = {}
    for i, r in enumerate(recs):
        key = f"{'leader' if r['drone'] == 0 else 'follower'} {r['state'][0].upper()}"
        groups.setdefault(key, []).append(i)
    print(f"{len(probs)} recorded problems (N = 6 and 10)\n")
    print(f"{'kind':12s} {'n':>3s} {'ours RTI µs':>12s} {'previous µs':>12s} {'ours conv µs':>13s} {'IPOPT wall µs':>14s} {'IPOPT eval µs':>13s}")
    for key in sorted(groups):
        ix = groups[key]
        med = lambda v: 1e6 * float(np.median([v[i] for i in ix]))  # noqa: E731
        print(f"{key:12s} {len(ix):3d} {med(ours_rti):12.1f} {med(ours_prev):12.1f} {med(ours_conv):13.1f} {med(ca_wall):14.1f} {med(ca_ipopt):13.1f}")
    m_rti, m_prev, m_conv, m_ca = (float(np.median(v)) for v in (ours_rti, ours_prev, ours_conv, ca_wall))
    print(
        f"\nmedian per solve: ours RTI {1e6 * m_rti:.1f} µs (previous path {1e6 * m_prev:.1f} µs), "
        f"ours converged {1e6 * m_conv:.1f} µs, CasADi+IPOPT {1e6 * m_ca:.1f} µs"
    )
    print(
        f"ratio CasADi+IPOPT / ours: {m_ca / m_rti:.1f}x (RTI), {m_ca / m_prev:.1f}x (RTI, previous path), "
        f"{m_ca / m_conv:.1f}x (converged)"
    )


if __name__ == "__main__":
    main()
