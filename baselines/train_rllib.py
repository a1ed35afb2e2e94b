"""Train multi-agent PPO with RLlib (new API stack) on our native MultiAgentEnv.

    python baselines/train_rllib.py --drones 3 --iterations 50 --out baselines/models/rllib_n3
    python baselines/train_rllib.py --layout role --env-runners 2 --envs-per-runner 4 --ray auto --out runs/role

One shared policy for every drone (``--layout shared``, the default) or one per role
(``--layout role``: ``leader`` for drone_0, ``follower`` for the others). Sampling runs on
``--env-runners`` Ray actors (one CPU each; 0 samples in the driver) with ``--envs-per-runner``
environments each; the learner runs in the driver. Each action is held for ``--action-repeat``
engine steps (default 10, as ``train_ppo.py``). The env is :class:`swarmcover.rllib_env.
CoverageMultiAgentEnv` (why not RLlib's ``ParallelPettingZooEnv``: its docstring, README).

Writes into ``--out``: ``checkpoint/`` (RLlib's ``Algorithm.save_to_path`` every
``--checkpoint-every`` iterations and at the end, plus ``swarmcover_policy.json``), usable as
``swarmcover evaluate --policies rllib:OUT/checkpoint``, and ``config.json`` (the command, the
hyper-parameters, the scenario, versions and the training figures).

``--ray auto|HOST:PORT`` joins a running cluster; without it a private Ray instance is started
with ``--num-cpus`` CPUs. Needs the ``ray`` extra: ``pip install "swarmcover[ray]"``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import sys

from swarmcover._train_cli import add_ppo_arguments, env_pairs


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--drones", type=int, default=3, help="drones per environment (N)")
    ap.add_argument("--iterations", type=int, default=50, help="Algorithm.train() calls")
    ap.add_argument("--out", required=True, help="output directory")
    ap.add_argument("--layout", choices=("shared", "role"), default="shared",
                    help="shared: one policy for all drones; role: leader and followers apart")
    ap.add_argument("--env-runners", type=int, default=0, help="Ray env-runner actors (0: sample in the driver)")
    ap.add_argument("--envs-per-runner", type=int, default=8, help="environments per env runner")
    ap.add_argument("--raster-cell", type=float, default=0.5, help="coverage raster cell (m) during training")
    ap.add_argument("--max-cycles", type=int, default=None, help="episode length in engine steps (default: the scenario's)")
    ap.add_argument("--action-repeat", type=int, default=10, help="engine steps each action is held for")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--train-batch", type=int, default=4000, help="env steps per training batch")
    ap.add_argument("--minibatch", type=int, default=500)
    ap.add_argument("--epochs", type=int, default=5)
    add_ppo_arguments(ap)
    ap.add_argument("--checkpoint-every", type=int, default=10, help="iterations between checkpoints (0: only at the end)")
    ap.add_argument("--ray", default=None, metavar="ADDRESS", help="join this Ray cluster (auto | HOST:PORT)")
    ap.add_argument("--num-cpus", type=int, default=None, help="CPUs of the private Ray instance (default: all)")
    a = ap.parse_args(argv)
    for name in ("drones", "iterations", "envs_per_runner", "action_repeat", "train_batch", "minibatch", "epochs"):
        if getattr(a, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(a, name)}")
    if a.env_runners < 0 or a.checkpoint_every < 0:
        ap.error("--env-runners and --checkpoint-every must not be negative")
    return a


def env_kwargs(a) -> dict:
    kw = {"n_drones": a.drones, "raster_cell_m": a.raster_cell, **env_pairs(a.env)}
    if a.max_cycles is not None:
        kw["max_cycles"] = a.max_cycles
    return kw


def main(argv=None):
    a = parse(argv)
    import ray

    import swarmcover
    from swarmcover import rllib_env

    os.makedirs(a.out, exist_ok=True)
    kw = env_kwargs(a)
    swarmcover.CoverageEnv(**kw).close()  # a bad scenario fails here, with the field named
    if a.ray is not None:
        ray.init(address=a.ray, log_to_driver=False)
    else:
        ray.init(num_cpus=a.num_cpus, include_dashboard=False, log_to_driver=False)
    try:
        config = rllib_env.ppo_config(
            kw, action_repeat=a.action_repeat, layout=a.layout, env_runners=a.env_runners, envs_per_runner=a.envs_per_runner,
            seed=a.seed, train_batch=a.train_batch, minibatch=a.minibatch, epochs=a.epochs, lr=a.lr, gamma=a.gamma,
            gae_lambda=a.gae_lambda, entropy_coeff=a.ent_coef, net=tuple(a.net))
        figures = rllib_env.train(config, a.iterations, out=a.out, checkpoint_every=a.checkpoint_every,
                                  on_iteration=lambda h: print(json.dumps(h), flush=True))
    finally:
        ray.shutdown()
    doc = {
        "command": "python " + " ".join(shlex.quote(x) for x in [os.path.relpath(__file__)] + (argv if argv is not None else sys.argv[1:])),
        "layout": a.layout,
        "env_runners": a.env_runners,
        "envs_per_runner": a.envs_per_runner,
        "action_repeat": a.action_repeat,
        "ppo": {k: getattr(a, k) for k in ("seed", "train_batch", "minibatch", "epochs", "lr", "gamma", "gae_lambda", "ent_coef", "net")},
        "scenario": kw,
        "training": {k: v for k, v in figures.items() if k != "history"},
        "history": figures["history"],
        "versions": {"swarmcover": swarmcover.__version__, "ray": ray.__version__, "python": platform.python_version()},
    }
    with open(os.path.join(a.out, "config.json"), "w") as f:
        json.dump(doc, f, indent=1)
    print(json.dumps(doc["training"]))


if __name__ == "__main__":
    main()
