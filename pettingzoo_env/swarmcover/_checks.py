"""Argument rules shared by every entry point (issue 13): strict integers, seeds, actions.

Each rule lives here once so the ParallelEnv, the AEC env and the vector envs agree; every
failure is one of our exceptions (``ArgumentError`` / ``ActionError``), raised before anything
changes.
"""

from __future__ import annotations

import math
import secrets
from typing import Any

import numpy as np

from .errors import ArgumentError

_F32 = np.dtype(np.float32)

#: Seeds are unsigned 64-bit integers (the engine's ``u64``).
SEED_MAX = 2**64 - 1


def as_int(value: Any, name: str, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` as a Python int if it is an integer (``int`` or a numpy integer, not ``bool``)
    within [lo, hi]; otherwise ``ArgumentError`` naming ``name``. Floats such as ``1.5`` or
    ``2.0`` and strings such as ``"5"`` are refused rather than truncated or parsed."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ArgumentError(f"{name} must be an integer, got {type(value).__name__} {value!r}", name=name)
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ArgumentError(f"{name} must lie in [{lo}, {hi}], got {v}", name=name)
    return v


def as_seed(value: Any, name: str = "seed") -> int:
    """A seed: an integer in [0, 2^64 − 1] (see :func:`as_int`)."""
    return as_int(value, name, 0, SEED_MAX)


def entropy_seed() -> int:
    """A fresh base seed from OS entropy, below 2^62 (so ``base + env index`` stays a seed)."""
    return secrets.randbits(62)


class ActionRejected(Exception):
    """Raised by :func:`convert_actions`; the caller turns it into its own error with the agent.

    ``index`` is the flat position of the first bad value (None for a dtype problem)."""

    def __init__(self, reason: str, index: int | None = None):
        super().__init__(reason)
        self.reason = reason
        self.index = index


def convert_actions(a: np.ndarray) -> np.ndarray:
    """The one action rule of every path (ParallelEnv, AEC, batch, SB3, Gymnasium).

    1. The dtype must be real numbers (signed/unsigned integers or floats); ``bool``, complex,
       strings and objects are refused.
    2. Every value must be finite (checked before any cast, so a float64 ``1e39`` is finite).
    3. Values are clipped to [−1, 1] and converted to the action space's float32.

    float32 input is returned as it is: the engine clips it to [−1, 1] in float64, which gives
    the same numbers (±1 and every float32 are exact in float64). Raises :class:`ActionRejected`.
    """
    dt = a.dtype
    kind = dt.kind
    if kind not in "fiu":
        raise ActionRejected(f"actions must be real numbers, got dtype {dt}")
    # A finite sum means every value is finite; only otherwise (or on overflow) look closer.
    # This runs on every step, and isfinite().all() costs twice as much on small arrays.
    if kind == "f" and not math.isfinite(a.sum()):
        finite = np.isfinite(a).reshape(-1)
        if not finite.all():
            i = int(np.flatnonzero(~finite)[0])
            raise ActionRejected(f"component {i % 3} is {a.reshape(-1)[i]} (actions must be finite)", i)
    if dt == _F32:
        return a
    return np.clip(a.astype(np.float64), -1.0, 1.0).astype(np.float32, order="C")
