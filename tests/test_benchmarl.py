"""The native TorchRL env over the Rust batch and the BenchMARL task: specs, determinism,
lock-step against the batch, TorchRL's reset protocol, one MAPPO iteration through BenchMARL,
and the exported policy played by ``swarmcover evaluate``.

Skipped when the ``benchmarl`` extra (benchmarl, torchrl, tensordict, torch) is absent.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("torchrl", reason="the benchmarl extra is not installed (pip install 'swarmcover[benchmarl]')")
pytest.importorskip("benchmarl", reason="the benchmarl extra is not installed (pip install 'swarmcover[benchmarl]')")

import torch  # noqa: E402
from tensordict import TensorDict  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from swarmcover import CoverageEnv, evaluate, tasks  # noqa: E402
from swarmcover.bench import run_episode  # noqa: E402
from swarmcover.errors import ArgumentError  # noqa: E402
from swarmcover.torchrl_env import GROUP, SwarmcoverTorchEnv  # noqa: E402
from swarmcover.vector import BatchCoverageEnv  # noqa: E402

SMALL = {"n_drones": 3, "raster_cell_m": 0.5, "max_cycles": 60, "action_repeat": 10}


def _actions(rng: np.random.Generator, m: int, n: int) -> np.ndarray:
    return rng.uniform(-1, 1, (m, n, 3)).astype(np.float32)


def _rollout(env: SwarmcoverTorchEnv, steps: int, seed: int = 0) -> list[TensorDict]:
    rng = np.random.default_rng(seed)
    td = env.reset()
    out = []
    for _ in range(steps):
        td.set((GROUP, "action"), torch.from_numpy(_actions(rng, env.batch.num_envs, env.n_drones)))
        td = env.step(td)
        out.append(td.clone())
        td = env.step_mdp(td)
        if td["done"].any():
            td.set("_reset", td["done"].clone())
            td = env.reset(td)
    return out


def test_specs_check_and_shapes():
    env = SwarmcoverTorchEnv(4, seed=1, **SMALL)
    check_env_specs(env)
    td = env.reset()
    assert td[GROUP, "observation"].shape == (4, 3, env.batch.obs_dim)
    assert td["state"].shape == (4, env.batch.engine.state_dim)
    assert env.group_map == {GROUP: ["drone_0", "drone_1", "drone_2"]}
    assert env.max_decisions == 6


def test_same_seed_same_tensors_other_seed_differs():
    a = _rollout(SwarmcoverTorchEnv(3, seed=7, **SMALL), 15)
    b = _rollout(SwarmcoverTorchEnv(3, seed=7, **SMALL), 15)
    c = _rollout(SwarmcoverTorchEnv(3, seed=8, **SMALL), 15)
    assert all((x == y).all() for x, y in zip(a, b))
    assert not all(torch.equal(x["next", GROUP, "observation"], y["next", GROUP, "observation"]) for x, y in zip(a, c))


def test_lock_step_with_the_batch_and_the_reset_protocol():
    env = SwarmcoverTorchEnv(2, seed=5, **SMALL)
    batch = BatchCoverageEnv(2, **SMALL)
    rng = np.random.default_rng(0)
    td = env.reset()
    obs = batch.reset(seed=5)
    singles = [CoverageEnv(**{k: v for k, v in SMALL.items() if k != "action_repeat"}) for _ in range(2)]
    for e, single in enumerate(singles):
        single.reset(seed=5 + e)
    assert np.array_equal(td[GROUP, "observation"].numpy(), obs)
    ended = 0
    for _ in range(13):  # two full episodes of 6 decisions and one more step
        act = _actions(rng, 2, 3)
        td.set((GROUP, "action"), torch.from_numpy(act))
        td = env.step(td)
        obs, reward, term, trunc = batch.step(act)
        done = term | trunc
        expect = np.where(done[:, None, None], batch.terminal_obs, obs)
        assert np.array_equal(td["next", GROUP, "observation"].numpy(), expect)
        assert np.array_equal(td["next", GROUP, "reward"].numpy()[:, :, 0], np.repeat(reward[:, None], 3, axis=1))
        assert np.array_equal(td["next", "done"].numpy()[:, 0], done)
        td = env.step_mdp(td)
        if done.any():
            ended += int(done.sum())
            td.set("_reset", torch.from_numpy(done.copy()).reshape(-1, 1))
            td = env.reset(td)
            # The new episode's first observation: the single env's next episode of the same stream.
            for e in np.flatnonzero(done):
                first, _ = singles[e].reset()
                assert np.array_equal(td[GROUP, "observation"][e].numpy(), np.stack(list(first.values())))
    assert ended == 4


def test_partial_reset_of_a_running_env_is_refused():
    env = SwarmcoverTorchEnv(2, seed=0, **SMALL)
    td = env.reset()
    td.set((GROUP, "action"), torch.zeros(2, 3, 3))
    td = env.step_mdp(env.step(td))
    td.set("_reset", torch.tensor([[True], [False]]))
    with pytest.raises(ArgumentError, match="running environment"):
        env.reset(td)


def test_bad_device_and_discrete_actions_are_refused():
    from swarmcover.benchmarl import SwarmcoverTask

    with pytest.raises(ArgumentError) as e:
        SwarmcoverTorchEnv(2, device="meta", **SMALL)
    assert e.value.name == "device"
    task = SwarmcoverTask.PAPER_N3.get_task()
    with pytest.raises(ArgumentError) as e:
        task.get_env_fun(2, continuous_actions=False, seed=0, device="cpu")
    assert e.value.name == "continuous_actions"
    with pytest.raises(ArgumentError) as e:
        SwarmcoverTask.PAPER_N3.get_task(config={"raster": 0.5})
    assert e.value.name == "raster"


def test_every_task_has_an_enum_member():
    from swarmcover.benchmarl import DEFAULT_CONFIG, SwarmcoverTask, member_name

    assert {member_name(n) for n in tasks.names()} == set(SwarmcoverTask.__members__)
    t = SwarmcoverTask.CAMPUS_N6.get_task()
    assert t.config == DEFAULT_CONFIG and t.task.name == "campus-n6"
    env = t.get_env_fun(2, True, 0, "cpu")()
    assert t.max_steps(env) == -(-t.task.max_cycles // 10)
    assert set(t.observation_spec(env).keys()) == {GROUP}
    assert list(t.state_spec(env).keys()) == ["state"]


def test_reward_scale_shapes_training_only():
    from swarmcover.benchmarl import SwarmcoverTask

    t = SwarmcoverTask.PAPER_N3.get_task()
    assert "reward_scale" not in t.env_kwargs()
    shaped = SwarmcoverTask.PAPER_N3.get_task(config={"reward_scale": 1000.0})
    env = shaped.get_env_fun(2, True, 0, "cpu")()
    assert shaped.env_kwargs()["reward_scale"] == 1000.0
    assert env.batch.config["reward"]["scale"] == 1000.0
    # The task (and so `swarmcover evaluate`) keeps its own scale.
    assert shaped.task.config()["reward"]["scale"] == 100.0


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """One MAPPO iteration through BenchMARL on paper-n3, exported."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "baselines"))
    import train_benchmarl

    out = tmp_path_factory.mktemp("mappo")
    summary = train_benchmarl.train(train_benchmarl._parser().parse_args(
        ["--algorithm", "mappo", "--task", "paper-n3", "--frames", "600", "--frames-per-batch", "600", "--envs", "6",
         "--minibatch-iters", "1", "--out", str(out)]))
    return out, summary


