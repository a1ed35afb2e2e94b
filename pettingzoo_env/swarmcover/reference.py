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
        agents = self.agents if observations is None else [ag for ag in self.agents if ag in observations]
        index = {ag: i for i, ag in enumerate(self.agents)}
        return {ag: a[index[ag]] for ag in agents}

    @property
    def stats(self) -> dict[str, Any]:
        """The controller's figures: ``state`` ("tracking"/"recovery"), ``steps``,
        ``steps_in_recovery``, QP outcome counts (``qp_unconstrained``, ``qp_box_active_set``,
        ``qp_solved``, ``qp_almost_solved``, ``qp_failed``), ``fallbacks``, ``clarabel_calls``,
        collision ``slack_active``/``max_slack_m``, the planner's ``reference_xy`` (X̄),
        ``last_p_pct``, ``turning``, ``flip``, ``explored_area_m2``, and timing."""
        return self.controller.stats()


def run_episode(env: Any, policy: ReferencePolicy, seed: int, *, fast: bool = False) -> dict[str, Any]:
    """Runs one episode with ``policy`` from ``env.reset(seed=seed)`` and returns its metrics.

    The dict holds the env's SPEC §4 metrics (``env.metrics()``), the controller's ``stats``
    (under ``"controller"``), ``wall_s`` and ``realtime_factor`` (simulated seconds per wall
    second), and — unless ``fast`` — figures measured along the way:

    - ``min_follower_distance_m``: smallest planar distance between two followers;
    - ``altitude_abs_error_p95_m`` / ``altitude_rmse_after_climb_m``: |z − z̄| after every drone
      first reached its reference (the initial climb at u_z ≤ 0.1 m/s excluded);
    - ``p_in_band_fraction``: share of non-turning planner steps with L_p ≤ p ≤ H_p.

    ``fast=True`` runs the whole episode inside Rust (no per-step Python); the env's PettingZoo
    bookkeeping is then stale, so reset the env before using it again.
    """
    engine = policy.engine
    cfg = env.unwrapped.config
    t0 = time.perf_counter()
    extra: dict[str, Any] = {}
    if fast:
        policy.controller.run_episode(engine, int(seed))
    else:
        obs, _ = env.reset(seed=int(seed))
        policy.reset()
        n = engine.n_drones
        lp, hp = cfg["planner"]["l_p_pct"], cfg["planner"]["h_p_pct"]
        z_ref_fixed = cfg["nmpc"].get("blind_altitude_m") or cfg["drones"]["z_max_m"]
        min_ff = np.inf
        climbed = np.zeros(n, dtype=bool)
        alt_err: list[float] = []
        p_total = p_in = 0
        while env.agents:
            actions = policy.act(obs)
            obs, _, _, _, _ = env.step(actions)
            s = engine.states
            if n > 2:
                d = np.linalg.norm(s[1:, None, :2] - s[None, 1:, :2], axis=-1)
                d[np.diag_indices(n - 1)] = np.inf
                min_ff = min(min_ff, float(d.min()))
            z_ref = engine.reference_altitudes_m if policy.variant == "reference" else np.full(n, z_ref_fixed)
            err = np.abs(s[:, 2] - z_ref)
            climbed |= err < 0.1
            if climbed.all():
                alt_err.extend(err.tolist())
            st = policy.controller.stats()
            if not st["turning"] and st["last_p_pct"] is not None and st["state"] == "tracking":
                p_total += 1
                p_in += lp <= st["last_p_pct"] <= hp
        extra = {
            "min_follower_distance_m": None if not np.isfinite(min_ff) else min_ff,
            "altitude_abs_error_p95_m": float(np.percentile(alt_err, 95)) if alt_err else None,
            "altitude_rmse_after_climb_m": float(np.sqrt(np.mean(np.square(alt_err)))) if alt_err else None,
            "p_in_band_fraction": p_in / p_total if p_total else None,
        }
    wall = time.perf_counter() - t0
    metrics = dict(env.unwrapped.metrics())
    metrics.pop("coverage_curve", None)
    metrics.update(extra)
    metrics["controller"] = policy.stats
    metrics["variant"] = policy.variant
    metrics["n_drones"] = engine.n_drones
    metrics["seed"] = int(seed)
    metrics["wall_s"] = wall
    metrics["realtime_factor"] = metrics["sim_time_s"] / wall if wall > 0 else None
    return metrics
