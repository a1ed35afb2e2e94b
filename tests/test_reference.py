"""Properties of the reference controller (issue 3, "What the reference must show").

One bandwidth-aware mission per N ∈ {3, 4, 6, 8, 10} and two blind missions are run once per
session (default config, the paper's bandwidth field, seed 0) inside Rust, two at a time
(``run_episode`` releases the GIL). Figures the issue asks to *report* are printed
(``pytest -s``); properties are asserted.
"""

from __future__ import annotations

import json
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import swarmcover
from swarmcover import coverage_v0
from swarmcover.reference import ReferencePolicy, run_episode
from swarmcover.errors import ArgumentError, ControlError, StateError, SwarmcoverError

NS = (3, 4, 6, 8, 10)
SEED = 0
def _mission(n: int, variant: str = "reference", **keywords) -> dict:
    env = coverage_v0.parallel_env(n_drones=n, **keywords)
    env.reset(seed=SEED)
    policy = ReferencePolicy(env, variant)
    return run_episode(env, policy, SEED)


@pytest.fixture(scope="module")
def missions():
    jobs = [(n, "reference") for n in NS] + [(3, "blind"), (10, "blind")]
    with ThreadPoolExecutor(max_workers=2) as ex:
        results = list(ex.map(lambda j: _mission(*j), jobs))
    out = {(r["n_drones"], r["variant"]): r for r in results}
    print()
    for (n, v), r in sorted(out.items()):
        c = r["controller"]
        print(
            f"N={n:2d} {v:9s} coverage {r['coverage']:.4f} t99 {r['time_to_99_s']} s, quality {r['mean_quality']:.3f}, "
            f"min follower distance {c['min_follower_distance_m']:.3f} m (leader {c['min_leader_distance_m']:.3f} m), "
            f"alt RMSE after climb {c['altitude_rmse_after_climb_m']:.2f} m (vs rate-limited ref {c['altitude_rmse_vs_rate_limited_m']:.2f} m), "
            f"p in band {c['p_in_band'] / max(c['p_samples'], 1):.2f}, recovery {c['steps_in_recovery'] / c['steps']:.3f}, "
            f"QPs unc/box/active set/clarabel {c['qp_unconstrained']}/{c['qp_box_active_set']}/{c['qp_active_set']}/{c['clarabel_calls']}, "
            f"fallbacks {c['fallbacks']}, {r['realtime_factor']:.0f}x real time"
        )
    return out


def test_coverage_reaches_99_percent_for_every_n(missions):
    env = coverage_v0.parallel_env(n_drones=3)
    max_cycles = env.unwrapped.config["max_cycles"]
    for n in NS:
        r = missions[(n, "reference")]
        assert r["coverage"] >= 0.99, (n, r["coverage"])
        assert r["time_to_99_s"] is not None and r["steps"] <= max_cycles, (n, r["steps"])


def test_mission_time_falls_with_n(missions):
    t = {n: missions[(n, "reference")]["time_to_99_s"] for n in NS}
    assert t[10] < 0.9 * t[3], t  # N = 10 clearly faster than N = 3 (measured: 18 % faster)
    # Larger swarms never slower than N = 3 (beyond 3 %: N = 4 sweeps with the same number of
    # passes as N = 3; measured 2.0 % slower since the prioritised (5) made N = 3 3 % faster).
    assert all(t[n] <= 1.03 * t[3] for n in NS), t
    assert t[6] < t[3] and t[8] < t[3], t


def test_committing_the_pass_after_its_turn_shortens_the_mission(missions):
    """`planner.commit_pass_after_turn`: the next pass counts the pass above from its first
    step instead of climbing back to it (measured on seed 0: N = 10 1153 → 895 s, 8 → 6 passes),
    with every pair safe and every step stitchable."""
    env = coverage_v0.parallel_env(n_drones=10, planner_commit_pass_after_turn=True)
    env.reset(seed=SEED)
    r = run_episode(env, ReferencePolicy(env), SEED)
    default = missions[(10, "reference")]
    assert r["coverage"] >= 0.99 and r["time_to_99_s"] < 0.85 * default["time_to_99_s"], (r["time_to_99_s"], default["time_to_99_s"])
    assert r["unsafe_steps"] == 0 and r["stitchable_fraction"] == 1.0
    assert r["controller"]["flip"] < missions[(10, "reference")]["controller"]["flip"]


