"""The benchmark table: column definitions, per-group means and text/Markdown formatting.

:data:`METRIC_COLUMNS` defines each SPEC §4 metric column once (result key, scale, format, a
short header for ``swarmcover bench`` and a long one for the leaderboard); the bench table
(:data:`COLUMNS`) and ``baselines/evaluate.py`` both build their tables from it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Column", "METRIC_COLUMNS", "FOLLOWER_DISTANCE", "RUN_COLUMNS", "COLUMNS", "metric_columns", "summarise", "format_table"]


@dataclass(frozen=True)
class Column:
    """One table column: ``key`` read from ``result["metrics"]`` (``in_metrics``) or from the
    result itself, multiplied by ``scale`` and formatted with ``fmt`` (``"s"``: as text)."""

    header: str
    key: str
    fmt: str
    scale: float = 1.0
    long_header: str | None = None
    in_metrics: bool = True

    def value(self, result: dict[str, Any]) -> Any:
        v = (result["metrics"] if self.in_metrics else result).get(self.key)
        if v is None or self.fmt == "s" or self.scale == 1.0:
            return v
        return self.scale * float(v)

    def cell(self, result: dict[str, Any]) -> str:
        return format_value(self.value(result), self.fmt)


#: The SPEC §4 metrics of ``env.metrics()``, in table order.
METRIC_COLUMNS: tuple[Column, ...] = (
    Column("cov %", "coverage", ".1f", 100.0, "coverage %"),
    Column("AUC", "coverage_auc", ".3f"),
    Column("t90 s", "time_to_90_s", ".0f"),
    Column("t95 s", "time_to_95_s", ".0f"),
    Column("t99 s", "time_to_99_s", ".0f"),
    Column("quality", "mean_quality", ".3f", long_header="mean quality"),
    Column("alt RMSE m", "altitude_rmse_m", ".2f"),
    Column("stitch %", "stitchable_fraction", ".1f", 100.0, "stitchable %"),
    Column("overlap", "mean_neighbour_overlap", ".3f"),
    Column("min d m", "min_distance_m", ".2f", long_header="min dist m"),
    Column("unsafe", "unsafe_steps", ".0f", long_header="unsafe steps"),
    Column("path/drone m", "path_length_per_drone_m", ".0f"),
    Column("turns", "leader_turns", ".0f", long_header="leader turns"),
    Column("redund", "redundant_coverage", ".3f", long_header="redundant coverage"),
    Column("eff", "efficiency", ".3f", long_header="efficiency"),
)

#: The minimum follower–follower distance the policy reports (constraint (5) protects it).
FOLLOWER_DISTANCE = Column("min dF m", "min_follower_distance_m", ".2f", in_metrics=False)

#: Figures of the run itself (the policy's stats, wall-clock speed).
RUN_COLUMNS: tuple[Column, ...] = (
    Column("recov %", "recovery_share", ".1f", 100.0, in_metrics=False),
    Column("fallbk", "solver_fallbacks", ".0f", in_metrics=False),
    Column("slack", "slack_active", ".0f", in_metrics=False, long_header="hard slack solves"),
    Column("p band %", "p_in_band_fraction", ".0f", 100.0, in_metrics=False),
    Column("sim s/wall s", "sim_s_per_wall_s", ".0f", in_metrics=False),
)

_ID_COLUMNS: tuple[Column, ...] = (
    Column("policy", "policy", "s", in_metrics=False),
    Column("N", "n_drones", "d", in_metrics=False),
    Column("seed", "seed", "s", in_metrics=False),
)

# The follower distance sits right after the all-pairs distance and unsafe steps.
_AFTER_UNSAFE = [c.key for c in METRIC_COLUMNS].index("unsafe_steps") + 1

#: The ``swarmcover bench`` table: identity, metrics, and the run's own figures.
COLUMNS: tuple[Column, ...] = (
    _ID_COLUMNS + METRIC_COLUMNS[:_AFTER_UNSAFE] + (FOLLOWER_DISTANCE,) + METRIC_COLUMNS[_AFTER_UNSAFE:] + RUN_COLUMNS
)


def metric_columns(keys: Iterable[str]) -> list[Column]:
    """The :data:`METRIC_COLUMNS` entries for ``keys``, in the order given."""
    by_key = {c.key: c for c in METRIC_COLUMNS}
    return [by_key[k] for k in keys]


def format_value(value: Any, spec: str) -> str:
    """``value`` formatted with ``spec``; "–" for None or a non-finite float."""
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
    return [_group_mean(policy, n, rs) for (policy, n), rs in groups.items()]


def _group_mean(policy: str, n: int, rs: list[dict[str, Any]]) -> dict[str, Any]:
    metric_keys = {k for r in rs for k, v in r["metrics"].items() if isinstance(v, (int, float)) or v is None}
    return {
        "policy": policy,
        "n_drones": n,
        "seed": f"mean of {len(rs)}",
        "seeds": [r["seed"] for r in rs],
        "metrics": {k: _mean([r["metrics"].get(k) for r in rs]) for k in metric_keys},
        "recovery_share": _mean([r.get("recovery_share") for r in rs]),
        "solver_fallbacks": _mean([r.get("solver_fallbacks") for r in rs]),
        "slack_active": _mean([r.get("slack_active") for r in rs]),
        "min_follower_distance_m": _min([r.get("min_follower_distance_m") for r in rs]),
        "p_in_band_fraction": _mean([r.get("p_in_band_fraction") for r in rs]),
        "sim_s_per_wall_s": _mean([r.get("sim_s_per_wall_s") for r in rs]),
        "wall_time_s": float(sum(r.get("wall_time_s") or 0.0 for r in rs)),
    }


def _mean(values: Sequence[Any]) -> float | None:
    if not values or any(v is None for v in values):
        return None
    try:
        return float(np.mean([float(v) for v in values]))
    except (TypeError, ValueError):
        return None


def _min(values: Sequence[Any]) -> float | None:
    vals = [float(v) for v in values if v is not None]
    return min(vals) if vals and len(vals) == len(values) else None


def format_table(results: Sequence[dict[str, Any]], markdown: bool = False) -> str:
    """The benchmark table: one row per result (per run or per :func:`summarise` group).

    Columns: coverage %, coverage AUC, time to 90/95/99 % (s), mean quality, altitude RMSE after
    20 s (m), stitchable %, mean neighbour overlap, minimum distance over all pairs (m), unsafe
    steps, minimum follower–follower distance (m, policy-reported), path length per drone (m),
    the leader's turns, redundant coverage (area seen more than once / coverable area),
    efficiency T_LB/T, Recovery share %, solver fallbacks, solves whose hard rows took slack, planner p in [L_p, H_p] %, simulated
    seconds per wall second. "–" = not reached / not reported. ``markdown=True`` gives a
    GitHub table.
    """
    headers = [c.header for c in COLUMNS]
    rows = [[c.cell(r) for c in COLUMNS] for r in results]
    if markdown:
        lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" if i < 3 else "---:" for i in range(len(headers))) + "|"]
        return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])
    widths = [max(len(h), *(len(row[i]) for row in rows)) if rows else len(h) for i, h in enumerate(headers)]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(c.ljust(w) if i < 3 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths)))

    return "\n".join([line(headers), "  ".join("-" * w for w in widths)] + [line(row) for row in rows])
