"""``swarmcover record``: one episode of a policy on a task as a video (MP4 or GIF) or a
filmstrip (PNG), every frame with a heads-up display.

>>> from swarmcover import record
>>> record.record("reference", "paper-n3", out="ep.gif", seed=None)   # doctest: +SKIP

The episode is the one ``swarmcover evaluate`` scores for the same policy, task and seed: the
task's environment on the chosen split (``test`` by default, seed = its first test seed), the
policy from the same registry (:data:`swarmcover.bench.POLICIES` or a model path). A frame is
drawn every ``every_s`` seconds of simulated time (and at the last step) by the env's renderer —
coverage shaded by quality, footprints, trails, the map — under a HUD line per frame:

======================  ===========================================================
HUD field               meaning (the infos of the step drawn)
======================  ===========================================================
``t``                   simulated time, s
``coverage``            covered share of the coverable area
``quality``             mean video quality of the covered area
``stitchable``          the footprint overlap graph is connected this step (yes/no)
``unsafe``              pairs closer than 2·R_safe this step
======================  ===========================================================

Outputs by extension: ``.gif`` (Pillow), ``.mp4`` (H.264 through the ffmpeg binary of the
``imageio-ffmpeg`` package: ``pip install 'swarmcover[video]'``), ``.png`` (a filmstrip of
``filmstrip_frames`` frames evenly spaced in time, e.g. for a README). Frames are streamed to
the encoder (MP4) or kept palette-quantised (GIF, ≤ :data:`MAX_FRAMES`), so memory stays bounded.
"""

from __future__ import annotations

import math
import os
import subprocess
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import tasks
from ._render import Renderer
from .errors import ArgumentError

__all__ = ["FORMATS", "MAX_FRAMES", "MAX_GIF_BYTES", "MAX_WIDTH_PX", "HudState", "draw_hud", "frames", "record"]

#: Output formats by file extension.
FORMATS = (".gif", ".mp4", ".png")
#: Upper bound on the frames of one recording (checked before the episode runs).
MAX_FRAMES = 5000
#: Upper bound on a GIF's frames in memory (palette images: one byte per pixel), bytes.
MAX_GIF_BYTES = 600_000_000
#: Upper bound on the frame's longer side, pixels.
MAX_WIDTH_PX = 1920
#: Height of the HUD bar, as a share of the frame's width (at least 18 px).
_HUD_SHARE = 0.045


@dataclass(frozen=True)
class HudState:
    """What the HUD shows for one frame (from the step's infos, which every agent shares)."""

    t_s: float
    coverage: float
    mean_quality: float
    stitchable: bool
    unsafe_pairs: int

    @classmethod
    def from_infos(cls, t_s: float, infos: dict[str, dict[str, Any]]) -> HudState:
        info = next(iter(infos.values()))
        return cls(float(t_s), float(info["coverage"]), float(info["mean_quality"]),
                   bool(info["stitchable"]), int(info["unsafe_pairs"]))

    def text(self) -> str:
        return (f"t {self.t_s:7.1f} s   coverage {100 * self.coverage:5.1f} %   quality {self.mean_quality:.3f}   "
                f"stitchable {'yes' if self.stitchable else 'NO '}   unsafe {self.unsafe_pairs}")


def _check(out: str, every_s: float, fps: float, width_px: int, filmstrip_frames: int) -> str:
    ext = os.path.splitext(out)[1].lower()
    if ext not in FORMATS:
        raise ArgumentError(f"--out must end in {', '.join(FORMATS)}, got {out!r}", name="out")
    if not (math.isfinite(every_s) and every_s > 0):
        raise ArgumentError(f"--every-s must be a positive number of seconds, got {every_s}", name="every_s")
    if not (math.isfinite(fps) and 1 <= fps <= 120):
        raise ArgumentError(f"--fps must be in 1..120, got {fps}", name="fps")
    if not 64 <= int(width_px) <= MAX_WIDTH_PX:
        raise ArgumentError(f"--width must be in 64..{MAX_WIDTH_PX} px, got {width_px}", name="width")
    if not 1 <= int(filmstrip_frames) <= 24:
        raise ArgumentError(f"--filmstrip-frames must be in 1..24, got {filmstrip_frames}", name="filmstrip_frames")
    return ext


def _stride(env: Any, every_s: float) -> tuple[int, int]:
    """(steps between frames, frames of the whole episode); too many frames → ArgumentError."""
    dt_s = float(env.config["dt_s"])
    stride = max(1, int(round(every_s / dt_s)))
    n_frames = env.max_cycles // stride + 2
    if n_frames > MAX_FRAMES:
        raise ArgumentError(f"--every-s {every_s}: {n_frames} frames for {env.max_cycles} steps, more than "
                            f"{MAX_FRAMES}; take a larger --every-s", name="every_s")
    return stride, n_frames


