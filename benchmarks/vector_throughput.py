"""Agent-steps/s of the native batched VecEnv vs SuperSuit over our ParallelEnv vs VMAS on CPU.

    python benchmarks/vector_throughput.py                  # issue 14: N=3, M=64..4096, default config
    python benchmarks/vector_throughput.py --m 64 256 --cells 0.5 0.1   # both raster cells
    python benchmarks/vector_throughput.py --ppo            # + PPO training env-steps/s (learner included)
    python benchmarks/vector_throughput.py --json out.json

All rows of one M are measured in the same process, interleaved: each peer steps for 0.25 s in
turn until each has run ``--seconds``, so they share the machine's state (its speed drifts by
±30 % between minutes on a shared host, which made row-by-row ratios swing, e.g. raw / SB3
0.99–1.77× in three runs). Random actions in [−1, 1] (a pool drawn before timing, so the RNG
is not timed). At M = 4096 the raw batch and the SB3 one are alive together: ~5.4 GB. An *agent-step* is one
drone advancing one step; M environments × N drones = M·N agent-steps per vector step.

Rows:
* ``native raw``: ``swarmcover.vector.BatchCoverageEnv`` as a user gets it (default ``threads``:
  every core of the process, used from M = 64 on; engine buffers, zero-copy).
* ``native raw 1thr``: the same batch with ``threads=1`` (set before each step).
* ``native SB3``: ``swarmcover.vector.make_sb3_vec_env`` (SB3 VecEnv, default threads, observations copied,
  per-sub-env info dicts), what ``train_ppo.py`` uses.
* ``supersuit``: ``concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(CoverageEnv), M,
  base_class="stable_baselines3")``, in-process (``num_cpus=0``).
* ``vmas``: VMAS ``simple_spread`` with N agents, M envs, ``device="cpu"``, continuous actions.

Every ``native raw 1thr`` row also reports the memory per env: the growth of a fresh process's
resident set from building, resetting and stepping the batch 100 times, divided by M (pages the
raster never touches are not resident). A batch the engine refuses (its estimate above half the machine's memory) is
printed as refused, with the engine's message. SuperSuit is run only for M ≤ ``--supersuit-max-m``
(default 256: it holds M Python envs).

The raster cell matters for memory (three bits per cell plus 4 B per 0.5 m quality cell, see
``CoverageRaster``): the default 0.1 m is 1e6 cells = 0.5 MB of raster per env; 0.5 m is 4e4
cells = 0.14 MB per env.

The last block checks issue 14's goals on this run (default config, first cell of ``--cells``):
ahead of VMAS at every M, ≥ 2 M agent-steps/s at M = 1024, ≥ 20× SuperSuit, the SB3 VecEnv within
1.3× of the raw batch, ≤ 1 MB per env; each printed as met or missed with the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np


def _timeit(step, agent_steps_per_call: int, seconds: float, warmup: int = 3, warmup_s: float = 0.5) -> float:
    # At least `warmup` calls and `warmup_s` seconds untimed: a fresh batch's first steps fault
    # in its raster pages, which made whichever row ran first at an M look slower.
    t0 = time.perf_counter()
    k = 0
    while k < warmup or time.perf_counter() - t0 < warmup_s:
        step()
        k += 1
    t0 = time.perf_counter()
    calls = 0
    while True:
        step()
        calls += 1
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return calls * agent_steps_per_call / dt


def _raster_mb(cell):
    from swarmcover import default_config

    area = default_config()["area"]
    k = max(1, min(15, round(0.5 / cell)))
    return (3 / 8 + 3 / k**2) * area["width_m"] * area["height_m"] / cell**2 / 1e6


def _pool(shape, k=16, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.uniform(-1, 1, shape).astype(np.float32) for _ in range(k)]


def _random_stepper(env, shape):
    """``env.step`` over a pool of random action arrays of ``shape``."""
    pool = _pool(shape)
    i = [0]

    def step():
        i[0] = (i[0] + 1) % len(pool)
        env.step(pool[i[0]])

    return step


def _time_interleaved(peers, seconds, slice_s=0.25):
    """Agent-steps/s of each peer ``name -> (step, agent_steps_per_call, warmup_calls)``, timed in
    turns of ``slice_s`` until each has run ``seconds``: every peer sees the same machine state,
    so their ratios hold even while the machine's speed drifts (±30 % between minutes here)."""
    for step, _, warmup in peers.values():
        _timeit(step, 1, 0.0, warmup=warmup)
    spent = {name: 0.0 for name in peers}
    calls = {name: 0 for name in peers}
    while min(spent.values()) < seconds:
        for name, (step, _, _) in peers.items():
            t0 = time.perf_counter()
            while True:
                step()
                calls[name] += 1
                dt = time.perf_counter() - t0
                if dt >= slice_s:
                    break
            spent[name] += dt
    return {name: calls[name] * per / spent[name] for name, (_, per, _) in peers.items()}


