"""Agent-steps/s of TorchRL rollouts: our native batch env against TorchRL's PettingZoo wrapper
in a ``SerialEnv`` (what BenchMARL builds for a non-vectorised env), in one run.

    pip install '.[benchmarl]'
    python benchmarks/torchrl_throughput.py                 # M = 32 envs, N = 3, 0.5 m raster
    python benchmarks/torchrl_throughput.py --envs 64 --seconds 5

Both rows step the same scenario with random actions through ``env.rollout(T,
break_when_any_done=False)`` (TensorDicts built, resets done by TorchRL's protocol), one engine
step per decision (``action_repeat = 1``) so the two count the same work. An agent-step is one
drone advancing one engine step. The ratio is printed against the SerialEnv row.
"""

from __future__ import annotations

import argparse
import json
import time


def _rate(env, n_agents_total: int, seconds: float, chunk: int) -> float:
    env.rollout(5, break_when_any_done=False)  # warm-up
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.rollout(chunk, break_when_any_done=False)
        steps += chunk
    return steps * n_agents_total / (time.perf_counter() - t0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--envs", type=int, default=32)
    ap.add_argument("--drones", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--json", help="also write the rows to this file")
    args = ap.parse_args(argv)

    import torch
    from torchrl.envs import SerialEnv
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    from swarmcover import CoverageEnv
    from swarmcover.torchrl_env import SwarmcoverTorchEnv

    torch.set_num_threads(1)
    kw = {"n_drones": args.drones, "raster_cell_m": 0.5, "max_cycles": 1000}
    m, n = args.envs, args.drones
    native = SwarmcoverTorchEnv(m, seed=0, **kw)
    serial = SerialEnv(m, lambda: PettingZooWrapper(env=CoverageEnv(**kw), return_state=True, use_mask=False))
    serial.set_seed(0)
    rows = {
        "native SwarmcoverTorchEnv": _rate(native, m * n, args.seconds, 100),
        "PettingZooWrapper in SerialEnv": _rate(serial, m * n, args.seconds, 20),
    }
    serial.close()
    base = rows["PettingZooWrapper in SerialEnv"]
    print(f"TorchRL rollouts, M = {m} envs, N = {n} drones, 0.5 m raster, random actions")
    print(f"{'path':34s} {'agent-steps/s':>14s} {'ratio':>8s}")
    for name, rate in rows.items():
        print(f"{name:34s} {rate:14,.0f} {rate / base:7.1f}x")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"envs": m, "drones": n, "agent_steps_per_s": rows}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
