"""PettingZoo's own conformance tests, on both the Parallel and the AEC form, and the registry."""

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
    state_test,
)

import swarmcover
from swarmcover import coverage_v0


@pytest.mark.parametrize("n", [1, 3, 10])
def test_parallel_api(n):
    parallel_api_test(coverage_v0.parallel_env(n_drones=n), num_cycles=400)


@pytest.mark.parametrize("n", [1, 4])
def test_aec_api(n):
    # parallel_api_test checks no dtypes; api_test on the AEC form does.
    api_test(coverage_v0.env(n_drones=n), num_cycles=400)


def test_parallel_seed():
    parallel_seed_test(lambda: coverage_v0.parallel_env(n_drones=3), num_cycles=300)


def test_aec_seed():
    seed_test(lambda: coverage_v0.env(n_drones=3), num_cycles=300)


def test_max_cycles_on_module():
    max_cycles_test(coverage_v0)


def test_render_modes():
    render_test(lambda render_mode=None: coverage_v0.env(render_mode=render_mode))


def test_rgb_array_frame():
    env = coverage_v0.parallel_env(n_drones=3, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(50):
        env.step({a: np.array([1.0, 0.0, 1.0], np.float32) for a in env.agents})
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert not np.array_equal(first, frame), "the frame must change as the swarm moves"
    env.close()


def test_state_space():
    state_test(coverage_v0.env(n_drones=3), coverage_v0.parallel_env(n_drones=3))
    env = coverage_v0.parallel_env(n_drones=5)
    env.reset(seed=1)
    s = env.state()
    assert env.state_space.contains(s)


def test_registry_make():
    par = pettingzoo.make("parallel", swarmcover.ENV_ID, n_drones=6)
    assert isinstance(par, coverage_v0.CoverageEnv)
    assert par.possible_agents == [f"drone_{i}" for i in range(6)]
    aec = pettingzoo.make("aec", swarmcover.ENV_ID, n_drones=2, max_cycles=7)
    aec.reset(seed=0)
    assert aec.unwrapped.max_cycles == 7
    assert aec.possible_agents == ["drone_0", "drone_1"]


def test_spaces_are_identical_and_cached():
    env = coverage_v0.parallel_env(n_drones=4)
    spaces_o = {id(env.observation_space(a)) for a in env.possible_agents}
    spaces_a = {id(env.action_space(a)) for a in env.possible_agents}
    assert len(spaces_o) == 1 and len(spaces_a) == 1
    assert env.action_space("drone_0").shape == (3,)
    assert env.action_space("drone_0").dtype == np.float32


def test_observations_stay_in_space_under_random_play():
    env = coverage_v0.parallel_env(n_drones=6, bandwidth_field="smooth")
    obs, _ = env.reset(seed=11)
    space = env.observation_space("drone_0")
    rng = np.random.default_rng(0)
    for _ in range(500):
        for a, o in obs.items():
            assert o.dtype == np.float32 and space.contains(o), a
        actions = {a: rng.uniform(-3, 3, 3).astype(np.float32) for a in env.agents}
        obs, rew, term, trunc, info = env.step(actions)
        assert all(np.isfinite(r) for r in rew.values())
        assert len(set(rew.values())) == 1, "the team reward is shared"


def test_episode_end_terminates_on_coverage_and_truncates_on_max_cycles():
    env = coverage_v0.parallel_env(n_drones=3, coverage_target=0.01)
    env.reset(seed=0)
    done = False
    for _ in range(2000):
        _, _, term, trunc, info = env.step({a: np.array([1.0, 0.0, 1.0], np.float32) for a in env.agents})
        if any(term.values()):
            assert not any(trunc.values())
            assert info["drone_0"]["coverage"] >= 0.01
            done = True
            break
    assert done and env.agents == []
    env = coverage_v0.parallel_env(n_drones=3, max_cycles=25)
    env.reset(seed=0)
    for k in range(25):
        _, _, term, trunc, _ = env.step({a: np.zeros(3, np.float32) for a in env.agents})
    assert all(trunc.values()) and not any(term.values()) and env.agents == []


def test_infos_and_metrics():
    env = coverage_v0.parallel_env(n_drones=3)
    _, infos = env.reset(seed=2)
    assert set(infos) == set(env.agents)
    for _ in range(300):
        _, _, _, _, infos = env.step({a: np.array([0.5, -0.2, 1.0], np.float32) for a in env.agents})
    i = infos["drone_1"]
    for key in ("coverage", "new_area_m2", "quality_gain_m2", "mean_quality", "stitchable", "min_distance_m",
                "unsafe_pairs", "altitude_rms_error_m", "bandwidth_kbps", "reference_altitude_m", "altitude_error_m", "quality"):
        assert key in i, key
    assert 500 <= i["bandwidth_kbps"] <= 5000 and 6 <= i["reference_altitude_m"] <= 15
    m = env.metrics()
    assert m["steps"] == 300 and abs(m["sim_time_s"] - 30.0) < 1e-9
    assert 0 < m["coverage"] <= 1 and 0 <= m["coverage_auc"] <= m["coverage"]
    assert m["altitude_rmse_m"] is not None  # 30 s > the 20 s climb window
    assert len(m["coverage_curve"]) == 300 and all(np.diff(m["coverage_curve"]) >= 0)
    assert 0 <= m["stitchable_fraction"] <= 1 and m["path_length_m"] > 0
    # A straight diagonal: no turns; the followers on the same heading may enter ground the
    # leader covered, so redundant coverage is only bounded.
    assert m["leader_turns"] == 0 and 0 <= m["redundant_coverage"] <= m["coverage"]


def test_planner_metrics_count_a_square_path():
    env = coverage_v0.parallel_env(n_drones=3)
    env.reset(seed=2)
    for leg in ([1, 0], [0, -1], [-1, 0], [0, 1]):
        for _ in range(80):
            act = {a: np.zeros(3, np.float32) for a in env.agents}
            act["drone_0"] = np.array([*leg, 0.0], np.float32)
            env.step(act)
    m = env.metrics()
    # Three corners; the fourth leg runs back over the start of the first.
    assert m["leader_turns"] == 3
    assert 0.0 < m["redundant_coverage"] < m["coverage"]


def test_raster_coverage_agrees_with_exact_union_oracle():
    """The engine's raster vs the exact union of footprints (single step: union of N squares)."""
    env = coverage_v0.parallel_env(n_drones=10, z_start_m=12.0)
    env.reset(seed=0)
    exact = env.engine.exact_footprint_union_m2()
    w, h = env.engine.area_size_m
    raster = env.engine.coverage * w * h
    assert abs(raster - exact) / exact < 0.005


def test_frontier_features_lead_to_uncovered_ground():
    """Obs 14+6K … 17+6K (valid, u_x, u_y, distance): following the direction covers ground
    far faster than standing still, the direction is a unit vector, and the target is in the
    drone's own Voronoi share (two drones at opposite corners head different ways)."""
    from swarmcover.coverage_v0 import parallel_env

    env = parallel_env(n_drones=3, raster_cell_m=0.5)
    obs, _ = env.reset(seed=4)
    f0 = 12 + 6 * env.config["observation"]["n_neighbours"] + 2
    for o in obs.values():
        assert o[f0] == 1.0
        assert abs(np.hypot(o[f0 + 1], o[f0 + 2]) - 1.0) < 1e-5 or o[f0 + 3] == 0.0
    for _ in range(1500):
        obs, _, _, _, info = env.step({a: np.array([o[f0 + 1], o[f0 + 2], 0.0], np.float32) for a, o in obs.items()})
    # 150 s at full speed: ~0.27 (the heuristic reaches 99 % near 600 s); standing still keeps
    # the start footprints (~1.5 %).
    assert info["drone_0"]["coverage"] > 0.2
    # The three drones were sent to different places: they spread out.
    xy = np.asarray(env.unwrapped.engine.states)[:, :2]
    spread = max(np.hypot(*(xy[i] - xy[j])) for i in range(3) for j in range(i))
    assert spread > 20.0, xy
