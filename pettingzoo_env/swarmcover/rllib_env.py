"""RLlib on the new API stack: :class:`CoverageMultiAgentEnv` (a native ``MultiAgentEnv`` over
:class:`~swarmcover.coverage_v0.CoverageEnv`) and :func:`ppo_config` (multi-agent PPO with one
shared policy, or one per role: leader and followers). Needs the ``ray`` extra.

Why not RLlib's ``ParallelPettingZooEnv`` wrapper (it works on our env unchanged):

* its constructor resets the wrapped env without a seed: that draws an OS-entropy seed stream
  and pays a full reset (a raster allocation) that no episode uses;
* RLlib seeds the k-th env of runner w with ``seed + w + k``, so runner 1's second env and
  runner 2's first play the same episodes; here the first reset's seed is mixed with the
  runner's index (``episode_seed(seed, w)``), every env gets its own stream, and every episode
  seed stays a **train** seed of the task suite (below ``swarmcover.tasks.TRAIN_SEED_END``);
* it has no action repeat, so it could not train at the SB3 path's decision rate (one decision
  per simulated second, ``action_repeat=10``).

Per-agent spaces (``observation_spaces``/``action_spaces`` over ``possible_agents``) and the
final observation and reward of every agent on a truncated (or terminated) step are what the
new stack needs; the engine ends all agents together, so every agent gets both.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import numpy as np
from ray.rllib.env.multi_agent_env import MultiAgentEnv

from ._checks import entropy_seed
from ._engine import episode_seed
from .coverage_v0 import CoverageEnv
from .tasks import TRAIN_SEED_END

__all__ = ["ENV_NAME", "CoverageMultiAgentEnv", "make_env", "register", "ppo_config", "module_ids", "mapping_fn",
           "train", "agent_steps"]

#: The name :func:`register` gives the env in RLlib's registry.
ENV_NAME = "swarmcover_coverage_ma"

#: Module ids of the two policy layouts.
LAYOUTS = {"shared": ("shared",), "role": ("leader", "follower")}


class CoverageMultiAgentEnv(MultiAgentEnv):
    """``CoverageEnv(**env_kwargs)`` as an RLlib ``MultiAgentEnv``; one RLlib step holds the
    actions for ``action_repeat`` engine steps and returns each agent's summed reward.

    ``config``: ``env_kwargs`` (keywords of ``CoverageEnv``), ``action_repeat`` (≥ 1, default 1);
    RLlib's ``EnvContext`` adds ``worker_index``.
    """

    def __init__(self, config: Mapping[str, Any] | None = None):
        super().__init__()
        self.worker_index = int(getattr(config, "worker_index", 0))  # an EnvContext knows its runner
        config = dict(config or {})
        self.action_repeat = int(config.get("action_repeat", 1))
        if self.action_repeat < 1:
            raise ValueError(f"action_repeat must be at least 1, got {self.action_repeat}")
        self.env = CoverageEnv(**dict(config.get("env_kwargs", {})))
        self.possible_agents = list(self.env.possible_agents)
        self.agents = list(self.possible_agents)
        self.observation_spaces: dict[Any, Any] = dict(self.env.observation_spaces)
        self.action_spaces: dict[Any, Any] = dict(self.env.action_spaces)
        self._base: int | None = None
        self._episode = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._base, self._episode = episode_seed(int(seed), self.worker_index), 0
        elif self._base is None:
            self._base, self._episode = entropy_seed(), 0
        else:
            self._episode += 1
        obs, infos = self.env.reset(seed=episode_seed(self._base, self._episode) % TRAIN_SEED_END)
        self.agents = list(self.env.agents)
        return obs, infos

    def step(self, action_dict: dict[Any, Any]):
        totals = dict.fromkeys(self.agents, 0.0)
        for _ in range(self.action_repeat):
            obs, rewards, terms, truncs, infos = self.env.step(action_dict)
            for agent, r in rewards.items():  # each agent's own reward (the team's in the shared mode)
                totals[agent] += r
            if not self.env.agents:
                break
        self.agents = list(self.env.agents)
        rewards = totals
        terms["__all__"] = all(terms.values())
        truncs["__all__"] = all(truncs.values())
        return obs, rewards, terms, truncs, infos

    def close(self) -> None:
        self.env.close()


def make_env(config: Mapping[str, Any]) -> CoverageMultiAgentEnv:
    """The env creator :func:`register` hands to RLlib."""
    return CoverageMultiAgentEnv(config)


def register() -> str:
    """Registers :func:`make_env` as :data:`ENV_NAME` with RLlib (``ray.tune.register_env``)."""
    from ray.tune.registry import register_env

    register_env(ENV_NAME, make_env)
    return ENV_NAME


def shared_mapping(agent_id: str, episode: Any = None, **kwargs: Any) -> str:
    """Every drone plays the one shared policy."""
    return "shared"


def role_mapping(agent_id: str, episode: Any = None, **kwargs: Any) -> str:
    """``drone_0`` (the leader, 0.7 m/s) plays ``leader``, the others ``follower``."""
    return "leader" if agent_id == "drone_0" else "follower"


def mapping_fn(layout: str) -> Any:
    """The policy-mapping function of ``layout`` (``shared`` or ``role``)."""
    return {"shared": shared_mapping, "role": role_mapping}[_check_layout(layout)]


def module_ids(layout: str) -> tuple[str, ...]:
    return LAYOUTS[_check_layout(layout)]


def _check_layout(layout: str) -> str:
    if layout not in LAYOUTS:
        raise ValueError(f"policy layout must be one of {', '.join(LAYOUTS)}, got {layout!r}")
    return layout


def ppo_config(
    env_kwargs: Mapping[str, Any],
    action_repeat: int = 10,
    layout: str = "shared",
    env_runners: int = 0,
    envs_per_runner: int = 1,
    seed: int = 0,
    train_batch: int = 4000,
    minibatch: int = 500,
    epochs: int = 5,
    lr: float = 3e-4,
    gamma: float = 0.99,
    gae_lambda: float = 0.95,
    entropy_coeff: float = 0.01,
    net: tuple[int, ...] = (64, 64),
) -> Any:
    """An RLlib ``PPOConfig`` (new API stack) for multi-agent PPO on our env: ``layout="shared"``
    maps every drone to one module, ``"role"`` the leader and the followers to one each.
    ``env_runners=0`` samples in the driver; each runner reserves one CPU."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    modules = module_ids(layout)
    model = {"fcnet_hiddens": list(net), "fcnet_activation": "tanh", "vf_share_layers": False}
    return (
        PPOConfig()
        .environment(register(), env_config={"env_kwargs": dict(env_kwargs), "action_repeat": int(action_repeat)})
        .env_runners(num_env_runners=int(env_runners), num_envs_per_env_runner=int(envs_per_runner),
                     num_cpus_per_env_runner=1, rollout_fragment_length="auto")
        .learners(num_learners=0)
        .multi_agent(policies=set(modules), policy_mapping_fn=mapping_fn(layout))
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={m: RLModuleSpec(model_config=model) for m in modules}))
        .training(train_batch_size_per_learner=int(train_batch), minibatch_size=int(minibatch), num_epochs=int(epochs),
                  lr=float(lr), gamma=float(gamma), lambda_=float(gae_lambda), entropy_coeff=float(entropy_coeff))
        .debugging(seed=int(seed))
    )


