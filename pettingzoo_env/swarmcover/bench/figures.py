"""The paper's figures as PNGs (matplotlib, Agg backend, imported lazily): Figs. 4/5
trajectories and covered area, Fig. 6 coverage over time, Fig. 7 altitude tracking error."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from typing import Any

import numpy as np

from .io import file_mode

__all__ = ["plot_trajectories", "plot_coverage", "plot_altitude_error", "figure_runs", "write_figures", "draw_map"]


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | os.PathLike) -> str:
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp.png", dir=directory)
    os.close(fd)
    try:
        os.chmod(tmp, file_mode())
        fig.savefig(tmp, dpi=130, bbox_inches="tight", format="png")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    finally:
        _plt().close(fig)
    return path


def draw_map(ax, geometry: dict[str, Any] | None, z_max_m: float = 15.0) -> None:
    """Draws a map (``env.map_geometry()``) over ``ax`` in metres: the outline (black line),
    holes (blue, hatched: no coverage needed; an island inside a hole is left clear), no-fly
    zones (red, cross-hatched) and buildings shaded grey by height (darker = taller, up to
    ``z_max_m``; taller buildings are no-fly zones). Nothing is drawn for the plain rectangle."""
    if not geometry or geometry.get("plain", False):
        return
    from matplotlib.patches import Polygon

    ax.add_patch(Polygon(geometry["outline"], closed=True, fill=False, ec="black", lw=1.4, zorder=6))
    for k, hole in enumerate(geometry["holes"]):
        depth = sum(_inside(o, hole[0]) for o in geometry["holes"] if o is not hole)
        if depth % 2:  # an island: coverable again, outlined only
            ax.add_patch(Polygon(hole, closed=True, fill=False, ec="#2b6cb0", lw=1.0, zorder=6))
        else:
            ax.add_patch(Polygon(hole, closed=True, fc="#9ec5e8", ec="#2b6cb0", hatch="//", alpha=0.55, lw=1.0,
                                 zorder=5, label="hole (no coverage)" if k == 0 else None))
    first_building, first_zone = True, True
    for zone in geometry["zones"]:
        h = zone["height_m"]
        h = float("inf") if h is None else float(h)  # results.json stores inf as null
        if np.isinf(h):
            ax.add_patch(Polygon(zone["polygon"], closed=True, fc="#c0392b", ec="#7b241c", hatch="xx", alpha=0.6,
                                 lw=1.0, zorder=5, label="no-fly zone" if first_zone else None))
            first_zone = False
        else:
            grey = 0.8 - 0.55 * min(1.0, h / z_max_m)
            ax.add_patch(Polygon(zone["polygon"], closed=True, fc=str(grey), ec="black", alpha=0.75, lw=0.8, zorder=5,
                                 label="building (grey by height)" if first_building else None))
            c = np.mean(np.asarray(zone["polygon"], dtype=np.float64), axis=0)
            ax.text(c[0], c[1], f"{h:.0f} m", ha="center", va="center", fontsize=7, zorder=7,
                    color="white" if grey < 0.5 else "black")
            first_building = False


def _inside(poly, point) -> bool:
    """Even–odd point-in-polygon (the renderer's rule)."""
    from .._render import polygon_mask

    return bool(polygon_mask(poly, np.array([point[0]], float), np.array([point[1]], float))[0])


def _intervals(flags: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index ranges where ``flags`` is true."""
    f = np.concatenate([[False], np.asarray(flags, dtype=bool), [False]])
    d = np.diff(f.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def plot_trajectories(result: dict[str, Any], path: str | os.PathLike, title: str | None = None) -> str:
    """Figs. 4/5: the planner's reference path, the drones' (x, y) trajectories and the covered area.

    Left: as in the paper: covered area (light blue), leader trajectory (blue), followers (grey),
    the reference path (dashed orange) when the policy reports it, start (●) and end (★)
    markers. Right: best video quality per covered cell over the bandwidth field.
    """
    plt = _plt()
    fig, (ax, axq) = plt.subplots(1, 2, figsize=(12.5, 5.6), constrained_layout=True)
    _paths_panel(ax, result)
    _quality_panel(fig, axq, result)
    fig.suptitle(title or f"{result['policy']} policy, N = {result['n_drones']}, seed {result['seed']}")
    return _save(fig, path)


def _area_axes(ax, result: dict[str, Any]) -> tuple[float, float, float, float]:
    """Fixes ``ax`` to the area in metres; returns the image extent."""
    w, h = result["area_m"]
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    return (0.0, w, 0.0, h)


def _paths_panel(ax, result: dict[str, Any]) -> None:
    from matplotlib.colors import ListedColormap

    rec = result["record"]
    pos = rec["positions"]
    extent = _area_axes(ax, result)
    ax.imshow(rec["covered_mask"], origin="lower", extent=extent, cmap=ListedColormap(["white", "#b9dcf5"]), vmin=0,
              vmax=1, interpolation="nearest", alpha=1.0)
    for i in range(pos.shape[1] - 1, -1, -1):
        leader = i == 0
        ax.plot(pos[:, i, 0], pos[:, i, 1], color="#1f5fbf" if leader else "#8a8a8a", lw=1.3 if leader else 0.8,
                alpha=1.0 if leader else 0.8, zorder=3 if leader else 2,
                label="leader" if leader else ("followers" if i == 1 else None))
    ref = rec.get("reference_point")
    if ref is not None:
        ax.plot(ref[:, 0], ref[:, 1], ls="--", color="#f28e2b", lw=1.2, zorder=4, label="reference path")
    flags = rec.get("recovery")
    if flags is not None and flags.any():
        for k, (a, b) in enumerate(_intervals(flags)):
            ax.plot(pos[a:b + 1, 0, 0], pos[a:b + 1, 0, 1], color="#d62728", lw=2.2, zorder=4, solid_capstyle="round",
                    label="leader in Recovery" if k == 0 else None)
    draw_map(ax, rec.get("map"))
    ax.plot(pos[0, 0, 0], pos[0, 0, 1], "o", color="#1f5fbf", ms=8, mec="black", zorder=5, label="start")
    ax.plot(pos[-1, 0, 0], pos[-1, 0, 1], "*", color="#1f5fbf", ms=14, mec="black", zorder=5, label="end")
    ax.plot(pos[0, 1:, 0], pos[0, 1:, 1], "o", color="#8a8a8a", ms=5, mec="black", zorder=5)
    ax.plot(pos[-1, 1:, 0], pos[-1, 1:, 1], "*", color="#8a8a8a", ms=9, mec="black", zorder=5)
    ax.set_ylabel("y [m]")
    m = result["metrics"]
    ax.set_title(f"trajectories and covered area (coverage {100 * m['coverage']:.1f} %, t = {m['sim_time_s']:.0f} s)")
    handles, labels = ax.get_legend_handles_labels()
    order = [labels.index(k) for k in ("leader", "followers", "reference path", "leader in Recovery", "start", "end",
                                       "hole (no coverage)", "no-fly zone", "building (grey by height)")
             if k in labels]
    ax.legend([handles[i] for i in order], [labels[i] for i in order], loc="upper center", bbox_to_anchor=(0.5, -0.09),
              ncol=min(len(order), 6), fontsize=8, frameon=False, handlelength=1.6, columnspacing=1.0)


def _quality_panel(fig, axq, result: dict[str, Any]) -> None:
    rec = result["record"]
    pos = rec["positions"]
    extent = _area_axes(axq, result)
    axq.set_facecolor("#e6e6e6")  # uncovered
    q = np.ma.masked_where(rec["covered_mask"] <= 0, rec["best_quality"])
    im = axq.imshow(q, origin="lower", extent=extent, cmap="viridis", vmin=0, vmax=1, interpolation="nearest")
    axq.plot(pos[:, 0, 0], pos[:, 0, 1], color="white", lw=0.6, alpha=0.7)
    draw_map(axq, rec.get("map"))
    axq.set_title(f"best video quality per covered cell (mean {result['metrics']['mean_quality']:.3f})")
    fig.colorbar(im, ax=axq, shrink=0.85, label="quality q (grey: not covered)")


def _curve(r: dict[str, Any], full: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(time s, covered fraction) of a result, from t = 0: every step if recorded (``full``),
    else the 1 s curve of the JSON."""
    rec = r.get("record")
    if full and rec is not None and rec.get("coverage_curve_full") is not None and len(rec["coverage_curve_full"]):
        y = np.asarray(rec["coverage_curve_full"], dtype=np.float64)
        return np.arange(y.size) * r["dt_s"], y
    y = np.concatenate([[r.get("coverage_start", 0.0)], np.asarray(r["coverage_curve"], dtype=np.float64)])
    return np.arange(y.size) * r["coverage_curve_dt_s"], y


def plot_coverage(results: Sequence[dict[str, Any]], path: str | os.PathLike, title: str | None = None) -> str:
    """Fig. 6: covered percentage of the area over time, one curve per N; one panel per policy
    (shared axes); with several seeds the mean over seeds and a min–max band."""
    plt = _plt()
    policies = list(dict.fromkeys(r["policy"] for r in results))
    ns = sorted({r["n_drones"] for r in results})
    k_pol = len(policies)
    fig, axes = plt.subplots(1, k_pol, figsize=(7.5 if k_pol == 1 else 5.2 * k_pol, 4.6), sharex=True, sharey=True,
                             constrained_layout=True, squeeze=False)
    axes = axes[0]
    cmap = plt.get_cmap("viridis")
    colours = {n: cmap(0.05 + 0.8 * i / max(1, len(ns) - 1)) for i, n in enumerate(ns)}
    groups: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for r in results:
        groups.setdefault((r["policy"], r["n_drones"]), []).append(r)
    t_end = 0.0
    for (policy, n), rs in sorted(groups.items(), key=lambda kv: (policies.index(kv[0][0]), kv[0][1])):
        t_end = max(t_end, _coverage_curve(axes[policies.index(policy)], n, rs, colours[n]))
    for i, (ax, policy) in enumerate(zip(axes, policies)):
        ax.set_xlim(0, t_end if t_end > 0 else 1)
        ax.set_ylim(0, 100)
        ax.axhline(99, color="0.6", lw=0.7, ls=":", zorder=0)
        ax.set_xlabel("time [s]")
        if i == 0:
            ax.set_ylabel("covered area [%]")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=9)
        ax.set_title(f"{policy} policy" if k_pol > 1 else (title or f"coverage over time, {policy} policy"))
    if k_pol > 1:
        fig.suptitle(title or "coverage over time")
    return _save(fig, path)


def _coverage_curve(ax, n: int, rs: list[dict[str, Any]], colour: Any) -> float:
    """Draws one N's coverage curve (several seeds: the mean and the min–max band on the 1 s
    grid, an episode that ended early holding its final coverage); returns its last time."""
    if len(rs) == 1:
        t, y = _curve(rs[0])
        ax.plot(t, 100.0 * y, color=colour, lw=1.6, label=f"N = {n}")
        return float(t[-1])
    curves = [_curve(r, full=False) for r in rs]
    k = max(len(y) for _, y in curves)
    ys = np.array([np.pad(y, (0, k - len(y)), mode="edge") for _, y in curves])
    t = np.arange(k) * rs[0]["coverage_curve_dt_s"]
    ax.fill_between(t, 100.0 * ys.min(axis=0), 100.0 * ys.max(axis=0), color=colour, alpha=0.15, lw=0)
    ax.plot(t, 100.0 * ys.mean(axis=0), color=colour, lw=1.6, label=f"N = {n}, mean of {len(rs)} seeds")
    return float(t[-1])


def plot_altitude_error(result: dict[str, Any], path: str | os.PathLike, title: str | None = None) -> str:
    """Fig. 7: altitude tracking error z_i − H(b_i) over time for every drone (top) and the
    altitudes (bottom); steps in Recovery are shaded when the policy reports its state."""
    rec = result["record"]
    plt = _plt()
    t = rec["t_s"]
    err = rec["positions"][:, :, 2].astype(np.float64) - rec["reference_altitudes_m"].astype(np.float64)
    n = err.shape[1]
    fig, (ax, axz) = plt.subplots(2, 1, figsize=(8.0, 6.2), sharex=True, constrained_layout=True,
                                  gridspec_kw={"height_ratios": [3, 2]})
    cmap = plt.get_cmap("tab10")
    for i in range(n):
        ax.plot(t, err[:, i], color=cmap(i % 10), lw=0.7, alpha=0.65, label=f"drone {i}" + (" (leader)" if i == 0 else ""))
        axz.plot(t, rec["positions"][:, i, 2], color=cmap(i % 10), lw=0.8)
    # The swarm's RMS error over a sliding 10 s window: the trend under the per-cell jumps of H(b).
    win = max(1, int(round(10.0 / result["dt_s"])))
    sq = np.mean(err**2, axis=1)
    csum = np.concatenate([[0.0], np.cumsum(sq)])
    lo = np.maximum(0, np.arange(sq.size) - win + 1)
    rms = np.sqrt((csum[1:] - csum[lo]) / (np.arange(sq.size) - lo + 1))
    ax.plot(t, rms, color="black", lw=1.8, label="swarm RMS (10 s window)")
    ax.axhline(0, color="black", lw=0.6)
    flags = rec.get("recovery")
    if flags is not None and flags.any():
        for k, (a, b) in enumerate(_intervals(flags)):
            for axis in (ax, axz):
                axis.axvspan(t[a], t[min(b, len(t) - 1)], color="#d62728", alpha=0.12, lw=0,
                             label="Recovery" if k == 0 and axis is ax else None)
    after = float(result["metrics"].get("altitude_rmse_after_s") or 20.0)
    ax.axvline(after, color="0.5", lw=0.7, ls=":")
    rmse = result["metrics"].get("altitude_rmse_m")
    ax.set_ylabel("z − H(b) [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8, ncol=3)
    ax.set_title(title or (f"altitude tracking error, {result['policy']} policy, N = {n}"
                           + (f" (RMSE after {after:.0f} s: {rmse:.2f} m)" if rmse is not None else "")))
    axz.set_ylabel("altitude z [m]")
    axz.set_xlabel("time [s]")
    axz.grid(alpha=0.3)
    axz.set_xlim(0, float(t[-1]) if len(t) > 1 else 1)
    return _save(fig, path)


def figure_runs(drones: Sequence[int]) -> tuple[list[int], int | None]:
    """Which N get Figs. 4/5 (trajectories) and Fig. 7 (altitude error).

    Figs. 4/5: N = 3 (else the smallest N run) and N = 10 (else the largest); Fig. 7: N = 6
    (else the middle one).
    """
    ns = sorted(set(int(n) for n in drones))
    if not ns:
        return [], None
    small = 3 if 3 in ns else ns[0]
    large = 10 if 10 in ns else ns[-1]
    traj = sorted({small, large})
    alt = 6 if 6 in ns else ns[len(ns) // 2]
    return traj, alt


def write_figures(results: Sequence[dict[str, Any]], out_dir: str | os.PathLike) -> list[str]:
    """Writes the paper's figures for ``results`` into ``out_dir``; returns the paths written.

    ``fig4_trajectories_N{n}_{policy}.png`` / ``fig5_…`` (smallest / largest N, see
    :func:`figure_runs`), ``fig6_coverage.png`` (every N and policy) and
    ``fig7_altitude_error_N{n}_{policy}.png``. Only the first seed of each scenario is drawn;
    runs without a ``record`` are skipped for Figs. 4, 5 and 7.
    """
    out_dir = os.fspath(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    traj_ns, alt_n = figure_runs([r["n_drones"] for r in results])
    first: dict[tuple[str, int], dict[str, Any]] = {}
    for r in results:
        first.setdefault((r["policy"], r["n_drones"]), r)
    written = []
    if results:
        written.append(plot_coverage(results, os.path.join(out_dir, "fig6_coverage.png")))
    for (policy, n), r in first.items():
        if "record" not in r:
            continue
        if n in traj_ns:
            fig_no = 4 if n == traj_ns[0] else 5
            written.append(plot_trajectories(r, os.path.join(out_dir, f"fig{fig_no}_trajectories_N{n}_{policy}.png")))
        if n == alt_n:
            written.append(plot_altitude_error(r, os.path.join(out_dir, f"fig7_altitude_error_N{n}_{policy}.png")))
    return written
