"""Jobs on processes forked from a command's own process (jumpopt.forking): only where the process
is a command's own and has no other thread; the same results, in order, errors re-raised."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from conftest import REPO, SECOND_FORK_REFUSED
from jumpopt import forking

LINUX = sys.platform.startswith("linux")


def run_python(code: str) -> dict:
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=True, cwd=REPO)
    return json.loads(done.stdout.splitlines()[-1])


def test_jobs_of_a_library_call_run_here_in_order():
    """Not a command's own process (here: pytest's): every job runs in this process."""
    results = forking.run_jobs([lambda k=k: (k, os.getpid()) for k in range(4)])
    assert results == [(k, os.getpid()) for k in range(4)]


OWNED = """
import json, os
from jumpopt import forking
big = list(range(100_000))            # made before the fork: the workers use it as it is
with forking.owned_process():
    results = forking.run_jobs([lambda k=k: (k, os.getpid(), sum(big)) for k in range(5)])
    try:
        forking.run_jobs([lambda: 1, lambda: int("not a number")])
        error = None
    except ValueError as exc:
        error = str(exc)
print(json.dumps({"pid": os.getpid(), "results": results, "error": error}))
"""


@pytest.mark.skipif(not LINUX or forking.usable_cores() < 2,
                    reason="jobs are forked on Linux, two or more cores")
def test_jobs_of_a_command_run_on_forked_workers_in_order_and_raise_here():
    run = run_python(OWNED)
    results = run["results"]
    assert [r[0] for r in results] == list(range(5))
    assert all(r[2] == sum(range(100_000)) for r in results)
    workers = {r[1] for r in results}
    assert run["pid"] not in workers and 1 <= len(workers) <= forking.usable_cores()
    assert run["error"] == "invalid literal for int() with base 10: 'not a number'"


@pytest.mark.skipif(not LINUX, reason="jobs are forked on Linux")
def test_a_command_with_a_second_thread_runs_its_jobs_itself():
    code = OWNED.replace("with forking.owned_process():",
                         "import threading, time\nthreading.Thread(target=time.sleep, args=(2,))"
                         ".start()\nwith forking.owned_process():")
    run = run_python(code)
    assert {r[1] for r in run["results"]} == {run["pid"]}


AHEAD = """
import json, os
from jumpopt import forking

class Unpicklable:
    def __reduce__(self):
        raise TypeError("not sent")

def failing():
    raise ValueError(f"failed in {os.getpid()}")

with forking.owned_process():
    ahead = forking.computed_ahead(lambda: os.getpid())
    forked, value = ahead.forked, ahead.result()
    big = forking.computed_ahead(lambda: bytes(range(256)) * 40_000)     # 10 MB, many pipe-fulls
    big_sent = big.forked and big.result() == bytes(range(256)) * 40_000
    unpicklable = forking.computed_ahead(lambda: (os.getpid(), Unpicklable()))
    here = unpicklable.result()[0]
    try:
        forking.computed_ahead(failing).result()
        error = None
    except ValueError as exc:
        error = str(exc)
    unused = forking.computed_ahead(lambda: os.getpid())
    child = unused._pid
    del unused                                   # never asked for: the copy is stopped
    try:
        os.kill(child, 0)
        reaped = False
    except ProcessLookupError:
        reaped = True
print(json.dumps({"pid": os.getpid(), "forked": forked, "value": value, "here": here,
                  "error": error, "reaped": reaped, "big": big_sent}))
"""


@pytest.mark.skipif(not LINUX or forking.usable_cores() < 2,
                    reason="computed ahead on a forked copy on Linux with two cores")
def test_a_value_computed_ahead_comes_from_a_copy_or_from_here_where_the_copy_fails():
    run = run_python(AHEAD)
    assert run["forked"] and run["value"] != run["pid"]
    assert run["here"] == run["pid"]                          # its value did not pickle
    assert run["error"] == f"failed in {run['pid']}"          # raised again here
    assert run["reaped"] and run["big"]


def test_a_value_computed_ahead_in_a_library_call_is_computed_here_when_asked():
    calls = []
    ahead = forking.computed_ahead(lambda: calls.append(os.getpid()) or len(calls))
    assert not ahead.forked and calls == []
    assert ahead.result() == 1 and ahead.result() == 1 and calls == [os.getpid()]


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="CPU affinity is Linux's")
def test_a_command_bound_to_one_core_computes_ahead_here():
    code = """
