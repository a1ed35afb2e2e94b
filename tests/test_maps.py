"""Maps end to end (issue 8): PettingZoo API and seed tests on maps, the geofence against
no-fly zones, buildings and polygon outlines, coverage of the coverable area only, procedural
layouts, the observation layout, the vector env on maps, bad maps and the render.

Geometry is checked independently of the engine: an even–odd point-in-polygon test and the
shoelace formula written here (shapely, when installed, cross-checks the areas)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

from swarmcover import ConfigError, scenarios, vector
from swarmcover.coverage_v0 import CoverageEnv, env as aec_env, parallel_env

from lockstep import assert_lockstep

FAST = dict(raster_cell_m=0.5)

# ----- independent geometry -----


def inside(poly, x: float, y: float) -> bool:
    """Even–odd point-in-polygon (ray to +x)."""
    hit = False
    pts = list(poly)
    for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1]):
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) / (y1 - y0) * (x1 - x0):
            hit = not hit
    return hit


def inside_grid(poly, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """:func:`inside` for arrays of points."""
    hit = np.zeros(xs.shape, dtype=bool)
    pts = list(poly)
    for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1]):
        if y0 == y1:
            continue
        hit ^= ((y0 > ys) != (y1 > ys)) & (xs < x0 + (ys - y0) / (y1 - y0) * (x1 - x0))
    return hit


def on_edge(poly, xs: np.ndarray, ys: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    """Points within ``eps`` of an edge of ``poly`` (where containment is a matter of rounding)."""
    near = np.zeros(xs.shape, dtype=bool)
    pts = np.asarray(poly, dtype=np.float64)
    for a, b in zip(pts, np.roll(pts, -1, axis=0)):
        d = b - a
        t = np.clip(((xs - a[0]) * d[0] + (ys - a[1]) * d[1]) / float(d @ d), 0.0, 1.0)
        near |= np.hypot(xs - a[0] - t * d[0], ys - a[1] - t * d[1]) < eps
    return near


def shoelace(poly) -> float:
    p = np.asarray(poly, dtype=np.float64)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def free(geometry: dict, x: float, y: float, z: float) -> bool:
    """Whether a drone at (x, y, z) is in the free space: in the outline, over no zone that
    blocks its altitude (a building blocks below its height, a no-fly zone everywhere)."""
    if not inside(geometry["outline"], x, y):
        return False
    return not any(z < float(zn["height_m"]) and inside(zn["polygon"], x, y) for zn in geometry["zones"])


def expected_coverable_area(geometry: dict) -> float:
    """Outline − holes (nested holes alternate) − no-fly zones, for maps whose holes nest and
    whose zones are disjoint and inside the outline (all shipped and procedural maps)."""
    area = shoelace(geometry["outline"])
    for h in geometry["holes"]:
        depth = sum(inside(o, *h[0]) for o in geometry["holes"] if o is not h)
        area += shoelace(h) * (1 if depth % 2 else -1)
    area -= sum(shoelace(z["polygon"]) for z in geometry["zones"] if np.isinf(float(z["height_m"])))
    return area


def shapely_area(geometry: dict) -> float | None:
    try:
        from shapely.geometry import Polygon
    except ImportError:
        return None
    cover = Polygon(geometry["outline"])
    water = Polygon()
    for h in geometry["holes"]:
        water = water.symmetric_difference(Polygon(h))
    cover = cover.difference(water)
    for z in geometry["zones"]:
        if np.isinf(float(z["height_m"])):
            cover = cover.difference(Polygon(z["polygon"]))
    return float(cover.area)


# ----- scripted driving -----


def toward(env: CoverageEnv, targets, gain: float = 1.0) -> dict:
    """Actions driving drone k toward targets[k] = (x, y, z), saturated at the bounds."""
    pos = env.positions()
    acts = {}
    for k, a in enumerate(env.agents):
        d = (np.asarray(targets[k], dtype=np.float64) - pos[k]) * gain
        d[2] *= 10.0  # climb rate is 0.1 m/s: saturate early
        acts[a] = np.clip(d, -1.0, 1.0).astype(np.float32)
    return acts


def drive(env: CoverageEnv, targets, steps: int, check_free: bool = True):
    """Steps toward ``targets``; asserts every position stays free; returns (hits per step,
    rewards per step, last infos)."""
    hits, rewards, infos = [], [], None
    for _ in range(steps):
        if not env.agents:
            break
        _, r, _, _, infos = env.step(toward(env, targets))
        a0 = env.possible_agents[0]
        hits.append(int(infos[a0]["geofence_hits"]))
        rewards.append(float(r[a0]))
        if check_free:
            geo = env.map_geometry()
            for k, (x, y, z) in enumerate(env.positions()):
                assert free(geo, x, y, z), f"drone {k} at ({x:.3f}, {y:.3f}, {z:.3f}) is in a keep-out zone"
    return hits, rewards, infos


def box(x0, y0, x1, y1):
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


# ----- PettingZoo API on maps -----


@pytest.mark.parametrize("scenario", ["campus", "procedural", "l_field", "lake"])
def test_parallel_api_test_on_maps(scenario):
    parallel_api_test(parallel_env(scenario=scenario, n_drones=3, max_cycles=60, **FAST), num_cycles=60)


@pytest.mark.parametrize("scenario", ["campus", "procedural"])
def test_aec_api_test_on_maps(scenario):
    api_test(aec_env(scenario=scenario, n_drones=3, max_cycles=40, **FAST), num_cycles=40)


@pytest.mark.parametrize("scenario", ["campus", "procedural"])
def test_parallel_seed_test_on_maps(scenario):
    parallel_seed_test(lambda: parallel_env(scenario=scenario, n_drones=3, max_cycles=50, **FAST))


# ----- the geofence -----


def test_l_field_outline_stops_drones_at_the_inner_corner():
    env = parallel_env(scenario="l_field", n_drones=3, max_cycles=5000, **FAST)
    env.reset(seed=0)
    # East along the top arm (x ≤ 60 there), then south-west into the bottom-left corner and
    # past the western border.
    hits, _, _ = drive(env, [(90.0, 90.0, 6.0)] * 3, 1000)
    assert all(p[0] < 60.0 for p in env.positions()), env.positions()
    assert max(p[0] for p in env.positions()) > 59.0  # they did reach the inner edge
    hits2, _, _ = drive(env, [(-10.0, -10.0, 6.0)] * 3, 1600)
    assert all(p[0] > 0.0 and p[1] > 0.0 for p in env.positions())
    total = sum(hits) + sum(hits2)
    assert sum(hits) > 0 and sum(hits2) > 0
    assert env.metrics()["geofence_hits"] == total


def _zone_env(height_m, **kw):
    """100 × 100 m with one zone x ∈ [30, 50], y ∈ [60, 100] east of the start (4, 96)."""
    cfg = {"no_fly": [{"polygon": box(30, 60, 50, 100), "height_m": height_m}]}
    return parallel_env(config=cfg, n_drones=1, max_cycles=5000, **FAST, **kw)


@pytest.mark.parametrize("height_m", [float("inf"), "inf", 12.0])
def test_zone_taller_than_the_drone_stops_it(height_m):
    env = _zone_env(height_m)
    env.reset(seed=1)
    hits, _, infos = drive(env, [(80.0, 96.0, 10.0)], 600)
    x, _, z = env.positions()[0]
    assert 29.0 < x < 30.0 and z < 12.0
    assert sum(hits) > 100  # it pushed against the wall for hundreds of steps
    assert infos["drone_0"]["geofence_hits"] == 1
    assert env.metrics()["geofence_hits"] == sum(hits)


def test_building_lower_than_the_drone_is_overflown_and_its_roof_is_a_floor():
    env = _zone_env(8.0)
    env.reset(seed=1)
    # At 6 m the 8 m building stops the drone.
    hits_low, _, _ = drive(env, [(80.0, 96.0, 6.0)], 500)
    assert env.positions()[0][0] < 30.0 and sum(hits_low) > 0
    # Climb to 10 m, then it passes over the roof to the far side.
    drive(env, [(25.0, 96.0, 10.0)], 450)
    assert env.positions()[0][2] > 9.9
    hits_high, _, _ = drive(env, [(40.0, 96.0, 10.0)], 400)
    assert sum(hits_high) == 0 and env.positions()[0][0] > 39.0
    # Over the roof it cannot descend below 8 m: the floor holds it, a geofence hit per step.
    hits_down, _, _ = drive(env, [(40.0, 96.0, 6.0)], 400)
    assert env.positions()[0][2] >= 8.0
    assert sum(hits_down) > 0


def test_no_fly_zone_blocks_even_at_z_max():
    env = _zone_env(float("inf"))
    env.reset(seed=2)
    drive(env, [(20.0, 96.0, 15.0)], 1000)
    assert env.positions()[0][2] == pytest.approx(15.0, abs=1e-3)
    hits, _, _ = drive(env, [(80.0, 96.0, 15.0)], 300)
    assert env.positions()[0][0] < 30.0 and sum(hits) > 0


def test_geofence_reward_penalty_is_w_geofence_per_hit():
    """Same seed, same actions, two weights: the rewards differ by exactly w·hits per step."""
    runs = []
    for w in (0.0, 0.5):
        env = _zone_env(float("inf"), reward_w_geofence=w)
        env.reset(seed=3)
        hits, rewards, _ = drive(env, [(80.0, 96.0, 6.0)], 500, check_free=False)
        runs.append((hits, rewards, env.metrics()["geofence_hits"]))
    (h0, r0, m0), (h1, r1, m1) = runs
    assert h0 == h1 and m0 == m1 == sum(h0) and sum(h0) > 100
    np.testing.assert_allclose(np.subtract(r0, r1), 0.5 * np.asarray(h0), rtol=0, atol=1e-6)


def test_campus_buildings_and_substation_never_entered():
    env = parallel_env(scenario="campus", n_drones=4, max_cycles=3000, **FAST)
    env.reset(seed=0)
    # Sweep at the lowest altitude straight through the labs, library and tower, then the
    # substation corner.
    targets = [(140.0, 16.0, 6.0), (120.0, 40.0, 6.0), (60.0, 80.0, 6.0), (38.0, 35.0, 6.0)]
    hits, _, _ = drive(env, targets, 2500)
    assert sum(hits) > 0
    assert env.metrics()["geofence_hits"] == sum(hits)


@pytest.mark.parametrize("scenario,seed", [("campus", 0), ("corridor", 1), ("procedural", 2), ("procedural", 3),
                                           ("l_field", 4), ("lake", 5)])
def test_random_flight_never_enters_a_keep_out_zone(scenario, seed):
    """Headings held for 2–5 s at full speed, climbing and sinking: every step's positions are in
    the free space of that step's altitude, and the hits add up."""
    env = parallel_env(scenario=scenario, n_drones=6, max_cycles=1500, **FAST)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    geo, total = env.map_geometry(), 0
    acts, change_at = {}, 0
    for t in range(1500):
        if not env.agents:
            break
        if t == change_at:  # a new heading for every drone, held 2–5 s
            acts = {a: rng.choice([-1.0, 1.0], 3).astype(np.float32) for a in env.agents}
            change_at = t + int(rng.integers(20, 50))
        _, _, _, _, infos = env.step(acts)
        total += infos["drone_0"]["geofence_hits"]
        for k, (x, y, z) in enumerate(env.positions()):
            assert free(geo, x, y, z), f"step {t}: drone {k} at ({x:.4f}, {y:.4f}, {z:.3f})"
    assert total > 0 and env.metrics()["geofence_hits"] == total


