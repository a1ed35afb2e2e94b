"""Ray: evaluation sweeps and ``swarmcover bench`` as Ray tasks, RLlib training and the RLlib
policy adapter (``swarmcover.distributed``, ``swarmcover.rllib_env``, ``swarmcover.rllib_policy``).

The cluster tests share one run of ``tests/ray_cluster_job.py``: a head and a second node on
127.0.0.1 started with ``ray start`` inside a network namespace that has only loopback
(``unshare --user --map-root-user --net``; Ray's GCS server and raylets listen on every
interface whatever ``--node-ip-address`` says, so the namespace is what keeps them off the
network). The job trains one RLlib iteration, runs sweeps (one with a worker killed mid-episode)
and always stops the cluster; the tests here repeat the runs locally and compare bit for bit.
Everything that needs Ray is skipped, with the reason, when the ``ray`` extra is absent.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from swarmcover import bench, cli, evaluate, tasks
from swarmcover.errors import ArgumentError

from ray_shared import BENCH_KW, KILL_TASK, ROOT, SWEEP_POLICIES, SWEEP_TASK, register_tasks

try:
    import ray  # noqa: F401

    RAY_MISSING = None
except ImportError as e:
    RAY_MISSING = f"the ray extra is not installed ({e}); pip install 'swarmcover[ray]' to run the Ray tests"

needs_ray = pytest.mark.skipif(RAY_MISSING is not None, reason=RAY_MISSING or "")
JOB = Path(__file__).with_name("ray_cluster_job.py")


@pytest.fixture
def registered(monkeypatch):
    monkeypatch.setattr(tasks, "_REGISTRY", dict(tasks._REGISTRY))
    register_tasks()


def _stable(episodes):
    return [{k: v for k, v in e.items() if k != "wall_time_s"} for e in episodes]


# -- without Ray --------------------------------------------------------------------------------


def test_ray_and_jobs_exclude_each_other(tmp_path, capsys):
    for argv in (["bench", "--policy", "random", "--no-figures"], ["evaluate", "--policies", "random"]):
        with pytest.raises(SystemExit) as e:
            cli.main([*argv, "--ray", "auto", "--jobs", "2", "--out", str(tmp_path)])
        assert e.value.code == 2
        assert "--ray and --jobs exclude each other" in capsys.readouterr().err


def test_ray_without_the_extra_is_a_usage_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(SystemExit) as e:
        cli.main(["evaluate", "--policies", "random", "--ray", "auto", "--out", str(tmp_path)])
    assert e.value.code == 2
    assert 'pip install "swarmcover[ray]"' in capsys.readouterr().err


@pytest.mark.parametrize("spec, needle", [("rllib:/no/such/checkpoint", "not a checkpoint of baselines/train_rllib.py"),
                                          ("ppo:/no/such/model.zip", "no such model file")])
def test_a_bad_model_path_names_the_policy(spec, needle):
    with pytest.raises(ArgumentError, match=needle) as e:
        evaluate.resolve_policies([spec])
    assert e.value.name == "policies"


def test_a_shipped_sb3_model_plays_as_the_file(registered):
    factory = evaluate.resolve_policies(SWEEP_POLICIES[2:])[0][1]
    shipped = factory.shipped(factory.payload())
    kw = SWEEP_TASK.env_kwargs()
    a = bench.run_episode(kw, factory, SWEEP_TASK.test_seeds[0])["metrics"]
    b = bench.run_episode(kw, shipped, SWEEP_TASK.test_seeds[0])["metrics"]
    assert a == b and a["steps"] == SWEEP_TASK.max_cycles


# -- the MultiAgentEnv (Ray installed, no cluster) ----------------------------------------------


def _ma_env(worker_index: int = 0, **env_kwargs):
    from ray.rllib.env.env_context import EnvContext

    from swarmcover.rllib_env import CoverageMultiAgentEnv

    kw = {"n_drones": 3, "raster_cell_m": 0.5, "max_cycles": 25, **env_kwargs}
    return CoverageMultiAgentEnv(EnvContext({"env_kwargs": kw, "action_repeat": 10}, worker_index=worker_index))


@needs_ray
def test_the_env_passes_rllib_checks_without_resetting_in_its_constructor():
    from ray.rllib.utils.pre_checks.env import check_multiagent_environments

    env = _ma_env()
    assert env.env.engine.phase == "needs_reset"  # no unseeded reset on construction
    assert env.possible_agents == ["drone_0", "drone_1", "drone_2"]
    assert set(env.observation_spaces) == set(env.action_spaces) == set(env.possible_agents)
    check_multiagent_environments(env)


@needs_ray
def test_the_env_seeds_every_runner_apart_on_train_seeds():
    first = [_ma_env(w).reset(seed=7)[0]["drone_0"] for w in (1, 1, 2)]
    assert (first[0] == first[1]).all() and not (first[0] == first[2]).all()
    env = _ma_env(1)
    env.reset(seed=7)
    seeds = [env.env._seed_base]
    for _ in range(3):
        env.reset()
        seeds.append(env.env._seed_base)
    assert len(set(seeds)) == 4 and all(s < tasks.TRAIN_SEED_END for s in seeds)


@needs_ray
def test_truncation_returns_every_agents_final_observation_and_summed_reward():
    import numpy as np

    env = _ma_env(max_cycles=25)
    obs, _ = env.reset(seed=3)
    twin = env.env.__class__(n_drones=3, raster_cell_m=0.5, max_cycles=25)
    twin.reset(seed=env.env._seed_base)
    action = {a: np.full(3, 0.5, np.float32) for a in env.possible_agents}
    for k, repeat in enumerate((10, 10, 5)):
        obs, rew, term, trunc, _ = env.step(action)
        steps = [twin.step(action)[1] for _ in range(repeat)]
        assert set(obs) == set(rew) == set(env.possible_agents)
        assert all(rew[a] == pytest.approx(sum(s[a] for s in steps), rel=0, abs=1e-9) for a in env.possible_agents)
        assert trunc["__all__"] == (k == 2) and not term["__all__"]
    assert all(trunc[a] for a in env.possible_agents) and env.agents == []


@needs_ray
def test_role_layout_maps_the_leader_apart():
    from swarmcover import rllib_env

    assert [rllib_env.mapping_fn("role")(a) for a in ("drone_0", "drone_1", "drone_5")] == ["leader", "follower", "follower"]
    assert {rllib_env.mapping_fn("shared")(a) for a in ("drone_0", "drone_3")} == {"shared"}
    with pytest.raises(ValueError, match="layout"):
        rllib_env.module_ids("each")


# -- a two-node cluster on 127.0.0.1 ------------------------------------------------------------


def _isolation() -> list[str]:
    """The command prefix that runs the cluster in a loopback-only network namespace; skips
    (with the reason) when this machine cannot make one. SWARMCOVER_RAY_TEST_NETWORK=host runs
    it on the host's network instead (Ray then listens on every interface)."""
    from swarmcover import distributed

    if os.environ.get("SWARMCOVER_RAY_TEST_NETWORK") == "host":
        return []
    why = distributed.isolation_error()
    if why is not None:
        pytest.skip(f"cannot give the Ray cluster a loopback-only network namespace: {why} "
                    "(SWARMCOVER_RAY_TEST_NETWORK=host runs it on the host network)")
    return list(distributed.UNSHARE)


