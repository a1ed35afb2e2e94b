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

from ._engine import ReferenceController, World
from .errors import StateError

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

    **Pickling** (``pickle``, ``cloudpickle``, ``copy.deepcopy``; pickle the policy together
    with its env, or the policy alone, which carries its env) continues exactly: the Rust
    controller's state (planner, Tracking/Recovery machine, NMPC warm starts) is not serialised
    but re-created by replay. The policy keeps an engine snapshot from the first ``act`` of the
    episode and the step of every ``act`` since; unpickling replays those calls on a scratch
    engine and checks that it lands bit for bit on the env's state. This holds when the env
    was stepped with this policy's actions only (the usual loop); otherwise unpickling raises
    :class:`swarmcover.StateError`. Settings changed on ``controller`` after construction, the
    ``stats`` timings and ``recorded`` problems are not carried over. Replay costs the episode
    so far at the controller's own speed (no Python env in the loop).
    """

    def __init__(self, env: Any, variant: str = "reference"):
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        self.env = env
        self.engine = env.unwrapped.engine
        self.variant = variant
        self.controller = ReferenceController(self.engine, variant)
        self.agents = [f"drone_{i}" for i in range(self.engine.n_drones)]
        self._forget()

    def reset(self) -> None:
        """Forget the episode (after ``env.reset``)."""
        self.controller.reset()
        self._forget()

    def _forget(self) -> None:
        # The replay log of this controller's episode: an engine snapshot before its first act
        # and the engine step of every act since (see the class docs, "Pickling").
        self._start: bytes | None = None
        self._act_steps: list[int] = []

    def _log_act(self) -> None:
        """Records an act at the engine's current step; a new episode (the controller's own
        rule: the step counter went back, or is 0 after a later step) starts a new log."""
        ws = int(self.engine.step_count)
        last = self._act_steps[-1] if self._act_steps else None
        if self._start is None or (last is not None and (ws < last or (ws == 0 and last > 0))):
            self._start = self.engine.snapshot()
            self._act_steps = []
        self._act_steps.append(ws)

    def __getstate__(self) -> dict[str, Any]:
        return {
            "env": self.env,
            "variant": self.variant,
            "start": self._start,
            "act_steps": list(self._act_steps),
            "end_step": int(self.engine.step_count),
            "end_states": np.asarray(self.engine.states).tobytes(),
        }

    def __setstate__(self, d: dict[str, Any]) -> None:
        self.__init__(d["env"], d["variant"])
        if d["start"] is not None:
            self._replay(d["start"], d["act_steps"], d["end_step"], d["end_states"])

    def _replay(self, start: bytes, steps: list[int], end_step: int, end_states: bytes) -> None:
        """Re-creates the controller state by replaying the logged acts on a scratch engine."""
        scratch = World(self.engine.config_json())
        scratch.restore(start)
        for i, s in enumerate(steps):
            if int(scratch.step_count) != s:
                raise _not_replayable(f"act {i} was at step {s}, the replay is at {scratch.step_count}")
            a = self.controller.act(scratch)
            nxt = steps[i + 1] if i + 1 < len(steps) else end_step
            if nxt == s + 1:
                scratch.step(a)
        if int(scratch.step_count) != end_step or np.asarray(scratch.states).tobytes() != end_states:
            raise _not_replayable("the replayed swarm does not reach the env's state")
        self._start, self._act_steps = start, list(steps)

    def act(self, observations: Mapping[str, Any] | None = None) -> dict[str, np.ndarray]:
        """Actions ``{agent: float32 array (3,)}`` for the current state of the env.

        ``observations`` is accepted for the policy interface; the controller reads the
        engine's state directly. Only agents present in ``observations`` (all of them while the
        episode runs) get an action.
        """
        a = self.controller.act(self.engine)
        self._log_act()
        active = self.engine.active  # drones out of the mission (`[failures]`) take no action
        return {ag: a[i] for i, ag in enumerate(self.agents) if active[i] and (observations is None or ag in observations)}

    @property
    def stats(self) -> dict[str, Any]:
        """The controller's figures: ``state`` ("tracking"/"recovery"), ``steps``,
        ``steps_in_recovery``, QP outcome counts (``qp_unconstrained``, ``qp_box_active_set``,
        ``qp_active_set`` (the dense active-set solver), ``qp_solved``, ``qp_almost_solved``,
        ``qp_failed``), ``fallbacks``, ``clarabel_calls``, ``active_set_iterations``,
        collision ``slack_active``/``max_slack_m``, ``yields``, ``buffer_used`` (solves in
        which a follower used the ``nmpc.separation_buffer_m`` beyond 2·R_safe), ``reorders``,
        ``leader_holds`` (steps the leader held because a follower's hard rows took slack in
        the last second),
        ``homing_yields`` (steps in which a drone flying home under ``[battery]`` gave way to
        the formation's next positions), the planner's ``reference_xy`` (X̄),
        ``last_p_pct``, ``turning``, ``flip``, ``explored_area_m2``, and timing."""
        return self.controller.stats()


def _not_replayable(why: str) -> StateError:
    return StateError(
        "cannot re-create the reference controller's state on unpickling: its env was not stepped "
        f"with this policy's actions alone since its first act of the episode ({why})"
    )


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
    policy._forget()  # flown inside Rust: no replay log (a pickle re-creates a fresh controller)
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
