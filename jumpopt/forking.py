"""Worker processes forked from this one: when it is safe, how threads are kept out, a runner
of independent jobs (a command's figures) on forked copies of this process, and a value computed
ahead in one (:func:`computed_ahead`: a whole jump's push-off, while its NLP is built).

A forked process starts as a copy of this one, with everything imported and every object the
jobs use, so nothing but their results is sent between processes. It is safe only where this
process has no other thread (:func:`fork_is_safe`) and where the caller owns the process: the
``jumpopt`` commands, which open :func:`owned_process` for their whole run, never a library
call inside someone else's program.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any, Generic, TypeVar

if TYPE_CHECKING:
    import concurrent.futures

T = TypeVar("T")

#: Thread-count variables set to 1 for processes started from here (see
#: :func:`single_threaded_children`).
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def single_threaded_children() -> Iterator[None]:
    """While open, processes started from here run their OpenMP and BLAS code on one thread
    (the variables of :data:`THREAD_VARIABLES` that the user has not set are set to 1).

    Each worker solves one point at a time, so the parallelism is across processes; threads
    inside each worker only contend for the same cores (as Dask's nanny, which does the same).
    Libraries loaded while it is open, in this process too, read the variables once as they load
    (numpy's BLAS; CasADi's, which IPOPT's MUMPS calls): a command that opens it before numpy is
    imported (:func:`owned_process`) runs single-threaded itself. Its own numerics lose nothing
    by that here (IPOPT's BLAS runs one thread anyway, see :mod:`jumpopt.blas`; the rest is
    small).
    """
    added = [name for name in THREAD_VARIABLES if name not in os.environ]
    os.environ.update(dict.fromkeys(added, "1"))
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


#: Whether this process is a command's own (:func:`owned_process`): only then may
#: :func:`run_jobs` fork it.
_owned = False


@contextlib.contextmanager
def owned_process() -> Iterator[None]:
    """For a command's whole run, opened before numpy is imported: this process is the command's
    own, so :func:`run_jobs` and :func:`jumpopt.sweep.pools.workers_started_ahead` may fork
    workers from it, and its numerical libraries load single-threaded
    (:func:`single_threaded_children`) so that no library thread stands in the way
    (:func:`fork_is_safe`)."""
    global _owned
    previous = _owned
    with single_threaded_children():
        _owned = True
        try:
            yield
        finally:
            _owned = previous


def process_is_owned() -> bool:
    """Whether this process is a command's own (inside :func:`owned_process`)."""
    return _owned


def fork_is_safe() -> bool:
    """Whether this process may fork workers from itself now: on Linux (where ``fork`` is the
    start method the platform supports without caveats), with no thread but the main one, neither
    Python's nor a library's (``/proc/self/task``: a multi-threaded BLAS, for one): a fork copies
    the locks other threads hold, locked for ever, but not the threads that would release them."""
    if not sys.platform.startswith("linux") or not hasattr(os, "fork"):
        return False
    try:
        native = len(os.listdir("/proc/self/task"))
    except OSError:
        return False
    return threading.active_count() == 1 and native == 1


def forked_pool(workers: int) -> concurrent.futures.ProcessPoolExecutor:
    """A pool whose workers are forked from this process, all at its first submit (before the
    pool starts its own thread: :class:`~concurrent.futures.ProcessPoolExecutor` forks every
    worker up front with the ``fork`` context)."""
    import concurrent.futures  # with logging, 9 ms that a command forking no pool never spends
    import multiprocessing

    global _forked_from
    _forked_from = os.getpid()
    return concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context("fork"))


#: The process that forked this one's pool (:func:`forked_pool`), or None: in a forked worker it
#: is the parent's pid; a spawned worker imports this module afresh and holds None.
_forked_from: int | None = None


def forked_worker() -> bool:
    """Whether this process is a worker forked by :func:`forked_pool`."""
    return _forked_from is not None and _forked_from != os.getpid()


#: The jobs of the :func:`run_jobs` call in progress (a forked worker finds them here).
_jobs: list[Callable[[], Any]] = []


def run_jobs(jobs: Sequence[Callable[[], Any]], workers: int | None = None) -> list[Any]:
    """Each job's result, in order: on up to ``workers`` (default: the cores) worker processes
    forked from this one when there are two or more jobs and cores, this process is a command's
    own (:func:`owned_process`) and :func:`fork_is_safe`; else here, one after the other.

    A job is called without arguments in a copy of this process, so it may use any object this
    process holds; its result (and an exception it raises, re-raised here) must pickle. Jobs that
    write files write them from the workers: each write must be whole on its own (atomic).
    """
    count = min(len(jobs), workers or usable_cores())
    if count < 2 or not _owned or not fork_is_safe():
        return [job() for job in jobs]
    global _jobs
    _jobs = list(jobs)
    try:
        pool = forked_pool(count)
        try:
            results = pool.map(_run_job, range(len(jobs)))      # forks every worker, or raises
        except OSError:                 # the system refused a worker: no job ran; run them here
            stop_pool(pool)
            return [job() for job in jobs]
        with pool:
            return list(results)
    finally:
        _jobs = []


def stop_pool(pool: concurrent.futures.ProcessPoolExecutor, within: float = 3.0) -> None:
    """Shut ``pool`` down without waiting for its workers' tasks: terminate them and wait (at
    most ``within`` seconds) until each is known to have ended, so that none is left waiting for
    work (a process that exits waits for its pool's workers). (It reads the executor's private
    ``_processes``; where it is missing, shutting down waits for the workers.) The executor's
    own thread reaps dead workers too, and when it reaps one first this process's ``join``
    returns before the exit code is recorded, hence the wait on it."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.exitcode is None:
            process.terminate()
    deadline = time.monotonic() + within
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
        while process.exitcode is None and time.monotonic() < deadline:
            time.sleep(0.005)


def _run_job(index: int) -> Any:
    """In a forked worker: job ``index`` of the :func:`run_jobs` call that forked it."""
    return _jobs[index]()


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the platform tells it, else the
    machine's cores)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0)) or 1
    return os.cpu_count() or 1


def may_fork_ahead() -> bool:
    """Whether :func:`computed_ahead` forks now: in a command's own process (not a worker forked
    from one), with two or more cores, where :func:`fork_is_safe`."""
    return _owned and not forked_worker() and usable_cores() >= 2 and fork_is_safe()


class Ahead(Generic[T]):
    """A value being computed in a forked copy of this process (:func:`computed_ahead`), or to be
    computed here when first asked (``pid`` None)."""

    def __init__(self, function: Callable[[], T], pid: int | None = None,
                 pipe: int | None = None):
        self._function, self._pid, self._pipe = function, pid, pipe
        self._owner = os.getpid()                 # a later fork's copies leave the child alone
        self._done: tuple[T] | None = None

    @property
    def forked(self) -> bool:
        """Whether the value is computed in a forked copy (else here, on :meth:`result`)."""
        return self._pid is not None

    def result(self) -> T:
        """The value: the copy's (waited for), or ``function()`` computed here where there is no
        copy or the copy failed (raised, died, or its value did not pickle: an exception is
        then raised here, as without a copy)."""
        if self._done is None:
            value = self._collect()
            self._done = (self._function(),) if value is None else value
        return self._done[0]

    def _collect(self) -> tuple[T] | None:
        """The copy's value (in a 1-tuple), or None without a copy or where it failed."""
        if self._pid is None or self._pipe is None:
            return None
        chunks = []
        with os.fdopen(self._pipe, "rb") as pipe:
            self._pipe = None
            while chunk := pipe.read(1 << 20):
                chunks.append(chunk)
        _, status = os.waitpid(self._pid, 0)
        self._pid = None
        if not os.WIFEXITED(status) or os.WEXITSTATUS(status) != 0 or not chunks:
            return None
        try:
            return (pickle.loads(b"".join(chunks)),)
        except Exception:                   # noqa: BLE001 - a damaged value: compute it here
            return None

    def __del__(self) -> None:
        """A copy whose value was never asked for is stopped and reaped."""
        if os.getpid() != self._owner:
            return
        if self._pipe is not None:
            os.close(self._pipe)
            self._pipe = None
        if self._pid is not None:
            try:
                os.kill(self._pid, signal.SIGKILL)
                os.waitpid(self._pid, 0)
            except OSError:
                pass
            self._pid = None


