"""Scenario configuration from files, dicts and keyword arguments.

Everything is validated by the Rust engine (``ScenarioConfig::validate``); this module only
merges the sources into one JSON document:

0. ``scenario``: a name from the scenario library (:mod:`swarmcover.scenarios`), the base;
1. ``config``: a path to a ``.toml`` or ``.json`` file, or a dict (nested like the file), over it;
2. keyword arguments, which override both. A keyword is either a top-level field
   (``n_drones``, ``max_cycles``, ``dt_s``, ``coverage_target``), a ``<section>_<field>`` name
   (``area_width_m``, ``bandwidth_field``, ``reward_w_altitude``, ``nmpc_r``, ...) or one of the
   short aliases in :data:`ALIASES` (``z_min_m``, ``fov_deg``, ``raster_cell_m``, ...).

Unknown keys and invalid values raise :class:`swarmcover.ConfigError` naming the field.

``no_fly[i].height_m`` may be ``inf`` (a float or the string "inf"): a zone of all altitudes.

``bandwidth.raster.path`` (``bandwidth.field = "raster"``) names an ``.npy`` (2-D, row 0 south)
or CSV (``x, y, kbps`` rows on a full regular grid) file; a relative path is resolved against
the directory of the TOML/JSON file that sets it (a ``config=`` file or a shipped scenario), or
against the working directory in a dict or keyword. The samples are read here, into
``nx``, ``ny`` and ``values_kbps`` (a normalised config carries them, so it needs no file again).
"""

from __future__ import annotations

import copy
import json
import math
import os
import tomllib
from typing import Any, Mapping

from ._engine import World
from .errors import ConfigError

#: Short keyword aliases for the most common fields.
ALIASES: dict[str, str] = {
    "width_m": "area.width_m",
    "height_m": "area.height_m",
    "z_min_m": "drones.z_min_m",
    "z_max_m": "drones.z_max_m",
    "z_start_m": "drones.z_start_m",
    "r_safe_m": "drones.r_safe_m",
    "fov_deg": "drones.fov_deg",
    "leader_u_max_xy_mps": "drones.leader_u_max_xy_mps",
    "follower_u_max_xy_mps": "drones.follower_u_max_xy_mps",
    "u_max_z_mps": "drones.u_max_z_mps",
    "b_min_kbps": "bandwidth.b_min_kbps",
    "b_max_kbps": "bandwidth.b_max_kbps",
    "raster_cell_m": "coverage.cell_m",
}


def default_config() -> dict[str, Any]:
    """The default scenario (the paper's values and SPEC's decisions) as a nested dict."""
    return json.loads(World.default_config_json())


_DEFAULT = default_config()
_SECTIONS = {k for k, v in _DEFAULT.items() if isinstance(v, dict)}


#: Fields the engine leaves out of its defaults while unset (``Option`` in Rust); keywords too.
_OPTIONAL: dict[str, tuple[str, ...]] = {
    "observation": ("keep_out",), "drones": ("start_xy_m",), "nmpc": ("wind_observer_tau_s", "line_abreast_rho"),
}


#: Top-level fields the engine leaves out while unset.
_TOP_OPTIONAL = ("comm_range_m",)


def fleet_can_change(config: Mapping[str, Any]) -> bool:
    """Whether a resolved config (the engine's JSON) lets drones leave or join the mission
    during an episode: ``[failures]`` with a schedule or a hazard rate, or ``[battery]`` on
    (returns home, losses, spares). Without, every drone flies the whole episode and the envs
    skip the ``active`` mask."""
    fails = config["failures"]
    return bool(fails["schedule"]) or fails["hazard_per_hour"] > 0 or config["battery"]["capacity_wh"] > 0


def _resolve_keyword(name: str) -> str:
    if (name in _DEFAULT and name not in _SECTIONS) or name in _TOP_OPTIONAL:
        return name
    if name in ALIASES:
        return ALIASES[name]
    for section in sorted(_SECTIONS, key=len, reverse=True):
        prefix = section + "_"
        leaf = name[len(prefix):]
        if name.startswith(prefix) and (leaf in _DEFAULT[section] or leaf in _OPTIONAL.get(section, ())):
            return f"{section}.{name[len(prefix):]}"
    raise ConfigError(f"unknown config keyword `{name}`", field=name)


#: Fields where +inf is a value (JSON carries it as the string "inf").
_INF_ALLOWED = ("height_m",)


