"""The benchmark runner behind ``swarmcover bench``, reusable from scripts and evaluators.

Building blocks, smallest first:

* :func:`make_policy` turns a name (``"reference"``, ``"blind"``, ``"random"``, anything added
  with :func:`register_policy`) or a factory callable into a policy object with
  ``act(observations) -> {agent: action}`` and, optionally, ``stats`` (a mapping of figures such
  as the share of steps in Recovery and the solver fallback count).
* :func:`run_episode` plays one episode and returns a result dict: the SPEC §4 metrics of
  ``env.metrics()``, wall time, simulated seconds per wall second, the policy's stats, and
  (``record=True``) the trajectories needed for the paper's figures.
* :func:`run_suite` runs every (policy, N, seed) combination with a progress bar.
* :func:`format_table`, :func:`summarise`, :func:`results_document`, :func:`write_json_atomic`
  and the figure functions :func:`plot_trajectories` (Figs. 4/5), :func:`plot_coverage`
  (Fig. 6) and :func:`plot_altitude_error` (Fig. 7) turn results into the benchmark table, the
  JSON file and the PNGs.

Everything is deterministic given the seeds: the episode seed fixes the bandwidth field and the
engine, and the random policy draws from a generator seeded with the same value.
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from .coverage_v0 import CoverageEnv

__all__ = [
    "PAPER_DRONES",
    "POLICIES",
    "RandomPolicy",
    "register_policy",
    "make_policy",
    "run_episode",
    "run_suite",
    "summarise",
    "format_table",
    "results_document",
    "write_json_atomic",
    "plot_trajectories",
    "plot_coverage",
    "plot_altitude_error",
    "write_figures",
]

#: The swarm sizes of the paper's simulations (§IV).
PAPER_DRONES: tuple[int, ...] = (3, 4, 6, 8, 10)

#: Coverage curves in the JSON file are stored at this resolution (seconds).
CURVE_DT_S = 1.0


# --------------------------------------------------------------------------------------------
# Policies
# --------------------------------------------------------------------------------------------


class RandomPolicy:
    """A seeded random baseline: every drone keeps a random velocity for a random while.

    I.i.d. uniform actions every 0.1 s step average out to almost no motion (a random walk with
    0.1 m steps), which says nothing about the environment. This baseline instead draws, per
    drone, a uniformly random normalised velocity in [−1, 1]³ and holds it for a duration drawn
    uniformly from ``[hold_min_steps, hold_max_steps]`` steps (default 2–20 s), then draws again
    — a "random waypoint"-like wander that is bandwidth-blind and formation-blind.

    Deterministic: ``seed`` fixes the whole action sequence.
    """

    def __init__(self, env: CoverageEnv, seed: int | None = None, hold_min_steps: int = 20, hold_max_steps: int = 200):
        if not 1 <= hold_min_steps <= hold_max_steps:
            raise ValueError(f"need 1 <= hold_min_steps <= hold_max_steps, got {hold_min_steps}, {hold_max_steps}")
        self.agents = list(env.possible_agents)
        self.hold_min_steps = int(hold_min_steps)
        self.hold_max_steps = int(hold_max_steps)
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)
        n = len(self.agents)
        self._action = np.zeros((n, 3), dtype=np.float32)
        self._left = np.zeros(n, dtype=np.int64)
        self._redraws = 0

    def act(self, observations: Mapping[str, Any]) -> dict[str, np.ndarray]:
        due = np.flatnonzero(self._left <= 0)
        if due.size:
            self._action[due] = self.rng.uniform(-1.0, 1.0, (due.size, 3)).astype(np.float32)
            self._left[due] = self.rng.integers(self.hold_min_steps, self.hold_max_steps + 1, due.size)
            self._redraws += int(due.size)
        self._left -= 1
        return {a: self._action[i].copy() for i, a in enumerate(self.agents) if a in observations}

    @property
    def stats(self) -> dict[str, Any]:
        return {"redraws": self._redraws}


def _reference_factory(variant: str) -> Callable[..., Any]:
    def factory(env: CoverageEnv, seed: int | None = None) -> Any:
        try:
            from .reference import ReferencePolicy
        except ImportError as e:
            raise RuntimeError(
                f"policy {variant!r} needs swarmcover.ReferencePolicy, which this build does not provide ({e})"
            ) from e
        return ReferencePolicy(env, variant=variant)

    factory.__doc__ = f"swarmcover.ReferencePolicy(env, variant={variant!r})"
    return factory


#: Policy factories by name: ``factory(env, seed) -> policy``.
POLICIES: dict[str, Callable[..., Any]] = {
    "reference": _reference_factory("reference"),
    "blind": _reference_factory("blind"),
    "random": lambda env, seed=None: RandomPolicy(env, seed=seed),
}


def register_policy(name: str, factory: Callable[..., Any]) -> None:
    """Makes ``factory(env, seed) -> policy`` available to :func:`make_policy` as ``name``."""
    if not name or "," in name:
        raise ValueError(f"policy name must be non-empty and contain no comma, got {name!r}")
    POLICIES[name] = factory


def make_policy(name: str | Callable[..., Any], env: CoverageEnv, seed: int | None = None) -> Any:
    """A policy for ``env``: a registered name or a factory ``f(env, seed)`` / ``f(env)``.

    ``"reference"`` and ``"blind"`` are ``swarmcover.ReferencePolicy(env, variant=name)``;
    ``"random"`` is :class:`RandomPolicy` seeded with ``seed``. The result must have
    ``act(observations)``.
    """
    if isinstance(name, str):
        try:
            factory = POLICIES[name]
        except KeyError:
            raise ValueError(f"unknown policy {name!r}; known: {', '.join(sorted(POLICIES))}") from None
    elif callable(name):
        factory = name
    else:
        raise TypeError(f"policy must be a name or a callable, got {type(name).__name__}")
    try:
        policy = factory(env, seed)
    except TypeError:
        if isinstance(name, str):
            raise
        policy = factory(env)
    if not callable(getattr(policy, "act", None)):
        raise TypeError(f"policy {policy_label(name)!r} has no act(observations) method")
    return policy


def policy_label(name: str | Callable[..., Any]) -> str:
    """The name a policy is reported under."""
    if isinstance(name, str):
        return name
    return getattr(name, "__name__", type(name).__name__)


# --------------------------------------------------------------------------------------------
# Policy stats
# --------------------------------------------------------------------------------------------


def _jsonable(value: Any, max_len: int | None = None, _depth: int = 0) -> Any:
    """A JSON-safe copy of ``value``: numpy → Python, non-finite floats → None.

    With ``max_len`` (used for policy stats), sequences longer than that become None, so a
    policy exposing big arrays does not bloat the results file; nesting deeper than 16 levels
    becomes None.
    """
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, str) or value is None:
        return value
    if _depth > 16:
        return None
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v, max_len, _depth + 1) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        if max_len is not None and value.size > max_len:
            return None
        return _jsonable(value.tolist(), max_len, _depth + 1)
    if isinstance(value, (list, tuple)):
        if max_len is not None and len(value) > max_len:
            return None
        return [_jsonable(v, max_len, _depth + 1) for v in value]
    return str(value)


def _stats_of(policy: Any) -> dict[str, Any] | None:
    stats = getattr(policy, "stats", None)
    if callable(stats):
        stats = stats()
    if stats is None:
        return None
    if not isinstance(stats, Mapping):
        try:
            stats = dict(stats)
        except (TypeError, ValueError):
            stats = {k: getattr(stats, k) for k in dir(stats) if not k.startswith("_") and not callable(getattr(stats, k))}
    return dict(stats)


def _first(stats: Mapping[str, Any], *keys: str) -> Any:
    for k in keys:
        if k in stats and stats[k] is not None:
            return stats[k]
    return None


def _reference_point(stats: Mapping[str, Any] | None) -> np.ndarray | None:
    """The planner's current reference point X̄ (x, y[, z]) if the policy's stats expose one."""
    if not stats:
        return None
    ref = _first(stats, "reference_xy", "reference_point", "planner_reference", "x_bar")
    if ref is None:
        return None
    arr = np.asarray(ref, dtype=np.float64).ravel()
    if arr.size < 2 or not np.isfinite(arr[:2]).all():
        return None
    return arr[:2]


# --------------------------------------------------------------------------------------------
# Episodes
# --------------------------------------------------------------------------------------------


def _downsample_curve(curve: Sequence[float], dt_s: float, every_s: float = CURVE_DT_S) -> list[float]:
    stride = max(1, int(round(every_s / dt_s)))
    arr = np.asarray(curve, dtype=np.float64)
    if arr.size == 0:
        return []
    idx = np.arange(stride - 1, arr.size, stride)
    if idx.size == 0 or idx[-1] != arr.size - 1:
        idx = np.append(idx, arr.size - 1)
    return [round(float(v), 6) for v in arr[idx]]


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
      them);
    * ``record`` (only with ``record=True``): numpy arrays for the figures: ``t_s`` (T+1,),
      ``positions`` (T+1, N, 3), ``reference_altitudes_m`` (T+1, N), ``reference_point``
      (T+1, 2) or ``None``, ``recovery`` (T+1,) bool or ``None``, ``quality_image`` (uint8, row 0 north), ``covered_fraction_image``
      and the footprints at the end.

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
    engine = env.engine
    n = engine.n_drones
    dt_s = float(env.config["dt_s"])
    max_cycles = int(env.max_cycles)

    positions: list[np.ndarray] = []
    z_ref: list[np.ndarray] = []
    ref_points: list[np.ndarray | None] = []
    recovery: list[bool | None] = []
    has_stats = getattr(policy, "stats", None) is not None

    def snapshot() -> None:
        positions.append(np.asarray(engine.states, dtype=np.float32).copy())
        z_ref.append(np.asarray(engine.reference_altitudes_m, dtype=np.float32).copy())
        if has_stats:
            st = _stats_of(policy)
            ref_points.append(_reference_point(st))
            flag = _first(st, "recovery", "in_recovery") if st else None
            if flag is None and st and isinstance(st.get("state"), str):
                flag = st["state"].lower().startswith("rec")
            recovery.append(None if flag is None else bool(flag))

    coverage0 = float(engine.coverage)
    if record:
        snapshot()
    steps = 0
    pending = 0
    t0 = time.perf_counter()
    while env.agents:
        actions = policy.act(observations)
        observations, _, _, _, _ = env.step(actions)
        steps += 1
        if record:
            snapshot()
        if progress is not None:
            pending += 1
            if pending >= progress_every:
                progress(pending)
                pending = 0
    wall = time.perf_counter() - t0
    if progress is not None and pending:
        progress(pending)

    metrics = env.metrics()
    curve = metrics.pop("coverage_curve", [])
    stats = _stats_of(policy)
    recovery_share = solver_fallbacks = None
    if stats:
        recovery_share = _first(stats, "recovery_share", "recovery_fraction", "share_recovery")
        if recovery_share is None:
            rec_steps = _first(stats, "recovery_steps", "steps_in_recovery")
            total = _first(stats, "steps", "total_steps") or steps
            if rec_steps is not None and total:
                recovery_share = float(rec_steps) / float(total)
        solver_fallbacks = _first(stats, "fallbacks", "solver_fallbacks", "fallback_count", "n_fallbacks")
    sim_time = float(metrics.get("sim_time_s", steps * dt_s))
    width_m, height_m = engine.area_size_m
    result: dict[str, Any] = {
        "policy": policy_label(policy_name),
        "n_drones": n,
        "seed": seed,
        "max_cycles": max_cycles,
        "dt_s": dt_s,
        "area_m": [float(width_m), float(height_m)],
        "metrics": _jsonable(metrics),
        "coverage_curve_dt_s": max(1, int(round(CURVE_DT_S / dt_s))) * dt_s,
        "coverage_start": coverage0,
        "coverage_curve": _downsample_curve(curve, dt_s),
        "wall_time_s": wall,
        "sim_s_per_wall_s": sim_time / wall if wall > 0 else None,
        "steps_per_s": steps / wall if wall > 0 else None,
        "recovery_share": _jsonable(recovery_share),
        "solver_fallbacks": _jsonable(solver_fallbacks),
        "policy_stats": _jsonable(stats, max_len=64) if stats is not None else None,
    }
    if record:
        pts = None
        if len(ref_points) > 1 and all(p is not None for p in ref_points[1:]):
            # ref_points[k] is X̄ planned after step k (for step k + 1); the first, before any
            # step, may be unset.
            pts = np.array([p if p is not None else ref_points[1] for p in ref_points], dtype=np.float32)
        rec_flags = None
        if recovery and all(f is not None for f in recovery):
            rec_flags = np.array(recovery, dtype=bool)
        full = np.asarray(curve, dtype=np.float32)
        side_px = 600
        ratio = height_m / width_m if width_m > 0 else 1.0
        w_px, h_px = (side_px, max(1, int(round(side_px * ratio)))) if ratio <= 1 else (max(1, int(round(side_px / ratio))), side_px)
        best = np.asarray(engine.best_quality(), dtype=np.float32)
        result["record"] = {
            "t_s": np.arange(len(positions), dtype=np.float64) * dt_s,
            "positions": np.stack(positions),
            "reference_altitudes_m": np.stack(z_ref),
            "reference_point": pts,
            "recovery": rec_flags,
            "coverage_curve_full": np.concatenate([[coverage0], full]),
            "quality_image": np.asarray(engine.quality_image(w_px, h_px)),
            "covered_mask": _block_mean(best > 0, h_px, w_px),
            "best_quality": _block_mean(best, h_px, w_px, mask=best > 0),
            "footprints": np.asarray(engine.footprints, dtype=np.float64).copy(),
            "bandwidth_grid": np.asarray(engine.bandwidth_grid(100, max(1, int(round(100 * ratio)))), dtype=np.float64),
        }
    return result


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
) -> list[dict[str, Any]]:
    """Runs every (policy, N, seed) episode; returns the results of :func:`run_episode` in
    (policy, N, seed) order.

    ``record`` may be a predicate ``record(policy_label, n_drones, seed)`` so only the runs a
    figure needs keep their trajectories. ``progress`` shows a tqdm bar over simulation steps (a
    plain counter on stderr without tqdm). ``on_result`` is called after each run (in completion
    order when ``jobs > 1``). ``jobs > 1`` runs episodes in that many worker processes; the
    results are identical to a serial run (each episode is seeded on its own). Policies given as
    callables must then be picklable (module-level).
    """
    drones = [int(n) for n in drones]
    policies = list(policies)
    seeds = [int(s) for s in seeds]
    overrides = dict(env_overrides or {})
    todo = [(p, n, s) for p in policies for n in drones for s in seeds]
    horizons = {}
    for n in drones:
        probe = CoverageEnv(n_drones=n, config=config, max_cycles=max_cycles, **overrides)
        horizons[n] = probe.max_cycles
        probe.close()
    total = sum(horizons[n] for _, n, _ in todo)
    specs = []
    for p, n, s in todo:
        label = policy_label(p)
        keep = record(label, n, s) if callable(record) else bool(record)
        env_kwargs = {"n_drones": n, "config": config, "max_cycles": max_cycles, **overrides}
        specs.append((env_kwargs, p, s, keep, label))
    bar = _ProgressBar(total, enabled=progress)
    try:
        if jobs > 1 and len(specs) > 1:
            return _run_parallel(specs, horizons, bar, on_result, min(int(jobs), len(specs)))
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
    finally:
        bar.close()


_WORKER_QUEUE: Any = None


def _worker_init(queue: Any) -> None:
    global _WORKER_QUEUE
    _WORKER_QUEUE = queue


def _worker_progress(k: int) -> None:
    _WORKER_QUEUE.put(k)


def _worker_run(env_kwargs: dict[str, Any], policy: Any, seed: int, keep: bool) -> dict[str, Any]:
    return run_episode(env_kwargs, policy, seed, record=keep, progress=_worker_progress, progress_every=500)


def _run_parallel(specs, horizons, bar: "_ProgressBar", on_result, jobs: int) -> list[dict[str, Any]]:
    import multiprocessing
    import queue as queue_mod
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = multiprocessing.get_context("spawn")  # no fork after threads (tqdm's monitor)
    q = ctx.Queue()
    results: list[dict[str, Any] | None] = [None] * len(specs)
    bar.describe(f"{len(specs)} runs on {jobs} processes")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_worker_init, initargs=(q,)) as pool:
        futures = {pool.submit(_worker_run, env_kwargs, p, s, keep): i for i, (env_kwargs, p, s, keep, _) in enumerate(specs)}
        pending = set(futures)
        try:
            while pending:
                done, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
                while True:
                    try:
                        bar.update(q.get_nowait())
                    except queue_mod.Empty:
                        break
                for fut in done:
                    i = futures[fut]
                    res = fut.result()  # re-raises a worker's exception
                    results[i] = res
                    n = specs[i][0]["n_drones"]
                    bar.update(horizons[n] - res["metrics"]["steps"])
                    if on_result is not None:
                        on_result(res)
        except BaseException:
            for fut in pending:
                fut.cancel()
            raise
    while True:  # progress sent just before the last results
        try:
            bar.update(q.get_nowait())
        except queue_mod.Empty:
            break
    bar.update(bar.total - bar.done)  # messages still in the queue's pipe at shutdown
    return [r for r in results if r is not None]


class _ProgressBar:
    """tqdm over simulation steps when available, else a plain counter on stderr."""

    def __init__(self, total: int, enabled: bool = True):
        self.total = total
        self.done = 0
        self.enabled = enabled
        self.label = ""
        self._tqdm = None
        self._last_print = 0.0
        if enabled:
            try:
                from tqdm import tqdm

                self._tqdm = tqdm(total=total, unit="step", unit_scale=True, dynamic_ncols=True, file=sys.stderr)
            except ImportError:
                self._tqdm = None

    def describe(self, label: str) -> None:
        self.label = label
        if self._tqdm is not None:
            self._tqdm.set_description(label)
        elif self.enabled:
            self._print(force=True)

    def update(self, k: int) -> None:
        if k <= 0:
            return
        self.done += k
        if self._tqdm is not None:
            self._tqdm.update(k)
        elif self.enabled:
            self._print()

    def _print(self, force: bool = False) -> None:
        now = time.monotonic()
        if force or now - self._last_print > 2.0:
            self._last_print = now
            pct = 100.0 * self.done / self.total if self.total else 100.0
            print(f"[{pct:5.1f}%] {self.done}/{self.total} steps  {self.label}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self._tqdm is not None:
            self._tqdm.close()
        elif self.enabled:
            self._print(force=True)


# --------------------------------------------------------------------------------------------
# Tables and JSON
# --------------------------------------------------------------------------------------------

#: (header, extractor, format) of the benchmark table's columns.
_COLUMNS: list[tuple[str, Callable[[dict[str, Any]], Any], str]] = [
    ("policy", lambda r: r["policy"], "s"),
    ("N", lambda r: r["n_drones"], "d"),
    ("seed", lambda r: r["seed"], "s"),
    ("cov %", lambda r: _pct(r["metrics"].get("coverage")), ".1f"),
    ("AUC", lambda r: r["metrics"].get("coverage_auc"), ".3f"),
    ("t90 s", lambda r: r["metrics"].get("time_to_90_s"), ".0f"),
    ("t95 s", lambda r: r["metrics"].get("time_to_95_s"), ".0f"),
    ("t99 s", lambda r: r["metrics"].get("time_to_99_s"), ".0f"),
    ("quality", lambda r: r["metrics"].get("mean_quality"), ".3f"),
    ("alt RMSE m", lambda r: r["metrics"].get("altitude_rmse_m"), ".2f"),
    ("stitch %", lambda r: _pct(r["metrics"].get("stitchable_fraction")), ".1f"),
    ("overlap", lambda r: r["metrics"].get("mean_neighbour_overlap"), ".3f"),
    ("min d m", lambda r: r["metrics"].get("min_distance_m"), ".2f"),
    ("unsafe", lambda r: r["metrics"].get("unsafe_steps"), "d"),
    ("path/drone m", lambda r: r["metrics"].get("path_length_per_drone_m"), ".0f"),
    ("eff", lambda r: r["metrics"].get("efficiency"), ".3f"),
    ("recov %", lambda r: _pct(r.get("recovery_share")), ".1f"),
    ("fallbk", lambda r: r.get("solver_fallbacks"), "d"),
    ("sim s/wall s", lambda r: r.get("sim_s_per_wall_s"), ".0f"),
]


def _pct(v: Any) -> float | None:
    return None if v is None else 100.0 * float(v)


def _fmt(value: Any, spec: str) -> str:
    if value is None:
        return "–"
    if isinstance(value, float) and not math.isfinite(value):
        return "–"
    if spec == "s":
        return str(value)
    if spec == "d":
        return str(int(round(float(value))))
    return format(float(value), spec)


def summarise(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (policy, N): the mean over seeds of every table column, as pseudo-results.

    A time-to-X mean is reported only if every seed reached X (``None`` otherwise);
    ``seed`` becomes ``"mean of k"``.
    """
    groups: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for r in results:
        groups.setdefault((r["policy"], r["n_drones"]), []).append(r)
    out = []
    for (policy, n), rs in groups.items():
        metric_keys = {k for r in rs for k, v in r["metrics"].items() if isinstance(v, (int, float)) or v is None}
        metrics = {k: _mean([r["metrics"].get(k) for r in rs]) for k in metric_keys}
        out.append(
            {
                "policy": policy,
                "n_drones": n,
                "seed": f"mean of {len(rs)}",
                "seeds": [r["seed"] for r in rs],
                "metrics": metrics,
                "recovery_share": _mean([r.get("recovery_share") for r in rs]),
                "solver_fallbacks": _mean([r.get("solver_fallbacks") for r in rs]),
                "sim_s_per_wall_s": _mean([r.get("sim_s_per_wall_s") for r in rs]),
                "wall_time_s": float(sum(r.get("wall_time_s") or 0.0 for r in rs)),
            }
        )
    return out