@pytest.fixture(scope="module")
def cluster_run(tmp_path_factory):
    if RAY_MISSING is not None:
        pytest.skip(RAY_MISSING)
    prefix = _isolation()
    work = tmp_path_factory.mktemp("ray_job")
    env = {**os.environ, "RAY_AUTH_MODE": "disabled"}  # the cluster is reachable from inside the namespace only
    if not prefix:
        env.pop("RAY_AUTH_MODE")
    res = subprocess.run([*prefix, sys.executable, str(JOB), str(work)], capture_output=True, text=True, timeout=900,
                         env=env, cwd=str(ROOT))
    summary_path = work / "summary.json"
    assert res.returncode == 0 and summary_path.exists(), res.stdout[-3000:] + res.stderr[-5000:]
    return work, json.loads(summary_path.read_text()), bool(prefix)


def test_the_cluster_has_two_nodes_on_loopback_and_is_stopped(cluster_run):
    _, summary, isolated = cluster_run
    assert [(n["alive"], n["cpus"], n["ip"]) for n in summary["nodes"]] == [(True, 1.0, "127.0.0.1")] * 2
    assert summary["left_running"] == []
    if isolated:
        assert summary["interfaces"] == ["lo"]  # nothing the cluster listens on is reachable from outside


def test_a_ray_sweep_uses_both_nodes_and_matches_the_local_run(cluster_run, registered, tmp_path):
    work, summary, _ = cluster_run
    sweep = summary["sweep"]
    assert len(sweep["ray_nodes"]) == 2 and sum(sweep["ray_nodes"]) == 2 * len(sweep["policies"])
    assert sweep["ray_put_calls"] == ["dict", "dict"]  # each learned model (SB3, RLlib) put once, for 2 episodes each
    evaluate.run([SWEEP_TASK.name], sweep["policies"], seeds=2, out=str(tmp_path), progress=False)
    remote = _stable(evaluate.load_episodes(str(work / "sweep")))
    local = _stable(evaluate.load_episodes(str(tmp_path)))
    assert remote == local
    assert {e["policy"] for e in remote} == {"frontier", "random", "ppo_n3_seed0", "rllib_rllib"}
    assert json.loads((work / "sweep" / evaluate.LEADERBOARD_JSON).read_text()) == json.loads(
        (tmp_path / evaluate.LEADERBOARD_JSON).read_text())


