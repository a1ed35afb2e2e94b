"""JSON-safe conversion, atomic file writes and the ``results.json`` document.

Every file the benchmark writes goes through a temporary file in the same directory, fsync and
``os.replace``, so a crash or Ctrl-C never leaves a half-written ``results.json``.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .tables import summarise

__all__ = ["jsonable", "results_document", "write_json_atomic", "write_text_atomic", "check_writable", "file_mode"]


def jsonable(value: Any, max_len: int | None = None, _depth: int = 0) -> Any:
    """A JSON-safe copy of ``value``: numpy → Python, non-finite floats → None.

    With ``max_len`` (used for policy stats), sequences longer than that become None, so a
    policy exposing big arrays does not bloat the results file; nesting deeper than 16 levels
    becomes None.
    """
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, str) or value is None:
        return value
    if _depth > 16:
        return None
    if isinstance(value, Mapping):
        return {str(k): jsonable(v, max_len, _depth + 1) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        if max_len is not None and value.size > max_len:
            return None
        return jsonable(value.tolist(), max_len, _depth + 1)
    if isinstance(value, (list, tuple)):
        if max_len is not None and len(value) > max_len:
            return None
        return [jsonable(v, max_len, _depth + 1) for v in value]
    return str(value)


def results_document(results: Sequence[dict[str, Any]], **meta: Any) -> dict[str, Any]:
    """The JSON document ``swarmcover bench`` writes: metadata, per-run results, per-group means."""
    from .. import __version__

    runs = [{k: v for k, v in r.items() if k != "record"} for r in results]
    return {
        "swarmcover_version": __version__,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        **jsonable(meta),
        "metric_definitions": "SPEC §4; see swarmcover.coverage_v0.CoverageEnv.metrics",
        "runs": jsonable(runs),
        "summary": jsonable(summarise(results)),
    }


def write_json_atomic(path: str | os.PathLike, obj: Any, indent: int | None = 1) -> None:
    """Writes ``obj`` as JSON to ``path`` atomically.

    The text is serialised first (strict JSON: NaN/inf are rejected), written to a temporary
    file in the same directory, flushed and fsynced, then moved over ``path`` with
    ``os.replace``. A failure at any point leaves ``path`` as it was and no temporary file
    behind.
    """
    text = json.dumps(obj, indent=indent, allow_nan=False, ensure_ascii=False) + "\n"
    write_text_atomic(path, text)


def file_mode() -> int:
    """0o666 minus the process umask: what ``open()`` would have given (mkstemp uses 0o600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Writes ``text`` to ``path`` atomically (temp file in the same dir + fsync + os.replace)."""
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=directory)
    try:
        os.chmod(tmp, file_mode())
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    try:  # make the rename itself durable
        dfd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


def check_writable(directory: str | os.PathLike, names: Sequence[str] = ()) -> None:
    """Raises ``OSError`` unless files can be created in ``directory`` and moved onto ``names``.

    Creates and removes a temporary file there (the only test that holds for every filesystem
    and for root, who passes permission bits), and refuses names that exist as directories,
    which ``os.replace`` could not overwrite.
    """
    directory = os.fspath(directory)
    with tempfile.TemporaryFile(prefix=".swarmcover-probe.", dir=directory):
        pass
    for name in names:
        path = os.path.join(directory, name)
        if os.path.isdir(path):
            raise IsADirectoryError(f"{path} is a directory")
