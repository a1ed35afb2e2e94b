"""The reference controller under wind: coverage, stitchability and minimum distance per mean
wind speed, as the README's wind table.

    python scripts/wind_sweep.py                          # N = 3, seed 0, 0 2 4 6 m/s
    python scripts/wind_sweep.py --speeds 0 0.25 0.5 --drones 6 --seeds 0 1 --gps 0.5
    python scripts/wind_sweep.py --xy-speed-scale 10      # drones 10x faster than the paper's
    python scripts/wind_sweep.py --xy-speed-scale 10 --observer 2   # with the wind observer

The wind blows from the west (``wind.mean_mps = [v, 0]``) with Ornstein–Uhlenbeck gusts of
standard deviation ``--gust-fraction`` · v (τ = ``--gust-tau``) and optional GPS error
(``--gps`` metres horizontal, half of it vertical, τ = 10 s). ``--xy-speed-scale k`` multiplies
the paper's horizontal input bounds (0.7 m/s leader, 1.0 m/s followers) by k, so the NMPC has
the authority to hold against the wind; the planner's pace (``planner.dx_max_m``) is unchanged. ``--observer τ`` turns on the reference
controller's wind observer with feed-forward (``nmpc.wind_observer_tau_s``). Each mission runs inside Rust
(``run_episode``) to 99 % coverage or ``max_cycles``; the table's rows are means over seeds.
"""

from __future__ import annotations

import argparse

from swarmcover import coverage_v0
from swarmcover.reference import ReferencePolicy, run_episode


def wind_config(speed: float, gust_fraction: float, gust_tau_s: float, gps_m: float) -> dict:
    """The ``[wind]`` section of one row."""
    return {
        "mean_mps": [speed, 0.0],
        "gust_sigma_mps": gust_fraction * speed,
        "gust_sigma_z_mps": 0.0,
        "gust_tau_s": gust_tau_s,
        "gps_sigma_m": gps_m,
        "gps_sigma_z_m": 0.5 * gps_m,
        "gps_tau_s": 10.0,
    }


def mission(n: int, seed: int, wind: dict, xy_scale: float, observer_tau_s: float | None) -> dict:
    drones = {"leader_u_max_xy_mps": 0.7 * xy_scale, "follower_u_max_xy_mps": 1.0 * xy_scale}
    env = coverage_v0.parallel_env(n_drones=n, config={"wind": wind, "drones": drones},
                                   nmpc_wind_observer_tau_s=observer_tau_s)
    env.reset(seed=seed)
    return run_episode(env, ReferencePolicy(env), seed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--speeds", type=float, nargs="+", default=[0.0, 2.0, 4.0, 6.0])
    ap.add_argument("--drones", type=int, default=3)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--gust-fraction", type=float, default=0.25)
    ap.add_argument("--gust-tau", type=float, default=3.0)
    ap.add_argument("--gps", type=float, default=0.0)
    ap.add_argument("--xy-speed-scale", type=float, default=1.0)
    ap.add_argument("--observer", type=float, default=None, metavar="TAU_S")
    a = ap.parse_args()
    print(f"N = {a.drones}, seeds {a.seeds}, gusts σ = {a.gust_fraction} · v (τ = {a.gust_tau} s), GPS σ = {a.gps} m, "
          f"horizontal input bounds × {a.xy_speed_scale}, "
          f"wind observer {'off' if a.observer is None else f'τ = {a.observer} s'}")
    print("| mean wind m/s | coverage % | stitchable % | min distance m | t99 s | geofence hits | sim s |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for v in a.speeds:
        runs = [mission(a.drones, s, wind_config(v, a.gust_fraction, a.gust_tau, a.gps), a.xy_speed_scale, a.observer) for s in a.seeds]
        mean = lambda key: sum(r[key] for r in runs) / len(runs)  # noqa: E731
        t99 = [r["time_to_99_s"] for r in runs]
        t99s = f"{sum(t99) / len(t99):.0f}" if all(t is not None for t in t99) else "—"
        print(
            f"| {v:g} | {100 * mean('coverage'):.1f} | {100 * mean('stitchable_fraction'):.1f} | "
            f"{min(r['min_distance_m'] for r in runs):.2f} | {t99s} | {mean('geofence_hits'):.0f} | {mean('sim_time_s'):.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
