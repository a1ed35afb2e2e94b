"""`swarmcover bench` end to end and the runner's pieces (swarmcover.bench)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from swarmcover import bench, cli

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

SMALL_TOML = """\
[area]
width_m = 40.0
height_m = 30.0

[coverage]
cell_m = 0.2
"""


@pytest.fixture()
def small_config(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL_TOML)
    return str(path)


def _run_cli(argv, capsys):
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def _check_metrics(m, max_cycles):
    assert 0.0 < m["coverage"] <= 1.0
    assert 0.0 <= m["coverage_auc"] <= 1.0
    assert 0.0 <= m["mean_quality"] <= 1.0
    assert 0.0 <= m["stitchable_fraction"] <= 1.0
    assert 0.0 <= m["mean_neighbour_overlap"] <= 1.0
    assert m["min_distance_m"] is None or m["min_distance_m"] >= 0.0
    assert 0 <= m["unsafe_steps"] <= m["steps"] <= max_cycles
    assert m["path_length_m"] > 0.0
    assert m["t_lower_bound_s"] > 0.0
    for k in ("time_to_90_s", "time_to_95_s", "time_to_99_s"):
        assert m[k] is None or 0.0 <= m[k] <= m["sim_time_s"] + 1e-9
    if m["time_to_95_s"] is not None:
        assert m["time_to_90_s"] is not None and m["time_to_90_s"] <= m["time_to_95_s"]


# ----------------------------------------------------------------------------- CLI end to end


def test_cli_bench_end_to_end(tmp_path, small_config, capsys):
    out_dir = tmp_path / "out"
    argv = ["bench", "--drones", "3", "--policy", "random", "--max-cycles", "800", "--config", small_config,
            "--out", str(out_dir), "--no-progress"]
    code, out, err = _run_cli(argv, capsys)
    assert code == 0, err

    # The table: a header with the SPEC §4 columns and one row for the run.
    lines = out.splitlines()
    header = next(line for line in lines if line.startswith("policy"))
    for col in ("cov %", "AUC", "t90 s", "quality", "alt RMSE m", "stitch %", "overlap", "min d m", "unsafe", "min dF m", "p band %",
                "path/drone m", "eff", "recov %", "fallbk", "sim s/wall s"):
        assert col in header
    rows = [line for line in lines if line.startswith("random")]
    assert len(rows) == 1 and rows[0].split()[1] == "3"

    # The JSON: complete, valid, metrics in range, nothing half-written left behind.
    files = sorted(os.listdir(out_dir))
    assert not [f for f in files if f.startswith(".") or f.endswith(".tmp")], files
    doc = json.loads((out_dir / "results.json").read_text())
    assert doc["policies"] == ["random"] and doc["drones"] == [3] and doc["seeds"] == [0]
    assert doc["scenario_config"]["area"]["width_m"] == 40.0
    (run,) = doc["runs"]
    assert run["policy"] == "random" and run["n_drones"] == 3 and run["seed"] == 0
    m = run["metrics"]
    _check_metrics(m, 800)
    assert m["steps"] == 800 and m["sim_time_s"] == pytest.approx(80.0)
    assert run["wall_time_s"] > 0 and run["sim_s_per_wall_s"] == pytest.approx(80.0 / run["wall_time_s"])
    curve = run["coverage_curve"]
    assert len(curve) == 80 and curve[-1] == pytest.approx(m["coverage"], abs=1e-6)
    assert all(a <= b + 1e-9 for a, b in zip(curve, curve[1:]))
    assert "record" not in run
    # The printed row shows the same coverage as the JSON.
    assert rows[0].split()[3] == f"{100 * m['coverage']:.1f}"

    # The figures: valid PNGs; N = 3 gets the trajectory figure, Fig. 6 always, Fig. 7 the middle N (3 here).
    pngs = [f for f in files if f.endswith(".png")]
    assert set(pngs) == {"fig6_coverage.png", "fig4_trajectories_N3_random.png", "fig7_altitude_error_N3_random.png"}
    for f in pngs:
        data = (out_dir / f).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 5000
    assert (out_dir / "table.md").read_text().startswith("| policy |")


def test_cli_deterministic_given_seeds(tmp_path, small_config, capsys):
    docs = []
    for k in range(2):
        out_dir = tmp_path / f"o{k}"
        code, _, err = _run_cli(["bench", "--drones", "3,4", "--policy", "random", "--seeds", "1,2", "--max-cycles",
                                 "200", "--config", small_config, "--out", str(out_dir), "--no-figures",
                                 "--no-progress"], capsys)
        assert code == 0, err
        assert not any(f.endswith(".png") for f in os.listdir(out_dir))
        docs.append(json.loads((out_dir / "results.json").read_text()))
    a, b = ([{k: r[k] for k in ("policy", "n_drones", "seed", "metrics", "coverage_curve")} for r in d["runs"]]
            for d in docs)
    assert [(r["n_drones"], r["seed"]) for r in a] == [(3, 1), (3, 2), (4, 1), (4, 2)]
    assert a == b
    assert a[0]["metrics"] != a[1]["metrics"]  # different seeds, different episodes
    # Several seeds: a summary row per N, the mean over seeds.
    summary = {s["n_drones"]: s for s in docs[0]["summary"]}
    assert summary[3]["seeds"] == [1, 2]
    assert summary[3]["metrics"]["coverage"] == pytest.approx((a[0]["metrics"]["coverage"] + a[1]["metrics"]["coverage"]) / 2)


def test_cli_bad_config_names_field(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[drones]\nz_min_m = 20.0\n")  # above z_max = 15
    code, out, err = _run_cli(["bench", "--drones", "3", "--policy", "random", "--config", str(bad),
                               "--out", str(tmp_path / "o"), "--no-progress"], capsys)
    assert code == 2
    assert "z_min_m" in err and "Traceback" not in err
    assert not (tmp_path / "o" / "results.json").exists()


def test_cli_unknown_config_field(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[area]\nwidht_m = 50.0\n")
    code, _, err = _run_cli(["bench", "--drones", "3", "--policy", "random", "--config", str(bad),
                             "--out", str(tmp_path / "o"), "--no-progress"], capsys)
    assert code == 2 and "widht_m" in err


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["bench", "--policy", "nope"], "unknown policy 'nope'"),
        (["bench", "--seeds", "x"], "--seeds"),
        (["bench", "--drones", "0"], "--drones"),
        (["bench", "--max-cycles", "0"], "--max-cycles"),
        (["bench", "--config", "/nonexistent/file.toml"], "no such file"),
        (["bench", "--set", "nmpc_nope=1", "--policy", "random"], "nmpc_nope"),
    ],
)
def test_cli_bad_arguments_exit_2(argv, needle, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        code = cli.main([*argv, "--out", str(tmp_path / "o")])
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_console_script_installed(tmp_path, small_config):
    exe = shutil.which("swarmcover") or os.path.join(os.path.dirname(sys.executable), "swarmcover")
    if not os.path.exists(exe):
        pytest.skip("console script not installed in this environment")
    res = subprocess.run([exe, "bench", "--drones", "3", "--policy", "random", "--max-cycles", "100", "--config",
                          small_config, "--out", str(tmp_path / "o"), "--no-figures"], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    assert "random" in res.stdout and (tmp_path / "o" / "results.json").exists()
    bad = subprocess.run([exe, "bench", "--set", "z_min_m=99", "--policy", "random", "--out", str(tmp_path / "b")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "z_min_m" in bad.stderr and "Traceback" not in bad.stderr


# ----------------------------------------------------------------------------- pieces


def test_parse_seeds_and_policies():
    assert cli.parse_seeds("3") == [0, 1, 2]
    assert cli.parse_seeds("0,5,7") == [0, 5, 7]
    assert cli.parse_seeds("5,") == [5]
    assert cli.parse_seeds("2:5") == [2, 3, 4]
    assert cli.parse_policies(["random,blind", "reference", "random"]) == ["random", "blind", "reference"]
    assert cli.parse_set(["raster_cell_m=0.2", "bandwidth_field=smooth"]) == {"raster_cell_m": 0.2, "bandwidth_field": "smooth"}


def test_write_json_atomic_keeps_old_file_on_failure(tmp_path):
    path = tmp_path / "r.json"
    bench.write_json_atomic(path, {"a": 1})
    assert json.loads(path.read_text()) == {"a": 1}
    with pytest.raises(ValueError):
        bench.write_json_atomic(path, {"a": float("nan")})  # strict JSON refuses NaN
    with pytest.raises(TypeError):
        bench.write_json_atomic(path, {"a": object()})
    assert json.loads(path.read_text()) == {"a": 1}
    assert os.listdir(tmp_path) == ["r.json"]
    bench.write_json_atomic(path, {"a": [1, 2]})
    assert json.loads(path.read_text()) == {"a": [1, 2]}
    assert os.listdir(tmp_path) == ["r.json"]


def test_write_atomic_cleans_up_when_replace_fails(tmp_path, monkeypatch):
    path = tmp_path / "r.json"
    path.write_text('{"old": true}')

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        bench.write_json_atomic(path, {"new": True})
    assert json.loads(path.read_text()) == {"old": True}
    assert os.listdir(tmp_path) == ["r.json"]


def test_run_episode_record_and_random_policy(small_config):
    kwargs = {"n_drones": 4, "config": small_config, "max_cycles": 250}
    r1 = bench.run_episode(kwargs, "random", 7, record=True)
    r2 = bench.run_episode(kwargs, "random", 7, record=False)
    assert r1["metrics"] == r2["metrics"]
    rec = r1["record"]
    assert rec["positions"].shape == (251, 4, 3)
    assert rec["reference_altitudes_m"].shape == (251, 4)
    assert rec["t_s"][-1] == pytest.approx(25.0)
    assert rec["coverage_curve_full"].shape == (251,)
    assert rec["coverage_curve_full"][-1] == pytest.approx(r1["metrics"]["coverage"], abs=1e-6)
    # The random policy moves the drones and respects the action bounds.
    path = np.abs(np.diff(rec["positions"], axis=0))
    assert path[:, :, :2].sum() > 1.0
    assert path[:, 1:, :2].max() <= 1.0 * 0.1 + 1e-5 and path[:, :, 2].max() <= 0.1 * 0.1 + 1e-5
    assert rec["covered_mask"].max() <= 1.0 and 0 < rec["covered_mask"].mean() <= 1.0
    assert r1["policy_stats"]["redraws"] >= 4
    assert r1["recovery_share"] is None and r1["solver_fallbacks"] is None


def test_make_policy_accepts_callables_and_reports_stats(small_config):
    class Hover:
        def __init__(self, env):
            self.agents = env.possible_agents
            self.calls = 0

        def act(self, observations):
            self.calls += 1
            return {a: np.zeros(3, np.float32) for a in observations}

        @property
        def stats(self):
            return {"recovery_steps": 5, "fallbacks": 2, "calls": self.calls}

    r = bench.run_episode({"n_drones": 3, "config": small_config, "max_cycles": 50}, Hover, 0)
    assert r["policy"] == "Hover"
    assert r["metrics"]["path_length_m"] == 0.0
    assert r["policy_stats"]["calls"] == 50
    assert r["recovery_share"] == pytest.approx(5 / 50) and r["solver_fallbacks"] == 2
    with pytest.raises(ValueError, match="unknown policy"):
        bench.make_policy("nope", None)


def test_format_table_marks_missing_values():
    res = {"policy": "p", "n_drones": 3, "seed": 0, "recovery_share": None, "solver_fallbacks": None,
           "sim_s_per_wall_s": 123.4,
           "metrics": {"coverage": 0.5, "coverage_auc": 0.25, "time_to_90_s": None, "mean_quality": 0.7,
                       "altitude_rmse_m": 0.3, "stitchable_fraction": 1.0, "mean_neighbour_overlap": 0.4,
                       "min_distance_m": 4.5, "unsafe_steps": 0, "path_length_per_drone_m": 10.0, "efficiency": None}}
    text = bench.format_table([res])
    row = text.splitlines()[2].split()
    assert row[:4] == ["p", "3", "0", "50.0"] and row[5] == "–" and row[-1] == "123"
    md = bench.format_table([res], markdown=True).splitlines()
    assert md[0].startswith("| policy | N | seed | cov % |") and len(md) == 3


def test_record_reads_planner_reference_and_recovery_from_stats(small_config, tmp_path):
    """A policy exposing the reference controller's stats keys gets them recorded and drawn."""

    class Eastward:
        def __init__(self, env):
            self.env = env
            self.k = 0

        def act(self, observations):
            self.k += 1
            return {a: np.array([1.0, -0.2, 0.5], np.float32) for a in observations}

        @property
        def stats(self):
            x, y, _ = self.env.engine.states[0]
            return {"steps": self.k, "steps_in_recovery": self.k // 2, "recovery": 40 <= self.k < 80,
                    "fallbacks": 0, "reference_xy": [x + 0.1, y]}

    res = [bench.run_episode({"n_drones": n, "config": small_config, "max_cycles": 120}, Eastward, 0, record=True)
           for n in (3, 6)]
    rec = res[0]["record"]
    assert rec["reference_point"].shape == (121, 2)
    np.testing.assert_allclose(rec["reference_point"][1:, 0], rec["positions"][1:, 0, 0] + 0.1, atol=1e-4)
    assert rec["recovery"].sum() == 40 and rec["recovery"][40] and not rec["recovery"][39]
    assert res[0]["recovery_share"] == pytest.approx(60 / 120) and res[0]["solver_fallbacks"] == 0
    paths = bench.write_figures(res, tmp_path)
    names = sorted(os.path.basename(p) for p in paths)
    assert names == ["fig4_trajectories_N3_Eastward.png", "fig5_trajectories_N6_Eastward.png", "fig6_coverage.png",
                     "fig7_altitude_error_N6_Eastward.png"]
    for p in paths:
        with open(p, "rb") as f:
            assert f.read(8) == PNG_MAGIC


