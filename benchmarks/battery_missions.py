"""The reference controller under batteries (issue 10, item 1, `[battery]`): whole missions on the
paper's 100 m × 100 m area with six drones flying and six spares, batteries that last 900 s of
hover (42.12 Wh at Zeng et al.'s 168.5 W), a 1500 s mission (max_cycles 15000 at T_s = 0.1 s),
inside Rust (``run_episode``). The shipped ``battery`` scenario.

    python benchmarks/battery_missions.py                 # seed 0
    python benchmarks/battery_missions.py --seed 1
    python benchmarks/battery_missions.py --figure docs/battery_coverage.png   # the README's figure

Goal: ≥ 99 % coverage by 1500 s with zero drones lost. Prints coverage, T99, unsafe steps, min
distance, returns home, drones lost, spares launched and the energy used.
"""

from __future__ import annotations

import argparse

from swarmcover import coverage_v0
from swarmcover.reference import ReferencePolicy, run_episode


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--figure", help="save the coverage curve and the drones flying to this PNG")
    args = ap.parse_args()
    env = coverage_v0.parallel_env(scenario="battery")
    env.reset(seed=args.seed)
    m = run_episode(env, ReferencePolicy(env), args.seed)
    ok = "met" if m["coverage"] >= 0.99 else "MISSED"
    t99 = m["time_to_99_s"]
    print(
        f"battery seed {args.seed}: coverage {m['coverage']:.4f} ({ok}), T99 {t99 if t99 is None else round(t99, 1)} s, "
        f"steps {m['steps']}, unsafe steps {m['unsafe_steps']}, min distance {m['min_distance_m']:.3f} m, "
        f"returns home {m['returns_home']:.0f}, drones lost {m['drones_lost']:.0f}, spares launched {m['spares_launched']:.0f}, "
        f"energy used {m['energy_used_wh']:.1f} Wh, wall {m['wall_s']:.1f} s"
    )
    if args.figure:
        plot(env.metrics()["coverage_curve"], env.config["dt_s"], args.figure, args.seed)


def plot(curve: list, dt_s: float, path: str, seed: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.6), dpi=110)
    ax.plot([dt_s * (k + 1) for k in range(len(curve))], [100 * c for c in curve], label="coverage")
    ax.axhline(99, color="grey", lw=0.8, ls="--")
    ax.axvline(900, color="grey", lw=0.8, ls=":", label="900 s battery")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("covered (%)")
    ax.set_title(f"6 drones + 6 spares, 900 s batteries, paper area, seed {seed}")
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path)


if __name__ == "__main__":
    main()
