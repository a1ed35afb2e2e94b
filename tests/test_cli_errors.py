"""`swarmcover bench` turns bad input into a usage error (exit 2, one message, no traceback),
refuses an unwritable --out before running anything, and exits cleanly on Ctrl-C."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from swarmcover import bench, cli

SMALL_TOML = "[area]\nwidth_m = 40.0\nheight_m = 30.0\n\n[coverage]\ncell_m = 0.2\n"


def _bench(*argv: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "swarmcover.cli", "bench", "--no-progress", "--no-figures", *argv],
                          capture_output=True, text=True, timeout=300, cwd=cwd)


def _assert_usage_error(res: subprocess.CompletedProcess, *needles: str) -> None:
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr, res.stderr
    assert "usage: swarmcover bench" in res.stderr
    for needle in needles:
        assert needle in res.stderr, res.stderr


def test_set_of_an_option_the_command_owns(tmp_path):
    res = _bench("--set", "n_drones=4", "--drones", "3", "--policy", "random", "--out", str(tmp_path / "o"))
    _assert_usage_error(res, "n_drones", "--drones")


def test_seed_beyond_u64(tmp_path):
    res = _bench("--seeds", "18446744073709551616,", "--policy", "random", "--out", str(tmp_path / "o"))
    _assert_usage_error(res, "2**64-1")


def test_largest_u64_seed_is_accepted():
    assert cli.parse_seeds(f"{2**64 - 1},") == [2**64 - 1]


@pytest.mark.parametrize("seeds", ["0:1000000000000", "1000000000000"])
def test_seed_count_is_capped(seeds, tmp_path):
    res = _bench("--seeds", seeds, "--policy", "random", "--out", str(tmp_path / "o"))
    _assert_usage_error(res, str(cli.MAX_SEEDS))


@pytest.mark.parametrize("suffix, text", [(".json", "[" * 100_000 + "]" * 100_000),
                                          (".toml", "a = " + "[" * 100_000 + "]" * 100_000 + "\n")])
def test_deeply_nested_config(suffix, text, tmp_path):
    path = tmp_path / f"deep{suffix}"
    path.write_text(text)
    res = _bench("--config", str(path), "--drones", "3", "--policy", "random", "--out", str(tmp_path / "o"))
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr and "RecursionError" not in res.stderr, res.stderr


def test_deeply_nested_set_value(tmp_path):
    res = _bench("--set", "x=" + "[" * 30_000 + "]" * 30_000, "--out", str(tmp_path / "o"))
    _assert_usage_error(res, "--set x")


def test_unwritable_out_fails_before_any_episode(tmp_path, monkeypatch, capsys):
    out = tmp_path / "o"
    (out / "results.json").mkdir(parents=True)  # os.replace cannot overwrite a directory
    res = _bench("--drones", "3", "--policy", "random", "--out", str(out))
    _assert_usage_error(res, "--out", "results.json")

    def must_not_run(*_a, **_k):
        raise AssertionError("an episode ran although --out is not writable")

    monkeypatch.setattr(bench, "run_suite", must_not_run)
    with pytest.raises(SystemExit) as exc:
        cli.main(["bench", "--drones", "3", "--policy", "random", "--no-figures", "--out", str(out)])
    assert exc.value.code == 2
    assert "not writable" in capsys.readouterr().err


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes through permission bits")
def test_read_only_out_directory(tmp_path):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    try:
        _assert_usage_error(_bench("--drones", "3", "--policy", "random", "--out", str(out)), "--out")
    finally:
        out.chmod(0o755)


def test_ctrl_c_with_two_jobs_exits_cleanly(tmp_path):
    config = tmp_path / "small.toml"
    config.write_text(SMALL_TOML)
    cmd = [sys.executable, "-m", "swarmcover.cli", "bench", "--drones", "3,4", "--seeds", "50", "--policy", "random",
           "--jobs", "2", "--no-figures", "--config", str(config), "--out", str(tmp_path / "o")]
    # stderr has one reader (the thread below): a second one would split the output between them.
    # A background job of a non-interactive shell (`cmd &`) inherits SIGINT ignored, and an
    # ignored signal stays ignored across exec: give the child the default disposition (a
    # handled signal is reset to the default at exec) so that it sees the Ctrl-C.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    finally:
        signal.signal(signal.SIGINT, previous)
    stderr = bytearray()
    pool_started = threading.Event()

    def read_stderr() -> None:
        # Interrupt once a worker has reported steps: the pool exists and the parent is
        # collecting results (the bar names the pool before the workers have started).
        while chunk := proc.stderr.read1(4096):
            stderr.extend(chunk)
            if b"processes" in stderr and re.search(rb"\| [1-9][0-9.]*[kM]?/", stderr):
                pool_started.set()
        pool_started.set()

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    assert pool_started.wait(timeout=120), "the pool never started"
    time.sleep(1.0)  # let the workers get into their episodes (not a timing assertion)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=120)
    reader.join(timeout=30)
    text = stderr.decode(errors="replace")
    assert proc.returncode == 130, text
    assert "Traceback" not in text and "KeyboardInterrupt" not in text, text
    assert text.count("interrupted") == 1, text