# ----- coverage of the coverable area -----

KNOWN_AREAS = {
    "paper": 100.0 * 100.0,
    "l_field": 120.0 * 40.0 + 60.0 * 60.0,
    # 18 m tower ≥ z_max becomes no-fly (15 × 20), the substation (12 × 12); roofs count.
    "campus": 150.0 * 120.0 - 15.0 * 20.0 - 12.0 * 12.0,
    "corridor": 160.0 * 60.0 - 3.0 * (42.0 + 10.0 + 44.0 + 8.0),
}


def _drones(scenario, n):
    """``n`` drones, or the scenario's own count when its spares need more (``battery``)."""
    spares = scenarios.load(scenario).get("battery", {}).get("spares", 0)
    return n if n > spares else scenarios.load(scenario)["n_drones"]


@pytest.mark.parametrize("scenario", scenarios.names())
def test_coverable_area_is_exact(scenario):
    env = parallel_env(scenario=scenario, n_drones=_drones(scenario, 3), **FAST)
    env.reset(seed=5)
    geo = env.map_geometry()
    got = env.metrics()["coverable_area_m2"]
    assert got == pytest.approx(expected_coverable_area(geo), rel=1e-9)
    if scenario in KNOWN_AREAS:
        assert got == pytest.approx(KNOWN_AREAS[scenario], rel=1e-9)
    other = shapely_area(geo)
    if other is not None:
        assert got == pytest.approx(other, rel=1e-9)


