"""The progress bar of a benchmark run: tqdm over simulation steps, or a plain counter."""

from __future__ import annotations

import sys
import time

__all__ = ["ProgressBar"]


class ProgressBar:
    """tqdm over simulation steps when available, else a plain counter on stderr."""

    def __init__(self, total: int, enabled: bool = True):
        self.total = total
        self.done = 0
        self.enabled = enabled
        self.label = ""
        self._tqdm = None
        self._last_print = 0.0
        if enabled:
            try:
                from tqdm import tqdm

                self._tqdm = tqdm(total=total, unit="step", unit_scale=True, dynamic_ncols=True, file=sys.stderr)
            except ImportError:
                self._tqdm = None

    def describe(self, label: str) -> None:
        self.label = label
        if self._tqdm is not None:
            self._tqdm.set_description(label)
        elif self.enabled:
            self._print(force=True)

    def update(self, k: int) -> None:
        if k <= 0:
            return
        self.done += k
        if self._tqdm is not None:
            self._tqdm.update(k)
        elif self.enabled:
            self._print()

    def _print(self, force: bool = False) -> None:
        now = time.monotonic()
        if force or now - self._last_print > 2.0:
            self._last_print = now
            pct = 100.0 * self.done / self.total if self.total else 100.0
            print(f"[{pct:5.1f}%] {self.done}/{self.total} steps  {self.label}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self._tqdm is not None:
            self._tqdm.close()
        elif self.enabled:
            self._print(force=True)
