"""swarmcover: camera-drone swarm coverage under spatially varying bandwidth.

A Rust engine (``swarmcover._engine``) behind a PettingZoo ``ParallelEnv``
(:mod:`swarmcover.coverage_v0`), with the paper's bandwidth-aware lawnmower planner and NMPC as
the reference policy (:class:`swarmcover.ReferencePolicy`).

Importing the package registers ``swarmcover/Coverage-v0`` in PettingZoo's registry, and in
Gymnasium's as a centralised single-agent env (:mod:`swarmcover.gym_env`)::

    import gymnasium, pettingzoo, swarmcover
    env = pettingzoo.make("parallel", "swarmcover/Coverage-v0", n_drones=6)
    single = gymnasium.make("swarmcover/Coverage-v0", n_drones=6)
"""

from __future__ import annotations

import gymnasium as _gym
import pettingzoo as _pz

from . import coverage_v0
from .config import default_config, resolve_config
from .coverage_v0 import CoverageEnv
from .errors import ActionError, ArgumentError, ConfigError, ControlError, PlanError, StateError, SwarmcoverError

__version__ = "0.1.0"

ENV_ID = "swarmcover/Coverage-v0"

_pz.register("parallel", ENV_ID, entry_point="swarmcover.coverage_v0:parallel_env")
_pz.register("aec", ENV_ID, entry_point="swarmcover.coverage_v0:env")
_gym.register(ENV_ID, entry_point="swarmcover.gym_env:CentralisedCoverageEnv")  # centralised single-agent view


def __getattr__(name: str):
    # Lazy: the reference policy and vector envs load their own modules on first use.
    if name in ("ReferencePolicy", "run_episode"):
        from . import reference

        return getattr(reference, name)
    if name == "vector":
        import importlib

        return importlib.import_module(".vector", __name__)
    if name in ("tasks", "stats", "score"):  # the benchmark's task suite, CIs and its score
        import importlib

        return importlib.import_module(".scoring", __name__).score if name == "score" else importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'swarmcover' has no attribute {name!r}")


__all__ = [
    "ENV_ID",
    "CoverageEnv",
    "coverage_v0",
    "default_config",
    "resolve_config",
    "SwarmcoverError",
    "ConfigError",
    "ActionError",
    "StateError",
    "ArgumentError",
    "ControlError",
    "PlanError",
    "ReferencePolicy",
    "run_episode",
    "score",
    "stats",
    "tasks",
]
