"""The ``swarmcover`` console command.

``swarmcover bench`` runs policies on the paper's scenarios (N ∈ {3, 4, 6, 8, 10}, SPEC
defaults, one seed each), prints the SPEC §4 metrics table, writes ``results.json`` (atomically)
and ``table.md``, and draws the paper's Figs. 4–7 as PNGs into ``--out`` (``bench_out/``)::

    swarmcover bench                                   # reference policy, N = 3,4,6,8,10, seed 0
    swarmcover bench --policy reference,blind --seeds 3
    swarmcover bench --drones 3 --policy random --max-cycles 3000 --config small.toml
    swarmcover bench --scenario campus --drones 3,6          # a shipped map as the base config

On a map the reference controller sweeps the cells of the free space around the no-fly zones
(Algorithm 1 per cell, a tour of the cells, shortest transits; buildings lower than z_max − 0.5 m
are overflown), then flies to the nearest unfinished ground; maps take longer than the default
cap of 2000 s, so pass ``--max-cycles`` (README "The reference policy on maps").

Exit codes: 0 success, 1 a run failed, 2 bad arguments or an invalid configuration (the
message names the field), 130 interrupted.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from typing import Any

__all__ = ["main", "build_parser"]

PROG = "swarmcover"


class _UsageError(Exception):
    """A bad command-line value (exit code 2)."""


def _int_list(text: str, what: str) -> list[int]:
    try:
        values = [int(part) for part in text.replace(" ", "").split(",") if part != ""]
    except ValueError:
        raise _UsageError(f"{what} must be integers separated by commas, got {text!r}") from None
    if not values:
        raise _UsageError(f"{what} must not be empty")
    return values


#: The most episodes one ``--seeds`` may ask for (per policy and N): a typo such as
#: ``0:10**12`` must be a usage error, not a multi-gigabyte list.
MAX_SEEDS = 10_000

#: Seeds go to the engine as unsigned 64-bit integers.
MAX_SEED = 2**64 - 1


def _seed_range(text: str) -> list[int]:
    lo, _, hi = text.partition(":")
    try:
        lo_i, hi_i = int(lo), int(hi)
    except ValueError:
        raise _UsageError(f"--seeds range must be START:STOP, got {text!r}") from None
    if hi_i <= lo_i:
        raise _UsageError(f"--seeds range {text!r} is empty")
    if hi_i - lo_i > MAX_SEEDS:
        raise _UsageError(f"--seeds range {text!r} has {hi_i - lo_i} seeds; at most {MAX_SEEDS} per run")
    return list(range(lo_i, hi_i))


def parse_seeds(text: str) -> list[int]:
    """``"3"`` → seeds 0, 1, 2 (a count); ``"0,5,7"`` or ``"5,"`` → those seeds; ``"2:5"`` → 2, 3, 4.

    At most :data:`MAX_SEEDS` seeds, each in [0, 2⁶⁴ − 1].
    """
    text = text.strip()
    if ":" in text:
        seeds = _seed_range(text)
    elif "," in text:
        seeds = _int_list(text, "--seeds")
    else:
        count = _int_list(text, "--seeds")[0]
        if not 1 <= count <= MAX_SEEDS:
            raise _UsageError(f"--seeds count must be in 1..{MAX_SEEDS}, got {count}")
        seeds = list(range(count))
    if len(seeds) > MAX_SEEDS:
        raise _UsageError(f"--seeds lists {len(seeds)} seeds; at most {MAX_SEEDS} per run")
    if any(not 0 <= s <= MAX_SEED for s in seeds):
        raise _UsageError(f"seeds must be in 0..2**64-1, got {text!r}")
    if len(set(seeds)) != len(seeds):
        raise _UsageError(f"--seeds lists a seed twice: {text!r}")
    return seeds


def parse_drones(text: str) -> list[int]:
    drones = _int_list(text, "--drones")
    if any(n < 1 for n in drones):
        raise _UsageError(f"--drones must be positive, got {text!r}")
    return list(dict.fromkeys(drones))


def parse_policies(values: Sequence[str] | None) -> list[str]:
    from .bench import POLICIES

    names: list[str] = []
    for v in values or ["reference"]:
        names += [p.strip() for p in v.split(",") if p.strip()]
    if not names:
        raise _UsageError("--policy must name at least one policy")
    for p in names:
        if p not in POLICIES:
            raise _UsageError(f"unknown policy {p!r}; choose from {', '.join(sorted(POLICIES))}")
    return list(dict.fromkeys(names))


#: Environment keywords the command sets itself: ``--set`` may not pass them a second time.
_OWN_FLAGS = {"n_drones": "--drones", "max_cycles": "--max-cycles", "config": "--config", "scenario": "--scenario",
              "render_mode": "nothing (bench renders no frames)"}


def parse_set(values: Sequence[str] | None) -> dict[str, Any]:
    """``--set FIELD=VALUE`` overrides; VALUE is read as a TOML value (number, bool, "string")."""
    import tomllib

    out: dict[str, Any] = {}
    for item in values or []:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise _UsageError(f"--set needs FIELD=VALUE, got {item!r}")
        if key in _OWN_FLAGS:
            raise _UsageError(f"--set {key}=…: {key} has its own option, use {_OWN_FLAGS[key]}")
        raw = raw.strip()
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw  # a bare word, e.g. bandwidth_field=smooth
        except RecursionError:
            raise _UsageError(f"--set {key}: value nested too deeply") from None
        out[key] = value
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description="swarmcover: camera-drone swarm coverage benchmark.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    b = sub.add_parser(
        "bench",
        help="run the benchmark: metrics table, results.json and the paper's figures",
        description=(
            "Run policies on the paper's scenarios (or a shipped map, --scenario) and report the SPEC §4 metrics. "
            "Prints the table, "
            "writes OUT/results.json (atomically), OUT/table.md and the figures "
            "(Fig. 4/5 trajectories for N = 3 and 10, Fig. 6 coverage over time, Fig. 7 altitude error for N = 6)."
        ),
    )
    b.add_argument("--policy", action="append", metavar="NAME",
                   help="reference | blind | random; repeat or separate by commas (default: reference)")
    b.add_argument("--drones", default="3,4,6,8,10", metavar="N[,N...]", help="swarm sizes (default: 3,4,6,8,10)")
    b.add_argument("--seeds", default="1", metavar="K|S,S...|A:B",
                   help="a count K (seeds 0..K-1), a comma list, or a range A:B (default: 1, i.e. seed 0)")
    from . import scenarios

    b.add_argument("--scenario", metavar="NAME",
                   help=f"a shipped scenario as the base config ({', '.join(scenarios.names())}); "
                        "--config and --set apply over it (default: the paper's)")
    b.add_argument("--config", metavar="FILE", help="scenario file (.toml or .json) over the SPEC defaults (or --scenario)")
    b.add_argument("--set", action="append", metavar="FIELD=VALUE", dest="overrides",
                   help="override one scenario field, e.g. --set raster_cell_m=0.2 (repeatable)")
    b.add_argument("--max-cycles", type=int, metavar="STEPS", help="episode length cap in steps (default: the config's)")
    b.add_argument("--out", default="bench_out", metavar="DIR", help="output directory (default: bench_out/)")
    b.add_argument("--jobs", type=int, default=1, metavar="K",
                   help="run episodes in K worker processes (default: 1; results do not depend on K)")
    _add_ray(b)
    b.add_argument("--no-figures", action="store_true", help="skip the PNG figures (no matplotlib needed)")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    b.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    b.set_defaults(func=_bench, parser=b)
    _add_evaluate(sub)
    _add_record(sub)
    return parser


def _add_ray(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ray", metavar="ADDRESS",
                   help="run every episode as a task on this Ray cluster: auto (the one `ray start` runs here, or "
                        "RAY_ADDRESS) or HOST:PORT; needs the ray extra (results do not depend on it)")


def _check_ray(args: argparse.Namespace) -> None:
    """``--ray`` excludes ``--jobs`` and needs the ``ray`` extra; raises :class:`_UsageError`."""
    if args.ray is None:
        return
    if args.jobs != 1:
        raise _UsageError("--ray and --jobs exclude each other (on Ray every episode is a one-CPU task)")
    if not args.ray.strip():
        raise _UsageError("--ray must be 'auto' or a cluster address HOST:PORT")
    try:
        import ray  # noqa: F401
    except ImportError:
        raise _UsageError('--ray needs Ray: pip install "swarmcover[ray]"') from None


def _err(msg: str) -> None:
    print(f"{PROG} bench: error: {msg}", file=sys.stderr)


def _config_message(e: Exception) -> str:
    field = getattr(e, "field", None)
    return f"invalid configuration{f' (field `{field}`)' if field else ''}: {e}"


def _check_options(args: argparse.Namespace) -> None:
    """The checks on single options; raises :class:`_UsageError`."""
    if args.max_cycles is not None and args.max_cycles < 1:
        raise _UsageError(f"--max-cycles must be at least 1, got {args.max_cycles}")
    if args.jobs < 1:
        raise _UsageError(f"--jobs must be at least 1, got {args.jobs}")
    _check_ray(args)
    if args.config is not None and not os.path.isfile(args.config):
        raise _UsageError(f"--config: no such file: {args.config}")
    if args.scenario is not None:
        from . import scenarios

        if args.scenario not in scenarios.names():
            raise _UsageError(f"unknown --scenario {args.scenario!r}; choose from {', '.join(scenarios.names())}")
    if not args.no_figures:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise _UsageError('figures need matplotlib: pip install "swarmcover[bench]" (or pass --no-figures)') from None


def _check_scenarios(args: argparse.Namespace, drones: list[int], overrides: dict[str, Any]) -> None:
    """Builds every scenario once, so a bad config fails before any episode runs.

    Raises ``ConfigError`` (the field is named), or :class:`_UsageError` for a config file
    nested too deeply to parse or a keyword the environment does not take.
    """
    from .coverage_v0 import CoverageEnv

    for n in drones:
        try:
            CoverageEnv(n_drones=n, config=args.config, max_cycles=args.max_cycles, **overrides).close()
        except RecursionError:
            raise _UsageError(f"--config {args.config}: nested too deeply to read") from None
        except TypeError as e:
            raise _UsageError(f"--set/--config: {e}") from None


def _check_policies(policies: list[str]) -> None:
    for p in policies:
        if p in ("reference", "blind"):
            try:
                from .reference import ReferencePolicy  # noqa: F401
            except ImportError as e:
                raise _UsageError(f"policy {p!r} needs swarmcover.ReferencePolicy, which this build does not provide: {e}") from None


def _prepare_out(out_dir: str) -> None:
    """Creates ``out_dir`` and proves it writable before any episode runs (a run that cannot
    save its results should not start)."""
    from . import bench

    try:
        os.makedirs(out_dir, exist_ok=True)
        bench.check_writable(out_dir, ("results.json", "table.md"))
    except OSError as e:
        raise _UsageError(f"--out {out_dir!r} is not writable: {e}") from None


def _bench(args: argparse.Namespace) -> int:
    from .errors import ConfigError

    drones = parse_drones(args.drones)
    seeds = parse_seeds(args.seeds)
    policies = parse_policies(args.policy)
    overrides = parse_set(args.overrides)
    _check_options(args)
    try:
        _check_scenarios(args, drones, _env_keywords(args, overrides))
    except ConfigError as e:
        _err(_config_message(e))
        return 2
    _check_policies(policies)
    _prepare_out(args.out)
    _map_note(args, policies)
    return _run_and_report(args, drones, seeds, policies, overrides)


def _env_keywords(args: argparse.Namespace, overrides: dict[str, Any]) -> dict[str, Any]:
    """The environment keywords besides N, config and max_cycles: the --set overrides and the
    --scenario (the base the config file and overrides apply over)."""
    return {**overrides, "scenario": args.scenario} if args.scenario is not None else dict(overrides)


#: Printed before a run of the reference controller on a map (README, "Scenarios").
MAP_NOTE = ("note: on this map the reference controller sweeps the cells of the free space around the no-fly zones "
            "and overflies buildings lower than z_max - 0.5 m; missions on maps usually outlast the default "
            "2000 s cap (--max-cycles)")


def _map_note(args: argparse.Namespace, policies: list[str]) -> None:
    if args.scenario not in (None, "paper") and any(p in ("reference", "blind") for p in policies):
        print(MAP_NOTE, file=sys.stderr)


def _meta(args: argparse.Namespace, drones, seeds, policies, overrides) -> dict[str, Any]:
    """The run's description in ``results.json``, enough to reproduce it."""
    return dict(
        command=" ".join([PROG, *args._argv]),
        drones=drones,
        policies=policies,
        seeds=seeds,
        scenario=args.scenario,
        config_file=os.path.abspath(args.config) if args.config else None,
        overrides=overrides,
        max_cycles=args.max_cycles,
        jobs=args.jobs,
        ray=args.ray,
        scenario_config=_scenario_config(args, overrides, drones[0]),
    )


