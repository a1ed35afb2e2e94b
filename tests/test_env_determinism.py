"""Same config and seed: bit-identical trajectories, in this process and across processes;
another seed differs. Pickling round trip (EzPickle)."""

import hashlib
import pickle
import subprocess
import sys

import cloudpickle
import numpy as np

from swarmcover import coverage_v0

SCRIPT = r"""
import hashlib, sys, numpy as np
from swarmcover import coverage_v0
seed = int(sys.argv[1])
env = coverage_v0.parallel_env(n_drones=4, bandwidth_field=sys.argv[2])
obs, _ = env.reset(seed=seed)
rng = np.random.default_rng(seed + 1000)
h = hashlib.sha256()
for _ in range(400):
    acts = {a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents}
    obs, rew, term, trunc, info = env.step(acts)
    for a in env.possible_agents:
        h.update(obs[a].tobytes())
        h.update(np.float64(rew[a]).tobytes())
    h.update(env.engine.states.tobytes())
print(h.hexdigest())
"""


def digest(seed, field="uniform_grid"):
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(seed), field], capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_same_seed_is_bit_identical_across_processes():
    for field in ("uniform_grid", "smooth", "cellular"):
        a, b = digest(7, field), digest(7, field)
        assert a == b and len(a) == 64
        assert digest(8, field) != a


def trajectory(env, seed, steps=200):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(steps):
        obs, rew, *_ = env.step({a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents})
        rows.append(np.concatenate([obs[a] for a in env.possible_agents] + [[rew["drone_0"]]]))
    return np.array(rows)


def test_same_seed_in_process_and_reseed_after_play():
    env = coverage_v0.parallel_env(n_drones=3)
    t1 = trajectory(env, 3)
    trajectory(env, 99, 50)
    t2 = trajectory(env, 3)
    assert np.array_equal(t1, t2)
    assert not np.array_equal(t1, trajectory(env, 4))


def test_unseeded_resets_continue_the_stream():
    env = coverage_v0.parallel_env(n_drones=3)
    env.reset(seed=5)
    b1 = env.engine.bandwidth_grid(10, 10)
    env.reset()
    b2 = env.engine.bandwidth_grid(10, 10)
    assert not np.array_equal(b1, b2)
    env2 = coverage_v0.parallel_env(n_drones=3)
    env2.reset(seed=5)
    env2.reset()
    assert np.array_equal(env2.engine.bandwidth_grid(10, 10), b2)


def test_pickle_and_cloudpickle_round_trip():
    env = coverage_v0.parallel_env(n_drones=5, bandwidth_field="smooth", max_cycles=321)
    for dumps, loads in ((pickle.dumps, pickle.loads), (cloudpickle.dumps, cloudpickle.loads)):
        clone = loads(dumps(env))
        assert clone.config == env.config and clone.max_cycles == 321
        assert np.array_equal(trajectory(clone, 1, 50), trajectory(env, 1, 50))
    aec = coverage_v0.env(n_drones=2)
    clone = cloudpickle.loads(cloudpickle.dumps(aec))
    clone.reset(seed=0)
    assert clone.agents == ["drone_0", "drone_1"]
