"""Draws docs/cellular_field.png: the `cellular` bandwidth field of one episode at z = 6 m and
z = 15 m (README, "Cellular uplink field"), and prints its percentiles at both altitudes.

    python scripts/cellular_field.py [--seed 0]

The default config: 3 UMa base stations 25 m high on a 500 m ring around the paper's area,
2 GHz, 2.5 MHz per drone, 23 dBm, noise figure 5 dB, 10 dB interference margin.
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
    env = coverage_v0.parallel_env(n_drones=3, bandwidth_field="cellular")
    env.reset(seed=a.seed)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4), constrained_layout=True)
    for ax, z in zip(axes, (6.0, 15.0)):
        grid = env.engine.bandwidth_grid(200, 200, z_m=z)
        p10, p50, p90 = np.percentile(grid, [10, 50, 90])
        print(f"z = {z:g} m: b percentiles 10/50/90 = {p10:.0f} / {p50:.0f} / {p90:.0f} kbit/s")
        im = ax.imshow(grid, origin="lower", extent=(0, 100, 0, 100), vmin=0, vmax=5000, cmap="viridis")
        ax.set_title(f"z = {z:g} m (median {p50:.0f} kbit/s)")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    fig.colorbar(im, ax=axes, label="uplink throughput b [kbit/s]")
    fig.suptitle(f"cellular field, seed {a.seed}: 3GPP UMa path loss, LOS, shadowing, truncated Shannon")
    out = os.path.join(ROOT, "docs", "cellular_field.png")
    fig.savefig(out, dpi=90)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
