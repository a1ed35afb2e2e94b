"""How far the compact coverage raster (issue 14) moves the paper scenario's numbers.

Runs the paper scenario's regression cases (N = 3 seed 7 for 3000 steps, N = 10 seed 11 for
2000 steps, the sweeping actions of ``rust/engine/tests/paper_regression.rs`` drawn here with
numpy) on two builds of the engine in one process: ``--before`` (an ``_engine`` .so built from
the commit before the change) and the tree's own engine, and prints the max and mean absolute
difference per step of the coverage fraction, the mean quality and the reward, plus the final
coverage and mean quality of each.

    python benchmarks/quality_storage_error.py --before /tmp/engine_before.so
"""

import argparse
import importlib.machinery
import importlib.util
import json

import numpy as np


def load_engine(path):
    loader = importlib.machinery.ExtensionFileLoader("_engine", path)
    spec = importlib.util.spec_from_file_location("_engine", path, loader=loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


def trace(engine, n, seed, steps):
    cfg = json.loads(engine.World.default_config_json())
    cfg["n_drones"] = n
    w = engine.World(json.dumps(cfg))
    w.reset(seed)
    rng = np.random.default_rng(seed)
    out = []
    for t in range(steps):
        a = np.empty((n, 3), np.float32)
        for k in range(n):
            sx, sy = [(1.0, 0.0), (0.0, -1.0), (-1.0, 0.0), (0.0, 1.0)][(t // 400 + k) % 4]
            a[k] = (sx + rng.uniform(-0.6, 0.6), sy + rng.uniform(-0.6, 0.6), rng.uniform(-1, 1))
        reward, term, trunc = w.step(a)
        info = w.info()
        out.append((info["coverage"], info["mean_quality"], reward))
        if term or trunc:
            break
    return np.array(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--before", required=True, help="path of the reference _engine .so")
    args = ap.parse_args()
    before = load_engine(args.before)
    import swarmcover._engine as after

    print(f"{'case':<14}{'metric':<14}{'max |diff|':>12}{'mean |diff|':>13}{'final before':>14}{'final after':>13}")
    for n, seed, steps in [(3, 7, 3000), (10, 11, 2000)]:
        a, b = trace(before, n, seed, steps), trace(after, n, seed, steps)
        m = min(len(a), len(b))
        for col, name in enumerate(["coverage", "mean_quality", "reward"]):
            d = np.abs(a[:m, col] - b[:m, col])
            print(f"N={n} seed={seed:<4}{name:<14}{d.max():>12.3e}{d.mean():>13.3e}{a[m - 1, col]:>14.6f}{b[m - 1, col]:>13.6f}")
        if col == 2:
            rel = np.abs(a[:m, 2].sum() - b[:m, 2].sum()) / abs(a[:m, 2].sum())
            print(f"{'':<14}{'return (rel)':<14}{rel:>12.3e}")


if __name__ == "__main__":
    main()
