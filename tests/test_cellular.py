"""``bandwidth.field = "cellular"``: a 3GPP uplink field b(x, y, z); validated fields, altitude
dependence, the env and the reference using b at the drone's altitude. (Hand-computed values
of the formulas are Rust tests in rust/engine/src/cellular.rs; lock-step and cross-process
determinism are parametrised in test_vector.py and test_env_determinism.py.)"""

import numpy as np
import pytest

import swarmcover
from swarmcover import ConfigError, coverage_v0

FAST = dict(raster_cell_m=0.5)


def cellular_env(**cell):
    return coverage_v0.parallel_env(n_drones=3, bandwidth_field="cellular", config={"bandwidth": {"cellular": cell}}, **FAST)


def test_bandwidth_depends_on_altitude_and_stays_in_range():
    env = cellular_env()
    env.reset(seed=3)
    low, high = env.engine.bandwidth_grid(40, 40, z_m=6.0), env.engine.bandwidth_grid(40, 40, z_m=15.0)
    assert not np.array_equal(low, high)
    for g in (low, high):
        assert np.all(np.isfinite(g)) and g.min() >= 0.0 and g.max() <= 5000.0  # 2.0 b/s/Hz × 2.5 MHz
    assert np.array_equal(low, env.engine.bandwidth_grid(40, 40))  # default z = z_min
    # Another seed places the stations and draws the shadowing anew.
    other = cellular_env()
    other.reset(seed=4)
    assert not np.array_equal(other.engine.bandwidth_grid(40, 40), low)


def test_the_env_uses_b_at_the_drones_altitude():
    """One drone at the area's centre climbs; its bandwidth is the field at (50, 50, z)."""
    env = coverage_v0.parallel_env(n_drones=1, bandwidth_field="cellular", config={"drones": {"start_xy_m": [50.0, 50.0]}}, **FAST)
    env.reset(seed=1)
    seen = set()
    for _ in range(90):  # climb 9 m
        _, _, _, _, infos = env.step({"drone_0": np.array([0.0, 0.0, 1.0], np.float32)})
        x, y, z = env.engine.states[0]
        assert (x, y) == (50.0, 50.0)
        want = env.engine.bandwidth_grid(1, 1, z_m=float(z))[0, 0]
        assert infos["drone_0"]["bandwidth_kbps"] == want
        seen.add(want)
    assert len(seen) > 10  # b changes with altitude alone


def test_reference_flies_on_the_cellular_field():
    env = cellular_env()
    obs, _ = env.reset(seed=0)
    policy = swarmcover.ReferencePolicy(env)
    for _ in range(200):
        obs, *_ = env.step(policy.act(obs))
    assert policy.stats["steps"] == 200 and env.metrics()["coverage"] > 0.0


@pytest.mark.parametrize(
    "cell, field",
    [
        ({"carrier_ghz": 0.1}, "bandwidth.cellular.carrier_ghz"),
        ({"bandwidth_mhz": float("nan")}, "bandwidth.cellular.bandwidth_mhz"),
        ({"base_stations": [[1e6, 0.0, 25.0]]}, "bandwidth.cellular.base_stations[0]"),
        ({"base_stations": [[10.0, 0.0, -5.0]]}, "bandwidth.cellular.base_stations[0][2]"),
        ({"n_base_stations": 0}, "bandwidth.cellular.n_base_stations"),
        ({"grid_m": 0.1, "n_base_stations": 64}, "bandwidth.cellular.grid_m"),
        ({"scenario": "rural"}, "bandwidth.cellular.scenario"),
    ],
)
def test_bad_fields_raise_config_error_naming_them(cell, field):
    with pytest.raises(ConfigError) as exc:
        cellular_env(**cell)
    assert field in str(exc.value)


def test_umi_has_no_aerial_model():
    coverage_v0.parallel_env(n_drones=3, bandwidth_field="cellular", config={"bandwidth": {"cellular": {"scenario": "umi"}}})
    with pytest.raises(ConfigError) as exc:
        coverage_v0.parallel_env(n_drones=3, bandwidth_field="cellular", z_max_m=30.0,
                                 config={"bandwidth": {"cellular": {"scenario": "umi"}}})
    assert "bandwidth.cellular.scenario" in str(exc.value)
