"""Issue 10 items 4 and 5: the time-varying field (``bandwidth.time_varying``), measured maps
(``bandwidth.field = "raster"`` from .npy/CSV), the communication range (``comm_range_m``):
loaders and bad files, config round trips, lock-step batch identity, cross-process determinism,
observations, metrics and the reference controller under a range."""

import hashlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import swarmcover
from swarmcover import ConfigError, coverage_v0, scenarios, vector
from swarmcover._engine import World
from swarmcover.config import resolve_config
from swarmcover.coverage_v0 import CoverageEnv

from lockstep import assert_lockstep

KW = dict(n_drones=3, raster_cell_m=0.5, max_cycles=12)
FEATURES = ["drifting", "measured", "ranged"]


def _field_at_samples(cfg):
    """The field read at every sample point of the raster of ``cfg`` (a resolved JSON)."""
    w = World(cfg)
    w.reset(0)
    return w.bandwidth_grid(20, 20)


def test_npy_and_csv_give_the_same_field(tmp_path):
    grid = np.arange(21 * 21, dtype=np.float64).reshape(21, 21) * 10 + 500
    np.save(tmp_path / "m.npy", grid)
    xs = np.arange(21) * 5.0
    rows = ["x,y,kbps"] + [f"{x},{y},{grid[j, i]}" for j, y in enumerate(xs) for i, x in enumerate(xs)][::-1]
    (tmp_path / "m.csv").write_text("\n".join(rows))
    a = resolve_config({"bandwidth": {"field": "raster", "raster": {"path": str(tmp_path / "m.npy"), "cell_m": 5.0}}})
    b = resolve_config({"bandwidth": {"field": "raster", "raster": {"path": str(tmp_path / "m.csv")}}})
    ra, rb = json.loads(a)["bandwidth"]["raster"], json.loads(b)["bandwidth"]["raster"]
    assert (ra["nx"], ra["ny"]) == (rb["nx"], rb["ny"]) == (21, 21)
    assert ra["values_kbps"] == rb["values_kbps"] == grid.ravel().tolist()
    assert rb["cell_m"] == 5.0 and rb["origin_m"] == [0.0, 0.0]
    np.testing.assert_array_equal(_field_at_samples(a), _field_at_samples(b))
    # Nearest: the cell centre (2.5, 2.5) m is half-way, rounds up to sample (1, 1) = 500 + 10·22.
    assert _field_at_samples(a)[0, 0] == 720.0


def test_a_normalised_raster_config_needs_no_file(tmp_path):
    np.save(tmp_path / "m.npy", np.full((3, 4), 2500.0))
    cfg = resolve_config({"bandwidth": {"field": "raster", "raster": {"path": str(tmp_path / "m.npy"), "cell_m": 30.0}}})
    os.remove(tmp_path / "m.npy")
    again = resolve_config(json.loads(cfg))
    assert again == cfg
    env = CoverageEnv(config=json.loads(cfg), n_drones=3)
    env.reset(seed=1)
    assert np.all(env.engine.bandwidth_kbps == 2500.0)


def test_relative_paths_resolve_against_the_toml_file(tmp_path, monkeypatch):
    (tmp_path / "maps").mkdir()
    np.save(tmp_path / "maps" / "m.npy", np.full((2, 2), 1234.0))
    (tmp_path / "s.toml").write_text('[bandwidth]\nfield = "raster"\n[bandwidth.raster]\npath = "maps/m.npy"\ncell_m = 100.0\n')
    monkeypatch.chdir(os.path.dirname(__file__))
    cfg = json.loads(resolve_config(str(tmp_path / "s.toml")))
    assert cfg["bandwidth"]["raster"]["path"] == str(tmp_path / "maps" / "m.npy")
    assert cfg["bandwidth"]["raster"]["values_kbps"] == [1234.0] * 4
    # In a dict, relative to the working directory.
    monkeypatch.chdir(tmp_path)
    cfg = json.loads(resolve_config({"bandwidth": {"field": "raster", "raster": {"path": "maps/m.npy"}}}))
    assert cfg["bandwidth"]["raster"]["nx"] == 2
    # The shipped scenario's map is found from anywhere.
    assert json.loads(resolve_config(scenario="measured"))["bandwidth"]["raster"]["nx"] == 21


