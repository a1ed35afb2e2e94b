"""``swarmcover evaluate`` / ``swarmcover.evaluate``: resumable runs, results that do not depend
on ``--jobs``, usage errors, and a leaderboard that ranks with intervals.

Episodes run on a tiny registered task (a 300-step horizon on a 0.5 m raster), so the suite
stays fast on two cores; the map and paper tasks are exercised by the committed leaderboard.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import swarmcover
from swarmcover import bench, cli, evaluate, tasks
from swarmcover.bench import baselines

ROOT = Path(__file__).resolve().parents[1]
TINY = tasks.Task("tiny-n3", 1, "easy", "a short episode for the tests", n_drones=3, max_cycles=300,
                  overrides={"raster_cell_m": 0.5}, n_test_seeds=4)
TINY2 = tasks.Task("tiny-n2", 1, "easy", "a second short task", n_drones=2, max_cycles=200,
                   overrides={"raster_cell_m": 0.5, "area_width_m": 40.0, "area_height_m": 40.0}, n_test_seeds=3)


@pytest.fixture
def tiny(monkeypatch):
    monkeypatch.setattr(tasks, "_REGISTRY", dict(tasks._REGISTRY))
    tasks.register(TINY)
    tasks.register(TINY2)
    return TINY


def _played(monkeypatch) -> list[str]:
    """Records the key of every episode actually played (serial runs)."""
    played: list[str] = []
    real = evaluate._episode

    def counting(spec):
        played.append(spec[0])
        return real(spec)

    monkeypatch.setattr(evaluate, "_episode", counting)
    return played


def _stable(episodes):
    """Episodes without their wall-clock fields."""
    return [{k: v for k, v in e.items() if k != "wall_time_s"} for e in episodes]


def test_a_second_run_skips_the_finished_episodes(tiny, tmp_path, monkeypatch):
    played = _played(monkeypatch)
    evaluate.run(["tiny-n3"], ["random", "frontier"], seeds=2, out=str(tmp_path), progress=False)
    assert len(played) == 4
    first = evaluate.load_episodes(str(tmp_path))
    evaluate.run(["tiny-n3"], ["random", "frontier"], seeds=3, out=str(tmp_path), progress=False)
    assert played[4:] == ["tiny-n3-v1/random/1000000002", "tiny-n3-v1/frontier/1000000002"]
    again = {e["key"]: e for e in evaluate.load_episodes(str(tmp_path))}
    assert len(again) == 6
    for e in first:  # the stored episodes are kept as they were, wall times included
        assert again[e["key"]] == e
    evaluate.run(["tiny-n3"], ["random", "frontier"], seeds=3, out=str(tmp_path), progress=False)
    assert len(played) == 6


def test_an_interrupted_run_keeps_its_episodes_and_resumes(tiny, tmp_path, monkeypatch):
    real = evaluate._episode

    def failing(spec):
        if spec[4] == TINY.test_seeds[1]:
            raise RuntimeError("simulated crash")
        return real(spec)

    monkeypatch.setattr(evaluate, "_episode", failing)
    with pytest.raises(RuntimeError):
        evaluate.run(["tiny-n3"], ["random"], seeds=3, out=str(tmp_path), progress=False)
    assert [e["seed"] for e in evaluate.load_episodes(str(tmp_path))] == [TINY.test_seeds[0]]
    monkeypatch.setattr(evaluate, "_episode", real)
    played = _played(monkeypatch)
    evaluate.run(["tiny-n3"], ["random"], seeds=3, out=str(tmp_path), progress=False)
    assert played == [f"tiny-n3-v1/random/{s}" for s in TINY.test_seeds[1:3]]
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".tmp")]


def test_results_do_not_depend_on_jobs(tiny, tmp_path):
    docs = {}
    for jobs in (1, 2):
        out = tmp_path / f"j{jobs}"
        doc = evaluate.run(["tiny-n3"], ["random", "frontier"], seeds=2, jobs=jobs, out=str(out), progress=False)
        docs[jobs] = (doc, _stable(evaluate.load_episodes(str(out))))
    assert docs[1][1] == docs[2][1]
    assert json.dumps(docs[1][0], sort_keys=True) == json.dumps(docs[2][0], sort_keys=True)
    assert [e["seed"] for e in docs[1][1]] == list(TINY.test_seeds[:2]) * 2


def test_episodes_carry_metrics_the_score_and_its_factors(tiny, tmp_path):
    evaluate.run(["tiny-n3"], ["frontier"], seeds=2, out=str(tmp_path), progress=False)
    doc = json.loads((tmp_path / evaluate.EPISODES_FILE).read_text())
    e = doc["episodes"][0]
    assert e["task_id"] == "tiny-n3-v1" and e["policy"] == "frontier" and e["seed"] == TINY.test_seeds[0]
    assert e["score"] == swarmcover.score(e["metrics"], task=TINY)  # JSON round trip keeps floats exact
    assert {"coverage", "stitch", "time", "quality", "safety", "unsafe_s"} <= set(e["score"])
    assert "geofence_hits" in e["metrics"] and "coverage_curve" not in e["metrics"]
    assert doc["tasks"]["tiny-n3-v1"]["test_seeds"] == list(TINY.test_seeds)


def test_the_leaderboard_lists_ranks_with_intervals(tiny, tmp_path):
    evaluate.run(["tiny-n3", "tiny-n2"], ["frontier", "iid_random", "random"], seeds=3, out=str(tmp_path), progress=False)
    doc = json.loads((tmp_path / evaluate.LEADERBOARD_JSON).read_text())
    assert set(doc["ranks"]) == {"tiny-n3", "tiny-n2", "overall"}
    assert doc["overall_tasks"] == ["tiny-n3", "tiny-n2"]  # registry order
    for task, rows in doc["ranks"].items():
        assert sorted(r["policy"] for r in rows) == ["frontier", "iid_random", "random"]
        assert [r["rank"] for r in rows] == sorted(r["rank"] for r in rows) and rows[0]["rank"] == 1
        for r in rows:
            assert r["ci_low"] <= r["mean"] <= r["ci_high"] and r["n"] == (6 if task == "overall" else 3)
            above = sum(o["ci_low"] > r["ci_high"] for o in rows)
            assert r["rank"] == 1 + above
    md = (tmp_path / evaluate.LEADERBOARD_MD).read_text()
    assert "## tiny-n3" in md and "## overall" in md and "| rank | policy | score [95 % CI] |" in md
    top = doc["ranks"]["tiny-n3"][0]
    assert f"| {top['rank']} | {top['policy']} | {evaluate._ci(top)} | 3 |" in md
    assert "[" in evaluate._ci(top) and "–" not in md.split("## tiny-n3")[1].split("## ")[0]
    assert "prices as a safety violation" in md


def test_tiny_scores_print_apart_from_zero():
    row = {"mean": 3.1e-9, "ci_low": 1e-9, "ci_high": 4e-9}
    assert evaluate._ci(row) == "3e-09 [1e-09, 4e-09]"
    assert evaluate._ci({"mean": 0.0, "ci_low": 0.0, "ci_high": 0.0}, 3) == "0.000 [0.000, 0.000]"
    assert evaluate._ci({"mean": 0.25, "ci_low": None, "ci_high": None}) == "0.2500"


def test_overall_uses_only_the_tasks_every_policy_ran(tiny, tmp_path):
    evaluate.run(["tiny-n3", "tiny-n2"], ["iid_random"], seeds=2, out=str(tmp_path), progress=False)
    doc = evaluate.run(["tiny-n3"], ["frontier"], seeds=2, out=str(tmp_path), progress=False)
    assert doc["overall_tasks"] == ["tiny-n3"]
    assert {r["n"] for r in doc["ranks"]["overall"]} == {2}


def test_the_cli_runs_reports_and_updates_a_readme(tiny, tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{evaluate.START}\nold\n{evaluate.END}\ntail\n")
    out = str(tmp_path / "res")
    argv = ["evaluate", "--tasks", "tiny-n3", "--policies", "frontier", "iid_random", "--seeds", "2", "--out", out,
            "--no-progress", "--readme", str(readme)]
    assert cli.main(argv) == 0
    text = readme.read_text()
    assert text.startswith("intro\n") and text.endswith("tail\n") and "old" not in text
    assert "| policy | tiny-n3 | overall |" in text and "(1)" in text
    assert cli.main(["evaluate", "--report", "--out", out, "--no-progress"]) == 0
    assert "Generated by `swarmcover evaluate --report" in (tmp_path / "res" / "leaderboard.md").read_text()
    capsys.readouterr()


@pytest.mark.parametrize("argv, message", [
    (["--tasks", "paper-n99"], "unknown task 'paper-n99'"),
    (["--tasks", "paper-n3", "--policies", "nosuch"], "unknown policy 'nosuch'"),
    (["--tasks", "paper-n3", "--policies", "missing/model.zip"], "no such model file"),
    (["--tasks", "paper-n3", "--seeds", "11"], "--seeds must be in 1..10"),
    (["--tasks", "paper-n3", "--seeds", "0"], "--seeds must be in 1..10"),
    (["--tier", "impossible"], "unknown tier 'impossible'"),
    (["--tasks", "paper-n3", "--tier", "easy"], "not allowed with argument"),
    (["--tasks", "paper-n3", "--jobs", "0"], "--jobs must be at least 1"),
    (["--report"], "no episodes to report"),
])
def test_usage_errors_exit_2_with_a_message(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["evaluate", "--out", str(tmp_path), *argv])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / evaluate.EPISODES_FILE).exists()


def test_a_corrupt_results_file_is_a_usage_error(tmp_path, capsys):
    (tmp_path / evaluate.EPISODES_FILE).write_text("{not json")
    with pytest.raises(SystemExit) as e:
        cli.main(["evaluate", "--tasks", "paper-n3", "--out", str(tmp_path)])
    assert e.value.code == 2 and "is not an evaluate results file" in capsys.readouterr().err


def test_the_console_script_prints_no_traceback(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "swarmcover.cli", "evaluate", "--tasks", "nope", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "unknown task 'nope'" in proc.stderr and "Traceback" not in proc.stderr


def test_policies_resolve_to_the_registry_and_saved_models():
    model = ROOT / "baselines" / "models" / "ppo_n3_seed0" / "model.zip"
    resolved = evaluate.resolve_policies(["reference", "frontier", str(model), str(model.parent)])
    assert [label for label, _ in resolved] == ["reference", "frontier", "ppo_n3_seed0"]
    assert isinstance(resolved[2][1], baselines.PPOFactory) and resolved[2][1].path == str(model)
    assert bench.POLICIES["frontier"] is baselines.frontier and bench.POLICIES["iid_random"] is baselines.iid_random


def test_baselines_evaluate_uses_the_package_definitions():
    import importlib.util

    spec = importlib.util.spec_from_file_location("baselines_evaluate", ROOT / "baselines" / "evaluate.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.PPOPolicy is baselines.PPOPolicy and module.FrontierPolicy is baselines.FrontierPolicy
    assert module.ppo_label is baselines.ppo_label and module.iid_random is baselines.iid_random


def test_the_committed_leaderboard_is_the_committed_episodes_reported():
    out = ROOT / "baselines" / "results"
    stored = json.loads((out / evaluate.LEADERBOARD_JSON).read_text())
    fresh = evaluate.report(evaluate.load_episodes(str(out)))
    assert json.loads(json.dumps(bench.jsonable(fresh))) == {k: v for k, v in stored.items() if k != "command"}