def _run_and_report(args: argparse.Namespace, drones, seeds, policies, overrides) -> int:
    from . import bench
    from .errors import ConfigError, SwarmcoverError

    traj_ns, alt_n = bench.figure_runs(drones)

    def record(_policy: str, n: int, seed: int) -> bool:
        return not args.no_figures and seed == seeds[0] and (n in traj_ns or n == alt_n)

    json_path = os.path.join(args.out, "results.json")
    meta = _meta(args, drones, seeds, policies, overrides)
    finished: list[dict[str, Any]] = []

    def checkpoint(res: dict[str, Any]) -> None:
        # After every run: the finished runs so far, so a crash or Ctrl-C keeps them.
        finished.append(res)
        bench.write_json_atomic(json_path, bench.results_document(finished, complete=False, **meta))

    t0 = time.perf_counter()
    try:
        results = bench.run_suite(drones=drones, policies=policies, seeds=seeds, config=args.config,
                                  max_cycles=args.max_cycles, record=record, progress=not args.no_progress,
                                  env_overrides=_env_keywords(args, overrides), on_result=checkpoint, jobs=args.jobs,
                                  ray=args.ray)
    except ConfigError as e:
        _err(_config_message(e))
        return 2
    except (SwarmcoverError, RuntimeError, ValueError, OSError) as e:
        _err(f"a run failed: {type(e).__name__}: {e}" + _partial_note(finished, json_path))
        return 1
    except KeyboardInterrupt:
        print(f"{PROG} bench: interrupted" + _partial_note(finished, json_path), file=sys.stderr)
        return 130
    return _report(args, results, len(seeds) > 1, meta, time.perf_counter() - t0)


