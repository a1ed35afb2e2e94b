"""Draws docs/scenarios/<name>.png for every shipped scenario (README, "Scenarios").

Each picture is the environment's own ``rgb_array`` frame (the map layer, the coverage shaded by
quality, footprints, drones and their trails) after the reference policy has flown the swarm for
``--steps`` engine steps from ``reset(seed)``, with axes in metres and the scenario's one-line
description as the title. On maps the reference controller sweeps the free cells of its
boustrophedon decomposition and transits between them around the zones.

    python scripts/render_scenarios.py                  # all scenarios, 3000 steps (300 s), N = 6
    python scripts/render_scenarios.py campus --steps 500

Deterministic: the same arguments redraw the same pictures.
"""

from __future__ import annotations

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "docs", "scenarios")


def fly(name: str, steps: int, n_drones: int, seed: int):
    """(frame, env) after ``steps`` steps of the reference policy on scenario ``name``."""
    import swarmcover
    from swarmcover.coverage_v0 import parallel_env

    env = parallel_env(scenario=name, n_drones=n_drones, render_mode="rgb_array", max_cycles=steps,
                       raster_cell_m=0.25)
    obs, _ = env.reset(seed=seed)
    policy = swarmcover.ReferencePolicy(env)
    policy.reset()
    while env.agents:
        obs, *_ = env.step(policy.act(obs))
    return env.render(), env


def save(name: str, frame, env, path: str) -> str:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    from swarmcover import scenarios

    w_m, h_m = env.engine.area_size_m
    m = env.metrics()
    fig, ax = plt.subplots(figsize=(6.4, 6.4 * min(1.4, h_m / w_m) + 0.6), constrained_layout=True)
    ax.imshow(frame, extent=(0, w_m, 0, h_m), interpolation="nearest")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    desc = scenarios.describe(name)
    ax.set_title(f"{name}: {desc}\ncoverage {100 * m['coverage']:.0f} % of {m['coverable_area_m2']:.0f} m² after "
                 f"{m['sim_time_s']:.0f} s (reference policy, N = {env.engine.n_drones}, "
                 f"geofence hits {m['geofence_hits']:.0f})", fontsize=8, wrap=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    from swarmcover import scenarios

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("names", nargs="*", help="scenarios (default: all)")
    p.add_argument("--steps", type=int, default=3000, help="engine steps of the reference policy (default 3000 = 300 s)")
    p.add_argument("--drones", type=int, default=6)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=OUT, help="output directory (default docs/scenarios)")
    args = p.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    for name in args.names or scenarios.names():
        frame, env = fly(name, args.steps, args.drones, args.seed)
        print("wrote", save(name, frame, env, os.path.join(args.out, f"{name}.png")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