def test_lake_island_counts_and_water_does_not():
    """One drone flies over the lake through the island: no covered raster cell has its centre
    in the water; cells on the island are covered; coverage never exceeds 1."""
    env = parallel_env(scenario="lake", n_drones=1, max_cycles=4000, **FAST)
    env.reset(seed=0)
    drive(env, [(64.0, 60.0, 6.0)], 1800)
    drive(env, [(90.0, 60.0, 6.0)], 400)
    geo = env.map_geometry()
    lake, island = geo["holes"]
    best = np.asarray(env.engine.best_quality())  # NaN: not coverable
    h = 0.5
    X, Y = np.meshgrid((np.arange(best.shape[1]) + 0.5) * h, (np.arange(best.shape[0]) + 0.5) * h)
    water = inside_grid(lake, X, Y) & ~inside_grid(island, X, Y)
    # Cells whose centre lies exactly on a shore go either way; every other cell is coverable
    # exactly when its centre is off the water, and no water cell was covered.
    clear = ~(on_edge(lake, X, Y) | on_edge(island, X, Y))
    assert np.array_equal(np.isnan(best)[clear], water[clear])
    assert not np.any((best > 0) & water & clear)
    assert np.count_nonzero((best > 0) & inside_grid(island, X, Y)) > 100
    ys, xs = np.nonzero(best > 0)
    m = env.metrics()
    assert 0.0 < m["coverage"] <= 1.0
    # The covered fraction is the covered cells' area over the coverable area (to the raster's
    # resolution).
    assert m["coverage"] == pytest.approx(len(xs) * h * h / m["coverable_area_m2"], rel=0.02)