def _report(args: argparse.Namespace, results: list[dict[str, Any]], several_seeds: bool, meta: dict[str, Any],
            wall: float) -> int:
    """Prints the tables and writes results.json, table.md and the figures."""
    from . import bench

    summary = bench.summarise(results) if several_seeds else []
    print(bench.format_table(results, markdown=args.markdown))
    if summary:
        print()
        print(bench.format_table(summary, markdown=args.markdown))
    sim_total = sum(r["metrics"]["sim_time_s"] for r in results)
    print(f"\n{len(results)} runs, {sim_total:.0f} simulated s in {wall:.1f} wall s "
          f"({sim_total / wall if wall > 0 else float('nan'):.0f} sim s per wall s overall)")
    json_path = os.path.join(args.out, "results.json")
    md_path = os.path.join(args.out, "table.md")
    try:
        bench.write_json_atomic(json_path, bench.results_document(results, complete=True, **meta, total_wall_time_s=wall))
        md = bench.format_table(results, markdown=True) + ("\n\n" + bench.format_table(summary, markdown=True) if summary else "")
        bench.write_text_atomic(md_path, md + "\n")
    except (OSError, ValueError, TypeError) as e:
        _err(f"cannot write results: {e}")
        return 1
    print(f"wrote {json_path}, {md_path}")
    if args.no_figures:
        return 0
    try:
        paths = bench.write_figures(results, args.out)
    except Exception as e:  # a plotting failure must not hide the results already written
        _err(f"figures failed ({type(e).__name__}: {e}); results.json is complete")
        return 1
    for p in paths:
        print(f"wrote {p}")
    return 0


