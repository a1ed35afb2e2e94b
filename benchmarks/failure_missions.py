"""The reference controller surviving drone failures (issue 10, item 1): whole missions on the
paper's 100 m × 100 m area, N = 6, seed 0, inside Rust (``run_episode``).

    python benchmarks/failure_missions.py            # no failure, a follower at 300 s, the leader at 300 s
    python benchmarks/failure_missions.py --seed 1
    python benchmarks/failure_missions.py --figure docs/failures_coverage.png   # the README's figure

Goal: ≥ 99 % coverage with one follower failing at t = 300 s and, separately, the leader failing
at t = 300 s. Prints coverage, T99, unsafe steps, drones lost and the controller's figures.
"""

from __future__ import annotations

import argparse

from swarmcover import coverage_v0
from swarmcover.reference import ReferencePolicy, run_episode

CASES = {
    "none": [],
    "follower@300s": [{"agent": 3, "time_s": 300.0}],
    "leader@300s": [{"agent": 0, "time_s": 300.0}],
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n", type=int, default=6)
    ap.add_argument("--figure", help="save the coverage curves to this PNG")
    args = ap.parse_args()
    curves = {}
    for name, schedule in CASES.items():
        cfg = {"failures": {"schedule": schedule}} if schedule else None
        env = coverage_v0.parallel_env(n_drones=args.n, config=cfg)
        env.reset(seed=args.seed)
        m = run_episode(env, ReferencePolicy(env), args.seed)
        c = m["controller"]
        ok = "met" if m["coverage"] >= 0.99 else "MISSED"
        print(
            f"{name:14s} N={args.n}: coverage {m['coverage']:.4f} ({ok}), T99 {m['time_to_99_s']:.1f} s, "
            f"steps {m['steps']}, unsafe steps {m['unsafe_steps']}, min distance {m['min_distance_m']:.3f} m, "
            f"drones lost {m.get('drones_lost', 0):.0f}, hard-slack solves {c['slack_active']}, wall {m['wall_s']:.1f} s"
        )
        curves[name] = env.metrics()["coverage_curve"]
    if args.figure:
        plot(curves, env.config["dt_s"], args.figure, args.n, args.seed)


def plot(curves: dict, dt_s: float, path: str, n: int, seed: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.6), dpi=110)
    for name, curve in curves.items():
        ax.plot([dt_s * (k + 1) for k in range(len(curve))], [100 * c for c in curve], label=name)
    ax.axvline(300, color="grey", lw=0.8, ls=":")
    ax.axhline(99, color="grey", lw=0.8, ls="--")
    ax.set(xlabel="time (s)", ylabel="coverage (%)", title=f"reference controller, paper area, N = {n}, seed {seed}: a drone fails at 300 s")
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    print("wrote", path)


if __name__ == "__main__":
    main()