def test_coverage_of_a_small_map_reaches_at_most_one():
    """A 20 × 20 m square with a no-fly corner, swept by 4 drones at 15 m: coverage ends in
    (0.99, 1] and never above 1 on the way."""
    cfg = {"area": {"width_m": 20.0, "height_m": 20.0}, "no_fly": [{"polygon": box(14, 0, 20, 6)}],
           "drones": {"start_spacing_m": 3.0, "start_margin_m": 2.0}}
    env = parallel_env(config=cfg, n_drones=4, max_cycles=3000, **FAST)
    env.reset(seed=0)
    covs = []
    for target in [(6, 6), (6, 16), (16, 16), (10, 10), (3, 3)]:
        for _ in range(250):
            if not env.agents:
                break
            _, _, _, _, infos = env.step(toward(env, [(*target, 15.0)] * 4))
            covs.append(infos["drone_0"]["coverage"])
    assert max(covs) <= 1.0 and max(covs) >= 0.99


# ----- procedural maps -----

PROBE = (
    "import json, sys; from swarmcover.coverage_v0 import parallel_env; "
    "e = parallel_env(scenario='procedural', n_drones=3, raster_cell_m=0.5); "
    "e.reset(seed=int(sys.argv[1])); print(json.dumps(e.map_geometry(), default=str))"
)


def _geometry(seed: int) -> dict:
    env = parallel_env(scenario="procedural", n_drones=3, **FAST)
    env.reset(seed=seed)
    return json.loads(json.dumps(env.map_geometry(), default=str))


def test_procedural_layout_depends_on_the_seed_only():
    a, b, c = _geometry(11), _geometry(11), _geometry(12)
    assert a == b and a != c
    assert len(a["zones"]) == 6
    # Across processes.
    out = subprocess.run([sys.executable, "-c", PROBE, "11"], capture_output=True, text=True, check=True).stdout
    assert json.loads(out) == a


