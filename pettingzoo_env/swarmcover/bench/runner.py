"""Playing episodes: :func:`run_episode` (one episode → a result dict) and :func:`run_suite`
(every policy × N × seed, serially or on a process pool)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from ..coverage_v0 import CoverageEnv
from .io import jsonable
from .policies import make_policy, policy_label
from .progress import ProgressBar
from .stats import episode_figures, recovery_flag, reference_point, stats_of

__all__ = ["PAPER_DRONES", "CURVE_DT_S", "run_episode", "run_suite"]

#: The swarm sizes of the paper's simulations (§IV).
PAPER_DRONES: tuple[int, ...] = (3, 4, 6, 8, 10)

#: Coverage curves in the JSON file are stored at this resolution (seconds).
CURVE_DT_S = 1.0


def run_episode(
    env_kwargs: Mapping[str, Any],
    policy_name: str | Callable[..., Any],
    seed: int,
    record: bool = False,
    progress: Callable[[int], None] | None = None,
    progress_every: int = 200,
) -> dict[str, Any]:
    """Plays one episode of ``parallel_env(**env_kwargs)`` with a policy; returns its result.

    The result dict (JSON-safe except ``"record"``):

    * ``policy``, ``n_drones``, ``seed``, ``max_cycles``, ``dt_s``, ``area_m``;
    * ``metrics``: ``env.metrics()`` (SPEC §4) without the per-step curve;
    * ``coverage_start``: covered fraction after reset (the initial footprints);
    * ``coverage_curve``: covered fraction every :data:`CURVE_DT_S` seconds (last point = end);
    * ``wall_time_s``, ``sim_s_per_wall_s``, ``steps_per_s``;
    * ``policy_stats``: the policy's ``stats`` at the end (if any), and from them
      ``recovery_share`` and ``solver_fallbacks`` (``None`` when the policy does not report
      them), ``min_follower_distance_m`` (the pairs constraint (5) protects) and
      ``p_in_band_fraction`` (share of planner steps with L_p ≤ p ≤ H_p) when reported;
    * ``record`` (only with ``record=True``): numpy arrays for the figures: ``t_s`` (T+1,),
      ``positions`` (T+1, N, 3), ``reference_altitudes_m`` (T+1, N), ``reference_point``
      (T+1, 2) or ``None``, ``recovery`` (T+1,) bool or ``None``, ``coverage_curve_full``
      (T+1,), and at the end: ``quality_image`` (uint8, row 0 north), ``covered_mask`` and
      ``best_quality`` (block-averaged raster, ~600 px, row 0 at y = 0), ``footprints`` (N, 4)
      and ``bandwidth_grid`` (kbit/s on a ~100-cell grid).

    ``progress(k)`` is called with the number of steps done since the last call.
    """
    kwargs = dict(env_kwargs)
    kwargs.pop("render_mode", None)
    env = CoverageEnv(**kwargs)
    try:
        return _play(env, policy_name, int(seed), record, progress, max(1, int(progress_every)))
    finally:
        env.close()


def _play(env: CoverageEnv, policy_name, seed: int, record: bool, progress, progress_every: int) -> dict[str, Any]:
    observations, _ = env.reset(seed=seed)
    policy = make_policy(policy_name, env, seed=seed)
    recorder = _Recorder(env, policy) if record else None
    coverage0 = float(env.engine.coverage)
    steps, wall = _loop(env, policy, observations, recorder, progress, progress_every)
    metrics = env.metrics()
    curve = metrics.pop("coverage_curve", [])
    result = _result(env, policy_label(policy_name), seed, metrics, curve, coverage0, steps, wall, stats_of(policy))
    if recorder is not None:
        result["record"] = recorder.arrays(coverage0, curve)
    return result


def _loop(env: CoverageEnv, policy: Any, observations, recorder, progress, every: int) -> tuple[int, float]:
    """Steps ``env`` to the end of the episode; returns (steps, wall seconds).

    ``progress`` gets the step count in batches of ``every`` so a worker process does not
    flood its queue.
    """
    steps = pending = 0
    t0 = time.perf_counter()
    while env.agents:
        observations, _, _, _, _ = env.step(policy.act(observations))
        if len(observations) != len(env.agents):
            # A drone that left the mission this step gets its final observation; it acts no more.
            observations = {a: observations[a] for a in env.agents}
        steps += 1
        if recorder is not None:
            recorder.snapshot()
        if progress is not None:
            pending += 1
            if pending >= every:
                progress(pending)
                pending = 0
    wall = time.perf_counter() - t0
    if progress is not None and pending:
        progress(pending)
    return steps, wall


def _result(env: CoverageEnv, label: str, seed: int, metrics: dict[str, Any], curve: Sequence[float], coverage0: float,
            steps: int, wall: float, stats: dict[str, Any] | None) -> dict[str, Any]:
    """The JSON-safe result dict of :func:`run_episode` (without ``record``)."""
    engine = env.engine
    dt_s = float(env.config["dt_s"])
    sim_time = float(metrics.get("sim_time_s", steps * dt_s))
    width_m, height_m = engine.area_size_m
    return {
        "policy": label,
        "n_drones": engine.n_drones,
        "seed": seed,
        "max_cycles": int(env.max_cycles),
        "dt_s": dt_s,
        "area_m": [float(width_m), float(height_m)],
        "metrics": jsonable(metrics),
        "coverage_curve_dt_s": max(1, int(round(CURVE_DT_S / dt_s))) * dt_s,
        "coverage_start": coverage0,
        "coverage_curve": _downsample_curve(curve, dt_s),
        "wall_time_s": wall,
        "sim_s_per_wall_s": sim_time / wall if wall > 0 else None,
        "steps_per_s": steps / wall if wall > 0 else None,
        **jsonable(episode_figures(stats, steps)),
        "policy_stats": jsonable(stats, max_len=64) if stats is not None else None,
    }


def _downsample_curve(curve: Sequence[float], dt_s: float, every_s: float = CURVE_DT_S) -> list[float]:
    stride = max(1, int(round(every_s / dt_s)))
    arr = np.asarray(curve, dtype=np.float64)
    if arr.size == 0:
        return []
    idx = np.arange(stride - 1, arr.size, stride)
    if idx.size == 0 or idx[-1] != arr.size - 1:
        idx = np.append(idx, arr.size - 1)
    return [round(float(v), 6) for v in arr[idx]]


class _Recorder:
    """Per-step snapshots for the figures: positions, reference altitudes and, from the policy's
    stats, the planner's reference point and the Recovery flag; the rasters at the end."""

    def __init__(self, env: CoverageEnv, policy: Any):
        self.engine = env.engine
        self.dt_s = float(env.config["dt_s"])
        self.policy = policy
        self.has_stats = getattr(policy, "stats", None) is not None
        self.positions: list[np.ndarray] = []
        self.z_ref: list[np.ndarray] = []
        self.ref_points: list[np.ndarray | None] = []
        self.recovery: list[bool | None] = []
        self.snapshot()

    def snapshot(self) -> None:
        self.positions.append(np.asarray(self.engine.states, dtype=np.float32).copy())
        self.z_ref.append(np.asarray(self.engine.reference_altitudes_m, dtype=np.float32).copy())
        if self.has_stats:
            st = stats_of(self.policy)
            self.ref_points.append(reference_point(st))
            self.recovery.append(recovery_flag(st))

    def _reference_path(self) -> np.ndarray | None:
        pts = self.ref_points
        if len(pts) > 1 and all(p is not None for p in pts[1:]):
            # pts[k] is X̄ as planned by the k-th act; before the first act it is not set yet
            # (or a placeholder), so the path starts at the first plan.
            return np.array([pts[1], *pts[1:]], dtype=np.float32)
        return None

    def arrays(self, coverage0: float, curve: Sequence[float]) -> dict[str, Any]:
        engine = self.engine
        width_m, height_m = engine.area_size_m
        ratio = height_m / width_m if width_m > 0 else 1.0
        side_px = 600
        w_px, h_px = (side_px, max(1, int(round(side_px * ratio)))) if ratio <= 1 else (max(1, int(round(side_px / ratio))), side_px)
        best = np.asarray(engine.best_quality(), dtype=np.float32)
        flags = None
        if self.recovery and all(f is not None for f in self.recovery):
            flags = np.array(self.recovery, dtype=bool)
        return {
            "t_s": np.arange(len(self.positions), dtype=np.float64) * self.dt_s,
            "positions": np.stack(self.positions),
            "reference_altitudes_m": np.stack(self.z_ref),
            "reference_point": self._reference_path(),
            "recovery": flags,
            "coverage_curve_full": np.concatenate([[coverage0], np.asarray(curve, dtype=np.float32)]),
            "quality_image": np.asarray(engine.quality_image(w_px, h_px)),
            "covered_mask": _block_mean(best > 0, h_px, w_px),
            "best_quality": _block_mean(best, h_px, w_px, mask=best > 0),
            "footprints": np.asarray(engine.footprints, dtype=np.float64).copy(),
            "map": engine.map_geometry(),  # outline, holes, zones (heights with inf) for the figures
            "bandwidth_grid": np.asarray(engine.bandwidth_grid(100, max(1, int(round(100 * ratio)))), dtype=np.float64),
        }


