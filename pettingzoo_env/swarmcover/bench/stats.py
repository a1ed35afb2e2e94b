"""Reading a policy's ``stats`` without knowing its class.

A policy may expose ``stats`` as a mapping, a callable returning one, or an object with public
attributes. The benchmark reads a few figures from it under several accepted key names (the
reference controller's names first), so third-party policies can report them too.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["stats_of", "first", "reference_point", "recovery_flag", "episode_figures"]


def stats_of(policy: Any) -> dict[str, Any] | None:
    """The policy's ``stats`` as a dict, or None when it has none."""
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


def first(stats: Mapping[str, Any], *keys: str) -> Any:
    """The value of the first of ``keys`` present and not None in ``stats``."""
    for k in keys:
        if k in stats and stats[k] is not None:
            return stats[k]
    return None


def reference_point(stats: Mapping[str, Any] | None) -> np.ndarray | None:
    """The planner's current reference point X̄ (x, y[, z]) if the policy's stats expose one."""
    if not stats:
        return None
    ref = first(stats, "reference_xy", "reference_point", "planner_reference", "x_bar")
    if ref is None:
        return None
    arr = np.asarray(ref, dtype=np.float64).ravel()
    if arr.size < 2 or not np.isfinite(arr[:2]).all():
        return None
    return arr[:2]


def recovery_flag(stats: Mapping[str, Any] | None) -> bool | None:
    """Whether the policy is in Recovery now: a boolean key, or a ``state`` string "rec…"."""
    if not stats:
        return None
    flag = first(stats, "recovery", "in_recovery")
    if flag is None and isinstance(stats.get("state"), str):
        flag = stats["state"].lower().startswith("rec")
    return None if flag is None else bool(flag)


def _recovery_share(stats: Mapping[str, Any], steps: int) -> float | None:
    share = first(stats, "recovery_share", "recovery_fraction", "share_recovery")
    if share is not None:
        return share
    rec_steps = first(stats, "recovery_steps", "steps_in_recovery")
    total = first(stats, "steps", "total_steps") or steps
    if rec_steps is not None and total:
        return float(rec_steps) / float(total)
    return None


def episode_figures(stats: Mapping[str, Any] | None, steps: int) -> dict[str, Any]:
    """The episode-level figures of the result dict that come from the policy's final stats.

    ``recovery_share``, ``solver_fallbacks`` and ``slack_active`` (solves whose hard rows — (5)
    or a zone — took slack; None when not reported),
    ``min_follower_distance_m`` (the pairs constraint (5) protects) and ``p_in_band_fraction``
    (share of planner steps with L_p ≤ p ≤ H_p).
    """
    if not stats:
        return {"recovery_share": None, "solver_fallbacks": None, "slack_active": None, "min_follower_distance_m": None, "p_in_band_fraction": None}
    p_in_band = None
    if stats.get("p_samples"):
        p_in_band = float(stats.get("p_in_band") or 0) / float(stats["p_samples"])
    return {
        "recovery_share": _recovery_share(stats, steps),
        "solver_fallbacks": first(stats, "fallbacks", "solver_fallbacks", "fallback_count", "n_fallbacks"),
        "slack_active": first(stats, "slack_active"),
        "min_follower_distance_m": first(stats, "min_follower_distance_m"),
        "p_in_band_fraction": p_in_band,
    }
