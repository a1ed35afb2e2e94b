"""Draws docs/comm_range.png: the reference controller (N = 4, paper's area, seed 0) against
the drone-to-drone communication range ``comm_range_m``: coverage after ``--steps`` steps, the
share of steps whose range graph is connected, and the smallest pair distance (README,
"Communication range"); prints the table.

    python scripts/comm_range.py [--steps 1000] [--drones 4] [--ranges 4.5 5 6 10 20]
"""

from __future__ import annotations

import argparse
import os

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(range_m: float | None, steps: int, n: int, seed: int) -> dict:
    import swarmcover
    from swarmcover import coverage_v0

    kw = {"comm_range_m": range_m} if range_m is not None else {}
    env = coverage_v0.parallel_env(n_drones=n, max_cycles=steps, **kw)
    obs, _ = env.reset(seed=seed)
    policy = swarmcover.ReferencePolicy(env)
    for _ in range(steps):
        obs, _, term, trunc, _ = env.step(policy.act(obs))
        if not env.agents:
            break
    m = env.metrics()
    if range_m is None:
        m["range_connected_fraction"] = 1.0
    return m


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--drones", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ranges", type=float, nargs="+", default=[4.5, 5.0, 6.0, 10.0, 20.0])
    a = ap.parse_args()
    labels, cov, conn, mind = [], [], [], []
    print("| comm_range_m | coverage % | range graph connected % | min distance m |\n|---:|---:|---:|---:|")
    for r in [*a.ranges, None]:
        m = run(r, a.steps, a.drones, a.seed)
        labels.append("∞" if r is None else f"{r:g}")
        cov.append(100 * m["coverage"])
        conn.append(100 * m["range_connected_fraction"])
        mind.append(m["min_distance_m"] or 0.0)
        print(f"| {labels[-1]} | {cov[-1]:.1f} | {conn[-1]:.1f} | {mind[-1]:.2f} |", flush=True)
    x = np.arange(len(labels))
    fig, ax = plt.subplots(figsize=(6.5, 3.4), constrained_layout=True)
    ax.bar(x - 0.2, cov, 0.4, label=f"coverage after {a.steps / 10:.0f} s [%]")
    ax.bar(x + 0.2, conn, 0.4, label="range graph connected [% of steps]")
    ax.set_xticks(x, labels)
    ax.set_xlabel("comm_range_m [m]")
    ax.set_ylim(0, 105)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(f"reference controller, N = {a.drones}, seed {a.seed}")
    out = os.path.join(ROOT, "docs", "comm_range.png")
    fig.savefig(out, dpi=72)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
