"""Cost of one engine step and of its observations as the swarm and the area grow (issue 14).

    python benchmarks/scale.py                                  # this checkout's build
    python benchmarks/scale.py --baseline /tmp/old/pettingzoo_env  # + an older build, same run
    python benchmarks/scale.py --json benchmarks/scale_results.json

One environment (``swarmcover._engine.World``), random actions in [−1, 1] from a pool drawn
before timing, the paper scenario's rules on a W × W rectangle. Per row it times ``World.step``
and ``World.observe`` (all N observations) separately and prints µs per call and the cost per
drone, (step + observe) / N. The step is taken from a fresh reset, so drones start on the paper's
start grid and the frontier search sees an almost empty raster, as early in a mission.

``--baseline DIR`` runs every row also against the ``swarmcover`` package found in DIR (e.g. a
copy of an older checkout's ``pettingzoo_env`` with its built ``_engine``), alternating the two
builds row by row in separate processes so that the machine's drift hits both alike, and prints
the ratio old / new.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

# (N, area side m, raster cell m): the table, plus the 1 km² / 250-drone goal.
ROWS = [(10, 100, 0.1), (30, 100, 0.1), (60, 100, 0.1), (30, 300, 0.2), (60, 300, 0.2), (250, 1000, 0.5)]


def measure(n: int, side_m: float, cell_m: float, seconds: float, seed: int = 0) -> dict:
    """µs per ``step`` and per ``observe`` call for one configuration (this process's build)."""
    import numpy as np

    from swarmcover import _engine

    cfg = json.loads(_engine.World.default_config_json())
    cfg.update(n_drones=n, max_cycles=10**9, coverage_target=1.0)
    cfg["area"].update(width_m=float(side_m), height_m=float(side_m))
    cfg["coverage"]["cell_m"] = cell_m
    w = _engine.World(json.dumps(cfg))
    w.reset(seed)
    rng = np.random.default_rng(seed)
    pool = [rng.uniform(-1, 1, (n, 3)).astype(np.float32) for _ in range(32)]
    for a in pool[:5]:  # warm-up
        w.step(a)
        w.observe()
    t_step = t_obs = 0.0
    calls = 0
    clock = time.perf_counter
    while t_step + t_obs < seconds:
        a = pool[calls % len(pool)]
        t0 = clock()
        w.step(a)
        t1 = clock()
        w.observe()
        t2 = clock()
        t_step += t1 - t0
        t_obs += t2 - t1
        calls += 1
    step_us, obs_us = 1e6 * t_step / calls, 1e6 * t_obs / calls
    return {"N": n, "side_m": side_m, "cell_m": cell_m, "steps": calls, "step_us": step_us, "observe_us": obs_us, "per_drone_us": (step_us + obs_us) / n, "env_steps_per_s": calls / (t_step + t_obs)}


def _in_subprocess(pkg_dir: str | None, row: tuple, seconds: float) -> dict:
    env = dict(os.environ)
    if pkg_dir:
        env["PYTHONPATH"] = pkg_dir + os.pathsep + env.get("PYTHONPATH", "")
    code = f"import json,sys; sys.path.insert(0, {os.path.dirname(os.path.abspath(__file__))!r}); import scale; print(json.dumps(scale.measure(*{row!r}, {seconds!r})))"
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def _fmt(r: dict) -> str:
    return f"{r['step_us']:>9,.1f} {r['observe_us']:>11,.1f} {r['per_drone_us']:>9,.2f} {r['env_steps_per_s']:>10,.0f}"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="timed window per row and build")
    ap.add_argument("--baseline", help="directory holding an older `swarmcover` package to compare against")
    ap.add_argument("--rows", type=int, nargs="+", help="indices of ROWS to run (default: all)")
    ap.add_argument("--json", help="write the results here")
    a = ap.parse_args(argv)
    rows = [ROWS[i] for i in a.rows] if a.rows else ROWS
    print(f"# scale  one env, random actions, World.step + World.observe  cpus={os.cpu_count()}  load={os.getloadavg()[0]:.2f}")
    head = f"{'N':>4} {'area, raster':<18} {'step µs':>9} {'observe µs':>11} {'/drone µs':>9} {'env-st/s':>10}"
    print(head + ("   | baseline: step, observe, /drone, env-st/s | old/new per drone" if a.baseline else ""))
    out = []
    for row in rows:
        n, side, cell = row
        new = _in_subprocess(None, row, a.seconds)
        line = f"{n:>4} {f'{side} × {side} m, {cell} m':<18} " + _fmt(new)
        rec = {"new": new}
        if a.baseline:
            old = _in_subprocess(a.baseline, row, a.seconds)
            rec["baseline"] = old
            line += "   | " + _fmt(old) + f" | {old['per_drone_us'] / new['per_drone_us']:6.1f}x"
        print(line, flush=True)
        out.append(rec)
    first = next((r["new"] for r in out if (r["new"]["N"], r["new"]["side_m"]) == (10, 100)), None)
    goal = next((r["new"] for r in out if (r["new"]["N"], r["new"]["side_m"]) == (60, 300)), None)
    if first and goal:
        print(f"\nper drone, N=60 on 300 m / N=10 on 100 m: {goal['per_drone_us'] / first['per_drone_us']:.2f}x (goal ≤ 2x)")
    big = next((r["new"] for r in out if r["new"]["N"] == 250), None)
    if big:
        print(f"N=250 on 1 km²: {big['env_steps_per_s']:,.0f} env-steps/s (goal ≥ 100)")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": out, "load": os.getloadavg()[0], "seconds": a.seconds}, f, indent=2)


if __name__ == "__main__":
    main()
