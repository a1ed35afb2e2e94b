"""Confidence intervals for benchmark scores, and a ranking that only separates what they can.

* :func:`bootstrap_ci`: the mean of per-episode values with a bootstrap interval (percentile by
  default, BCa on request), deterministic in ``seed``.
* :func:`aggregate`: per-episode records → one row per (policy, task): ``n``, ``mean``,
  ``ci_low``, ``ci_high``; with ``overall=True`` also one row per policy over all its tasks
  (the mean of its task means, the interval from a bootstrap stratified by task).
* :func:`rank`: rank = 1 + the number of policies whose interval lies entirely above this one's;
  overlapping intervals tie.

The unit of resampling is the episode seed: the seeds of a task are the independent draws (a
seed fixes the bandwidth map); episodes of one seed under different policies are not
resampled jointly, so the intervals are per policy, not paired differences.
"""

from __future__ import annotations

from collections import defaultdict
from statistics import NormalDist
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .errors import ArgumentError

#: Bootstrap resamples by default: the 95 % bounds of a 10-value mean then move by under 3 % of
#: the interval's width with the generator seed (``tests/test_score.py``).
N_BOOT = 10_000
METHODS = ("percentile", "bca")


def _values(values: Iterable[float], name: str = "values") -> np.ndarray:
    try:
        v = np.asarray(list(values), dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(f"`{name}` must be numbers", name=name) from None
    if v.ndim != 1 or v.size < 2:
        raise ArgumentError(f"`{name}` needs at least 2 values for an interval, got {v.size}", name=name)
    if not np.all(np.isfinite(v)):
        raise ArgumentError(f"`{name}` must be finite", name=name)
    return v


def _check(level: float, n_boot: int, method: str) -> None:
    if not 0.0 < level < 1.0:
        raise ArgumentError(f"`level` must be in (0, 1), got {level}", name="level")
    if int(n_boot) < 100:
        raise ArgumentError(f"`n_boot` must be >= 100, got {n_boot}", name="n_boot")
    if method not in METHODS:
        raise ArgumentError(f"unknown method {method!r}; valid methods: {', '.join(METHODS)}", name="method")


def _bca_quantiles(v: np.ndarray, boot_means: np.ndarray, alpha: float) -> tuple[float, float]:
    """BCa (Efron 1987) quantile levels for the mean: bias z0 from the bootstrap, acceleration
    from the jackknife."""
    nd = NormalDist()
    below = np.mean(boot_means < v.mean())
    z0 = nd.inv_cdf(min(max(below, 1e-12), 1.0 - 1e-12))
    jack = (v.sum() - v) / (v.size - 1)
    d = jack.mean() - jack
    denom = 6.0 * (np.sum(d**2) ** 1.5)
    a = float(np.sum(d**3) / denom) if denom > 0 else 0.0

    def level(z: float) -> float:
        return nd.cdf(z0 + (z0 + z) / (1.0 - a * (z0 + z)))

    return level(nd.inv_cdf(alpha / 2)), level(nd.inv_cdf(1.0 - alpha / 2))


def bootstrap_ci(
    values: Iterable[float], level: float = 0.95, n_boot: int = N_BOOT, seed: int = 0, method: str = "percentile"
) -> tuple[float, float, float]:
    """``(mean, low, high)``: the mean of ``values`` and its ``level`` bootstrap interval.

    ``n_boot`` resamples of the values with replacement (numpy ``default_rng(seed)``: the same
    arguments give the same interval). ``method="percentile"`` takes the resampled means'
    quantiles; ``"bca"`` corrects them for bias and skew. With few values (the suite's 10 test
    seeds) either interval is somewhat too narrow; all values equal give a zero-width interval.
    """
    v = _values(values)
    _check(level, n_boot, method)
    rng = np.random.default_rng(seed)
    boot_means = v[rng.integers(0, v.size, (int(n_boot), v.size))].mean(axis=1)
    return _interval(v, boot_means, level, method)


def _interval(v: np.ndarray, boot_means: np.ndarray, level: float, method: str) -> tuple[float, float, float]:
    mean = float(v.mean())
    if np.ptp(v) == 0.0:
        return mean, mean, mean
    alpha = 1.0 - level
    q_low, q_high = (alpha / 2, 1.0 - alpha / 2) if method == "percentile" else _bca_quantiles(v, boot_means, alpha)
    low, high = np.quantile(boot_means, [q_low, q_high])
    # Bootstrap quantiles of a mean always bracket it for the percentile method; BCa can move
    # them off it for tiny samples, so clamp to keep mean ∈ [low, high].
    return mean, float(min(low, mean)), float(max(high, mean))


def stratified_bootstrap_ci(
    groups: Sequence[Iterable[float]], level: float = 0.95, n_boot: int = N_BOOT, seed: int = 0
) -> tuple[float, float, float]:
    """``(mean, low, high)`` of the mean of group means (percentile; each group resampled within
    itself): the interval of a policy's mean over tasks, its seeds resampled task by task."""
    arrays = [_values(g, "groups") for g in groups]
    if not arrays:
        raise ArgumentError("`groups` must not be empty", name="groups")
    _check(level, n_boot, "percentile")
    rng = np.random.default_rng(seed)
    boot = np.mean([a[rng.integers(0, a.size, (int(n_boot), a.size))].mean(axis=1) for a in arrays], axis=0)
    overall = np.array([a.mean() for a in arrays])
    mean = float(overall.mean())
    if all(np.ptp(a) == 0.0 for a in arrays):
        return mean, mean, mean
    low, high = np.quantile(boot, [(1.0 - level) / 2, 1.0 - (1.0 - level) / 2])
    return mean, float(min(low, mean)), float(max(high, mean))


def _row(policy: str, task: str, values: list[float], ci: tuple[float, float, float] | None, level: float) -> dict[str, Any]:
    mean = ci[0] if ci else float(np.mean(values))
    return {
        "policy": policy,
        "task": task,
        "n": len(values),
        "mean": mean,
        "ci_low": ci[1] if ci else None,
        "ci_high": ci[2] if ci else None,
        "level": level,
    }


def aggregate(
    records: Iterable[Mapping[str, Any]],
    key: str = "score",
    level: float = 0.95,
    n_boot: int = N_BOOT,
    seed: int = 0,
    overall: bool = False,
) -> list[dict[str, Any]]:
    """Mean ± bootstrap interval of ``record[key]`` per (policy, task).

    ``records``: one per episode, each with ``policy``, ``task`` and ``key`` (a number, or a
    :func:`swarmcover.score` dict whose ``"score"`` is taken). Rows come in first-seen order;
    a row of one episode has ``ci_low = ci_high = None`` (no interval: it cannot be ranked
    apart). ``overall=True`` appends per policy a row with ``task = "overall"``: the mean of its
    task means, interval stratified by task (tasks with one episode enter with that value fixed).
    """
    by: dict[tuple[str, str], list[float]] = defaultdict(list)
    for i, r in enumerate(records):
        try:
            value = r[key]
            policy, task = str(r["policy"]), str(r["task"])
        except (KeyError, TypeError):
            raise ArgumentError(f"records[{i}] must have 'policy', 'task' and {key!r}", name="records") from None
        by[(policy, task)].append(float(value["score"] if isinstance(value, Mapping) else value))
    if not by:
        raise ArgumentError("`records` is empty", name="records")
    rows = []
    for (policy, task), values in by.items():
        ci = bootstrap_ci(values, level, n_boot, seed) if len(values) >= 2 else None
        rows.append(_row(policy, task, values, ci, level))
    if overall:
        rows += _overall_rows(by, level, n_boot, seed)
    return rows


def _overall_rows(by: Mapping[tuple[str, str], list[float]], level: float, n_boot: int, seed: int) -> list[dict[str, Any]]:
    per_policy: dict[str, list[list[float]]] = defaultdict(list)
    for (policy, _), values in by.items():
        per_policy[policy].append(values)
    rows = []
    for policy, groups in per_policy.items():
        # A one-episode task is resampled as two copies of itself: it adds no spread.
        padded = [g if len(g) >= 2 else g * 2 for g in groups]
        ci = stratified_bootstrap_ci(padded, level, n_boot, seed)
        rows.append(_row(policy, "overall", [x for g in groups for x in g], ci, level))
        rows[-1]["n_tasks"] = len(groups)
    return rows


def rank(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Ranks rows of one task (dicts with ``policy``, ``mean``, ``ci_low``, ``ci_high``).

    rank = 1 + the number of rows whose ``ci_low`` exceeds this row's ``ci_high`` (an interval
    entirely above). Two policies are separated only if their intervals do not overlap; a row
    without an interval overlaps every row. The relation need not be transitive: with A above C
    but B overlapping both, A and B share rank 1 and C is 2. Returns copies of the rows with
    ``rank``, sorted by rank, then by mean (descending), then by policy.
    """
    rows = [dict(r) for r in rows]
    tasks = {r.get("task") for r in rows}
    if len(tasks) > 1:
        raise ArgumentError(f"rank rows of one task at a time, got tasks {sorted(map(str, tasks))}", name="rows")
    for r in rows:
        above = sum(1 for o in rows if _entirely_above(o, r))
        r["rank"] = 1 + above
    return sorted(rows, key=lambda r: (r["rank"], -r["mean"], str(r["policy"])))


def _entirely_above(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    if a.get("ci_low") is None or b.get("ci_high") is None:
        return False
    return a["ci_low"] > b["ci_high"]


def leaderboard(rows: Iterable[Mapping[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """:func:`rank` applied to each task's rows of :func:`aggregate`: ``{task: ranked rows}``."""
    by: dict[str, list[Mapping[str, Any]]] = defaultdict(list)
    for r in rows:
        by[str(r["task"])].append(r)
    return {task: rank(task_rows) for task, task_rows in by.items()}


__all__ = ["bootstrap_ci", "stratified_bootstrap_ci", "aggregate", "rank", "leaderboard", "N_BOOT", "METHODS"]
