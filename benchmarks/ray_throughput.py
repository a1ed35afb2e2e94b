"""Ray against the local paths, in one run on this machine:

1. evaluation episodes per minute of ``swarmcover.evaluate.run`` on the local ``--jobs 1`` and
   ``--jobs 2`` process paths and as Ray tasks on local clusters of 1 node × 1 CPU, 2 nodes ×
   1 CPU and 1 node × 2 CPUs (``swarmcover.distributed.LocalCluster``: ``ray start`` on
   127.0.0.1, all started before the first sweep and kept up), the same episodes every time
   (checked identical), every path ``--rounds`` times interleaved, the best round reported;
2. PPO training agent-steps per second, learner included: RLlib (new API stack, our
   ``CoverageMultiAgentEnv``, shared policy) with 0 env runners × 8 envs and 2 runners × 4 envs,
   against SB3 PPO on our native batch (``swarmcover.vector.make_sb3_vec_env``, 8 envs).

    python benchmarks/ray_throughput.py                      # writes benchmarks/ray_throughput_results.json

The script re-runs itself in a loopback-only network namespace (``unshare --user --net``) so
the clusters it starts are not reachable from outside; ``--host-network`` skips that. Needs the
``ray`` and ``train`` extras. The figures are for one run on a shared machine: compare the rows
of one run, not runs of different days.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
TRAIN_ENV = {"n_drones": 3, "raster_cell_m": 0.5}
ACTION_REPEAT = 10


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="paper-n3", help="evaluation task (default: paper-n3, 20 000-step episodes)")
    ap.add_argument("--policies", nargs="+", default=["reference", "frontier", "random"])
    ap.add_argument("--seeds", type=int, default=3, help="test seeds per policy (episodes = policies × seeds)")
    ap.add_argument("--rounds", type=int, default=2, help="interleaved rounds of every evaluation path (best reported)")
    ap.add_argument("--rllib-iterations", type=int, default=4, help="RLlib train() calls per configuration")
    ap.add_argument("--sb3-steps", type=int, default=36_000, help="SB3 agent-steps")
    ap.add_argument("--out", default=os.path.join(HERE, "ray_throughput_results.json"))
    ap.add_argument("--host-network", action="store_true", help="do not isolate the clusters in a network namespace")
    ap.add_argument("--port", type=int, default=6392)
    return ap.parse_args(argv)


def sweep(a, work: str, name: str, jobs: int = 1, ray: str | None = None) -> tuple[dict, list]:
    """One evaluation sweep into a fresh directory; episodes/min over the sweep's wall time."""
    from swarmcover import evaluate

    out = os.path.join(work, name)
    t0 = time.perf_counter()
    evaluate.run([a.task], a.policies, seeds=a.seeds, jobs=jobs, out=out, progress=False, ray=ray)
    wall = time.perf_counter() - t0
    episodes = evaluate.load_episodes(out)
    row = {"path": name, "episodes": len(episodes), "wall_s": wall, "episodes_per_min": 60.0 * len(episodes) / wall}
    print(f"{name:>24}: {row['episodes']} episodes in {wall:6.1f} s = {row['episodes_per_min']:6.1f} episodes/min", flush=True)
    return row, [{k: v for k, v in e.items() if k != "wall_time_s"} for e in episodes]


RAY_PATHS = (("ray 1 node x 1 CPU", 1, 1), ("ray 2 nodes x 1 CPU", 2, 1), ("ray 1 node x 2 CPUs", 1, 2))


def ray_sweep(a, work: str, name: str, address: str) -> tuple[dict, list]:
    """A sweep on a running cluster; the driver's connection (about 2 s) is not timed."""
    from swarmcover import distributed

    t0 = time.perf_counter()
    with distributed.connect(address):
        connect = time.perf_counter() - t0
        row, episodes = sweep(a, work, name, ray=address)
    row["driver_connect_s"] = connect
    return row, episodes


