"""Env-steps per second of swarmcover's ParallelEnv vs PettingZoo MPE's ``simple_spread``.

Both envs are stepped with random actions (drawn up front from each env's own action spaces,
so sampling is not timed) through the same loop, for N = 3 and N = 10 agents, in one run::

    python benchmarks/env_throughput.py            # default: 3 s per measurement
    python benchmarks/env_throughput.py --seconds 10 --drones 3,10

MPE comes from the ``mpe2`` package (``pip install mpe2``; it is in the ``test`` extra).
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np


def make_ours(n: int, raster_cell_m: float | None):
    from swarmcover import coverage_v0

    kw = {} if raster_cell_m is None else {"raster_cell_m": raster_cell_m}
    return coverage_v0.parallel_env(n_drones=n, **kw)


def make_mpe(n: int):
    import mpe2  # noqa: F401  (registers the mpe/ ids)
    import pettingzoo

    # Default settings (discrete actions) except a longer episode, so resets are rare for both.
    return pettingzoo.make("parallel", "mpe/simple_spread-v4", N=n, max_cycles=1000)


def throughput(env, seconds: float, seed: int = 0) -> float:
    obs, _ = env.reset(seed=seed)
    agents = list(env.possible_agents)
    for k, a in enumerate(agents):
        env.action_space(a).seed(seed + k)
    pool = [{a: env.action_space(a).sample() for a in agents} for _ in range(512)]
    # Warm-up.
    for k in range(200):
        if not env.agents:
            env.reset()
        env.step(pool[k % 512])
    steps = 0
    t0 = time.perf_counter()
    deadline = t0 + seconds
    while True:
        for _ in range(100):
            if not env.agents:
                env.reset()
            env.step(pool[steps % 512])
            steps += 1
        if time.perf_counter() >= deadline:
            break
    return steps / (time.perf_counter() - t0)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=3.0)
    p.add_argument("--drones", default="3,10")
    p.add_argument("--raster-cell-m", type=float, default=None, help="swarmcover raster cell (default: the config's 0.1 m)")
    args = p.parse_args(argv)
    print(f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}")
    print(f"# swarmcover raster cell: {args.raster_cell_m or 0.1} m")
    print(f"{'N':>3} {'swarmcover steps/s':>20} {'mpe2 simple_spread steps/s':>28} {'ratio':>8}")
    for n in [int(x) for x in args.drones.split(",")]:
        ours = throughput(make_ours(n, args.raster_cell_m), args.seconds)
        mpe = throughput(make_mpe(n), args.seconds)
        print(f"{n:>3} {ours:>20,.0f} {mpe:>28,.0f} {ours / mpe:>7.1f}x")


if __name__ == "__main__":
    main()
