"""The Stable-Baselines3 ``VecEnv`` over the Rust batch (:class:`SB3VecEnv`).

Imports ``stable_baselines3`` at module level, so :mod:`swarmcover.vector` imports this module
only when an SB3 env is asked for (``make_sb3_vec_env``, ``vector.SB3VecEnv``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from ._checks import as_seed
from .errors import StateError
from .vector import BatchCoverageEnv, _indices, _VecCore

__all__ = ["SB3VecEnv"]


class SB3VecEnv(_VecCore, VecEnv):
    """A Stable-Baselines3 ``VecEnv``: one sub-env per drone (``num_envs = M·N``), shared policy.

    * ``seed(s)`` (what ``PPO(..., seed=s)`` calls) applies at the next ``reset()``: env ``e``
      gets episode seed ``s + e``; returns the episode seed of every sub-env's environment.
    * Auto-reset with ``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]``.
    * ``get_attr`` / ``env_method`` reach a per-sub-env view: attributes ``agent``,
      ``env_index``, ``drone_index``, ``episode_seed``, ``config``, ``n_drones``,
      ``max_cycles``, ``render_mode``, ``metadata``, spaces; methods ``metrics()``,
      ``last_episode_metrics()``, ``state()``, ``render()``. ``set_attr`` can change
      ``max_cycles`` (whole batch) and ``render_mode``.
    * ``set_options`` is accepted like SB3's (per sub-env dicts, used at the next reset); the
      coverage env has no reset options, so they are recorded and passed nowhere, as
      ``CoverageEnv.reset(options=...)`` ignores them.
    * Observations of ``step_wait`` are never copied: the engine writes each step's into a
      buffer it never writes again (one the caller no longer refers to, else a new one).
      ``copy_obs=False`` makes ``reset()`` hand out the engine buffer itself (steps never
      write into it; the next reset does).
    """

    def __init__(self, num_envs: int = 64, render_mode: str | None = None, copy_obs: bool = True, **kwargs: Any):
        batch = BatchCoverageEnv(num_envs=num_envs, **kwargs)
        self._init_core(batch, render_mode, copy_obs)
        self._pending_seed: int | None = None
        VecEnv.__init__(self, self._n_sub, batch.single_observation_space, batch.single_action_space)

    def reset(self):
        seed = self._pending_seed
        self._pending_seed = None
        obs = self.batch.reset(seed)
        self._reset_seeds()
        self._reset_options()
        seeds = self.batch.episode_seeds()
        n = self.batch.n_drones
        self.reset_infos = [{"episode_seed": int(seeds[i // n])} for i in range(self._n_sub)]
        return self._flat_obs(obs)

    def seed(self, seed: int | None = None) -> list[int | None]:
        if seed is None:
            self._pending_seed = None
            return [None] * self._n_sub
        seed = as_seed(seed)
        self._pending_seed = seed
        n = self.batch.n_drones
        return [seed + i // n for i in range(self._n_sub)]

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = self._check_actions(actions)

    def step_wait(self):
        if self._actions is None:
            raise StateError("step_wait() called without step_async()")
        a, self._actions = self._actions, None
        # The observations come in a buffer the engine never writes again: no copy is needed
        # whatever ``copy_obs`` says.
        obs, rewards, dones, infos, done_envs = self.batch._step_sub_envs(a)
        if done_envs:
            n, b = self.batch.n_drones, self.batch
            tflat = b.terminal_obs.reshape(self._n_sub, -1)
            for e in done_envs:
                for i in range(e * n, (e + 1) * n):
                    infos[i]["terminal_observation"] = tflat[i].copy()
                    infos[i]["TimeLimit.truncated"] = bool(b.truncated[e] and not b.terminated[e])
                    infos[i]["coverage"] = float(b.coverage[e])
        if self.batch.has_fleet_changes:  # fixed slots: the mask says which drones are in the mission
            for i, on in enumerate(self.batch.active.reshape(-1).tolist()):
                infos[i]["active"] = on
        return obs.reshape(self._n_sub, self.batch.obs_dim), rewards, dones, infos

    def close(self) -> None:
        self.batch.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return self._get_attr(attr_name, indices)

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        self._set_attr(attr_name, value, indices)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return self._env_method(method_name, method_args, method_kwargs, indices)

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        # Sub-envs are views into the Rust batch: no gymnasium wrapper sits on any of them.
        return [False for _ in _indices(indices, self._n_sub)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [s.render() if s.render_mode == "rgb_array" else None for s in self._subs]
