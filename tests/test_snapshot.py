"""Snapshots and pickling: a restored (or unpickled) env continues bit for bit like the
uninterrupted one, in-process and in another process; bad blobs raise our error and change
nothing; the reference policy and the batch follow."""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys

import cloudpickle
import numpy as np
import pytest

import swarmcover
from swarmcover import coverage_v0
from swarmcover.vector import BatchCoverageEnv


def _actions(env, rng):
    return {a: rng.uniform(-1.1, 1.1, 3).astype(np.float32) for a in env.possible_agents}


def _trace(env, seed, steps):
    """Steps with seeded random actions; after the end, continues with unseeded resets.
    Returns everything observable, with floats as exact bytes."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        if not env.agents:
            obs, infos = env.reset()
            out.append(("reset", {a: o.tobytes() for a, o in obs.items()}, repr(infos)))
        obs, rew, term, trunc, infos = env.step(_actions(env, rng))
        out.append(({a: o.tobytes() for a, o in obs.items()}, repr(rew), term, trunc, repr(infos)))
    out.append((repr(env.metrics()), env.state().tobytes(), env.positions().tobytes()))
    return out


def _env(**kw):
    env = coverage_v0.parallel_env(n_drones=3, **kw)
    env.reset(seed=4)
    rng = np.random.default_rng(1)
    for _ in range(120):
        env.step(_actions(env, rng))
    return env


@pytest.mark.parametrize("kw", [{}, {"max_cycles": 160}, {"bandwidth_field": "smooth", "config": {"no_fly_random": {"count": 2}}}])
def test_restore_continues_bit_for_bit(kw):
    env = _env(**kw)
    blob = env.snapshot()
    expected = _trace(env, 7, 150)  # crosses the end and an unseeded reset when max_cycles=160
    fresh = coverage_v0.parallel_env(n_drones=3, **kw)
    fresh.restore(blob)
    assert _trace(fresh, 7, 150) == expected
    env.restore(blob)  # the same env, after it moved on
    assert _trace(env, 7, 150) == expected


@pytest.mark.parametrize("copier", [
    lambda e: pickle.loads(pickle.dumps(e)),
    lambda e: cloudpickle.loads(cloudpickle.dumps(e)),
    copy.deepcopy,
])
def test_pickle_and_deepcopy_continue_mid_episode(copier):
    env = _env()
    twin = copier(env)
    assert twin.agents == env.agents and twin is not env
    assert _trace(twin, 3, 60) == _trace(env, 3, 60)


def test_unpickled_env_continues_identically_in_another_process():
    env = _env()
    blob = pickle.dumps(env)
    expected = _trace(env, 9, 80)
    child = (
        "import pickle, sys; sys.path.insert(0, %r); import test_snapshot as t; "
        "env = pickle.loads(sys.stdin.buffer.read()); sys.stdout.buffer.write(pickle.dumps(t._trace(env, 9, 80)))"
    ) % str(__import__("pathlib").Path(__file__).parent)
    res = subprocess.run([sys.executable, "-c", child], input=blob, capture_output=True, timeout=600)
    assert res.returncode == 0, res.stderr.decode()
    assert pickle.loads(res.stdout) == expected


def test_the_seed_stream_and_the_phase_travel():
    env = coverage_v0.parallel_env(n_drones=3, max_cycles=5)
    before = env.snapshot()  # never reset: restoring it means "needs reset" again
    env.reset(seed=11)
    for _ in range(5):
        env.step(_actions(env, np.random.default_rng(0)))
    assert env.agents == []
    done = env.snapshot()
    twin = pickle.loads(pickle.dumps(env))
    assert twin.agents == []
    with pytest.raises(swarmcover.StateError):
        twin.step(_actions(env, np.random.default_rng(0)))
    o1, _ = env.reset()
    o2, _ = twin.reset()
    assert all(np.array_equal(o1[a], o2[a]) for a in o1)
    env.restore(before)
    assert env.agents == [] and env.engine.phase == "needs_reset"
    with pytest.raises(swarmcover.StateError):
        env.state()
    env.restore(done)
    assert env.engine.phase == "done"


def _bad(env, blob, words):
    before = env.snapshot()
    with pytest.raises(swarmcover.ArgumentError) as e:
        env.restore(blob)
    assert e.value.name == "snapshot"
    assert all(w in str(e.value) for w in words), str(e.value)
    assert env.snapshot() == before  # unchanged


def test_bad_blobs_raise_our_error_and_leave_the_env_unchanged():
    env = _env()
    blob = env.snapshot()
    env.step(_actions(env, np.random.default_rng(2)))
    _bad(env, blob[:100], ["truncated"])
    _bad(env, b"", ["not a swarmcover snapshot"])
    _bad(env, "text", ["expected bytes"])
    flipped = bytearray(blob)
    flipped[len(blob) // 2] ^= 1
    _bad(env, bytes(flipped), ["corrupted"])
    other = coverage_v0.parallel_env(n_drones=4)
    other.reset(seed=0)
    _bad(env, other.snapshot(), ["config mismatch"])
    versioned = bytearray(blob)
    versioned[8] = 99
    _bad(env, bytes(versioned), ["version 99"])
    _bad(env, env.engine.snapshot(), ["CoverageEnv"])  # the bare engine: no shell state
    rng = np.random.default_rng(5)
    for _ in range(50):
        _bad(env, rng.bytes(int(rng.integers(0, 300))), [])


def test_snapshot_size_at_the_default_config():
    env = coverage_v0.parallel_env()
    env.reset(seed=0)
    start = len(env.snapshot())
    rng = np.random.default_rng(0)
    for _ in range(2000):
        env.step(_actions(env, rng))
    mid = len(env.snapshot())
    print(f"default config: {start} bytes after reset, {mid} bytes after 2000 steps")
    assert start < 10_000 and mid < 2_000_000


def _reference_run(k, total, roundtrip):
    env = coverage_v0.parallel_env(n_drones=4)
    policy = swarmcover.ReferencePolicy(env)
    obs, _ = env.reset(seed=2)
    policy.reset()
    trace = []
    for t in range(total):
        if t == k and roundtrip:
            env, policy = roundtrip((env, policy))
        obs, rew, *_ = env.step(policy.act(obs))
        trace.append((env.positions().tobytes(), rew["drone_0"]))
    return trace, env.metrics(), policy.stats["state"]


@pytest.mark.parametrize("roundtrip", [lambda x: pickle.loads(pickle.dumps(x)), copy.deepcopy])
def test_reference_policy_round_trip_equals_the_uninterrupted_run(roundtrip):
    assert _reference_run(150, 300, roundtrip) == _reference_run(150, 300, None)


def test_reference_policy_refuses_a_replay_it_cannot_make():
    env = coverage_v0.parallel_env(n_drones=3)
    policy = swarmcover.ReferencePolicy(env)
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        obs, *_ = env.step(policy.act(obs))
    env.step(_actions(env, np.random.default_rng(0)))  # a step the policy did not choose
    blob = pickle.dumps(policy)
    with pytest.raises(swarmcover.StateError, match="re-create"):
        pickle.loads(blob)


def _batch_trace(b, seed, steps):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        obs, rew, te, tr = b.step(rng.uniform(-1, 1, (b.num_envs, b.n_drones, 3)).astype(np.float32))
        out.append((obs.tobytes(), rew.tobytes(), te.tobytes(), tr.tobytes(), b.episode_seeds().tobytes()))
    return out


def test_batch_snapshots_continue_in_lock_step():
    kw = dict(num_envs=3, n_drones=3, max_cycles=70, raster_cell_m=0.5)
    b = BatchCoverageEnv(**kw)
    b.reset(seed=5)
    _batch_trace(b, 0, 90)
    every, one = b.snapshot(), b.snapshot(1)
    obs_then = b.obs.copy()
    expected = _batch_trace(b, 1, 100)
    c = BatchCoverageEnv(**kw)
    c.restore(every)
    assert np.array_equal(c.obs, obs_then)
    assert _batch_trace(c, 1, 100) == expected
    d = pickle.loads(pickle.dumps(b))  # the batch pickles through its snapshot too
    assert _batch_trace(d, 2, 30) == _batch_trace(b, 2, 30)
    # One environment restored into a batch that moved on: its rows match again.
    c.restore(every)
    _batch_trace(c, 3, 10)
    c.restore(one, env_index=1)
    assert np.array_equal(c.obs[1], obs_then[1])
    with pytest.raises(swarmcover.ArgumentError):
        c.restore(one)  # a one-environment blob is not a whole-batch blob
    with pytest.raises(swarmcover.ArgumentError):
        c.restore(every, env_index=0)