def _make_env_and_policy(policy: str, task: str, split: str, seed: int | None):
    from .bench.policies import make_policy
    from .evaluate import resolve_policies

    t = tasks.get(task)
    if split not in ("train", "test"):
        raise ArgumentError(f"--split must be train or test, got {split!r}", name="split")
    if seed is None:
        seed = t.test_seeds[0] if split == "test" else t.train_seeds[0]
    env = tasks.make(t, split)
    try:
        observations, infos = env.reset(seed=int(seed))
        [(label, spec)] = resolve_policies([policy])
        return env, make_policy(spec, env, seed=int(seed)), label, int(seed), observations, infos
    except BaseException:
        env.close()
        raise


@dataclass
class _Episode:
    """A task env after reset, its policy, and the frame plan."""

    env: Any
    policy: Any
    seed: int
    observations: Any
    infos: Any
    stride: int
    n_frames: int
    frame_wh: tuple[int, int]


def _episode(policy: str, task: str, seed: int | None, split: str, every_s: float, width_px: int) -> _Episode:
    from ._render import frame_size

    env, pol, _, seed, observations, infos = _make_env_and_policy(policy, task, split, seed)
    try:
        stride, n_frames = _stride(env, every_s)
    except BaseException:
        env.close()
        raise
    w, h = frame_size(*env.engine.area_size_m, int(width_px))
    return _Episode(env, pol, seed, observations, infos, stride, n_frames, (w, h + _hud_px(w)))


def _play(ep: _Episode, width_px: int) -> Iterator[tuple[np.ndarray, HudState]]:
    env, observations, infos = ep.env, ep.observations, ep.infos
    try:
        renderer = Renderer(width_px=int(width_px))
        dt_s = float(env.config["dt_s"])
        step = 0
        renderer.record(env.engine.states)
        yield renderer.frame(env.engine), HudState.from_infos(0.0, infos)
        while env.agents:
            observations, _, _, _, infos = env.step(ep.policy.act(observations))
            step += 1
            renderer.record(env.engine.states)
            if step % ep.stride == 0 or not env.agents:
                yield renderer.frame(env.engine), HudState.from_infos(step * dt_s, infos)
    finally:
        env.close()


def frames(policy: str, task: str, seed: int | None = None, split: str = "test", every_s: float = 5.0,
           width_px: int = 480) -> Iterator[tuple[np.ndarray, HudState]]:
    """Plays the episode and yields ``(rgb frame, hud)`` every ``every_s`` simulated seconds and
    at the last step; the frame has no HUD drawn (see :func:`draw_hud`)."""
    return _play(_episode(policy, task, seed, split, every_s, width_px), width_px)


def _hud_px(width_px: int) -> int:
    return max(18, int(round(_HUD_SHARE * width_px)))


def draw_hud(frame: np.ndarray, hud: HudState) -> np.ndarray:
    """The frame with a dark bar on top carrying ``hud.text()`` (red when unsafe or not stitchable)."""
    from PIL import Image, ImageDraw, ImageFont

    h, w, _ = frame.shape
    bar = _hud_px(w)
    img = Image.new("RGB", (w, h + bar), (12, 12, 16))
    img.paste(Image.fromarray(frame), (0, bar))
    draw = ImageDraw.Draw(img)
    size = max(9, int(bar * 0.6))
    try:
        font: Any = ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has only the fixed bitmap font
        font = ImageFont.load_default()
    text = hud.text()
    while size > 6 and draw.textlength(text, font=font) > w - 8:
        size -= 1
        try:
            font = ImageFont.load_default(size=size)
        except TypeError:
            break
    alarm = hud.unsafe_pairs > 0 or not hud.stitchable
    draw.text((4, (bar - size) // 2), text, fill=(255, 120, 120) if alarm else (235, 235, 235), font=font)
    return np.asarray(img)


def _write_gif(path: str, images: list, fps: float) -> None:
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(round(1000 / fps)), loop=0,
                   optimize=False)


class _Mp4Writer:
    """Pipes RGB frames into ffmpeg (the binary shipped by ``imageio-ffmpeg``)."""

    def __init__(self, path: str, fps: float):
        try:
            import imageio_ffmpeg
        except ImportError:
            raise ArgumentError("--out *.mp4 needs the ffmpeg binary of imageio-ffmpeg: pip install 'swarmcover[video]' "
                                "(or write a .gif)", name="out") from None
        self.exe = imageio_ffmpeg.get_ffmpeg_exe()
        self.path, self.fps = path, fps
        self.proc: subprocess.Popen | None = None

    def write(self, frame: np.ndarray) -> None:
        h, w, _ = frame.shape
        if self.proc is None:
            # yuv420p needs even sides; pad by one pixel where odd.
            self.proc = subprocess.Popen(
                [self.exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}",
                 "-r", f"{self.fps}", "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264",
                 "-pix_fmt", "yuv420p", "-movflags", "+faststart", self.path],
                stdin=subprocess.PIPE)
        assert self.proc.stdin is not None
        self.proc.stdin.write(np.ascontiguousarray(frame, dtype=np.uint8).tobytes())

    def close(self) -> None:
        if self.proc is None:
            return
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        if self.proc.wait() != 0:
            raise RuntimeError(f"ffmpeg failed writing {self.path} (exit {self.proc.returncode})")


