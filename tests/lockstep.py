"""Checks shared by the batch and fleet tests: the lock-step check of a ``BatchCoverageEnv``
against one ``CoverageEnv`` per slot, stepped with the same actions (EnvPool's style of test),
and the digest of an episode played in a fresh process (determinism across processes)."""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any, Callable

import numpy as np

_EPISODE = """
import hashlib, json, sys
import numpy as np
from swarmcover import coverage_v0
env = coverage_v0.parallel_env(n_drones=5, raster_cell_m=0.5, config=json.loads(sys.argv[2]))
obs, _ = env.reset(seed=int(sys.argv[1]))
rng = np.random.default_rng(3)
h = hashlib.sha256()
for _ in range(400):
    if not env.agents:
        break
    obs, rew, term, *_ = env.step({a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents})
    for a in sorted(obs):
        h.update(obs[a].tobytes())
        h.update(np.float64(rew[a]).tobytes())
        h.update(bytes([term[a]]))
    h.update(env.engine.states.tobytes())
print(h.hexdigest(), json.dumps(env.metrics().get(sys.argv[3])), len(env.agents))
"""


def episode_digest(seed: int, config: dict[str, Any], metric: str = "") -> str:
    """Plays 400 steps of random actions (N = 5, 0.5 m raster, ``config``) in a fresh process and
    returns the digest of its observations, rewards, terminations and states, then the final
    value of ``metric`` and the number of agents left."""
    args = [sys.executable, "-c", _EPISODE, str(seed), json.dumps(config), metric]
    return subprocess.run(args, capture_output=True, text=True, check=True).stdout.strip()


def assert_lockstep(batch, singles, seed: int, steps: int, actions: Callable[[int], np.ndarray],
                    each: Callable[..., None] | None = None, label: str = "") -> int:
    """Resets ``batch`` with ``seed`` and single env e with ``seed + e``, then steps all of them
    ``steps`` times with ``actions(t)`` (shape (M, N, 3)): observations, team rewards and, where an
    episode ends, the batch's terminal observation equal the single envs' (which are then reset to
    the batch's next episode seed). ``each(t, e, env, term, trunc, te, tr)`` adds checks per env
    and step. Returns the number of auto-resets.

    With a fleet that changes (``[failures]``, ``[battery]``) a single env takes actions only
    from its ``agents``, so the batch's rows of the other slots are zeroed first (the action a
    spare launching in the step flies, as the single env gives it); the batch's ``active`` mask
    must equal the single env's ``agents``, and the observations of the agents a single env
    returns must equal the batch's rows."""
    obs = batch.reset(seed=seed)
    agents = singles[0].possible_agents
    for e, env in enumerate(singles):
        o, _ = env.reset(seed=seed + e)
        np.testing.assert_array_equal(obs[e], np.stack([o.get(a, obs[e, k]) for k, a in enumerate(agents)]))
    resets = 0
    for t in range(steps):
        acts = np.array(actions(t), copy=True)
        for e, env in enumerate(singles):
            acts[e, [a not in env.agents for a in agents]] = 0.0
        obs, rew, term, trunc = batch.step(acts)
        for e, env in enumerate(singles):
            was = list(env.agents)
            o, r, te, tr, _ = env.step({a: acts[e, k] for k, a in enumerate(agents) if a in was})
            first = next(iter(r))
            assert rew[e] == np.float32(r[first]), (t, e)
            rows = [k for k, a in enumerate(agents) if a in o]
            single = np.stack([o[agents[k]] for k in rows])
            if not env.agents:
                assert term[e] or trunc[e], (t, e)
                np.testing.assert_array_equal(batch.terminal_obs[e][rows], single)
                o, _ = env.reset(seed=int(batch.episode_seeds()[e]))
                rows = [k for k, a in enumerate(agents) if a in o]
                single = np.stack([o[agents[k]] for k in rows])
                resets += 1
            np.testing.assert_array_equal(obs[e][rows], single, err_msg=f"{label}step {t} env {e}")
            np.testing.assert_array_equal(batch.active[e], [a in env.agents for a in agents], err_msg=f"{label}step {t} env {e}")
            if each is not None:
                each(t, e, env, term, trunc, te, tr)
    return resets


def assert_pickled_copy_continues_alike(env, steps: int = 100) -> None:
    """Pickles ``env`` mid-episode and steps it and its copy ``steps`` more times (or to the end)
    with the same random actions: the agents, observations and final metrics agree."""
    import pickle

    copy = pickle.loads(pickle.dumps(env))
    assert copy.agents == env.agents
    rng_a, rng_b = np.random.default_rng(0), np.random.default_rng(0)
    for _ in range(steps):
        if not env.agents:
            break
        a = env.step({x: rng_a.uniform(-1, 1, 3).astype(np.float32) for x in env.agents})
        b = copy.step({x: rng_b.uniform(-1, 1, 3).astype(np.float32) for x in copy.agents})
        assert copy.agents == env.agents
        for k in a[0]:
            np.testing.assert_array_equal(a[0][k], b[0][k])
    assert copy.metrics() == env.metrics()
