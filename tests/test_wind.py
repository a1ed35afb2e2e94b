"""``[wind]``: mean wind and gusts in the dynamics, GPS error on what observations and the
reference controller see; validated fields, determinism across processes, lock-step batch,
snapshots, the shipped ``windy`` scenario."""

import pickle
import subprocess
import sys

import numpy as np
import pytest

import swarmcover
from swarmcover import ConfigError, coverage_v0, scenarios, vector
from swarmcover.coverage_v0 import CoverageEnv

WIND = {"mean_mps": [0.4, -0.2], "gust_sigma_mps": 0.3, "gust_sigma_z_mps": 0.05, "gust_tau_s": 2.0,
        "gps_sigma_m": 0.5, "gps_sigma_z_m": 0.2, "gps_tau_s": 5.0}
FAST = dict(raster_cell_m=0.5)


def still(env, steps):
    """Zero actions for ``steps`` steps."""
    for _ in range(steps):
        env.step({a: np.zeros(3, np.float32) for a in env.agents})


def test_mean_wind_drifts_a_hovering_swarm_and_calm_air_does_not():
    calm = coverage_v0.parallel_env(n_drones=3, **FAST)
    windy = coverage_v0.parallel_env(n_drones=3, config={"wind": {"mean_mps": [0.5, 0.0]}}, **FAST)
    for env in (calm, windy):
        env.reset(seed=1)
    start = windy.engine.states.copy()
    still(calm, 50)
    still(windy, 50)
    np.testing.assert_array_equal(calm.engine.states, start)
    # 5 s at 0.5 m/s east: 2.5 m (to rounding), nothing north or up.
    np.testing.assert_allclose(windy.engine.states[:, 0] - start[:, 0], 2.5, atol=1e-9)
    np.testing.assert_array_equal(windy.engine.states[:, 1:], start[:, 1:])


def test_keywords_and_defaults():
    env = coverage_v0.parallel_env(n_drones=3, wind_mean_mps=[1.0, 0.0], wind_gps_sigma_m=0.2, **FAST)
    assert env.config["wind"]["mean_mps"] == [1.0, 0.0] and env.config["wind"]["gps_sigma_m"] == 0.2
    assert coverage_v0.parallel_env(n_drones=3).config["wind"]["mean_mps"] == [0.0, 0.0]
    assert "wind" not in coverage_v0.parallel_env(n_drones=3).engine.rule_names()
    assert "wind" in env.engine.rule_names()


@pytest.mark.parametrize(
    "wind, field",
    [
        ({"mean_mps": [float("nan"), 0.0]}, "wind.mean_mps[0]"),
        ({"mean_mps": [0.0, 80.0]}, "wind.mean_mps[1]"),
        ({"gust_sigma_mps": -0.5, "gust_tau_s": 1.0}, "wind.gust_sigma_mps"),
        ({"gust_sigma_mps": 0.5, "gust_tau_s": 0.0}, "wind.gust_tau_s"),
        ({"gps_sigma_m": 1e6}, "wind.gps_sigma_m"),
        ({"gps_tau_s": -1.0, "gps_sigma_m": 1.0}, "wind.gps_tau_s"),
        ({"gusts": 1.0}, "wind"),
    ],
)
def test_bad_fields_raise_config_error_naming_them(wind, field):
    with pytest.raises(ConfigError) as exc:
        coverage_v0.parallel_env(n_drones=3, config={"wind": wind})
    assert field in str(exc.value)


def test_gps_error_reaches_observations_not_the_truth():
    exact = coverage_v0.parallel_env(n_drones=3, **FAST)
    noisy = coverage_v0.parallel_env(n_drones=3, config={"wind": {"gps_sigma_m": 1.0, "gps_tau_s": 0.0}}, **FAST)
    o1, _ = exact.reset(seed=2)
    o2, _ = noisy.reset(seed=2)
    np.testing.assert_array_equal(exact.engine.states, noisy.engine.states)
    assert not np.array_equal(noisy.engine.measured_states, noisy.engine.states)
    np.testing.assert_array_equal(exact.engine.measured_states, exact.engine.states)
    assert not np.array_equal(o1["drone_0"][:2], o2["drone_0"][:2])
    err = np.abs(noisy.engine.measured_states - noisy.engine.states)[:, :2]
    assert 0.0 < err.max() < 6.0  # σ = 1 m
    # Every observation still lies in the unit box.
    for o in o2.values():
        assert np.all(np.abs(o) <= 1.0)


