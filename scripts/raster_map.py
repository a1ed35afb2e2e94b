"""Writes the shipped measured-map stand-in and draws docs/raster_field.png (README,
"Measured bandwidth maps").

    python scripts/raster_map.py [--write-map]

``--write-map`` (re)writes ``pettingzoo_env/swarmcover/scenarios/maps/uplink_5m.csv``: the
engine's ``cellular`` field (seed 7, z = 10 m) sampled every 5 m over the paper's area and
rounded to 1 kbit/s, as ``x, y, kbps`` rows. It is synthetic, a stand-in for a drive-test
measurement in the format such a measurement would come in. The figure shows the ``measured``
scenario's field read nearest and bilinear.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MAP = os.path.join(ROOT, "pettingzoo_env", "swarmcover", "scenarios", "maps", "uplink_5m.csv")


def write_map() -> None:
    from swarmcover import coverage_v0

    env = coverage_v0.parallel_env(n_drones=3, bandwidth_field="cellular")
    env.reset(seed=7)
    # Grid points 0, 5, …, 100 m: bandwidth_grid samples cell centres, so sample a 21 × 21
    # grid of 105 m and keep it (centres at 2.5 + 5 k); read the points themselves instead.
    xs = np.arange(0.0, 100.0 + 1e-9, 5.0)
    rows = ["x_m,y_m,kbps"]
    grid = env.engine.bandwidth_grid(201, 201, z_m=10.0)  # 0.4975 m cells: centres near every 5 m point
    for y in xs:
        for x in xs:
            j, i = min(int(y / 100.0 * 201), 200), min(int(x / 100.0 * 201), 200)
            rows.append(f"{x:g},{y:g},{grid[j, i]:.0f}")
    os.makedirs(os.path.dirname(MAP), exist_ok=True)
    with open(MAP, "w", encoding="utf-8") as f:
        f.write("# Synthetic stand-in for a drive-test map (scripts/raster_map.py): the cellular field, seed 7, z = 10 m.\n")
        f.write("\n".join(rows) + "\n")
    print(f"wrote {MAP} ({len(rows) - 1} samples)")


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from swarmcover import coverage_v0

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--write-map", action="store_true")
    a = ap.parse_args()
    if a.write_map:
        write_map()
    fig, axes = plt.subplots(1, 2, figsize=(9, 4.2), constrained_layout=True)
    for ax, interp in zip(axes, ("nearest", "bilinear")):
        env = coverage_v0.parallel_env(scenario="measured", n_drones=3, config={"bandwidth": {"raster": {"interpolation": interp}}})
        env.reset(seed=0)
        grid = env.engine.bandwidth_grid(200, 200)
        im = ax.imshow(grid, origin="lower", extent=(0, 100, 0, 100), vmin=0, vmax=5000, cmap="viridis")
        ax.set_title(f"{interp} (median {np.median(grid):.0f} kbit/s)")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        print(f"{interp}: b percentiles 10/50/90 = " + " / ".join(f"{v:.0f}" for v in np.percentile(grid, [10, 50, 90])))
    fig.colorbar(im, ax=axes, label="b [kbit/s]")
    fig.suptitle("raster field: maps/uplink_5m.csv (21 × 21 samples, 5 m)")
    out = os.path.join(ROOT, "docs", "raster_field.png")
    fig.savefig(out, dpi=72)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