def _partial_note(finished: list[dict[str, Any]], json_path: str) -> str:
    if not finished:
        return ""
    return f"; the {len(finished)} finished run(s) are in {json_path} (\"complete\": false)"


def _scenario_config(args: argparse.Namespace, overrides: dict[str, Any], n: int) -> dict[str, Any]:
    """The resolved scenario (first N) for the record, so a run can be reproduced."""
    from .coverage_v0 import CoverageEnv

    env = CoverageEnv(n_drones=n, config=args.config, max_cycles=args.max_cycles, **_env_keywords(args, overrides))
    cfg = dict(env.config)
    env.close()
    cfg.pop("n_drones", None)
    return cfg


def _add_evaluate(sub: Any) -> None:
    e = sub.add_parser(
        "evaluate",
        help="score policies on the task suite's test seeds: leaderboard with bootstrap CIs and ranks",
        description=(
            "Run policies x tasks x the tasks' test seeds, score every episode (swarmcover.score) and write "
            "OUT/episodes.json (after each episode; a rerun skips the episodes already there), then "
            "OUT/leaderboard.json and OUT/leaderboard.md (mean score, 95 % bootstrap CI, CI-aware rank)."
        ),
    )
    which = e.add_mutually_exclusive_group()
    which.add_argument("--tasks", nargs="+", metavar="TASK", help="task names or ids (default: every registered task)")
    which.add_argument("--tier", help="every task of this tier: easy | standard | hard")
    e.add_argument("--policies", nargs="+", metavar="POLICY", default=["reference"],
                   help="policy names (reference, blind, frontier, random, iid_random), paths to a saved model.zip, "
                        "ppo:PATH, benchmarl:DIR (exported by baselines/train_benchmarl.py) or rllib:CHECKPOINT "
                        "(a baselines/train_rllib.py checkpoint; needs the ray extra)")
    e.add_argument("--seeds", type=int, metavar="N", help="the first N test seeds of each task (default: all)")
    e.add_argument("--jobs", type=int, default=1, metavar="K", help="worker processes (results do not depend on K)")
    _add_ray(e)
    e.add_argument("--out", default="evaluate_out", metavar="DIR", help="results directory (default: evaluate_out/)")
    e.add_argument("--report", action="store_true",
                   help="play nothing: rebuild the leaderboard from the episodes already in OUT/episodes.json")
    e.add_argument("--readme", metavar="FILE", help="also write the summary table between the leaderboard markers of FILE")
    e.add_argument("--no-progress", action="store_true", help="no line per finished episode")
    e.set_defaults(func=_evaluate, parser=e)


