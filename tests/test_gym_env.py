"""The centralised Gymnasium view: gymnasium.make("swarmcover/Coverage-v0")."""

from __future__ import annotations

import pickle

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import swarmcover
from swarmcover import ActionError, ArgumentError, coverage_v0
from swarmcover.gym_env import CentralisedCoverageEnv

SMALL = dict(n_drones=3, area_width_m=30.0, area_height_m=20.0, raster_cell_m=0.2)


def test_make_gives_a_centralised_env():
    env = gymnasium.make(swarmcover.ENV_ID, **SMALL)
    inner = env.unwrapped
    assert isinstance(inner, CentralisedCoverageEnv)
    d = inner.parallel_env.engine.obs_dim
    assert env.observation_space == gymnasium.spaces.Box(-1.0, 1.0, (3 * d,), np.float32)
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (3, 3), np.float32)
    obs, info = env.reset(seed=0)
    assert obs.shape == (3 * d,) and obs.dtype == np.float32
    assert set(info["agents"]) == {"drone_0", "drone_1", "drone_2"} and "coverage" in info
    env.close()


# The checker would also open every other render mode through the spec ("human": a window).
@pytest.mark.filterwarnings("ignore:.*alternative render modes")
def test_passes_gymnasium_env_checker():
    check_env(CentralisedCoverageEnv(**SMALL), skip_render_check=True)
    check_env(CentralisedCoverageEnv(render_mode="rgb_array", **SMALL))


def test_matches_the_parallel_env_step_for_step():
    single = CentralisedCoverageEnv(**SMALL)
    par = coverage_v0.parallel_env(**SMALL)
    obs, _ = single.reset(seed=4)
    pobs, _ = par.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(30):
        a = rng.uniform(-1, 1, (3, 3)).astype(np.float32)
        obs, reward, terminated, truncated, info = single.step(a)
        pobs, prew, pterm, ptrunc, pinfo = par.step({f"drone_{i}": a[i] for i in range(3)})
        assert np.array_equal(obs, np.concatenate([pobs[f"drone_{i}"] for i in range(3)]))
        assert reward == prew["drone_0"] and terminated == pterm["drone_0"] and truncated == ptrunc["drone_0"]
        assert info["coverage"] == pinfo["drone_0"]["coverage"]


def test_episode_ends_with_the_env_and_wrappers_work():
    env = gymnasium.make(swarmcover.ENV_ID, max_cycles=25, **SMALL)
    env = gymnasium.wrappers.RecordEpisodeStatistics(env)
    env.reset(seed=1)
    for t in range(1, 26):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        if terminated or truncated:
            break
    assert truncated and not terminated and t == 25
    assert info["episode"]["l"] == 25
    capped = gymnasium.wrappers.TimeLimit(CentralisedCoverageEnv(**SMALL), max_episode_steps=5)
    capped.reset(seed=2)
    ends = [capped.step(capped.action_space.sample())[3] for _ in range(5)]
    assert ends == [False] * 4 + [True]
    capped_by_make = gymnasium.make(swarmcover.ENV_ID, max_episode_steps=5, **SMALL)
    capped_by_make.reset(seed=2)
    assert [capped_by_make.step(capped_by_make.action_space.sample())[3] for _ in range(5)][-1]


def test_bad_actions_name_the_problem():
    env = CentralisedCoverageEnv(**SMALL)
    env.reset(seed=0)
    with pytest.raises(ArgumentError, match=r"shape \(3, 3\)"):
        env.step(np.zeros(9, np.float32))
    bad = np.zeros((3, 3), np.float32)
    bad[1, 2] = np.nan
    with pytest.raises(ActionError) as e:
        env.step(bad)
    assert e.value.agent == "drone_1"


def test_pickles():
    env = CentralisedCoverageEnv(**SMALL)
    copy = pickle.loads(pickle.dumps(env))
    a, _ = env.reset(seed=3)
    b, _ = copy.reset(seed=3)
    assert np.array_equal(a, b)


def test_sb3_single_env_path():
    pytest.importorskip("stable_baselines3", reason="stable-baselines3 is not installed (the train extra)")
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gymnasium.make(swarmcover.ENV_ID, max_cycles=64, **SMALL)
    sb3_check_env(env.unwrapped)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(128)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (3, 3)
    env.step(action)
