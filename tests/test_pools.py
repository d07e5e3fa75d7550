"""The process pool survives a worker that dies while it sends its result (a partial message
in the result pipe and the pipe's lock held), which the executor alone waits on for ever."""

from __future__ import annotations

import concurrent.futures
import json
import os
import struct
import subprocess
import sys
import threading
import time
from concurrent.futures.process import BrokenProcessPool

import pytest

from conftest import SECOND_FORK_REFUSED
from jumpopt import forking
from jumpopt.errors import ProblemError
from jumpopt.sweep import pools
from jumpopt.sweep.pools import process_pool
from jumpopt.sweep.runner import _finished


def die_while_sending() -> None:
    """In a worker: take the result pipe's lock, write the start of a message, and die."""
    frame = sys._getframe(1)
    while frame is not None and "result_queue" not in frame.f_locals:
        frame = frame.f_back
    queue = frame.f_locals["result_queue"]
    queue._wlock.acquire()
    queue._writer._send(struct.pack("!i", 1000) + b"the start of a result")
    os._exit(1)


def rest(seconds: float) -> str:
    time.sleep(seconds)
    return "rested"


def test_a_worker_dying_mid_send_breaks_the_pool_instead_of_hanging(monkeypatch):
    if not hasattr(concurrent.futures.ProcessPoolExecutor, "_adjust_process_count"):
        pytest.skip("not CPython's process pool")
    monkeypatch.setattr(pools, "STUCK_AFTER", 0.5)
    with concurrent.futures.ProcessPoolExecutor(2) as probe:
        executor_type = type(probe)
    outcome: dict[str, object] = {}
    with process_pool(2) as pool:
        executor = pool.submit.__self__
        assert isinstance(executor, executor_type)
        assert pool.submit(rest, 0.0).result(timeout=60) == "rested"
        running = {pool.submit(die_while_sending): "dies", pool.submit(rest, 0.5): "rests"}

        def wait_all() -> None:
            pending = dict(running)
            while pending:
                for future in _finished(pending, pool):
                    pending.pop(future)
            outcome["done"] = True

        waiter = threading.Thread(target=wait_all, daemon=True)
        waiter.start()
        waiter.join(30)
        if waiter.is_alive():                 # stuck: free the executor's thread, then fail
            for process in list(executor._processes.values()):
                process.kill()
            executor._result_queue._writer.close()
            pytest.fail("the pool hung with a worker dead in the middle of sending its result")
        for future in running:
            with pytest.raises(BrokenProcessPool):
                future.result(timeout=0)
    assert outcome == {"done": True}


# -- workers forked by the command -------------------------------------------------------------
FORKED_POOL = """
import ctypes, json, os, pathlib, sys
from jumpopt.forking import owned_process
from jumpopt.sweep.pools import process_pool, workers_started_ahead
with owned_process(), workers_started_ahead(
        "process", 2, preload=("jumpopt.sweep.runner", "jumpopt_no_such_extra")):
    from jumpopt.sweep.runner import worker_environment
    with process_pool(2) as pool:
        environments = [pool.submit(worker_environment).result() for _ in range(4)]
print(json.dumps({"pid": os.getpid(), "environments": environments}))
"""

BLAS_THREADS = """
def numpy_blas_threads():   # in a worker: the thread count of numpy's OpenBLAS, None if unknown
    import ctypes, os, pathlib, numpy
    for path in pathlib.Path(numpy.__file__).parent.parent.glob("numpy.libs/libscipy_openblas*"):
        library = ctypes.CDLL(str(path), mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
        for name in ("scipy_openblas_get_num_threads64_", "openblas_get_num_threads"):
            if hasattr(library, name):
                return int(getattr(library, name)())
    return None
"""


