"""The one seam for parallel work (PSO particles, EA populations, evaluation
sweeps): `executor.map(fn, items)` returns [fn(item) for item in items], in
order, whoever computes it.

    InProcessExecutor      --workers 1 (the default): a plain loop, in this process
    ProcessExecutor        --workers N: N local processes (spawn context)
    RayExecutor            --ray ADDRESS: the workers of a Ray cluster (Ray imported lazily)
    make_executor()        the one the command-line options ask for
    placement_note()       where a Ray run's items ran (nodes), for the commands to print

Results do not depend on the backend or the number of workers, because
nothing here carries state from one item to the next: `fn` must be a pure
function of its item (a study puts a per-item seed IN the item, never a
per-worker one). `fn` and the items must be picklable, so `fn` is a
module-level function or a functools.partial of one.

Processes are spawned, not forked: PyBullet and the ctypes core hold native
state that a fork would share with the parent, and spawn behaves the same on
every platform. Worker start-up (importing numpy, pybullet, the core, and the
simulator's per-process caches) costs about as much as a short simulation,
so it is paid once per worker, not per item: the process pool is started on
the first map() and kept until close(), and Ray keeps a worker process per
CPU for the chunks of every map() (tools/bench_executor.py counts the worker
processes and the first round's surplus; actors, one per CPU, measured no
better: they start processes of their own instead of the ones Ray prestarts).
"""

from __future__ import annotations

import multiprocessing
import os
from collections import Counter
from typing import Any, Callable, Iterable, Protocol, Sequence, TypeVar

from ..errors import CiqrError

T = TypeVar("T")
R = TypeVar("R")

#: Items per task when the caller does not choose: at least four chunks per
#: worker balance uneven item costs against the per-task overhead.
CHUNKS_PER_WORKER = 4


class Executor(Protocol):
    """What a study needs from a backend."""

    #: How many items can run at once (for progress estimates and benchmarks).
    workers: int

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R]:
        """[fn(item) for item in items], in order. An exception in fn propagates."""
        ...

    def close(self) -> None:
        """Release the workers (idempotent)."""
        ...


def default_chunksize(n_items: int, workers: int) -> int:
    """Items per task: floor(n / (CHUNKS_PER_WORKER * workers)), at least 1.

    Rounded down, so a chunk is never more than 1/CHUNKS_PER_WORKER of a
    worker's share and the worker that finishes last is at most one chunk
    behind. Rounded up, a PSO iteration's 10 particles on 2 workers went in
    chunks of 2: 3 chunks (6 particles) on one worker, 2 on the other, in
    every iteration, and the paper's design kept its 2 workers busy 89 % of
    the time (96 % in chunks of 1)."""
    return max(1, n_items // (CHUNKS_PER_WORKER * max(1, workers)))


def chunks(items: Sequence[T], size: int) -> list[list[T]]:
    """`items` cut into consecutive lists of `size` (the last may be shorter)."""
    return [list(items[i:i + size]) for i in range(0, len(items), size)]


def _map_chunk(fn: Callable[[T], R], chunk: list[T]) -> list[R]:
    return [fn(item) for item in chunk]


class _ContextManaged:
    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc) -> None:
        # After an error or Ctrl-C the workers' results are not wanted: stop
        # them rather than wait for their queue to drain.
        if exc_type is None:
            self.close()
        else:
            self.terminate()

    def terminate(self) -> None:
        self.close()


class InProcessExecutor(_ContextManaged):
    """A loop in the calling process: no pickling, exceptions with their full traceback."""

    workers = 1

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R]:
        return [fn(item) for item in items]

    def close(self) -> None:
        pass


class ProcessExecutor(_ContextManaged):
    """`workers` local processes (multiprocessing, spawn context), started on first use."""

    def __init__(self, workers: int, chunksize: int | None = None) -> None:
        if workers < 1:
            raise CiqrError(f"--workers must be at least 1 (got {workers})")
        if chunksize is not None and chunksize < 1:
            raise CiqrError(f"chunk size must be at least 1 (got {chunksize})")
        self.workers = workers
        self.chunksize = chunksize
        self._pool = None

    def _started_pool(self):
        if self._pool is None:
            self._pool = multiprocessing.get_context("spawn").Pool(self.workers)
        return self._pool

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R]:
        items = list(items)
        if not items:
            return []
        size = self.chunksize or default_chunksize(len(items), self.workers)
        # Pool.map keeps the order of the items whatever order they finish in.
        return self._started_pool().map(fn, items, chunksize=size)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
            self._pool = None

    def terminate(self) -> None:
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None


