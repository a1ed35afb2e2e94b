"""``swarmcover record``: GIF, PNG filmstrip and MP4 outputs with a HUD, the same episode as
``evaluate`` plays, and usage errors before any episode runs (no partial file left behind).

Episodes run on a tiny registered task (300 steps on a 0.5 m raster) so the suite stays fast.
"""

from __future__ import annotations

import importlib.util
import os

import numpy as np
import pytest

from swarmcover import cli, record, tasks
from swarmcover.errors import ArgumentError

PIL = pytest.importorskip("PIL.Image", reason="swarmcover record needs Pillow (the video or bench extra)")

TINY = tasks.Task("rec-n3", 1, "easy", "a short episode for the record tests", n_drones=3, max_cycles=300,
                  overrides={"raster_cell_m": 0.5}, n_test_seeds=2)


@pytest.fixture
def tiny(monkeypatch):
    monkeypatch.setattr(tasks, "_REGISTRY", dict(tasks._REGISTRY))
    tasks.register(TINY)
    return TINY


def test_gif_has_one_frame_per_interval_and_the_last_step(tiny, tmp_path):
    out = tmp_path / "ep.gif"
    summary = record.record("frontier", tiny.name, str(out), every_s=5.0, width_px=160)
    # 300 steps of 0.1 s, a frame every 50 steps: t = 0, 5, ..., 30 s → 7 frames.
    assert summary["frames"] == 7
    assert summary["seed"] == tiny.test_seeds[0] and summary["split"] == "test"
    with PIL.open(out) as gif:
        assert gif.n_frames == 7
        w, h = gif.size
    assert w == 160 and h > 160  # the HUD bar sits above the square frame
    assert summary["hud"]["t_s"] == pytest.approx(30.0)
    assert 0.0 < summary["hud"]["coverage"] <= 1.0
    assert not list(tmp_path.glob("*.part*"))


def test_hud_matches_the_step_infos(tiny):
    env = tasks.make(tiny, "test")
    obs, infos = env.reset(seed=tiny.test_seeds[0])
    from swarmcover.bench import make_policy

    policy = make_policy("frontier", env, seed=tiny.test_seeds[0])
    for _ in range(50):
        obs, _, _, _, infos = env.step(policy.act(obs))
    env.close()
    _, hud = list(record.frames("frontier", tiny.name, every_s=5.0, width_px=96))[1]
    info = next(iter(infos.values()))
    assert hud.t_s == pytest.approx(5.0)
    assert hud.coverage == info["coverage"] and hud.mean_quality == info["mean_quality"]
    assert hud.stitchable == info["stitchable"] and hud.unsafe_pairs == info["unsafe_pairs"]
    assert f"{100 * info['coverage']:5.1f} %" in hud.text()


def test_frames_are_deterministic_and_differ_across_seeds(tiny):
    a = [f for f, _ in record.frames("random", tiny.name, every_s=10.0, width_px=96)]
    b = [f for f, _ in record.frames("random", tiny.name, every_s=10.0, width_px=96)]
    c = [f for f, _ in record.frames("random", tiny.name, seed=tiny.test_seeds[1], every_s=10.0, width_px=96)]
    assert len(a) == len(b) == 4
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_png_filmstrip_is_a_grid_of_frames(tiny, tmp_path):
    out = tmp_path / "strip.png"
    record.record("frontier", tiny.name, str(out), every_s=1.0, width_px=100, filmstrip_frames=6)
    with PIL.open(out) as img:
        w, h = img.size
    frame_h = (h - 4) // 2
    assert w == 3 * 100 + 2 * 4 and 2 * frame_h + 4 == h


def test_filmstrip_memory_is_bounded_and_keeps_the_ends():
    thin = record._Thinned(4)
    frames = [np.full((2, 2, 3), k, dtype=np.uint16) for k in range(1000)]
    for f in frames:
        thin.add(f)
    assert len(thin.frames) <= 8
    picked = thin.pick(frames[-1])
    assert len(picked) == 4 and picked[0] is frames[0] and picked[-1] is frames[-1]
    values = [int(p[0, 0, 0]) for p in picked]
    assert values == sorted(values)


@pytest.mark.skipif(importlib.util.find_spec("imageio_ffmpeg") is None,
                    reason="MP4 needs the imageio-ffmpeg package (pip install 'swarmcover[video]')")
def test_mp4_is_written_through_ffmpeg(tiny, tmp_path):
    out = tmp_path / "ep.mp4"
    summary = record.record("frontier", tiny.name, str(out), every_s=5.0, width_px=161)  # odd side: padded
    assert summary["frames"] == 7
    head = out.read_bytes()[:12]
    assert head[4:8] == b"ftyp"
    assert out.stat().st_size > 1000


@pytest.mark.parametrize("kwargs, field", [
    ({"out": "x.avi"}, "out"),
    ({"every_s": 0.0}, "every_s"),
    ({"every_s": float("nan")}, "every_s"),
    ({"every_s": 1e-6}, "every_s"),          # one frame per step of a long task: > MAX_FRAMES
    ({"fps": 0.0}, "fps"),
    ({"width_px": 10}, "width"),
    ({"width_px": 10_000}, "width"),
    ({"filmstrip_frames": 0, "out": "x.png"}, "filmstrip_frames"),
    ({"policy": "nope"}, "policies"),
    ({"task": "nope"}, "name"),
    ({"seed": 5}, "seed"),                  # a train seed is not a test seed
    ({"split": "valid"}, "split"),
])
def test_bad_input_is_an_argument_error_and_writes_nothing(tiny, tmp_path, kwargs, field):
    args = {"policy": "frontier", "task": tiny.name, "out": "ep.gif", **kwargs}
    args["out"] = str(tmp_path / args["out"])
    if field == "every_s" and kwargs.get("every_s") == 1e-6:
        # 300 steps at one frame each fit; a long task with the same stride does not.
        args["task"] = "paper-n10"
    with pytest.raises(ArgumentError) as err:
        record.record(**args)
    assert err.value.name == field
    assert list(tmp_path.iterdir()) == []


def test_cli_writes_and_reports(tiny, tmp_path, capsys):
    out = tmp_path / "ep.gif"
    assert cli.main(["record", "--policy", "frontier", "--task", tiny.name, "--out", str(out), "--every-s", "10",
                     "--width", "96"]) == 0
    assert out.is_file()
    assert "4 frames" in capsys.readouterr().out


def test_cli_usage_errors_exit_2(tiny, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["record", "--task", tiny.name, "--out", str(tmp_path / "x.webm")])
    assert e.value.code == 2
    assert "--out must end in" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        cli.main(["record", "--task", tiny.name, "--out", os.path.join(str(tmp_path), "no", "dir", "x.gif")])
    assert e.value.code == 2
    assert "no such directory" in capsys.readouterr().err