def run_python(code: str) -> dict:
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=True)
    return json.loads(done.stdout.splitlines()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers are forked on Linux")
def test_the_command_forks_its_workers_with_jumpopt_imported_and_one_thread():
    """A fresh process (numpy not yet imported, one thread) forks its workers: they hold the
    modules it imported before forking and the thread-count variables set to 1."""
    run = run_python(FORKED_POOL)
    environments = run["environments"]
    workers = {e["pid"] for e in environments}       # which worker takes a task is the pool's
    assert run["pid"] not in workers and 1 <= len(workers) <= 2
    for environment in environments:
        assert environment["forked"] is True
        assert "jumpopt.sweep.runner" in environment["modules"]
        assert set(environment["threads"].values()) == {"1"}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers are forked on Linux")
def test_forked_workers_run_numpy_on_one_thread():
    """numpy's BLAS in a forked worker runs one thread: the parent set the variables before it
    imported numpy (a forked worker inherits numpy as it was loaded)."""
    code = BLAS_THREADS + FORKED_POOL.replace(
        "pool.submit(worker_environment).result() for _ in range(4)",
        "pool.submit(numpy_blas_threads).result() for _ in range(2)")
    counts = run_python(code)["environments"]
    if counts == [None, None]:
        pytest.skip("numpy's BLAS here reports no thread count")
    assert counts == [1, 1]


def test_fork_is_refused_with_a_second_thread_of_python_or_of_a_library():
    """A fresh process may fork; not once a Python thread runs, nor once numpy's BLAS has
    started threads of its own (numpy imported without the thread-count variables)."""
    code = (BLAS_THREADS + "import json, os, sys, threading, time\n"
            "from jumpopt.forking import fork_is_safe\n"
            "alone = fork_is_safe()\n"
            "for name in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS',\n"
            "             'GOTO_NUM_THREADS'):\n"
            "    os.environ.pop(name, None)\n"
            "blas_threads = numpy_blas_threads()\n"
            "blas = fork_is_safe()\n"
            "threading.Thread(target=time.sleep, args=(1,)).start()\n"
            "print(json.dumps({'alone': alone, 'blas_threads': blas_threads, 'blas': blas,\n"
            "                  'threaded': fork_is_safe()}))")
    answer = run_python(code)
    linux = sys.platform.startswith("linux")
    assert answer["alone"] is linux and answer["threaded"] is False
    if (answer["blas_threads"] or 1) > 1:                # numpy's BLAS started threads
        assert answer["blas"] is False


def test_without_fork_the_workers_started_ahead_are_spawned():
    """After numpy is imported (here: by pytest), the command's workers are spawned."""
    with forking.owned_process(), pools.workers_started_ahead("process", 2, preload=()):
        from jumpopt.sweep.runner import worker_environment

        with process_pool(2) as pool:
            environments = [pool.submit(worker_environment).result() for _ in range(2)]
    assert all(environment["forked"] is False for environment in environments)
    assert all("pytest" not in environment["modules"] for environment in environments)


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="CPU affinity is Linux's")
def test_a_sweep_starts_one_worker_per_core_it_may_run_on():
    """A job given one core of the machine (its CPU affinity) gets one worker by default."""
    code = """
import json, os
from jumpopt.sweep.pools import worker_count
os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
print(json.dumps([worker_count(None), worker_count(3)]))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, check=True)
    assert json.loads(done.stdout) == [1, 3]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers are forked on Linux")
def test_workers_the_system_refuses_to_fork_are_spawned_instead():
    """The second fork refused (no process or memory left): the forked worker that started is
    stopped, the pool is spawned instead, and the command ends without waiting for anything."""
    code = """
import json, os
from jumpopt.forking import owned_process
from jumpopt.sweep import pools
""" + SECOND_FORK_REFUSED + """with owned_process():
    os.fork = refusing_the_second
    with pools.workers_started_ahead("process", 2):
        pool, _ = pools._ahead
        method = pool._mp_context.get_start_method()
        worker = pool.submit(os.getpid).result(timeout=60)
print(json.dumps({"method": method, "elsewhere": worker != os.getpid()}))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=True)
    assert json.loads(done.stdout.splitlines()[-1]) == {"method": "spawn", "elsewhere": True}


def test_workers_the_system_refuses_to_start_at_all_are_a_clear_error(monkeypatch):
    """No worker process can be started (spawned here: this process has imported numpy): one
    line naming the setting and what to do, and no worker left waiting."""
    import multiprocessing.context

    def refuse(process):
        raise OSError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(multiprocessing.context.SpawnProcess, "_Popen", staticmethod(refuse))
    with pytest.raises(ProblemError, match=r"^workers: the system refused to start 2 worker "
                                           r"processes; ask for fewer \(--workers\) or free "
                                           r"resources$"):
        with pools.workers_started_ahead("process", 2):
            pass
    assert pools._ahead is None


def test_a_pool_the_system_refuses_a_worker_stops_the_sweep_with_a_clear_error(monkeypatch,
                                                                                tmp_path):
    """A sweep run from Python starts its spawned workers as tasks arrive; when the system
    refuses the second one, the sweep stops with one line naming the setting (not the system's
    OSError), and no worker is left running."""
    import multiprocessing
    import multiprocessing.context

    from conftest import PROBLEMS
    from jumpopt.sweep import run_sweep, sweep_from_data

    real, calls = multiprocessing.context.SpawnProcess._Popen, [0]

    def refusing_the_second(process):
        calls[0] += 1
        if calls[0] >= 2:
            raise OSError(11, "Resource temporarily unavailable")
        return real(process)

    monkeypatch.setattr(multiprocessing.context.SpawnProcess, "_Popen",
                        staticmethod(refusing_the_second))
    sweep = sweep_from_data({
        "name": "refused", "variants": ["heuristic"],
        "base": {"name": "r", "robot": str(PROBLEMS / "robots" / "miyadaira2018.yaml"),
                 "takeoff_velocity": 0.5},
        "axes": [{"field": "tilt", "values": [0.0, 0.01, 0.02]}]}, "refused.yaml")
    with pytest.raises(ProblemError, match=r"^workers: the system refused to start a worker "
                                           r"process \(Resource temporarily unavailable\); ask "
                                           r"for fewer \(--workers\) or free resources$"):
        run_sweep(sweep, tmp_path / "out", workers=2, figures=False)
    assert multiprocessing.active_children() == []
