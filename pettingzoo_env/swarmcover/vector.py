"""Batched vector environments over the Rust engine (``swarmcover._engine.BatchWorld``).

M environments with N drones each are stepped in one Rust call (on ``threads`` cores when M ≥ 64; by default every core the process may use); every
drone of every environment is one *sub-env*, with index ``e·N + k`` (environment ``e``, drone
``k``), the layout of SuperSuit's ``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1``: one
policy is shared by all drones (parameter sharing), and sub-env ``e·N + k`` gets drone ``k``'s
reward under ``reward.mode`` (the default ``"shared"``: the team reward of environment ``e``;
``BatchCoverageEnv.agent_reward`` holds them, ``reward`` the team's).

* :class:`BatchCoverageEnv`: the raw batch, numpy in and out, no copies (fastest; the arrays it
  returns are overwritten by the next call).
* :func:`make_sb3_vec_env` / :class:`SB3VecEnv`: a Stable-Baselines3 ``VecEnv`` (imports
  ``stable_baselines3`` only when used: ``pip install "swarmcover[train]"``). ``PPO(..., seed=s)``
  works: environment ``e`` then starts with episode seed ``s + e``.
* :class:`GymVectorEnv`: a Gymnasium ``VectorEnv`` of the same batch (same-step autoreset).
* :func:`supersuit_vec_env`: the SuperSuit path over :class:`swarmcover.CoverageEnv`, for
  comparison and for users who already use it (its limits are listed in its docstring).

**Seeds and auto-reset.** ``reset(seed=s)`` gives environment ``e`` episode seed ``s + e``, the
same episode as ``CoverageEnv().reset(seed=s + e)``. When an episode ends the environment is
reset at once with the next seed of its own stream (``episode_seeds()`` tells which); the final
observation is kept (SB3: ``infos[i]["terminal_observation"]``; Gymnasium: ``infos["final_obs"]``).
With the same seeds the batch is lock-step identical to the single ``ParallelEnv`` (tested).

**Bad input.** Actions follow the one rule of every path (``swarmcover._checks.convert_actions``:
real non-bool dtype, finite, clipped to [−1, 1], then float32), so the batch and the ParallelEnv
take the same numbers. A wrong shape or dtype raises :class:`swarmcover.ArgumentError`, a NaN/inf
:class:`swarmcover.ActionError` naming the environment, the drone and the sub-env index; nothing
moves. Counts and seeds are strict integers (numpy integers work, bools and floats raise
``ArgumentError``); a batch whose estimated memory exceeds the engine's limit raises
``ArgumentError`` naming ``num_envs`` before anything is allocated.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from . import _snapshot
from ._checks import ActionRejected, as_int, as_seed, convert_actions, entropy_seed
from ._engine import BatchWorld
from .config import fleet_can_change, resolve_config
from .errors import ActionError, ArgumentError, StateError

__all__ = [
    "BatchCoverageEnv",
    "GymVectorEnv",
    "SB3VecEnv",
    "default_threads",
    "make_sb3_vec_env",
    "supersuit_vec_env",
]


def default_threads() -> int:
    """Engine threads a batch gets by default: the cores this process may run on (its CPU
    affinity where the OS reports one), at most 64."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return max(1, min(64, cores))