#: Ray's switch for a cluster of one machine (documented for Windows and macOS,
#: where it is the default). Off, Ray keeps a node's address 127.0.0.1 when
#: given 127.0.0.1; on (Linux's default), it replaces 127.0.0.1 with the
#: machine's interface address, which other machines can reach.
RAY_ONE_MACHINE_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
LOOPBACK_HOSTS = ("127.0.0.1", "localhost")
#: Forwarded to the workers of a cluster on this machine only: on another
#: machine a path of this one names nothing (there the installed package's
#: own native files are used).
NATIVE_ENV_VARS = ("CIQR_CORE_LIB", "CIQR_SIM_LIB", "CIQR_FW_POSIX")


def on_this_machine(address: str) -> bool:
    """Whether a --ray address names a cluster on this machine only ("local", 127.0.0.1:PORT)."""
    if address == "local":
        return True
    host = address.removeprefix("ray://").rsplit(":", 1)[0].strip("[]")
    return host in LOOPBACK_HOSTS


def _import_ray(loopback: bool = False):
    if loopback:
        # Read by ray at import; ray's constant is set as well in case ray is imported already.
        os.environ[RAY_ONE_MACHINE_ENV] = "0"
    try:
        import ray
    except ImportError:
        raise CiqrError("--ray needs Ray, which is not installed: pip install ray ('ray[client]' for a "
                        "ray://HOST:PORT address), or run on local processes with --workers N") from None
    if loopback:
        from ray._private import ray_constants
        ray_constants.ENABLE_RAY_CLUSTER = False
    return ray


def _map_chunk_on_node(fn: Callable[[T], R], chunk: list[T]) -> tuple[str, list[R]]:
    """A Ray task: (the node id it ran on, [fn(item) for item in chunk])."""
    import ray

    return ray.get_runtime_context().get_node_id(), _map_chunk(fn, chunk)


class RayExecutor(_ContextManaged):
    """The workers of a Ray cluster at `address` ("auto", "HOST:PORT",
    "ray://host:10001", or "local" to start a private one-node cluster).

    The cluster's nodes must run the same ciqr package (one wheel, one Python
    for all nodes): each worker loads the native files of its own installed
    package. A cluster on this machine (local, 127.0.0.1:PORT) stays on
    127.0.0.1 and gets this process's CIQR_* native-file variables.
    """

    def __init__(self, address: str, chunksize: int | None = None) -> None:
        if not address:
            raise CiqrError("--ray needs a cluster address (auto, HOST:PORT, ray://HOST:PORT or local)")
        loopback = on_this_machine(address)
        self._ray = ray = _import_ray(loopback)
        env = {name: os.environ[name] for name in NATIVE_ENV_VARS if loopback and name in os.environ}
        # A new local instance, never one found through /tmp/ray (another user's).
        options = dict(include_dashboard=False) if address == "local" else {}
        try:
            ray.init(address=address, ignore_reinit_error=True, log_to_driver=False,
                     runtime_env={"env_vars": env} if env else None, **options)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise CiqrError(f"cannot connect to the Ray cluster at {address}: {exc}".splitlines()[0]) from None
        self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self.chunksize = chunksize
        self._remote_chunk = ray.remote(_map_chunk_on_node)
        #: Items run on each node (node id -> count), over every map() so far.
        self.items_per_node: Counter[str] = Counter()

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R]:
        items = list(items)
        if not items:
            return []
        size = self.chunksize or default_chunksize(len(items), self.workers)
        fn_ref = self._ray.put(fn)
        futures = [self._remote_chunk.remote(fn_ref, chunk) for chunk in chunks(items, size)]
        results: list[R] = []
        for node_id, chunk_results in self._ray.get(futures):  # ray.get on a list keeps the list's order
            self.items_per_node[node_id] += len(chunk_results)
            results.extend(chunk_results)
        return results

    def close(self) -> None:
        if self._ray is not None and self._ray.is_initialized():
            self._ray.shutdown()
        self._ray = None


def placement_note(executor: Any) -> str | None:
    """One line saying where a Ray executor's items ran, or None for other executors."""
    per_node = getattr(executor, "items_per_node", None)
    if not per_node:
        return None
    nodes = ", ".join(f"{node_id[:12]} {count}" for node_id, count in sorted(per_node.items()))
    return f"ray: {sum(per_node.values())} items on {len(per_node)} node(s): {nodes}"


def make_executor(workers: int = 1, ray_address: str | None = None,
                  chunksize: int | None = None) -> Any:
    """The executor the command-line options name: --ray wins over --workers."""
    if ray_address:
        return RayExecutor(ray_address, chunksize)
    if workers < 1:
        raise CiqrError(f"--workers must be at least 1 (got {workers})")
    if workers == 1:
        return InProcessExecutor()
    return ProcessExecutor(workers, chunksize)
