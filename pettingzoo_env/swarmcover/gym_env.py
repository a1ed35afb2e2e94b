"""A centralised single-agent Gymnasium view of the coverage environment.

``gymnasium.make("swarmcover/Coverage-v0", n_drones=3)`` (registered by ``import swarmcover``)
gives :class:`CentralisedCoverageEnv`: one controller for the whole swarm, for single-agent
training loops, Gymnasium wrappers and SB3's single-env path.

* **Observation**: the concatenation of every drone's observation, drone 0 first:
  ``Box(-1, 1, (N·D,), float32)`` (D = 163 by default).
* **Action**: ``Box(-1, 1, (N, 3), float32)``; row i is drone i's normalised velocity, exactly
  the per-agent action of the ``ParallelEnv``.
* **Reward**: the team reward (the same for every drone in the ``ParallelEnv``).
* **terminated / truncated**: the environment's own (coverage target reached / ``max_cycles``);
  no ``TimeLimit`` is added unless ``max_episode_steps`` is passed to ``gymnasium.make``.
* **Info**: the team figures of the step (``coverage``, ``new_area_m2``, ``mean_quality``, …)
  and under ``"agents"`` the per-drone info dicts of the ``ParallelEnv``.

Keywords are those of :class:`swarmcover.CoverageEnv`; seeding, determinism and bad-input
errors are the same (an action of the wrong shape raises :class:`swarmcover.ArgumentError`, a
NaN :class:`swarmcover.ActionError` naming the drone).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from .coverage_v0 import CoverageEnv
from .errors import ArgumentError

__all__ = ["CentralisedCoverageEnv"]


class CentralisedCoverageEnv(gymnasium.Env, EzPickle):
    """The whole swarm as one Gymnasium agent over a :class:`~swarmcover.CoverageEnv`."""

    metadata = {"render_modes": list(CoverageEnv.metadata["render_modes"]),
                "render_fps": CoverageEnv.metadata["render_fps"]}

    def __init__(self, render_mode: str | None = None, **kwargs: Any):
        EzPickle.__init__(self, render_mode=render_mode, **kwargs)
        self.parallel_env = CoverageEnv(render_mode=render_mode, **kwargs)
        self.render_mode = render_mode
        self.agents = list(self.parallel_env.possible_agents)
        n, d = len(self.agents), self.parallel_env.engine.obs_dim
        self.observation_space = spaces.Box(-1.0, 1.0, (n * d,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (n, 3), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        observations, infos = self.parallel_env.reset(seed=seed, options=options)
        return self._joint(observations), self._info(infos)

    def step(self, action: Any):
        a = np.asarray(action)
        if a.shape != self.action_space.shape:
            raise ArgumentError(f"action must have shape {self.action_space.shape} (drones × 3), got {a.shape}",
                                name="action")
        actions = {agent: a[i] for i, agent in enumerate(self.agents)}
        observations, rewards, terminations, truncations, infos = self.parallel_env.step(actions)
        lead = self.agents[0]  # reward and episode end are shared by all drones
        return (self._joint(observations), rewards[lead], terminations[lead], truncations[lead], self._info(infos))

    def render(self):
        return self.parallel_env.render()

    def close(self):
        self.parallel_env.close()

    def metrics(self) -> dict[str, Any]:
        """The SPEC §4 metrics of the current episode (``CoverageEnv.metrics``)."""
        return self.parallel_env.metrics()

    def _joint(self, observations: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([observations[a] for a in self.agents]).astype(np.float32, copy=False)

    def _info(self, infos: dict[str, dict[str, Any]]) -> dict[str, Any]:
        team = self.parallel_env.engine.info()
        team.pop("reward", None)
        return {**team, "agents": infos}

