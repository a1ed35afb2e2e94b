"""Train a shared-MLP PPO policy (Stable-Baselines3) on the native batched VecEnv.

    python baselines/train_ppo.py --drones 3 --steps 2000000 --seed 0 --out baselines/models/ppo_n3_seed0

Every drone of every environment is one SB3 sub-env (parameter sharing); ``--steps`` counts
agent-steps (SB3 timesteps, i.e. decisions). Each action is held for ``--action-repeat`` engine
steps (default 10: one decision per simulated second; see
:class:`swarmcover.vector.BatchCoverageEnv`), and ``evaluate.py`` holds a model's actions the
same way (it reads ``action_repeat`` from ``config.json``). Writes into ``--out``:

* ``model.zip``: the SB3 PPO model (``PPO.load``), policy only (no optimiser state) to stay small;
* ``config.json``: the exact scenario config (all fields), PPO hyper-parameters, the command
  line, seed, versions, wall time and the final training figures;
* ``tb/``: TensorBoard logs (``tensorboard --logdir <out>/tb``), with SB3's usual scalars plus
  ``swarm/coverage_mean`` (mean covered fraction of the running episodes) per rollout.

Needs the ``train`` extra: ``pip install "swarmcover[train]"``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import sys
import time

import numpy as np

from swarmcover._train_cli import add_ppo_arguments, env_pairs


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--drones", type=int, default=3, help="drones per environment (N)")
    ap.add_argument("--steps", type=int, default=2_000_000, help="training agent-steps (SB3 timesteps)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True, help="output directory")
    ap.add_argument("--num-envs", type=int, default=8, help="environments in the batch (M); sub-envs = M·N")
    ap.add_argument("--raster-cell", type=float, default=0.5, help="coverage raster cell (m) during training")
    ap.add_argument("--max-cycles", type=int, default=None, help="episode length (default: the scenario's)")
    ap.add_argument("--action-repeat", type=int, default=10,
                    help="engine steps (dt_s = 0.1 s) each action is held for; 10 = one decision per second")
    ap.add_argument("--threads", type=int, default=1, help="engine threads (see swarmcover.vector.BatchCoverageEnv)")
    ap.add_argument("--torch-threads", type=int, default=1,
                    help="torch intra-op threads (1: on a shared 2-core machine more threads spin and slow the learner down)")
    ap.add_argument("--n-steps", type=int, default=512, help="PPO rollout length per sub-env")
    ap.add_argument("--batch-size", type=int, default=2048)
    ap.add_argument("--n-epochs", type=int, default=5)
    add_ppo_arguments(ap)
    ap.add_argument("--config", default=None, help="scenario config file (TOML/JSON) as for CoverageEnv")
    return ap.parse_args(argv)


def main(argv=None):
    a = parse(argv)
    import stable_baselines3 as sb3
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecMonitor

    import swarmcover
    from swarmcover import vector

    torch.set_num_threads(a.torch_threads)
    os.makedirs(a.out, exist_ok=True)
    extra = env_pairs(a.env)
    env = vector.make_sb3_vec_env(
        a.num_envs, n_drones=a.drones, raster_cell_m=a.raster_cell, max_cycles=a.max_cycles, threads=a.threads, config=a.config,
        action_repeat=a.action_repeat, **extra
    )
    batch = env.batch
    venv = VecMonitor(env)

    class CoverageLogger(BaseCallback):
        def _on_rollout_end(self) -> None:
            self.logger.record("swarm/coverage_mean", float(np.mean(batch.coverage)))
            self.logger.record("swarm/episodes_done", int(batch.engine.episodes_done().sum()))

        def _on_step(self) -> bool:
            return True

    hp = dict(
        n_steps=a.n_steps, batch_size=a.batch_size, n_epochs=a.n_epochs, learning_rate=a.lr, gamma=a.gamma,
        gae_lambda=a.gae_lambda, ent_coef=a.ent_coef, policy_kwargs=dict(net_arch=dict(pi=list(a.net), vf=list(a.net))),
    )
    model = sb3.PPO("MlpPolicy", venv, seed=a.seed, device="cpu", tensorboard_log=os.path.join(a.out, "tb"), verbose=0, **hp)
    t0 = time.perf_counter()
    model.learn(a.steps, callback=CoverageLogger(), tb_log_name="ppo", progress_bar=False)
    wall = time.perf_counter() - t0
    model.save(os.path.join(a.out, "model.zip"), exclude=["env", "logger", "ep_info_buffer", "ep_success_buffer", "rollout_buffer"])
    ep = list(model.ep_info_buffer)
    doc = {
        "command": "python " + " ".join(shlex.quote(x) for x in [os.path.relpath(__file__)] + (argv if argv is not None else sys.argv[1:])),
        "seed": a.seed,
        "agent_steps": int(model.num_timesteps),
        "num_envs": a.num_envs,
        "sub_envs": env.num_envs,
        "engine_threads": a.threads,
        "action_repeat": a.action_repeat,
        "ppo": {**hp, "policy": "MlpPolicy (shared by all drones)"},
        "scenario": batch.config,
        "training": {
            "wall_time_s": wall,
            "agent_steps_per_s": model.num_timesteps / wall,
            "episodes_finished": int(batch.engine.episodes_done().sum()),
            "coverage_of_running_episodes": float(np.mean(batch.coverage)),
            "last_episode_rewards_mean": float(np.mean([e["r"] for e in ep])) if ep else None,
        },
        "versions": {
            "swarmcover": swarmcover.__version__,
            "stable_baselines3": sb3.__version__,
            "torch": torch.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
        },
    }
    with open(os.path.join(a.out, "config.json"), "w") as f:
        json.dump(doc, f, indent=1)
    print(json.dumps(doc["training"]))


if __name__ == "__main__":
    main()
