"""swarmcover tasks for BenchMARL 1.5: :class:`SwarmcoverTask` (the ``Task`` enum) and
:class:`SwarmcoverClass` (its ``TaskClass``), backed by the native TorchRL env over the Rust
batch (:class:`swarmcover.torchrl_env.SwarmcoverTorchEnv`), so BenchMARL never falls back to a
``SerialEnv``. Needs ``pip install 'swarmcover[benchmarl]'``.

>>> from benchmarl.algorithms import MappoConfig                                  # doctest: +SKIP
>>> from benchmarl.experiment import Experiment, ExperimentConfig                 # doctest: +SKIP
>>> from benchmarl.models.mlp import MlpConfig                                    # doctest: +SKIP
>>> from swarmcover.benchmarl import SwarmcoverTask                               # doctest: +SKIP
>>> task = SwarmcoverTask.PAPER_N3.get_task()                                     # doctest: +SKIP
>>> Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(), seed=0,   # doctest: +SKIP
...            model_config=MlpConfig.get_from_yaml(), critic_model_config=MlpConfig.get_from_yaml(),
...            config=ExperimentConfig.get_from_yaml()).run()

One enum member per task of :mod:`swarmcover.tasks` (``paper-n3`` → ``PAPER_N3``, ``campus-n6``
→ ``CAMPUS_N6``). The task config (``get_task(config=...)``; ``get_task()`` gives
:data:`DEFAULT_CONFIG`): ``action_repeat`` (engine steps per decision, as the SB3 baselines:
10, one decision per second), ``raster_cell_m`` (the training raster; the task's own is used by
``swarmcover evaluate``), ``threads`` and ``reward_scale`` (``None``: the task's reward scale;
a number replaces ``reward.scale`` for training only, as the SB3 baselines' 1000: the score
does not read the reward). The env's seed is BenchMARL's experiment seed (env
``e`` of the batch starts with ``seed + e``, then each env's own stream): training never uses
the task's test seeds (≥ 10⁹) except by a 64-bit hash collision. MAPPO's critic reads
``"state"`` (:meth:`swarmcover.CoverageEnv.state`), the policies each drone's observation.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

from benchmarl.environments.common import Task, TaskClass
from torchrl.data import Composite
from torchrl.envs import EnvBase

from . import tasks
from .errors import ArgumentError
from .torchrl_env import SwarmcoverTorchEnv

__all__ = ["DEFAULT_CONFIG", "SwarmcoverClass", "SwarmcoverTask", "member_name"]

#: ``get_task()``'s config: one decision per second on a 0.5 m raster, one engine thread, the
#: task's own reward scale.
DEFAULT_CONFIG: dict[str, Any] = {"action_repeat": 10, "raster_cell_m": 0.5, "threads": 1, "reward_scale": None}
_KEYS = frozenset(DEFAULT_CONFIG)


def member_name(task_name: str) -> str:
    """The enum member of a task name: ``paper-n3`` → ``PAPER_N3``."""
    return task_name.upper().replace("-", "_")


class SwarmcoverClass(TaskClass):
    """A swarmcover task in BenchMARL (see the module docs)."""

    def __init__(self, name: str, config: dict[str, Any] | None):
        config = {**DEFAULT_CONFIG, **(config or {})}
        unknown = sorted(set(config) - _KEYS)
        if unknown:
            raise ArgumentError(f"unknown swarmcover task config key(s) {unknown}; known: {sorted(_KEYS)}", name=unknown[0])
        super().__init__(name, config)
        self.task = tasks.get(name.lower().replace("_", "-"))

    def env_kwargs(self) -> dict[str, Any]:
        """``SwarmcoverTorchEnv`` keywords (without ``num_envs``, ``seed``, ``device``)."""
        c = copy.deepcopy(self.config)
        shaping = {} if c["reward_scale"] is None else {"reward_scale": c["reward_scale"]}
        return {**self.task.env_kwargs(raster_cell_m=c["raster_cell_m"], **shaping), "action_repeat": c["action_repeat"],
                "threads": c["threads"]}

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any) -> Callable[[], EnvBase]:
        if not continuous_actions:
            raise ArgumentError("swarmcover has continuous actions only (velocity commands)", name="continuous_actions")
        kwargs = self.env_kwargs()
        return lambda: SwarmcoverTorchEnv(num_envs, seed=seed, device=device, **kwargs)

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return int(env.max_decisions)

    def has_render(self, env: EnvBase) -> bool:
        return False

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return dict(env.group_map)

    def observation_spec(self, env: EnvBase) -> Composite:
        spec = env.full_observation_spec_unbatched.clone()
        del spec["state"]
        return spec

    def info_spec(self, env: EnvBase) -> Composite | None:
        return None

    def state_spec(self, env: EnvBase) -> Composite | None:
        return Composite({"state": env.full_observation_spec_unbatched["state"].clone()})

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    @staticmethod
    def env_name() -> str:
        return "swarmcover"


class SwarmcoverTask(Task):
    """BenchMARL's enum of the swarmcover tasks (one member per :func:`swarmcover.tasks.names`)."""

    PAPER_N3 = None
    PAPER_N4 = None
    PAPER_N6 = None
    PAPER_N8 = None
    PAPER_N10 = None
    L_FIELD_N4 = None
    LAKE_N4 = None
    CORRIDOR_N4 = None
    CAMPUS_N6 = None
    PROCEDURAL_N6 = None
    CELLULAR_N6 = None
    FAILURES_N6 = None
    WIND4_N6 = None

    @staticmethod
    def associated_class():
        return SwarmcoverClass

    def get_from_yaml(self, path: str | None = None) -> TaskClass:
        """The task with :data:`DEFAULT_CONFIG` (swarmcover ships no YAML files; ``path`` is refused)."""
        if path is not None:
            raise ArgumentError("swarmcover tasks take their config from get_task(config=...), not YAML", name="path")
        return self.get_task(config=dict(DEFAULT_CONFIG))



# -- trained policies: export and the evaluate adapter -------------------------------------------

#: Files of an exported BenchMARL policy directory.
POLICY_FILE = "policy.pt"
CONFIG_FILE = "config.json"
#: The prefix that names such a directory in ``swarmcover evaluate --policies``.
PREFIX = "benchmarl:"


def export_policy(experiment: Any, out_dir: str, info: dict[str, Any]) -> str:
    """Writes ``experiment.policy`` (the whole TensorDict module) and ``config.json`` (``info``
    plus the observation size) into ``out_dir``; returns the directory."""
    import json
    import os

    import torch

    os.makedirs(out_dir, exist_ok=True)
    torch.save(experiment.policy, os.path.join(out_dir, POLICY_FILE))
    with open(os.path.join(out_dir, CONFIG_FILE), "w") as f:
        json.dump(info, f, indent=2, sort_keys=True)
    return out_dir
