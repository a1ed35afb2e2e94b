"""Episodes on worker processes (``run_suite(..., jobs=K)``, ``swarmcover bench --jobs K``).

Workers are spawned (no fork after threads: tqdm's monitor) and ignore SIGINT: a Ctrl-C in a
terminal reaches the whole process group, and only the parent should react to it. On any
exception, KeyboardInterrupt included, the parent terminates the pool, so an interrupted bench
exits at once with one message and no worker tracebacks.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import queue as queue_mod
import signal
from collections.abc import Iterator
from typing import Any

from .progress import ProgressBar
from .runner import run_episode

__all__ = ["run_parallel"]

_WORKER_QUEUE: Any = None

# How often the parent wakes to forward worker progress to the bar (seconds).
_POLL_S = 0.25


def _worker_init(queue: Any) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    global _WORKER_QUEUE
    _WORKER_QUEUE = queue


def _worker_progress(k: int) -> None:
    _WORKER_QUEUE.put(k)


def _worker_run(env_kwargs: dict[str, Any], policy: Any, seed: int, keep: bool) -> dict[str, Any]:
    return run_episode(env_kwargs, policy, seed, record=keep, progress=_worker_progress, progress_every=500)


def _block_sigint() -> Any:
    """Blocks SIGINT in this thread; returns the previous mask (None where unsupported).

    Workers are spawned while it is blocked: the mask survives fork and exec, so a Ctrl-C
    during a worker's start-up (before its initializer runs) cannot raise there, and in the
    parent it stays pending until :func:`_restore_mask` delivers it.
    """
    if not hasattr(signal, "pthread_sigmask"):
        return None
    return signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})


def _restore_mask(mask: Any) -> None:
    if mask is not None:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def _drain(q: Any, bar: ProgressBar) -> None:
    """Forwards the progress messages waiting in ``q`` to ``bar``."""
    while True:
        try:
            bar.update(q.get_nowait())
        except queue_mod.Empty:
            return


@contextlib.contextmanager
def managed_pool(ctx: Any, jobs: int, initializer: Any, initargs: tuple = ()) -> Iterator[Any]:
    """A process pool whose workers start with SIGINT blocked (a Ctrl-C reaches the parent
    only, also one pressed while they start), closed after the body, terminated if it raises."""
    mask = _block_sigint()
    try:
        pool = ctx.Pool(jobs, initializer=initializer, initargs=initargs)
    except BaseException:
        _restore_mask(mask)
        raise
    try:
        _restore_mask(mask)  # a Ctrl-C pressed while the workers started is raised here
        yield pool
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()


def run_parallel(specs, horizons, bar: ProgressBar, on_result, jobs: int) -> list[dict[str, Any]]:
    """Runs ``specs`` (as built by ``run_suite``) on ``jobs`` processes; results in spec order."""
    ctx = multiprocessing.get_context("spawn")
    q = ctx.Queue()
    bar.describe(f"{len(specs)} runs on {jobs} processes")
    with managed_pool(ctx, jobs, _worker_init, (q,)) as pool:
        results = _collect(pool, specs, horizons, bar, q, on_result)
    _drain(q, bar)  # progress sent just before the last results
    bar.update(bar.total - bar.done)  # messages still in the queue's pipe at shutdown
    return results


def _collect(pool: Any, specs, horizons, bar: ProgressBar, q: Any, on_result) -> list[dict[str, Any]]:
    pending = {i: pool.apply_async(_worker_run, (env_kwargs, p, s, keep)) for i, (env_kwargs, p, s, keep, _) in enumerate(specs)}
    results: list[dict[str, Any] | None] = [None] * len(specs)
    while pending:
        try:
            bar.update(q.get(timeout=_POLL_S))
        except queue_mod.Empty:
            pass
        _drain(q, bar)
        for i in [i for i, job in pending.items() if job.ready()]:
            res = pending.pop(i).get()  # re-raises a worker's exception
            results[i] = res
            bar.update(horizons[specs[i][0]["n_drones"]] - res["metrics"]["steps"])
            if on_result is not None:
                on_result(res)
    return [r for r in results if r is not None]
