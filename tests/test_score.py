"""swarmcover.score (the benchmark score) and swarmcover.stats (bootstrap CIs, ranking)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import swarmcover
from swarmcover import ArgumentError, stats, tasks
from swarmcover.scoring import DEFAULT_WEIGHTS, ScoreWeights, score

# Paper scenario, N = 3, episode seed 0 (baselines/results/metrics_suite/leaderboard.json): the reference,
# the scripted frontier follower and a PPO model, SPEC §4 metrics (the keys the score reads).
REFERENCE = {"steps": 14460, "sim_time_s": 1446.0, "coverage": 0.99, "mean_quality": 0.936, "stitchable_fraction": 1.0,
             "min_distance_m": 3.849, "unsafe_steps": 242, "t_lower_bound_s": 274.93, "efficiency": 0.1901}
FRONTIER = {"steps": 4024, "sim_time_s": 402.4, "coverage": 0.99, "mean_quality": 0.9095, "stitchable_fraction": 0.0323,
            "min_distance_m": 1.0847, "unsafe_steps": 253, "t_lower_bound_s": 274.93, "efficiency": 0.6832}
PPO_SAFE = {"steps": 4643, "sim_time_s": 464.3, "coverage": 0.99, "mean_quality": 0.8598, "stitchable_fraction": 0.0093,
            "min_distance_m": 4.5682, "unsafe_steps": 0, "t_lower_bound_s": 274.93, "efficiency": 0.5921}


def metrics(coverage=0.99, stitch=1.0, efficiency=0.5, quality=0.9, unsafe_steps=0, min_distance_m=5.0, **extra):
    """A finished 1000-step (100 s) episode with the given components."""
    return {"steps": 1000, "sim_time_s": 100.0, "coverage": coverage, "stitchable_fraction": stitch, "efficiency": efficiency,
            "mean_quality": quality, "unsafe_steps": unsafe_steps, "min_distance_m": min_distance_m, **extra}


def random_metrics(rng, n, safe):
    """n episodes with uniformly random components; ``safe`` chooses zero or 1–1000 unsafe steps."""
    unsafe = np.zeros(n, int) if safe else rng.integers(1, 1001, n)
    return [
        metrics(rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(0, 1), int(u),
                rng.uniform(4, 20) if u == 0 else rng.uniform(0, 4))
        for u in unsafe
    ]


# ----- the score -----


def test_score_of_a_real_episode_reports_every_factor():
    env = tasks.make("paper-n3", split="test")
    env.reset()
    for _ in range(30):
        env.step({a: np.array([0.5, -0.5, 0.2], np.float32) for a in env.agents})
    s = swarmcover.score(env.metrics(), "paper-n3")
    assert set(s) >= {"score", "coverage", "time", "quality", "stitch", "safety", "unsafe_s", "closest_ratio", "weights"}
    assert s["time"] == 0.0  # target not reached: no time credit
    w = DEFAULT_WEIGHTS
    product = s["coverage"] * s["stitch"] * (1 - w.time + w.time * s["time"]) * (1 - w.quality + w.quality * s["quality"]) * s["safety"]
    assert s["score"] == pytest.approx(product) and 0.0 < s["score"] < 0.02


def test_the_stitching_reference_beats_the_fast_policies():
    """The issue's point: speed with scattered footprints is not the mission. Both fast policies
    reach 99 % 3× sooner; the reference wins by more than 25× even against PPO's safe episode."""
    ref, front, ppo = (score(m, "paper-n3")["score"] for m in (REFERENCE, FRONTIER, PPO_SAFE))
    assert ref > 25 * max(front, ppo)
    assert ref == pytest.approx(0.252, abs=0.001)


def test_a_hovering_swarm_scores_near_zero():
    """Perfect stitching, quality and safety over the start area (1 % covered) are worth ~1 %."""
    hover = metrics(coverage=0.012, stitch=1.0, efficiency=None, quality=0.98)
    assert score(hover)["score"] < 0.013


