"""The lock-step check shared by the batch tests: a ``BatchCoverageEnv`` against one
``CoverageEnv`` per slot, stepped with the same actions (EnvPool's style of test)."""

from __future__ import annotations

from typing import Callable

import numpy as np


def assert_lockstep(batch, singles, seed: int, steps: int, actions: Callable[[int], np.ndarray],
                    each: Callable[..., None] | None = None, label: str = "") -> int:
    """Resets ``batch`` with ``seed`` and single env e with ``seed + e``, then steps all of them
    ``steps`` times with ``actions(t)`` (shape (M, N, 3)): observations, team rewards and, where an
    episode ends, the batch's terminal observation equal the single envs' (which are then reset to
    the batch's next episode seed). ``each(t, e, env, term, trunc, te, tr)`` adds checks per env
    and step. Returns the number of auto-resets."""
    obs = batch.reset(seed=seed)
    agents = singles[0].possible_agents
    for e, env in enumerate(singles):
        o, _ = env.reset(seed=seed + e)
        np.testing.assert_array_equal(obs[e], np.stack([o[a] for a in agents]))
    resets = 0
    for t in range(steps):
        acts = actions(t)
        obs, rew, term, trunc = batch.step(acts)
        for e, env in enumerate(singles):
            o, r, te, tr, _ = env.step({a: acts[e, k] for k, a in enumerate(agents)})
            assert rew[e] == np.float32(r[agents[0]]), (t, e)
            single = np.stack([o[a] for a in agents])
            if te[agents[0]] or tr[agents[0]]:
                np.testing.assert_array_equal(batch.terminal_obs[e], single)
                o, _ = env.reset(seed=int(batch.episode_seeds()[e]))
                single = np.stack([o[a] for a in agents])
                resets += 1
            np.testing.assert_array_equal(obs[e], single, err_msg=f"{label}step {t} env {e}")
            if each is not None:
                each(t, e, env, term, trunc, te, tr)
    return resets
