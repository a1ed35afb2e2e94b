"""Bad input: every case raises a clear Python exception naming the agent or field, and the env
stays usable afterwards (the step is not taken)."""

import math

import numpy as np
import pytest

import swarmcover
from swarmcover import ActionError, ConfigError, StateError, coverage_v0


def good(env):
    return {a: np.array([0.3, -0.2, 0.5], np.float32) for a in env.agents}


def with_(env, agent, value):
    acts = good(env)
    acts[agent] = value
    return acts


BAD_ACTIONS = [
    ("nan", lambda env: with_(env, "drone_1", np.array([np.nan, 0, 0], np.float32)), "drone_1"),
    ("inf", lambda env: with_(env, "drone_2", np.array([0, np.inf, 0], np.float32)), "drone_2"),
    ("-inf float64", lambda env: with_(env, "drone_0", np.array([0, 0, -np.inf])), "drone_0"),
    ("wrong shape", lambda env: with_(env, "drone_1", np.zeros(2, np.float32)), "drone_1"),
    ("wrong shape 2d", lambda env: with_(env, "drone_2", np.zeros((3, 1), np.float32)), "drone_2"),
    ("string dtype", lambda env: with_(env, "drone_1", np.array(["a", "b", "c"])), "drone_1"),
    ("object", lambda env: with_(env, "drone_0", object()), "drone_0"),
    ("complex dtype", lambda env: with_(env, "drone_2", np.zeros(3, np.complex64)), "drone_2"),
    ("missing agent", lambda env: {a: v for a, v in good(env).items() if a != "drone_2"}, "drone_2"),
    ("unknown agent", lambda env: {**good(env), "drone_9": np.zeros(3, np.float32)}, "drone_9"),
    ("not a dict", lambda env: [np.zeros(3, np.float32)] * 3, None),
]


@pytest.mark.parametrize("name,make,agent", BAD_ACTIONS, ids=[b[0] for b in BAD_ACTIONS])
def test_bad_action_raises_and_env_stays_usable(name, make, agent):
    env = coverage_v0.parallel_env(n_drones=3)
    env.reset(seed=4)
    env.step(good(env))
    before = env.engine.states.copy()
    steps = env.engine.step_count
    with pytest.raises(ActionError) as exc:
        env.step(make(env))
    assert isinstance(exc.value, ValueError)
    if agent is not None:
        assert agent in str(exc.value)
        assert exc.value.agent == agent
    # Nothing moved, and the env keeps working.
    np.testing.assert_array_equal(env.engine.states, before)
    assert env.engine.step_count == steps
    obs, rew, *_ = env.step(good(env))
    assert set(obs) == set(env.agents) and env.engine.step_count == steps + 1


def test_out_of_range_finite_actions_are_clipped():
    env = coverage_v0.parallel_env(n_drones=2)
    env.reset(seed=0)
    env.step({"drone_0": np.array([50.0, -9.0, 3.0], np.float32), "drone_1": np.array([2.0, 2.0, -2.0])})
    v = env.engine.velocities
    np.testing.assert_allclose(v[0], [0.7, -0.7, 0.1], atol=1e-6)  # the leader's bounds
    np.testing.assert_allclose(v[1], [1.0, 1.0, 0.0], atol=1e-6)   # followers; z already at z_min
    # Integer and float64 actions are accepted.
    env.step({"drone_0": np.array([1, 0, 0]), "drone_1": [0.0, 1.0, 0.0]})


def test_step_before_reset_and_after_end():
    env = coverage_v0.parallel_env(n_drones=2, max_cycles=3)
    with pytest.raises(StateError, match="reset"):
        env.step({a: np.zeros(3, np.float32) for a in env.possible_agents})
    with pytest.raises(StateError):
        env.state()
    env.reset(seed=0)
    for _ in range(3):
        env.step({a: np.zeros(3, np.float32) for a in env.agents})
    assert env.agents == []
    with pytest.raises(StateError, match="ended"):
        env.step({a: np.zeros(3, np.float32) for a in env.possible_agents})
    env.reset(seed=1)  # usable again
    env.step({a: np.zeros(3, np.float32) for a in env.agents})


