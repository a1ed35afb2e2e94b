"""The union shape's extent against N on the paper scenario (issue 9, item 5: why mission time
hardly falls from N = 6 to N = 10).

For N in 3, 6, 10 (seed 0, steps 1500–6000 outside the turning phase) prints the medians of the
union shape's width along x and height V along y (the pass spacing follows V in Algorithm 1)
and of the spread of the drones' y positions.

    python benchmarks/formation_shape.py
"""

from __future__ import annotations

import numpy as np

from swarmcover._engine import ReferenceController, World
from swarmcover.config import resolve_config


def shape(n: int, steps: int = 6000, skip: int = 1500) -> tuple[float, float, float]:
    w = World(resolve_config(n_drones=n))
    c = ReferenceController(w)
    w.reset(0)
    ws, hs, ys = [], [], []
    for t in range(steps):
        c.step(w)
        if t > skip and not c.stats()["turning"]:
            f = w.footprints  # (N, 4): x0, y0, x1, y1
            ws.append(f[:, 2].max() - f[:, 0].min())
            hs.append(f[:, 3].max() - f[:, 1].min())
            ys.append(np.ptp(w.states[:, 1]))
    return float(np.median(ws)), float(np.median(hs)), float(np.median(ys))


if __name__ == "__main__":
    for n in (3, 6, 10):
        wx, vy, sy = shape(n)
        print(f"N = {n:2d}: union width {wx:.1f} m, height V {vy:.1f} m, spread of drone y {sy:.1f} m")