def evaluation(a, work: str) -> list[dict]:
    """Every path ``--rounds`` times, interleaved (the machine's drift hits all paths alike);
    the best round of each path is reported."""
    from swarmcover import distributed

    clusters, rows, reference = {}, {}, None
    try:
        for i, (name, nodes, cpus) in enumerate(RAY_PATHS):
            t0 = time.perf_counter()
            clusters[name] = distributed.LocalCluster(nodes=nodes, cpus_per_node=cpus, port=a.port + i).start()
            rows[name] = {"nodes": nodes, "cpus_per_node": cpus, "cluster_start_s": time.perf_counter() - t0, "rounds": []}
        for name in ("local --jobs 1", "local --jobs 2"):
            rows[name] = {"rounds": []}
        for r in range(a.rounds):
            for name in ("local --jobs 1", "local --jobs 2", *clusters):
                tag = f"{name} #{r + 1}"
                if name in clusters:
                    row, eps = ray_sweep(a, work, tag, clusters[name].address)
                else:
                    row, eps = sweep(a, work, tag, jobs=int(name[-1]))
                reference = reference or eps
                row["identical_to_local"] = eps == reference
                rows[name]["rounds"].append(row)
    finally:
        for c in clusters.values():
            c.stop()
    out = []
    for name, row in rows.items():
        best = max(row["rounds"], key=lambda x: x["episodes_per_min"])
        out.append({"path": name, **{k: v for k, v in row.items() if k != "rounds"}, "episodes": best["episodes"],
                    "episodes_per_min": best["episodes_per_min"],
                    "episodes_per_min_rounds": [x["episodes_per_min"] for x in row["rounds"]],
                    "identical_to_local": all(x["identical_to_local"] for x in row["rounds"])})
    order = ["local --jobs 1", "local --jobs 2", *[n for n, _, _ in RAY_PATHS]]
    out.sort(key=lambda x: order.index(x["path"]))
    base = out[1]["episodes_per_min"]
    for row in out:
        row["ratio_to_local_jobs_2"] = row["episodes_per_min"] / base
    return out


def sb3_rate(a) -> dict:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from swarmcover.vector import make_sb3_vec_env

    torch.set_num_threads(1)
    venv = VecMonitor(make_sb3_vec_env(8, action_repeat=ACTION_REPEAT, **TRAIN_ENV))
    model = PPO("MlpPolicy", venv, n_steps=500, batch_size=1500, n_epochs=5, seed=0, device="cpu", verbose=0,
                policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64])))
    t0 = time.perf_counter()
    model.learn(a.sb3_steps)
    wall = time.perf_counter() - t0
    row = {"path": "SB3 PPO, native batch (8 envs)", "agent_steps": int(model.num_timesteps), "wall_s": wall,
           "agent_steps_per_s": model.num_timesteps / wall}
    print(f"{row['path']:>40}: {row['agent_steps_per_s']:8.0f} agent-steps/s", flush=True)
    return row


def rllib_rate(a, runners: int, envs: int) -> dict:
    import ray

    from swarmcover import rllib_env

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    try:
        t0 = time.perf_counter()
        config = rllib_env.ppo_config(TRAIN_ENV, action_repeat=ACTION_REPEAT, env_runners=runners, envs_per_runner=envs,
                                      train_batch=4000, minibatch=1500, epochs=5)
        history = rllib_env.train(config, a.rllib_iterations)["history"]
        total = time.perf_counter() - t0
    finally:
        ray.shutdown()
    first, last = history[0], history[-1]
    steady = (last["agent_steps"] - first["agent_steps"]) / (last["wall_s"] - first["wall_s"])
    row = {"path": f"RLlib PPO, {runners} runners x {envs} envs", "agent_steps": last["agent_steps"],
           "iterations": len(history), "agent_steps_per_s": steady,
           "agent_steps_per_s_all_iterations": last["agent_steps"] / last["wall_s"], "wall_s_with_build": total}
    print(f"{row['path']:>40}: {steady:8.0f} agent-steps/s (iterations 2..{len(history)})", flush=True)
    return row


def main(argv=None):
    a = parse(argv)
    from swarmcover import distributed

    if not a.host_network and os.environ.get("_SWARMCOVER_ISOLATED") != "1":
        why = distributed.isolation_error()
        if why is not None:
            sys.exit(f"cannot isolate the clusters ({why}); pass --host-network to run them on this machine's network")
        env = {**os.environ, "_SWARMCOVER_ISOLATED": "1", "RAY_AUTH_MODE": "disabled"}
        sys.exit(subprocess.run([*distributed.UNSHARE, sys.executable, os.path.abspath(__file__), *(argv or sys.argv[1:])],
                                env=env).returncode)
    distributed.loopback_up()
    work = tempfile.mkdtemp(prefix="scbench")
    try:
        evaluation_rows = evaluation(a, work)
        training_rows = [sb3_rate(a), rllib_rate(a, 0, 8), rllib_rate(a, 2, 4)]
        for row in training_rows:
            row["ratio_to_sb3"] = row["agent_steps_per_s"] / training_rows[0]["agent_steps_per_s"]
    finally:
        shutil.rmtree(work, ignore_errors=True)
    import ray

    import swarmcover

    doc = {
        "command": "python benchmarks/ray_throughput.py" + ("".join(f" {x}" for x in (argv or sys.argv[1:]))),
        "evaluation": {"task": a.task, "policies": a.policies, "seeds": a.seeds, "rounds": a.rounds, "rows": evaluation_rows},
        "training": {"scenario": TRAIN_ENV, "action_repeat": ACTION_REPEAT, "rows": training_rows},
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "ray": ray.__version__,
                    "swarmcover": swarmcover.__version__, "network": distributed.interfaces()},
    }
    with open(a.out, "w") as f:
        json.dump(doc, f, indent=1)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