def _rss_bytes():
    """Resident set of this process, bytes (Linux; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def native_raw(m, n, cell):
    """The raw batch and two steppers: default threads, and one thread (``set_threads`` per call;
    results do not depend on it)."""
    from swarmcover import vector

    env = vector.BatchCoverageEnv(m, n_drones=n, raster_cell_m=cell)
    env.reset(seed=0)
    step, default = _random_stepper(env, (m, n, 3)), env.engine.threads

    def with_threads(t):
        def go():
            env.engine.threads = t
            step()
        return go

    return with_threads(default), with_threads(1)


def memory_per_env(m, n, cell, steps=100):
    """Resident bytes per env of a fresh process's batch after a reset and ``steps`` random steps
    (a fresh process, so memory freed by earlier rows is not reused and hidden)."""
    import subprocess
    import sys

    code = (
        "import numpy as np, sys; sys.path.insert(0, %r); import vector_throughput as vt; from swarmcover import vector;"
        "b = vt._rss_bytes(); e = vector.BatchCoverageEnv(%d, n_drones=%d, raster_cell_m=%r); e.reset(seed=0);"
        "[e.step(np.random.default_rng(i).uniform(-1, 1, (%d, %d, 3)).astype(np.float32)) for i in range(%d)];"
        "print((vt._rss_bytes() - b) / %d)"
    ) % (os.path.dirname(os.path.abspath(__file__)), m, n, cell, m, n, steps, m)
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    return float(out.strip().splitlines()[-1])


def native_sb3(m, n, cell):
    from swarmcover import vector

    env = vector.make_sb3_vec_env(m, n_drones=n, raster_cell_m=cell)
    env.seed(0)
    env.reset()
    return _random_stepper(env, (m * n, 3))


def supersuit(m, n, cell):
    from swarmcover import vector

    env = vector.supersuit_vec_env(m, n_drones=n, raster_cell_m=cell)
    env.venv.reset(seed=0)
    return _random_stepper(env, (m * n, 3))


def vmas_spread(m, n):
    import torch
    import vmas

    env = vmas.make_env("simple_spread", num_envs=m, device="cpu", continuous_actions=True, n_agents=n, seed=0)
    env.reset()
    g = torch.Generator().manual_seed(0)
    pool = [[torch.rand((m, 2), generator=g) * 2 - 1 for _ in range(n)] for _ in range(16)]
    i = [0]

    def step():
        i[0] = (i[0] + 1) % len(pool)
        env.step(pool[i[0]])

    return step


def bench_ppo(kind, m, n, cell, timesteps):
    """PPO env-steps/s (agent-steps, i.e. SB3 timesteps) including rollouts and updates."""
    import stable_baselines3 as sb3
    import torch
    from stable_baselines3.common.vec_env import VecMonitor

    from swarmcover import vector

    torch.set_num_threads(2)
    if kind == "native":
        env = vector.make_sb3_vec_env(m, n_drones=n, raster_cell_m=cell)
        seed = 0
    else:
        env = vector.supersuit_vec_env(m, n_drones=n, raster_cell_m=cell)
        env.venv.reset(seed=0)
        seed = None
    model = sb3.PPO("MlpPolicy", VecMonitor(env), n_steps=64, batch_size=1024, n_epochs=4, device="cpu", seed=seed, verbose=0)
    model.learn(m * n * 64)  # warm-up: one rollout + update
    t0 = time.perf_counter()
    model.learn(timesteps, reset_num_timesteps=False)
    return timesteps / (time.perf_counter() - t0)


def _goals(rows, ms, cell):
    """Prints issue 14's goals as met / missed on this run's rows; returns them."""
    get = lambda impl, m, key="agent_steps_per_s": next((r.get(key) for r in rows if r["impl"] == impl and r["M"] == m and r["cell_m"] in (cell, None)), None)
    out = []

    def goal(name, ok, detail):
        out.append({"goal": name, "met": bool(ok), "detail": detail})
        print(f"{'met   ' if ok else 'MISSED'} {name}: {detail}")

    print(f"\n# issue 14 goals (cell {cell} m, same run)")
    for m in ms:
        x, v = get("native raw", m), get("vmas simple_spread", m)
        if x and v:
            goal(f"ahead of VMAS CPU at M={m}", x > v, f"native {x:,.0f} (default threads) vs vmas {v:,.0f} agent-steps/s = {x / v:.2f}x")
        mem = get("native raw 1thr", m, "memory_per_env_mb")
        if mem is not None:
            goal(f"<= 1 MB per env at M={m}", mem <= 1.0, f"{mem:.2f} MB resident per env")
    if 1024 in ms:
        x = get("native raw", 1024) or 0
        goal(">= 2 M agent-steps/s at M=1024", x >= 2e6, f"{x:,.0f} agent-steps/s (default threads)")
    for m in ms:
        x, s = get("native raw", m), get("supersuit", m)
        if x and s:
            goal(f">= 20x SuperSuit at M={m}", x / s >= 20, f"{x / s:.1f}x (default threads)")
        b = get("native SB3", m)
        if x and b:
            goal(f"SB3 VecEnv within 1.3x of raw at M={m}", x / b <= 1.3, f"raw / SB3 = {x / b:.2f}x (both default threads)")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=3, help="drones per env")
    ap.add_argument("--m", type=int, nargs="+", default=[64, 256, 1024, 4096], help="env counts")
    ap.add_argument("--cells", type=float, nargs="+", default=[0.1], help="raster cells (m); the first is the ratios' and goals' cell")
    ap.add_argument("--seconds", type=float, default=3.0, help="timed seconds per row (in turns of 0.25 s)")
    ap.add_argument("--no-vmas", action="store_true")
    ap.add_argument("--no-supersuit", action="store_true")
    ap.add_argument("--no-sb3", action="store_true", help="skip the SB3 VecEnv rows (needs swarmcover[train])")
    ap.add_argument("--supersuit-max-m", type=int, default=256, help="run SuperSuit only up to this M")
    ap.add_argument("--ppo", action="store_true", help="also measure PPO training throughput (M=64)")
    ap.add_argument("--ppo-timesteps", type=int, default=49152)
    ap.add_argument("--json", help="write the results here")
    a = ap.parse_args(argv)

    from swarmcover.vector import default_threads

    print(f"# vector_throughput  N={a.n}  cpus={os.cpu_count()}  default threads={default_threads()}  {platform.processor() or platform.machine()}  load={os.getloadavg()[0]:.2f}")
    rows = []

    def row(name, m, cell, v, mem=None):
        rows.append({"impl": name, "M": m, "N": a.n, "cell_m": cell, "agent_steps_per_s": v, "memory_per_env_mb": mem})
        tail = "" if mem is None else f"   {mem:7.2f} MB per env (resident)"
        print(f"{name:<18} M={m:<4} cell={'-' if cell is None else cell:<4} {v:>13,.0f} agent-steps/s{tail}", flush=True)

    from swarmcover.errors import SwarmcoverError

    for m in a.m:
        peers, mem = {}, {}
        for cell in a.cells:
            try:
                raw, raw1 = native_raw(m, a.n, cell)
                peers[("native raw", cell)] = (raw, m * a.n, 3)
                peers[("native raw 1thr", cell)] = (raw1, m * a.n, 3)
                mem[cell] = memory_per_env(m, a.n, cell) / 1e6
                if not a.no_sb3:
                    peers[("native SB3", cell)] = (native_sb3(m, a.n, cell), m * a.n, 3)
            except SwarmcoverError as e:
                rows.append({"impl": "native", "M": m, "N": a.n, "cell_m": cell, "refused": str(e)})
                print(f"native             M={m:<4} cell={cell:<4} refused: {e}", flush=True)
        if not a.no_supersuit and m <= a.supersuit_max_m:
            peers[("supersuit", a.cells[0])] = (supersuit(m, a.n, a.cells[0]), m * a.n, 1)
        if not a.no_vmas:
            peers[("vmas simple_spread", None)] = (vmas_spread(m, a.n), m * a.n, 30)  # torch's first calls are slow
        for (name, cell), v in _time_interleaved(peers, a.seconds).items():
            row(name, m, cell, v, mem.get(cell) if name == "native raw 1thr" else None)
        del peers

    print("\n# ratios (same run)")
    ratios = []
    for m in a.m:
        get = lambda impl, cell=None: next((r["agent_steps_per_s"] for r in rows if r["impl"] == impl and r["M"] == m and (cell is None or r["cell_m"] == cell)), None)
        c0 = a.cells[0]
        for nat in ("native raw", "native raw 1thr", "native SB3"):
            for peer in ("supersuit", "vmas simple_spread"):
                x, y = get(nat, c0), get(peer)
                if x and y:
                    ratios.append({"M": m, "num": nat, "den": peer, "cell_m": c0, "ratio": x / y})
                    print(f"M={m:<4} {nat} / {peer} (cell {c0} m): {x / y:7.1f}x")
        for cell in a.cells[1:]:
            x, y = get("native raw 1thr", cell), get("native raw 1thr", c0)
            if x and y:
                print(f"M={m:<4} native raw 1thr cell {cell} m / cell {c0} m: {x / y:5.2f}x  (raster {_raster_mb(cell) * m:.0f} vs {_raster_mb(c0) * m:.0f} MB for the batch)")

    goals = _goals(rows, a.m, a.cells[0])
    ppo = []
    if a.ppo:
        print("\n# PPO training throughput (SB3 timesteps = agent-steps per second, rollouts + updates), M=64")
        for kind in ("native", "supersuit"):
            v = bench_ppo(kind, 64, a.n, a.cells[0], a.ppo_timesteps)
            ppo.append({"impl": kind, "M": 64, "N": a.n, "cell_m": a.cells[0], "timesteps_per_s": v})
            print(f"PPO on {kind:<10} {v:>10,.0f} steps/s", flush=True)
        print(f"PPO native / supersuit: {ppo[0]['timesteps_per_s'] / ppo[1]['timesteps_per_s']:.1f}x")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": rows, "ratios": ratios, "goals": goals, "ppo": ppo, "load": os.getloadavg()[0]}, f, indent=2)


if __name__ == "__main__":
    main()
