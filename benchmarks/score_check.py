"""Is the benchmark score dominated by speed? Score policies on the task suite's test seeds.

    python benchmarks/score_check.py --tasks paper-n3 paper-n6 --seeds 3 \
        --policies reference blind frontier --out benchmarks/score_check_results.json
    python benchmarks/score_check.py --from benchmarks/score_check_results.json
    python benchmarks/score_check.py --from baselines/results/metrics_suite/leaderboard.json

Runs each (policy, task, test seed) episode with ``swarmcover.bench.run_suite`` (the runner of
``swarmcover bench``), scores it with ``swarmcover.score``, and prints per (policy, task) the
mean score with its 95 % bootstrap interval, the CI-aware rank, the mean of every factor, and
how the gap to the best policy splits over the factors (log score = Σ log factor, so each
factor's share of log(best / this) says what the difference is made of). ``--from`` scores the
runs of a previous ``--out`` file or of a leaderboard JSON instead (``baselines/evaluate.py``'s;
its seeds are 0, 1, 2, train seeds of the suite, so those numbers are not test results). The
last table: score mean [95 % CI] (CI-aware rank) per task and overall.

``frontier`` is the scripted frontier follower of ``swarmcover.bench.baselines``; a path to a
saved SB3 ``model.zip`` is scored with its ``PPOFactory`` (the ``train`` extra), labelled by its
directory. ``swarmcover evaluate`` is the benchmark's own command for this; this script keeps
the factor-gap analysis and the weight sensitivity.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections import defaultdict

import numpy as np

from swarmcover import bench, score, stats, tasks
from swarmcover.bench import baselines

FACTORS = ("coverage", "stitch", "f_time", "f_quality", "safety")


def _policy(name: str):
    """A bench policy name (``frontier`` included) or a saved SB3 ``model.zip`` path (labelled by its directory)."""
    if name.endswith(".zip"):
        return baselines.ppo_factory(name)
    return name


def _label(name: str) -> str:
    return baselines.ppo_label(name) if name.endswith(".zip") else name


def run(task_names, policies, n_seeds: int, jobs: int) -> list[dict]:
    records = []
    for name in task_names:
        task = tasks.get(name)
        for policy in policies:
            results = bench.run_suite(
                drones=[task.n_drones],
                policies=[_policy(policy)],
                seeds=task.test_seeds[:n_seeds],
                max_cycles=task.max_cycles,
                env_overrides=dict(task.overrides),
                progress=False,
                jobs=jobs,
            )
            for r in results:
                records.append({"policy": _label(policy), "task": task.name, "seed": r["seed"], "metrics": r["metrics"]})
            print(f"done {policy} {name}", file=sys.stderr, flush=True)
    return records


def from_file(path: str) -> list[dict]:
    """Episode records of this script's ``--out`` file, or the paper runs of a leaderboard JSON."""
    with open(path) as f:
        doc = json.load(f)
    if "records" in doc:
        return [{k: r[k] for k in ("policy", "task", "seed", "metrics")} for r in doc["records"]]
    out = []
    for r in doc["runs"]:
        if r.get("scenario_group") == "paper":
            out.append({"policy": r["policy"], "task": f"paper-n{r['n_drones']}", "seed": r["seed"], "metrics": r["metrics"]})
    return out


def _factors(s: dict) -> dict[str, float]:
    w = s["weights"]
    return {
        "coverage": s["coverage"],
        "stitch": s["stitch"],
        "f_time": 1 - w["time"] + w["time"] * s["time"],
        "f_quality": 1 - w["quality"] + w["quality"] * s["quality"],
        "safety": s["safety"],
    }


