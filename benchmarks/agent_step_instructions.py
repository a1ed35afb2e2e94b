"""Instructions per agent-step of the default batch, counted by valgrind (load-independent).

    python benchmarks/agent_step_instructions.py            # M = 64, N = 3, 200 steps
    python benchmarks/agent_step_instructions.py --m 16 --steps 100

Runs ``BatchCoverageEnv(M, n_drones=3, threads=1)`` with random actions twice under
``valgrind --tool=cachegrind --cache-sim=no`` (10 and 10 + STEPS steps) and prints the difference
per agent-step, so construction, reset and the interpreter's start-up cancel out. Wall-clock
rates on a shared machine move by ±30 % between runs; instruction counts do not. Needs valgrind.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys

CHILD = """
import sys, numpy as np
from swarmcover import vector
m, steps = int(sys.argv[1]), int(sys.argv[2])
env = vector.BatchCoverageEnv(m, n_drones=3, threads=1)
env.reset(seed=0)
rng = np.random.default_rng(0)
pool = [rng.uniform(-1, 1, (m, 3, 3)).astype(np.float32) for _ in range(16)]
for k in range(steps):
    env.step(pool[k % 16])
"""


def instructions(m: int, steps: int) -> int:
    # numpy's OpenBLAS starts worker threads that spin while idle; valgrind counts their
    # instructions too, which moved the figure by ±5 % between identical runs. One BLAS thread
    # (and a fixed hash seed) makes the count repeatable.
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", PYTHONHASHSEED="0")
    out = subprocess.run(
        ["valgrind", "--tool=cachegrind", "--cache-sim=no", "--cachegrind-out-file=/dev/null", sys.executable, "-c", CHILD, str(m), str(steps)],
        capture_output=True, text=True, check=True, env=env,
    ).stderr
    found = re.search(r"I\s+refs:\s+([\d,]+)", out)
    if not found:
        raise RuntimeError(f"no instruction count in valgrind's output:\n{out[-2000:]}")
    return int(found.group(1).replace(",", ""))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--m", type=int, default=64, help="environments")
    ap.add_argument("--steps", type=int, default=200, help="timed steps (after 10 untimed)")
    a = ap.parse_args(argv)
    if shutil.which("valgrind") is None:
        sys.exit("valgrind is not installed")
    base, full = instructions(a.m, 10), instructions(a.m, 10 + a.steps)
    per = (full - base) / (a.steps * a.m * 3)
    print(f"M={a.m} N=3 threads=1: {per:,.0f} instructions per agent-step ({a.steps} steps, valgrind cachegrind)")


if __name__ == "__main__":
    main()
