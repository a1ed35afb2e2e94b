"""Stable-Baselines3 on the native VecEnv and through SuperSuit (the ``train`` extra: SB3 + torch
are required here, not skipped: CI installs them). Learning quality is measured by
``baselines/evaluate.py``, not asserted here."""

import numpy as np
import pytest
import stable_baselines3 as sb3
import torch
from gymnasium import Wrapper
from stable_baselines3.common.utils import check_for_correct_spaces
from stable_baselines3.common.vec_env import VecCheckNan, VecEnv, VecMonitor, VecNormalize

from swarmcover import ArgumentError, vector
from swarmcover.coverage_v0 import CoverageEnv

KW = dict(n_drones=3, raster_cell_m=0.5, max_cycles=20)


def make(m=4, **kw):
    return vector.make_sb3_vec_env(m, **{**KW, **kw})


def test_is_an_sb3_vecenv_with_consistent_spaces_and_lazy_class():
    env = make()
    assert isinstance(env, VecEnv) and isinstance(env, vector.SB3VecEnv)
    assert env.num_envs == 12
    check_for_correct_spaces(env, env.observation_space, env.action_space)
    assert env.observation_space == CoverageEnv(**KW).observation_space("drone_0")
    assert env.render_mode is None


def test_reset_step_seed_and_terminal_observation_convention():
    env = make()
    seeds = env.seed(10)
    assert seeds == [10, 10, 10, 11, 11, 11, 12, 12, 12, 13, 13, 13]
    obs = env.reset()
    assert obs.shape == (12, env.observation_space.shape[0]) and obs.dtype == np.float32
    assert env.reset_infos[4]["episode_seed"] == 11
    single = CoverageEnv(**KW)
    o, _ = single.reset(seed=11)
    np.testing.assert_array_equal(obs[3:6], np.stack([o[a] for a in single.possible_agents]))
    rng = np.random.default_rng(0)
    prev = obs.copy()
    for t in range(20):
        a = rng.uniform(-1, 1, (12, 3)).astype(np.float32)
        env.step_async(a)
        obs, rew, done, infos = env.step_wait()
        o, r, te, tr, _ = single.step({f"drone_{k}": a[3 + k] for k in range(3)})
        assert rew.shape == (12,) and done.shape == (12,) and len(infos) == 12
        assert rew[4] == np.float32(r["drone_1"])
        assert not np.shares_memory(obs, prev), "copy_obs=True hands out fresh arrays"
        prev = obs
    assert done.all()
    for i, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == env.observation_space.shape
    np.testing.assert_array_equal(infos[5]["terminal_observation"], o["drone_2"])
    # After the auto-reset, env 1's new episode has its stream's next seed.
    seed1 = env.get_attr("episode_seed", indices=4)[0]
    o, _ = single.reset(seed=seed1)
    np.testing.assert_array_equal(obs[3:6], np.stack([o[a] for a in single.possible_agents]))
    # seed() is consumed by the next reset only.
    env.seed(10)
    first = env.reset().copy()
    second = env.reset()
    assert not np.array_equal(first, second)
    env.seed(10)
    np.testing.assert_array_equal(env.reset(), first)


def test_attr_method_wrapping_options_render_and_close():
    env = make(m=2, render_mode="rgb_array")
    assert env.get_attr("agent") == ["drone_0", "drone_1", "drone_2"] * 2
    assert env.get_attr("env_index", indices=[0, 5]) == [0, 1]
    assert env.has_attr("config") and not env.has_attr("no_such_attr")
    assert env.get_attr("n_drones", indices=3) == [3]
    env.set_attr("max_cycles", 7)
    assert env.get_attr("max_cycles") == [7] * 6
    with pytest.raises(ArgumentError):
        env.set_attr("max_cycles", 8, indices=[0])
    with pytest.raises(AttributeError):
        env.set_attr("config", {})
    env.seed(0)
    env.reset()
    for _ in range(3):
        env.step(np.zeros((6, 3), np.float32))
    m = env.env_method("metrics", indices=[1, 4])
    assert [x["steps"] for x in m] == [3, 3] and m[0] == env.env_method("metrics", indices=0)[0]
    assert env.env_method("state", indices=0)[0].shape == (CoverageEnv(**KW).state_space.shape[0],)
    assert env.env_is_wrapped(Wrapper) == [False] * 6
    assert env.env_is_wrapped(Wrapper, indices=[2]) == [False]
    env.set_options({"any": 1})
    assert env._options == [{"any": 1}] * 6
    env.set_options([{} for _ in range(6)])
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert len(env.get_images()) == 6
    with pytest.raises(ArgumentError, match=r"shape \(6, 3\)"):
        env.step(np.zeros((2, 3, 3), np.float32))
    with pytest.raises(ArgumentError):
        env.get_attr("agent", indices=[6])
    env.close()


def test_sb3_wrappers_on_top():
    env = VecCheckNan(VecNormalize(VecMonitor(make()), norm_reward=True), raise_exception=True)
    env.seed(1)
    env.reset()
    ep = []
    for _ in range(45):
        _, _, _, infos = env.step(np.random.default_rng(0).uniform(-1, 1, (12, 3)).astype(np.float32))
        ep += [i["episode"] for i in infos if "episode" in i]
    assert len(ep) == 2 * 12 and all(e["l"] == 20 for e in ep)