def report(records: list[dict]) -> str:
    for r in records:
        r["score"] = score(r["metrics"], r["task"])
    rows = stats.aggregate(records)
    board = stats.leaderboard(rows)
    by = defaultdict(list)
    for r in records:
        by[(r["policy"], r["task"])].append(r["score"])
    lines = []
    for task, ranked in board.items():
        lines += [f"\n### {task}\n", "| rank | policy | n | score (95 % CI) | C | σ | τ | q | S | unsafe s | gap to best: share time / quality / stitch / safety / coverage |", "|---:|---|---:|---|---:|---:|---:|---:|---:|---:|---|"]
        best = ranked[0]
        best_f = {k: np.mean([_factors(s)[k] for s in by[(best["policy"], task)]]) for k in FACTORS}
        for row in ranked:
            ss = by[(row["policy"], task)]
            mean = lambda k: float(np.mean([s[k] for s in ss]))  # noqa: E731
            f = {k: np.mean([_factors(s)[k] for s in ss]) for k in FACTORS}
            ci = f"[{row['ci_low']:.4f}, {row['ci_high']:.4f}]" if row["ci_low"] is not None else "–"
            lines.append(
                f"| {row['rank']} | {row['policy']} | {row['n']} | {row['mean']:.4f} {ci} | {mean('coverage'):.3f} | {mean('stitch'):.3f} "
                f"| {mean('time'):.3f} | {mean('quality'):.3f} | {mean('safety'):.3f} | {mean('unsafe_s'):.1f} | {_gap(best_f, f)} |"
            )
    overall = [r for r in stats.aggregate(records, overall=True) if r["task"] == "overall"]
    lines += ["\n### overall (mean of task means, CI stratified by task)\n", "| rank | policy | tasks | score (95 % CI) |", "|---:|---|---:|---|"]
    for row in stats.rank(overall):
        lines.append(f"| {row['rank']} | {row['policy']} | {row['n_tasks']} | {row['mean']:.4f} [{row['ci_low']:.4f}, {row['ci_high']:.4f}] |")
    return "\n".join(lines)


def summary(records: list[dict]) -> str:
    """One line per policy: score mean [95 % CI] (rank) on every task and overall."""
    rows = stats.aggregate(({**r, "score": score(r["metrics"], r["task"])} for r in records), overall=True)
    board = stats.leaderboard(rows)
    task_names = [t for t in board if t != "overall"] + ["overall"]
    cell = {(r["policy"], t): r for t in task_names for r in board[t]}
    policies = [r["policy"] for r in board["overall"]]
    lines = ["\n| policy | " + " | ".join(task_names) + " |", "|---|" + "---|" * len(task_names)]
    for p in policies:
        cells = []
        for t in task_names:
            r = cell.get((p, t))
            cells.append("–" if r is None else f"{r['mean']:.3f} [{r['ci_low']:.3f}, {r['ci_high']:.3f}] ({r['rank']})")
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def sensitivity(records: list[dict]) -> str:
    """The overall order of policies (by mean score) under 27 weight settings around the default."""
    import itertools
    from collections import Counter

    from swarmcover.scoring import ScoreWeights

    orders = Counter()
    for w_time, w_quality, tau_s in itertools.product((0.1, 0.2, 0.4), (0.2, 0.4, 0.6), (30.0, 60.0, 300.0)):
        w = ScoreWeights(w_time, w_quality, tau_s)
        by = defaultdict(lambda: defaultdict(list))
        for r in records:
            by[r["policy"]][r["task"]].append(score(r["metrics"], r["task"], w)["score"])
        means = {p: np.mean([np.mean(v) for v in tasks_.values()]) for p, tasks_ in by.items()}
        orders[" > ".join(sorted(means, key=lambda p: -means[p]))] += 1
    return "\n".join(f"{n:2d} of 27 weight settings: {order}" for order, n in orders.most_common())


def _gap(best: dict, this: dict) -> str:
    """Shares of log(best/this) per factor, on the factors' means (– when a factor is 0)."""
    logs = {}
    for k in FACTORS:
        if best[k] <= 0 or this[k] <= 0:
            return "–"
        logs[k] = math.log(best[k] / this[k])
    total = sum(logs.values())
    if abs(total) < 1e-12:
        return "best"
    order = ("f_time", "f_quality", "stitch", "safety", "coverage")
    return " / ".join(f"{100 * logs[k] / total:+.0f} %" for k in order)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", nargs="+", default=tasks.names())
    ap.add_argument("--policies", nargs="+", default=["reference", "blind", "frontier"])
    ap.add_argument("--seeds", type=int, default=3, help="first K test seeds of each task")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--from", dest="source", help="score a previous --out file or the paper runs of a leaderboard JSON")
    ap.add_argument("--sensitivity", action="store_true", help="also the overall order under 27 weight settings")
    ap.add_argument("--out", help="write the episodes' metrics and scores as JSON")
    args = ap.parse_args(argv)
    records = from_file(args.source) if args.source else run(args.tasks, args.policies, args.seeds, args.jobs)
    print(report(records))
    print(summary(records))
    if args.sensitivity:
        print("\n" + sensitivity(records))
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"command": " ".join(sys.argv), "records": records}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
