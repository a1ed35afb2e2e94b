"""``[failures]``: scheduled and hazard failures, PettingZoo semantics (a failed drone leaves
``agents`` with ``terminations[agent] = True``), the batch's fixed slots with the ``active``
mask, metrics, validated fields, determinism across processes and lock-step with the batch."""


import numpy as np
import pytest
from lockstep import assert_pickled_copy_continues_alike, episode_digest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

from swarmcover import ConfigError, coverage_v0, scenarios, vector
from swarmcover.coverage_v0 import CoverageEnv

FAST = dict(raster_cell_m=0.5)
ONE = {"schedule": [{"agent": 1, "time_s": 2.0}]}
HAZARD = {"schedule": [{"agent": 2, "time_s": 1.0}], "hazard_per_hour": 300.0}


def act(env, rng=None):
    if rng is None:
        return {a: np.array([0.5, -0.5, 0.2], np.float32) for a in env.agents}
    return {a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents}


def test_a_failed_drone_is_terminated_and_leaves_agents():
    env = coverage_v0.parallel_env(n_drones=3, config={"failures": ONE}, **FAST)
    env.reset(seed=1)
    for _ in range(20):
        obs, rew, term, trunc, info = env.step(act(env))
        assert env.agents == env.possible_agents and not any(term.values())
    obs, rew, term, trunc, info = env.step(act(env))  # the step that starts at t = 2 s
    assert term == {"drone_0": False, "drone_1": True, "drone_2": False}
    assert set(obs) == set(rew) == set(info) == set(env.possible_agents)
    assert info["drone_1"]["active"] is False and info["drone_0"]["active"] is True
    assert env.agents == ["drone_0", "drone_2"] and env.possible_agents == ["drone_0", "drone_1", "drone_2"]
    block = next(b for b in env.observation_layout() if b[0] == "fleet")
    assert obs["drone_1"][block[1]] == 0.0 and obs["drone_0"][block[1]] == 1.0
    p = env.engine.states[1].copy()
    obs, rew, term, trunc, info = env.step(act(env))
    assert set(obs) == {"drone_0", "drone_2"}
    np.testing.assert_array_equal(env.engine.states[1], p)
    with pytest.raises(Exception, match="left the mission"):
        env.step({a: np.zeros(3, np.float32) for a in env.possible_agents})
    m = env.metrics()
    assert m["drones_failed"] == 1 and "drones_lost" not in m and m["drones_active"] == 2


def test_the_leader_role_passes_to_the_next_drone():
    env = coverage_v0.parallel_env(n_drones=3, config={"failures": {"schedule": [{"agent": 0, "time_s": 0.5}]}}, **FAST)
    env.reset(seed=2)
    for _ in range(6):
        obs, *_ = env.step(act(env))
    assert env.engine.leader == 1 and env.agents == ["drone_1", "drone_2"]
    assert env.engine.u_max[1][0] == pytest.approx(0.7)
    role = next(b for b in env.observation_layout() if b[0] == "role")[1]
    assert obs["drone_1"][role] == 1.0 and obs["drone_2"][role] == 0.0


def test_the_episode_goes_on_while_any_drone_flies_and_ends_with_the_last():
    sched = {"schedule": [{"agent": k, "time_s": 0.5 + k} for k in range(3)]}
    env = coverage_v0.parallel_env(n_drones=3, config={"failures": sched}, **FAST)
    env.reset(seed=3)
    lens = []
    while env.agents:
        env.step(act(env))
        lens.append(len(env.agents))
    assert lens[-1] == 0 and 2 in lens and 1 in lens
    assert env.engine.phase == "done"


@pytest.mark.parametrize("n", [1, 3])
def test_parallel_api_with_failures(n):
    cfg = {"schedule": [{"agent": n - 1, "time_s": 5.0}], "hazard_per_hour": 100.0}
    parallel_api_test(coverage_v0.parallel_env(n_drones=n, config={"failures": cfg}, **FAST), num_cycles=400)


def test_parallel_api_with_every_feature_at_once():
    """Failures with the communication range, batteries, wind and the cellular field together: a
    failed drone leaves the range terms too (its neighbour slots used to index past the swarm)."""
    cfg = {
        "failures": {"schedule": [{"agent": 0, "time_s": 3.0}, {"agent": 2, "time_s": 6.0}]},
        "comm_range_m": 20.0,
        "battery": {"capacity_wh": 30.0, "spares": 1},
        "wind": {"mean_mps": [0.3, 0.0], "gust_sigma_mps": 0.1, "gust_tau_s": 3.0, "gps_sigma_m": 0.2, "gps_tau_s": 10.0},
        "bandwidth": {"field": "cellular"},
    }
    parallel_api_test(coverage_v0.parallel_env(n_drones=4, config=cfg, **FAST), num_cycles=400)
    env = coverage_v0.parallel_env(n_drones=4, config=cfg, **FAST)
    env.reset(seed=0)
    for _ in range(100):
        env.step({a: env.action_space(a).sample() for a in env.agents})
    m = env.metrics()
    assert m["drones_failed"] == 2 and 0.0 <= m["frames_lost_fraction"] <= 1.0


def test_aec_api_and_seed_with_failures():
    api_test(coverage_v0.env(n_drones=4, config={"failures": HAZARD}, **FAST), num_cycles=400)
    parallel_seed_test(lambda: coverage_v0.parallel_env(n_drones=3, config={"failures": HAZARD}, **FAST), num_cycles=300)


