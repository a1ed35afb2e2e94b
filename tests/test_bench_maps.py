"""`swarmcover bench --scenario NAME`: a shipped map as the base config (``--config`` and
``--set`` over it), the planner note, the map in the figures."""

from __future__ import annotations

import json

import numpy as np
import pytest

from swarmcover import bench, cli, scenarios

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _run(argv, capsys):
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_bench_on_campus_runs_the_map_and_draws_it(tmp_path, capsys):
    out_dir = tmp_path / "o"
    code, out, err = _run(["bench", "--scenario", "campus", "--drones", "3", "--max-cycles", "200",
                           "--set", "raster_cell_m=0.5", "--no-progress", "--out", str(out_dir)], capsys)
    assert code == 0, err
    assert cli.MAP_NOTE in err
    doc = json.loads((out_dir / "results.json").read_text())
    assert doc["scenario"] == "campus" and doc["complete"] is True
    # The scenario is the base: its area and zones are in the resolved config, --set over it.
    cfg = doc["scenario_config"]
    assert cfg["area"]["width_m"] == 150.0 and len(cfg["no_fly"]) == 5
    assert cfg["coverage"]["cell_m"] == 0.5
    (run,) = doc["runs"]
    assert run["area_m"] == [150.0, 120.0] and run["max_cycles"] == 200
    assert run["metrics"]["coverable_area_m2"] == pytest.approx(150 * 120 - 15 * 20 - 12 * 12)
    assert "geofence_hits" in run["metrics"]
    for name in ("fig4_trajectories_N3_reference.png", "fig6_coverage.png"):
        assert (out_dir / name).read_bytes()[:8] == PNG_MAGIC


def test_config_file_applies_over_the_scenario(tmp_path, capsys):
    over = tmp_path / "over.toml"
    over.write_text("[reward]\nw_geofence = 0.25\n")
    code, _, err = _run(["bench", "--scenario", "l_field", "--config", str(over), "--drones", "3", "--policy", "random",
                         "--max-cycles", "50", "--set", "raster_cell_m=0.5", "--no-figures", "--no-progress",
                         "--out", str(tmp_path / "o")], capsys)
    assert code == 0, err
    assert cli.MAP_NOTE not in err  # no reference controller in this run
    cfg = json.loads((tmp_path / "o" / "results.json").read_text())["scenario_config"]
    assert cfg["area"]["kind"] == "polygon" and cfg["reward"]["w_geofence"] == 0.25


@pytest.mark.parametrize("argv,needle", [
    (["--scenario", "atlantis"], "unknown --scenario 'atlantis'"),
    (["--set", "scenario=campus"], "--scenario"),
])
def test_bad_scenario_arguments_are_usage_errors(argv, needle, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["bench", *argv, "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    assert needle in capsys.readouterr().err


def test_paper_scenario_is_the_default_config(tmp_path, capsys):
    """--scenario paper resolves to exactly the config without it."""
    docs = []
    for extra in ([], ["--scenario", "paper"]):
        d = tmp_path / f"o{len(docs)}"
        code, _, err = _run(["bench", *extra, "--drones", "3", "--policy", "random", "--max-cycles", "20",
                             "--no-figures", "--no-progress", "--out", str(d)], capsys)
        assert code == 0 and cli.MAP_NOTE not in err
        docs.append(json.loads((d / "results.json").read_text()))
    assert docs[0]["scenario_config"] == docs[1]["scenario_config"]
    assert docs[0]["runs"][0]["metrics"] == docs[1]["runs"][0]["metrics"]


def test_figures_draw_outline_holes_and_zones(tmp_path):
    """plot_trajectories on the lake and campus maps adds the map's patches to both panels."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    for name in ("lake", "campus"):
        res = bench.run_episode({"scenario": name, "n_drones": 3, "max_cycles": 30, "raster_cell_m": 0.5}, "random", 0,
                                record=True)
        geo = res["record"]["map"]
        fig, ax = plt.subplots()
        bench.draw_map(ax, geo)
        n_patches = len(ax.patches)
        plt.close(fig)
        assert n_patches == 1 + len(geo["holes"]) + len(geo["zones"]), name
        assert bench.plot_trajectories(res, tmp_path / f"{name}.png")
        assert (tmp_path / f"{name}.png").read_bytes()[:8] == PNG_MAGIC
    # Buildings are shaded by height: the 8 m library lighter than the 14 m labs.
    fig, ax = plt.subplots()
    bench.draw_map(ax, geo)
    by_height = {z["height_m"]: p for z, p in zip(geo["zones"], ax.patches[1:])}
    plt.close(fig)
    assert np.mean(by_height[8.0].get_facecolor()[:3]) > np.mean(by_height[14.0].get_facecolor()[:3])


def test_the_plain_rectangle_draws_no_map():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    bench.draw_map(ax, {"outline": [[0, 0], [1, 0], [1, 1]], "holes": [], "zones": [], "plain": True})
    assert not ax.patches
    plt.close(fig)
    assert set(scenarios.names()) >= {"paper", "campus", "lake", "l_field", "corridor", "procedural"}


def test_render_scenarios_script_draws_a_png(tmp_path):
    """scripts/render_scenarios.py (the README's pictures) runs on a short flight."""
    import importlib.util
    import os

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    spec = importlib.util.spec_from_file_location("render_scenarios", os.path.join(root, "scripts", "render_scenarios.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["lake", "campus", "--steps", "20", "--drones", "3", "--out", str(tmp_path)]) == 0
    for name in ("lake", "campus"):
        assert (tmp_path / f"{name}.png").read_bytes()[:8] == PNG_MAGIC