def test_a_line_abreast_makes_mission_time_fall_with_n(missions):
    """`nmpc.line_abreast_rho` (issue 9, item 5): followers in Tracking fly a line below the
    leader instead of the paper's ring round it, so the union shape's height, which sets the
    pass spacing, grows with N. Goal T99(10) <= 0.7 T99(3) (measured on seed 0: 778 / 366 s =
    0.47; the paper's ring 0.80) with every pair safe, no slack and every step stitchable. Mean
    quality: the goal (>= 0.93) is on the mean over seeds (`benchmarks/mission_scaling.py`:
    0.934 for N = 3 over seeds 0-4); seed 0 alone gives 0.927 for N = 3."""
    runs = {n: _mission(n, nmpc_line_abreast_rho=0.6) for n in (3, 10)}
    for n, r in runs.items():
        assert r["coverage"] >= 0.99, (n, r["coverage"])
        assert r["unsafe_steps"] == 0 and r["controller"]["slack_active"] == 0, (n, r["unsafe_steps"])
        assert r["stitchable_fraction"] == 1.0 and r["mean_quality"] >= 0.92, (n, r["stitchable_fraction"], r["mean_quality"])
        assert r["time_to_99_s"] < missions[(n, "reference")]["time_to_99_s"], n
    assert runs[10]["time_to_99_s"] <= 0.7 * runs[3]["time_to_99_s"], (runs[10]["time_to_99_s"], runs[3]["time_to_99_s"])


def test_a_line_abreast_on_a_map_follows_the_cells():
    """On a map the line hangs in the cell being swept (its rows' spans, above its bottom) and
    the followers keep the paper's ring in transit, in clean-up and in cells lower than the
    line. `l_field` N = 10 stalled at 73 % before the line knew the cells (the line hung out of
    the L's upper arm into the keep-out rows); measured on seed 0: 623 s against 1026 s."""
    line, ring = (_mission(10, scenario="l_field", max_cycles=40000, **kw) for kw in ({"nmpc_line_abreast_rho": 0.6}, {}))
    assert line["coverage"] >= 0.99 and line["unsafe_steps"] == 0 and line["geofence_hits"] == 0, line
    assert line["time_to_99_s"] < 0.8 * ring["time_to_99_s"], (line["time_to_99_s"], ring["time_to_99_s"])


@pytest.mark.parametrize("rho", [0.0, -0.1, 0.8, 1.5, float("nan")])
def test_line_abreast_rho_outside_its_range_is_rejected(rho):
    with pytest.raises(swarmcover.ConfigError) as e:
        coverage_v0.parallel_env(n_drones=3, nmpc_line_abreast_rho=rho)
    assert "line_abreast_rho" in str(e.value)


@pytest.mark.parametrize("buffer_m", [-0.1, 10.5, float("nan"), float("inf"), "0.1"])
def test_separation_buffer_outside_its_range_is_rejected(buffer_m):
    with pytest.raises(swarmcover.ConfigError) as e:
        coverage_v0.parallel_env(n_drones=3, nmpc_separation_buffer_m=buffer_m)
    assert "separation_buffer_m" in str(e.value)


def test_followers_pressed_to_the_outline_keep_the_safety_distance():
    """`nmpc.separation_buffer_m` (issue 9, item 1): `campus` N = 10, seed 0, the whole mission
    with f64 actions. Two followers pinned at the outline under the leader's bottom pass, which
    ignores (5), came to 3.95 m (7 unsafe steps) with rows at exactly 2·R_safe; the followers'
    rows now keep 0.1 m more, and the squeeze lands in that buffer."""
    r = _mission(10, scenario="campus", max_cycles=40000)
    assert r["coverage"] >= 0.99 and r["geofence_hits"] == 0, r
    assert r["unsafe_steps"] == 0 and r["min_distance_m"] >= 4.0, (r["unsafe_steps"], r["min_distance_m"])
    assert r["controller"]["buffer_used"] > 0, r["controller"]


def test_the_clean_up_gives_up_ground_it_cannot_finish_and_goes_on():
    """`procedural` N = 3, seed 0, the whole mission: after the tour the clean-up's goal next to
    a no-fly zone at the outline repeated (the sliver between them is out of every footprint's
    reach from the free space). That used to end the clean-up at 98.8 % with strips along the
    outline left; the goal's frontier block is now skipped and the leader flies on to the
    nearest open block."""
    r = _mission(3, scenario="procedural", max_cycles=40000)
    c = r["controller"]
    assert r["coverage"] >= 0.99 and r["time_to_99_s"] is not None, r["coverage"]
    assert c["cleanup_skipped"] >= 1 and c["cleanup_goals"] > 0, c
    assert r["unsafe_steps"] == 0 and r["geofence_hits"] == 0 and c["fallbacks"] == 0, r


