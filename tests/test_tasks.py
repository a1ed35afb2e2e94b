"""swarmcover.tasks: the registry, the train/test seed split, make() and the docs table."""

from __future__ import annotations

import dataclasses
import json
import pickle
import re
from pathlib import Path

import numpy as np
import pytest

import swarmcover
from swarmcover import ArgumentError, CoverageEnv, tasks

DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmark.md"


PAPER = ["paper-n3", "paper-n4", "paper-n6", "paper-n8", "paper-n10"]
MAPS = ["l_field-n4", "lake-n4", "corridor-n4", "campus-n6", "procedural-n6"]
REALISM = {"cellular-n6": "cellular", "failures-n6": "failures", "wind4-n6": "gusty"}


def test_paper_and_map_tasks_are_registered_with_their_drone_counts():
    assert tasks.names() == PAPER + MAPS + list(REALISM)
    assert [tasks.get(n).n_drones for n in tasks.names()] == [3, 4, 6, 8, 10, 4, 4, 4, 6, 6, 6, 6, 6]
    for name in MAPS:
        assert dict(tasks.get(name).overrides) == {"scenario": name.rsplit("-", 1)[0]}
    for name, scenario in REALISM.items():
        assert dict(tasks.get(name).overrides) == {"scenario": scenario}
    assert swarmcover.tasks is tasks  # the package exports the module lazily


def test_tiers_partition_the_suite():
    by_tier = [tasks.names(tier=t) for t in tasks.TIERS]
    assert sorted(sum(by_tier, [])) == sorted(tasks.names())
    assert by_tier == [["paper-n3", "paper-n4"], ["paper-n6", "l_field-n4", "lake-n4", "corridor-n4", "cellular-n6"],
                       ["paper-n8", "paper-n10", "campus-n6", "procedural-n6", "failures-n6", "wind4-n6"]]


@pytest.mark.parametrize("name", MAPS)
def test_map_tasks_build_their_map(name):
    env = tasks.make(name, split="test")
    env.reset()
    m = env.metrics()
    assert m["geofence_hits"] == 0 and m["coverable_area_m2"] > 0
    env.close()


def test_realism_tasks_turn_their_features_on():
    cfg = tasks.get("wind4-n6").config()
    assert cfg["wind"]["mean_mps"] == [4.0, 0.0] and cfg["wind"]["gps_sigma_m"] == 0.5
    assert cfg["nmpc"]["wind_observer_tau_s"] == 2.0
    assert tasks.get("cellular-n6").config()["bandwidth"]["field"] == "cellular"
    assert tasks.get("failures-n6").config()["failures"]["schedule"] == [{"agent": 2, "time_s": 300.0}]
    env = tasks.make("cellular-n6", split="test")
    env.reset()
    low, high = (env.engine.bandwidth_grid(8, 8, z_m=z) for z in (6.0, 15.0))
    assert (low != high).any()  # the field depends on the altitude
    env.close()


def test_the_procedural_task_draws_a_new_map_per_test_seed():
    env = tasks.make("procedural-n6", split="test")
    maps = []
    for _ in range(2):
        env.reset()
        maps.append(repr(env.map_geometry()["zones"]))
    assert maps[0] != maps[1]
    env.close()


def test_test_seeds_are_fixed_and_never_train_seeds():
    for name in tasks.names():
        test, train = tasks.seeds(name, "test"), tasks.seeds(name, "train")
        assert test == tuple(range(10**9, 10**9 + 10))
        assert train == range(0, 10**9)
        assert not any(s in train for s in test)


@pytest.mark.parametrize(
    "call, arg",
    [
        (lambda: tasks.get("paper-n5"), "name"),
        (lambda: tasks.make("maze"), "name"),
        (lambda: tasks.seeds("paper-n3", "validation"), "split"),
        (lambda: tasks.make("paper-n3", split="eval"), "split"),
        (lambda: tasks.names(tier="extreme"), "tier"),
        (lambda: tasks.describe(3), "name"),
    ],
)
def test_unknown_choices_raise_argument_error_listing_the_valid_ones(call, arg):
    with pytest.raises(ArgumentError) as e:
        call()
    assert e.value.name == arg
    valid = {"name": "paper-n3", "split": "train, test", "tier": "easy, standard, hard"}[arg]
    assert valid in str(e.value) or arg == "name" and "string" in str(e.value)


def test_get_accepts_the_versioned_id_and_the_task():
    task = tasks.get("paper-n6-v1")
    assert task.name == "paper-n6" and task.id == "paper-n6-v1"
    assert tasks.get(task) is task
    with pytest.raises(ArgumentError):
        tasks.get("paper-n6-v2")


def test_tasks_are_frozen_and_their_overrides_read_only():
    task = tasks.get("paper-n3")
    with pytest.raises(dataclasses.FrozenInstanceError):
        task.n_drones = 5
    with pytest.raises(TypeError):
        task.overrides["area_width_m"] = 50.0
    assert pickle.loads(pickle.dumps(task)) == task


def test_describe_is_json_and_matches_the_env():
    d = tasks.describe("paper-n8")
    assert json.loads(json.dumps(d)) == d
    assert d["id"] == "paper-n8-v1" and d["tier"] == "hard" and d["test_seeds"][0] == 10**9
    env = tasks.make("paper-n8")
    assert env.max_cycles == d["max_cycles"] == 20_000
    assert len(env.possible_agents) == d["n_drones"] == 8