def _mean(values: Sequence[Any]) -> float | None:
    if not values or any(v is None for v in values):
        return None
    try:
        return float(np.mean([float(v) for v in values]))
    except (TypeError, ValueError):
        return None


def format_table(results: Sequence[dict[str, Any]], markdown: bool = False) -> str:
    """The benchmark table: one row per result (per run or per :func:`summarise` group).

    Columns: coverage %, coverage AUC, time to 90/95/99 % (s), mean quality, altitude RMSE after
    20 s (m), stitchable %, mean neighbour overlap, minimum distance (m), unsafe steps, path
    length per drone (m), efficiency T_LB/T, Recovery share %, solver fallbacks, simulated
    seconds per wall second. "–" = not reached / not reported. ``markdown=True`` gives a
    GitHub table.
    """
    headers = [c[0] for c in _COLUMNS]
    rows = [[_fmt(get(r), spec) for _, get, spec in _COLUMNS] for r in results]
    if markdown:
        lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" if i < 3 else "---:" for i in range(len(headers))) + "|"]
        lines += ["| " + " | ".join(row) + " |" for row in rows]
        return "\n".join(lines)
    widths = [max(len(h), *(len(row[i]) for row in rows)) if rows else len(h) for i, h in enumerate(headers)]
    def line(cells: Sequence[str]) -> str:
        return "  ".join(c.ljust(w) if i < 3 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths)))
    out = [line(headers), "  ".join("-" * w for w in widths)]
    out += [line(row) for row in rows]
    return "\n".join(out)


