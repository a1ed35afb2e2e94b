"""``swarmcover evaluate``: policies × tasks × the tasks' test seeds → scores with bootstrap
intervals and a CI-aware leaderboard.

>>> from swarmcover import evaluate
>>> doc = evaluate.run(["paper-n3"], ["frontier", "random"], seeds=3, out="eval_out")  # doctest: +SKIP
>>> doc["ranks"]["paper-n3"][0]["policy"]                                               # doctest: +SKIP

Every episode is played by the bench package's runner (:func:`swarmcover.bench.run_episode`)
on the task's scenario and one of its **test** seeds, scored with :func:`swarmcover.score`, and
appended to ``OUT/episodes.json`` (written atomically after each episode). A second run with
the same ``out`` skips the episodes already there, so an interrupted evaluation resumes where
it stopped. The leaderboard is built from every episode in that file:
:func:`swarmcover.stats.aggregate` (mean and 95 % percentile-bootstrap interval per policy and
task, plus an ``overall`` row over the tasks every policy ran) and
:func:`swarmcover.stats.leaderboard` (rank = 1 + the number of policies whose interval lies
entirely above), written as ``OUT/leaderboard.json`` and ``OUT/leaderboard.md``.

Policies are the names of :data:`swarmcover.bench.POLICIES` (``reference``, ``blind``,
``frontier``, ``random``, ``iid_random``, …) or paths to saved SB3 PPO models (``model.zip``
or its directory; :mod:`swarmcover.bench.baselines`), or ``SCHEME:ARG`` of a registered policy
scheme (``ppo:PATH``, ``benchmarl:DIR`` exported by ``baselines/train_benchmarl.py``,
``rllib:CHECKPOINT`` from ``baselines/train_rllib.py``; :func:`swarmcover.bench.register_policy_scheme`).
Results do not depend on ``jobs``, nor on whether the episodes ran as Ray tasks (``ray``).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from . import stats, tasks
from .errors import ArgumentError
from .scoring import score

__all__ = ["EPISODES_FILE", "LEADERBOARD_JSON", "LEADERBOARD_MD", "FACTORS", "NOTES", "resolve_policies", "resolve_tasks",
           "check_fit", "plan", "run", "load_episodes", "report", "markdown", "write_report", "readme_table", "update_readme"]

EPISODES_FILE = "episodes.json"
LEADERBOARD_JSON = "leaderboard.json"
LEADERBOARD_MD = "leaderboard.md"

#: The score's factors shown beside it (key in the score dict, header).
FACTORS = (("coverage", "C"), ("stitch", "σ"), ("time", "τ"), ("quality", "q"), ("safety", "S"), ("unsafe_s", "unsafe s"))

#: Metrics kept per episode besides the score (all of ``env.metrics()`` except the curve).
_DROP_KEYS = ("coverage_curve",)
#: Planner metrics shown beside the factors (Fields2Cover's path measures), with their formats.
_PLANNER_KEYS = {"leader_turns": ".0f", "redundant_coverage": ".3f"}

#: What a reader of the leaderboard must know (also written into leaderboard.md).
NOTES = (
    "Whatever the policy, every stop by the engine's geofence (the map's outline, a no-fly zone, a "
    "building) is a `geofence_hits` step that the score prices as a safety violation.",
    "Intervals are per policy (percentile bootstrap over the test seeds, 10 000 resamples); with "
    "few seeds they are too narrow (measured: a nominal 95 % interval covers about 82 % at 5 seeds, "
    "88 % at 10). Rank = 1 + the number of policies whose interval lies entirely above; "
    "overlapping intervals tie.",
    "The `overall` row of a policy is the mean of its task means over the tasks every listed "
    "policy ran, its interval from a bootstrap stratified by task.",
    "Scores below 10⁻³ print in scientific notation: they are safety factors exp(−t_unsafe / 60 s) "
    "of episodes with minutes to hours of violations. Their ranks are real (the intervals do not "
    "overlap) but separate policies that all failed the task.",
)


# -- what to run -------------------------------------------------------------------------------


def resolve_policies(specs: Iterable[str]) -> list[tuple[str, Any]]:
    """``[(label, policy)]`` for policy names and model paths; unknown → :class:`ArgumentError`.

    ``policy`` is the name itself (a registered policy) or a picklable PPO factory.
    """
    from .bench import POLICIES, SCHEMES, policy_scheme
    from .bench.baselines import checked_ppo_factory, is_model_path

    out: dict[str, Any] = {}
    for spec in specs:
        factory = None if spec in POLICIES else policy_scheme(spec)
        if spec in POLICIES:
            out[spec] = spec
        elif factory is not None:
            out[factory.__name__] = factory
        elif is_model_path(spec):
            factory = checked_ppo_factory(spec)
            out[factory.__name__] = factory
        else:
            raise ArgumentError(
                f"unknown policy {spec!r}; choose from {', '.join(sorted(POLICIES))}, a path to a saved model.zip "
                f"or SCHEME:PATH ({', '.join(f'{s}:' for s in sorted(SCHEMES))})",
                name="policies",
            )
    if not out:
        raise ArgumentError("name at least one policy", name="policies")
    return list(out.items())


def resolve_tasks(names: Iterable[str] | None = None, tier: str | None = None) -> list[tasks.Task]:
    """The tasks by name (or id), or all of ``tier``, or all registered ones."""
    if names is not None and tier is not None:
        raise ArgumentError("give task names or a tier, not both", name="tasks")
    chosen = [tasks.get(n) for n in names] if names is not None else [tasks.get(n) for n in tasks.names(tier)]
    if not chosen:
        raise ArgumentError("no task to evaluate", name="tasks")
    return list({t.name: t for t in chosen}.values())


def _test_seeds(task: tasks.Task, n_seeds: int | None) -> tuple[int, ...]:
    if n_seeds is None:
        return task.test_seeds
    if not 1 <= int(n_seeds) <= task.n_test_seeds:
        raise ArgumentError(f"--seeds must be in 1..{task.n_test_seeds} (task {task.name!r} has {task.n_test_seeds} test seeds), "
                            f"got {n_seeds}", name="seeds")
    return task.test_seeds[: int(n_seeds)]


def _observation_size(task: tasks.Task) -> int:
    env = tasks.make(task)
    try:
        return int(env.observation_space(env.possible_agents[0]).shape[0])
    finally:
        env.close()


def check_fit(task_list: Sequence[tasks.Task], policies: Sequence[tuple[str, Any]]) -> None:
    """Raises :class:`ArgumentError` when a saved model's observation size (a factory's
    ``observation_size()``) is not a task's (the PPO models of ``baselines/models`` know the
    paper's 163 features, not the maps' 287)."""
    models = [(label, p) for label, p in policies if callable(getattr(p, "observation_size", None))]
    if not models:
        return
    sizes = {t.name: _observation_size(t) for t in task_list}
    for label, factory in models:
        want = factory.observation_size()
        bad = [name for name, size in sizes.items() if size != want]
        if bad:
            raise ArgumentError(f"policy {label!r} takes {want} observation features; task(s) {', '.join(bad)} give "
                                f"{', '.join(str(sizes[b]) for b in bad)}", name="policies")


def episode_key(task_id: str, policy: str, seed: int) -> str:
    """The key an episode is stored and skipped under."""
    return f"{task_id}/{policy}/{int(seed)}"


def plan(task_list: Sequence[tasks.Task], policies: Sequence[tuple[str, Any]], n_seeds: int | None = None) -> list[tuple]:
    """Every episode to play: ``(key, task, label, policy, seed)`` in task, policy, seed order."""
    return [
        (episode_key(t.id, label, s), t, label, p, s)
        for t in task_list
        for label, p in policies
        for s in _test_seeds(t, n_seeds)
    ]


# -- playing episodes ---------------------------------------------------------------------------


def _episode(spec: tuple) -> tuple[str, dict[str, Any]]:
    """Plays one planned episode; returns ``(key, record)`` (runs in workers too)."""
    from .bench import run_episode

    key, task, label, policy, seed = spec
    result = run_episode(task.env_kwargs(), policy, seed)
    return key, _record(task, label, seed, result)


def _record(task: tasks.Task, label: str, seed: int, result: Mapping[str, Any]) -> dict[str, Any]:
    metrics = {k: v for k, v in result["metrics"].items() if k not in _DROP_KEYS}
    return {
        "key": episode_key(task.id, label, seed),
        "task": task.name,
        "task_id": task.id,
        "policy": label,
        "seed": int(seed),
        "score": score(metrics, task=task),
        "metrics": metrics,
        "recovery_share": result.get("recovery_share"),
        "solver_fallbacks": result.get("solver_fallbacks"),
        "wall_time_s": result.get("wall_time_s"),
    }


def _shipped_episode(spec: tuple, payload: Any) -> tuple[str, dict[str, Any]]:
    """:func:`_episode` in a Ray worker: a learned model's factory gets its shipped payload."""
    if payload is not None:
        key, task, label, policy, seed = spec
        spec = (key, task, label, policy.shipped(payload), seed)
    return _episode(spec)


