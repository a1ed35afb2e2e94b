"""Trains a MARL baseline with BenchMARL on a swarmcover task and exports its policy.

    pip install '.[benchmarl]'
    python baselines/train_benchmarl.py --algorithm mappo --task paper-n3 --seed 0 --frames 300000
    swarmcover evaluate --tasks paper-n3 --policies benchmarl:baselines/models/mappo_paper-n3_seed0

Algorithms: ``mappo`` (centralised critic on the env's global ``state``), ``ippo``, ``masac``
(continuous-action BenchMARL algorithms; QMIX/VDN/IQL need discrete actions, which swarmcover
does not have). The env is the native TorchRL batch (:mod:`swarmcover.torchrl_env`), on the
task's scenario with a 0.5 m training raster and one decision per second (``action_repeat`` 10),
as the SB3 PPO baselines; seeds are BenchMARL's experiment seed and its streams, never the task's
test seeds. BenchMARL's YAML defaults are used except for what the flags set (frames, batch,
envs, minibatches); evaluation inside BenchMARL is off (``swarmcover evaluate`` scores the
exported policy on the test seeds).

Writes into ``--out`` (default ``baselines/models/ALGO_TASK_seedS``): ``policy.pt`` (the policy
module, loaded by ``swarmcover evaluate --policies benchmarl:DIR``), ``config.json`` (what was
trained, how long, and the observation size), and ``benchmarl/`` (BenchMARL's run folder with its
checkpoint and CSV logs).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

ALGORITHMS = ("mappo", "ippo", "masac")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--algorithm", choices=ALGORITHMS, default="mappo")
    ap.add_argument("--task", default="paper-n3", help="a swarmcover task name (swarmcover.tasks.names())")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frames", type=int, default=300_000, help="env decisions to collect in total (per env summed)")
    ap.add_argument("--frames-per-batch", type=int, default=6000, help="decisions collected per iteration")
    ap.add_argument("--envs", type=int, default=32, help="batched environments")
    ap.add_argument("--minibatch-iters", type=int, default=20, help="on-policy minibatch passes per iteration")
    ap.add_argument("--raster-cell", type=float, default=0.5, help="training raster cell, m")
    ap.add_argument("--action-repeat", type=int, default=10, help="engine steps per decision")
    ap.add_argument("--reward-scale", type=float, default=None,
                    help="reward.scale for training only (default: the task's; the SB3 baselines train with 1000)")
    ap.add_argument("--out", help="output directory (default baselines/models/ALGO_TASK_seedS)")
    return ap


def _algorithm(name: str):
    from benchmarl.algorithms import IppoConfig, MappoConfig, MasacConfig

    return {"mappo": MappoConfig, "ippo": IppoConfig, "masac": MasacConfig}[name].get_from_yaml()


def _experiment_config(args: argparse.Namespace, run_dir: str):
    from benchmarl.experiment import ExperimentConfig

    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_frames = args.frames
    cfg.max_n_iters = None
    for prefix in ("on_policy", "off_policy"):
        setattr(cfg, f"{prefix}_collected_frames_per_batch", args.frames_per_batch)
        setattr(cfg, f"{prefix}_n_envs_per_worker", args.envs)
    cfg.on_policy_n_minibatch_iters = args.minibatch_iters
    cfg.off_policy_n_optimizer_steps = max(1, args.frames_per_batch // 20)
    cfg.off_policy_init_random_frames = 0
    cfg.evaluation = False
    cfg.loggers = ["csv"]
    cfg.create_json = False
    cfg.checkpoint_at_end = True
    cfg.save_folder = run_dir
    return cfg


def train(args: argparse.Namespace) -> dict:
    import torch
    from benchmarl.experiment import Experiment
    from benchmarl.models.mlp import MlpConfig

    from swarmcover import tasks
    from swarmcover.benchmarl import SwarmcoverTask, export_policy, member_name

    task = tasks.get(args.task)
    out = args.out or os.path.join("baselines", "models", f"{args.algorithm}_{task.name}_seed{args.seed}")
    run_dir = os.path.join(out, "benchmarl")
    os.makedirs(run_dir, exist_ok=True)
    torch.manual_seed(args.seed)
    bm_task = SwarmcoverTask[member_name(task.name)].get_task(
        config={"action_repeat": args.action_repeat, "raster_cell_m": args.raster_cell, "threads": 1,
                "reward_scale": args.reward_scale})
    cfg = _experiment_config(args, run_dir)
    exp = Experiment(task=bm_task, algorithm_config=_algorithm(args.algorithm), model_config=MlpConfig.get_from_yaml(),
                     critic_model_config=MlpConfig.get_from_yaml(), seed=args.seed, config=cfg)
    t0 = time.perf_counter()
    exp.run()
    wall = time.perf_counter() - t0
    env = exp.env_func()
    info = {
        "algorithm": args.algorithm, "task": task.name, "task_id": task.id, "seed": args.seed, "frames": exp.total_frames,
        "n_drones": task.n_drones, "obs_dim": int(env.batch.obs_dim), "action_repeat": args.action_repeat,
        "raster_cell_m": args.raster_cell, "reward_scale": args.reward_scale, "share_policy_params": bool(cfg.share_policy_params), "wall_time_s": round(wall, 1),
        "agent_steps_per_s": round(exp.total_frames * args.action_repeat * task.n_drones / wall, 1),
        "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
    }
    export_policy(exp, out, info)
    return {"out": out, **info}


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.frames < args.frames_per_batch:
        _parser().error(f"--frames ({args.frames}) must be at least --frames-per-batch ({args.frames_per_batch})")
    print(json.dumps(train(args), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