def results_document(results: Sequence[dict[str, Any]], **meta: Any) -> dict[str, Any]:
    """The JSON document ``swarmcover bench`` writes: metadata, per-run results, per-group means."""
    from . import __version__

    runs = [{k: v for k, v in r.items() if k != "record"} for r in results]
    return {
        "swarmcover_version": __version__,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        **_jsonable(meta),
        "metric_definitions": "SPEC §4; see swarmcover.coverage_v0.CoverageEnv.metrics",
        "runs": _jsonable(runs),
        "summary": _jsonable(summarise(results)),
    }


def write_json_atomic(path: str | os.PathLike, obj: Any, indent: int | None = 1) -> None:
    """Writes ``obj`` as JSON to ``path`` atomically.

    The text is serialised first (strict JSON: NaN/inf are rejected), written to a temporary
    file in the same directory, flushed and fsynced, then moved over ``path`` with
    ``os.replace``. A failure at any point leaves ``path`` as it was and no temporary file
    behind.
    """
    text = json.dumps(obj, indent=indent, allow_nan=False, ensure_ascii=False) + "\n"
    write_text_atomic(path, text)


def _file_mode() -> int:
    """0o666 minus the process umask: what ``open()`` would have given (mkstemp uses 0o600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Writes ``text`` to ``path`` atomically (temp file in the same dir + fsync + os.replace)."""
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=directory)
    try:
        os.chmod(tmp, _file_mode())
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    try:  # make the rename itself durable
        dfd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


