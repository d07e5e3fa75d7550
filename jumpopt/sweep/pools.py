"""Where a sweep's tasks run: a pool of worker processes, a Dask cluster, or this process.

Each pool is a context manager yielding a :class:`WorkerPool`: ``submit(fn, arg)`` returning a
:class:`concurrent.futures.Future`, and the number of tasks that run at once. The sweep loop
(:mod:`jumpopt.sweep.runner`) is the same for all of them.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import importlib
import multiprocessing
import re
import socket
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from ..errors import ProblemError
from ..forking import (
    fork_is_safe,
    forked_pool,
    process_is_owned,
    single_threaded_children,
    stop_pool,
    usable_cores,
)

EXECUTORS = ("process", "dask", "serial")
#: How long [s] a Dask scheduler may take to accept a connection and answer its handshake.
SCHEDULER_TIMEOUT = 10.0
_SCHEDULER_ADDRESS = re.compile(r"^(?P<scheme>tcp|tls)://(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]+)"
                                r":(?P<port>[0-9]{1,5})$")


#: How long [s] a dead worker process may leave its pool's futures pending before
#: :func:`_unsticker` breaks the pool (the executor notices a death within milliseconds, unless
#: the worker died while sending its result).
STUCK_AFTER = 3.0


@dataclass(frozen=True)
class WorkerPool:
    """A place to run tasks: ``submit(fn, arg)`` returns a concurrent future; ``capacity`` is the
    number of tasks that run at once; ``queued`` how many more may wait queued in front of the
    workers, so that a worker that finishes one starts the next without waiting for this
    process to hear of it (those of a process pool run in the order submitted); ``watch()``,
    called by the sweep loop whenever no task has finished for a second, breaks a pool that a
    dead worker has left stuck (its pending futures then raise
    :class:`concurrent.futures.process.BrokenProcessPool`)."""

    submit: Callable[..., concurrent.futures.Future]
    capacity: int
    watch: Callable[[], None] = lambda: None
    queued: int = 0


@contextlib.contextmanager
def process_pool(workers: int) -> Iterator[WorkerPool]:
    """``workers`` spawned processes (they import jumpopt from this process's ``sys.path``),
    each single-threaded (:func:`~jumpopt.forking.single_threaded_children`); or the workers
    :func:`workers_started_ahead` started (spawned or forked) when they are as many."""
    started = _take_ahead(workers)
    with single_threaded_children(), started or _spawned_pool(workers) as pool:
        yield WorkerPool(submit=pool.submit, capacity=workers, watch=_unsticker(pool),
                         queued=workers)


def worker_count(workers: int | None) -> int:
    """The number of workers a pool gets for ``workers`` (None: one per core this process may run
    on, :func:`~jumpopt.forking.usable_cores`)."""
    return workers or usable_cores()


class _SpawnedPool(concurrent.futures.ProcessPoolExecutor):
    """A pool of spawned workers, which it starts as tasks arrive: a worker process the system
    refuses to start (no process or memory left) is a :class:`~jumpopt.errors.ProblemError`
    naming ``workers``, not the system's OSError (a sweep stops there, its finished points
    saved)."""

    def submit(self, function: Callable[..., Any], /, *args: Any,
               **kwargs: Any) -> concurrent.futures.Future:
        try:
            return super().submit(function, *args, **kwargs)
        except OSError as exc:
            raise ProblemError(f"workers: the system refused to start a worker process "
                               f"({exc.strerror or exc}); ask for fewer (--workers) or free "
                               "resources") from None


def _spawned_pool(workers: int) -> concurrent.futures.ProcessPoolExecutor:
    return _SpawnedPool(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))


#: The pool :func:`workers_started_ahead` started and no :func:`process_pool` has taken yet, with
#: its number of workers.
_ahead: tuple[concurrent.futures.ProcessPoolExecutor, int] | None = None


@contextlib.contextmanager
def workers_started_ahead(executor: str, workers: int | None, scheduler: str | None = None,
                          preload: tuple[str, ...] = ()) -> Iterator[None]:
    """Start the worker processes of a sweep now, so that they are ready when its first
    :func:`process_pool` of as many workers takes them. On exit, workers that no pool took are
    stopped. Only for the process executor (``executor`` and ``scheduler`` as for
    :func:`worker_pool`; ``workers`` defaults to the cores).

    * By default the workers are spawned and each imports the modules ``preload``, so that they
      import jumpopt while this process still imports it and reads the sweep (a worker takes
      about 0.6 s of CPU to import jumpopt).
    * In a command's own process (:func:`~jumpopt.forking.owned_process`), where numpy is not
      imported yet and :func:`~jumpopt.forking.fork_is_safe`, this process imports ``preload``
      itself (a module that is not installed is skipped: the task that needs it reports that),
      single-threaded, and, if the imports started no thread, forks the workers from itself: they
      start with everything imported and do not import it again, about 1 s of CPU less for two
      workers on a 2-core machine, where the three processes' imports otherwise compete for the
      cores (the ``jumpopt sweep`` and ``jumpopt robustness`` commands). A pool started later
      (after a worker died) is spawned.
    * Where the system refuses a fork (no process or memory left), the workers that started are
      stopped and the pool is spawned instead; where it refuses those too, a
      :class:`~jumpopt.errors.ProblemError` names ``workers``.

    The commands open this before they import the rest of their machinery.
    """
    global _ahead
    if executor != "process" or scheduler is not None or (workers is not None and workers < 1):
        yield
        return
    count = worker_count(workers)
    with single_threaded_children():
        pool = None
        if process_is_owned() and "numpy" not in sys.modules and fork_is_safe():
            for name in preload:
                with contextlib.suppress(ImportError):     # an optional extra: its own error later
                    importlib.import_module(name)
            if fork_is_safe():                             # the imports started no thread
                pool = _started(forked_pool(count), count, ())
        if pool is None:
            pool = _started(_spawned_pool(count), count, preload)
            if pool is None:
                raise ProblemError(f"workers: the system refused to start {count} worker "
                                   f"processes; ask for fewer (--workers) or free resources")
    _ahead = (pool, count)
    try:
        yield
    finally:
        if _take_ahead(count) is pool:
            _stop(pool)


def _started(pool: concurrent.futures.ProcessPoolExecutor, count: int,
             preload: tuple[str, ...]) -> concurrent.futures.ProcessPoolExecutor | None:
    """``pool`` with its ``count`` workers started, each importing ``preload`` first; None, the
    workers that did start stopped, where the system refused one (no process or memory left)."""
    try:
        for _ in range(count):                    # one task each: the pool starts them all now
            pool.submit(_import_modules, preload)
    except (OSError, ProblemError):             # a spawned pool says ProblemError (_SpawnedPool)
        _stop(pool)
        return None
    return pool


def _take_ahead(workers: int) -> concurrent.futures.ProcessPoolExecutor | None:
    """The pool started ahead if it has ``workers`` workers (then no longer waiting), else None
    (a pool of another size is stopped)."""
    global _ahead
    if _ahead is None:
        return None
    (pool, count), _ahead = _ahead, None
    if count == workers:
        return pool
    _stop(pool)
    return None


def _import_modules(names: tuple[str, ...]) -> None:
    """A worker's first task: import the modules ``names`` (those of the tasks to come)."""
    for name in names:
        importlib.import_module(name)