@pytest.mark.parametrize(
    "failures, field",
    [
        ({"schedule": [{"agent": 3, "time_s": 1.0}]}, "failures.schedule[0].agent"),
        ({"schedule": [{"agent": -1, "time_s": 1.0}]}, "failures.schedule"),
        ({"schedule": [{"agent": 1, "time_s": 1.0}, {"agent": 1, "time_s": 3.0}]}, "failures.schedule[1].agent"),
        ({"schedule": [{"agent": 1, "time_s": -2.0}]}, "failures.schedule[0].time_s"),
        ({"schedule": [{"agent": 1, "time_s": 1e9}]}, "failures.schedule[0].time_s"),
        ({"schedule": [{"agent": 1, "time_s": float("nan")}]}, "failures.schedule[0].time_s"),
        ({"hazard_per_hour": -0.1}, "failures.hazard_per_hour"),
        ({"hazard_per_hour": 1e9}, "failures.hazard_per_hour"),
        ({"rate": 1.0}, "failures"),
    ],
)
def test_bad_fields_raise_config_error_naming_them(failures, field):
    with pytest.raises(ConfigError) as e:
        coverage_v0.parallel_env(n_drones=3, config={"failures": failures})
    assert field in str(e.value)


def test_same_seed_same_failures_across_processes_other_seed_differs():
    cfg = {"hazard_per_hour": 200.0}

    def digest(seed):
        return episode_digest(seed, {"failures": cfg})

    a = digest(11)
    assert a == digest(11) and len(a.split()[0]) == 64
    assert digest(12) != a


def test_batch_is_lock_step_with_single_envs_and_masks_active_drones():
    kw = dict(n_drones=3, max_cycles=40, config={"failures": {"schedule": [{"agent": 0, "time_s": 1.0}], "hazard_per_hour": 400.0}}, **FAST)
    m = 3
    batch = vector.BatchCoverageEnv(m, **kw)
    obs = batch.reset(seed=70)
    assert batch.active.shape == (m, 3) and batch.active.all()
    singles = [CoverageEnv(**kw) for _ in range(m)]
    agents = singles[0].possible_agents
    for e, env in enumerate(singles):
        o, _ = env.reset(seed=70 + e)
        np.testing.assert_array_equal(obs[e], np.stack([o[a] for a in agents]))
    rng = np.random.default_rng(1)
    seen_out = False
    for t in range(100):  # auto-resets and failures
        acts = rng.uniform(-1, 1, (m, 3, 3)).astype(np.float32)
        obs, rew, term, trunc = batch.step(acts)
        for e, env in enumerate(singles):
            was = list(env.agents)
            o, r, te, tr, _ = env.step({a: acts[e, k] for k, a in enumerate(agents) if a in was})
            assert rew[e] == np.float32(r[was[0]]), (t, e)
            if not env.agents:
                assert term[e] or trunc[e]
                o, _ = env.reset(seed=int(batch.episode_seeds()[e]))
            else:
                np.testing.assert_array_equal(batch.active[e], [a in env.agents for a in agents], err_msg=f"step {t} env {e}")
                seen_out |= len(env.agents) < 3
            for k, a in enumerate(agents):
                if a in o:
                    np.testing.assert_array_equal(obs[e, k], o[a], err_msg=f"step {t} env {e} {a}")
    assert seen_out


def test_vector_envs_carry_the_active_mask():
    kw = dict(n_drones=3, max_cycles=200, config={"failures": ONE}, **FAST)
    g = vector.GymVectorEnv(2, **kw)
    g.reset(seed=4)
    for _ in range(21):
        _, _, _, _, infos = g.step(np.zeros((6, 3), np.float32))
    np.testing.assert_array_equal(infos["active"], [True, False, True] * 2)
    plain = vector.GymVectorEnv(1, n_drones=3, **FAST)
    plain.reset(seed=4)
    assert "active" not in plain.step(np.zeros((3, 3), np.float32))[4]


def test_pickle_mid_episode_keeps_the_failures():
    env = coverage_v0.parallel_env(n_drones=4, config={"failures": HAZARD}, **FAST)
    env.reset(seed=5)
    for _ in range(15):
        env.step(act(env))
    assert_pickled_copy_continues_alike(env)


def test_failures_off_by_default_keeps_the_layout():
    plain = coverage_v0.parallel_env(n_drones=3)
    assert "fleet" not in [b[0] for b in plain.observation_layout()]
    assert "failures" not in plain.engine.rule_names()


def test_failures_scenario_is_shipped_and_valid():
    assert "failures" in scenarios.names()
    env = coverage_v0.parallel_env(scenario="failures", **FAST)
    assert env.config["n_drones"] == 6 and env.config["failures"]["schedule"]


@pytest.mark.parametrize("policy", ["random", "iid_random", "frontier"])
def test_bench_policies_play_on_past_a_failure(policy):
    """The bench/evaluate runner hands policies only the drones still flying."""
    from swarmcover.bench import run_episode

    cfg = {"failures": {"schedule": [{"agent": 1, "time_s": 0.5}]}}
    r = run_episode(dict(n_drones=3, max_cycles=40, config=cfg), policy, seed=0)
    assert r["metrics"]["steps"] == 40 and r["metrics"]["drones_failed"] == 1
