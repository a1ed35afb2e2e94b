"""Whole reference missions against real time: simulated seconds per wall second.

    python benchmarks/reference_mission.py [N ...]      # default: 3 10

Each mission runs inside Rust (``run_episode``: controller + engine, no per-step Python) from
``reset(seed=0)`` to termination (99 % coverage) or truncation, twice in the same process: with
the NMPC's dense active-set solver (the default) and by the previous solver path
(``controller.set_active_set(False)``: unconstrained and box-only shortcuts, then Clarabel), and
the ratio of their wall times is printed. The controller's own planner / NMPC time is printed as
well, and the safety figures: T99, steps with a pair under 2·R_safe, solves whose hard rows took
slack, yields and re-solved steps (issue 9).
"""

from __future__ import annotations

import sys

from swarmcover import coverage_v0
from swarmcover.reference import ReferencePolicy, run_episode


def mission(n: int, active_set: bool) -> dict:
    env = coverage_v0.parallel_env(n_drones=n)
    env.reset(seed=0)
    policy = ReferencePolicy(env)
    policy.controller.set_active_set(active_set)
    return run_episode(env, policy, 0)


def report(n: int, label: str, m: dict) -> None:
    c = m["controller"]
    print(
        f"N={n:2d} {label}: {m['steps']} steps = {m['sim_time_s']:.0f} s simulated in {m['wall_s']:.2f} s wall "
        f"-> {m['realtime_factor']:.0f}x real time (planner {c['planner_time_s']:.2f} s, NMPC {c['nmpc_time_s']:.2f} s "
        f"for {c['solves']} solves = {1e6 * c['nmpc_time_s'] / c['solves']:.1f} µs/solve; QPs unconstrained "
        f"{c['qp_unconstrained']}, box {c['qp_box_active_set']}, active set {c['qp_active_set']}, "
        f"Clarabel calls {c['clarabel_calls']}); coverage {m['coverage']:.4f}"
    )
    print(
        f"      T99 {m['time_to_99_s']} s, unsafe steps {m['unsafe_steps']}, min distance {m['min_distance_m']:.3f} m, "
        f"hard-slack solves {c['slack_active']} (max {c['max_slack_m']:.3g} m), yields {c['yields']}, "
        f"re-solved steps {c['reorders']}"
    )


def main() -> None:
    ns = [int(a) for a in sys.argv[1:]] or [3, 10]
    for n in ns:
        new = mission(n, True)
        report(n, "active set", new)
        old = mission(n, False)
        report(n, "previous  ", old)
        print(
            f"      active set / previous path: {old['wall_s'] / new['wall_s']:.2f}x faster mission, "
            f"{old['controller']['nmpc_time_s'] / new['controller']['nmpc_time_s']:.2f}x less NMPC time"
        )


if __name__ == "__main__":
    main()
