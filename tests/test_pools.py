"""The process pool survives a worker that dies while it sends its result (a partial message
in the result pipe and the pipe's lock held), which the executor alone waits on for ever."""

from __future__ import annotations

import concurrent.futures
import os
import struct
import sys
import threading
import time
from concurrent.futures.process import BrokenProcessPool

import pytest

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
