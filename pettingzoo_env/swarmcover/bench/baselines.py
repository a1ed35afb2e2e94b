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

__all__ = ["FrontierPolicy", "IIDRandomPolicy", "HeldActionPolicy", "PPOPolicy", "PPOFactory", "BenchmarlPolicy",
           "BenchmarlFactory", "BENCHMARL_PREFIX", "frontier", "iid_random", "ppo_label", "ppo_factory", "checked_ppo_factory",
           "is_model_path", "is_benchmarl_spec", "benchmarl_factory", "checked_benchmarl_factory",
           "unpack_files"]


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


class HeldActionPolicy:
    """A shared policy over every drone that decides every ``action_repeat``-th step and holds
    its actions in between, exactly as the batch trains with ``action_repeat = k``
    (``swarmcover.vector.BatchCoverageEnv``). Subclasses implement ``decide(obs (n, D)) ->
    actions (n, 3)`` for the drones present, in agent order."""

    def __init__(self, env: Any, action_repeat: int):
        self.agents = list(env.possible_agents)
        self.action_repeat = int(action_repeat)
        self._held: dict[str, np.ndarray] = {}
        self._t = 0

    def decide(self, obs: np.ndarray, agents: list[str]) -> np.ndarray:
        raise NotImplementedError

    def act(self, observations):
        agents = [a for a in self.agents if a in observations]
        if self._t % self.action_repeat == 0 or any(a not in self._held for a in agents):
            act = self.decide(np.stack([observations[a] for a in agents]), agents)
            self._held = {a: act[i] for i, a in enumerate(agents)}
        self._t += 1
        return {a: self._held[a] for a in agents}


class PPOPolicy(HeldActionPolicy):
    """A saved SB3 PPO model acting for every drone of a CoverageEnv (shared policy,
    deterministic actions); ``action_repeat`` from ``config.json`` beside ``model.zip`` (1 when
    absent)."""

    def __init__(self, env: Any, path: str, model: bytes | None = None, action_repeat: int | None = None):
        import io

        from stable_baselines3 import PPO

        super().__init__(env, _action_repeat(path) if action_repeat is None else action_repeat)
        self.model = PPO.load(io.BytesIO(model) if model is not None else path, device="cpu")
        if self.model.observation_space.shape != env.observation_space(self.agents[0]).shape:
            raise ValueError(f"{path}: model observations {self.model.observation_space.shape} do not fit the env's")

    def decide(self, obs: np.ndarray, agents: list[str]) -> np.ndarray:
        act, _ = self.model.predict(obs, deterministic=True)
        return act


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


# -- BenchMARL policies (exported by baselines/train_benchmarl.py) ------------------------------

#: ``--policies benchmarl:DIR`` names a directory written by ``swarmcover.benchmarl.export_policy``.
BENCHMARL_PREFIX = "benchmarl:"


def _benchmarl_info(directory: str) -> dict[str, Any]:
    with open(os.path.join(directory, "config.json")) as f:
        return json.load(f)


class BenchmarlPolicy(HeldActionPolicy):
    """An exported BenchMARL policy (MAPPO, IPPO, MASAC, …) acting for every drone,
    deterministically (the distribution's mode), one decision every ``action_repeat`` steps.

    With shared parameters (BenchMARL's default) each drone's action depends only on its own
    observation, so the drones are fed in groups of the trained swarm size (zero-padded), and a
    policy trained with N drones plays any N; with per-agent parameters N must match."""

    def __init__(self, env: Any, directory: str):
        import torch

        info = _benchmarl_info(directory)
        super().__init__(env, int(info.get("action_repeat", 1)))
        self.group_size = int(info["n_drones"])
        self.obs_dim = int(info["obs_dim"])
        if env.observation_space(self.agents[0]).shape != (self.obs_dim,):
            raise ValueError(f"{directory}: policy observations ({self.obs_dim},) do not fit the env's")
        if not info.get("share_policy_params", True) and len(self.agents) != self.group_size:
            raise ValueError(f"{directory}: per-agent parameters for {self.group_size} drones, the env has {len(self.agents)}")
        self.module = torch.load(os.path.join(directory, "policy.pt"), map_location="cpu", weights_only=False)

    def decide(self, obs: np.ndarray, agents: list[str]) -> np.ndarray:
        import torch
        from tensordict import TensorDict
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        idx = [self.agents.index(a) for a in agents]
        g = self.group_size
        rows = -(-len(self.agents) // g)
        full = np.zeros((rows * g, self.obs_dim), dtype=np.float32)
        full[idx] = obs
        td = TensorDict({("drone", "observation"): torch.from_numpy(full.reshape(rows, g, self.obs_dim))}, batch_size=[rows])
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            act = self.module(td).get(("drone", "action")).reshape(rows * g, -1).numpy()
        return np.clip(act[idx], -1.0, 1.0)


class BenchmarlFactory:
    """Picklable ``factory(env, seed)`` for an exported BenchMARL policy directory;
    :meth:`payload` holds its two files for Ray workers."""

    def __init__(self, directory: str, label: str):
        self.path = directory
        self.__name__ = label

    def payload(self) -> dict[str, bytes]:
        files = {}
        for name in ("policy.pt", "config.json"):
            with open(os.path.join(self.path, name), "rb") as f:
                files[name] = f.read()
        return files

    def shipped(self, files: dict[str, bytes]) -> BenchmarlFactory:
        return BenchmarlFactory(unpack_files(files), self.__name__)

    def observation_size(self) -> int:
        return int(_benchmarl_info(self.path)["obs_dim"])

    def __call__(self, env: Any, seed: int | None = None) -> BenchmarlPolicy:
        import torch

        torch.set_num_threads(1)
        return BenchmarlPolicy(env, self.path)


def is_benchmarl_spec(spec: str) -> bool:
    """Whether ``spec`` is ``benchmarl:DIR``."""
    return spec.startswith(BENCHMARL_PREFIX)


def benchmarl_factory(spec: str) -> BenchmarlFactory:
    """The factory of ``benchmarl:DIR``, reported under the directory's name."""
    directory = os.path.abspath(spec[len(BENCHMARL_PREFIX):])
    return BenchmarlFactory(directory, os.path.basename(directory.rstrip(os.sep)))


def checked_benchmarl_factory(directory: str) -> BenchmarlFactory:
    """:func:`benchmarl_factory` of ``benchmarl:DIRECTORY``; a missing export is an
    :class:`~swarmcover.ArgumentError`."""
    from ..errors import ArgumentError

    bm = benchmarl_factory(BENCHMARL_PREFIX + directory)
    for f in ("policy.pt", "config.json"):
        if not os.path.isfile(os.path.join(bm.path, f)):
            raise ArgumentError(f"policy benchmarl:{directory}: no {f} in {bm.path} (export it with "
                                "baselines/train_benchmarl.py)", name="policies")
    return bm


def unpack_files(files: dict[str, bytes]) -> str:
    """Writes shipped model files (relative path → bytes) once per process into a temporary
    directory named by their hash (a second policy from the same payload reuses it); returns it."""
    import hashlib
    import tempfile

    digest = hashlib.sha256(b"".join(k.encode() + v for k, v in sorted(files.items()))).hexdigest()[:16]
    root = os.path.join(tempfile.gettempdir(), f"swarmcover-model-{os.getpid()}-{digest}")
    if not os.path.isdir(root):
        for rel, data in files.items():
            os.makedirs(os.path.join(root, os.path.dirname(rel)), exist_ok=True)
            with open(os.path.join(root, rel), "wb") as f:
                f.write(data)
    return root
