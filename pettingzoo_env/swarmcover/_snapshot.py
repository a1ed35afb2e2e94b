"""Snapshots of the Python shells: the engine's checked blob (``swarmcover._engine``; format in
``rust/engine/src/snapshot.rs``) carries the shell's own state in its opaque *shell* section, as
JSON. Used by ``CoverageEnv.snapshot``/``restore`` (and so by pickling) and by
``BatchCoverageEnv.snapshot``/``restore``.

Every restore is all-or-nothing: the engine checks its part before changing anything; the shell
part is checked after, and if it is bad the engine is put back from a backup snapshot.
"""

from __future__ import annotations

import json
from typing import Any, Callable

import numpy as np

from .errors import ArgumentError

ENV_FORMAT = "swarmcover.CoverageEnv"
BATCH_FORMAT = "swarmcover.BatchCoverageEnv"
SHELL_VERSION = 1


def bad(message: str) -> ArgumentError:
    return ArgumentError(f"invalid argument `snapshot`: {message}", name="snapshot")


def as_bytes(blob: Any) -> bytes:
    if not isinstance(blob, (bytes, bytearray, memoryview)):
        raise bad(f"expected bytes from snapshot(), got {type(blob).__name__}")
    return bytes(blob)


def seed_stream_state(g: np.random.Generator | None) -> dict[str, Any] | None:
    """A numpy Generator's full state (JSON-able), or None."""
    return None if g is None else g.bit_generator.state


def seed_stream_from(state: Any) -> np.random.Generator | None:
    """The Generator with state ``state`` (from :func:`seed_stream_state`)."""
    if state is None:
        return None
    if not isinstance(state, dict) or state.get("bit_generator") != "PCG64":
        raise bad("the seed stream is not a PCG64 state")
    g = np.random.Generator(np.random.PCG64())
    try:
        g.bit_generator.state = state
    except (TypeError, ValueError, KeyError) as e:
        raise bad(f"the seed stream state is unusable: {e}") from None
    return g


def encode_shell(fmt: str, fields: dict[str, Any]) -> bytes:
    return json.dumps({"format": fmt, "version": SHELL_VERSION, **fields}).encode()


def decode_shell(raw: bytes, fmt: str) -> dict[str, Any]:
    """The shell's fields; a blob of another shell (or of the bare engine) is an error."""
    try:
        d = json.loads(raw.decode()) if raw else None
    except (UnicodeDecodeError, json.JSONDecodeError):
        d = None
    if not isinstance(d, dict) or d.get("format") != fmt:
        raise bad(f"the blob carries no {fmt} state (was it taken from another object?)")
    if d.get("version") != SHELL_VERSION:
        raise bad(f"{fmt} state version {d.get('version')!r}, this build reads {SHELL_VERSION}")
    return d


def restore_atomic(engine: Any, blob: Any, apply_shell: Callable[[bytes], None], **where: Any) -> None:
    """Restores ``engine`` from ``blob`` and hands the shell section to ``apply_shell`` (which
    checks it fully before changing its object); if that raises, the engine is put back."""
    blob = as_bytes(blob)
    backup = engine.snapshot(**where)
    shell = engine.restore(blob, **where)
    try:
        apply_shell(shell)
    except BaseException:
        engine.restore(backup, **where)
        raise
