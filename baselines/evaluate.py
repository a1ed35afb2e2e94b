"""Score policies on a fixed suite with the SPEC §4 metrics (mean ± std, no score, no ranks).

Superseded for the leaderboard by ``swarmcover evaluate`` (the task suite's test seeds, the
benchmark score with bootstrap intervals and CI-aware ranks; ``swarmcover.evaluate``). This
script stays for its metric tables on scenarios that are not tasks (other area sizes, N = 5 and
12, the smooth field); its policies are those of ``swarmcover.bench.baselines``.

    python baselines/evaluate.py --policies reference blind random baselines/models/ppo_n3_seed*/model.zip \
        --jobs 2 --out baselines/results/metrics_suite

Policies: ``reference`` and ``blind`` (``swarmcover.ReferencePolicy(env, variant=...)``),
``random`` (the seeded random-waypoint baseline of ``swarmcover.bench``), ``iid_random``
(uniform i.i.d. actions every step, a floor), ``frontier`` (a scripted heuristic that follows
the observation's frontier direction and the reference altitude, :class:`FrontierPolicy`), or a
path to a saved
SB3 PPO ``model.zip`` (shared MLP, deterministic actions). Several PPO models whose directory
names differ only in ``seedK`` are also aggregated into one row per scenario, ``mean ± std``
over their training seeds (each model's own score being its mean over the suite's seeds).

The suite (``SUITE``): the paper's scenarios (100 m × 100 m, uniform-grid bandwidth, N = 3, 4,
6, 8, 10) and scenarios none of the policies was tuned on: other area sizes and aspect ratios
(150 × 60 m, 60 × 60 m), N = 5 and N = 12, and the smooth bandwidth field. Every scenario runs
the same episode seeds for every policy. Episodes are run by ``swarmcover.bench.run_suite``
(the runner of ``swarmcover bench``), at the default raster (0.1 m) unless ``--raster-cell``.

Writes ``<out>/leaderboard.md`` (one table per scenario group, then the overall ranking) and
``<out>/leaderboard.json`` (every run's metrics and the aggregates).
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import re
import sys
import time
from collections import defaultdict
from typing import Any

import numpy as np

from swarmcover.bench import baselines
from swarmcover.bench.tables import metric_columns

#: name, group, env overrides, drone counts
SUITE: list[tuple[str, str, dict[str, Any], tuple[int, ...]]] = [
    ("paper 100x100", "paper", {}, (3, 4, 6, 8, 10)),
    ("area 150x60", "unseen", {"area_width_m": 150.0, "area_height_m": 60.0}, (3,)),
    ("area 60x60", "unseen", {"area_width_m": 60.0, "area_height_m": 60.0}, (3,)),
    ("100x100 unseen N", "unseen", {}, (5, 12)),
    ("smooth field", "unseen", {"bandwidth_field": "smooth"}, (3, 6)),
]

#: leaderboard columns: header, metric key, scale, format (the definitions are swarmcover.bench's)
LEADERBOARD_KEYS = ("coverage", "coverage_auc", "time_to_90_s", "mean_quality", "altitude_rmse_m",
                    "stitchable_fraction", "min_distance_m", "unsafe_steps", "path_length_per_drone_m", "efficiency")
COLUMNS = [(c.long_header or c.header, c.key, c.scale, c.fmt) for c in metric_columns(LEADERBOARD_KEYS)]


# The baselines are defined once, in the package (re-exported here for older scripts).
IIDRandomPolicy, iid_random, FrontierPolicy, frontier = baselines.IIDRandomPolicy, baselines.iid_random, baselines.FrontierPolicy, baselines.frontier
PPOPolicy, PPOFactory, ppo_label = baselines.PPOPolicy, baselines.PPOFactory, baselines.ppo_label


def _stats(values):
    v = [float(x) for x in values if x is not None]
    if not v:
        return None, None, 0
    return float(np.mean(v)), float(np.std(v)), len(v)


def _cell(mean, std, scale, fmt, n_missing=0):
    if mean is None:
        return "–"
    s = format(mean * scale, fmt)
    if std is not None and std > 0:
        s += " ± " + format(std * scale, fmt)
    if n_missing:
        s += f" ({n_missing}✗)"
    return s


def aggregate(runs: list[dict[str, Any]], ppo_groups: dict[str, list[str]]) -> list[dict[str, Any]]:
    """Rows (scenario, policy): mean ± std of each column over episodes; PPO groups: over training seeds."""
    by = defaultdict(list)
    for r in runs:
        by[(r["scenario"], r["policy"])].append(r)
    rows = []
    for (scen, pol), rs in by.items():
        row = {"scenario": scen, "policy": pol, "episodes": len(rs), "over": "episodes", "metrics": {}}
        for _, key, _, _ in COLUMNS:
            vals = [r["metrics"].get(key) for r in rs]
            m, s, k = _stats(vals)
            row["metrics"][key] = {"mean": m, "std": s, "n": k, "missing": len(vals) - k}
        rows.append(row)
    for group, members in ppo_groups.items():
        for scen in {r["scenario"] for r in runs}:
            per_model = [by[(scen, p)] for p in members if (scen, p) in by]
            if len(per_model) < 2:
                continue
            row = {"scenario": scen, "policy": group, "episodes": sum(len(x) for x in per_model), "over": f"{len(per_model)} training seeds", "metrics": {}}
            for _, key, _, _ in COLUMNS:
                means = [_stats([r["metrics"].get(key) for r in rs])[0] for rs in per_model]
                m, s, k = _stats(means)
                row["metrics"][key] = {"mean": m, "std": s, "n": k, "missing": len(means) - k}
            rows.append(row)
    return rows


def markdown(rows: list[dict[str, Any]], policies_order: list[str], meta: dict[str, Any]) -> str:
    out = ["# Leaderboard", ""]
    out.append(
        f"Generated by `{meta['command']}` on {meta['created_utc']} (swarmcover {meta['swarmcover_version']}). "
        f"Episode seeds {meta['seeds']}; raster cell {meta['raster_cell_m']} m; max_cycles {meta['max_cycles']}. "
        "Metrics: SPEC §4 (time to 90 % and efficiency are means over the episodes that reached the mark; "
        "`(k✗)` = k episodes did not). `±` is the std over episodes, and for the `ppo (k seeds)` rows the std "
        "over k independently trained models (each scored by its mean over the suite's seeds)."
    )
    out.append("")
    scenarios = []
    for r in rows:
        if r["scenario"] not in scenarios:
            scenarios.append(r["scenario"])
    order = {p: i for i, p in enumerate(policies_order)}
    for scen in scenarios:
        out += [f"## {scen}", ""]
        out.append("| policy | over | " + " | ".join(c[0] for c in COLUMNS) + " |")
        out.append("|---|---|" + "---:|" * len(COLUMNS))
        for r in sorted((r for r in rows if r["scenario"] == scen), key=lambda r: order.get(r["policy"], 99)):
            cells = [_cell(r["metrics"][k]["mean"], r["metrics"][k]["std"], sc, f, r["metrics"][k]["missing"]) for _, k, sc, f in COLUMNS]
            out.append(f"| {r['policy']} | {r['over']} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--policies", nargs="*", default=["reference", "blind", "random"])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="episode seeds (same for every policy)")
    ap.add_argument("--scenarios", nargs="*", default=None, help="subset of scenario names (default: all)")
    ap.add_argument("--drones", type=int, nargs="*", default=None, help="restrict every scenario to these N")
    ap.add_argument("--max-cycles", type=int, default=None, help="cap episode length (default: the scenario's 20000)")
    ap.add_argument("--raster-cell", type=float, default=None, help="raster cell (default: the scenario's 0.1 m)")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes")
    ap.add_argument("--out", default="baselines/results/metrics_suite")
    ap.add_argument("--readme", default=None,
                    help="also replace the text between <!-- metrics-suite:start --> and <!-- metrics-suite:end --> in this file with the overall table")
    ap.add_argument("--merge", nargs="*", default=[], metavar="JSON",
                    help="also take the runs of these leaderboard.json files (e.g. PPO scored in another process)")
    ap.add_argument("--append", action="store_true",
                    help="keep the runs already in <out>/leaderboard.json (a rerun of the same policy, scenario and seed replaces them)")
    a = ap.parse_args(argv)

    from swarmcover import __version__, bench

    policies: list[Any] = []
    labels: list[str] = []
    ppo_members: dict[str, list[str]] = defaultdict(list)
    for p in a.policies:
        if p.endswith(".zip") or os.path.isdir(p):
            path = os.path.join(p, "model.zip") if os.path.isdir(p) else p
            label = ppo_label(path)
            policies.append(PPOFactory(path, label))
            labels.append(label)
            base = re.sub(r"seed\d+", "", label).strip("_-")
            ppo_members[base].append(label)
        elif p in ("iid_random", "frontier"):
            policies.append({"iid_random": iid_random, "frontier": frontier}[p])
            labels.append(p)
        else:
            policies.append(p)
            labels.append(p)
    groups = {}
    for base, members in ppo_members.items():
        if len(members) >= 2:
            groups[f"{base} ({len(members)} seeds)"] = members
    overrides_common = {}
    if a.raster_cell is not None:
        overrides_common["raster_cell_m"] = a.raster_cell
    suite = [s for s in SUITE if a.scenarios is None or s[0] in a.scenarios]
    runs = []
    t0 = time.time()
    for name, group, overrides, drones in suite:
        if a.drones:
            drones = tuple(n for n in drones if n in a.drones) or ()
        if not drones or not policies:
            continue
        print(f"== {name}: N={list(drones)}, {len(policies)} policies, seeds {a.seeds}", file=sys.stderr, flush=True)
        res = bench.run_suite(drones=drones, policies=policies, seeds=a.seeds, max_cycles=a.max_cycles,
                              env_overrides={**overrides, **overrides_common}, jobs=a.jobs, progress=False)
        for r in res:
            r = {k: v for k, v in r.items() if k not in ("record", "coverage_curve")}
            r["scenario"] = f"{name}, N={r['n_drones']}"
            r["scenario_group"] = group
            runs.append(r)
        # Checkpoint, so an interrupted evaluation keeps its finished scenarios (usable with --merge).
        os.makedirs(a.out, exist_ok=True)
        with open(os.path.join(a.out, "leaderboard.partial.json"), "w") as f:
            json.dump({"policies": labels, "commands": [], "runs": bench.jsonable(runs)}, f)
    commands = []
    path_json = os.path.join(a.out, "leaderboard.json")
    sources = ([path_json] if a.append and os.path.exists(path_json) else []) + list(a.merge)
    source_labels: list[str] = []

    def key(r):
        return (r["policy"], r["scenario"], r["seed"])

    # Later sources replace the same (policy, scenario, seed) runs of earlier ones; the runs of
    # this invocation replace them all.
    merged: list[dict[str, Any]] = []
    for src in sources:
        with open(src) as f:
            old = json.load(f)
        replaced = {key(r) for r in old["runs"]}
        merged = [r for r in merged if key(r) not in replaced] + old["runs"]
        commands = list(dict.fromkeys(commands + old.get("commands", [old.get("command")])))
        source_labels += old.get("policies", [])
    fresh = {key(r) for r in runs}
    runs = [r for r in merged if key(r) not in fresh] + runs
    labels = list(dict.fromkeys(source_labels + labels))
    if sources:
        for lab in {r["policy"] for r in runs}:
            m = re.sub(r"seed\d+", "", lab).strip("_-")
            if lab != m and lab not in ppo_members[m]:
                ppo_members[m].append(lab)
        groups = {f"{b} ({len(ms)} seeds)": sorted(ms) for b, ms in ppo_members.items() if len(ms) >= 2}
    rows = aggregate(runs, groups)
    # Table order: the baselines, then the PPO aggregates, then the single models.
    fixed = [p for p in ("reference", "blind", "frontier", "random", "iid_random") if p in labels]
    order = fixed + list(groups) + [p for p in labels if p not in fixed]
    meta = {
        "command": "; ".join(commands + ["python " + " ".join([os.path.relpath(__file__)] + (argv if argv is not None else sys.argv[1:]))]),
        "commands": commands + ["python " + " ".join([os.path.relpath(__file__)] + (argv if argv is not None else sys.argv[1:]))],
        "policies": labels,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "swarmcover_version": __version__,
        "seeds": a.seeds,
        "raster_cell_m": a.raster_cell or 0.1,
        "max_cycles": a.max_cycles or "scenario default (20000)",
        "wall_time_s": time.time() - t0,
        "suite": [{"name": n, "group": g, "overrides": o, "drones": list(d)} for n, g, o, d in suite],
    }
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "leaderboard.json"), "w") as f:
        json.dump({**meta, "rows": rows, "runs": bench.jsonable(runs)}, f, indent=1)
    md = markdown(rows, order, meta)
    with open(os.path.join(a.out, "leaderboard.md"), "w") as f:
        f.write(md + "\n")
    if a.readme:
        update_readme(a.readme, overall_table(rows, order), os.path.join(a.out, "leaderboard.md"))
    print(md)


START, END = "<!-- metrics-suite:start -->", "<!-- metrics-suite:end -->"


def overall_table(rows: list[dict[str, Any]], order: list[str]) -> str:
    """One row per policy: coverage, AUC, mean quality and stitchable share averaged over the paper
    scenarios and over the unseen scenarios (means of the per-scenario means)."""
    keys = [("coverage %", "coverage", 100.0, ".1f"), ("AUC", "coverage_auc", 1.0, ".3f"), ("mean quality", "mean_quality", 1.0, ".3f"),
            ("stitchable %", "stitchable_fraction", 100.0, ".1f"), ("unsafe steps", "unsafe_steps", 1.0, ".0f")]
    lines = ["| policy | " + " | ".join(f"{h} (paper)" for h, *_ in keys[:2]) + " | " + " | ".join(f"{h} (unseen)" for h, *_ in keys[:2]) + " | "
             + " | ".join(f"{h} (all)" for h, *_ in keys[2:]) + " |"]
    lines.append("|---|" + "---:|" * (2 + 2 + len(keys) - 2))
    pols = sorted({r["policy"] for r in rows}, key=lambda p: order.index(p) if p in order else 99)
    for p in pols:
        rs = [r for r in rows if r["policy"] == p]
        def avg(key, paper=None):
            sel = [r for r in rs if paper is None or r["scenario"].startswith("paper") == paper]
            v = [r["metrics"][key]["mean"] for r in sel if r["metrics"][key]["mean"] is not None]
            return float(np.mean(v)) if v and len(v) == len(sel) else None
        cells = [avg(k, True) for _, k, _, _ in keys[:2]] + [avg(k, False) for _, k, _, _ in keys[:2]] + [avg(k) for _, k, _, _ in keys[2:]]
        specs = [(sc, f) for _, _, sc, f in keys[:2]] * 2 + [(sc, f) for _, _, sc, f in keys[2:]]
        lines.append(f"| {p} | " + " | ".join("–" if c is None else format(c * sc, f) for c, (sc, f) in zip(cells, specs)) + " |")
    return "\n".join(lines)


def update_readme(path: str, table: str, full: str) -> None:
    with open(path) as f:
        text = f.read()
    if START not in text or END not in text:
        raise SystemExit(f"{path} has no {START} … {END} markers")
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    body = f"{START}\n{table}\n\nFull per-scenario tables: [{os.path.relpath(full, os.path.dirname(os.path.abspath(path)))}]({os.path.relpath(full, os.path.dirname(os.path.abspath(path)))}).\n{END}"
    with open(path, "w") as f:
        f.write(head + body + tail)


if __name__ == "__main__":
    main()