def test_bounded_in_unit_interval():
    rng = np.random.default_rng(1)
    values = [score(m)["score"] for safe in (True, False) for m in random_metrics(rng, 500, safe)]
    assert min(values) >= 0.0 and max(values) <= 1.0
    assert score(metrics(coverage=1.0, stitch=1.0, efficiency=1.0, quality=1.0))["score"] == 1.0


@pytest.mark.parametrize(
    "field, low, high",
    [("coverage", 0.3, 0.8), ("stitchable_fraction", 0.2, 0.9), ("efficiency", 0.1, 0.7), ("mean_quality", 0.4, 0.95),
     ("unsafe_steps", 200, 10), ("min_distance_m", 0.5, 3.0)],
)
def test_monotone_in_each_component(field, low, high):
    """Raising one component (fewer unsafe steps, a larger closest distance) raises the score
    strictly, at every one of 300 random settings of the others (all in the unsafe regime so
    that the safety inputs matter)."""
    rng = np.random.default_rng(2)
    for m in random_metrics(rng, 300, safe=False):
        m["coverage"], m["stitchable_fraction"] = max(m["coverage"], 0.01), max(m["stitchable_fraction"], 0.01)
        m[field] = low
        worse = score(m)["score"]
        m[field] = high
        assert score(m)["score"] > worse


def test_a_violation_costs_more_than_time_and_quality_can_buy():
    """The claim, precisely: for equal coverage C > 0 and stitchable fraction σ > 0, an episode
    with a violation (≥ 1 unsafe step) scores strictly below one without, whatever the time
    efficiency and quality of either, and however shallow or brief the violation."""
    rng = np.random.default_rng(3)
    for safe, unsafe in zip(random_metrics(rng, 2000, True), random_metrics(rng, 2000, False)):
        unsafe["coverage"], unsafe["stitchable_fraction"] = safe["coverage"], safe["stitchable_fraction"]
        if safe["coverage"] > 0 and safe["stitchable_fraction"] > 0:
            assert score(unsafe)["score"] < score(safe)["score"]
    # The tightest case: the worst safe episode against the best possible unsafe one.
    worst_safe = metrics(efficiency=0.0, quality=0.0)
    best_unsafe = metrics(efficiency=1.0, quality=1.0, unsafe_steps=1, min_distance_m=3.999)
    assert score(best_unsafe)["score"] < score(worst_safe)["score"]
    assert DEFAULT_WEIGHTS.safety_cap == pytest.approx((1 - DEFAULT_WEIGHTS.time) * (1 - DEFAULT_WEIGHTS.quality))


def test_safety_is_graded_by_exposure_and_depth():
    s = score(metrics(unsafe_steps=600, min_distance_m=2.0))  # 60 s inside 2·R_safe = 4 m, half-way in
    assert s["unsafe_s"] == pytest.approx(60.0) and s["closest_ratio"] == pytest.approx(0.5)
    assert s["safety"] == pytest.approx(DEFAULT_WEIGHTS.safety_cap * math.exp(-1.0) * 0.5)


def test_future_keys_geofence_hits_and_drones_lost():
    base = score(metrics())["score"]
    assert score(metrics(geofence_hits=0, drones_lost=0))["score"] == base
    fenced = score(metrics(geofence_hits=50))
    assert fenced["unsafe_s"] == pytest.approx(5.0) and fenced["score"] < base * DEFAULT_WEIGHTS.safety_cap
    assert score(metrics(drones_lost=1))["score"] == 0.0


def test_the_task_supplies_the_coverage_target_and_r_safe():
    lenient = tasks.Task("lenient", 1, "easy", "", n_drones=3, overrides={"coverage_target": 0.9, "drones_r_safe_m": 1.0})
    m = metrics(coverage=0.9, unsafe_steps=10, min_distance_m=1.0)
    assert score(m, lenient)["coverage"] == 1.0 and score(m)["coverage"] == pytest.approx(0.9 / 0.99)
    assert score(m, lenient)["closest_ratio"] == 0.5 and score(m)["closest_ratio"] == 0.25


