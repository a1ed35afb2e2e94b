"""The native batch (``swarmcover.vector``): lock-step identity with the single ParallelEnv across
auto-resets, thread-count and cross-process determinism, zero-copy buffers, bad input, the
Gymnasium VectorEnv adapter. (SB3 and SuperSuit are in test_sb3.py.)"""

import hashlib
import os
import pickle
import weakref
import subprocess
import sys

import numpy as np
import pytest

import swarmcover
from swarmcover import ActionError, ArgumentError, StateError, vector
from swarmcover.coverage_v0 import CoverageEnv

from lockstep import assert_lockstep

KW = dict(n_drones=3, raster_cell_m=0.5, max_cycles=12)


def _random_actions(rng, m, n):
    return rng.uniform(-1.3, 1.3, (m, n, 3)).astype(np.float32)


@pytest.mark.parametrize("field", ["uniform_grid", "smooth", "cellular"])
def test_batch_is_lock_step_identical_to_parallel_env_across_auto_reset(field):
    m, steps = 4, 30  # 30 steps with max_cycles=12: two auto-resets per env
    batch = vector.BatchCoverageEnv(m, bandwidth_field=field, **KW)
    singles = [CoverageEnv(bandwidth_field=field, **KW) for _ in range(m)]
    agents = singles[0].possible_agents
    rng = np.random.default_rng(0)

    def flags_and_steps(t, e, env, term, trunc, te, tr):
        assert bool(term[e]) == te[agents[0]] and bool(trunc[e]) == tr[agents[0]]
        assert batch.metrics(e)["steps"] == env.metrics()["steps"]

    resets = assert_lockstep(batch, singles, 50, steps, lambda t: _random_actions(rng, m, 3), flags_and_steps)
    assert resets == 2 * m
    # Each env's episodes were seeded from its own stream: all distinct.
    assert len(set(batch.episode_seeds().tolist())) == m


def test_action_repeat_equals_held_actions_in_the_parallel_env():
    """``action_repeat=k``: one batch step = k ParallelEnv steps with the same action (reward
    summed in float64, then float32), stopping where an episode ends (12 is not a multiple of 5)."""
    m, k = 3, 5
    with pytest.raises(ArgumentError, match="action_repeat"):
        vector.BatchCoverageEnv(m, action_repeat=0, **KW)
    batch = vector.BatchCoverageEnv(m, action_repeat=k, **KW)
    assert batch.engine.action_repeat == k
    obs = batch.reset(seed=9)
    singles = [CoverageEnv(**KW) for _ in range(m)]
    agents = singles[0].possible_agents
    for e, env in enumerate(singles):
        env.reset(seed=9 + e)
    rng = np.random.default_rng(2)
    ends = 0
    for t in range(8):
        acts = _random_actions(rng, m, 3)
        obs, rew, term, trunc = batch.step(acts)
        for e, env in enumerate(singles):
            total, done = 0.0, False
            for _ in range(k):
                o, r, te, tr, _ = env.step({a: acts[e, i] for i, a in enumerate(agents)})
                total += float(r[agents[0]])
                done = te[agents[0]] or tr[agents[0]]
                if done:
                    break
            assert rew[e] == np.float32(total), (t, e)
            assert bool(term[e] or trunc[e]) == done
            if done:
                assert env.metrics()["steps"] == 12
                np.testing.assert_array_equal(batch.terminal_obs[e], np.stack([o[a] for a in agents]))
                o, _ = env.reset(seed=int(batch.episode_seeds()[e]))
                ends += 1
            np.testing.assert_array_equal(obs[e], np.stack([o[a] for a in agents]), err_msg=f"step {t} env {e}")
    assert ends == 2 * m  # 12 steps = decisions of 5, 5, 2


def _trajectory(threads, m=131):  # above the engine's 128-env threshold for threading
    b = vector.BatchCoverageEnv(m, threads=threads, **KW)
    b.reset(seed=3)
    rng = np.random.default_rng(1)
    h = hashlib.sha256()
    for _ in range(40):
        obs, rew, term, trunc = b.step(_random_actions(rng, m, 3))
        for x in (obs, rew, term, trunc, b.terminal_obs):
            h.update(x.tobytes())
    return h.hexdigest()


