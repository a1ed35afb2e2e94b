"""Issue 13 (hardening) regressions: each finding raises one of our errors (or works), leaves the
object usable and unchanged, and the paths share one rule for seeds and actions."""

import numpy as np
import pytest

import swarmcover
from swarmcover import ActionError, ArgumentError, ConfigError, coverage_v0, vector
from swarmcover._engine import episode_seed
from swarmcover.coverage_v0 import CoverageEnv

SMALL = dict(n_drones=3, raster_cell_m=0.5, max_cycles=12)


def _field(exc):
    return exc.value.field


# ----- 1. allocations sized from input are bounded before they happen -----


@pytest.mark.parametrize("cell", [1e-3, 1e-9, 1e-20])
def test_tiny_bandwidth_cell_is_a_config_error(cell):
    # Was: abort (80 GB allocation), PanicException (capacity overflow), a constant field.
    with pytest.raises(ConfigError) as e:
        coverage_v0.parallel_env(bandwidth_cell_m=cell)
    assert _field(e) == "bandwidth.cell_m"


def test_huge_areas_and_grids_name_their_field():
    with pytest.raises(ConfigError) as e:
        coverage_v0.parallel_env(area_width_m=1e6, area_height_m=1e6, raster_cell_m=100, coverage_map_cell_m=100)
    assert _field(e) == "area.width_m"
    big = dict(area_width_m=1e5, area_height_m=1e5, raster_cell_m=20, coverage_map_cell_m=100, observation_frontier_cell_m=100)
    with pytest.raises(ConfigError, match="16 million") as e:
        coverage_v0.parallel_env(**big)  # the 10 m bandwidth grid: 1e8 cells
    assert _field(e) == "bandwidth.cell_m"
    fine_map = dict(area_width_m=800, area_height_m=800, raster_cell_m=0.1, coverage_map_cell_m=0.1, observation_frontier_cell_m=0.1)
    with pytest.raises(ConfigError, match="MiB") as e:
        coverage_v0.parallel_env(**fine_map)
    assert _field(e) == "coverage.map_cell_m"
    # A map cell's covered count is 16-bit: at most 255 raster cells per side.
    coverage_v0.parallel_env(raster_cell_m=0.1, coverage_map_cell_m=25.5, observation_frontier_cell_m=25.5)
    with pytest.raises(ConfigError, match="at most 255 times") as e:
        coverage_v0.parallel_env(raster_cell_m=0.1, coverage_map_cell_m=25.6, observation_frontier_cell_m=25.6)
    assert _field(e) == "coverage.map_cell_m"


@pytest.mark.parametrize("m", [30_000, 10_000_000])
def test_oversized_batch_is_an_argument_error(m):
    # Was: 2000 default environments (12 GB) or 10 M aborted the interpreter.
    with pytest.raises(ArgumentError, match="GiB") as e:
        vector.BatchCoverageEnv(num_envs=m)
    assert e.value.name == "num_envs"


# ----- 2. accepted values keep the reward finite (the property test is in test_fuzz.py) -----


@pytest.mark.parametrize(
    "kw,field",
    [
        (dict(area_width_m=1e200, area_height_m=1e200), "area.width_m"),
        (dict(area_width_m=1e-200), "area.width_m"),
        (dict(reward_scale=1e308), "reward.scale"),
        (dict(reward_w_area=1e308), "reward.w_area"),
        (dict(reward_w_separation=-1.0), "reward.w_separation"),
    ],
)
def test_values_that_made_the_reward_nan_are_refused(kw, field):
    with pytest.raises(ConfigError) as e:
        coverage_v0.parallel_env(**kw)
    assert _field(e) == field


def test_reward_at_the_bounds_is_finite():
    env = coverage_v0.parallel_env(reward_scale=1e6, reward_w_area=1e6, reward_w_quality=1e6, reward_w_separation=1e6, **SMALL)
    env.reset(seed=0)
    for _ in range(5):
        _, rew, *_ = env.step({a: np.ones(3, np.float32) for a in env.agents})
        assert np.isfinite(rew["drone_0"])


# ----- 3. the AEC env after a rejected action -----


