"""The Ray cluster part of tests/test_ray.py, run as its own process (inside a network namespace
with only loopback when the test can make one): ``python tests/ray_cluster_job.py WORKDIR``.

Starts a head and a second node on 127.0.0.1 (one CPU each, dashboard off, session files in
a temporary directory of their own), then on that cluster:

1. one RLlib PPO training iteration (two env runners: one per node) and its checkpoint;
2. an evaluation sweep (scripted, random, a saved SB3 model and the RLlib checkpoint, shipped
   with ``ray.put``) into ``WORKDIR/sweep``;
3. ``bench.run_suite(..., ray=...)`` into ``WORKDIR/bench.json``;
4. a second sweep into ``WORKDIR/killed`` during which one worker process running an episode
   is killed (SIGKILL) once an episode is stored;

stops the cluster (always) and writes what the test checks to ``WORKDIR/summary.json``. The
comparisons against local runs are made by the test, in its own process.
"""

from __future__ import annotations

import fcntl
import json
import os
import signal
import socket
import struct
import sys
import threading
import time

from swarmcover import bench, distributed, evaluate, rllib_env
from ray_shared import BENCH_KW, KILL_TASK, RLLIB_KW, SWEEP_POLICIES, SWEEP_TASK, register_tasks


def loopback_up() -> None:
    """Brings ``lo`` up (a new network namespace starts with it down); harmless when it is up."""
    iff_up, siocsifflags = 0x1, 0x8914
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            fcntl.ioctl(s, siocsifflags, struct.pack("16sH14x", b"lo", iff_up | 0x8 | 0x40))
        except OSError:
            pass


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


def main(workdir: str) -> None:
    loopback_up()
    register_tasks()
    summary: dict = {"interfaces": sorted(name for _, name in socket.if_nameindex())}
    cluster = distributed.LocalCluster(nodes=2, cpus_per_node=1, port=int(os.environ.get("SWARMCOVER_RAY_PORT", "6391")))
    t0 = time.monotonic()
    try:
        cluster.start()
        summary["start_s"] = time.monotonic() - t0
        with distributed.connect(cluster.address) as ray:
            summary["nodes"] = [{"alive": n["Alive"], "cpus": n["Resources"].get("CPU"), "ip": n["NodeManagerAddress"]}
                                for n in ray.nodes()]
            figures = rllib_env.train(rllib_env.ppo_config(**RLLIB_KW), 1, out=os.path.join(workdir, "rllib"))
            summary["rllib"] = {k: v for k, v in figures.items() if k != "history"}
            policies = [*SWEEP_POLICIES, "rllib:" + figures["checkpoint"]]
            doc = evaluate.run([SWEEP_TASK.name], policies, seeds=2, out=os.path.join(workdir, "sweep"), progress=False,
                               ray=cluster.address)
            summary["sweep"] = {"policies": policies, "ray_nodes": doc["ray_nodes"]}
            results = bench.run_suite(**BENCH_KW, progress=False, ray=cluster.address)
            bench.write_json_atomic(os.path.join(workdir, "bench.json"), bench.jsonable(results))
            summary["killed"] = kill_one_worker_mid_sweep(cluster.address, os.path.join(workdir, "killed"))
    finally:
        cluster.stop()
        summary["left_running"] = [p.pid for p in cluster.procs]
        summary["total_s"] = time.monotonic() - t0
        with open(os.path.join(workdir, "summary.json"), "w") as f:
            json.dump(summary, f, indent=1, default=repr)


if __name__ == "__main__":
    main(sys.argv[1])
