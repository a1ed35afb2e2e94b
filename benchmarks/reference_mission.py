"""Whole reference missions against real time: simulated seconds per wall second.

    python benchmarks/reference_mission.py [N ...]      # default: 3 10

Each mission runs inside Rust (``run_episode``: controller + engine, no per-step
Python) from ``reset(seed=0)`` to termination (99 % coverage) or truncation; the controller's
own planner / NMPC time is printed as well, and the safety figures: T99, steps with a pair under
2·R_safe, solves whose hard rows took slack, yields and re-solved steps (issue 9).
"""

from __future__ import annotations

import sys

from swarmcover import coverage_v0
from swarmcover.reference import ReferencePolicy, run_episode


def main() -> None:
    ns = [int(a) for a in sys.argv[1:]] or [3, 10]
    for n in ns:
        env = coverage_v0.parallel_env(n_drones=n)
        env.reset(seed=0)
        policy = ReferencePolicy(env)
        m = run_episode(env, policy, 0)
        c = m["controller"]
        print(
            f"N={n:2d}: {m['steps']} steps = {m['sim_time_s']:.0f} s simulated in {m['wall_s']:.2f} s wall "
            f"-> {m['realtime_factor']:.0f}x real time (planner {c['planner_time_s']:.2f} s, NMPC {c['nmpc_time_s']:.2f} s "
            f"for {c['solves']} solves = {1e6 * c['nmpc_time_s'] / c['solves']:.1f} µs/solve, "
            f"Clarabel calls {c['clarabel_calls']}); coverage {m['coverage']:.4f}"
        )
        print(
            f"      T99 {m['time_to_99_s']} s, unsafe steps {m['unsafe_steps']}, min distance {m['min_distance_m']:.3f} m, "
            f"hard-slack solves {c['slack_active']} (max {c['max_slack_m']:.3g} m), yields {c['yields']}, "
            f"re-solved steps {c['reorders']}"
        )


if __name__ == "__main__":
    main()