def test_one_mappo_iteration_trains_and_exports(exported):
    out, summary = exported
    assert summary["frames"] == 600 and summary["obs_dim"] == 163 and summary["algorithm"] == "mappo"
    info = json.loads((out / "config.json").read_text())
    assert info["task"] == "paper-n3" and info["action_repeat"] == 10
    assert (out / "policy.pt").stat().st_size > 10_000
    assert list((out / "benchmarl").rglob("*.pt")), "BenchMARL's checkpoint is written"


def test_exported_policy_plays_through_evaluate(exported):
    out, _ = exported
    [(label, factory)] = evaluate.resolve_policies([f"benchmarl:{out}"])
    assert label == out.name and factory.observation_size() == 163
    tiny = tasks.Task("bm-tiny-n3", 1, "easy", "x", n_drones=3, max_cycles=40, overrides={"raster_cell_m": 0.5}, n_test_seeds=2)
    a = run_episode(tiny.env_kwargs(), factory, tiny.test_seeds[0])
    b = run_episode(tiny.env_kwargs(), factory, tiny.test_seeds[0])
    assert a["metrics"] == b["metrics"]  # deterministic actions
    assert a["metrics"]["path_length_m"] > 0
    # A different swarm size plays too (shared parameters: drones fed in groups of three).
    five = tasks.Task("bm-tiny-n5", 1, "easy", "x", n_drones=5, max_cycles=20, overrides={"raster_cell_m": 0.5}, n_test_seeds=2)
    assert run_episode(five.env_kwargs(), factory, five.test_seeds[0])["n_drones"] == 5
    # A map task has another observation layout: refused before any episode runs.
    with pytest.raises(ArgumentError, match="observation features"):
        evaluate.check_fit([tasks.get("campus-n6")], [(label, factory)])


def test_missing_export_is_a_clear_error(tmp_path):
    with pytest.raises(ArgumentError, match="no policy.pt"):
        evaluate.resolve_policies([f"benchmarl:{tmp_path}"])
