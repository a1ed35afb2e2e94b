"""The paper's reference controller as a policy for the PettingZoo env.

``ReferencePolicy(env)`` flies the swarm with the bandwidth-aware lawnmower planner
(Algorithm 1) and the per-drone NMPC of the paper (Rust: ``swarmcover-control``). It reads the
engine's privileged state (all positions, the coverage map, the bandwidth) through
``env.unwrapped.engine``; ``act(observations)`` ignores the observations' content and returns the
normalised actions that, fed to ``env.step``, reproduce the controller.

``variant="blind"`` is the same planner and NMPC with the reference altitude fixed
(``nmpc.blind_altitude_m``, default z_max) instead of H(b): the classical baseline that shows what
bandwidth awareness buys in quality.

>>> from swarmcover import coverage_v0
>>> env = coverage_v0.parallel_env(n_drones=3)
>>> obs, _ = env.reset(seed=0)
>>> policy = ReferencePolicy(env)
>>> obs, *_ = env.step(policy.act(obs))
>>> policy.stats["steps"]
1
"""

from __future__ import annotations

import time
from typing import Any, Mapping

import numpy as np

from ._engine import ReferenceController

__all__ = ["ReferencePolicy", "run_episode"]

VARIANTS = ("reference", "blind")


class ReferencePolicy:
    """The paper's controller (planner + NMPC) driving ``env``'s swarm.

    Parameters
    ----------
    env:
        A ``swarmcover.coverage_v0`` env (or a wrapper of it: ``env.unwrapped.engine`` is used).
    variant:
        ``"reference"`` (reference altitude H(b) of (17), the paper) or ``"blind"`` (fixed).

    The controller keeps the previous solutions and the planner's explored polygon between
    steps. It notices an ``env.reset`` by itself (the engine's step counter goes back); call
    :meth:`reset` to be explicit.
    """

    def __init__(self, env: Any, variant: str = "reference"):
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        self.env = env
        self.engine = env.unwrapped.engine
        self.variant = variant
        self.controller = ReferenceController(self.engine, variant)
        self.agents = [f"drone_{i}" for i in range(self.engine.n_drones)]

    def reset(self) -> None:
        """Forget the episode (after ``env.reset``)."""
        self.controller.reset()

    def act(self, observations: Mapping[str, Any] | None = None) -> dict[str, np.ndarray]:
        """Actions ``{agent: float32 array (3,)}`` for the current state of the env.

        ``observations`` is accepted for the policy interface; the controller reads the
        engine's state directly. Only agents present in ``observations`` (all of them while the
        episode runs) get an action.
        """
        a = self.controller.act(self.engine)
        return {ag: a[i] for i, ag in enumerate(self.agents) if observations is None or ag in observations}

    @property
    def stats(self) -> dict[str, Any]:
        """The controller's figures: ``state`` ("tracking"/"recovery"), ``steps``,
        ``steps_in_recovery``, QP outcome counts (``qp_unconstrained``, ``qp_box_active_set``,
        ``qp_solved``, ``qp_almost_solved``, ``qp_failed``), ``fallbacks``, ``clarabel_calls``,
        collision ``slack_active``/``max_slack_m``, the planner's ``reference_xy`` (X̄),
        ``last_p_pct``, ``turning``, ``flip``, ``explored_area_m2``, and timing."""
        return self.controller.stats()


def run_episode(env: Any, policy: ReferencePolicy, seed: int) -> dict[str, Any]:
    """Flies one whole episode from ``seed`` inside Rust (controller + engine, no per-step Python,
    the GIL released) and returns the env's SPEC §4 metrics (``env.metrics()``, without the
    coverage curve), the controller's ``stats`` (under ``"controller"``; they include the minimum
    follower distance, the altitude error after the climb and the share of planner steps with p
    in [L_p, H_p]), ``wall_s`` and ``realtime_factor`` (simulated seconds per wall second).

    The env's PettingZoo bookkeeping is stale afterwards: reset the env before using it again.
    For per-step control from Python, and for the benchmark suite, use
    :func:`swarmcover.bench.run_episode`.
    """
    engine = policy.engine
    t0 = time.perf_counter()
    policy.controller.run_episode(engine, int(seed))
    wall = time.perf_counter() - t0
    metrics = dict(env.unwrapped.metrics())
    metrics.pop("coverage_curve", None)
    metrics["controller"] = policy.stats
    metrics["variant"] = policy.variant
    metrics["n_drones"] = engine.n_drones
    metrics["seed"] = int(seed)
    metrics["wall_s"] = wall
    metrics["realtime_factor"] = metrics["sim_time_s"] / wall if wall > 0 else None
    return metrics