def _block_mean(a: np.ndarray, h_px: int, w_px: int, mask: np.ndarray | None = None) -> np.ndarray:
    """Downsamples a (ny, nx) raster (row 0 at y = 0) to about (h_px, w_px) by block averaging.

    With ``mask``, averages only the masked cells (0 where a block has none).
    """
    ny, nx = a.shape
    fy = max(1, ny // h_px)
    fx = max(1, nx // w_px)
    ny2, nx2 = (ny // fy) * fy, (nx // fx) * fx
    v = a[:ny2, :nx2].astype(np.float32)
    if mask is None:
        return v.reshape(ny2 // fy, fy, nx2 // fx, fx).mean(axis=(1, 3))
    m = mask[:ny2, :nx2].astype(np.float32)
    num = (v * m).reshape(ny2 // fy, fy, nx2 // fx, fx).sum(axis=(1, 3))
    den = m.reshape(ny2 // fy, fy, nx2 // fx, fx).sum(axis=(1, 3))
    return np.where(den > 0, num / np.maximum(den, 1), 0.0)


def run_suite(
    drones: Iterable[int] = PAPER_DRONES,
    policies: Iterable[str | Callable[..., Any]] = ("reference",),
    seeds: Iterable[int] = (0,),
    config: Any = None,
    max_cycles: int | None = None,
    record: bool | Callable[[str, int, int], bool] = False,
    progress: bool = True,
    env_overrides: Mapping[str, Any] | None = None,
    on_result: Callable[[dict[str, Any]], None] | None = None,
    jobs: int = 1,
    ray: str | None = None,
) -> list[dict[str, Any]]:
    """Runs every (policy, N, seed) episode; returns the results of :func:`run_episode` in
    (policy, N, seed) order.

    ``record`` may be a predicate ``record(policy_label, n_drones, seed)`` so only the runs a
    figure needs keep their trajectories. ``progress`` shows a tqdm bar over simulation steps (a
    plain counter on stderr without tqdm). ``on_result`` is called after each run (in completion
    order when ``jobs > 1``). ``jobs > 1`` runs episodes in that many worker processes; the
    results are identical to a serial run (each episode is seeded on its own). Policies given as
    callables must then be picklable (module-level). ``ray`` (``"auto"`` or ``HOST:PORT``) runs
    every episode as a task on that Ray cluster instead (:mod:`swarmcover.distributed`), with the
    same results.
    """
    drones = [int(n) for n in drones]
    seeds = [int(s) for s in seeds]
    overrides = dict(env_overrides or {})
    horizons = {n: _horizon(n, config, max_cycles, overrides) for n in drones}
    specs = []
    for p in policies:
        label = policy_label(p)
        for n in drones:
            for s in seeds:
                keep = record(label, n, s) if callable(record) else bool(record)
                env_kwargs = {"n_drones": n, "config": config, "max_cycles": max_cycles, **overrides}
                specs.append((env_kwargs, p, s, keep, label))
    bar = ProgressBar(sum(horizons[spec[0]["n_drones"]] for spec in specs), enabled=progress)
    try:
        if ray is not None:
            return _run_ray(specs, horizons, bar, on_result, ray)
        if jobs > 1 and len(specs) > 1:
            from .pool import run_parallel

            return run_parallel(specs, horizons, bar, on_result, min(int(jobs), len(specs)))
        return _run_serial(specs, horizons, bar, on_result)
    finally:
        bar.close()


def _horizon(n: int, config: Any, max_cycles: int | None, overrides: Mapping[str, Any]) -> int:
    """The episode length cap of the N-drone scenario (for the progress total)."""
    probe = CoverageEnv(n_drones=n, config=config, max_cycles=max_cycles, **overrides)
    try:
        return int(probe.max_cycles)
    finally:
        probe.close()


def _run_serial(specs, horizons, bar: ProgressBar, on_result) -> list[dict[str, Any]]:
    results: list[dict[str, Any]] = []
    for env_kwargs, p, s, keep, label in specs:
        bar.describe(f"{label} N={env_kwargs['n_drones']} seed={s}")
        res = run_episode(env_kwargs, p, s, record=keep, progress=bar.update)
        # An episode that ends early (coverage target reached) skips its remaining steps.
        bar.update(horizons[env_kwargs["n_drones"]] - res["metrics"]["steps"])
        results.append(res)
        if on_result is not None:
            on_result(res)
    return results


def _run_ray(specs, horizons, bar: ProgressBar, on_result, address: str) -> list[dict[str, Any]]:
    """Runs ``specs`` as Ray tasks; results in spec order, ``on_result`` in completion order."""
    from ..distributed import map_unordered

    results: list[dict[str, Any] | None] = [None] * len(specs)
    bar.describe(f"{len(specs)} runs as Ray tasks")

    def finished(i: int, res: dict[str, Any]) -> None:
        results[i] = res
        bar.update(horizons[specs[i][0]["n_drones"]])
        if on_result is not None:
            on_result(res)

    map_unordered(address, _ray_episode, [((env_kwargs, p, s, keep), p) for env_kwargs, p, s, keep, _ in specs], finished)
    return [r for r in results if r is not None]


def _ray_episode(env_kwargs: dict[str, Any], policy: Any, seed: int, keep: bool, payload: Any) -> dict[str, Any]:
    """:func:`run_episode` in a Ray worker; a learned model's factory gets its shipped payload."""
    if payload is not None:
        policy = policy.shipped(payload)
    return run_episode(env_kwargs, policy, seed, record=keep)
