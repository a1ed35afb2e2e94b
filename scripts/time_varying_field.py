"""Draws docs/time_varying_field.png: the ``drifting`` scenario's field (uniform grid plus an
AR(1) drift per cell and three moving congestion spots) at t = 0, 60 and 120 s, and the
bandwidth at the area's centre over 300 s (README, "Time-varying bandwidth").

    python scripts/time_varying_field.py [--seed 0]
"""

from __future__ import annotations

import argparse
import os

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from swarmcover import coverage_v0

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    env = coverage_v0.parallel_env(scenario="drifting", n_drones=3)
    env.reset(seed=a.seed)
    still = {ag: np.zeros(3, np.float32) for ag in env.agents}
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.6), constrained_layout=True)
    trace, shots = [], {0: None, 600: None, 1200: None}
    for k in range(3001):
        if k in shots:
            shots[k] = env.engine.bandwidth_grid(100, 100)
        if k % 10 == 0:
            trace.append(env.engine.bandwidth_grid(1, 1)[0, 0])
        env.step(still)
    for ax, (k, grid) in zip(axes, shots.items()):
        im = ax.imshow(grid, origin="lower", extent=(0, 100, 0, 100), vmin=0, vmax=6000, cmap="viridis")
        ax.set_title(f"t = {k / 10:.0f} s")
        ax.set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    fig.colorbar(im, ax=axes[:3], label="b [kbit/s]")
    axes[3].plot(np.arange(len(trace)), trace)
    axes[3].set_xlabel("t [s]")
    axes[3].set_ylabel("b at (50, 50) m [kbit/s]")
    axes[3].set_title("one cell over time")
    print(f"b at the centre over 300 s: min {min(trace):.0f}, mean {np.mean(trace):.0f}, max {max(trace):.0f} kbit/s")
    out = os.path.join(ROOT, "docs", "time_varying_field.png")
    fig.savefig(out, dpi=65)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