def test_run_suite_parallel_matches_serial(small_config):
    kw = dict(drones=[3, 4], policies=["random"], seeds=[0, 1], config=small_config, max_cycles=150, progress=False,
              record=lambda p, n, s: n == 3 and s == 0)
    serial = bench.run_suite(**kw)
    parallel = bench.run_suite(**kw, jobs=2)
    assert [(r["n_drones"], r["seed"]) for r in parallel] == [(3, 0), (3, 1), (4, 0), (4, 1)]
    for a, b in zip(serial, parallel):
        assert a["metrics"] == b["metrics"] and a["coverage_curve"] == b["coverage_curve"]
        assert ("record" in a) == ("record" in b) == (a["n_drones"] == 3 and a["seed"] == 0)
    np.testing.assert_array_equal(serial[0]["record"]["positions"], parallel[0]["record"]["positions"])


class _CrashAfter:
    """Raises in act() after 20 steps: a policy bug in the middle of a suite."""

    def __init__(self, env, seed=None):
        self.agents = env.possible_agents
        self.k = 0

    def act(self, observations):
        self.k += 1
        if self.k > 20:
            raise RuntimeError("policy blew up")
        return {a: np.zeros(3, np.float32) for a in observations}


def test_cli_failed_run_keeps_finished_runs(tmp_path, small_config, capsys, monkeypatch):
    monkeypatch.setitem(bench.POLICIES, "crashy", _CrashAfter)
    out_dir = tmp_path / "o"
    code, out, err = _run_cli(["bench", "--drones", "3", "--policy", "random,crashy", "--max-cycles", "100", "--config",
                               small_config, "--out", str(out_dir), "--no-progress"], capsys)
    assert code == 1
    assert "policy blew up" in err and "Traceback" not in err and "1 finished run" in err
    doc = json.loads((out_dir / "results.json").read_text())
    assert doc["complete"] is False and [r["policy"] for r in doc["runs"]] == ["random"]
    assert sorted(os.listdir(out_dir)) == ["results.json"]