def test_aec_rejected_action_is_not_stored():
    e = coverage_v0.env(n_drones=3)
    e.reset(seed=0)
    with pytest.raises(ActionError) as exc:
        e.step(np.array([np.nan, 0, 0]))
    assert exc.value.agent == "drone_0" and e.agent_selection == "drone_0"
    with pytest.raises(ActionError):
        e.step(np.array([True, False, True]))  # bool: the same rule as the ParallelEnv
    for agent in ("drone_0", "drone_1", "drone_2"):
        assert e.agent_selection == agent
        e.step(np.zeros(3))
    assert e.unwrapped.engine.step_count == 1
    # The same steps without the rejected actions: the same state.
    ref = coverage_v0.env(n_drones=3)
    ref.reset(seed=0)
    for _ in range(3):
        ref.step(np.zeros(3))
    np.testing.assert_array_equal(e.unwrapped.engine.states, ref.unwrapped.engine.states)


# ----- 4. render for tall areas -----


@pytest.mark.parametrize("w,h,n", [(10, 200, 3), (5, 100, 1), (200, 10, 3), (100, 100, 3)])
def test_render_tall_and_wide_areas(w, h, n):
    env = coverage_v0.parallel_env(area_width_m=w, area_height_m=h, n_drones=n, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and max(frame.shape[:2]) == 512
    assert frame.shape[0] / frame.shape[1] == pytest.approx(h / w, rel=0.1)


# ----- 6. strict integers, failed resets change nothing, one seed stream -----


def test_failed_reset_changes_nothing():
    env, ref = CoverageEnv(**SMALL), CoverageEnv(**SMALL)
    env.reset(seed=3)
    ref.reset(seed=3)
    for bad in (2**64, -1, 1.5, "5", True, np.float64(2.0)):
        with pytest.raises(ArgumentError) as e:
            env.reset(seed=bad)
        assert e.value.name == "seed"
    env.reset()
    ref.reset()
    np.testing.assert_array_equal(env.engine.bandwidth_grid(8, 8), ref.engine.bandwidth_grid(8, 8))
    a, _ = env.reset(seed=np.int64(5))
    b, _ = ref.reset(seed=np.uint64(5))
    np.testing.assert_array_equal(a["drone_0"], b["drone_0"])


def test_max_cycles_and_counts_are_strict_integers():
    env = CoverageEnv(**SMALL)
    for bad in (1.5, True, "5", 0, -3):
        with pytest.raises(ArgumentError) as e:
            env.max_cycles = bad
        assert e.value.name == "max_cycles"
    assert env.max_cycles == 12
    env.max_cycles = np.int32(7)
    assert env.max_cycles == 7 and type(env.max_cycles) is int
    for kw, name in [(dict(num_envs=1.7), "num_envs"), (dict(num_envs=True), "num_envs"), (dict(num_envs=2, threads=1.5), "threads"),
                     (dict(num_envs=2, action_repeat=2.5), "action_repeat")]:
        with pytest.raises(ArgumentError) as e:
            vector.BatchCoverageEnv(**{**SMALL, **kw})
        assert e.value.name == name
    b = vector.BatchCoverageEnv(2, **SMALL)
    with pytest.raises(ArgumentError):
        b.max_cycles = 1.5
    assert b.max_cycles == 12
    for bad in (True, 1.5, "3", 2**64):
        with pytest.raises(ArgumentError):
            b.reset(seed=bad)
    g = vector.GymVectorEnv(num_envs=2, **SMALL)
    with pytest.raises(ArgumentError):
        g.reset(seed=True)


def test_one_seed_stream_for_single_and_batch_envs():
    """The k-th unseeded episode of the single env equals the batch env's (unseeded resets and
    auto-resets alike): both follow ``episode_seed(base, k)`` from the Rust engine."""
    assert episode_seed(11, 0) == 11
    m = 3
    batch = vector.BatchCoverageEnv(m, **SMALL)
    batch.reset(seed=40)
    singles = [CoverageEnv(**SMALL) for _ in range(m)]
    for e, env in enumerate(singles):
        env.reset(seed=40 + e)
    agents = singles[0].possible_agents
    for k in range(1, 4):
        obs = batch.reset()
        for e, env in enumerate(singles):
            o, _ = env.reset()
            assert int(batch.episode_seeds()[e]) == episode_seed(40 + e, k)
            np.testing.assert_array_equal(obs[e], np.stack([o[a] for a in agents]))
    # Auto-reset continues the same stream: episode 4 of each env.
    zeros = np.zeros((m, 3, 3), np.float32)
    for _ in range(12):
        obs, *_ = batch.step(zeros)
    for e, env in enumerate(singles):
        o, _ = env.reset()
        assert int(batch.episode_seeds()[e]) == episode_seed(40 + e, 4)
        np.testing.assert_array_equal(obs[e], np.stack([o[a] for a in agents]))


# ----- 7. one action rule for every path -----


def test_huge_finite_float64_actions_are_clipped_on_every_path():
    big = np.array([1e39, -1e39, 1e39])
    env = CoverageEnv(**SMALL)
    env.reset(seed=1)
    _, r_big, *_ = env.step({a: big for a in env.agents})
    env.reset(seed=1)
    _, r_one, *_ = env.step({a: np.sign(big).astype(np.float32) for a in env.agents})
    assert r_big == r_one
    b = vector.BatchCoverageEnv(2, **SMALL)
    b.reset(seed=1)
    _, rew, *_ = b.step(np.broadcast_to(big, (2, 3, 3)))
    assert rew[0] == np.float32(r_one["drone_0"])  # clipped, not cast to inf
    g = vector.GymVectorEnv(num_envs=2, **SMALL)
    g.reset(seed=1)
    _, rg, *_ = g.step(np.broadcast_to(big, (6, 3)))
    assert rg[0] == np.float64(rew[0])


def test_bool_and_non_real_actions_are_refused_on_every_path():
    env = CoverageEnv(**SMALL)
    env.reset(seed=1)
    acts = {a: np.zeros(3, np.float32) for a in env.agents}
    acts["drone_1"] = np.array([True, False, True])
    with pytest.raises(ActionError) as e:
        env.step(acts)
    assert e.value.agent == "drone_1"
    b = vector.BatchCoverageEnv(2, **SMALL)
    b.reset(seed=1)
    g = vector.GymVectorEnv(num_envs=2, **SMALL)
    g.reset(seed=1)
    for step, shape in ((b.step, (2, 3, 3)), (g.step, (6, 3))):
        with pytest.raises(ArgumentError, match="real numbers"):
            step(np.ones(shape, bool))
    assert b.engine.step_counts().tolist() == [0, 0]


def test_float64_actions_are_lock_step_identical_in_batch_and_parallel_env():
    """With one conversion rule the batch and the ParallelEnv take the same numbers, whatever
    the dtype (float64, integers, out of range)."""
    m = 2
    batch = vector.BatchCoverageEnv(m, **SMALL)
    batch.reset(seed=8)
    singles = [CoverageEnv(**SMALL) for _ in range(m)]
    for e, env in enumerate(singles):
        env.reset(seed=8 + e)
    agents = singles[0].possible_agents
    rng = np.random.default_rng(2)
    for t in range(10):
        acts = rng.uniform(-3, 3, (m, 3, 3)) if t % 2 else rng.integers(-2, 3, (m, 3, 3))
        _, rew, *_ = batch.step(acts)
        for e, env in enumerate(singles):
            o, r, *_ = env.step({a: acts[e, k] for k, a in enumerate(agents)})
            assert rew[e] == np.float32(r["drone_0"])
            np.testing.assert_array_equal(batch.obs[e], np.stack([o[a] for a in agents]))


def test_fortran_ordered_batch_actions_are_read_in_logical_order():
    rng = np.random.default_rng(5)
    acts = rng.uniform(-1, 1, (6, 3)).astype(np.float32)
    rewards = []
    for a in (acts, np.asfortranarray(acts), acts.T.copy().T):
        b = vector.BatchCoverageEnv(2, **SMALL)
        b.reset(seed=1)
        _, rew, *_ = b.step(a)
        rewards.append(rew.copy())
    assert not np.asfortranarray(acts).flags.c_contiguous
    np.testing.assert_array_equal(rewards[0], rewards[1])
    np.testing.assert_array_equal(rewards[0], rewards[2])


def test_errors_are_ours():
    assert issubclass(ArgumentError, swarmcover.SwarmcoverError) and issubclass(ConfigError, swarmcover.SwarmcoverError)
