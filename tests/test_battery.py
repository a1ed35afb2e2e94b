"""``[battery]``: energy drain, returns home, losses away from home and spares, with PettingZoo
semantics (a drone that leaves is terminated and leaves ``agents``; a launched spare joins
them), the batch's fixed slots with the ``active`` mask, metrics, validated fields, determinism
across processes and lock-step with the batch."""


import numpy as np
import pytest
from lockstep import assert_lockstep, assert_pickled_copy_continues_alike, episode_digest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

from swarmcover import ConfigError, coverage_v0, scenarios, vector
from swarmcover.coverage_v0 import CoverageEnv
from swarmcover.scoring import score

FAST = dict(raster_cell_m=0.5)
#: 0.4 Wh last 8.5 s of hover; below 30 % a drone at home lands.
SMALL = {"capacity_wh": 0.4, "reserve_fraction": 0.3}
HOVER_W = 168.4842


def battery(n, **kw):
    return coverage_v0.parallel_env(n_drones=n, config={"battery": {**SMALL, **kw}}, **FAST)


def still(env):
    return {a: np.zeros(3, np.float32) for a in env.agents}


def block(env, name):
    return next(b for b in env.observation_layout() if b[0] == name)[1]


def test_a_spare_launches_when_a_drone_lands_and_joins_agents():
    env = battery(3, spares=1)
    obs, infos = env.reset(seed=1)
    assert env.agents == ["drone_0", "drone_1"] and set(obs) == set(infos) == {"drone_0", "drone_1"}
    b = block(env, "battery")
    assert obs["drone_0"][b] == 1.0 and obs["drone_0"][b + 3] == 1.0
    steps = 0
    while env.agents == ["drone_0", "drone_1"]:
        obs, rew, term, trunc, info = env.step(still(env))
        steps += 1
    # 70 % of 0.4 Wh at the hover power: below the reserve after 60 steps, landed at the 61st.
    assert steps == 61
    assert term == {"drone_0": True, "drone_1": True, "drone_2": False}
    assert set(obs) == set(rew) == set(trunc) == set(info) == set(env.possible_agents)
    assert env.agents == ["drone_2"] and info["drone_2"]["active"] is True
    assert obs["drone_2"][b + 3] == 0.0 and obs["drone_2"][b] == pytest.approx(1 - HOVER_W * 0.1 / 3600 / 0.4, abs=1e-6)
    m = env.metrics()
    assert (m["returns_home"], m["drones_lost"], m["spares_launched"], m["drones_active"]) == (2, 0, 1, 1)
    assert m["energy_used_wh"] == pytest.approx(2 * 0.7 * 0.4 + HOVER_W * 0.1 / 3600, rel=2e-2)
    assert env.engine.leader == 2
    with pytest.raises(Exception, match="left the mission"):
        env.step({"drone_0": np.zeros(3, np.float32), "drone_2": np.zeros(3, np.float32)})
    while env.agents:
        env.step(still(env))
    assert env.engine.phase == "done" and env.metrics()["returns_home"] == 3


def test_a_drone_run_dry_away_from_home_is_lost_and_scored_as_lost():
    env = battery(2)
    env.reset(seed=2)
    while env.agents:
        obs, rew, term, *_ = env.step({a: np.array([1.0, 1.0, 0.0], np.float32) for a in env.agents})
    m = env.metrics()
    assert m["drones_lost"] == 2 and m["returns_home"] == 0
    assert m["energy_used_wh"] == pytest.approx(0.8, abs=1e-9)
    assert score(m)["safety"] == 0.0 and score(m)["score"] == 0.0  # a lost drone zeroes the safety factor