def test_engine_level_errors_map_to_python_classes():
    w = coverage_v0.parallel_env(n_drones=2).engine
    with pytest.raises(StateError):
        w.step(np.zeros((2, 3), np.float32))
    w.reset(0)
    with pytest.raises(swarmcover.ArgumentError) as e:
        w.step(np.zeros((3, 3), np.float32))
    assert e.value.name == "actions"
    bad = np.zeros((2, 3), np.float32)
    bad[1, 2] = np.nan
    with pytest.raises(ActionError) as e:
        w.step(bad)
    assert e.value.agent_index == 1
    w.step(np.zeros((2, 3), np.float32))


BAD_CONFIGS = [
    ({"n_drones": 0}, "n_drones"),
    ({"z_min_m": 16.0}, "drones.z_min_m"),
    ({"b_min_kbps": 6000.0}, "bandwidth.b_min_kbps"),
    ({"area_width_m": -5.0}, "area.width_m"),
    ({"raster_cell_m": 0.0}, "coverage.cell_m"),
    ({"coverage_target": 1.5}, "coverage_target"),
    ({"fov_deg": math.nan}, "drones.fov_deg"),
    ({"bandwidth_field": "fractal"}, "bandwidth.field"),
    ({"not_a_field": 1}, "not_a_field"),
    ({"config": {"drones": {"z_max": 12}}}, "drones.z_max"),
    ({"config": {"nmpc": {"n_p": "five"}}}, "nmpc.n_p"),
    ({"config": {"planner": {"l_p_pct": 70.0}}}, "planner.l_p_pct"),
    ({"config": 42}, "config"),
    ({"observation_frontier_cell_m": 2.5}, "observation.frontier_cell_m"),
    ({"observation_frontier_open_below": 0.0}, "observation.frontier_open_below"),
]


@pytest.mark.parametrize("kwargs,field", BAD_CONFIGS, ids=[b[1] for b in BAD_CONFIGS])
def test_bad_config_names_the_field(kwargs, field):
    with pytest.raises(ConfigError) as exc:
        coverage_v0.parallel_env(**kwargs)
    assert field in str(exc.value)
    assert isinstance(exc.value, ValueError)


def test_config_files_toml_and_json(tmp_path):
    t = tmp_path / "s.toml"
    t.write_text('n_drones = 5\n[bandwidth]\nfield = "towers"\n[area]\nwidth_m = 150.0\n')
    env = coverage_v0.parallel_env(config=str(t), max_cycles=99)
    assert env.config["n_drones"] == 5 and env.config["bandwidth"]["field"] == "towers"
    assert env.config["area"]["width_m"] == 150.0 and env.max_cycles == 99
    j = tmp_path / "s.json"
    j.write_text('{"n_drones": 2, "coverage": {"cell_m": 0.25}}')
    env = coverage_v0.parallel_env(config=j, n_drones=4)  # keywords override the file
    assert env.config["n_drones"] == 4 and env.config["coverage"]["cell_m"] == 0.25
    bad = tmp_path / "bad.toml"
    bad.write_text("[drones]\nz_min_m = 'low'\n")
    with pytest.raises(ConfigError, match="drones.z_min_m"):
        coverage_v0.parallel_env(config=bad)
    with pytest.raises(ConfigError, match="cannot read"):
        coverage_v0.parallel_env(config=tmp_path / "missing.toml")


def test_bad_render_mode_and_seed():
    with pytest.raises(ValueError, match="render_mode"):
        coverage_v0.parallel_env(render_mode="ascii")
    env = coverage_v0.parallel_env()
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    env.reset(seed=0)
