"""``reward.mode``: shared (the default, the team reward for everyone), individual (each drone's
own terms) and mixed; the per-agent terms in the infos; the metrics and the score never depend on
the mode; the batch and its SB3 VecEnv carry the per-drone rewards in lock-step with the env."""

from __future__ import annotations

import numpy as np
import pytest

from swarmcover import CoverageEnv, score
from swarmcover.errors import ConfigError
from swarmcover.vector import BatchCoverageEnv

KW = {"n_drones": 4, "raster_cell_m": 0.5, "max_cycles": 150}


def _play(mode: str, seed: int = 3, **extra):
    env = CoverageEnv(reward_mode=mode, **KW, **extra)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    rewards, infos = [], []
    while env.agents:
        act = {a: rng.uniform(-1, 1, 3) for a in env.agents}
        _, r, _, _, i = env.step(act)
        rewards.append([r[a] for a in env.possible_agents])
        infos.append(i)
    return np.array(rewards), infos, env.metrics()


def test_shared_is_the_team_reward_for_every_drone():
    r, infos, _ = _play("shared")
    assert np.all(r == r[:, :1])
    assert all(i[a]["reward"] == r[t, k] for t, i in enumerate(infos) for k, a in enumerate(i))


def test_individual_rewards_differ_and_their_coverage_parts_add_up_to_the_team():
    r, infos, _ = _play("individual")
    assert not np.all(r == r[:, :1])
    for step in infos:
        team = next(iter(step.values()))
        assert sum(v["own_new_area_m2"] for v in step.values()) == pytest.approx(team["new_area_m2"], rel=1e-12, abs=1e-12)
        assert sum(v["own_quality_gain_m2"] for v in step.values()) == pytest.approx(team["quality_gain_m2"], rel=1e-12, abs=1e-12)


def test_mixed_blends_shared_and_individual():
    shared, _, _ = _play("shared")
    own, _, _ = _play("individual")
    mixed, _, _ = _play("mixed", reward_mix=0.25)
    assert np.allclose(mixed, 0.75 * shared + 0.25 * own, rtol=0, atol=1e-12)


def test_metrics_and_score_do_not_depend_on_the_mode():
    _, _, m_shared = _play("shared")
    _, _, m_own = _play("individual")
    _, _, m_mixed = _play("mixed")
    assert m_shared == m_own == m_mixed
    assert score(m_shared) == score(m_own)


def _only(weight: str) -> dict:
    zero = {f"reward_{w}": 0.0 for w in ("w_area", "w_quality", "w_altitude", "w_stitch", "w_separation")}
    zero[f"reward_{weight}"] = 1.0
    return {**zero, "area_width_m": 20.0, "area_height_m": 20.0}


def test_separation_penalties_go_to_both_drones_of_each_unsafe_pair():
    r, infos, _ = _play("individual", **_only("w_separation"))
    pairs = np.array([next(iter(i.values()))["unsafe_pairs"] for i in infos])
    assert pairs.max() > 0, "the small area brings drones close"
    assert np.array_equal(r.sum(axis=1), -2.0 * pairs)


def test_stitch_penalties_go_to_the_drones_cut_off_from_the_leader():
    weights = {k: v for k, v in _only("w_stitch").items() if not k.startswith("area_")}
    env = CoverageEnv(reward_mode="individual", **KW, **weights)
    env.reset(seed=0)
    heading = {"drone_0": [0, 0, 0], "drone_1": [1, 0, 0], "drone_2": [0, 1, 0], "drone_3": [1, 1, 0]}
    seen = set()
    while env.agents:
        _, r, _, _, i = env.step({a: np.array(heading[a], dtype=float) for a in env.agents})
        stitchable = i["drone_0"]["stitchable"]
        seen.add(stitchable)
        assert r["drone_0"] == 0.0, "the leader is the reference the others stitch to"
        if stitchable:
            assert all(v == 0.0 for v in r.values())
        else:
            assert any(v == -1.0 for v in r.values())
    assert seen == {True, False}, "the drones fly apart: first linked, then not"


@pytest.mark.parametrize("field, value", [("reward_mix", 1.5), ("reward_mix", float("nan")), ("reward_mix", -0.1),
                                          ("reward_mode", "solo")])
def test_bad_values_are_config_errors_naming_the_field(field, value):
    with pytest.raises(ConfigError) as e:
        CoverageEnv(**{field: value})
    assert e.value.field == field.replace("reward_", "reward.")


@pytest.mark.parametrize("mode", ["shared", "individual"])
def test_batch_agent_rewards_lock_step_with_the_env(mode):
    m = 2
    batch = BatchCoverageEnv(m, reward_mode=mode, **KW)
    singles = [CoverageEnv(reward_mode=mode, **KW) for _ in range(m)]
    batch.reset(seed=11)
    for e, s in enumerate(singles):
        s.reset(seed=11 + e)
    rng = np.random.default_rng(0)
    for _ in range(40):
        a = rng.uniform(-1, 1, (m, 4, 3)).astype(np.float32)
        batch.step(a)
        for e, s in enumerate(singles):
            _, r, _, _, _ = s.step({f"drone_{k}": a[e, k] for k in range(4)})
            assert np.array_equal(batch.agent_reward[e], np.array([r[f"drone_{k}"] for k in range(4)], dtype=np.float32))
        if mode == "shared":
            assert np.array_equal(batch.agent_reward, np.repeat(batch.reward[:, None], 4, axis=1))


def test_sb3_vec_env_rewards_are_the_per_drone_rewards():
    pytest.importorskip("stable_baselines3", reason="the train extra is not installed")
    from swarmcover.vector import make_sb3_vec_env

    venv = make_sb3_vec_env(num_envs=2, reward_mode="individual", **KW)
    venv.seed(5)
    venv.reset()
    rng = np.random.default_rng(1)
    for _ in range(10):
        venv.step_async(rng.uniform(-1, 1, (8, 3)).astype(np.float32))
        _, rew, _, _ = venv.step_wait()
        assert np.array_equal(rew, venv.batch.agent_reward.reshape(-1))
