"""The reference controller's planner on maps: no-cover errors, the tour stats, bench figures on
every shipped map."""

from __future__ import annotations

import json

import numpy as np
import pytest

import swarmcover
from swarmcover import cli, scenarios
from swarmcover._engine import ReferenceController, World
from swarmcover.config import resolve_config


def _narrow_map() -> str:
    # 4 m of free space beside a zone: half a footprint at z_min (3.46 m) does not fit.
    return resolve_config({"n_drones": 1, "area": {"width_m": 60.0, "height_m": 40.0},
                           "drones": {"start_xy_m": [2.0, 38.0]},
                           "no_fly": [{"polygon": [[4, 0], [60, 0], [60, 40], [4, 40]]}]})


def test_a_map_without_cover_raises_plan_error_when_the_controller_is_built():
    world = World(_narrow_map())
    with pytest.raises(swarmcover.PlanError) as e:
        ReferenceController(world)
    assert e.value.kind == "plan" and "no cover" in str(e.value)
    assert isinstance(e.value, swarmcover.ControlError)
    world.reset(0)  # the world is unaffected
    assert world.step([[0.0, 0.0, 0.0]])[2] is False


def test_a_huge_rectangle_builds_and_steps_without_a_grid_sized_from_the_area():
    # The rectangle's planner stores only what was explored (exact slabs), so a 1e5 m square
    # that the engine accepts (coarse cells) needs no allocation sized from its extent.
    cfg = resolve_config({"n_drones": 1, "area": {"width_m": 1.0e5, "height_m": 1.0e5},
                          "coverage": {"cell_m": 100.0, "map_cell_m": 100.0}, "bandwidth": {"cell_m": 1000.0},
                          "observation": {"frontier_cell_m": 100.0}})
    world = World(cfg)
    ctl = ReferenceController(world)
    world.reset(0)
    for _ in range(3):
        a = np.asarray(ctl.act(world))
        assert np.isfinite(a).all()
        world.step(a.tolist())


def test_the_tour_is_in_the_stats_and_zero_on_the_paper():
    world = World(resolve_config(scenario="corridor", n_drones=3))
    ctl = ReferenceController(world)
    world.reset(0)
    for _ in range(50):
        ctl.step(world)
    s = ctl.stats()
    assert s["plan_cells"] > 1 and s["plan_cells_unreachable"] == 0 and s["cleanup_goals"] == 0
    paper = World(resolve_config(n_drones=3))
    c = ReferenceController(paper)
    paper.reset(0)
    c.step(paper)
    assert c.stats()["plan_cells"] == 0 and c.stats()["transit_steps"] == 0


@pytest.mark.parametrize("name", scenarios.names())
def test_bench_runs_and_draws_every_shipped_map(name, tmp_path, capsys):
    out = tmp_path / name
    cycles = 3010 if "failures" in scenarios.load(name) else 150  # the failure at 300 s inside the mission
    drones = str(scenarios.load(name)["n_drones"]) if "battery" in scenarios.load(name) else "3"  # its 6 spares need 12
    code = cli.main(["bench", "--scenario", name, "--drones", drones, "--max-cycles", str(cycles),
                     "--set", "raster_cell_m=0.5", "--no-progress", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 0, err
    doc = json.loads((out / "results.json").read_text())
    assert doc["complete"] is True and doc["scenario"] == name
    assert (out / f"fig4_trajectories_N{drones}_reference.png").stat().st_size > 10_000
    assert (out / "fig6_coverage.png").stat().st_size > 10_000