def _bad_csv(tmp_path, text):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("make", [
    lambda d: str(d / "missing.npy"),
    lambda d: (np.save(d / "a.npy", np.zeros((2, 2, 2))), str(d / "a.npy"))[1],
    lambda d: (np.save(d / "o.npy", np.array([{"x": 1}], dtype=object), allow_pickle=True), str(d / "o.npy"))[1],
    lambda d: (np.save(d / "n.npy", np.array([[1.0, np.nan]])), str(d / "n.npy"))[1],
    lambda d: (np.save(d / "neg.npy", np.array([[1.0, -5.0]])), str(d / "neg.npy"))[1],
    lambda d: (d.joinpath("t.npy").write_bytes(b"not an npy file"), str(d / "t.npy"))[1],
    lambda d: _bad_csv(d, "x,y,kbps\n0,0,1\n5,0,nan\n0,5,1\n5,5,1\n"),
    lambda d: _bad_csv(d, "0,0,1\n5,0,1\n0,5,1\n"),  # a grid point missing
    lambda d: _bad_csv(d, "0,0,1\n5,0,1\n15,0,1\n"),  # irregular spacing
    lambda d: _bad_csv(d, "0,0\n5,0\n"),  # two columns
    lambda d: _bad_csv(d, "x,y,kbps\n"),  # no samples
    lambda d: _bad_csv(d, "0,0,1\nfoo,0,1\n"),
    lambda d: _bad_csv(d, "0,0,1\n").replace(".csv", ".tif"),
])
def test_bad_raster_files_name_the_field(tmp_path, make):
    path = make(tmp_path)
    with pytest.raises(ConfigError) as e:
        resolve_config({"bandwidth": {"field": "raster", "raster": {"path": path}}})
    assert e.value.field == "bandwidth.raster.path", e.value


def test_oversized_npy_is_refused_from_its_header(tmp_path):
    big = np.lib.format.open_memmap(tmp_path / "big.npy", mode="w+", dtype=np.uint8, shape=(2001, 2000))
    del big
    with pytest.raises(ConfigError, match="samples") as e:
        resolve_config({"bandwidth": {"field": "raster", "raster": {"path": str(tmp_path / "big.npy")}}})
    assert e.value.field == "bandwidth.raster.path"


@pytest.mark.parametrize("cfg,field", [
    ({"bandwidth": {"time_varying": {"tau_s": -1.0}}}, "bandwidth.time_varying.tau_s"),
    ({"bandwidth": {"time_varying": {"amplitude_kbps": 10.0, "tau_s": 0.0}}}, "bandwidth.time_varying.tau_s"),
    ({"bandwidth": {"time_varying": {"spot_depth": 2.0}}}, "bandwidth.time_varying.spot_depth"),
    ({"bandwidth": {"time_varying": {"amplitude_kbps": float("nan")}}}, "bandwidth.time_varying.amplitude_kbps"),
    ({"bandwidth": {"field": "raster"}}, "bandwidth.raster.values_kbps"),
    ({"bandwidth": {"raster": {"nx": 1, "ny": 1, "values_kbps": [1.0, 2.0]}}}, "bandwidth.raster.values_kbps"),
    ({"comm_range_m": 3.0}, "comm_range_m"),
    ({"comm_range_m": -1.0}, "comm_range_m"),
])
def test_bad_fields_are_config_errors_naming_them(cfg, field):
    with pytest.raises(ConfigError) as e:
        resolve_config(cfg)
    assert e.value.field == field, e.value


def test_paper_config_is_unchanged_by_the_new_sections():
    cfg = json.loads(resolve_config())
    assert "comm_range_m" not in cfg and "path" not in cfg["bandwidth"]["raster"]
    assert cfg["bandwidth"]["time_varying"]["amplitude_kbps"] == 0.0 and cfg["bandwidth"]["time_varying"]["n_spots"] == 0
    assert [b[0] for b in CoverageEnv(n_drones=3).observation_layout()][-1] == "patch"