@pytest.mark.parametrize(
    "bad, arg",
    [({"coverage": float("nan")}, "metrics.coverage"), ({"unsafe_steps": "many"}, "metrics.unsafe_steps"),
     ({"steps": None}, "metrics.steps")],
)
def test_bad_metrics_raise_naming_the_key(bad, arg):
    with pytest.raises(ArgumentError) as e:
        score({**metrics(), **bad})
    assert e.value.name == arg


def test_bad_arguments_raise():
    with pytest.raises(ArgumentError) as e:
        score([0.9, 1.0])
    assert e.value.name == "metrics"
    with pytest.raises(ArgumentError) as e:
        score(metrics(), task="paper-n7")
    assert e.value.name == "name"
    with pytest.raises(ArgumentError) as e:
        ScoreWeights(time=1.0)
    assert e.value.name == "time"


def test_unknown_metric_keys_are_ignored():
    assert score(metrics(coverage_auc=0.7, path_length_m=3000.0))["score"] == score(metrics())["score"]


# ----- bootstrap CIs -----


def test_bootstrap_is_deterministic_in_the_seed_and_brackets_the_mean():
    v = np.random.default_rng(4).normal(0.5, 0.1, 10)
    a, b, c = stats.bootstrap_ci(v, seed=0), stats.bootstrap_ci(v, seed=0), stats.bootstrap_ci(v, seed=1)
    assert a == b and a != c
    assert a[0] == pytest.approx(v.mean()) and a[1] < a[0] < a[2]
    # With the default 10 000 resamples the generator seed moves a 10-value interval's bounds by
    # under 3 % of its width.
    width = a[2] - a[1]
    for k in range(1, 6):
        other = stats.bootstrap_ci(v, seed=k)
        assert abs(a[1] - other[1]) < 0.03 * width and abs(a[2] - other[2]) < 0.03 * width


def test_higher_level_gives_a_wider_interval():
    v = np.random.default_rng(5).uniform(0, 1, 12)
    widths = [np.subtract(*stats.bootstrap_ci(v, level=lv)[2:0:-1]) for lv in (0.8, 0.9, 0.95, 0.99)]
    assert all(w1 < w2 for w1, w2 in zip(widths, widths[1:]))


@pytest.mark.parametrize("method", stats.METHODS)
def test_interval_covers_the_true_mean_about_as_often_as_promised(method):
    """300 samples of 30 normal values: a 90 % interval covers the true mean 84–95 % of the time."""
    rng = np.random.default_rng(6)
    hits = 0
    for k in range(300):
        _, lo, hi = stats.bootstrap_ci(rng.normal(1.0, 1.0, 30), level=0.9, n_boot=1000, seed=k, method=method)
        hits += lo <= 1.0 <= hi
    assert 0.84 * 300 <= hits <= 0.95 * 300


def test_bca_moves_the_interval_toward_the_long_tail():
    v = np.random.default_rng(7).exponential(1.0, 25)
    _, p_lo, p_hi = stats.bootstrap_ci(v, method="percentile")
    _, b_lo, b_hi = stats.bootstrap_ci(v, method="bca")
    assert b_lo > p_lo and b_hi > p_hi


def test_equal_values_give_a_zero_width_interval():
    assert stats.bootstrap_ci([0.3, 0.3, 0.3]) == (0.3, 0.3, 0.3)


@pytest.mark.parametrize(
    "kwargs, arg",
    [({"values": [1.0]}, "values"), ({"values": [1.0, float("inf")]}, "values"), ({"level": 1.0}, "level"),
     ({"n_boot": 10}, "n_boot"), ({"method": "bc"}, "method")],
)
def test_bad_bootstrap_arguments_raise(kwargs, arg):
    with pytest.raises(ArgumentError) as e:
        stats.bootstrap_ci(**{"values": [0.1, 0.2, 0.4], **kwargs})
    assert e.value.name == arg


# ----- aggregation and ranking -----


def records(policy, task, values):
    return [{"policy": policy, "task": task, "seed": 10**9 + i, "score": v} for i, v in enumerate(values)]