import json, os
os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
from jumpopt import forking
with forking.owned_process():
    ahead = forking.computed_ahead(lambda: os.getpid())
    print(json.dumps({"cores": forking.usable_cores(), "forked": ahead.forked,
                      "here": ahead.result() == os.getpid()}))
"""
    assert run_python(code) == {"cores": 1, "forked": False, "here": True}


@pytest.mark.skipif(not LINUX or forking.usable_cores() < 2,
                    reason="computed ahead on a forked copy on Linux with two cores")
def test_what_a_copy_prints_through_c_stdio_reaches_a_pipe():
    """A solver in the copy prints through the C library, whose buffers ``os._exit`` would drop
    when the output is a pipe or a file."""
    code = """
import ctypes
from jumpopt import forking
with forking.owned_process():
    libc = ctypes.CDLL(None)
    ahead = forking.computed_ahead(lambda: libc.printf(b"printed in the copy\\n") and 1)
    print(ahead.forked, ahead.result(), flush=True)
"""
    buffered = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}   # C too
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, check=True, cwd=REPO, env=buffered)
    assert done.stdout.splitlines() == ["printed in the copy", "True 1"]


@pytest.mark.skipif(not LINUX or forking.usable_cores() < 2,
                    reason="computed ahead on a forked copy on Linux with two cores")
def test_a_copy_ends_with_the_command_that_forked_it():
    """A command killed while its copy computes leaves no copy behind."""
    import time

    code = """
import os, time
from jumpopt import forking
with forking.owned_process():
    ahead = forking.computed_ahead(lambda: time.sleep(60))
    print(ahead._pid, flush=True)
    os._exit(0)                                  # as a signal would end it: no clean-up
"""
    with subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                          cwd=REPO) as command:          # the copy holds the pipe: no wait for EOF
        child = int(command.stdout.readline())
        assert command.wait(timeout=60) == 0
    for _ in range(100):
        if not _running(child):
            break
        time.sleep(0.05)
    else:
        os.kill(child, 9)
        pytest.fail("the copy outlived its command")


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie (ended, waiting to be reaped)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("refused", ["pipe", "fork"])
def test_a_value_the_system_refuses_to_fork_for_is_computed_here(monkeypatch, refused):
    """A pipe or a fork the system refuses (no descriptor, process or memory left) is no error:
    the value is computed in this process when asked."""
    def refuse(*args):
        raise OSError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(forking, "may_fork_ahead", lambda: True)
    monkeypatch.setattr(os, refused, refuse)
    descriptors = len(os.listdir("/proc/self/fd")) if LINUX else None
    ahead = forking.computed_ahead(lambda: os.getpid())
    assert not ahead.forked and ahead.result() == os.getpid()
    if LINUX:
        assert len(os.listdir("/proc/self/fd")) == descriptors        # the pipe was closed


@pytest.mark.skipif(not LINUX or forking.usable_cores() < 2,
                    reason="jobs are forked on Linux, two or more cores")
def test_jobs_the_system_refuses_to_fork_for_run_here():
    """The second worker's fork refused: the first is stopped, every job runs here, in order,
    and the command ends without waiting for a worker."""
    code = """
import json, os
from jumpopt import forking
""" + SECOND_FORK_REFUSED + """with forking.owned_process():
    os.fork = refusing_the_second
    results = forking.run_jobs([lambda k=k: (k, os.getpid()) for k in range(4)])
print(json.dumps({"pid": os.getpid(), "results": results}))
"""
    run = run_python(code)
    assert run["results"] == [[k, run["pid"]] for k in range(4)]