def _evaluate_checks(args: argparse.Namespace) -> None:
    """The checks done before any episode runs; raises :class:`_UsageError`."""
    from . import evaluate
    from .errors import ArgumentError

    if args.jobs < 1:
        raise _UsageError(f"--jobs must be at least 1, got {args.jobs}")
    if not args.report:
        _check_ray(args)
    if args.readme is not None and not os.path.isfile(args.readme):
        raise _UsageError(f"--readme: no such file: {args.readme}")
    try:
        if not args.report:
            task_list = evaluate.resolve_tasks(args.tasks, args.tier)
            policies = evaluate.resolve_policies(args.policies)
            evaluate.plan(task_list, policies, args.seeds)
            evaluate.check_fit(task_list, policies)
        os.makedirs(args.out, exist_ok=True)
        from . import bench

        bench.check_writable(args.out, (evaluate.EPISODES_FILE, evaluate.LEADERBOARD_JSON, evaluate.LEADERBOARD_MD))
        evaluate.load_episodes(args.out)
    except ArgumentError as err:
        raise _UsageError(str(err)) from None
    except OSError as err:
        raise _UsageError(f"--out {args.out!r} is not writable: {err}") from None


def _evaluate(args: argparse.Namespace) -> int:
    from . import evaluate
    from .errors import ArgumentError, SwarmcoverError

    _evaluate_checks(args)
    command = " ".join([PROG, *args._argv])
    try:
        if args.report:
            doc = evaluate.write_report(args.out, evaluate.load_episodes(args.out), readme=args.readme, command=command)
        else:
            doc = evaluate.run(args.tasks, args.policies, seeds=args.seeds, jobs=args.jobs, out=args.out, tier=args.tier,
                               progress=not args.no_progress, readme=args.readme, command=command, ray=args.ray)
    except ArgumentError as err:
        raise _UsageError(str(err)) from None
    except (SwarmcoverError, RuntimeError, ValueError, OSError) as err:
        print(f"{PROG} evaluate: error: a run failed: {type(err).__name__}: {err}; finished episodes are in "
              f"{os.path.join(args.out, evaluate.EPISODES_FILE)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG} evaluate: interrupted; finished episodes are in {os.path.join(args.out, evaluate.EPISODES_FILE)} "
              "(run the same command again to resume)", file=sys.stderr)
        return 130
    print(evaluate.markdown(doc, command))
    return 0