def _filmstrip(chosen: list[np.ndarray], path: str, columns: int = 3) -> None:
    """The frames in a grid of ``columns`` per row, left to right, top to bottom."""
    from PIL import Image

    h, w, _ = chosen[0].shape
    gap = 4
    cols = min(columns, len(chosen))
    rows = -(-len(chosen) // cols)
    strip = Image.new("RGB", (cols * w + (cols - 1) * gap, rows * h + (rows - 1) * gap), (255, 255, 255))
    for k, frame in enumerate(chosen):
        r, c = divmod(k, cols)
        strip.paste(Image.fromarray(frame), (c * (w + gap), r * (h + gap)))
    strip.save(path)


class _Thinned:
    """At most ``2·k`` frames spread over the episode: when full, every other one is dropped and
    only every ``keep``-th later frame is taken, so memory is bounded whatever the length."""

    def __init__(self, k: int):
        self.k, self.keep, self.seen = k, 1, 0
        self.frames: list[np.ndarray] = []

    def add(self, frame: np.ndarray) -> None:
        if self.seen % self.keep == 0:
            self.frames.append(frame)
            if len(self.frames) > 2 * self.k:
                self.frames = self.frames[::2]
                self.keep *= 2
        self.seen += 1

    def pick(self, last: np.ndarray) -> list[np.ndarray]:
        """``k`` frames evenly spaced over the kept ones, the episode's last frame included."""
        pool = self.frames if self.frames and self.frames[-1] is last else [*self.frames, last]
        idx = np.unique(np.linspace(0, len(pool) - 1, min(self.k, len(pool))).round().astype(int))
        return [pool[i] for i in idx]


def record(policy: str, task: str, out: str, seed: int | None = None, split: str = "test", every_s: float = 5.0,
           fps: float = 20.0, width_px: int = 480, filmstrip_frames: int = 6) -> dict[str, Any]:
    """Records one episode to ``out`` (.gif, .mp4 or a .png filmstrip); returns a summary dict
    (``out``, ``frames``, ``policy``, ``task``, ``seed``, ``split``, and the last frame's HUD).

    Checks run before the episode: the extension, the numbers, the frame count against
    :data:`MAX_FRAMES` and, for GIF (kept in memory until written), its size against
    :data:`MAX_GIF_BYTES`."""
    ext = _check(out, every_s, fps, width_px, filmstrip_frames)
    writer = _Mp4Writer(f"{out}.part{ext}", fps) if ext == ".mp4" else None
    ep = _episode(policy, task, seed, split, every_s, width_px)
    w, h = ep.frame_wh
    if ext == ".gif" and ep.n_frames * w * h > MAX_GIF_BYTES:
        ep.env.close()
        raise ArgumentError(f"a GIF of {ep.n_frames} frames of {w}x{h} px needs {ep.n_frames * w * h / 1e6:.0f} MB, more than "
                            f"{MAX_GIF_BYTES / 1e6:.0f} MB; take a larger --every-s, a smaller --width or write .mp4",
                            name="every_s")
    tmp = f"{out}.part{ext}"
    gif: list = []
    strip = _Thinned(int(filmstrip_frames))
    n, hud, full = 0, None, None
    try:
        for frame, hud in _play(ep, width_px):
            full = draw_hud(frame, hud)
            n += 1
            if writer is not None:
                writer.write(full)
            elif ext == ".gif":
                from PIL import Image

                gif.append(Image.fromarray(full).quantize(colors=255, method=Image.Quantize.MEDIANCUT))
            else:
                strip.add(full)
        if writer is not None:
            writer.close()
        elif ext == ".gif":
            _write_gif(tmp, gif, fps)
        else:
            _filmstrip(strip.pick(full), tmp)
        os.replace(tmp, out)
    except BaseException:
        if writer is not None and writer.proc is not None and writer.proc.poll() is None:
            writer.proc.kill()
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return {"out": out, "frames": n, "policy": policy, "task": tasks.get(task).name, "split": split, "seed": ep.seed,
            "hud": None if hud is None else dict(hud.__dict__)}