def agent_steps(result: Mapping[str, Any]) -> int:
    """Agent steps (decisions) sampled so far, from an ``Algorithm.train()`` result."""
    runners = result.get("env_runners", {})
    lifetime = runners.get("num_agent_steps_sampled_lifetime")
    if isinstance(lifetime, Mapping):
        return int(sum(lifetime.values()))
    return int(lifetime or 0)


def train(config: Any, iterations: int, out: str | None = None, checkpoint_every: int = 0,
          on_iteration: Any = None) -> dict[str, Any]:
    """Builds ``config`` (from :func:`ppo_config`), runs ``iterations`` of ``Algorithm.train()``
    and saves checkpoints into ``out/checkpoint`` (every ``checkpoint_every`` iterations and at
    the end; each usable as ``rllib:out/checkpoint``). Returns the training figures."""
    import time

    algo = config.build_algo()
    try:
        t0 = time.perf_counter()
        result: Mapping[str, Any] = {}
        history = []
        for i in range(1, int(iterations) + 1):
            result = algo.train()
            runners = result.get("env_runners", {})
            history.append({"iteration": i, "agent_steps": agent_steps(result), "wall_s": time.perf_counter() - t0,
                            "episode_return_mean": _float(runners.get("episode_return_mean"))})
            if on_iteration is not None:
                on_iteration(history[-1])
            if out is not None and (i == iterations or (checkpoint_every and i % checkpoint_every == 0)):
                _save(algo, config, out)
        wall = time.perf_counter() - t0
        steps = agent_steps(result)
        return {"iterations": int(iterations), "agent_steps": steps, "wall_time_s": wall,
                "agent_steps_per_s": steps / wall if wall > 0 else None, "history": history,
                "checkpoint": os.path.join(out, "checkpoint") if out is not None else None}
    finally:
        algo.stop()


def _float(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if np.isfinite(v) else None


def _save(algo: Any, config: Any, out: str) -> None:
    from .rllib_policy import write_meta

    path = os.path.join(os.path.abspath(out), "checkpoint")
    algo.save_to_path(path)
    env_config = config.env_config
    layout = "role" if set(config.policies) == set(LAYOUTS["role"]) else "shared"
    probe = CoverageEnv(**env_config["env_kwargs"])
    size = int(probe.observation_space(probe.possible_agents[0]).shape[0])
    probe.close()
    write_meta(path, layout, LAYOUTS[layout], env_config["action_repeat"], size, env_config["env_kwargs"])
