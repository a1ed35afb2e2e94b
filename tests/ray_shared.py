"""What tests/test_ray.py and tests/ray_cluster_job.py share: the tasks, policies and settings
of the runs on the Ray cluster, so the test can repeat them locally and compare."""

from __future__ import annotations

from pathlib import Path

from swarmcover import tasks

ROOT = Path(__file__).resolve().parents[1]

#: Short episodes for the bit-for-bit sweep (2 test seeds × 4 policies).
SWEEP_TASK = tasks.Task("ray-tiny-n3", 1, "easy", "a short episode for the Ray tests", n_drones=3, max_cycles=300,
                        overrides={"raster_cell_m": 0.5}, n_test_seeds=2)
#: Whole-length random-waypoint episodes (a few seconds each), long enough to kill a worker mid-episode.
KILL_TASK = tasks.Task("ray-long-n3", 1, "easy", "full-length episodes for the worker-kill test", n_drones=3,
                       n_test_seeds=4)
SWEEP_POLICIES = ["frontier", "random", str(ROOT / "baselines" / "models" / "ppo_n3_seed0" / "model.zip")]
#: baselines/train_rllib.py's options besides the scenario (one policy per role; a runner per node).
RLLIB_ARGS = ["--layout", "role", "--env-runners", "2", "--envs-per-runner", "1", "--train-batch", "200",
              "--minibatch", "100", "--epochs", "1"]
BENCH_KW = dict(drones=[3], policies=["frontier", "random"], seeds=[0, 1], max_cycles=300,
                env_overrides={"raster_cell_m": 0.5})


def register_tasks() -> None:
    for t in (SWEEP_TASK, KILL_TASK):
        if t.name not in tasks.names():
            tasks.register(t)