def _params(model):
    return torch.cat([p.detach().flatten() for p in model.policy.parameters()])


def test_ppo_learns_2048_steps_with_seed_and_is_reproducible():
    def run():
        env = VecMonitor(make())
        model = sb3.PPO("MlpPolicy", env, seed=3, n_steps=64, batch_size=256, n_epochs=2, device="cpu", verbose=0)
        model.learn(2048)
        return model

    m1, m2 = run(), run()
    assert m1.num_timesteps >= 2048
    assert torch.equal(_params(m1), _params(m2)), "PPO(seed=...) on the native VecEnv is reproducible"
    env = make()
    env.seed(0)
    act, _ = m1.predict(env.reset(), deterministic=True)
    assert act.shape == (12, 3)


def test_supersuit_path_ppo_smoke_and_its_known_seed_limit():
    env = vector.supersuit_vec_env(2, **KW)
    assert env.num_envs == 6
    # Known SuperSuit 3.11 limit (documented in supersuit_vec_env): SB3's seed= calls env.seed().
    with pytest.raises(AttributeError, match="seed"):
        sb3.PPO("MlpPolicy", env, seed=1, n_steps=64, device="cpu")
    env = vector.supersuit_vec_env(2, **KW)
    with pytest.raises(AttributeError, match="seed"):
        env.reset(seed=5)  # SB3VecEnvWrapper.reset(seed=) calls the same missing seed()
    # The workaround: seed the inner ConcatVecEnv (copy c gets seed + c).
    obs, _ = env.venv.reset(seed=5)
    single = CoverageEnv(**KW)
    o, _ = single.reset(seed=5)
    np.testing.assert_array_equal(obs[:3], np.stack([o[a] for a in single.possible_agents]))
    model = sb3.PPO("MlpPolicy", VecMonitor(env), n_steps=128, batch_size=256, n_epochs=2, device="cpu", verbose=0)
    model.learn(2048)
    assert model.num_timesteps >= 2048


def test_train_and_evaluate_scripts_end_to_end(tmp_path):
    """baselines/train_ppo.py saves a loadable model + exact config; evaluate.py scores it next to
    `random` and writes leaderboard.md / .json (tiny budgets: this checks the plumbing only)."""
    import importlib.util
    import json
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[1] / "baselines"

    def load(name):
        spec = importlib.util.spec_from_file_location(name, root / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    train, evaluate = load("train_ppo"), load("evaluate")
    for s in (0, 1):
        train.main(["--steps", "1024", "--seed", str(s), "--num-envs", "2", "--n-steps", "128", "--batch-size", "256",
                    "--n-epochs", "1", "--max-cycles", "300", "--out", str(tmp_path / f"ppo_t_seed{s}"), "--env", "reward_scale=1000"])
    cfg = json.loads((tmp_path / "ppo_t_seed0" / "config.json").read_text())
    assert cfg["seed"] == 0 and cfg["scenario"]["reward"]["scale"] == 1000 and cfg["scenario"]["max_cycles"] == 300
    assert cfg["agent_steps"] >= 1024 and "train_ppo.py" in cfg["command"]
    assert cfg["action_repeat"] == 10  # train_ppo's default: one decision per simulated second
    # evaluate.py's adapter decides every 10th step and holds the action in between, as in training.
    from swarmcover.coverage_v0 import CoverageEnv

    env = CoverageEnv(n_drones=3, raster_cell_m=0.5)
    obs, _ = env.reset(seed=0)
    pol = evaluate.PPOPolicy(env, str(tmp_path / "ppo_t_seed0" / "model.zip"))
    calls, predict = [], pol.model.predict
    pol.model.predict = lambda o, **kw: (calls.append(len(o)), predict(o, **kw))[1]
    acts = []
    for _ in range(25):
        a = pol.act(obs)
        acts.append(a)
        obs, *_ = env.step(a)
    assert calls == [3, 3, 3] and all(np.array_equal(acts[i]["drone_1"], acts[0]["drone_1"]) for i in range(10))
    assert any((tmp_path / "ppo_t_seed0" / "tb").rglob("events.out.tfevents.*"))
    out = tmp_path / "results"
    readme = tmp_path / "README.md"
    readme.write_text("a\n<!-- metrics-suite:start -->\n<!-- metrics-suite:end -->\nb\n")
    evaluate.main(["--policies", "random", "frontier", str(tmp_path / "ppo_t_seed0" / "model.zip"), str(tmp_path / "ppo_t_seed1"),
                   "--seeds", "0", "1", "--scenarios", "area 60x60", "--max-cycles", "40", "--out", str(out), "--readme", str(readme)])
    doc = json.loads((out / "leaderboard.json").read_text())
    pols = {r["policy"] for r in doc["rows"]}
    assert {"random", "frontier", "ppo_t_seed0", "ppo_t_seed1", "ppo_t (2 seeds)"} <= pols
    assert len(doc["runs"]) == 4 * 2 and all(r["metrics"]["steps"] == 40 for r in doc["runs"])
    md = (out / "leaderboard.md").read_text()
    assert "| ppo_t (2 seeds) | 2 training seeds |" in md
    assert "| random |" in readme.read_text() and readme.read_text().endswith("b\n")