def test_the_returning_leader_hands_over_its_role():
    env = battery(3, home_radius_m=1.0)
    env.reset(seed=3)
    role = block(env, "role")
    # Drone 0 climbs away (it draws the most), drone 1 flies away level, drone 2 hovers at home.
    a = {"drone_0": np.array([1, 0, 1], np.float32), "drone_1": np.array([0, 1, 0], np.float32), "drone_2": np.zeros(3, np.float32)}
    b = block(env, "battery")
    while True:
        obs, *_ = env.step({k: v for k, v in a.items() if k in env.agents})
        if obs["drone_0"][b + 1] == 1.0:
            break
    # The role passes in the step the charge crosses the reserve.
    assert obs["drone_1"][b + 1] == 0.0
    assert "drone_0" in env.agents and env.engine.leader == 1
    assert obs["drone_1"][role] == 1.0 and obs["drone_0"][role] == 0.0


@pytest.mark.parametrize("n, spares", [(1, 0), (3, 0), (4, 2)])
def test_parallel_api_with_batteries(n, spares):
    parallel_api_test(battery(n, spares=spares), num_cycles=400)


def test_aec_api_and_seed_with_batteries():
    api_test(coverage_v0.env(n_drones=4, config={"battery": {**SMALL, "spares": 1}}, **FAST), num_cycles=400)
    parallel_seed_test(lambda: battery(3, spares=1), num_cycles=300)


@pytest.mark.parametrize(
    "fields, field",
    [
        ({"capacity_wh": -1.0}, "battery.capacity_wh"),
        ({"capacity_wh": float("nan")}, "battery.capacity_wh"),
        ({"capacity_wh": 1e9}, "battery.capacity_wh"),
        ({"capacity_wh": 40.0, "reserve_fraction": 1.0}, "battery.reserve_fraction"),
        ({"capacity_wh": 40.0, "reserve_fraction": -0.5}, "battery.reserve_fraction"),
        ({"capacity_wh": 40.0, "home_radius_m": 0.0}, "battery.home_radius_m"),
        ({"capacity_wh": 40.0, "home_radius_m": float("inf")}, "battery.home_radius_m"),
        ({"spares": 1}, "battery.spares"),
        ({"capacity_wh": 40.0, "spares": 3}, "battery.spares"),
        ({"capacity_wh": 40.0, "spares": -1}, "battery.spares"),
        ({"capacity_wh": 40.0, "mass_kg": -2.0}, "battery.mass_kg"),
        ({"capacity_wh": 40.0, "p0_w": -1.0}, "battery.p0_w"),
        ({"capacity_wh": 40.0, "p0_w": 0.0, "pi_w": 0.0}, "battery.p0_w"),
        ({"capacity_wh": 40.0, "pi_w": 1e7}, "battery.pi_w"),
        ({"capacity_wh": 40.0, "u_tip_mps": 0.0}, "battery.u_tip_mps"),
        ({"capacity_wh": 40.0, "v0_mps": -4.0}, "battery.v0_mps"),
        ({"capacity_wh": 40.0, "d0": 20.0}, "battery.d0"),
        ({"capacity_wh": 40.0, "rho_kg_m3": 0.0}, "battery.rho_kg_m3"),
        ({"capacity_wh": 40.0, "solidity": 1.5}, "battery.solidity"),
        ({"capacity_wh": 40.0, "disc_area_m2": -0.5}, "battery.disc_area_m2"),
        ({"capacity_wh": 40.0, "volts": 12}, "battery"),
    ],
)
def test_bad_fields_raise_config_error_naming_them(fields, field):
    with pytest.raises(ConfigError) as e:
        coverage_v0.parallel_env(n_drones=3, config={"battery": fields})
    assert field in str(e.value)


def test_keywords_reach_the_section():
    env = coverage_v0.parallel_env(n_drones=3, battery_capacity_wh=10.0, battery_spares=1, **FAST)
    assert env.config["battery"]["capacity_wh"] == 10.0 and "battery" in env.engine.rule_names()
    with pytest.raises(ConfigError, match="battery.capacity_wh"):
        coverage_v0.parallel_env(n_drones=3, battery_capacity_wh=-10.0)


def test_same_seed_same_episode_across_processes_other_seed_differs():
    cfg = {**SMALL, "spares": 2}

    def digest(seed):
        return episode_digest(seed, {"battery": cfg}, 'energy_used_wh')

    a = digest(11)
    assert a == digest(11) and len(a.split()[0]) == 64
    assert digest(12) != a


