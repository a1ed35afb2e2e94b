"""Bounded-time hypothesis fuzzing (issue 13): any config keywords and any actions either raise
one of our errors or give a working env with finite rewards and observations in the space; and
over the documented accepted ranges (README "Reliability") rewards and observations stay finite.
A few seconds in total; no timing assertions."""

import itertools
import math

import numpy as np
import pytest

pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import swarmcover  # noqa: E402
from swarmcover import ActionError, ArgumentError, ConfigError, coverage_v0  # noqa: E402

# A small base scenario so that a fuzzed field, not the default 1e6-cell raster, sets the cost.
BASE = dict(n_drones=3, area_width_m=20.0, area_height_m=20.0, raster_cell_m=0.5, max_cycles=4)
SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


def _keywords() -> list[str]:
    """Every config field as its keyword (``<section>_<field>`` or top level)."""
    out = []
    for key, value in swarmcover.default_config().items():
        if isinstance(value, dict):
            out += [f"{key}_{f}" for f, v in value.items() if not isinstance(v, dict)]
        else:
            out.append(key)
    return out


KEYWORDS = _keywords()
ENUMS = {"area_kind": ["rectangle"], "bandwidth_field": ["uniform_grid", "smooth", "towers"], "quality_model": ["exponential", "saturating"]}
SPECIAL = [0, 1, -1, 2, 3, 7, 64, 257, 2**31, 2**63, 2**64, -(2**63), 0.0, -0.0, 1e-320, 1e-20, 1e-9, 1e-3, 0.05, 0.1, 0.5,
           0.99, 1.0, 1.5, 2.5, 10.0, 100.0, 1e3, 1e5, 1e6, 1e9, 1e20, 1e200, 1e308, -1e308, math.inf, -math.inf, math.nan]


def values(keyword: str):
    junk = st.sampled_from([True, False, "x", "", [1.0], {}, {"a": 1}])
    base = st.one_of(st.sampled_from(SPECIAL), st.floats(), st.integers(min_value=-(2**70), max_value=2**70), junk)
    if keyword in ENUMS:
        return st.one_of(st.sampled_from(ENUMS[keyword]), base)
    return base


single_field = st.sampled_from(KEYWORDS).flatmap(lambda k: st.fixed_dictionaries({k: values(k)}))
multi_field = st.sampled_from(KEYWORDS).flatmap(lambda k: st.fixed_dictionaries({k: values(k)})) | st.lists(
    st.sampled_from(KEYWORDS), min_size=2, max_size=5, unique=True
).flatmap(lambda ks: st.fixed_dictionaries({k: values(k) for k in ks}))
action_values = st.one_of(st.floats(width=64), st.sampled_from([0.0, 1.0, -1.0, 1e39, -1e39, 1e308, math.nan, math.inf]))


def _check_env(env, acts) -> None:
    """reset + a few steps: finite rewards, observations inside the observation space; a step
    with a non-finite action raises ActionError and moves nothing."""
    obs, _ = env.reset(seed=0)
    for a, o in obs.items():
        assert env.observation_space(a).contains(o), (a, o)
    for t in range(3):
        if not env.agents:
            break
        step = {a: np.asarray(acts[(t + k) % len(acts)], dtype=np.float64) for k, a in enumerate(env.agents)}
        if not all(np.isfinite(v).all() for v in step.values()):
            before = env.engine.step_count
            with pytest.raises(ActionError):
                env.step(step)
            assert env.engine.step_count == before
            continue
        obs, rew, *_ = env.step(step)
        assert all(math.isfinite(r) for r in rew.values()), rew
        for a, o in obs.items():
            assert env.observation_space(a).contains(o), (a, o)


def _build(fields: dict):
    try:
        return coverage_v0.parallel_env(**{**BASE, **fields})
    except (ConfigError, ArgumentError) as e:
        assert isinstance(e, swarmcover.SwarmcoverError)
        return None


@settings(max_examples=250, **SETTINGS)
@given(fields=single_field, acts=st.lists(st.lists(action_values, min_size=3, max_size=3), min_size=1, max_size=3))
def test_single_field_configs_raise_ours_or_work(fields, acts):
    env = _build(fields)
    if env is not None:
        _check_env(env, acts)


@settings(max_examples=150, **SETTINGS)
@given(fields=multi_field, acts=st.lists(st.lists(action_values, min_size=3, max_size=3), min_size=1, max_size=3))
def test_multi_field_configs_raise_ours_or_work(fields, acts):
    env = _build(fields)
    if env is not None:
        _check_env(env, acts)


def _log_uniform(lo: float, hi: float):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0**e)