@pytest.mark.parametrize("seed", range(5))
def test_procedural_start_is_free_and_every_zone_placed(seed):
    env = parallel_env(scenario="procedural", n_drones=6, **FAST)
    env.reset(seed=seed)
    geo = env.map_geometry()
    for k, (x, y, z) in enumerate(env.positions()):
        assert free(geo, x, y, z), f"seed {seed}: drone {k} starts in a zone"
    count = scenarios.load("procedural")["no_fly_random"]["count"]
    assert env.metrics()["zones_placed"] == count == len(geo["zones"])
    # Zones lie inside the outline (every vertex) and are pairwise disjoint (no vertex inside another).
    polys = [z["polygon"] for z in geo["zones"]]
    for i, p in enumerate(polys):
        assert all(inside(geo["outline"], *v) for v in p)
        for q in polys[:i]:
            assert not any(inside(q, *v) for v in p) and not any(inside(p, *v) for v in q)


def test_unseeded_procedural_resets_draw_new_layouts():
    env = parallel_env(scenario="procedural", n_drones=3, **FAST)
    env.reset(seed=0)
    first = json.dumps(env.map_geometry(), default=str)
    env.reset()
    assert json.dumps(env.map_geometry(), default=str) != first


# ----- observation layout -----


def _check_layout(env: CoverageEnv):
    layout = env.observation_layout()
    names = [b[0] for b in layout]
    assert len(set(names)) == len(names)
    assert layout[0][1] == 0
    for (_, _, stop, _), (_, start, _, _) in zip(layout, layout[1:]):
        assert stop == start
    assert layout[-1][2] == env.engine.obs_dim == env.observation_space("drone_0").shape[0]
    assert all(desc for *_, desc in layout)
    return layout


def test_paper_layout_is_todays_163_values():
    env = parallel_env(n_drones=3)
    layout = _check_layout(env)
    assert env.engine.obs_dim == 163
    # Today's layout, block by block (the learned baselines and evaluate.py read these offsets).
    assert [b[:3] for b in layout] == [
        ("position", 0, 2), ("altitude", 2, 3), ("role", 3, 4), ("velocity", 4, 7), ("bandwidth", 7, 8),
        ("reference_altitude", 8, 9), ("altitude_error", 9, 10), ("footprint", 10, 11), ("overlap", 11, 12),
        ("neighbours", 12, 36), ("progress", 36, 38), ("frontier", 38, 42), ("patch", 42, 163),
    ]
    assert "keep_out" not in [b[0] for b in layout]


def _has_map(name):
    """Whether scenario ``name`` sets a map (an outline, zones) rather than the paper's rectangle."""
    return bool({"area", "no_fly", "no_fly_random"} & set(scenarios.load(name)))


@pytest.mark.parametrize("scenario", [s for s in scenarios.names() if _has_map(s)])
def test_map_layouts_end_with_keep_out_blocks(scenario):
    env = parallel_env(scenario=scenario, n_drones=3, **FAST)
    layout = _check_layout(env)
    p = env.config["observation"]["patch_cells"]
    assert [(b[0], b[2] - b[1]) for b in layout[-2:]] == [("keep_out", 3), ("keep_out_patch", p * p)]
    assert env.engine.obs_dim == 163 + 3 + p * p
    # The paper's blocks come first, unchanged: the keep-out blocks are appended.
    paper = parallel_env(n_drones=3).observation_layout()
    assert [b[:3] for b in layout[:-2]] == [b[:3] for b in paper]


def test_observation_keep_out_forces_the_blocks():
    on = parallel_env(n_drones=3, observation_keep_out=True)
    assert [b[0] for b in on.observation_layout()][-2:] == ["keep_out", "keep_out_patch"]
    off = parallel_env(scenario="campus", n_drones=3, observation_keep_out=False, **FAST)
    assert "keep_out" not in [b[0] for b in off.observation_layout()]
    assert off.engine.obs_dim == 163


def _cycles(scenario: str, cycles: int) -> int:
    """``cycles``, or enough for the scenario's scheduled failures to fall inside the mission
    (a failure time beyond it is a ConfigError)."""
    times = [e["time_s"] for e in scenarios.load(scenario).get("failures", {}).get("schedule", [])]
    return max([cycles] + [int(t / 0.1) + 1 for t in times])


@pytest.mark.parametrize("scenario", scenarios.names())
def test_observations_stay_in_the_unit_box_on_every_map(scenario):
    env = parallel_env(scenario=scenario, n_drones=_drones(scenario, 4), max_cycles=_cycles(scenario, 300), **FAST)
    obs, _ = env.reset(seed=4)
    rng = np.random.default_rng(4)
    while env.agents:
        for o in obs.values():
            assert o.dtype == np.float32 and np.all(np.abs(o) <= 1.0), scenario
        obs, *_ = env.step({a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents})