@pytest.mark.parametrize("scenario", ["l_field", "lake", "campus", "corridor", "procedural"])
@pytest.mark.parametrize("n", [4, 8, 12])
def test_every_shipped_map_is_covered_safely(scenario, n):
    """Issue 9, items 1 and 2, for the swarm sizes the other tests do not fly on maps: the whole
    mission, seed 0, f64 path, reaches 99 % of the coverable area with no pair under
    2·R_safe, no geofence hit and no solver fallback (`benchmarks/map_missions.py --drones
    4,8,12 --seeds 3`: the same on seeds 0-2)."""
    r = _mission(n, scenario=scenario, max_cycles=40000)
    assert r["coverage"] >= 0.99 and r["time_to_99_s"] is not None, (scenario, n, r["coverage"])
    assert r["unsafe_steps"] == 0 and r["min_distance_m"] >= 4.0, (scenario, n, r["min_distance_m"])
    assert r["geofence_hits"] == 0 and r["controller"]["fallbacks"] == 0, (scenario, n, r["controller"])


def test_every_pair_keeps_the_safety_distance(missions):
    """(5) for every pair, the leader's included (issue 9): no step of a whole mission with a
    pair under 2·R_safe, and no hard row that needed slack at the next step."""
    env = coverage_v0.parallel_env(n_drones=3)
    r_safe = env.unwrapped.config["drones"]["r_safe_m"]
    for n in NS:
        r = missions[(n, "reference")]
        c = r["controller"]
        assert r["unsafe_steps"] == 0 and r["min_distance_m"] >= 2 * r_safe, (n, r["min_distance_m"])
        assert c["min_follower_distance_m"] >= 2 * r_safe and c["min_leader_distance_m"] >= 2 * r_safe, (n, c)


def test_altitude_tracking_after_the_climb(missions):
    for n in NS:
        c = missions[(n, "reference")]["controller"]
        # Against the reference followed as fast as u_z ≤ 0.1 m/s allows (H(b) jumps by up to 9 m
        # between 10 m bandwidth cells): the controller's own share of the error.
        assert c["altitude_rmse_vs_rate_limited_m"] < 0.5, (n, c)
        assert math.isfinite(c["altitude_rmse_after_climb_m"])


def test_overlap_between_passes_mostly_in_band(missions):
    for n in NS:
        c = missions[(n, "reference")]["controller"]
        assert c["p_samples"] > 1000
        assert c["p_in_band"] / c["p_samples"] > 0.5, (n, c["p_in_band"], c["p_samples"])


def test_solver_outcomes_are_counted(missions):
    for n in NS:
        c = missions[(n, "reference")]["controller"]
        # One solve per drone and step, and one more per drone for each re-solved step.
        assert c["solves"] == n * (c["steps"] + c["reorders"]), (n, c["reorders"])
        outcomes = ("qp_unconstrained", "qp_box_active_set", "qp_active_set", "qp_solved", "qp_almost_solved", "qp_failed")
        assert sum(c[k] for k in outcomes) == c["solves"]
        # The dense active-set solver takes the bulk of the constrained QPs (issue 9, item 4).
        assert c["qp_active_set"] >= 0.8 * (c["solves"] - c["qp_unconstrained"]), (n, c)
        assert c["fallbacks"] == c["qp_failed"]
        assert c["fallbacks"] <= 1e-3 * c["solves"], (n, c["fallbacks"])
        assert 0.0 <= c["steps_in_recovery"] / c["steps"] < 0.5


def test_bandwidth_awareness_buys_quality(missions):
    for n in (3, 10):
        aware, blind = missions[(n, "reference")], missions[(n, "blind")]
        assert blind["coverage"] >= 0.99
        assert aware["mean_quality"] > blind["mean_quality"] + 0.05, (n, aware["mean_quality"], blind["mean_quality"])


