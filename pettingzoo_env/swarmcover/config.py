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
    "observation": ("keep_out",), "drones": ("start_xy_m",), "nmpc": ("wind_observer_tau_s",),
}


def _resolve_keyword(name: str) -> str:
    if name in _DEFAULT and name not in _SECTIONS:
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
    return data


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
