"""The type stubs of the Rust extension cannot drift from the binding (mypy's stubtest)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

import swarmcover

PACKAGE = Path(swarmcover.__file__).parent


def test_stub_and_marker_are_shipped():
    stub = (PACKAGE / "_engine.pyi").read_text(encoding="utf-8")
    assert "__getattr__" not in stub  # no catch-all: a missing name must be an error
    assert (PACKAGE / "py.typed").is_file()


@pytest.mark.skipif(importlib.util.find_spec("mypy") is None,
                    reason="mypy is not installed (it belongs in the test extra): the stub is not checked")
def test_engine_stub_matches_the_binding(tmp_path):
    # stubtest imports the built module and compares every class, method, signature and
    # attribute with _engine.pyi (it runs mypy without a cache: about 30 s of CPU, most of it
    # reading numpy's stubs).
    res = subprocess.run([sys.executable, "-m", "mypy.stubtest", "--concise", "swarmcover._engine"],
                         capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
