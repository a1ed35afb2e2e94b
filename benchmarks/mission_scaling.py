"""Mission time against N for the reference controller (issue 9, item 5: the paper's Fig. 6 claim
that mission time falls with N; goal T99(10) ≤ 0.7·T99(3) with 100 % stitchable steps and mean
quality ≥ 0.93).

    python benchmarks/mission_scaling.py [--seeds K] [--drones 3,4,6,8,10]

For every N and seed 0..K-1 flies the paper scenario to 99 % coverage inside Rust
(``run_episode``), once with the default controller, once with
``planner.commit_pass_after_turn = true`` (the pass just flown joins the overall polygon when
the turn after it ends, so the next pass's p counts it from its first step) and once with
``nmpc.line_abreast_rho = 0.6`` (followers in Tracking fly a line below the leader instead of
the paper's ring round it). Prints per N the mean T99, stitchable fraction, mean quality,
unsafe steps and hard-slack solves of each, then T99(N_max) / T99(N_min) of the means.
"""

from __future__ import annotations

import argparse

import numpy as np

from swarmcover import coverage_v0
from swarmcover.reference import ReferencePolicy, run_episode


#: The controllers compared: label -> config keywords.
VARIANTS = {
    "default": {},
    "commit_pass_after_turn": {"planner_commit_pass_after_turn": True},
    "line_abreast_rho=0.6": {"nmpc_line_abreast_rho": 0.6},
}


def mission(n: int, seed: int, keywords: dict) -> dict:
    env = coverage_v0.parallel_env(n_drones=n, **keywords)
    env.reset(seed=seed)
    return run_episode(env, ReferencePolicy(env), seed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--drones", default="3,4,6,8,10")
    args = ap.parse_args()
    ns = [int(v) for v in args.drones.split(",")]
    t99: dict[str, dict[int, float]] = {label: {} for label in VARIANTS}
    print(f"paper scenario, seeds 0..{args.seeds - 1}, means over seeds")
    print("planner                   N   T99 s  stitch %  quality  unsafe  slack solves")
    for label, keywords in VARIANTS.items():
        for n in ns:
            runs = [mission(n, s, keywords) for s in range(args.seeds)]
            if any(r["time_to_99_s"] is None for r in runs):
                print(f"{label:24s} {n:2d}   99 % not reached on some seed")
                continue
            t99[label][n] = float(np.mean([r["time_to_99_s"] for r in runs]))
            print(f"{label:24s} {n:2d} {t99[label][n]:7.0f} {100 * np.mean([r['stitchable_fraction'] for r in runs]):9.1f}"
                  f" {np.mean([r['mean_quality'] for r in runs]):8.3f} {sum(r['unsafe_steps'] for r in runs):7d}"
                  f" {sum(r['controller']['slack_active'] for r in runs):13d}")
    lo, hi = min(ns), max(ns)
    for label, t in t99.items():
        if lo in t and hi in t:
            print(f"{label}: T99({hi}) / T99({lo}) = {t[hi] / t[lo]:.3f} (goal <= 0.7)")


if __name__ == "__main__":
    main()