def test_batch_is_lock_step_with_single_envs_and_masks_active_drones():
    kw = dict(n_drones=4, max_cycles=150, config={"battery": {**SMALL, "spares": 2}}, **FAST)
    m = 3
    batch = vector.BatchCoverageEnv(m, **kw)
    singles = [CoverageEnv(**kw) for _ in range(m)]
    rng = np.random.default_rng(1)
    seen = {"spare": False}

    def each(t, e, env, *_):
        seen["spare"] |= "drone_3" in env.agents

    resets = assert_lockstep(batch, singles, 70, 260, lambda t: rng.uniform(-1, 1, (m, 4, 3)).astype(np.float32), each)
    assert resets >= m and seen["spare"]


def test_vector_envs_carry_the_active_mask():
    kw = dict(n_drones=3, max_cycles=500, config={"battery": {**SMALL, "spares": 1}}, **FAST)
    g = vector.GymVectorEnv(2, **kw)
    g.reset(seed=4)
    _, _, _, _, infos = g.step(np.zeros((6, 3), np.float32))
    np.testing.assert_array_equal(infos["active"], [True, True, False] * 2)
    for _ in range(61):
        _, _, _, _, infos = g.step(np.zeros((6, 3), np.float32))
    np.testing.assert_array_equal(infos["active"], [False, False, True] * 2)


def test_pickle_mid_episode_keeps_the_batteries():
    env = battery(4, spares=1)
    env.reset(seed=5)
    rng = np.random.default_rng(9)
    for _ in range(50):
        env.step({a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents})
    assert_pickled_copy_continues_alike(env)


def test_battery_off_by_default_keeps_the_layout():
    plain = coverage_v0.parallel_env(n_drones=3)
    assert "battery" not in [b[0] for b in plain.observation_layout()]
    assert "battery" not in plain.engine.rule_names()
    assert plain.config["battery"]["capacity_wh"] == 0.0


def test_returns_home_are_not_losses_in_the_score():
    env = battery(2)
    env.reset(seed=6)
    while env.agents:
        env.step(still(env))
    m = env.metrics()
    assert m["returns_home"] == 2 and m["drones_lost"] == 0
    assert score(m)["safety"] == 1.0


def test_a_spare_waits_while_a_drone_hovers_over_its_launch_point():
    env = battery(3, spares=1)
    env.reset(seed=7)
    start = env.engine.states.copy()
    pad = start[2, :2]
    launched_at = None
    for t in range(200):
        p = env.engine.states[1, :2]
        go = np.clip((pad - p) / 0.1, -1, 1).astype(np.float32)  # drone 1 flies onto the spare's pad
        acts = {"drone_0": np.zeros(3, np.float32), "drone_1": np.array([go[0], go[1], 0.0], np.float32), "drone_2": np.zeros(3, np.float32)}
        env.step({a: acts[a] for a in env.agents})
        if "drone_0" not in env.agents and "drone_1" in env.agents:
            assert "drone_2" not in env.agents, "the spare launched under drone 1"
        if launched_at is None and "drone_2" in env.agents:
            launched_at = t
            break
    m = env.metrics()
    # Drone 0 landed at home; drone 1 ran dry over the pad (away from its own home): then the
    # pad was clear and the spare launched.
    assert launched_at is not None and m["returns_home"] == 1 and m["drones_lost"] == 1 and m["spares_launched"] == 1


def test_battery_scenario_is_shipped_and_valid():
    assert "battery" in scenarios.names()
    env = coverage_v0.parallel_env(scenario="battery", **FAST)
    obs, _ = env.reset(seed=0)
    assert env.config["n_drones"] == 12 and env.config["battery"]["spares"] == 6 and env.config["max_cycles"] == 15000
    assert len(env.agents) == 6
    # 42.12 Wh last 900 s at the hover power.
    assert env.config["battery"]["capacity_wh"] * 3600 / HOVER_W == pytest.approx(900.0, rel=1e-6)
