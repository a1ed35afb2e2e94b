"""The Ray cluster part of tests/test_ray.py, run as its own process (inside a network namespace
with only loopback when the test can make one): ``python tests/ray_cluster_job.py WORKDIR``.

Starts a head and a second node on 127.0.0.1 (one CPU each, dashboard off, session files in
a temporary directory of their own), then on that cluster:

1. one RLlib PPO training iteration of ``baselines/train_rllib.py`` (two env runners: one per
   node) and its checkpoint;
2. an evaluation sweep (scripted, random, a saved SB3 model and the RLlib checkpoint, shipped
   with ``ray.put``) into ``WORKDIR/sweep``;
3. ``bench.run_suite(..., ray=...)`` into ``WORKDIR/bench.json``, and ``swarmcover bench --ray``
   into ``WORKDIR/bench_cli``;
4. a second sweep into ``WORKDIR/killed`` during which one worker process running an episode
   is killed (SIGKILL) once an episode is stored;

stops the cluster (always) and writes what the test checks to ``WORKDIR/summary.json``. The
comparisons against local runs are made by the test, in its own process.
"""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import sys
import threading
import time

from swarmcover import bench, cli, distributed, evaluate
from ray_shared import BENCH_KW, KILL_TASK, RLLIB_ARGS, ROOT, SWEEP_POLICIES, SWEEP_TASK, register_tasks


def episode_workers() -> list[int]:
    """Pids of Ray workers running an episode right now (their title names the task)."""
    out = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                title = f.read().split(b"\0")[0].decode(errors="replace").strip()
        except OSError:
            continue
        if title == f"ray::{distributed.TASK_NAME}":
            out.append(int(pid))
    return out


def kill_one_worker_mid_sweep(address: str, out: str) -> dict:
    """Runs the kill sweep in a thread; kills one episode worker once an episode is stored."""
    errors: list[BaseException] = []

    def sweep() -> None:
        try:
            evaluate.run([KILL_TASK.name], ["random"], out=out, progress=False, ray=address)
        except BaseException as e:  # reported to the test
            errors.append(e)

    thread = threading.Thread(target=sweep)
    thread.start()
    before, killed, deadline = [], None, time.monotonic() + 300
    while thread.is_alive() and killed is None and time.monotonic() < deadline:
        stored = evaluate.load_episodes(out) if os.path.exists(os.path.join(out, evaluate.EPISODES_FILE)) else []
        running = episode_workers()
        if stored and running:
            before = stored
            os.kill(running[0], signal.SIGKILL)
            killed = running[0]
        time.sleep(0.05)
    thread.join()
    return {"killed_pid": killed, "episodes_before_kill": before, "error": repr(errors[0]) if errors else None}


def count_puts(ray) -> list:
    """Wraps ``ray.put`` in this driver; the returned list gets the type of every object put."""
    calls: list = []
    real = ray.put

    def counting(value, *args, **kwargs):
        calls.append(type(value).__name__)
        return real(value, *args, **kwargs)

    ray.put = counting
    return calls


def train_one_iteration(address: str, out: str) -> dict:
    """``baselines/train_rllib.py`` on the cluster: one iteration, a checkpoint; its figures."""
    spec = importlib.util.spec_from_file_location("train_rllib", ROOT / "baselines" / "train_rllib.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    kw = SWEEP_TASK.env_kwargs()
    script.main(["--ray", address, "--out", out, "--iterations", "1", "--drones", str(kw["n_drones"]),
                 "--max-cycles", str(kw["max_cycles"]), "--raster-cell", str(kw["raster_cell_m"]), *RLLIB_ARGS])
    with open(os.path.join(out, "config.json")) as f:
        return json.load(f)["training"]


def main(workdir: str) -> None:
    distributed.loopback_up()
    register_tasks()
    summary: dict = {"interfaces": distributed.interfaces()}
    cluster = distributed.LocalCluster(nodes=2, cpus_per_node=1, port=int(os.environ.get("SWARMCOVER_RAY_PORT", "6391")))
    t0 = time.monotonic()
    try:
        cluster.start()
        summary["start_s"] = time.monotonic() - t0
        summary["rllib"] = train_one_iteration(cluster.address, os.path.join(workdir, "rllib"))
        with distributed.connect(cluster.address) as ray:
            summary["nodes"] = [{"alive": n["Alive"], "cpus": n["Resources"].get("CPU"), "ip": n["NodeManagerAddress"]}
                                for n in ray.nodes()]
            policies = [*SWEEP_POLICIES, "rllib:" + summary["rllib"]["checkpoint"]]
            puts = count_puts(ray)
            doc = evaluate.run([SWEEP_TASK.name], policies, seeds=2, out=os.path.join(workdir, "sweep"), progress=False,
                               ray=cluster.address)
            summary["sweep"] = {"policies": policies, "ray_nodes": doc["ray_nodes"], "ray_put_calls": puts}
            results = bench.run_suite(**BENCH_KW, progress=False, ray=cluster.address)
            bench.write_json_atomic(os.path.join(workdir, "bench.json"), bench.jsonable(results))
            summary["bench_cli_exit"] = cli.main(["bench", "--policy", "frontier", "--drones", "3", "--seeds", "2",
                                                  "--max-cycles", "300", "--set", "raster_cell_m=0.5", "--no-figures",
                                                  "--no-progress", "--ray", cluster.address,
                                                  "--out", os.path.join(workdir, "bench_cli")])
            summary["killed"] = kill_one_worker_mid_sweep(cluster.address, os.path.join(workdir, "killed"))
    finally:
        cluster.stop()
        summary["left_running"] = [p.pid for p in cluster.procs]
        summary["total_s"] = time.monotonic() - t0
        with open(os.path.join(workdir, "summary.json"), "w") as f:
            json.dump(summary, f, indent=1, default=repr)


if __name__ == "__main__":
    main(sys.argv[1])