SCRIPT = r"""
import hashlib, json, sys, numpy as np
from swarmcover import coverage_v0
env = coverage_v0.parallel_env(n_drones=4, raster_cell_m=0.5, config={"wind": json.loads(sys.argv[2])})
obs, _ = env.reset(seed=int(sys.argv[1]))
rng = np.random.default_rng(3)
h = hashlib.sha256()
for _ in range(300):
    obs, rew, *_ = env.step({a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents})
    for a in env.possible_agents:
        h.update(obs[a].tobytes())
        h.update(np.float64(rew[a]).tobytes())
    h.update(env.engine.states.tobytes())
print(h.hexdigest())
"""


def test_same_seed_same_wind_across_processes():
    import json

    def digest(seed):
        out = subprocess.run([sys.executable, "-c", SCRIPT, str(seed), json.dumps(WIND)], capture_output=True, text=True, check=True)
        return out.stdout.strip()

    a = digest(11)
    assert a == digest(11) and len(a) == 64
    assert digest(12) != a


def test_batch_is_lock_step_with_single_envs_under_wind():
    kw = dict(n_drones=3, max_cycles=12, config={"wind": WIND}, **FAST)
    m = 3
    batch = vector.BatchCoverageEnv(m, **kw)
    obs = batch.reset(seed=70)
    singles = [CoverageEnv(**kw) for _ in range(m)]
    agents = singles[0].possible_agents
    for e, env in enumerate(singles):
        o, _ = env.reset(seed=70 + e)
        np.testing.assert_array_equal(obs[e], np.stack([o[a] for a in agents]))
    rng = np.random.default_rng(1)
    for t in range(30):  # two auto-resets per env
        acts = rng.uniform(-1, 1, (m, 3, 3)).astype(np.float32)
        obs, rew, term, trunc = batch.step(acts)
        for e, env in enumerate(singles):
            o, r, te, tr, _ = env.step({a: acts[e, k] for k, a in enumerate(agents)})
            assert rew[e] == np.float32(r[agents[0]]), (t, e)
            if te[agents[0]] or tr[agents[0]]:
                o, _ = env.reset(seed=int(batch.episode_seeds()[e]))
            np.testing.assert_array_equal(obs[e], np.stack([o[a] for a in agents]), err_msg=f"step {t} env {e}")


def test_pickle_mid_episode_continues_the_gusts():
    env = coverage_v0.parallel_env(n_drones=3, config={"wind": WIND}, **FAST)
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    acts = [{a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.possible_agents} for _ in range(80)]
    for a in acts[:40]:
        env.step(a)
    copy = pickle.loads(pickle.dumps(env))
    for a in acts[40:]:
        o1, *_ = env.step(a)
        o2, *_ = copy.step(a)
        for k in o1:
            np.testing.assert_array_equal(o1[k], o2[k])
    np.testing.assert_array_equal(env.engine.states, copy.engine.states)
    np.testing.assert_array_equal(env.engine.measured_states, copy.engine.measured_states)


def test_reference_flies_on_measured_states_and_replays_after_pickle():
    env = coverage_v0.parallel_env(scenario="windy", n_drones=3, **FAST)
    obs, _ = env.reset(seed=0)
    policy = swarmcover.ReferencePolicy(env)
    for _ in range(300):
        obs, *_ = env.step(policy.act(obs))
    stats = policy.stats
    # Noisy positions make a few linearised QPs infeasible (the fallback input then flies).
    assert stats["steps"] == 300 and stats["fallbacks"] <= 0.05 * stats["solves"], stats
    assert env.metrics()["coverage"] > 0.02
    env2, policy2 = pickle.loads(pickle.dumps((env, policy)))
    a1, a2 = policy.act(obs), policy2.act(obs)
    for k in a1:
        np.testing.assert_array_equal(a1[k], a2[k])


def test_windy_scenario_is_shipped_and_valid():
    assert "windy" in scenarios.names()
    cfg = scenarios.load("windy")["wind"]
    assert cfg["mean_mps"] != [0.0, 0.0] and cfg["gps_sigma_m"] > 0