def _check_finite(obj: Any, path: str) -> Any:
    """Raises on NaN/inf except +inf in :data:`_INF_ALLOWED` fields; returns the value with such
    infinities as "inf" and lists as lists."""
    if isinstance(obj, Mapping):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise ConfigError(f"config keys must be strings, got {k!r} in `{path or '<root>'}`", field=path or "<root>")
            out[k] = _check_finite(v, f"{path}.{k}" if path else k)
        return out
    if isinstance(obj, (list, tuple)):
        return [_check_finite(v, f"{path}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, float) and not math.isfinite(obj):
        if obj > 0 and path.rsplit(".", 1)[-1] in _INF_ALLOWED:
            return "inf"
        raise ConfigError(f"invalid config field `{path}`: must be finite, got {obj}", field=path)
    return obj


def _deep_merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``over`` on top of ``base``: tables merge key by key, everything else is replaced."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


#: Largest ``raster`` map, samples (the engine's ``bandwidth::MAX_RASTER_CELLS``), and largest
#: CSV file read, bytes; both are checked before the values are read.
RASTER_MAX_CELLS = 4_000_000
RASTER_MAX_CSV_BYTES = 256 << 20


def _raster_error(message: str) -> ConfigError:
    return ConfigError(f"invalid config field `bandwidth.raster.path`: {message}", field="bandwidth.raster.path")


def _resolve_raster_path(data: dict[str, Any], base_dir: str) -> dict[str, Any]:
    """Makes a relative ``bandwidth.raster.path`` of a file's config relative to the file's
    directory (absolute)."""
    raster = data.get("bandwidth", {}).get("raster") if isinstance(data.get("bandwidth"), dict) else None
    if isinstance(raster, dict) and isinstance(raster.get("path"), str) and not os.path.isabs(raster["path"]):
        raster["path"] = os.path.normpath(os.path.join(base_dir, raster["path"]))
    return data


def _read_npy(path: str) -> tuple[Any, None]:
    import numpy as np

    try:
        arr = np.load(path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError) as e:
        raise _raster_error(f"cannot read {path!r} as .npy: {e}") from e
    if not isinstance(arr, np.ndarray) or arr.ndim != 2:
        raise _raster_error(f"{path!r} must hold a 2-D array (rows from the south), got shape {getattr(arr, 'shape', None)}")
    if arr.size > RASTER_MAX_CELLS or arr.size == 0:
        raise _raster_error(f"{path!r} has {arr.shape[0]} × {arr.shape[1]} samples; need 1 to {RASTER_MAX_CELLS}")
    if arr.dtype.kind not in "fiu":
        raise _raster_error(f"{path!r} must hold numbers, got dtype {arr.dtype}")
    return np.asarray(arr, dtype=np.float64), None


def _read_csv(path: str) -> tuple[Any, tuple[float, list[float]]]:
    """``x, y, kbps`` rows (an optional header line, ``#`` comments) on a full regular grid:
    the values as a (ny, nx) array and the grid's (cell_m, origin_m)."""
    import numpy as np

    try:
        size = os.path.getsize(path)
        if size > RASTER_MAX_CSV_BYTES:
            raise _raster_error(f"{path!r} is {size} bytes, above the limit of {RASTER_MAX_CSV_BYTES}")
        with open(path, encoding="utf-8") as f:
            lines = [ln for ln in (raw.split("#", 1)[0].strip() for raw in f) if ln]
    except (OSError, UnicodeDecodeError) as e:
        raise _raster_error(f"cannot read {path!r}: {e}") from e
    rows = []
    for n, ln in enumerate(lines):
        parts = [p.strip() for p in ln.split(",")]
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            if n == 0:
                continue  # a header
            raise _raster_error(f"{path!r} line {n + 1}: expected three numbers x, y, kbps, got {ln!r}") from None
        if len(vals) != 3:
            raise _raster_error(f"{path!r} line {n + 1}: expected three columns x, y, kbps, got {len(vals)}")
        rows.append(vals)
        if len(rows) > RASTER_MAX_CELLS:
            raise _raster_error(f"{path!r} has more than {RASTER_MAX_CELLS} samples")
    if not rows:
        raise _raster_error(f"{path!r} has no samples")
    data = np.asarray(rows, dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(data).all(axis=1))
    if bad.size:
        raise _raster_error(f"{path!r}: sample {int(bad[0])} is not finite ({rows[int(bad[0])]})")
    xs, ys = np.unique(data[:, 0]), np.unique(data[:, 1])
    steps = np.concatenate([np.diff(xs), np.diff(ys)])
    cell = float(steps[0]) if steps.size else 1.0
    if steps.size and not np.allclose(steps, cell, rtol=1e-6, atol=1e-9):
        raise _raster_error(f"{path!r}: the samples must lie on a regular grid with one spacing in x and y")
    if xs.size * ys.size != len(rows):
        raise _raster_error(f"{path!r}: {len(rows)} samples do not fill the {xs.size} × {ys.size} grid of their coordinates (missing or repeated points)")
    i = np.rint((data[:, 0] - xs[0]) / cell).astype(np.int64)
    j = np.rint((data[:, 1] - ys[0]) / cell).astype(np.int64)
    grid = np.full((ys.size, xs.size), np.nan)
    grid[j, i] = data[:, 2]
    if np.isnan(grid).any():
        raise _raster_error(f"{path!r}: repeated points leave the grid incomplete")
    return grid, (cell, [float(xs[0]), float(ys[0])])


def _load_raster(merged: dict[str, Any]) -> None:
    """Fills ``bandwidth.raster`` (``nx``, ``ny``, ``values_kbps``; for CSV ``cell_m`` and
    ``origin_m``) from its ``path`` unless it already holds values. Bad files raise
    :class:`ConfigError` naming ``bandwidth.raster.path``."""
    import numpy as np

    bw = merged.get("bandwidth")
    raster = bw.get("raster") if isinstance(bw, dict) else None
    if not isinstance(raster, dict) or raster.get("path") is None or raster.get("values_kbps"):
        return
    path = raster["path"]
    if not isinstance(path, (str, os.PathLike)):
        raise _raster_error(f"must be a file path, got {type(path).__name__}")
    path = os.fspath(path)
    raster["path"] = path
    ext = os.path.splitext(path)[1].lower()
    if ext == ".npy":
        grid, geo = _read_npy(path)
    elif ext == ".csv":
        grid, geo = _read_csv(path)
    else:
        raise _raster_error(f"{path!r}: expected an .npy or .csv file")
    bad = np.argwhere(~np.isfinite(grid) | (grid < 0))
    if bad.size:
        j, i = (int(v) for v in bad[0])
        raise _raster_error(f"{path!r}: sample (row {j}, column {i}) is {grid[j, i]}; samples must be finite and >= 0 kbit/s")
    raster["ny"], raster["nx"] = (int(v) for v in grid.shape)
    raster["values_kbps"] = grid.ravel().tolist()
    if geo is not None:
        raster["cell_m"], raster["origin_m"] = geo


def _load_file(path: str | os.PathLike) -> dict[str, Any]:
    p = os.fspath(path)
    try:
        with open(p, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise ConfigError(f"cannot read config file {p!r}: {e}", field="config") from e
    try:
        if p.endswith(".json"):
            data = json.loads(raw)
        else:
            data = tomllib.loads(raw.decode("utf-8"))
    except (ValueError, tomllib.TOMLDecodeError) as e:
        raise ConfigError(f"config file {p!r} does not parse: {e}", field="config") from e
    if not isinstance(data, dict):
        raise ConfigError(f"config file {p!r} must hold a table/object", field="config")
    return _resolve_raster_path(data, os.path.dirname(os.path.abspath(p)))


def resolve_config(
    config: str | os.PathLike | Mapping[str, Any] | None = None, scenario: str | None = None, **fields: Any
) -> str:
    """Merges ``scenario``, ``config`` and keyword overrides, validates in the engine, returns
    normalised JSON."""
    if config is None:
        merged: dict[str, Any] = {}
    elif isinstance(config, (str, os.PathLike)):
        merged = _load_file(config)
    elif isinstance(config, Mapping):
        merged = copy.deepcopy(dict(config))
    else:
        raise ConfigError(f"`config` must be a path or a dict, got {type(config).__name__}", field="config")
    if scenario is not None:
        from . import scenarios

        merged = _deep_merge(scenarios.load(scenario), merged)
    for name, value in fields.items():
        if value is None:
            continue
        path = _resolve_keyword(name)
        node = merged
        *parents, leaf = path.split(".")
        for part in parents:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(f"config field `{part}` must be a table", field=part)
            node = child
        node[leaf] = value
    _load_raster(merged)
    merged = _check_finite(merged, "")
    try:
        text = json.dumps(merged, allow_nan=False, default=_json_default)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"config is not serialisable: {e}", field="<root>") from e
    return World.normalize_config_json(text)


def _json_default(o: Any) -> Any:
    """numpy scalars in a config dict become plain numbers."""
    import numpy as np

    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    raise TypeError(f"{type(o).__name__} is not a config value")