@pytest.mark.parametrize("scenario", FEATURES)
def test_batch_is_lock_step_identical_to_parallel_env(scenario):
    m = 3
    batch = vector.BatchCoverageEnv(m, scenario=scenario, **KW)
    singles = [CoverageEnv(scenario=scenario, **KW) for _ in range(m)]
    rng = np.random.default_rng(1)
    assert_lockstep(batch, singles, 70, 25, lambda t: rng.uniform(-1.2, 1.2, (m, 3, 3)).astype(np.float32), label=f"{scenario} ")


def _digest(scenario: str) -> str:
    env = CoverageEnv(scenario=scenario, n_drones=3, raster_cell_m=0.5, max_cycles=400)
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    h = hashlib.sha256()
    for _ in range(150):
        o, *_ = env.step({a: rng.uniform(-1, 1, 3).astype(np.float32) for a in env.agents})
        h.update(env.engine.bandwidth_kbps.tobytes())
        h.update(b"".join(v.tobytes() for v in o.values()))
    h.update(json.dumps(env.metrics(), sort_keys=True, default=str).encode())
    return h.hexdigest()


@pytest.mark.parametrize("scenario", FEATURES)
def test_features_are_bit_identical_across_processes(scenario):
    code = "import sys; sys.path.insert(0, sys.argv[1]); import test_bandwidth_range as t; print(t._digest(sys.argv[2]))"
    out = subprocess.run([sys.executable, "-c", code, os.path.dirname(__file__), scenario], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == _digest(scenario)


def test_time_varying_field_changes_and_depends_on_the_seed():
    def trace(seed):
        env = CoverageEnv(scenario="drifting", n_drones=3, raster_cell_m=0.5)
        env.reset(seed=seed)
        still = {a: np.zeros(3, np.float32) for a in env.agents}
        out = []
        for _ in range(300):
            env.step(still)
            out.append(env.engine.bandwidth_kbps.copy())
        return np.array(out)

    a, b = trace(0), trace(1)
    assert len(np.unique(a[:, 0])) > 20  # the drift updates every 10 steps, spots move every step
    assert not np.array_equal(a, b)
    np.testing.assert_array_equal(a, trace(0))


def test_comm_range_blocks_and_metrics():
    env = CoverageEnv(scenario="ranged", n_drones=4, raster_cell_m=0.5)
    names = [b[0] for b in env.observation_layout()]
    assert names[-2:] == ["neighbour_mask", "in_range"]
    env.reset(seed=0)
    m = env.metrics()
    assert 0.0 <= m["range_connected_fraction"] <= 1.0 and m["frames_lost"] >= 0
    assert "neighbour_mask" in CoverageEnv.__doc__ and "time_varying" in CoverageEnv.__doc__


def test_reference_uses_only_drones_in_range():
    """With a range of 4.5 m on a 5 m start grid no drone hears another at the start: an unheard
    follower has no J_l and no J_f and holds its place, while without a range it follows."""
    def follower_path(rng_m):
        kw = dict(n_drones=3, raster_cell_m=0.5, comm_range_m=rng_m)
        env = CoverageEnv(**{k: v for k, v in kw.items() if v is not None})
        obs, _ = env.reset(seed=0)
        policy = swarmcover.ReferencePolicy(env)
        start = env.engine.states.copy()
        for _ in range(150):
            obs, *_ = env.step(policy.act(obs))
        return np.linalg.norm(env.engine.states[1:, :2] - start[1:, :2], axis=1), np.linalg.norm(env.engine.states[0, :2] - start[0, :2])

    far, lead_far = follower_path(None)
    near, lead_near = follower_path(4.5)
    assert lead_far > 3.0 and far.min() > 3.0, (far, lead_far)
    # Drone 2 (7.07 m from drone 1, south of the leader's eastward path) hears nobody and
    # holds; drone 1 (5 m east of the leader) follows once the leader has come within range.
    assert lead_near > 0.5 and near[1] < 0.05, (near, lead_near)


def test_feature_scenarios_are_shipped_and_described():
    for name in FEATURES:
        assert name in scenarios.names() and scenarios.describe(name)