def _worker_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # only the parent reacts to Ctrl-C
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass


def _play(pending: Sequence[tuple], jobs: int, on_record: Callable[[str, dict[str, Any]], None],
          ray: str | None = None) -> dict[str, int] | None:
    """Plays ``pending`` serially, on ``jobs`` spawned processes or as tasks on the Ray cluster at
    ``ray``, ``on_record`` after each; returns the Ray episodes per node (None off Ray)."""
    if ray is not None:
        from . import distributed

        if not pending:
            return {}
        return distributed.map_unordered(ray, _shipped_episode, [((spec,), spec[3]) for spec in pending],
                                         lambda _i, result: on_record(*result))
    if jobs <= 1 or len(pending) <= 1:
        for spec in pending:
            on_record(*_episode(spec))
        return None
    from .bench.pool import managed_pool

    ctx = multiprocessing.get_context("spawn")
    with managed_pool(ctx, min(jobs, len(pending)), _worker_init) as pool:
        for key, rec in pool.imap_unordered(_episode, pending):
            on_record(key, rec)
    return None


# -- the results file ---------------------------------------------------------------------------


def load_episodes(out: str) -> list[dict[str, Any]]:
    """The episodes stored in ``OUT/episodes.json`` (empty when there is none)."""
    import json

    path = os.path.join(out, EPISODES_FILE)
    if not os.path.exists(path):
        return []
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
        episodes = doc["episodes"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ArgumentError(f"{path} is not an evaluate results file: {e}", name="out") from None
    if not isinstance(episodes, list) or not all(isinstance(e, dict) and "key" in e for e in episodes):
        raise ArgumentError(f"{path} is not an evaluate results file: bad 'episodes'", name="out")
    return episodes


def _write_episodes(out: str, episodes: Mapping[str, dict[str, Any]]) -> None:
    from . import __version__
    from .bench import jsonable, write_json_atomic

    ordered = [episodes[k] for k in sorted(episodes, key=_sort_key)]
    doc = {"swarmcover_version": __version__, "tasks": _task_descriptions(ordered), "episodes": jsonable(ordered)}
    write_json_atomic(os.path.join(out, EPISODES_FILE), doc)


def _sort_key(key: str) -> tuple:
    """Registry order of the task (unregistered ones last, by id), then policy, then seed."""
    task_id, policy, seed = key.rsplit("/", 2)
    order = [tasks.get(n).id for n in tasks.names()]
    return (order.index(task_id) if task_id in order else len(order)), task_id, policy, int(seed)


def _task_descriptions(episodes: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    out = {}
    for e in episodes:
        if e["task_id"] not in out:
            try:
                out[e["task_id"]] = tasks.describe(e["task"])
            except ArgumentError:
                out[e["task_id"]] = None  # a task no longer registered
    return out


# -- the whole evaluation -----------------------------------------------------------------------


def run(
    task_names: Iterable[str] | None = None,
    policies: Iterable[str] = ("reference",),
    seeds: int | None = None,
    jobs: int = 1,
    out: str = "evaluate_out",
    tier: str | None = None,
    progress: bool = True,
    readme: str | None = None,
    command: str | None = None,
    ray: str | None = None,
) -> dict[str, Any]:
    """Plays the missing episodes of policies × tasks × the first ``seeds`` test seeds (all by
    default), then writes and returns the leaderboard document (:func:`report`).

    ``ray`` (``"auto"`` or ``HOST:PORT``) plays them as tasks on that Ray cluster instead of
    ``jobs`` local processes (:mod:`swarmcover.distributed`); the returned document then also
    has ``ray_nodes``, the episodes each node played (most first; not written to the files)."""
    task_list = resolve_tasks(None if task_names is None else list(task_names), tier)
    resolved = resolve_policies(policies)
    check_fit(task_list, resolved)
    todo = plan(task_list, resolved, seeds)
    os.makedirs(out, exist_ok=True)
    done = {e["key"]: e for e in load_episodes(out)}
    pending = [spec for spec in todo if spec[0] not in done]
    log = _Log(len(todo), len(todo) - len(pending), progress)

    def on_record(key: str, rec: dict[str, Any]) -> None:
        done[key] = rec
        _write_episodes(out, done)
        log.episode(rec)

    nodes = _play(pending, int(jobs), on_record, ray)
    doc = write_report(out, list(done.values()), readme=readme, command=command)
    if nodes is not None:
        from .distributed import node_counts, node_counts_text

        doc["ray_nodes"] = node_counts(nodes)
        if progress:
            print(f"evaluate: {node_counts_text(nodes)}", file=sys.stderr)
    return doc


class _Log:
    """One line per finished episode on stderr."""

    def __init__(self, total: int, skipped: int, enabled: bool):
        self.total, self.count, self.enabled = total, skipped, enabled
        self.t0 = time.perf_counter()
        if enabled and skipped:
            print(f"evaluate: {skipped} of {total} episodes already in the results file, skipped", file=sys.stderr)

    def episode(self, rec: Mapping[str, Any]) -> None:
        self.count += 1
        if self.enabled:
            elapsed = time.perf_counter() - self.t0
            print(f"[{self.count}/{self.total}] {rec['task']} {rec['policy']} seed {rec['seed']}: "
                  f"score {rec['score']['score']:.4f} ({rec['wall_time_s']:.0f} s; {elapsed:.0f} s elapsed)",
                  file=sys.stderr, flush=True)


# -- the leaderboard ----------------------------------------------------------------------------


def _common_tasks(episodes: Sequence[Mapping[str, Any]]) -> list[str]:
    """The tasks (in first-seen order) on which every policy of ``episodes`` has episodes."""
    by_policy: dict[str, set[str]] = defaultdict(set)
    order: list[str] = []
    for e in episodes:
        by_policy[e["policy"]].add(e["task"])
        if e["task"] not in order:
            order.append(e["task"])
    return [t for t in order if all(t in ts for ts in by_policy.values())]


def _factor_means(episodes: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str], dict[str, float]]:
    by: dict[tuple[str, str], list[Mapping[str, Any]]] = defaultdict(list)
    for e in episodes:
        by[(e["policy"], e["task"])].append(e)
    out = {}
    for cell, eps in by.items():
        means = {k: float(np.mean([e["score"][k] for e in eps])) for k, _ in FACTORS}
        means["geofence_hits"] = float(np.mean([e["metrics"].get("geofence_hits", 0) or 0 for e in eps]))
        means["coverage_pct"] = float(np.mean([e["metrics"]["coverage"] for e in eps])) * 100.0
        for k in _PLANNER_KEYS:  # None for episodes recorded before the engine reported them
            vals = [e["metrics"].get(k) for e in eps]
            means[k] = None if any(v is None for v in vals) else float(np.mean(vals))
        out[cell] = means
    return out


def _overall_rows(episodes: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The ``overall`` rows; a policy with a one-episode task gets no interval (it would be
    zero-width there and rank that policy apart on nothing)."""
    rows = stats.aggregate(episodes, key="score", overall=True)
    thin = {r["policy"] for r in rows if r["task"] != "overall" and r["n"] < 2}
    overall = [r for r in rows if r["task"] == "overall"]
    for r in overall:
        if r["policy"] in thin:
            r["ci_low"] = r["ci_high"] = None
    return overall


def report(episodes: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The leaderboard document of ``episodes``: per task and ``overall``, the rows of
    :func:`swarmcover.stats.aggregate` ranked by :func:`swarmcover.stats.leaderboard`, each with
    the means of the score's factors and the seeds it used."""
    if not episodes:
        raise ArgumentError("no episodes to report", name="episodes")
    episodes = sorted(episodes, key=lambda e: _sort_key(e["key"]))
    common = _common_tasks(episodes)
    rows = stats.aggregate(episodes, key="score")
    if common:
        rows += _overall_rows([e for e in episodes if e["task"] in common])
    ranks = stats.leaderboard(rows)
    factors = _factor_means(episodes)
    seeds: dict[str, list[int]] = defaultdict(list)
    for e in episodes:
        if e["seed"] not in seeds[e["task"]]:
            seeds[e["task"]].append(e["seed"])
    for task, task_rows in ranks.items():
        for r in task_rows:
            r["factors"] = factors.get((r["policy"], task))
    return {"ranks": ranks, "overall_tasks": common, "seeds": {t: sorted(s) for t, s in seeds.items()},
            "tasks": _task_descriptions(episodes), "episodes": len(episodes), "notes": list(NOTES)}


def _num(x: float, digits: int) -> str:
    """Fixed point, or one-digit scientific below 10^-digits, so tiny but different (and
    differently ranked) scores do not all print as 0.000."""
    return f"{x:.{digits}f}" if x == 0 or abs(x) >= 10.0**-digits else f"{x:.0e}"


def _ci(row: Mapping[str, Any], digits: int = 4) -> str:
    if row.get("ci_low") is None:
        return _num(row["mean"], digits)
    return f"{_num(row['mean'], digits)} [{_num(row['ci_low'], digits)}, {_num(row['ci_high'], digits)}]"


def _task_table(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    from .bench.tables import format_value

    head = ("| rank | policy | score [95 % CI] | n | " + " | ".join(h for _, h in FACTORS)
            + " | coverage % | geofence hits | leader turns | redundant |")
    lines = [head, "|---:|---|---|---:|" + "---:|" * (len(FACTORS) + 4)]
    for r in rows:
        f = r.get("factors")
        cells = [f"{f[k]:.3f}" if k != "unsafe_s" else f"{f[k]:.1f}" for k, _ in FACTORS] if f else ["–"] * len(FACTORS)
        extra = [f"{f['coverage_pct']:.1f}", f"{f['geofence_hits']:.0f}"] if f else ["–", "–"]
        extra += [format_value(f.get(k) if f else None, fmt) for k, fmt in _PLANNER_KEYS.items()]
        lines.append(f"| {r['rank']} | {r['policy']} | {_ci(r)} | {r['n']} | " + " | ".join(cells + extra) + " |")
    return lines


def readme_table(doc: Mapping[str, Any]) -> str:
    """One row per policy, one column per task (``score [CI] (rank)``), ``overall`` last."""
    ranks = doc["ranks"]
    cols = [t for t in ranks if t != "overall"] + (["overall"] if "overall" in ranks else [])
    order = [r["policy"] for r in ranks.get("overall", ranks[cols[0]])]
    for t in cols:
        order += [r["policy"] for r in ranks[t] if r["policy"] not in order]
    cell = {(t, r["policy"]): f"{_ci(r, 3)} ({r['rank']})" for t in cols for r in ranks[t]}
    lines = ["| policy | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for p in order:
        lines.append(f"| {p} | " + " | ".join(cell.get((t, p), "–") for t in cols) + " |")
    return "\n".join(lines)


def markdown(doc: Mapping[str, Any], command: str | None = None) -> str:
    """``leaderboard.md``: the summary table, then one ranked table per task, then the notes."""
    out = ["# Leaderboard", ""]
    if command:
        out += [f"Generated by `{command}` from {doc['episodes']} episodes.", ""]
    out += ["Score mean [95 % bootstrap CI] (CI-aware rank); `swarmcover.score`, `docs/benchmark.md`.", "",
            readme_table(doc), ""]
    for task, rows in doc["ranks"].items():
        seeds = doc["seeds"].get(task)
        where = f"test seeds {seeds[0]} … {seeds[-1]} ({len(seeds)})" if seeds else "tasks " + ", ".join(doc["overall_tasks"])
        out += [f"## {task}", "", f"{where}.", ""] + _task_table(rows) + [""]
    out += ["Factors are means over the episodes: C coverage share, σ stitchable share, τ time "
            "efficiency, q mean quality, S safety factor, unsafe s the seconds priced as violations "
            "(pairs inside 2·R_safe plus geofence hits).", "", "## Notes", ""]
    out += [f"* {n}" for n in doc["notes"]]
    return "\n".join(out) + "\n"


def write_report(out: str, episodes: Sequence[Mapping[str, Any]], readme: str | None = None,
                 command: str | None = None) -> dict[str, Any]:
    """Writes ``leaderboard.json`` and ``leaderboard.md`` into ``out`` (and the README section)."""
    from .bench import jsonable, write_json_atomic, write_text_atomic

    doc = report(episodes)
    if command:
        doc["command"] = command
    write_json_atomic(os.path.join(out, LEADERBOARD_JSON), jsonable(doc))
    write_text_atomic(os.path.join(out, LEADERBOARD_MD), markdown(doc, command))
    if readme:
        update_readme(readme, doc, os.path.join(out, LEADERBOARD_MD), command)
    return doc


START, END = "<!-- leaderboard:start -->", "<!-- leaderboard:end -->"


def update_readme(path: str, doc: Mapping[str, Any], full: str, command: str | None = None) -> None:
    """Replaces the text between the README's leaderboard markers with :func:`readme_table`."""
    from .bench import write_text_atomic

    with open(path, encoding="utf-8") as f:
        text = f.read()
    if START not in text or END not in text:
        raise ArgumentError(f"{path} has no {START} … {END} markers", name="readme")
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    link = os.path.relpath(full, os.path.dirname(os.path.abspath(path)))
    made = f"`{command}`" if command else "`swarmcover evaluate`"
    body = (f"{START}\n{readme_table(doc)}\n\nScore mean [95 % bootstrap CI] (CI-aware rank), made by {made}; "
            f"per-task factors and notes: [{link}]({link}).\n{END}")
    write_text_atomic(path, head + body + tail)
