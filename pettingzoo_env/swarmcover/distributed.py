"""Episodes as Ray tasks: ``swarmcover evaluate --ray ADDRESS`` and ``swarmcover bench --ray ADDRESS``.

Each episode is one task (``num_cpus=1``; a task whose worker process or node dies is retried up
to :data:`MAX_RETRIES` times, an exception raised by the episode itself is not). Finished
episodes come back one by one (``ray.wait``) and go to the same callback as on the local path,
so ``evaluate`` writes them into ``OUT/episodes.json`` as they finish and a rerun resumes. A
learned model (a policy factory with ``payload()``, e.g. a saved SB3 model or an RLlib
checkpoint) is put into the object store once (``ray.put``) and every task of that policy gets
the reference, not a copy of the file. Results are those of the local path, bit for bit: an
episode depends only on its task, policy and seed.

Every node needs swarmcover (and torch for learned models) installed in the Python it runs
Ray with; nothing is shipped besides the models (README, "Running on a real cluster").
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from .errors import ArgumentError

__all__ = ["MAX_RETRIES", "TASK_NAME", "UNSHARE", "LocalCluster", "connect", "map_unordered", "node_counts",
           "node_counts_text", "isolation_error", "loopback_up", "interfaces"]

#: How often a task is re-run after its worker process (or node) died.
MAX_RETRIES = 3

#: The tasks' name (a worker running one has the process title ``ray::swarmcover_episode``).
TASK_NAME = "swarmcover_episode"

#: The ``ray`` extra, for the messages.
INSTALL = 'pip install "swarmcover[ray]"'


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as e:
        raise ArgumentError(f"--ray needs Ray: {INSTALL} ({e})", name="ray") from None
    return ray


@contextlib.contextmanager
def connect(address: str) -> Iterator[Any]:
    """Joins the Ray cluster at ``address`` (``auto``: the one ``ray start`` runs on this machine,
    or ``RAY_ADDRESS``); yields the ``ray`` module. A driver already connected is reused and left
    connected; one this call connected is disconnected afterwards."""
    if not isinstance(address, str) or not address.strip():
        raise ArgumentError(f"--ray must be 'auto' or a cluster address HOST:PORT, got {address!r}", name="ray")
    ray = _import_ray()
    if ray.is_initialized():
        yield ray
        return
    try:
        ray.init(address=address.strip(), log_to_driver=False, logging_level="WARNING")
    except (ConnectionError, RuntimeError, ValueError) as e:
        raise ArgumentError(f"--ray {address}: cannot join a Ray cluster there ({type(e).__name__}: {e})", name="ray") from None
    try:
        yield ray
    finally:
        ray.shutdown()


def _run_remote(fn: Callable[..., Any], args: tuple, payload: Any) -> tuple[Any, str]:
    """Runs in a Ray worker: ``fn(*args, payload)``; returns the result and the node it ran on."""
    import ray

    return fn(*args, payload), ray.get_runtime_context().get_node_id()


def _shipped(ray: Any, policies: Sequence[Any]) -> dict[int, Any]:
    """``ray.put`` of each distinct model's payload, by ``id`` of its factory."""
    refs: dict[int, Any] = {}
    for p in policies:
        if id(p) not in refs and callable(getattr(p, "payload", None)):
            refs[id(p)] = ray.put(p.payload())
    return refs


def map_unordered(
    address: str,
    fn: Callable[..., Any],
    jobs: Sequence[tuple[tuple, Any]],
    on_result: Callable[[int, Any], None],
) -> dict[str, int]:
    """Runs ``fn(*args, payload)`` for every ``(args, policy)`` of ``jobs`` as a Ray task and
    calls ``on_result(index, result)`` in completion order; returns episodes per node id.

    ``payload`` is the object-store copy of ``policy.payload()`` for policies that have one
    (``None`` otherwise), fetched by Ray before ``fn`` runs. On any exception (a failed episode,
    a task out of retries, Ctrl-C) the tasks not finished are cancelled and it is re-raised.
    """
    with connect(address) as ray:
        remote = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(_run_remote).options(name=TASK_NAME)
        refs = _shipped(ray, [policy for _, policy in jobs])
        pending = {remote.remote(fn, args, refs.get(id(policy))): i for i, (args, policy) in enumerate(jobs)}
        counts: dict[str, int] = {}
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                index = pending.pop(ready[0])
                result, node = _get(ray, ready[0])
                counts[node] = counts.get(node, 0) + 1
                on_result(index, result)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
        return counts


def _get(ray: Any, ref: Any) -> Any:
    """``ray.get``; a task that ran out of retries becomes a RuntimeError saying so (an episode's
    own exception comes back as Ray's subclass of it, e.g. a ValueError)."""
    from ray.exceptions import NodeDiedError, RayError, RayTaskError, WorkerCrashedError

    try:
        return ray.get(ref)
    except RayTaskError:
        raise
    except (WorkerCrashedError, NodeDiedError) as e:
        raise RuntimeError(f"an episode's Ray worker died {MAX_RETRIES + 1} times: {e}") from None
    except RayError as e:
        raise RuntimeError(f"Ray could not run an episode: {type(e).__name__}: {e}") from None