def test_bench_on_ray_matches_the_local_run(cluster_run):
    work, _, _ = cluster_run
    timing = ("wall_time_s", "sim_s_per_wall_s", "steps_per_s")
    remote = json.loads((work / "bench.json").read_text())
    local = bench.jsonable(bench.run_suite(**BENCH_KW, progress=False))
    assert [{k: v for k, v in r.items() if k not in timing} for r in remote] == \
        [{k: v for k, v in r.items() if k not in timing} for r in local]


def test_the_bench_command_runs_on_ray(cluster_run):
    work, summary, _ = cluster_run
    assert summary["bench_cli_exit"] == 0
    doc = json.loads((work / "bench_cli" / "results.json").read_text())
    assert doc["complete"] and doc["ray"].startswith("127.0.0.1:") and [r["seed"] for r in doc["runs"]] == [0, 1]


def test_a_killed_worker_loses_no_finished_episode(cluster_run, registered, tmp_path):
    work, summary, _ = cluster_run
    killed = summary["killed"]
    assert killed["error"] is None and killed["killed_pid"] is not None
    final = {e["key"]: e for e in evaluate.load_episodes(str(work / "killed"))}
    assert len(final) == KILL_TASK.n_test_seeds
    assert killed["episodes_before_kill"] and all(final[e["key"]] == e for e in killed["episodes_before_kill"])
    evaluate.run([KILL_TASK.name], ["random"], out=str(tmp_path), jobs=2, progress=False)
    assert _stable(final.values()) == _stable(evaluate.load_episodes(str(tmp_path)))


def test_one_rllib_iteration_trains_and_checkpoints(cluster_run):
    work, summary, _ = cluster_run
    rllib = summary["rllib"]
    assert rllib["iterations"] == 1 and rllib["agent_steps"] >= 200 * SWEEP_TASK.n_drones  # --train-batch 200 env steps
    meta = json.loads((work / "rllib" / "checkpoint" / "swarmcover_policy.json").read_text())
    assert meta["layout"] == "role" and meta["modules"] == ["leader", "follower"] and meta["action_repeat"] == 10
    config = json.loads((work / "rllib" / "config.json").read_text())
    assert config["env_runners"] == 2 and "train_rllib.py" in config["command"] and len(config["history"]) == 1
