"""Whole reference missions on the shipped maps over several seeds, flown inside Rust (f64
actions, ``run_episode``): coverage, T99, unsafe steps and more per map, N and seed (issue 9,
item 2: the queue at a passage; ``docs/decisions.md``, "The queue follows the nearest follower
ahead").

    python benchmarks/map_missions.py                                  # corridor, campus; N = 6, 10; seeds 0-4
    python benchmarks/map_missions.py --maps procedural --drones 6 --seeds 10
    python benchmarks/map_missions.py --set planner_commit_pass_after_turn=true
    python benchmarks/map_missions.py --maps l_field,lake --drones 3,6,10 --set nmpc_line_abreast_rho=0.6

After each map and N it prints the mean T99 of the seeds that reach 99 % and the unsafe steps
summed over the seeds.

The bench (``swarmcover bench --scenario NAME``) flies the same controller through the
PettingZoo env with float32 actions; its trajectories differ slightly from these.
"""

from __future__ import annotations

import argparse
import json

from swarmcover import coverage_v0
from swarmcover.reference import ReferencePolicy, run_episode

#: The bench's cap for maps (4000 s at the paper's T_s).
MAX_CYCLES = 40_000


def mission(scenario: str, n: int, seed: int, overrides: dict) -> dict:
    env = coverage_v0.parallel_env(n_drones=n, scenario=scenario, max_cycles=MAX_CYCLES, **overrides)
    env.reset(seed=seed)
    return run_episode(env, ReferencePolicy(env), seed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--maps", default="corridor,campus", help="comma-separated shipped scenarios")
    ap.add_argument("--drones", default="6,10")
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0..K-1")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="env keyword (JSON value)")
    args = ap.parse_args()
    overrides = {k: json.loads(v) for k, v in (item.split("=", 1) for item in args.set)}
    print("map          N  seed  coverage %   T99 s  unsafe  min d m  geofence  stitch %  holds  slack  fallbk  skipped")
    for scenario in args.maps.split(","):
        for n in (int(v) for v in args.drones.split(",")):
            short, t99s, unsafe = 0, [], 0
            for seed in range(args.seeds):
                r = mission(scenario, n, seed, overrides)
                c = r["controller"]
                t99 = r["time_to_99_s"]
                short += t99 is None
                t99s += [] if t99 is None else [t99]
                unsafe += r["unsafe_steps"]
                t99_txt = "–" if t99 is None else f"{t99:.0f}"
                print(f"{scenario:11s} {n:2d} {seed:5d} {100 * r['coverage']:11.1f} {t99_txt:>7s} {r['unsafe_steps']:7d}"
                      f" {r['min_distance_m']:8.3f} {r['geofence_hits']:9d} {100 * r['stitchable_fraction']:9.1f}"
                      f" {c['leader_holds']:6d} {c['slack_active']:6d} {c['fallbacks']:7d} {c['cleanup_skipped']:8d}", flush=True)
            mean = f"{sum(t99s) / len(t99s):.0f} s" if t99s else "–"
            print(f"{scenario:11s} {n:2d}  {short} of {args.seeds} seeds short of 99 %; mean T99 of the others {mean}; unsafe steps {unsafe}")


if __name__ == "__main__":
    main()