def test_results_do_not_depend_on_thread_count():
    ref = _trajectory(1)
    assert _trajectory(2) == ref
    assert _trajectory(5) == ref
    assert _trajectory(None) == ref  # the default: every core of the process


def test_default_threads_are_the_process_cores():
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert vector.default_threads() == max(1, min(64, cores))
    assert vector.BatchCoverageEnv(2, **KW).engine.threads == vector.default_threads()
    assert vector.BatchCoverageEnv(2, threads=1, **KW).engine.threads == 1


def test_bit_identical_across_processes():
    code = "import sys; sys.path.insert(0, sys.argv[1]); import test_vector as t; print(t._trajectory(2))"
    out = subprocess.run([sys.executable, "-c", code, str(__import__("pathlib").Path(__file__).parent)], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == _trajectory(2)


def test_buffers_are_zero_copy_and_shaped():
    b = vector.BatchCoverageEnv(5, **KW)
    obs = b.reset(seed=0)
    assert obs.shape == (5, 3, b.obs_dim) and obs.dtype == np.float32
    assert obs is b.engine.obs
    o2, rew, term, trunc = b.step(np.zeros((15, 3), np.float32))  # flat (M·N, 3) accepted too
    assert o2 is obs and np.shares_memory(o2, b.engine.obs)
    assert rew.shape == (5,) and rew.dtype == np.float32
    assert term.dtype == np.bool_ and trunc.dtype == np.bool_
    assert b.single_observation_space.contains(obs[0, 0])
    # float64 and Fortran-ordered actions are accepted (converted, values rounded to float32).
    b.step(np.asfortranarray(np.full((5, 3, 3), 0.25)))
    assert (b.coverage > 0).all()


def test_sub_env_dones_follow_the_env_flags():
    """``sub_env_dones()`` (what the SB3 VecEnv's ``step_wait`` uses) against the numpy it
    replaces: per drone its env's ``terminated | truncated``, a new empty dict per sub-env, the
    finished envs' indices; on steps with and without finished envs, across auto-resets."""
    m, n = 5, 3
    env = vector.BatchCoverageEnv(num_envs=m, n_drones=n, max_cycles=4)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    seen_done = 0
    for _ in range(9):
        env.step(rng.uniform(-1, 1, (m, n, 3)).astype(np.float32))
        dones, infos, done_envs = env.engine.sub_env_dones()
        done_env = env.terminated | env.truncated
        assert dones.dtype == np.bool_ and dones.shape == (m * n,)
        np.testing.assert_array_equal(dones, np.repeat(done_env, n))
        assert done_envs == [int(e) for e in np.flatnonzero(done_env)]
        assert len(infos) == m * n and all(type(i) is dict and not i for i in infos)
        assert len({id(i) for i in infos}) == m * n  # distinct objects: a consumer may write one
        seen_done += len(done_envs)
    assert seen_done > 0


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork (POSIX)")
def test_step_sub_envs_hands_out_observations_no_later_call_writes():
    """``step_sub_envs`` (the SB3 VecEnv's step): the same results as ``step`` bit for bit, in
    lock-step across auto-resets and a fleet that changes; every observation array it hands out
    keeps its values through later steps of both kinds, a reset and a restore; buffers the
    caller dropped are reused (no new array per step); a bad action moves nothing."""
    kw = dict(KW, max_cycles=7, config={"failures": {"schedule": [{"agent": 1, "time_s": 0.3}], "hazard_per_hour": 3000.0}})
    m, n = 4, 3
    fused, plain = vector.BatchCoverageEnv(m, **kw), vector.BatchCoverageEnv(m, **kw)
    fused.reset(seed=5)
    plain.reset(seed=5)
    rng = np.random.default_rng(1)
    kept, earlier, reused, fleet_changed = [], [], 0, False
    for t in range(30):
        a = fused.convert_actions(_random_actions(rng, m, n))
        obs, rew, dones, infos, done_envs = fused._step_sub_envs(a)
        plain.step(a)
        assert obs is fused.obs and obs.shape == (m, n, fused.obs_dim)
        np.testing.assert_array_equal(obs, plain.obs)
        np.testing.assert_array_equal(rew, plain.agent_reward.reshape(-1))
        np.testing.assert_array_equal(fused.active, plain.active)
        assert rew.dtype == np.float32 and not np.shares_memory(rew, fused.agent_reward)
        np.testing.assert_array_equal(dones, np.repeat(plain.terminated | plain.truncated, n))
        assert done_envs == [int(e) for e in np.flatnonzero(plain.terminated | plain.truncated)]
        assert len(infos) == m * n
        fleet_changed |= not plain.active.all()
        if t < 10:
            kept.append((obs, obs.copy()))
        else:
            reused += any(obs is r() for r in earlier)
            earlier.append(weakref.ref(obs))
        del obs  # of the later steps only the one in `fused.obs` stays referenced
    assert fleet_changed
    assert reused >= 15, "buffers the caller dropped are written again instead of new ones"
    last = fused.obs
    kept.append((last, last.copy()))
    snap = fused.engine.snapshot(1)
    fused.step(a)  # an in-place step after a handed-out one
    assert fused.obs is not last
    fused.engine.restore(snap, 1)
    fused.reset(seed=9)
    a[1, 2, 0] = np.nan
    before = fused.obs.copy()
    with pytest.raises(ActionError, match="env 1 drone 2"):
        fused._step_sub_envs(a)
    np.testing.assert_array_equal(fused.obs, before)
    for handed, values in kept:
        np.testing.assert_array_equal(handed, values)
    a[1, 2, 0] = 0.0
    fused._step_sub_envs(a)  # still usable


def test_a_forked_child_steps_the_threaded_batch_it_inherited():
    """A threaded batch keeps its worker threads between steps; a fork copies the batch but not
    the threads, so the child's step must start its own (not wait on threads that are not
    there) and give the parent's result."""
    import time

    b = vector.BatchCoverageEnv(64, n_drones=3, threads=2)  # 64 envs: the threaded path
    b.reset(seed=5)
    a = np.random.default_rng(1).uniform(-1, 1, (64, 3, 3)).astype(np.float32)
    b.step(a)  # starts the worker threads
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child reports through the pipe
        code = 1
        try:
            b.step(a)
            os.write(w, hashlib.sha256(b.obs.tobytes()).hexdigest().encode())
            code = 0
        finally:
            os._exit(code)
    os.close(w)
    deadline = time.monotonic() + 120
    while (done := os.waitpid(pid, os.WNOHANG))[0] == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    if done[0] == 0:
        os.kill(pid, 9)
        os.waitpid(pid, 0)
        pytest.fail("the forked child's threaded step did not finish in 120 s")
    with os.fdopen(r, "rb") as f:
        child = f.read().decode()
    assert os.waitstatus_to_exitcode(done[1]) == 0
    b.step(a)
    assert child == hashlib.sha256(b.obs.tobytes()).hexdigest()


def test_bad_input_names_env_and_drone_and_moves_nothing():
    b = vector.BatchCoverageEnv(4, **KW)
    with pytest.raises(StateError):
        b.step(np.zeros((4, 3, 3), np.float32))
    b.reset(seed=1)
    before = b.obs.copy()
    steps_before = b.engine.step_counts().copy()
    a = np.zeros((4, 3, 3), np.float32)
    a[2, 1, 0] = np.nan
    with pytest.raises(ActionError, match="env 2 drone 1") as ei:
        b.step(a)
    assert ei.value.agent_index == 7
    a[2, 1, 0] = np.inf
    with pytest.raises(ActionError, match="sub-env 7"):
        b.step(a)
    with pytest.raises(ArgumentError, match=r"expected shape \(4, 3, 3\)"):
        b.step(np.zeros((4, 3, 2), np.float32))
    with pytest.raises(ArgumentError, match="real numbers"):
        b.step(np.full((4, 3, 3), "x"))
    np.testing.assert_array_equal(b.obs, before)
    np.testing.assert_array_equal(b.engine.step_counts(), steps_before)
    with pytest.raises(ArgumentError):
        b.metrics(4)
    with pytest.raises(ArgumentError):
        b.reset(seed=-1)
    with pytest.raises(ArgumentError):
        vector.BatchCoverageEnv(0, **KW)
    with pytest.raises(swarmcover.ConfigError):
        vector.BatchCoverageEnv(2, n_drones=0)
    b.step(np.zeros((4, 3, 3), np.float32))  # still usable


def test_unseeded_resets_differ_and_continue_streams():
    b = vector.BatchCoverageEnv(3, **KW)
    b.reset(seed=9)
    assert b.episode_seeds().tolist() == [9, 10, 11]
    b.reset()
    s1 = b.episode_seeds().tolist()
    b.reset()
    s2 = b.episode_seeds().tolist()
    assert len(set(s1 + s2)) == 6
    b2 = vector.BatchCoverageEnv(3, **KW)
    b2.reset(seed=9)
    b2.reset()
    assert b2.episode_seeds().tolist() == s1


def test_keep_metrics_and_max_cycles_and_pickle():
    b = vector.BatchCoverageEnv(2, keep_metrics=True, **KW)
    b.max_cycles = 5
    b.reset(seed=0)
    for _ in range(5):
        _, _, _, trunc = b.step(np.ones((2, 3, 3), np.float32))
    assert trunc.all()
    m = b.last_episode_metrics(0)
    assert m["steps"] == 5 and 0 < m["coverage"] < 1
    assert b.metrics(0)["steps"] == 0  # auto-reset happened
    c = pickle.loads(pickle.dumps(b))
    assert isinstance(c, vector.BatchCoverageEnv) and c.num_envs == 2 and c.engine is not b.engine
    assert c.quality_rgb(0, 16, 8).shape == (8, 16, 3)


def test_gymnasium_vector_env_same_step_autoreset():
    import gymnasium
    from gymnasium.vector import AutoresetMode

    env = vector.GymVectorEnv(3, **KW)
    assert isinstance(env, gymnasium.vector.VectorEnv)
    assert env.num_envs == 9 and env.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert env.observation_space.shape == (9, env.single_observation_space.shape[0])
    obs, info = env.reset(seed=4)
    assert env.observation_space.contains(obs)
    single = CoverageEnv(**KW)
    o, _ = single.reset(seed=5)  # env 1 = sub-envs 3..5
    np.testing.assert_array_equal(obs[3:6], np.stack([o[a] for a in single.possible_agents]))
    rng = np.random.default_rng(2)
    for t in range(12):
        a = env.action_space.sample() if t else rng.uniform(-1, 1, (9, 3)).astype(np.float32)
        obs, rew, term, trunc, info = env.step(a)
        o, r, te, tr, _ = single.step({f"drone_{k}": a[3 + k] for k in range(3)})
        assert rew.shape == (9,) and rew[3] == np.float32(r["drone_0"]) and (rew[3:6] == rew[3]).all()
        assert info["coverage"].shape == (9,)
    assert trunc.all() and not term.any()
    assert info["_final_obs"].all()
    np.testing.assert_array_equal(info["final_obs"][4], o["drone_1"])
    assert env.get_attr("agent")[:4] == ("drone_0", "drone_1", "drone_2", "drone_0")
    assert env.call("metrics")[0]["steps"] == 0
    with pytest.raises(ArgumentError, match=r"shape \(9, 3\)"):
        env.step(np.zeros((3, 3), np.float32))
    env.close()


def test_vector_module_does_not_import_sb3_or_torch():
    code = "import sys, swarmcover; swarmcover.vector.BatchCoverageEnv(2, n_drones=3); swarmcover.vector.GymVectorEnv(2); " \
           "print('stable_baselines3' in sys.modules, 'torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]