def _stop(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """Shut ``pool`` down without waiting for its workers to finish their imports
    (:func:`~jumpopt.forking.stop_pool`, within :data:`STUCK_AFTER` seconds)."""
    stop_pool(pool, STUCK_AFTER)


def _unsticker(pool: concurrent.futures.ProcessPoolExecutor) -> Callable[[], None]:
    """The ``watch`` of a process pool.

    A worker killed (by the OOM killer, a signal) while it sends its result leaves a partial
    message in the result pipe: the executor's thread then waits for the rest of it for ever, the
    pool never breaks, and its other workers block on the pipe's lock the dead one held. Once a
    worker has been dead for :data:`STUCK_AFTER` seconds, this kills the others and closes the
    parent's end of the pipe, so the waiting read ends (end of file) and the executor breaks the
    pool as it does for any death; the sweep then retries the lost tasks in a new pool. (It reads
    two private attributes of :class:`~concurrent.futures.ProcessPoolExecutor`; where they are
    missing it does nothing.)
    """
    first_seen: list[float] = []

    def watch() -> None:
        processes = list((getattr(pool, "_processes", None) or {}).values())
        if not any(process.exitcode is not None for process in processes):
            first_seen.clear()
            return
        if not first_seen:
            first_seen.append(time.monotonic())
        if time.monotonic() - first_seen[0] < STUCK_AFTER:
            return
        for process in processes:
            if process.exitcode is None:
                process.kill()
        for process in processes:
            process.join(STUCK_AFTER)
        writer = getattr(getattr(pool, "_result_queue", None), "_writer", None)
        if writer is not None:
            writer.close()

    return watch


@contextlib.contextmanager
def serial_pool() -> Iterator[WorkerPool]:
    """Run each task in this process when submitted (for debugging)."""

    def submit(function: Callable[..., Any], *args: Any) -> concurrent.futures.Future:
        future: concurrent.futures.Future = concurrent.futures.Future()
        future.set_result(function(*args))
        return future

    yield WorkerPool(submit=submit, capacity=1)


def check_scheduler(address: str, timeout: float = SCHEDULER_TIMEOUT) -> None:
    """Refuse (:class:`ProblemError`) a scheduler address that is not ``tcp://HOST:PORT`` (or
    ``tls://``), and a ``tcp`` scheduler that does not accept a connection and start the Dask
    handshake within ``timeout`` seconds (a Dask server speaks first on a new connection)."""
    match = _SCHEDULER_ADDRESS.match(address)
    if match is None or not 0 < int(match["port"]) < 65536:
        raise ProblemError(f"--scheduler {address[:100]!r}: not a Dask scheduler address; write "
                           "tcp://HOST:PORT (e.g. tcp://10.0.0.5:8786)")
    if match["scheme"] != "tcp":
        return
    host = match["host"].strip("[]")
    try:
        with socket.create_connection((host, int(match["port"])), timeout=timeout) as probe:
            probe.settimeout(timeout)
            answered = probe.recv(1)
    except TimeoutError:
        raise ProblemError(f"--scheduler {address}: no Dask handshake within {timeout:g} s (is "
                           "it a Dask scheduler?)") from None
    except OSError as exc:
        raise ProblemError(f"--scheduler {address}: cannot reach the Dask scheduler "
                           f"({exc.strerror or exc})") from None
    if not answered:
        raise ProblemError(f"--scheduler {address}: closed the connection without a Dask "
                           "handshake (is it a Dask scheduler?)")


@contextlib.contextmanager
def dask_pool(workers: int, scheduler: str | None,
              timeout: float = SCHEDULER_TIMEOUT) -> Iterator[WorkerPool]:
    """A Dask cluster: the scheduler at ``scheduler`` (``tcp://host:port``), or a local cluster
    of ``workers`` single-threaded worker processes."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ProblemError("the dask executor needs Dask distributed: "
                           "pip install 'jumpopt[distributed]'") from None
    with contextlib.ExitStack() as stack:
        if scheduler is None:
            cluster = stack.enter_context(LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None))
            client = stack.enter_context(Client(cluster))
        else:
            check_scheduler(scheduler, timeout)
            try:
                client = stack.enter_context(Client(scheduler, timeout=f"{timeout}s"))
            except (OSError, TimeoutError) as exc:
                raise ProblemError(f"--scheduler {scheduler}: cannot reach the Dask scheduler "
                                   f"({exc})") from None
        capacity = max(1, sum(client.nthreads().values()))
        executor = client.get_executor(pure=False)
        yield WorkerPool(submit=executor.submit, capacity=capacity, queued=capacity)


@contextlib.contextmanager
def worker_pool(executor: str, workers: int | None, scheduler: str | None,
                scheduler_timeout: float = SCHEDULER_TIMEOUT) -> Iterator[WorkerPool]:
    """The pool for ``executor`` (one of :data:`EXECUTORS`); ``workers`` defaults to the cores;
    ``scheduler_timeout`` [s] bounds the wait for a Dask scheduler (:func:`check_scheduler`)."""
    if scheduler is not None and executor != "dask":
        executor = "dask"
    if executor not in EXECUTORS:
        raise ProblemError(f"executor: unknown executor {executor!r}; valid ones are "
                           f"{list(EXECUTORS)}")
    if workers is not None and workers < 1:
        raise ProblemError(f"workers: must be at least 1, got {workers}")
    count = worker_count(workers)
    if executor == "serial":
        pool = serial_pool()
    elif executor == "dask":
        pool = dask_pool(count, scheduler, scheduler_timeout)
    else:
        pool = process_pool(count)
    with pool as ready:
        yield ready
