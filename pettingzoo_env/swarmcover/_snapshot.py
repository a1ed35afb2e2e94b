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


def is_u64(v: Any) -> bool:
    """Whether ``v`` is a plain int in [0, 2**64 − 1] (what a seed is)."""
    return isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**64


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
