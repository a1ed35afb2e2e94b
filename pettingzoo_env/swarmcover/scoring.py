"""The benchmark score: one number in [0, 1] per episode, defined here and nowhere else.

The product of a mission is a live picture of the area stitched from the drones' video. The
score is that product's value, discounted for how the swarm got it::

    score = C · σ · F_τ · F_q · S

    C   = min(1, coverage / coverage_target)        share of the area delivered
    σ   = stitchable_fraction                       share of the time it could be stitched
    F_τ = 1 − w_τ + w_τ·τ,  τ = min(1, T_LB / T)   time factor (τ = 0: target not reached)
    F_q = 1 − w_q + w_q·q,  q = mean_quality        video-quality factor
    S   = 1                                         no violation
        = S_cap · exp(−t_unsafe / τ_s) · min(1, d_min / d_safe)    some violation
        = 0                                         a drone lost
    S_cap = (1 − w_τ)(1 − w_q)

with T the time to the coverage target, T_LB the lower bound of SPEC §4, t_unsafe the seconds
with a pair of drones closer than d_safe = 2·R_safe (plus geofence hits, one step each), d_min
the closest approach of the episode. Defaults: w_τ = 0.2, w_q = 0.4, τ_s = 60 s, so
S_cap = 0.48.

Why this shape (the full argument is in ``docs/benchmark.md``):

* **C and σ multiply.** A swarm that hovers safely over its start has perfect stitching and
  quality; a swarm that covers fast with scattered footprints delivers no picture. Either
  factor at zero makes the mission worthless, and neither can be bought with the others.
* **Time and quality are bounded factors.** Speed can lift a score by at most 1/(1 − w_τ) =
  1.25×, quality by 1/(1 − w_q) ≈ 1.67×: a fast or sharp swarm is better, not a different class.
* **A violation costs more than time and quality together can buy.** For two episodes with the
  same C > 0 and σ > 0, one with a violation (any unsafe step or geofence hit) scores strictly
  below one without, whatever their time and quality: the unsafe one scores at most
  C·σ·S_cap·exp(−t_unsafe/τ_s) < C·σ·S_cap, the safe one at least C·σ·(1 − w_τ)(1 − w_q) =
  C·σ·S_cap. Beyond the first step, safety is graded by exposure (a constant hazard while
  inside d_safe: survival exp(−t/τ_s)) and by depth (d_min / d_safe).

``score`` takes what ``env.unwrapped.metrics()`` returns (``geofence_hits`` and
``drones_lost`` default to 0 until the engine reports them) and returns every factor next to
the score. Score an episode once it has ended.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache
from typing import Any, Mapping

from .errors import ArgumentError


@dataclass(frozen=True)
class ScoreWeights:
    """The score's constants (see the module docstring). ``time`` and ``quality`` are the
    shares of the score those terms can cost; ``safety_time_scale_s`` the exposure that costs a
    factor e."""

    time: float = 0.2
    quality: float = 0.4
    safety_time_scale_s: float = 60.0

    def __post_init__(self) -> None:
        for name in ("time", "quality"):
            w = getattr(self, name)
            if not 0.0 <= w < 1.0:
                raise ArgumentError(f"weight `{name}` must be in [0, 1), got {w}", name=name)
        if not self.safety_time_scale_s > 0.0:
            raise ArgumentError(
                f"`safety_time_scale_s` must be > 0, got {self.safety_time_scale_s}", name="safety_time_scale_s"
            )

    @property
    def safety_cap(self) -> float:
        """The largest safety factor of an episode with a violation: the worst time and quality
        factors combined, so that no time or quality can make up for a violation."""
        return (1.0 - self.time) * (1.0 - self.quality)


DEFAULT_WEIGHTS = ScoreWeights()


def _number(metrics: Mapping[str, Any], key: str, default: float | None = None) -> float:
    value = metrics.get(key, default)
    if value is None and default is not None:
        value = default
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ArgumentError(f"metrics[{key!r}] must be a number, got {value!r}", name=f"metrics.{key}") from None
    if math.isnan(x):
        raise ArgumentError(f"metrics[{key!r}] is NaN", name=f"metrics.{key}")
    return x


def _scenario(task: Any) -> tuple[float, float]:
    """(coverage_target, d_safe = 2·R_safe in metres) of ``task`` (None: the default scenario)."""
    if task is None:
        return _default_scenario()
    from . import tasks

    return _task_scenario(tasks.get(task))


@lru_cache(maxsize=1)
def _default_scenario() -> tuple[float, float]:
    from .config import default_config

    cfg = default_config()
    return float(cfg["coverage_target"]), 2.0 * float(cfg["drones"]["r_safe_m"])


@lru_cache(maxsize=64)
def _task_scenario(task: Any) -> tuple[float, float]:
    # Cached per Task (frozen, hashable): resolving a config goes through the engine.
    cfg = task.config()
    return float(cfg["coverage_target"]), 2.0 * float(cfg["drones"]["r_safe_m"])


def safety_factor(metrics: Mapping[str, Any], d_safe_m: float, weights: ScoreWeights = DEFAULT_WEIGHTS) -> dict[str, float]:
    """S of the module docstring, with what it is made of (``unsafe_s``, ``closest_ratio``)."""
    steps = _number(metrics, "steps")
    dt_s = _number(metrics, "sim_time_s") / steps if steps > 0 else 0.0
    violations = _number(metrics, "unsafe_steps") + _number(metrics, "geofence_hits", 0.0)
    unsafe_s = violations * dt_s
    closest_ratio = min(1.0, _number(metrics, "min_distance_m", d_safe_m) / d_safe_m)
    if _number(metrics, "drones_lost", 0.0) > 0:
        s = 0.0
    elif violations > 0:
        s = weights.safety_cap * math.exp(-unsafe_s / weights.safety_time_scale_s) * closest_ratio
    else:
        s = 1.0
    return {"safety": s, "unsafe_s": unsafe_s, "closest_ratio": closest_ratio}


def score(metrics: Mapping[str, Any], task: Any = None, weights: ScoreWeights = DEFAULT_WEIGHTS) -> dict[str, Any]:
    """The benchmark score of one finished episode (formula and reasoning: module docstring).

    ``metrics`` is ``env.unwrapped.metrics()``; ``task`` (a name or :class:`swarmcover.tasks.Task`,
    default: the default scenario) supplies the coverage target and R_safe. Returns ``score``
    and its factors ``coverage`` (C), ``stitch`` (σ), ``time`` (τ), ``quality`` (q),
    ``safety`` (S), the safety details ``unsafe_s`` and ``closest_ratio``, and ``weights``.
    """
    if not isinstance(metrics, Mapping):
        raise ArgumentError(f"metrics must be a dict from env.unwrapped.metrics(), got {type(metrics).__name__}", name="metrics")
    coverage_target, d_safe_m = _scenario(task)
    c = min(1.0, max(0.0, _number(metrics, "coverage")) / coverage_target)
    sigma = min(1.0, max(0.0, _number(metrics, "stitchable_fraction")))
    tau = min(1.0, max(0.0, _number(metrics, "efficiency", 0.0)))
    q = min(1.0, max(0.0, _number(metrics, "mean_quality")))
    safety = safety_factor(metrics, d_safe_m, weights)
    f_time = 1.0 - weights.time + weights.time * tau
    f_quality = 1.0 - weights.quality + weights.quality * q
    value = c * sigma * f_time * f_quality * safety["safety"]
    return {
        "score": value,
        "coverage": c,
        "stitch": sigma,
        "time": tau,
        "quality": q,
        **safety,
        "weights": {**asdict(weights), "safety_cap": weights.safety_cap},
    }


__all__ = ["ScoreWeights", "DEFAULT_WEIGHTS", "score", "safety_factor"]
