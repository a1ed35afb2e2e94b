"""An RLlib-trained model as a policy: ``swarmcover evaluate --policies rllib:CHECKPOINT``.

``CHECKPOINT`` is a directory written by ``baselines/train_rllib.py`` (``Algorithm.save_to_path``
plus ``swarmcover_policy.json``: the policy layout, action repeat and observation size). The
adapter loads the RL modules it needs (``learner_group/learner/rl_module/<module>``, RLlib's
``RLModule.from_checkpoint``), maps ``drone_0`` to ``leader`` and the others to ``follower`` for
the ``role`` layout (every drone to ``shared`` otherwise), and acts deterministically (the mean of
the action distribution, clipped to [−1, 1]) every ``action_repeat`` engine steps, holding it in
between, as in training. Torch runs on one thread, so actions do not depend on the machine's
core count. Needs the ``ray`` extra; reading the metadata does not.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from .bench.baselines import HeldActionPolicy, unpack_files
from .errors import ArgumentError

__all__ = ["META_FILE", "RLlibFactory", "RLlibPolicy", "rllib_factory", "write_meta", "module_dir"]

#: What ``baselines/train_rllib.py`` writes beside RLlib's checkpoint files.
META_FILE = "swarmcover_policy.json"


def module_dir(checkpoint: str, module_id: str) -> str:
    """Where RLlib's ``Algorithm.save_to_path`` puts one RL module."""
    return os.path.join(checkpoint, "learner_group", "learner", "rl_module", module_id)


def write_meta(checkpoint: str, layout: str, modules: tuple[str, ...], action_repeat: int, observation_size: int,
               env_kwargs: Mapping[str, Any]) -> None:
    with open(os.path.join(checkpoint, META_FILE), "w", encoding="utf-8") as f:
        json.dump({"layout": layout, "modules": list(modules), "action_repeat": int(action_repeat),
                   "observation_size": int(observation_size), "env_kwargs": dict(env_kwargs)}, f, indent=1)


def _read_meta(checkpoint: str) -> dict[str, Any]:
    path = os.path.join(checkpoint, META_FILE)
    try:
        with open(path, encoding="utf-8") as f:
            meta = json.load(f)
        layout, modules = meta["layout"], list(meta["modules"])
        int(meta["action_repeat"]), int(meta["observation_size"])
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ArgumentError(f"policy rllib:{checkpoint}: not a checkpoint of baselines/train_rllib.py ({path}: {e})",
                            name="policies") from None
    if layout not in ("shared", "role") or not modules:
        raise ArgumentError(f"policy rllib:{checkpoint}: bad layout {layout!r} in {path}", name="policies")
    for m in modules:
        if not os.path.isdir(module_dir(checkpoint, m)):
            raise ArgumentError(f"policy rllib:{checkpoint}: module {m!r} is missing ({module_dir(checkpoint, m)})",
                                name="policies")
    return meta


def rllib_factory(checkpoint: str) -> RLlibFactory:
    """The factory for ``rllib:CHECKPOINT``, labelled by the directory's name (a checkpoint
    saved as ``.../NAME/checkpoint`` is labelled ``NAME``)."""
    path = os.path.abspath(checkpoint)
    meta = _read_meta(path)
    base = os.path.basename(path)
    label = os.path.basename(os.path.dirname(path)) if base.startswith("checkpoint") else base
    return RLlibFactory(path, f"rllib_{label}", meta)


class RLlibFactory:
    """Picklable ``factory(env, seed)``; :meth:`payload` holds the module files for Ray workers."""

    def __init__(self, checkpoint: str, label: str, meta: dict[str, Any], files: dict[str, bytes] | None = None):
        self.checkpoint = checkpoint
        self.__name__ = label
        self.meta = meta
        self._files = files

    def observation_size(self) -> int:
        return int(self.meta["observation_size"])

    def payload(self) -> dict[str, bytes]:
        """Every file of the modules the policy uses, by path relative to the checkpoint."""
        files = {}
        for m in self.meta["modules"]:
            root = module_dir(self.checkpoint, m)
            for name in sorted(os.listdir(root)):
                with open(os.path.join(root, name), "rb") as f:
                    files[os.path.relpath(os.path.join(root, name), self.checkpoint)] = f.read()
        return files

    def shipped(self, files: dict[str, bytes]) -> RLlibFactory:
        return RLlibFactory(self.checkpoint, self.__name__, self.meta, files)

    def __call__(self, env: Any, seed: int | None = None) -> RLlibPolicy:
        root = self.checkpoint if self._files is None else unpack_files(self._files)
        return RLlibPolicy(env, _modules(root, tuple(self.meta["modules"])), self.meta)


#: Loaded modules per process, by checkpoint directory (a sweep builds one policy per episode).
_LOADED: dict[tuple[str, tuple[str, ...]], dict[str, Any]] = {}


def _modules(root: str, module_ids: tuple[str, ...]) -> dict[str, Any]:
    key = (root, module_ids)
    if key not in _LOADED:
        import torch
        from ray.rllib.core.rl_module.rl_module import RLModule

        torch.set_num_threads(1)
        _LOADED[key] = {m: RLModule.from_checkpoint(module_dir(root, m)) for m in module_ids}
    return _LOADED[key]


class RLlibPolicy(HeldActionPolicy):
    """RL modules acting for every drone of a CoverageEnv (deterministic, held ``action_repeat``
    engine steps)."""

    def __init__(self, env: Any, modules: dict[str, Any], meta: Mapping[str, Any]):
        super().__init__(env, int(meta["action_repeat"]))
        size = int(env.observation_space(self.agents[0]).shape[0])
        if size != int(meta["observation_size"]):
            raise ValueError(f"RLlib model takes {meta['observation_size']} observation features, the env gives {size}")
        role = meta["layout"] == "role"
        self.module_of = {a: ("leader" if i == 0 else "follower") if role else "shared" for i, a in enumerate(self.agents)}
        self.modules = modules

    def decide(self, obs: np.ndarray, agents: list[str]) -> np.ndarray:
        out = np.zeros((len(agents), 3), dtype=np.float32)
        for m in dict.fromkeys(self.module_of[a] for a in agents):
            rows = [i for i, a in enumerate(agents) if self.module_of[a] == m]
            out[rows] = self._actions(self.modules[m], obs[rows])
        return out

    @staticmethod
    def _actions(module: Any, obs: np.ndarray) -> np.ndarray:
        import torch

        with torch.no_grad():
            out = module.forward_inference({"obs": torch.from_numpy(np.asarray(obs, dtype=np.float32))})
            dist = module.get_inference_action_dist_cls().from_logits(out["action_dist_inputs"])
            act = dist.to_deterministic().sample().numpy()
        return np.clip(act, -1.0, 1.0).astype(np.float32)
