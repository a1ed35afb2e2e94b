"""A native TorchRL environment over the Rust batch: ``SwarmcoverTorchEnv``.

M coverage environments with N drones each, stepped in one engine call
(:class:`swarmcover.vector.BatchCoverageEnv`), with ``batch_size = [M]``, so TorchRL collectors
and BenchMARL use it directly instead of wrapping a single env in a ``SerialEnv``
(measured: ~500 agent-steps/s that way). Needs the ``benchmarl`` extra
(``pip install 'swarmcover[benchmarl]'``: torchrl, tensordict, torch).

Keys (one agent group, ``"drone"``, of the N drones in index order; the leader is ``drone_0``):

=================================  ==============  ===========================================
key                                shape           meaning
=================================  ==============  ===========================================
``("drone", "observation")``       (M, N, D)       each drone's observation (``observation_layout()``)
``("drone", "action")``            (M, N, 3)       normalised velocity command in [−1, 1]
``("drone", "reward")``            (M, N, 1)       the team reward of the env, for every drone
``"state"``                        (M, S)          the env's global state (``CoverageEnv.state()``)
``"done"``, ``"terminated"``,      (M, 1)          episode end (coverage target / max_cycles)
``"truncated"``
=================================  ==============  ===========================================

**Resets.** The batch resets a finished environment at once (the next seed of its own stream),
so a step that ends an episode returns that episode's *final* observation, as TorchRL expects,
and the following partial ``reset`` (``"_reset"`` set for exactly the finished envs, what
collectors do) returns the new episode's first observation. A full ``reset()`` starts new
episodes in every env: the first one with the seed of ``set_seed`` (env ``e`` gets ``seed + e``,
the episode of ``CoverageEnv().reset(seed=seed + e)``), later ones from each env's stream. A
partial reset of an env that is still running raises :class:`swarmcover.ArgumentError` (the
batch has no single-env reset; collectors never ask for one). Everything is deterministic in
the seed: two envs with the same seed and actions give identical tensors (tested).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from .errors import ArgumentError
from .vector import BatchCoverageEnv

__all__ = ["GROUP", "SwarmcoverTorchEnv"]

#: The agent group of every drone.
GROUP = "drone"


class SwarmcoverTorchEnv(EnvBase):
    """``num_envs`` swarmcover environments as one TorchRL env (see the module docs).

    Keywords as for :class:`swarmcover.vector.BatchCoverageEnv` (``n_drones``, ``max_cycles``,
    ``config``, ``action_repeat``, ``threads``, scenario fields such as ``raster_cell_m``);
    ``seed`` is the first full reset's seed (``set_seed`` changes it); ``device`` must be CPU.
    """

    def __init__(self, num_envs: int = 64, seed: int | None = None, device: Any = "cpu", **batch_kwargs: Any):
        if torch.device(device).type != "cpu":
            raise ArgumentError(f"device: the engine runs on the CPU, got {device!r}", name="device")
        self.batch = BatchCoverageEnv(num_envs=num_envs, keep_metrics=True, **batch_kwargs)
        m, n = self.batch.num_envs, self.batch.n_drones
        super().__init__(batch_size=torch.Size([m]), device="cpu")
        self.n_drones = n
        self.agent_names = list(self.batch.possible_agents)
        self.group_map = {GROUP: self.agent_names}
        self._seed = seed
        self._pending = np.zeros(m, dtype=bool)
        self._started = False
        self._make_specs(m, n, self.batch.obs_dim, int(self.batch.engine.state_dim))

    def _make_specs(self, m: int, n: int, obs_dim: int, state_dim: int) -> None:
        self.observation_spec = Composite(
            {GROUP: Composite({"observation": Bounded(-1.0, 1.0, (m, n, obs_dim), dtype=torch.float32)}, shape=(m, n)),
             "state": Unbounded((m, state_dim), dtype=torch.float32)},
            shape=(m,),
        )
        self.action_spec = Composite(
            {GROUP: Composite({"action": Bounded(-1.0, 1.0, (m, n, 3), dtype=torch.float32)}, shape=(m, n))}, shape=(m,))
        self.reward_spec = Composite(
            {GROUP: Composite({"reward": Unbounded((m, n, 1), dtype=torch.float32)}, shape=(m, n))}, shape=(m,))
        self.done_spec = Composite(
            {key: Categorical(2, (m, 1), dtype=torch.bool) for key in ("done", "terminated", "truncated")}, shape=(m,))

    # -- TorchRL hooks -------------------------------------------------------------------------

    def _set_seed(self, seed: int | None) -> None:
        self._seed = seed
        self._started = False

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        want = None if mask is None else mask.reshape(-1).numpy()
        if want is not None and not (want & ~self._pending).any():
            # Only envs whose episode just ended: the batch has already started their next one.
            self._pending &= ~want
        elif want is None or want.all():
            self.batch.reset(seed=None if self._started else self._seed)
            self._started = True
            self._pending[:] = False
        else:
            running = np.flatnonzero(want & ~self._pending).tolist()
            raise ArgumentError(f"reset of running environment(s) {running}: the batch resets an env only when its "
                                "episode ends (or all envs at once)", name="_reset")
        return self._observation_td(self.batch.obs, self._done_zeros())

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = tensordict.get((GROUP, "action")).detach().numpy()
        obs, reward, terminated, truncated = self.batch.step(actions)
        done = terminated | truncated
        if done.any():
            obs = obs.copy()
            obs[done] = self.batch.terminal_obs[done]
            self._pending |= done
        out = self._observation_td(obs, {
            "done": torch.from_numpy(done.copy()).reshape(-1, 1),
            "terminated": torch.from_numpy(terminated.copy()).reshape(-1, 1),
            "truncated": torch.from_numpy(truncated.copy()).reshape(-1, 1),
        })
        r = torch.from_numpy(np.repeat(reward[:, None, None], self.n_drones, axis=1).astype(np.float32))
        out.set((GROUP, "reward"), r)
        return out

    # -- helpers -------------------------------------------------------------------------------

    def _done_zeros(self) -> dict[str, torch.Tensor]:
        m = self.batch.num_envs
        return {k: torch.zeros((m, 1), dtype=torch.bool) for k in ("done", "terminated", "truncated")}

    def _state(self) -> np.ndarray:
        return np.stack([self.batch.state(e) for e in range(self.batch.num_envs)]).astype(np.float32, copy=False)

    def _observation_td(self, obs: np.ndarray, dones: dict[str, torch.Tensor]) -> TensorDict:
        m, n = self.batch.num_envs, self.n_drones
        group = TensorDict({"observation": torch.from_numpy(np.array(obs, dtype=np.float32, copy=True))}, batch_size=(m, n))
        return TensorDict({GROUP: group, "state": torch.from_numpy(self._state()), **dones}, batch_size=(m,))

    def last_episode_metrics(self, env_index: int) -> dict[str, Any] | None:
        """SPEC §4 metrics of env ``env_index``'s last finished episode (``None`` before one ends)."""
        return self.batch.last_episode_metrics(env_index)

    @property
    def max_decisions(self) -> int:
        """Decisions per episode: ⌈max_cycles / action_repeat⌉."""
        return -(-self.batch.max_cycles // self.batch.action_repeat)
