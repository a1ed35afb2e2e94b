"""The scripted and learned baselines: the frontier follower, uniform i.i.d. actions, and a
saved SB3 PPO model as a policy.

One definition, used by ``swarmcover evaluate``, ``baselines/evaluate.py`` and
``benchmarks/score_check.py``. ``frontier`` and ``iid_random`` are registered in
:data:`swarmcover.bench.POLICIES`; a PPO model is a :class:`PPOFactory` (picklable, so it runs
on worker processes), made from a path by :func:`ppo_factory`.
"""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

__all__ = ["FrontierPolicy", "IIDRandomPolicy", "PPOPolicy", "PPOFactory", "frontier", "iid_random",
           "ppo_label", "ppo_factory", "checked_ppo_factory", "is_model_path"]


class IIDRandomPolicy:
    """Uniform i.i.d. actions in [−1, 1]³ every step (``action_space.sample()``-style, seeded):
    the "random actions" of the throughput benchmarks. Its drones barely move (a random walk of
    0.1 s steps), so it is a floor, unlike ``random`` (random waypoints held 2–20 s)."""

    def __init__(self, env: Any, seed: int | None = None):
        self.rng = np.random.default_rng(None if seed is None else [int(seed), 0x11D])
        self.agents = list(env.possible_agents)

    def act(self, observations):
        agents = [a for a in self.agents if a in observations]
        a = self.rng.uniform(-1.0, 1.0, (len(agents), 3)).astype(np.float32)
        return {ag: a[i] for i, ag in enumerate(agents)}


def iid_random(env: Any, seed: int | None = None) -> IIDRandomPolicy:
    return IIDRandomPolicy(env, seed)


class FrontierPolicy:
    """A scripted heuristic on the observation alone: fly at full speed along the observation's
    frontier direction (the nearest unfinished block of the drone's Voronoi cell, see
    ``rust/engine/src/frontier.rs``) and climb or sink toward the reference altitude H(b) (17)
    with a proportional law on the observed altitude error. It shows what the observation makes
    possible without learning; it ignores neighbours, stitching and separation."""

    def __init__(self, env: Any, seed: int | None = None):
        self.agents = list(env.possible_agents)
        layout = {name: start for name, start, _stop, _ in env.unwrapped.observation_layout()}
        self.f0 = layout["frontier"]  # valid, u_x, u_y, distance
        self.alt_err = layout["altitude_error"]

    def act(self, observations):
        out = {}
        for a in self.agents:
            if a in observations:
                o = observations[a]
                out[a] = np.array([o[self.f0 + 1], o[self.f0 + 2], np.clip(-10.0 * o[self.alt_err], -1.0, 1.0)], np.float32)
        return out


def frontier(env: Any, seed: int | None = None) -> FrontierPolicy:
    return FrontierPolicy(env, seed)


class PPOPolicy:
    """A saved SB3 PPO model acting for every drone of a CoverageEnv (shared policy,
    deterministic actions).

    A model trained with ``action_repeat = k`` (``config.json`` beside ``model.zip``; 1 when
    absent) decides every k-th step and its action is held in between, exactly as in training
    (``swarmcover.vector.BatchCoverageEnv``)."""

    def __init__(self, env: Any, path: str, model: bytes | None = None, action_repeat: int | None = None):
        import io

        from stable_baselines3 import PPO

        self.model = PPO.load(io.BytesIO(model) if model is not None else path, device="cpu")
        self.agents = list(env.possible_agents)
        if self.model.observation_space.shape != env.observation_space(self.agents[0]).shape:
            raise ValueError(f"{path}: model observations {self.model.observation_space.shape} do not fit the env's")
        self.action_repeat = _action_repeat(path) if action_repeat is None else int(action_repeat)
        self._held: dict[str, np.ndarray] = {}
        self._t = 0

    def act(self, observations):
        agents = [a for a in self.agents if a in observations]
        if self._t % self.action_repeat == 0 or any(a not in self._held for a in agents):
            obs = np.stack([observations[a] for a in agents])
            act, _ = self.model.predict(obs, deterministic=True)
            self._held = {a: act[i] for i, a in enumerate(agents)}
        self._t += 1
        return {a: self._held[a] for a in agents}


def _action_repeat(path: str) -> int:
    cfg = os.path.join(os.path.dirname(os.path.abspath(path)), "config.json")
    if not os.path.exists(cfg):
        return 1
    with open(cfg) as f:
        return int(json.load(f).get("action_repeat", 1))


class PPOFactory:
    """Picklable ``factory(env, seed)`` for ``bench.run_suite`` (also in worker processes).

    :meth:`payload` is the model's bytes (and action repeat) to ship to Ray workers once;
    :meth:`shipped` is the factory that plays from them instead of reading ``path``."""

    def __init__(self, path: str, label: str, shipped: dict[str, Any] | None = None):
        self.path = path
        self.__name__ = label
        self._shipped = shipped

    def payload(self) -> dict[str, Any]:
        with open(self.path, "rb") as f:
            return {"model": f.read(), "action_repeat": _action_repeat(self.path)}

    def shipped(self, payload: dict[str, Any]) -> PPOFactory:
        return PPOFactory(self.path, self.__name__, payload)

    def observation_size(self) -> int:
        """The number of observation features the saved model takes (read from the zip's
        ``data`` entry, without loading torch)."""
        return _saved_observation_size(self.path)

    def __call__(self, env: Any, seed: int | None = None) -> PPOPolicy:
        import torch

        torch.set_num_threads(1)
        if self._shipped is not None:
            return PPOPolicy(env, self.path, self._shipped["model"], self._shipped["action_repeat"])
        return PPOPolicy(env, self.path)


def _saved_observation_size(path: str) -> int:
    import zipfile

    with zipfile.ZipFile(path) as z:
        data = json.loads(z.read("data"))
    shape = data["observation_space"]["_shape"]
    return int(np.prod(shape))


def ppo_label(path: str) -> str:
    """The name a saved model is reported under: its directory (``ppo_n3_seed0``)."""
    d = os.path.basename(os.path.dirname(os.path.abspath(path)))
    return d if d else os.path.splitext(os.path.basename(path))[0]


def is_model_path(spec: str) -> bool:
    """Whether ``spec`` names a saved model (a ``.zip`` or a directory holding ``model.zip``)."""
    return spec.endswith(".zip") or os.path.isdir(spec)


def ppo_factory(spec: str) -> PPOFactory:
    """A :class:`PPOFactory` for ``model.zip`` or a directory holding one."""
    path = os.path.join(spec, "model.zip") if os.path.isdir(spec) else spec
    return PPOFactory(path, ppo_label(path))


def checked_ppo_factory(spec: str) -> PPOFactory:
    """:func:`ppo_factory`; a missing model file is an :class:`~swarmcover.ArgumentError`."""
    from ..errors import ArgumentError

    factory = ppo_factory(spec)
    if not os.path.isfile(factory.path):
        raise ArgumentError(f"policy {spec!r}: no such model file {factory.path}", name="policies")
    return factory