def test_keep_out_block_points_at_a_zone_in_reach():
    """Next to a wall east of it, the keep-out direction points east and the distance is small;
    the keep-out patch marks cells east of the drone."""
    env = _zone_env(float("inf"))
    env.reset(seed=0)
    drive(env, [(80.0, 96.0, 6.0)], 600)
    obs, *_ = env.step({"drone_0": np.zeros(3, np.float32)})
    blocks = {name: (a, b) for name, a, b, _ in env.observation_layout()}
    a, b = blocks["keep_out"]
    ux, uy, d = obs["drone_0"][a:b]
    assert ux > 0.99 and d < 0.01
    a, b = blocks["keep_out_patch"]
    p = env.config["observation"]["patch_cells"]
    patch = obs["drone_0"][a:b].reshape(p, p)
    assert patch[p // 2, -1] == 1.0 and patch[p // 2, 0] == 0.0


# ----- vector envs on maps -----


def test_batch_on_procedural_is_lock_step_with_single_envs():
    m, seed, kw = 3, 40, dict(scenario="procedural", n_drones=3, max_cycles=25, **FAST)
    batch = vector.BatchCoverageEnv(num_envs=m, **kw)
    singles = [CoverageEnv(**kw) for _ in range(m)]
    rng = np.random.default_rng(1)
    areas = set()

    def same_layout(t, e, env, *_):
        # The same layout: its no-fly zones fix the coverable area (the batch has no
        # map_geometry; its metrics carry the area).
        assert batch.metrics(e)["coverable_area_m2"] == env.metrics()["coverable_area_m2"]
        areas.add(env.metrics()["coverable_area_m2"])

    # 60 steps: two auto-resets per env, new layouts drawn in both.
    assert_lockstep(batch, singles, seed, 60, lambda t: rng.uniform(-1.2, 1.2, (m, 3, 3)).astype(np.float32), same_layout)
    assert len(areas) > 3  # the layouts differ between envs and episodes


# ----- bad maps -----


def _poly_area(outline, **extra):
    return {"area": {"kind": "polygon", "outline": outline, **extra}}


BAD_MAPS = [
    ("self-intersecting outline", _poly_area([[0, 0], [100, 100], [100, 0], [0, 100]]), "area.outline"),
    ("two vertices", _poly_area([[0, 0], [100, 100]]), "area.outline"),
    # NaN is caught in Python before the engine, with the exact coordinate named.
    ("NaN vertex", _poly_area([[0, 0], [100, 0], [float("nan"), 100]]), "area.outline[2][0]"),
    ("zero area", _poly_area([[0, 0], [50, 50], [100, 100]]), "area.outline"),
    ("hole outside", {"area": {"holes": [box(120, 10, 130, 20)]}}, "area.holes[0]"),
    ("crossing holes", {"area": {"holes": [box(20, 20, 50, 50), box(40, 40, 70, 70)]}}, "area.holes[1]"),
    ("zone outside", {"no_fly": [{"polygon": box(200, 200, 220, 220)}]}, "no_fly[0].polygon"),
    ("overlapping zones", {"no_fly": [{"polygon": box(20, 20, 50, 50)}, {"polygon": box(40, 40, 70, 70)}]},
     "no_fly[1].polygon"),
    ("zone over the start", {"no_fly": [{"polygon": box(0, 80, 20, 100)}]}, "no_fly[0].polygon"),
    ("zone covering everything", {"no_fly": [{"polygon": box(0, 0, 100, 100)}]}, "no_fly[0].polygon"),
    ("disconnected free space", {"no_fly": [{"polygon": box(48, 0, 52, 100)}]}, "no_fly"),
    ("negative building", {"no_fly": [{"polygon": box(40, 40, 60, 60), "height_m": -3.0}]}, "no_fly[0].height_m"),
    ("impossible generator", {"no_fly_random": {"count": 10, "size_min_m": 60.0, "size_max_m": 80.0}},
     "no_fly_random.count"),
    ("huge polygon", _poly_area([[0, 0], [10000, 0], [10000, 10000], [0, 10000]]), "coverage.cell_m"),
]


@pytest.mark.parametrize("what,cfg,field", BAD_MAPS, ids=[b[0] for b in BAD_MAPS])
def test_bad_maps_raise_config_error_naming_the_field(what, cfg, field):
    with pytest.raises(ConfigError) as exc:
        parallel_env(config=cfg, n_drones=3)
    assert exc.value.field == field, (what, exc.value.field, str(exc.value))
    assert field in str(exc.value)
    # The package is still usable afterwards.
    env = parallel_env(scenario="campus", n_drones=3, max_cycles=5, **FAST)
    env.reset(seed=0)
    env.step({a: np.zeros(3, np.float32) for a in env.agents})


def test_bad_map_in_the_batch_raises_config_error_too():
    with pytest.raises(ConfigError) as exc:
        vector.BatchCoverageEnv(num_envs=2, config={"no_fly": [{"polygon": box(200, 200, 220, 220)}]}, n_drones=3)
    assert exc.value.field == "no_fly[0].polygon"


def test_infinite_height_from_python_dicts():
    for h in (float("inf"), "inf"):
        env = parallel_env(config={"no_fly": [{"polygon": box(40, 40, 60, 60), "height_m": h}]}, n_drones=3, **FAST)
        env.reset(seed=0)
        (zone,) = env.map_geometry()["zones"]
        assert zone["height_m"] == float("inf")
    # -inf and NaN are not heights.
    for h in (float("-inf"), float("nan")):
        with pytest.raises(ConfigError) as exc:
            parallel_env(config={"no_fly": [{"polygon": box(40, 40, 60, 60), "height_m": h}]}, n_drones=3)
        assert exc.value.field == "no_fly[0].height_m"


# ----- render -----


@pytest.mark.parametrize("scenario", scenarios.names())
def test_render_every_scenario(scenario):
    env = parallel_env(scenario=scenario, n_drones=_drones(scenario, 3), render_mode="rgb_array", max_cycles=_cycles(scenario, 20), **FAST)
    env.reset(seed=0)
    for _ in range(5):
        env.step({a: np.zeros(3, np.float32) for a in env.agents})
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    w_m, h_m = env.engine.area_size_m
    H, W, _ = frame.shape
    geo = env.map_geometry()

    def px(x, y):
        return frame[int((h_m - y) / h_m * H), int(x / w_m * W)]

    no_fly = [z["polygon"] for z in geo["zones"] if np.isinf(float(z["height_m"]))]
    if no_fly:
        # The zone's centroid-ish point (mean of vertices; zones here are convex or boxes) vs
        # uncovered ground far from the start.
        zx, zy = np.mean(no_fly[0], axis=0)
        assert inside(no_fly[0], zx, zy)
        # Uncovered open ground far from the start (top-left): in the outline, in no zone or hole.
        ground = next((x, y) for x in np.linspace(w_m * 0.95, w_m * 0.05, 40) for y in np.linspace(h_m * 0.05, h_m * 0.5, 20)
                      if inside(geo["outline"], x, y) and not any(inside(z["polygon"], x, y) for z in geo["zones"])
                      and not any(inside(h, x, y) for h in geo["holes"]))
        assert not np.array_equal(px(zx, zy), px(*ground))


def test_optional_fields_are_keywords_too():
    """``observation_keep_out`` and ``drones_start_xy_m`` are unset by default (absent from the
    default config) and still accepted as keywords."""
    env = parallel_env(n_drones=1, drones_start_xy_m=[50.0, 40.0], observation_keep_out=False)
    env.reset(seed=0)
    assert env.positions()[0][:2].tolist() == [50.0, 40.0]
    assert env.config["observation"]["keep_out"] is False


@pytest.mark.parametrize("scenario", ["campus", "lake", "procedural"])
def test_state_stays_in_its_space_on_maps(scenario):
    env = parallel_env(scenario=scenario, n_drones=4, max_cycles=150, **FAST)
    env.reset(seed=7)
    rng = np.random.default_rng(7)
    while env.agents:
        env.step({a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents})
        assert env.state_space.contains(env.state())


def test_gymnasium_view_on_a_map_passes_check_env():
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    g = gymnasium.make("swarmcover/Coverage-v0", n_drones=3, scenario="campus", raster_cell_m=0.5)
    obs, _ = g.reset(seed=0)
    assert obs.shape == (3 * (163 + 3 + 121),)
    check_env(g.unwrapped, skip_render_check=True)