def node_counts_text(counts: dict[str, int]) -> str:
    """``"3 + 2 episodes on 2 nodes"`` for the log."""
    parts = sorted(counts.values(), reverse=True)
    return f"{' + '.join(str(c) for c in parts)} episodes on {len(parts)} Ray node{'s' if len(parts) != 1 else ''}"


def node_counts(counts: dict[str, int]) -> list[int]:
    """Episodes per node, most first (node ids are random; the shape is what tests check)."""
    return sorted(counts.values(), reverse=True)


class LocalCluster:
    """A Ray cluster of ``nodes`` nodes on this machine, all on 127.0.0.1: ``ray start --head
    --port PORT`` then ``ray start --address 127.0.0.1:PORT`` for each further node (``--block``,
    so each node's processes belong to one command), dashboard off, session files under
    ``temp_dir``. Each node is a process group of its own in the caller's session (a session of
    its own would also give it a CPU-scheduler autogroup of its own: docs/decisions.md).
    :meth:`stop` ends exactly those processes (SIGTERM to each command, which stops its node;
    SIGKILL to its process group after ``timeout_s``). A context manager.

    Ray's GCS server and raylets listen on every interface whatever ``--node-ip-address`` says
    (measured with ray 2.60): run it inside a network namespace with only loopback (``unshare
    --net``, as tests/test_ray.py does) when nothing may be reachable from outside.
    """

    def __init__(self, nodes: int = 2, cpus_per_node: int = 1, port: int = 6390, temp_dir: str | None = None,
                 timeout_s: float = 120.0):
        import tempfile

        if nodes < 1 or cpus_per_node < 1:
            raise ArgumentError(f"need at least one node and one CPU per node, got {nodes}, {cpus_per_node}", name="nodes")
        self.nodes, self.cpus_per_node, self.port = int(nodes), int(cpus_per_node), int(port)
        self.temp_dir = temp_dir or tempfile.mkdtemp(prefix="scray")  # short: Ray's socket paths are limited
        self.timeout_s = float(timeout_s)
        self.address = f"127.0.0.1:{self.port}"
        self.procs: list[subprocess.Popen] = []

    def start(self) -> LocalCluster:
        """Starts the nodes one after the other, each once the previous one is up."""
        try:
            self._start_node(["--head", "--port", str(self.port), "--include-dashboard=false", "--temp-dir", self.temp_dir])
            for _ in range(1, self.nodes):
                self._start_node(["--address", self.address])
        except BaseException:
            self.stop()
            raise
        return self

    def _start_node(self, args: list[str]) -> None:
        """``ray start ARGS --block``; returns when it says it blocks (the node is registered)."""
        log = os.path.join(self.temp_dir, f"node{len(self.procs)}.log")
        cmd = [os.path.join(os.path.dirname(sys.executable), "ray"), "start", *args, "--node-ip-address", "127.0.0.1",
               "--num-cpus", str(self.cpus_per_node), "--disable-usage-stats", "--block"]
        with open(log, "w") as out:
            proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, process_group=0)
        self.procs.append(proc)
        deadline = time.monotonic() + self.timeout_s
        while time.monotonic() < deadline:
            with open(log) as f:
                text = f.read()
            if "will now block" in text:
                return
            if proc.poll() is not None:
                raise RuntimeError(f"ray start exited with {proc.returncode}: {text[-2000:]}")
            time.sleep(0.5)
        raise RuntimeError(f"ray start did not come up in {self.timeout_s:.0f} s (log: {log})")

    def stop(self) -> None:
        """Stops every node this cluster started (newest first); idempotent."""
        for p in reversed(self.procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + self.timeout_s
        for p in reversed(self.procs):
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(p.pid, signal.SIGKILL)  # anything of that node still running
        self.procs = [p for p in self.procs if p.poll() is None]

    def __enter__(self) -> LocalCluster:
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()


#: Runs a command in new user and network namespaces: only a loopback interface, so nothing a
#: local cluster listens on is reachable from outside (util-linux ``unshare``; no root needed
#: where unprivileged user namespaces are allowed).
UNSHARE = ("unshare", "--user", "--map-root-user", "--net", "--")


def isolation_error() -> str | None:
    """Why :data:`UNSHARE` cannot run here (None when it can)."""
    import shutil

    if shutil.which(UNSHARE[0]) is None:
        return "no `unshare` command (util-linux)"
    probe = subprocess.run([*UNSHARE, sys.executable, "-c", "pass"], capture_output=True, text=True)
    return None if probe.returncode == 0 else f"`unshare --user --net` failed: {probe.stderr.strip() or probe.returncode}"


def loopback_up() -> None:
    """Brings ``lo`` up (a new network namespace starts with it down); harmless when it is up."""
    import fcntl
    import socket
    import struct

    iff_up, iff_loopback, iff_running, siocsifflags = 0x1, 0x8, 0x40, 0x8914
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s, contextlib.suppress(OSError):
        fcntl.ioctl(s, siocsifflags, struct.pack("16sH14x", b"lo", iff_up | iff_loopback | iff_running))


def interfaces() -> list[str]:
    """The network interfaces this process sees (``["lo"]`` inside :data:`UNSHARE`)."""
    import socket

    return sorted(name for _, name in socket.if_nameindex())