def computed_ahead(function: Callable[[], T]) -> Ahead[T]:
    """Start computing ``function()`` in a copy of this process forked for it, where
    :func:`may_fork_ahead`, while this process goes on; ``.result()`` then waits for the value.
    Elsewhere, or where the system refuses the pipe or the fork, nothing starts and
    ``.result()`` computes the value here.

    The value is the same either way: the copy starts from this process as it is now, so
    ``function`` must read only what exists now, and it must not leave a change this process
    needs (it changes the copy only; return what must come back). Its value must pickle. Output
    it prints appears while this process goes on. The copy ends with this process: killed if
    this one ends first (by a signal, say), stopped if its value is never asked for."""
    if not may_fork_ahead():
        return Ahead(function)
    _flush_streams()                              # a buffered line would be printed twice
    parent = os.getpid()
    try:
        read_end, write_end = os.pipe()
    except OSError:                               # no descriptors left: compute it here
        return Ahead(function)
    try:
        pid = os.fork()
    except OSError:                               # no process or memory left: compute it here
        os.close(read_end)
        os.close(write_end)
        return Ahead(function)
    if pid == 0:                                  # the copy: compute, send, leave at once
        global _forked_from
        status = 1
        try:
            os.close(read_end)
            _end_with(parent)
            _forked_from = parent
            payload = pickle.dumps(function(), protocol=pickle.HIGHEST_PROTOCOL)
            with os.fdopen(write_end, "wb") as pipe:
                pipe.write(payload)
            status = 0
        except BaseException:                     # noqa: BLE001 - the parent computes it itself
            pass
        finally:
            _flush_streams()
            _flush_c_streams()                    # a solver's output printed through C stdio
            os._exit(status)
    os.close(write_end)
    return Ahead(function, pid, read_end)


#: Linux's ``prctl`` option that signals a process when its parent ends.
_PR_SET_PDEATHSIG = 1


def _end_with(parent: int) -> None:
    """In a copy: be killed when ``parent`` ends (on Linux), so that a command stopped by a
    signal leaves no copy computing for nobody; leave now if it has ended already."""
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:
        os._exit(1)


def _flush_streams() -> None:
    """Flush Python's standard output and error."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()


def _flush_c_streams() -> None:
    """Flush the C library's output buffers (``os._exit`` leaves them unwritten)."""
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None).fflush(None)
