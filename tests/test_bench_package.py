"""swarmcover.bench as a package: its public names and the column definitions it shares."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import swarmcover.bench as bench
from swarmcover.bench.tables import COLUMNS, METRIC_COLUMNS

ROOT = Path(__file__).resolve().parents[1]


def test_public_names_are_reexported():
    for name in bench.__all__:
        assert getattr(bench, name) is not None, name
    from swarmcover.bench import format_table, run_episode, run_suite, write_json_atomic  # noqa: F401


def test_bench_table_holds_every_metric_column_once():
    keys = [c.key for c in COLUMNS]
    assert len(keys) == len(set(keys))
    assert {c.key for c in METRIC_COLUMNS} <= set(keys)


def test_leaderboard_columns_are_the_bench_definitions():
    spec = importlib.util.spec_from_file_location("evaluate", ROOT / "baselines" / "evaluate.py")
    evaluate = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(evaluate)
    by_key = {c.key: c for c in METRIC_COLUMNS}
    for header, key, scale, fmt in evaluate.COLUMNS:
        c = by_key[key]
        assert (header, scale, fmt) == (c.long_header or c.header, c.scale, c.fmt)