def test_test_env_walks_the_test_seeds_in_order_and_cycles():
    env = tasks.make("paper-n3", split="test")
    assert isinstance(env, CoverageEnv)
    seen = []
    for _ in range(11):
        env.reset()
        seen.append(env.episode_seed)
    assert seen == list(tasks.seeds("paper-n3", "test")) + [10**9]


def test_an_explicit_seed_must_belong_to_the_split():
    test_env, train_env = tasks.make("paper-n3", split="test"), tasks.make("paper-n3")
    with pytest.raises(ArgumentError) as e:
        test_env.reset(seed=0)
    assert e.value.name == "seed"
    with pytest.raises(ArgumentError) as e:
        train_env.reset(seed=10**9)
    assert e.value.name == "seed" and "train seed" in str(e.value)
    test_env.reset(seed=10**9 + 3)
    assert test_env.episode_seed == 10**9 + 3


def test_seedless_train_resets_stay_in_the_train_range_and_follow_the_last_seed():
    a, b = tasks.make("paper-n3"), tasks.make("paper-n3")
    runs = []
    for env in (a, b):
        env.reset(seed=7)
        seeds = []
        for _ in range(20):
            env.reset()
            seeds.append(env.episode_seed)
        runs.append(seeds)
    assert runs[0] == runs[1]
    assert all(0 <= s < tasks.TRAIN_SEED_END for s in runs[0])


def test_the_same_seed_is_the_same_episode_as_the_plain_env():
    env = tasks.make("paper-n4", split="test")
    plain = swarmcover.coverage_v0.parallel_env(**tasks.get("paper-n4").env_kwargs())
    obs, _ = env.reset()
    obs_plain, _ = plain.reset(seed=10**9)
    for a in env.possible_agents:
        np.testing.assert_array_equal(obs[a], obs_plain[a])
    np.testing.assert_array_equal(env.engine.bandwidth_grid(10, 10), plain.engine.bandwidth_grid(10, 10))


def test_test_seeds_are_different_bandwidth_maps():
    env = tasks.make("paper-n3", split="test")
    grids = []
    for _ in range(3):
        env.reset()
        grids.append(env.engine.bandwidth_grid(10, 10))
    assert not np.array_equal(grids[0], grids[1]) and not np.array_equal(grids[1], grids[2])


def test_make_refuses_scenario_keywords_but_renders():
    with pytest.raises(ArgumentError) as e:
        tasks.make("paper-n3", raster_cell_m=0.5)
    assert e.value.name == "raster_cell_m"
    env = tasks.make("paper-n3", split="test", render_mode="rgb_array")
    env.reset()
    assert env.render().ndim == 3


def test_task_env_pickles_with_its_task_and_split():
    env = pickle.loads(pickle.dumps(tasks.make("paper-n6", split="test")))
    assert env.task.id == "paper-n6-v1" and env.split == "test"
    env.reset()
    assert env.episode_seed == 10**9


def test_a_train_env_passes_the_pettingzoo_parallel_api_test():
    from pettingzoo.test import parallel_api_test

    parallel_api_test(tasks.make("paper-n3"), num_cycles=50)  # it resets with seed 0: a train seed


def test_the_reference_policy_flies_a_task_env():
    env = tasks.make("paper-n3", split="test")
    obs, _ = env.reset()
    policy = swarmcover.ReferencePolicy(env)
    for _ in range(5):
        obs, *_ = env.step(policy.act(obs))
    assert env.metrics()["steps"] == 5


def test_one_entry_adds_a_task(monkeypatch):
    monkeypatch.setattr(tasks, "_REGISTRY", dict(tasks._REGISTRY))
    small = tasks.register(
        tasks.Task("small-60", 1, "easy", "a 60 m square", n_drones=3, max_cycles=500, overrides={"area_width_m": 60.0, "area_height_m": 60.0})
    )
    assert "small-60" in tasks.names(tier="easy")
    env = tasks.make("small-60", split="test")
    assert env.config["area"]["width_m"] == 60.0 and env.max_cycles == 500
    assert "| `small-60` | 1 | easy | 3 | 50 | `area_width_m=60.0`, `area_height_m=60.0` |" in tasks.markdown_table()
    with pytest.raises(ArgumentError):
        tasks.register(small)


def test_bad_task_fields_raise():
    with pytest.raises(ArgumentError) as e:
        tasks.Task("x", 1, "medium", "", n_drones=3)
    assert e.value.name == "tier"
    with pytest.raises(ArgumentError) as e:
        tasks.Task("x", 1, "easy", "", n_drones=3, n_test_seeds=1)
    assert e.value.name == "n_test_seeds"


def test_docs_table_is_the_registry():
    text = DOC.read_text()
    found = re.search(r"<!-- tasks:start -->\n(.*?)<!-- tasks:end -->", text, re.S)
    assert found, "docs/benchmark.md lacks the <!-- tasks:start/end --> block"
    assert found.group(1) == tasks.markdown_table(), "regenerate the table with swarmcover.tasks.markdown_table()"