@st.composite
def accepted_configs(draw):
    """Configs drawn from the documented accepted ranges, extremes included (README
    "Reliability"); the grids are kept small so every example is cheap."""
    w, h = draw(_log_uniform(1.0, 1e5)), draw(_log_uniform(1.0, 1e5))
    cell = min(max(w, h) / 64.0, min(w, h))
    # Map cells: at most 64 along the long side and 255 raster cells wide (the limit of
    # coverage.map_cell_m); frontier blocks: at most 64 along the long side (the frontier ring
    # search is slow on long thin areas of many blocks, which is not what this test is about).
    map_cell = min(math.ceil(max(w, h) / 64.0 / cell), 255) * cell
    block = math.ceil(max(w, h) / 64.0 / map_cell) * map_cell
    z_min = draw(_log_uniform(0.1, 5e3))
    b_min = draw(_log_uniform(1e-3, 5e8))
    weight = st.one_of(st.just(1e6), st.just(0.0), _log_uniform(1e-6, 1e6))
    return dict(
        n_drones=draw(st.integers(1, 10)), max_cycles=5, dt_s=draw(_log_uniform(1e-4, 60.0)),
        area_width_m=w, area_height_m=h, raster_cell_m=cell, coverage_map_cell_m=map_cell, observation_frontier_cell_m=block,
        bandwidth_cell_m=max(w, h) / 50.0, drones_start_margin_m=0.0, drones_start_spacing_m=min(w, h) / 8.0,
        z_min_m=z_min, z_max_m=draw(st.floats(z_min * 1.001, 1e4)), z_start_m=z_min, fov_deg=draw(st.floats(1.0, 169.9)),
        r_safe_m=draw(st.floats(0.0, 1e4)), leader_u_max_xy_mps=draw(_log_uniform(1e-6, 100.0)),
        follower_u_max_xy_mps=draw(_log_uniform(1e-6, 100.0)), u_max_z_mps=draw(_log_uniform(1e-6, 100.0)),
        b_min_kbps=b_min, b_max_kbps=draw(st.floats(b_min * 1.001, 1e9)), quality_rho0_kbps_per_m2=draw(_log_uniform(1e-6, 1e9)),
        bandwidth_field=draw(st.sampled_from(ENUMS["bandwidth_field"])), quality_model=draw(st.sampled_from(ENUMS["quality_model"])),
        bandwidth_length_scale_m=draw(_log_uniform(0.01, 1e7)), bandwidth_tower_sigma_m=draw(_log_uniform(0.01, 1e7)),
        reward_scale=draw(st.floats(-1e6, 1e6)), reward_w_area=draw(weight), reward_w_quality=draw(weight),
        reward_w_altitude=draw(weight), reward_w_stitch=draw(weight), reward_w_separation=draw(weight),
        observation_neighbour_range_m=draw(_log_uniform(1e-3, 1e6)), observation_patch_cell_m=draw(_log_uniform(1e-3, 1e5)),
    )


@settings(max_examples=120, **SETTINGS)
@given(cfg=accepted_configs(), sign=st.sampled_from([-1.0, 1.0]))
def test_accepted_ranges_keep_rewards_and_observations_finite(cfg, sign):
    env = coverage_v0.parallel_env(**cfg)  # every drawn config is inside the documented bounds
    _check_env(env, [[sign, -sign, sign], [sign, sign, -sign]])


# Every optional feature of issue 10 in every combination of two or more (57): a failed drone,
# a spare launching, the range mask, gusts and GPS error, the cellular field and its drift
# must work together (a failure under a communication range once indexed an unfilled neighbour
# slot). Random actions and the reference controller, observations, state, rewards and metrics.
FEATURES = {
    "failures": {"failures": {"schedule": [{"agent": 0, "time_s": 0.8}], "hazard_per_hour": 400.0}},
    "battery": {"battery": {"capacity_wh": 0.4, "spares": 1}},
    "comm": {"comm_range_m": 9.0},
    "wind": {"wind": {"mean_mps": [0.5, 0.2], "gust_sigma_mps": 0.3, "gust_tau_s": 2.0, "gps_sigma_m": 0.4, "gps_tau_s": 0.0}},
    "cellular": {"bandwidth": {"field": "cellular"}},
    "drift": {"bandwidth": {"time_varying": {"amplitude_kbps": 500.0, "tau_s": 10.0, "period_s": 1.0, "n_spots": 2}}},
}


def _combined(names) -> dict:
    out: dict = {}
    for name in names:
        for key, value in FEATURES[name].items():
            out[key] = {**out[key], **value} if isinstance(value, dict) and key in out else value
    return out


COMBOS = [c for r in range(2, len(FEATURES) + 1) for c in itertools.combinations(FEATURES, r)]


@pytest.mark.parametrize("combo", COMBOS, ids=["+".join(c) for c in COMBOS])
def test_feature_combinations_run(combo):
    from swarmcover.reference import ReferencePolicy

    for k, policy in enumerate(("random", "reference")):
        env = coverage_v0.parallel_env(n_drones=4, max_cycles=80, raster_cell_m=0.5, config=_combined(combo))
        obs, _ = env.reset(seed=k)
        ref = ReferencePolicy(env) if policy == "reference" else None
        while env.agents:
            acts = ref.act(obs) if ref else {a: env.action_space(a).sample() for a in env.agents}
            obs, rewards, _, _, _ = env.step(acts)
            assert all(np.isfinite(o).all() and env.observation_space(a).contains(o) for a, o in obs.items())
            assert all(math.isfinite(r) for r in rewards.values())
            assert np.isfinite(env.state()).all()
        m = env.metrics()
        assert all(math.isfinite(v) for v in m.values() if isinstance(v, float)), m