def test_policy_drives_the_pettingzoo_env_and_is_deterministic():
    def run(steps):
        env = coverage_v0.parallel_env(n_drones=4)
        obs, _ = env.reset(seed=5)
        pol = ReferencePolicy(env)
        acts = []
        for _ in range(steps):
            a = pol.act(obs)
            assert set(a) == set(env.agents)
            assert all(v.dtype == np.float32 and v.shape == (3,) and np.all(np.abs(v) <= 1) for v in a.values())
            acts.append(np.stack([a[ag] for ag in env.agents]))
            obs, *_ = env.step(a)
        return np.stack(acts), pol.stats, env.unwrapped.engine.states.copy()

    a1, s1, x1 = run(150)
    a2, s2, x2 = run(150)
    assert np.array_equal(a1, a2) and np.array_equal(x1, x2)
    assert s1["steps"] == 150 and s1["state"] in ("tracking", "recovery")
    assert len(s1["reference_xy"]) == 2
    # The leader moves right along the top first (Algorithm 1, flip = 0).
    assert x1[0, 0] > 4.0 + 5.0


def test_reset_is_detected_and_explicit_reset_works():
    env = coverage_v0.parallel_env(n_drones=3)
    obs, _ = env.reset(seed=1)
    pol = ReferencePolicy(env)
    first = pol.act(obs)
    for _ in range(20):
        obs, *_ = env.step(pol.act(obs))
    obs, _ = env.reset(seed=1)
    again = pol.act(obs)  # step counter went back: the controller starts over by itself
    assert all(np.array_equal(first[a], again[a]) for a in first)
    assert pol.stats["steps"] == 1
    pol.reset()
    assert pol.stats["steps"] == 0


def test_bad_input_raises_not_panics():
    env = coverage_v0.parallel_env(n_drones=3)
    with pytest.raises(ValueError):
        ReferencePolicy(env, "nonsense")
    pol = ReferencePolicy(env)
    with pytest.raises(ControlError, match="reset") as e:
        pol.act()  # the world was never reset
    assert e.value.kind == "world"
    from swarmcover._engine import ReferenceController

    other = coverage_v0.parallel_env(n_drones=4)
    other.reset(seed=0)
    with pytest.raises(ControlError, match="4 drones") as e:
        pol.controller.act(other.unwrapped.engine)  # wrong swarm size
    assert e.value.kind == "world"
    with pytest.raises(ArgumentError):
        ReferenceController(env.unwrapped.engine, "sideways")
    with pytest.raises(ControlError) as e:
        ReferenceController.solve_problem(json.dumps({"dt": 0.1}))
    assert e.value.kind == "problem"
    env.reset(seed=0)
    ctl = ReferenceController(env.unwrapped.engine)
    ctl.set_recording(True)
    ctl.act(env.unwrapped.engine)
    prob = ctl.recorded()[1]["problem"]
    prob["s0"] = [float("nan"), 0.0, 6.0]
    with pytest.raises(ControlError, match="problem") as e:
        ReferenceController.solve_problem(prob)
    assert e.value.kind == "problem"


def test_control_error_is_a_swarmcover_error():
    assert issubclass(ControlError, SwarmcoverError) and issubclass(ControlError, ValueError)
    assert swarmcover.ControlError is ControlError
    assert not issubclass(ControlError, (StateError, ArgumentError))


def test_configs_that_validate_never_make_act_raise():
    """Issue 9: a leader w_l made every act() raise, z_max_m = 1e308 gave NaN actions. The
    controller now rejects what it cannot fly when it is built, naming the field; what it
    accepts gives finite actions."""
    env = coverage_v0.parallel_env(n_drones=3, config={"nmpc": {"leader_tracking": {"w_l": 1.0}}})
    with pytest.raises(ControlError, match=r"nmpc\.leader_tracking\.w_l") as e:
        ReferencePolicy(env)
    assert e.value.kind == "config"
    env = coverage_v0.parallel_env(n_drones=3, config={"nmpc": {"follower_tracking": {"w_z": 1e300}}})
    with pytest.raises(ControlError, match=r"nmpc\.follower_tracking\.w_z"):
        ReferencePolicy(env)
    with pytest.raises(swarmcover.ConfigError, match="drones.z_max_m"):
        coverage_v0.parallel_env(n_drones=3, config={"drones": {"z_max_m": 1e308}})
    env = coverage_v0.parallel_env(n_drones=3, config={"drones": {"z_max_m": 1e4}, "nmpc": {"slack_penalty": 1e9}})
    obs, _ = env.reset(seed=0)
    pol = ReferencePolicy(env)
    for _ in range(20):
        acts = pol.act(obs)
        assert all(np.isfinite(a).all() and np.abs(a).max() <= 1.0 + 1e-6 for a in acts.values())
        obs, *_ = env.step(acts)
