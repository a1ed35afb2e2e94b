"""The scenario library: named maps shipped as TOML files beside this module.

``names()`` lists them, ``path(name)`` gives the file, ``load(name)`` its contents as a dict;
``parallel_env(scenario="campus")`` (and the vector envs, and ``swarmcover bench --scenario``)
build on one, with ``config`` and keyword fields applied over it.

========== ==================================================================================
name       map
========== ==================================================================================
paper      the paper's obstacle-free 100 m × 100 m rectangle
l_field    an L-shaped field (120 × 40 m plus 60 × 60 m)
campus     150 × 120 m with buildings of 8, 11, 14 and 18 m and a no-fly substation
lake       120 × 120 m around a lake (no coverage needed) with an island (coverage needed)
corridor   160 × 60 m cut by two no-fly walls with one 8 m passage each
procedural a new layout of 6 convex zones (half buildings) at every ``reset(seed)``
windy      the paper's area in a light breeze with gusts and GPS error (``[wind]``)
gusty      a 4 m/s wind with gusts and GPS error, drones with 10× the paper's horizontal bounds
cellular   the paper's area under the 3GPP cellular uplink field (``bandwidth.field``)
failures   the paper's area, N = 6, a follower fails at t = 300 s (``[failures]``)
battery    the paper's area, 6 drones flying + 6 spares, 900 s batteries, a 1500 s mission (``[battery]``)
drifting   the paper's area with an AR(1) drift per cell and 3 moving congestion spots
measured   the paper's area over a bandwidth map read from ``maps/uplink_5m.csv`` (``raster``)
ranged     the paper's area with a 20 m drone-to-drone range and the cellular uplink
========== ==================================================================================
"""

from __future__ import annotations

import os
import tomllib
from typing import Any

from ..errors import ConfigError

_DIR = os.path.dirname(os.path.abspath(__file__))


def names() -> list[str]:
    """The shipped scenario names, sorted."""
    return sorted(f[:-5] for f in os.listdir(_DIR) if f.endswith(".toml"))


def path(name: str) -> str:
    """The TOML file of scenario ``name``."""
    if not isinstance(name, str) or name not in names():
        raise ConfigError(f"unknown scenario {name!r}; choose one of {', '.join(names())}", field="scenario")
    return os.path.join(_DIR, f"{name}.toml")


def load(name: str) -> dict[str, Any]:
    """Scenario ``name`` as a nested dict (only the fields it sets; the rest are defaults)."""
    from ..config import _resolve_raster_path

    with open(path(name), "rb") as f:
        return _resolve_raster_path(tomllib.load(f), _DIR)


def describe(name: str) -> str:
    """The comment heading the scenario's file."""
    lines = []
    with open(path(name), encoding="utf-8") as f:
        for line in f:
            if not line.startswith("#"):
                break
            lines.append(line.lstrip("#").strip())
    return " ".join(lines)