def test_aggregate_rows_per_policy_and_task():
    recs = records("ref", "paper-n3", [0.2, 0.25, 0.3]) + records("ref", "paper-n6", [0.1, 0.1]) + records("ppo", "paper-n3", [0.01])
    recs[0]["score"] = score(REFERENCE)  # a score dict counts by its "score"
    rows = {(r["policy"], r["task"]): r for r in stats.aggregate(recs, overall=True)}
    first = rows[("ref", "paper-n3")]
    assert first["n"] == 3 and first["mean"] == pytest.approx((score(REFERENCE)["score"] + 0.55) / 3)
    assert first["ci_low"] < first["mean"] < first["ci_high"]
    assert rows[("ppo", "paper-n3")]["ci_low"] is None  # one episode: no interval
    overall = rows[("ref", "overall")]
    assert overall["n_tasks"] == 2 and overall["mean"] == pytest.approx((first["mean"] + 0.1) / 2)
    assert overall["ci_low"] < overall["mean"] < overall["ci_high"]


def test_aggregate_rejects_records_without_the_fields():
    with pytest.raises(ArgumentError) as e:
        stats.aggregate([{"policy": "ref", "score": 0.2}])
    assert e.value.name == "records"


def row(policy, mean, low, high, task="t"):
    return {"policy": policy, "task": task, "mean": mean, "ci_low": low, "ci_high": high}


def test_rank_separates_only_non_overlapping_intervals():
    ranked = stats.rank([row("c", 0.2, 0.1, 0.3), row("a", 0.8, 0.7, 0.9), row("b", 0.75, 0.6, 0.85)])
    assert [(r["policy"], r["rank"]) for r in ranked] == [("a", 1), ("b", 1), ("c", 3)]


def test_rank_is_not_forced_transitive():
    # A is above C; B overlaps both: A and B tie at 1, C has one policy entirely above it.
    ranked = stats.rank([row("A", 0.8, 0.7, 0.9), row("B", 0.6, 0.45, 0.75), row("C", 0.4, 0.3, 0.5)])
    assert {r["policy"]: r["rank"] for r in ranked} == {"A": 1, "B": 1, "C": 2}


def test_rank_without_an_interval_ties_with_everyone():
    ranked = stats.rank([row("a", 0.9, 0.85, 0.95), row("solo", 0.1, None, None), row("z", 0.1, 0.05, 0.15)])
    assert {r["policy"]: r["rank"] for r in ranked} == {"a": 1, "solo": 1, "z": 2}


def test_rank_refuses_mixed_tasks():
    with pytest.raises(ArgumentError) as e:
        stats.rank([row("a", 0.5, 0.4, 0.6, "paper-n3"), row("b", 0.5, 0.4, 0.6, "paper-n6")])
    assert e.value.name == "rows"


def test_leaderboard_ranks_each_task_from_episode_records():
    rng = np.random.default_rng(8)
    recs = records("good", "paper-n3", rng.normal(0.5, 0.02, 10)) + records("bad", "paper-n3", rng.normal(0.1, 0.02, 10))
    recs += records("good", "paper-n6", rng.normal(0.3, 0.05, 10)) + records("same", "paper-n6", rng.normal(0.3, 0.05, 10))
    board = stats.leaderboard(stats.aggregate(recs))
    assert [(r["policy"], r["rank"]) for r in board["paper-n3"]] == [("good", 1), ("bad", 2)]
    assert [r["rank"] for r in board["paper-n6"]] == [1, 1]


def test_docs_score_table_is_the_stored_episodes_rescored():
    """docs/benchmark.md's measured table is what benchmarks/score_check.py computes from the
    committed episodes (so a change to the score or the CIs cannot leave stale numbers there)."""
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("score_check", root / "benchmarks" / "score_check.py")
    check = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(check)
    table = check.summary(check.from_file(str(root / "benchmarks" / "score_check_results.json"))).strip()
    assert table in (root / "docs" / "benchmark.md").read_text()