def test_cli_reference_and_blind_policies(tmp_path, small_config, capsys):
    """The paper's controller through the CLI: its Recovery share and fallback count reach the table and JSON."""
    pytest.importorskip("swarmcover.reference")
    out_dir = tmp_path / "o"
    code, out, err = _run_cli(["bench", "--drones", "3", "--policy", "reference", "--policy", "blind", "--max-cycles",
                               "400", "--config", small_config, "--out", str(out_dir), "--no-progress"], capsys)
    assert code == 0, err
    doc = json.loads((out_dir / "results.json").read_text())
    assert doc["complete"] is True
    runs = {r["policy"]: r for r in doc["runs"]}
    assert set(runs) == {"reference", "blind"}
    for name, r in runs.items():
        _check_metrics(r["metrics"], 400)
        assert 0.0 <= r["recovery_share"] <= 1.0
        assert isinstance(r["solver_fallbacks"], int) and r["solver_fallbacks"] >= 0
        assert r["policy_stats"]["steps"] == r["metrics"]["steps"]
        row = next(line for line in out.splitlines() if line.startswith(name + " "))
        assert row.split()[-4] == str(r["solver_fallbacks"]) and row.split()[-3] == str(r["slack_active"])
        assert r["slack_active"] == r["policy_stats"]["slack_active"]
        assert r["min_follower_distance_m"] is not None and 0.0 < r["p_in_band_fraction"] <= 1.0
    # The reference controller flies a formation: it moves and keeps the footprints overlapping.
    assert runs["reference"]["metrics"]["coverage"] > 0.2
    assert {"fig4_trajectories_N3_reference.png", "fig4_trajectories_N3_blind.png"} <= set(os.listdir(out_dir))


def test_reference_policy_runs_are_deterministic(small_config):
    pytest.importorskip("swarmcover.reference")
    kw = {"n_drones": 4, "config": small_config, "max_cycles": 300}
    a = bench.run_episode(kw, "reference", 3, record=True)
    b = bench.run_episode(kw, "reference", 3, record=True)
    assert a["metrics"] == b["metrics"]
    np.testing.assert_array_equal(a["record"]["positions"], b["record"]["positions"])
    ref = a["record"]["reference_point"]
    assert ref is not None and ref.shape == (301, 2)
    # Algorithm 1: X̄ = X_1 + (d_x, d_y) with |d| ≤ d_max = 0.1 m per axis, X_1 the leader before the step.
    lead = a["record"]["positions"][:, 0, :2]
    assert np.abs(ref[1:] - lead[:-1]).max() <= 0.1 + 1e-4