class BatchCoverageEnv:
    """M coverage environments of one config stepped together (numpy in, numpy out).

    Arguments: ``num_envs`` (M), ``n_drones``, ``max_cycles``, ``config`` and any scenario keyword
    as for :class:`swarmcover.CoverageEnv` (e.g. ``raster_cell_m=0.5``), ``threads`` (engine
    threads; results do not depend on it). The default ``None`` takes the cores this process may
    run on (:func:`default_threads`); the engine uses more than one only from
    ``PARALLEL_MIN_ENVS`` = 64 environments on, where a step is long enough to pay for waking a
    second thread (``benches/batch_step.rs``, ``docs/decisions.md``); the batch keeps its worker
    threads between steps (they sleep in between). Pass ``threads=1`` where
    other processes hold the other cores (e.g. a learner on the same machine): every step joins
    the workers, so a worker waiting for the scheduler holds the step up. ``keep_metrics`` (keep the SPEC §4 metrics
    of each finished episode, see :meth:`last_episode_metrics`). ``action_repeat`` (k ≥ 1,
    default 1): every action is held for k engine steps of ``dt_s`` (frame skip); the reward is
    their sum, the observation the one after the last, and an episode that ends part-way stops
    there. ``max_cycles`` still counts engine steps, so an episode has ⌈max_cycles / k⌉ decisions.
    A batch step with ``action_repeat=k`` equals k :class:`~swarmcover.CoverageEnv` steps with the
    same action (tested); the learned baselines train with k = 10 (one decision per second).

    ``step(actions)`` takes float32 ``(M, N, 3)`` or ``(M·N, 3)`` and returns
    ``(obs (M, N, D), reward (M,), terminated (M,), truncated (M,))``; these are the engine's own
    buffers (zero-copy), overwritten by the next call. ``terminal_obs`` holds the final
    observation of environments that finished in the last step.
    """

    def __init__(self, num_envs: int = 64, n_drones: int | None = None, max_cycles: int | None = None, config: Any = None,
                 threads: int | None = None, keep_metrics: bool = False, action_repeat: int = 1, **fields: Any):
        num_envs = as_int(num_envs, "num_envs", 1, 2**32)
        action_repeat = as_int(action_repeat, "action_repeat", 1, 10_000)
        threads = default_threads() if threads is None else as_int(threads, "threads", 1, 4096)
        self._init_kwargs = dict(num_envs=num_envs, n_drones=n_drones, max_cycles=max_cycles, config=config, threads=threads,
                                 keep_metrics=keep_metrics, action_repeat=action_repeat, **fields)
        self.engine = BatchWorld(resolve_config(config, n_drones=n_drones, max_cycles=max_cycles, **fields), num_envs, threads)
        self.engine.keep_metrics = bool(keep_metrics)
        self.engine.action_repeat = action_repeat
        self.config: dict[str, Any] = json.loads(self.engine.config_json())
        self.num_envs = self.engine.num_envs
        self.n_drones = self.engine.n_drones
        self.obs_dim = self.engine.obs_dim
        self.single_observation_space = spaces.Box(-1.0, 1.0, (self.obs_dim,), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.possible_agents = [f"drone_{i}" for i in range(self.n_drones)]
        self._needs_reset = True
        # Zero-copy views of the engine's buffers (the same memory at every step; ``obs`` is a
        # property: the SB3 VecEnv's steps move it to a new buffer).
        self.terminal_obs: np.ndarray = self.engine.terminal_obs
        self.reward: np.ndarray = self.engine.reward
        #: (M, N) each drone's reward under ``reward.mode`` (the team reward in the shared mode).
        self.agent_reward: np.ndarray = self.engine.agent_reward
        self.terminated: np.ndarray = self.engine.terminated
        self.truncated: np.ndarray = self.engine.truncated
        self.coverage: np.ndarray = self.engine.coverage
        #: (M, N) bool: whether each drone of the rows of ``obs`` is in the mission (slots stay
        #: fixed when ``[failures]`` or ``[battery]`` takes drones out or a spare launches; a drone
        #: out holds still).
        self.active: np.ndarray = self.engine.active
        #: Whether a scenario rule can take drones out of the mission or into it (then the vector
        #: envs' infos carry the ``active`` mask).
        self.has_fleet_changes: bool = fleet_can_change(self.config)

    def __reduce__(self):
        # Rebuilt from the constructor arguments (the native handle is not picklable), then
        # restored from a snapshot, so the copy continues every environment where it was.
        return (_rebuild_batch, (self._init_kwargs, self.snapshot()))

    @property
    def num_agents_total(self) -> int:
        """M·N, the number of sub-envs."""
        return self.num_envs * self.n_drones

    @property
    def max_cycles(self) -> int:
        return int(self.engine.max_cycles)

    @property
    def action_repeat(self) -> int:
        """Engine steps each action is held for (see the class docs)."""
        return int(self.engine.action_repeat)

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        value = as_int(value, "max_cycles", 1, 2**64 - 1)
        self.engine.set_max_cycles(value)
        self.config["max_cycles"] = value

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Resets every environment (env ``e`` gets episode seed ``seed + e``); returns ``obs``.

        Without a seed: the first call draws one from OS entropy, later calls continue each
        environment's own seed stream (episode k of env ``e``: ``episode_seed(seed + e, k)``, the
        single env's rule). ``seed`` is an integer in [0, 2^64 − 1], else ``ArgumentError``.
        """
        if seed is not None:
            self.engine.reset(as_seed(seed))
        elif self._needs_reset:
            self.engine.reset(entropy_seed())
        else:
            self.engine.reset(None)
        self._needs_reset = False
        return self.obs

    def step(self, actions: np.ndarray):
        """Steps all environments; see the class docs. Raises before anything moves on bad input."""
        return self._step_converted(self.convert_actions(actions))

    def _check_running(self) -> None:
        if self._needs_reset:
            raise StateError("step() called before reset()")

    @property
    def obs(self) -> np.ndarray:
        """(M, N, D) float32: the observations of the last step or reset (the engine's buffer)."""
        return self.engine.obs

    def _step_sub_envs(self, actions: np.ndarray):
        """One step with converted actions, handed out per sub-env (the SB3 VecEnv's
        ``step_wait``): ``(obs (M, N, D), rewards (M·N,), dones (M·N,), infos, done_envs)``;
        ``obs`` is never written again by the engine, so it needs no copy."""
        self._check_running()
        return self.engine.step_sub_envs(actions)

    def _step_converted(self, actions: np.ndarray):
        """:meth:`step` with actions already through :meth:`convert_actions` (the vector
        wrappers convert in ``step_async`` and must not pay for it twice)."""
        self._check_running()
        self.engine.step(actions)
        return self.obs, self.reward, self.terminated, self.truncated

    def convert_actions(self, actions: Any) -> np.ndarray:
        """``actions`` ((M, N, 3) or (M·N, 3)) as the engine takes them: the one action rule of
        every path (see the module docs). Raises ``ArgumentError`` (shape, dtype) or
        ``ActionError`` naming env, drone and sub-env (NaN/inf)."""
        a = np.asarray(actions)
        m, n = self.num_envs, self.n_drones
        if a.shape != (m, n, 3) and a.shape != (m * n, 3):
            raise ArgumentError(f"actions: expected shape ({m}, {n}, 3) or ({m * n}, 3), got {a.shape}", name="actions")
        try:
            return convert_actions(a)
        except ActionRejected as e:
            if e.index is None:
                raise ArgumentError(e.reason, name="actions") from None
            flat = e.index // 3
            err = ActionError(f"invalid action for env {flat // n} drone {flat % n} (sub-env {flat}): {e.reason}", agent=f"drone_{flat % n}")
            err.agent_index = flat
            raise err from None

    def episode_seeds(self) -> np.ndarray:
        """Episode seed of each environment's running episode, (M,) uint64."""
        return self.engine.episode_seeds()

    def metrics(self, env_index: int) -> dict[str, Any]:
        """SPEC §4 metrics of environment ``env_index``'s running episode."""
        return json.loads(self.engine.metrics_json(as_int(env_index, "env_index", 0)))

    def last_episode_metrics(self, env_index: int) -> dict[str, Any] | None:
        """SPEC §4 metrics of the last finished episode of ``env_index`` (``keep_metrics=True``)."""
        s = self.engine.last_episode_metrics_json(as_int(env_index, "env_index", 0))
        return None if s is None else json.loads(s)

    def state(self, env_index: int) -> np.ndarray:
        return self.engine.state(as_int(env_index, "env_index", 0))

    def quality_rgb(self, env_index: int, width_px: int = 128, height_px: int = 128) -> np.ndarray:
        """An (H, W, 3) uint8 image of env ``env_index``'s best-quality raster (row 0 north)."""
        g = self.engine.quality_image(as_int(env_index, "env_index", 0), as_int(width_px, "width_px", 1), as_int(height_px, "height_px", 1))
        return np.repeat(g[:, :, None], 3, axis=2)

    def close(self) -> None:
        pass

    # ----- snapshots -----

    def snapshot(self, env_index: int | None = None) -> bytes:
        """A checked, versioned blob of every environment (with their episode-seed streams), or
        of environment ``env_index`` (its world and its own episode-seed stream)."""
        if env_index is None:
            fields = {"needs_reset": self._needs_reset}
            return self.engine.snapshot(None, _snapshot.encode_shell(_snapshot.BATCH_FORMAT, fields))
        return self.engine.snapshot(int(env_index), _snapshot.encode_shell(_snapshot.BATCH_FORMAT + ".env", {}))

    def restore(self, blob: bytes, env_index: int | None = None) -> None:
        """Restores :meth:`snapshot` (all environments) or ``snapshot(e)`` into environment
        ``env_index`` of a batch with the same config; ``obs`` holds the restored observations.
        A bad blob raises :class:`swarmcover.ArgumentError` and changes nothing."""
        if env_index is None:
            _snapshot.restore_atomic(self.engine, blob, self._apply_shell)
        else:
            where = {"env_index": int(env_index)}
            _snapshot.restore_atomic(self.engine, blob, lambda raw: _snapshot.decode_shell(raw, _snapshot.BATCH_FORMAT + ".env"), **where)
        self.config["max_cycles"] = int(self.engine.max_cycles)

    def _apply_shell(self, raw: bytes) -> None:
        d = _snapshot.decode_shell(raw, _snapshot.BATCH_FORMAT)
        needs_reset = d.get("needs_reset")
        if not isinstance(needs_reset, bool):
            raise _snapshot.bad("needs_reset is not a bool")
        self._needs_reset = needs_reset


def _rebuild_batch(kwargs: dict[str, Any], blob: bytes | None = None) -> BatchCoverageEnv:
    b = BatchCoverageEnv(**kwargs)
    if blob is not None:
        b.restore(blob)
    return b


def _indices(indices: None | int | Sequence[int], n: int) -> list[int]:
    if indices is None:
        return list(range(n))
    if isinstance(indices, (int, np.integer)):
        indices = [indices]
    out = [as_int(i, "indices") for i in indices]
    for i in out:
        if not 0 <= i < n:
            raise ArgumentError(f"sub-env index {i} out of range 0..{n}", name="indices")
    return out


class _SubEnv:
    """What ``get_attr`` / ``set_attr`` / ``env_method`` see for one sub-env (drone ``k`` of env ``e``)."""

    def __init__(self, batch: BatchCoverageEnv, index: int, render_mode: str | None):
        self._batch = batch
        self.index = index
        self.env_index, self.drone_index = divmod(index, batch.n_drones)
        self.agent = f"drone_{self.drone_index}"
        self.render_mode = render_mode
        self.metadata = {"render_modes": ["rgb_array"], "name": "swarmcover_coverage_v0"}
        self.observation_space = batch.single_observation_space
        self.action_space = batch.single_action_space

    @property
    def config(self) -> dict[str, Any]:
        return self._batch.config

    @property
    def n_drones(self) -> int:
        return self._batch.n_drones

    @property
    def max_cycles(self) -> int:
        return self._batch.max_cycles

    @property
    def episode_seed(self) -> int:
        return int(self._batch.engine.episode_seed(self.env_index))

    def metrics(self) -> dict[str, Any]:
        return self._batch.metrics(self.env_index)

    def last_episode_metrics(self) -> dict[str, Any] | None:
        return self._batch.last_episode_metrics(self.env_index)

    def state(self) -> np.ndarray:
        return self._batch.state(self.env_index)

    def render(self) -> np.ndarray:
        return self._batch.quality_rgb(self.env_index)


#: Attributes that ``set_attr`` may change, and how (they apply to the whole batch).
_SETTABLE = ("max_cycles", "render_mode")


class _VecCore:
    """The parts the SB3 and Gymnasium adapters share: sub-env views, actions, seeds."""

    def _init_core(self, batch: BatchCoverageEnv, render_mode: str | None, copy_obs: bool):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.batch = batch
        self.copy_obs = bool(copy_obs)
        self._subs = [_SubEnv(batch, i, render_mode) for i in range(batch.num_agents_total)]
        self._n_sub = batch.num_agents_total
        self._actions: np.ndarray | None = None

    def _flat_obs(self, obs3: np.ndarray) -> np.ndarray:
        flat = obs3.reshape(self._n_sub, self.batch.obs_dim)
        return flat.copy() if self.copy_obs else flat

    def _check_actions(self, actions: Any) -> np.ndarray:
        a = np.asarray(actions)
        if a.shape != (self._n_sub, 3):
            raise ArgumentError(f"actions must have shape ({self._n_sub}, 3) (num_envs × action dim), got {a.shape}", name="actions")
        return self.batch.convert_actions(a)  # the one action rule

    def _get_attr(self, attr_name: str, indices) -> list[Any]:
        return [getattr(self._subs[i], attr_name) for i in _indices(indices, self._n_sub)]

    def _set_attr(self, attr_name: str, value: Any, indices) -> None:
        idx = _indices(indices, self._n_sub)
        if attr_name not in _SETTABLE:
            raise AttributeError(f"sub-env attribute {attr_name!r} cannot be set (settable: {', '.join(_SETTABLE)})")
        if attr_name == "max_cycles":
            if len(idx) != self._n_sub:
                raise ArgumentError("max_cycles is shared by the whole batch: set it for all sub-envs (indices=None)", name="indices")
            self.batch.max_cycles = value
        else:
            for i in idx:
                self._subs[i].render_mode = value

    def _env_method(self, method_name: str, args, kwargs, indices) -> list[Any]:
        return [getattr(self._subs[i], method_name)(*args, **kwargs) for i in _indices(indices, self._n_sub)]

    def episode_seeds(self) -> np.ndarray:
        """Episode seed of each environment's running episode, (M,)."""
        return self.batch.episode_seeds()


class GymVectorEnv(_VecCore, gymnasium.vector.VectorEnv):
    """A Gymnasium ``VectorEnv`` with one sub-env per drone (``num_envs = M·N``).

    Same-step autoreset (``metadata["autoreset_mode"] = AutoresetMode.SAME_STEP``): a finished
    sub-env's returned observation is already the first of the next episode, the final one is in
    ``infos["final_obs"]`` (masked by ``infos["_final_obs"]``). Infos also carry ``coverage``
    (covered fraction of each sub-env's environment after the step, before any reset).
    With ``[failures]`` or ``[battery]`` the slots stay fixed and ``infos["active"]`` (M·N bool)
    says which drones are in the mission (a spare on the ground is not yet) (a drone out holds still; its observation's ``fleet`` block says so).
    ``copy_obs=False`` returns the engine buffer itself (overwritten by the next step).
    """

    def __init__(self, num_envs: int = 64, render_mode: str | None = None, copy_obs: bool = True, **kwargs: Any):
        from gymnasium.vector import AutoresetMode
        from gymnasium.vector.utils import batch_space

        batch = BatchCoverageEnv(num_envs=num_envs, **kwargs)
        self._init_core(batch, render_mode, copy_obs)
        self.num_envs = self._n_sub
        self.single_observation_space = batch.single_observation_space
        self.single_action_space = batch.single_action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = render_mode
        self.metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": ["rgb_array"]}
        self.closed = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if options is not None and not isinstance(options, dict):
            raise ArgumentError(f"options must be a dict or None, got {type(options).__name__}", name="options")
        if seed is not None:
            seed = as_seed(seed)  # env e then gets seed + e
            self._np_random, _ = gymnasium.utils.seeding.np_random(seed)
            self._np_random_seed = seed
        obs = self.batch.reset(seed)
        return self._flat_obs(obs), {}

    def step(self, actions):
        a = self._check_actions(actions)
        obs, rew, term, trunc = self.batch._step_converted(a)
        n = self.batch.n_drones
        r = self.batch.agent_reward.reshape(-1).astype(np.float64)
        te = np.repeat(term, n)
        tr = np.repeat(trunc, n)
        infos: dict[str, Any] = {"coverage": np.repeat(self.batch.coverage, n).astype(np.float64)}
        if self.batch.has_fleet_changes:
            infos["active"] = self.batch.active.reshape(-1).copy()
        done = te | tr
        if done.any():
            final = np.empty(self._n_sub, dtype=object)
            tflat = self.batch.terminal_obs.reshape(self._n_sub, -1)
            for i in np.flatnonzero(done):
                final[i] = tflat[i].copy()
            infos["final_obs"] = final
            infos["_final_obs"] = done
            infos["final_info"] = {}
        return self._flat_obs(obs), r, te, tr, infos

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self._subs[0].render()

    def call(self, name: str, *args, **kwargs) -> tuple:
        return tuple(self._env_method(name, args, kwargs, None)) if callable(getattr(self._subs[0], name)) else tuple(self._get_attr(name, None))

    def get_attr(self, name: str) -> tuple:
        return tuple(self._get_attr(name, None))

    def set_attr(self, name: str, values) -> None:
        self._set_attr(name, values, None)

    def close_extras(self, **kwargs) -> None:
        self.batch.close()


def _sb3_class():
    """The SB3 VecEnv class (``swarmcover._sb3``), imported on first use: stable_baselines3 is an
    optional extra."""
    try:
        from ._sb3 import SB3VecEnv
    except ImportError as e:  # pragma: no cover - depends on the extra
        raise ImportError('SB3VecEnv needs stable-baselines3: pip install "swarmcover[train]"') from e
    return SB3VecEnv


def make_sb3_vec_env(num_envs: int = 64, **kwargs: Any):
    """The Stable-Baselines3 ``VecEnv`` over ``num_envs`` environments (see ``SB3VecEnv``)."""
    return _sb3_class()(num_envs=num_envs, **kwargs)


def supersuit_vec_env(num_envs: int = 8, base_class: str = "stable_baselines3", num_cpus: int = 0, **env_kwargs: Any):
    """SuperSuit's usual path: ``concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(CoverageEnv(**env_kwargs)), num_envs)``.

    Known limits (SuperSuit 3.11, measured in ``tests/test_sb3.py`` and
    ``benchmarks/vector_throughput.py``):

    * ``PPO(..., seed=s)`` fails with ``AttributeError: 'ConcatVecEnv' object has no attribute
      'seed'`` (SB3 calls ``env.seed(s)``), and so does ``env.reset(seed=s)`` on the SB3 wrapper.
      Workaround: seed the inner env, ``env.venv.reset(seed=s)`` (copy ``c`` gets ``s + c``), call
      ``stable_baselines3.common.utils.set_random_seed(s)`` yourself and build PPO without ``seed``.
    * Every step goes through the per-agent dict API of the ParallelEnv in Python, one env at a
      time: tens of times slower than :func:`make_sb3_vec_env`.
    * ``num_cpus > 1`` forks processes with shared memory (``ProcConcatVec``); it works with this
      env (EzPickle rebuilds the engine) but pays inter-process overhead on 2 cores.
    """
    import supersuit as ss

    from .coverage_v0 import CoverageEnv

    vec = ss.pettingzoo_env_to_vec_env_v1(CoverageEnv(**env_kwargs))
    return ss.concat_vec_envs_v1(vec, num_envs, num_cpus=num_cpus, base_class=base_class)


def __getattr__(name: str):
    if name == "SB3VecEnv":
        return _sb3_class()
    raise AttributeError(f"module 'swarmcover.vector' has no attribute {name!r}")