# --------------------------------------------------------------------------------------------
# Figures (matplotlib, Agg backend, imported lazily)
# --------------------------------------------------------------------------------------------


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
        os.chmod(tmp, _file_mode())
        fig.savefig(tmp, dpi=130, bbox_inches="tight", format="png")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    finally:
        _plt().close(fig)
    return path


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
    rec = result["record"]
    plt = _plt()
    from matplotlib.colors import ListedColormap

    pos = rec["positions"]
    w, h = result["area_m"]
    fig, (ax, axq) = plt.subplots(1, 2, figsize=(12.5, 5.6), constrained_layout=True)
    extent = (0.0, w, 0.0, h)
    covered = rec["covered_mask"]
    ax.imshow(covered, origin="lower", extent=extent, cmap=ListedColormap(["white", "#b9dcf5"]), vmin=0, vmax=1,
              interpolation="nearest", alpha=1.0)
    n = pos.shape[1]
    for i in range(n - 1, -1, -1):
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
    ax.plot(pos[0, 0, 0], pos[0, 0, 1], "o", color="#1f5fbf", ms=8, mec="black", zorder=5, label="start")
    ax.plot(pos[-1, 0, 0], pos[-1, 0, 1], "*", color="#1f5fbf", ms=14, mec="black", zorder=5, label="end")
    ax.plot(pos[0, 1:, 0], pos[0, 1:, 1], "o", color="#8a8a8a", ms=5, mec="black", zorder=5)
    ax.plot(pos[-1, 1:, 0], pos[-1, 1:, 1], "*", color="#8a8a8a", ms=9, mec="black", zorder=5)
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    m = result["metrics"]
    ax.set_title(f"trajectories and covered area (coverage {100 * m['coverage']:.1f} %, t = {m['sim_time_s']:.0f} s)")
    handles, labels = ax.get_legend_handles_labels()
    order = [labels.index(k) for k in ("leader", "followers", "reference path", "leader in Recovery", "start", "end")
             if k in labels]
    ax.legend([handles[i] for i in order], [labels[i] for i in order], loc="lower left", fontsize=8, framealpha=0.9)

    axq.set_facecolor("#e6e6e6")  # uncovered
    q = np.ma.masked_where(rec["covered_mask"] <= 0, rec["best_quality"])
    im = axq.imshow(q, origin="lower", extent=extent, cmap="viridis", vmin=0, vmax=1, interpolation="nearest")
    axq.plot(pos[:, 0, 0], pos[:, 0, 1], color="white", lw=0.6, alpha=0.7)
    axq.set_xlim(0, w)
    axq.set_ylim(0, h)
    axq.set_aspect("equal")
    axq.set_xlabel("x [m]")
    axq.set_title(f"best video quality per covered cell (mean {m['mean_quality']:.3f})")
    fig.colorbar(im, ax=axq, shrink=0.85, label="quality q (grey: not covered)")
    fig.suptitle(title or f"{result['policy']} policy, N = {result['n_drones']}, seed {result['seed']}")
    return _save(fig, path)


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
    """Fig. 6: covered percentage of the area over time, one curve per N (and line style per
    policy); with several seeds the mean over seeds and a min–max band."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.6), constrained_layout=True)
    policies = list(dict.fromkeys(r["policy"] for r in results))
    ns = sorted({r["n_drones"] for r in results})
    cmap = plt.get_cmap("viridis")
    colours = {n: cmap(0.05 + 0.8 * i / max(1, len(ns) - 1)) for i, n in enumerate(ns)}
    styles = ["-", "--", ":", "-."]
    groups: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for r in results:
        groups.setdefault((r["policy"], r["n_drones"]), []).append(r)
    t_end = 0.0
    for (policy, n), rs in sorted(groups.items(), key=lambda kv: (policies.index(kv[0][0]), kv[0][1])):
        colour, ls = colours[n], styles[policies.index(policy) % len(styles)]
        label = f"N = {n}" + (f" ({policy})" if len(policies) > 1 else "")
        if len(rs) == 1:
            t, y = _curve(rs[0])
            ax.plot(t, 100.0 * y, color=colour, ls=ls, lw=1.6, label=label)
        else:
            # Several seeds: the mean and the min–max band on a 1 s grid; an episode that ended
            # early holds its final coverage.
            curves = [_curve(r, full=False) for r in rs]
            dt = rs[0]["coverage_curve_dt_s"]
            k = max(len(y) for _, y in curves)
            ys = np.array([np.pad(y, (0, k - len(y)), mode="edge") for _, y in curves])
            t = np.arange(k) * dt
            ax.fill_between(t, 100.0 * ys.min(axis=0), 100.0 * ys.max(axis=0), color=colour, alpha=0.15, lw=0)
            ax.plot(t, 100.0 * ys.mean(axis=0), color=colour, ls=ls, lw=1.6, label=f"{label}, mean of {len(rs)} seeds")
        t_end = max(t_end, float(t[-1]))
    ax.set_xlim(0, t_end if t_end > 0 else 1)
    ax.set_ylim(0, 100)
    ax.axhline(99, color="0.6", lw=0.7, ls=":", zorder=0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("covered area [%]")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=9)
    ax.set_title(title or "coverage over time")
    return _save(fig, path)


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
        ax.plot(t, err[:, i], color=cmap(i % 10), lw=0.9, label=f"drone {i}" + (" (leader)" if i == 0 else ""))
        axz.plot(t, rec["positions"][:, i, 2], color=cmap(i % 10), lw=0.8)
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
    ax.legend(loc="lower right", fontsize=8, ncol=2)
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