def _add_record(sub: Any) -> None:
    r = sub.add_parser(
        "record",
        help="record one episode of a policy on a task as MP4, GIF or a PNG filmstrip, with a HUD",
        description=(
            "Play one episode (the task's env on --split, the policy from the evaluate registry) and write "
            "the rendered frames with a HUD (time, coverage, quality, stitchable, unsafe pairs) to --out: "
            ".mp4 (needs swarmcover[video]), .gif or .png (a filmstrip)."
        ),
    )
    r.add_argument("--policy", default="reference", metavar="POLICY",
                   help="a policy name (reference, blind, frontier, random, iid_random) or a saved model.zip")
    r.add_argument("--task", default="paper-n3", metavar="TASK", help="a task name (swarmcover.tasks.names())")
    r.add_argument("--seed", type=int, metavar="S", help="episode seed of the split (default: its first seed)")
    r.add_argument("--split", default="test", choices=("train", "test"), help="which seeds (default: test)")
    r.add_argument("--out", required=True, metavar="FILE", help="output file: .mp4, .gif or .png")
    r.add_argument("--every-s", type=float, default=5.0, metavar="SEC",
                   help="simulated seconds between frames (default: 5)")
    r.add_argument("--fps", type=float, default=20.0, help="frames per second of the video (default: 20)")
    r.add_argument("--width", type=int, default=480, metavar="PX", help="frame's longer side in pixels (default: 480)")
    r.add_argument("--filmstrip-frames", type=int, default=6, metavar="K", help="frames of a .png filmstrip (default: 6)")
    r.set_defaults(func=_record, parser=r)


def _record(args: argparse.Namespace) -> int:
    from . import record
    from .errors import ArgumentError, SwarmcoverError

    parent = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(parent):
        raise _UsageError(f"--out: no such directory: {parent}")
    try:
        summary = record.record(args.policy, args.task, args.out, seed=args.seed, split=args.split, every_s=args.every_s,
                                fps=args.fps, width_px=args.width, filmstrip_frames=args.filmstrip_frames)
    except ArgumentError as err:
        raise _UsageError(str(err)) from None
    except (SwarmcoverError, RuntimeError, OSError) as err:
        print(f"{PROG} record: error: {type(err).__name__}: {err}", file=sys.stderr)
        return 1
    hud = summary["hud"] or {}
    print(f"wrote {summary['out']}: {summary['frames']} frames, {summary['policy']} on {summary['task']} "
          f"({summary['split']} seed {summary['seed']}); end: coverage {100 * hud.get('coverage', 0):.1f} %, "
          f"t {hud.get('t_s', 0):.1f} s")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``swarmcover`` console script; returns the exit code."""
    parser = build_parser()
    argv_list = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv_list)
    args._argv = argv_list
    try:
        return int(args.func(args))
    except _UsageError as e:
        args.parser.error(str(e))  # usage and the message on stderr, exit code 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
