"""Running a sweep's tasks: worker processes or a Dask cluster, continuation, progress.

Only plain data crosses a process boundary. A task sent to a worker is a dict: the variant name,
the point index, the problem as :meth:`~jumpopt.problem.JumpProblem.to_data`, and optionally the
warm start as the texts of a finished neighbour's ``summary.json`` and ``solution.json``
(:data:`WARM_START_FILES`; :class:`~jumpopt.result.WarmStart` reads them), with those of the
predictor's farther neighbour and its factor. The worker answers
with a dict: the outcome, the texts of the result's files (``trajectory.csv``, ``summary.json``,
``solution.json``, encoded in the worker as :meth:`PlanResult.write` would), its flat row and the
limit check. The parent alone writes the output folder, so the workers of a remote Dask cluster
need no shared file system.

Each worker process builds one planner session per method, on first use
(:func:`planner_session`), and reuses it for every point it solves. Workers are spawned, or
forked by the ``jumpopt sweep`` command from itself before it builds any CasADi function
(:func:`~jumpopt.sweep.pools.workers_started_ahead`): nothing relies on a worker inheriting
CasADi objects.

Continuation (:class:`ContinuationScheduler`): the points of one variant that differ only in the
first axis form a chain. The next task given to a free worker is, in order of preference, a
pending point next to a finished point of its chain; the first point of a chain not yet started;
else the pending point farthest from any finished or running point of its chain (a new seed, so
two workers can extend one chain from both ends). Each task of a planner that takes warm starts
(:func:`~jumpopt.planners.takes_warm_start`) starts from the nearest finished, successful point
of its chain (``warm_start``), or cold when there is none; a direct planner's task carries none
(its record names no seed). When the point one
step beyond that neighbour is finished and successful too, and the swept values of the three
lie on one line, the task carries it as well: the worker moves the neighbour's NLP solution along
their secant (:meth:`~jumpopt.result.WarmStart.extrapolated`, continuation's predictor step), and
solves the point again from the neighbour as it is if that start fails.

Beyond one task per worker, a pool holds up to :attr:`~jumpopt.sweep.pools.WorkerPool.queued`
more waiting in front of its workers, so that a worker that finishes one starts the next without
waiting for this process to hear of it: only tasks of planners that take no warm start
(:func:`~jumpopt.planners.takes_warm_start`), which need no result still to come. When a pool
breaks, a death is counted for the tasks its workers were running, not for those that waited.
"""

from __future__ import annotations

import collections
import concurrent.futures
import contextlib
import functools
import math
import os
import socket
import time
import traceback
from collections.abc import Callable
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import JumpoptError, ResultError
from ..fileio import json_text
from ..forking import THREAD_VARIABLES, forked_worker
from ..judge import with_verdict
from ..planners import FunctionPlanner, Planner, make_planner, takes_warm_start
from ..problem import problem_from_data
from ..result import SOLUTION_FILE, SUMMARY_FILE, TRAJECTORY_FILE, PlanResult, WarmStart
from ..sim import SIMULATION_FILE
from .pools import WorkerPool, worker_pool
from .spec import Sweep
from .store import USABLE, PointRecord, SweepStore

TaskKey = tuple[str, int]
#: The result files of a neighbour that a task's warm start carries (not its trajectory, which a
#: warm start does not use).
WARM_START_FILES = (SUMMARY_FILE, SOLUTION_FILE)


# -- in the worker ------------------------------------------------------------------------------
@functools.cache
def planner_session(method: str) -> Planner:
    """This process's planner session for ``method``, built on first use and then reused; it is
    reproducible (:func:`~jumpopt.planners.make_planner`), so a point's result does not depend on
    which worker solved it or in what order."""
    return make_planner(method, reproducible=True)


def limit_usage(result: PlanResult) -> dict[str, float | None]:
    """How much of the robot's joint limits a plan uses.

    ``torque_ratio`` / ``velocity_ratio``: max over joints and samples of |τ|/τ_max and
    |q̇|/q̇_max (> 1: over the limit); ``actuator_ratio``: max |τ|/(τ_stall·(1 − |q̇|/ω_0)) for the
    joints with an actuator model (None without); ``position_excess`` [rad]: how far the plan
    leaves the position limits (0 inside).
    """
    links = result.problem.robot.links
    trajectory = result.trajectory
    torque = np.abs(trajectory.tau).max(axis=0) / [link.limits.torque for link in links]
    speed = np.abs(trajectory.qd).max(axis=0) / [link.limits.velocity for link in links]
    lower = np.array([link.limits.position[0] for link in links])
    upper = np.array([link.limits.position[1] for link in links])
    excess = max(0.0, float(np.max(lower - trajectory.q.min(axis=0))),
                 float(np.max(trajectory.q.max(axis=0) - upper)))
    actuator = None
    for k, link in enumerate(links):
        if link.actuator is not None:
            available = link.actuator.stall_torque * (
                1.0 - np.abs(trajectory.qd[:, k]) / link.actuator.no_load_speed)
            with np.errstate(divide="ignore"):
                ratio = float(np.max(np.abs(trajectory.tau[:, k]) / np.maximum(available, 0.0)))
            actuator = ratio if actuator is None else max(actuator, ratio)
    return {"torque_ratio": float(torque.max()), "velocity_ratio": float(speed.max()),
            "actuator_ratio": actuator, "position_excess": excess}


def classify(result: PlanResult) -> tuple[str, str]:
    """The outcome of a returned plan and its reason (see :data:`jumpopt.sweep.store.OUTCOMES`):
    ``failed`` with the planner's message, ``violates`` with the messages of its verdict
    (:func:`jumpopt.judge.plan_verdict`), else ``ok``."""
    if not result.success:
        return "failed", result.message or result.status
    if result.verdict is not None and not result.verdict.ok:
        return "violates", "; ".join(result.verdict.lines())
    return "ok", ""


def _warm_starts(session: Planner, payload: dict[str, Any] | None
                 ) -> tuple[WarmStart | None, WarmStart | None]:
    """The task's warm start as given (its nearest neighbour) and as the solve takes it: moved
    along the secant from the neighbour beyond when the task carries one
    (:meth:`WarmStart.extrapolated`); (None, None) for none or a direct planner, which ignores
    it."""
    if payload is None or isinstance(session, FunctionPlanner):
        return None, None
    near = _parsed(payload)
    previous = payload.get("previous")
    if previous is None:
        return near, near
    if previous["files"].get(SUMMARY_FILE) is None:   # its folder lost the file since it finished
        return near, near
    try:
        far = _parsed(previous)
    except ResultError:                 # a damaged farther point costs the prediction only
        return near, near
    return near, near.extrapolated(far, previous["factor"])


def _parsed(payload: dict[str, Any]) -> WarmStart:
    """The :class:`WarmStart` of a payload's ``files`` (texts by name) from its ``folder``."""
    files = payload["files"]
    return WarmStart.parse(files[SUMMARY_FILE], files.get(SOLUTION_FILE), payload["folder"])


def solve_point(task: dict[str, Any]) -> dict[str, Any]:
    """Solve one task in a worker process; plain data in and out (see the module docstring).

    A :class:`~jumpopt.errors.JumpoptError` raised by the planner (a point it cannot plan, such as
    an unreachable posture) is returned as the outcome ``error`` with its message.
    """
    answer: dict[str, Any] = {"variant": task["variant"], "point": task["point"],
                              "worker": {"host": socket.gethostname(), "pid": os.getpid()},
                              "files": None, "row": {}, "limits": {}, "solve_time": None}
    try:
        problem = problem_from_data(task["problem"], f"point {task['point']}")
        session = planner_session(problem.method)
        near, warm = _warm_starts(session, task.get("warm_start"))
        start = time.perf_counter()
        result = session.solve(problem, warm_start=warm)
        if not result.success and warm is not near:    # the predictor overshot: the neighbour
            result = session.solve(problem, warm_start=near)
        answer["solve_time"] = time.perf_counter() - start
        result = with_verdict(result)
    except JumpoptError as exc:
        return {**answer, "outcome": "error", "reason": str(exc)}
    limits = limit_usage(result)
    outcome, reason = classify(result)
    trajectory_csv = result.trajectory.to_csv()
    summary = result.summary(trajectory_csv)
    files = {TRAJECTORY_FILE: trajectory_csv, SUMMARY_FILE: json_text(summary),
             SOLUTION_FILE: json_text(result.solution) if result.solution is not None else None}
    row = result.flat_row(summary)
    if task.get("simulate") and result.success:
        from ..sim import simulate_result  # the optional ``sim`` extra, on the worker

        report = simulate_result(result)
        row.update(report.flat_row())
        files[SIMULATION_FILE] = json_text(report.to_dict())
    if task.get("robustness") and result.success:
        from ..robust import robustness_columns  # the optional ``sim`` extra, on the worker

        row.update(robustness_columns(result, task["robustness"]))
    return {**answer, "outcome": outcome, "reason": reason, "limits": limits,
            "row": row, "files": files}


def worker_environment() -> dict[str, Any]:
    """Where a worker runs, which jumpopt it imports, whether it was forked
    (:func:`~jumpopt.forking.forked_worker`) and its thread-count variables (a check of how
    the pool started it)."""
    import sys

    import jumpopt

    return {"pid": os.getpid(), "jumpopt": jumpopt.__file__, "modules": sorted(sys.modules),
            "forked": forked_worker(), "threads": {name: os.environ.get(name)
                                                   for name in THREAD_VARIABLES}}


# -- scheduling ---------------------------------------------------------------------------------
@dataclass
class _Chain:
    """The tasks of one continuation chain, by position along the first axis."""

    keys: dict[int, TaskKey]
    pending: set[int]
    running: set[int] = field(default_factory=set)
    finished: set[int] = field(default_factory=set)
    usable: set[int] = field(default_factory=set)
    ready: set[int] = field(default_factory=set)      # pending, next to a finished position

    def finish(self, position: int, usable: bool) -> None:
        self.running.discard(position)
        self.finished.add(position)
        if usable:
            self.usable.add(position)
        self.ready.update(p for p in (position - 1, position + 1) if p in self.pending)

    def take(self, position: int) -> TaskKey:
        self.pending.discard(position)
        self.ready.discard(position)
        self.running.add(position)
        return self.keys[position]

    def seed(self) -> int:
        """The pending position farthest from every finished or running one."""
        occupied = sorted(self.finished | self.running)
        return max(sorted(self.pending),
                   key=lambda p: min(abs(p - o) for o in occupied) if occupied else -p)


class ContinuationScheduler:
    """Chooses the next task and its warm start (see the module docstring)."""

    def __init__(self, sweep: Sweep, done: dict[TaskKey, PointRecord]):
        self._where: dict[TaskKey, tuple[tuple[Any, ...], int]] = {}
        self._chains: dict[tuple[Any, ...], _Chain] = {}
        self._warms = {key: takes_warm_start(sweep.problems[key].method)
                       for key in sweep.tasks()}
        for key in sweep.tasks():
            chain_key, position = sweep.chain(*key)
            self._where[key] = (chain_key, position)
            chain = self._chains.setdefault(chain_key, _Chain(keys={}, pending=set()))
            chain.keys[position] = key
            chain.pending.add(position)
        # the chains whose every task's planner takes no warm start (a sweep along ``method``
        # mixes them in one chain)
        self._direct = {chain_key for chain_key, chain in self._chains.items()
                        if not any(self._warms[key] for key in chain.keys.values())}
        for key in done:
            chain_key, position = self._where[key]
            self._chains[chain_key].pending.discard(position)
        for key, record in done.items():
            chain_key, position = self._where[key]
            self._chains[chain_key].finish(position, record.outcome in USABLE)

    def next_task(self, direct_only: bool = False) -> TaskKey | None:
        """The task to start now, or None when nothing is pending; ``direct_only``: only a task
        of a chain whose planners take no warm start (one that may wait queued: it needs no
        result that is still to come)."""
        chains = [c for k, c in self._chains.items()
                  if c.pending and (not direct_only or k in self._direct)]
        for chain in chains:
            if chain.ready:
                return chain.take(min(chain.ready))
        for chain in chains:
            if not chain.running and not chain.finished:
                return chain.take(min(chain.pending))
        return chains[0].take(chains[0].seed()) if chains else None

    def warms(self, key: TaskKey) -> bool:
        """Whether ``key``'s planner takes a warm start (a direct planner's task gets none: its
        record names no seed)."""
        return self._warms[key]

    def warm_start(self, key: TaskKey) -> TaskKey | None:
        """The nearest finished, successful task of ``key``'s chain (ties: the lower position)."""
        chain_key, position = self._where[key]
        chain = self._chains[chain_key]
        if not chain.usable:
            return None
        nearest = min(sorted(chain.usable), key=lambda p: abs(p - position))
        return chain.keys[nearest]

    def predictor(self, key: TaskKey, warm: TaskKey) -> TaskKey | None:
        """The finished, successful task one position beyond ``warm`` (``key``'s warm start), away
        from ``key``, in their chain: the two give ``key``'s secant predictor; None if there is
        none."""
        chain_key, position = self._where[key]
        near = self._where[warm][1]
        far = near + (1 if near > position else -1)
        chain = self._chains[chain_key]
        return chain.keys[far] if far in chain.usable else None

    def finish(self, key: TaskKey, usable: bool) -> None:
        chain_key, position = self._where[key]
        self._chains[chain_key].finish(position, usable)

    def retry(self, key: TaskKey) -> None:
        """Put a running task back (its worker died before answering)."""
        chain_key, position = self._where[key]
        chain = self._chains[chain_key]
        chain.running.discard(position)
        chain.pending.add(position)
        if {position - 1, position + 1} & chain.finished:
            chain.ready.add(position)


#: The solvers whose warm starts take the secant predictor. FATROP takes the primal point only,
#: and on the tilt sweep's optimizer chain the prediction cost it iterations: 379 against 291
#: from the neighbours' solutions as they are (IPOPT: 43 against 115, with the multipliers).
PREDICTED_SOLVERS = ("ipopt",)
#: The largest |factor| of a secant prediction: farther out, the line through two points says
#: little about the third (a step of twice the neighbours' spacing is the case of one failed
#: point in between), and the neighbour's own solution is the start.
PREDICTOR_MAX_FACTOR = 2.0


def predictor_factor(sweep: Sweep, key: TaskKey, near: TaskKey, far: TaskKey) -> float | None:
    """The factor s of the secant predictor x_near + s·(x_near − x_far) for ``key``:
    (v − v_near)/(v_near − v_far) of the swept values v; None unless every axis's values at the
    three points are numbers that give that one factor or stay the same (a ``zip`` sweep's axes
    must step in proportion), and |s| ≤ :data:`PREDICTOR_MAX_FACTOR`."""
    points = [sweep.values(task[1]) for task in (key, near, far)]
    factor = None
    for name in points[0]:
        value, value_near, value_far = (values[name] for values in points)
        if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                   for v in (value, value_near, value_far)):
            return None
        if value_near == value_far:
            if value != value_near:
                return None
            continue
        step = (value - value_near) / (value_near - value_far)
        if factor is None:
            factor = step
        elif not math.isclose(step, factor, rel_tol=1e-9, abs_tol=1e-12):
            return None
    return factor if factor is not None and abs(factor) <= PREDICTOR_MAX_FACTOR else None


# -- the loop -----------------------------------------------------------------------------------
def _task(sweep: Sweep, key: TaskKey, warm_files: dict[str, str | None] | None,
          warm_folder: Path | None, previous: dict[str, Any] | None = None) -> dict[str, Any]:
    """The plain-data task of ``key`` (see the module docstring); ``previous``: the predictor's
    farther neighbour (:func:`_previous`), carried inside the warm start."""
    variant, point = key
    warm = None if warm_files is None else _payload(warm_files, warm_folder)
    if warm is not None and previous is not None:
        warm["previous"] = previous
    return {"variant": variant, "point": point, "problem": sweep.problems[key].to_data(),
            "warm_start": warm, "simulate": sweep.simulate,
            "robustness": next(v.robustness for v in sweep.variants if v.name == variant)}


def _payload(files: dict[str, str | None], folder: Path) -> dict[str, Any]:
    """A finished point's result as a task carries it: the texts of :data:`WARM_START_FILES`
    and its folder (for messages)."""
    return {"files": {name: files.get(name) for name in WARM_START_FILES}, "folder": str(folder)}


class _RecentFiles:
    """The result texts of the last few finished tasks, so that a neighbour's warm start does not
    wait for them to reach the disk (older ones are read back from the folder). A task's texts
    stay here until its folder is written, however many tasks finish meanwhile."""

    def __init__(self, store: SweepStore, size: int):
        self._store, self._size = store, size
        self._files: collections.OrderedDict[TaskKey, tuple[dict[str, str | None],
                                                            concurrent.futures.Future]] = \
            collections.OrderedDict()

    def put(self, key: TaskKey, files: dict[str, str | None],
            saved: concurrent.futures.Future) -> None:
        """Keep ``files``, the texts of ``key``'s result, whose save is the future ``saved``."""
        self._files[key] = (files, saved)
        while len(self._files) > self._size:
            oldest = next(iter(self._files))
            if not self._files[oldest][1].done():
                break
            del self._files[oldest]

    def get(self, key: TaskKey) -> dict[str, str | None]:
        return self._files[key][0] if key in self._files else self._store.result_texts(*key)


def _previous(sweep: Sweep, scheduler: ContinuationScheduler, recent: _RecentFiles,
              store: SweepStore, key: TaskKey, warm: TaskKey | None,
              warm_files: dict[str, str | None] | None) -> dict[str, Any] | None:
    """The predictor's farther neighbour of ``key`` for :func:`_task` (its :func:`_payload` and
    the ``factor`` of :func:`predictor_factor`), when its warm start ``warm`` is an NLP solution
    (not a direct plan) with a usable neighbour beyond it on one line of the swept values and
    the point's solver is one of :data:`PREDICTED_SOLVERS`; else None."""
    if warm is None or warm_files is None or warm_files.get(SOLUTION_FILE) is None \
            or sweep.problems[key].collocation.solver not in PREDICTED_SOLVERS:
        return None
    far = scheduler.predictor(key, warm)
    factor = predictor_factor(sweep, key, warm, far) if far is not None else None
    if factor is None:
        return None
    return {**_payload(recent.get(far), store.folder_of(*far)), "factor": factor}


def _record(sweep: Sweep, answer: dict[str, Any], warm: TaskKey | None) -> PointRecord:
    return PointRecord(variant=answer["variant"], point=answer["point"],
                       values=sweep.values(answer["point"]), outcome=answer["outcome"],
                       reason=answer["reason"], warm_start=warm[1] if warm else None,
                       solve_time=answer["solve_time"], limits=answer["limits"],
                       row=answer["row"], worker=answer["worker"])


def _crash(sweep: Sweep, key: TaskKey, warm: TaskKey | None, error: BaseException) -> PointRecord:
    text = "".join(traceback.format_exception_only(type(error), error)).strip()
    detail = "".join(traceback.format_exception(type(error), error, error.__traceback__))
    return PointRecord(variant=key[0], point=key[1], values=sweep.values(key[1]), outcome="crash",
                       reason=text, warm_start=warm[1] if warm else None,
                       worker={"traceback": detail})


def run_tasks(sweep: Sweep, store: SweepStore, *, workers: int | None = None,
              executor: str = "process", scheduler: str | None = None, warm_start: bool = True,
              progress: bool = False, then: Callable[[WorkerPool], None] | None = None) -> None:
    """Run every task of ``sweep`` that ``store`` does not hold yet, saving each as it finishes.

    A worker process that dies takes its running tasks with it: they are retried once in a new
    pool, then recorded as ``crash``. ``then(pool)`` is called once every task is saved, before
    the pool closes (not at all when ``store`` held every task already: no pool was started).
    """
    total = len(sweep.tasks())
    if len(store.done) == total:
        return
    scheduler_ = ContinuationScheduler(sweep, store.done)
    bar = _progress_bar(sweep.name, total, len(store.done)) if progress else _NoBar()
    failures = sum(r.outcome not in USABLE for r in store.done.values())
    deaths: dict[TaskKey, int] = {}
    with bar:
        while True:
            try:
                with worker_pool(executor, workers, scheduler) as pool:
                    failures = _drive(sweep, store, scheduler_, pool, warm_start, bar, failures)
                    if then is not None:
                        then(pool)
                return
            except _PoolDied as died:
                if died.completed == 0:
                    raise JumpoptError(
                        "a worker process died before finishing any point; the finished points "
                        "are saved. In a script, call run_sweep under "
                        "`if __name__ == '__main__':` (worker processes are spawned)") from None
                for key in died.running:
                    deaths[key] = deaths.get(key, 0) + 1
                    if deaths[key] >= 2:
                        store.save(_crash(sweep, key, None, RuntimeError(
                            "the worker process died twice while solving this point")), {})
                        scheduler_.finish(key, usable=False)
                        failures += 1
                        bar.update(1)
                    else:
                        scheduler_.retry(key)
                for key in died.queued:                    # never started: no death counted
                    scheduler_.retry(key)


def _progress_bar(name: str, total: int, done: int) -> Any:
    """The progress bar on stderr (tqdm, imported only for it: 60 ms of a process that shows
    none, and a monitor thread)."""
    from tqdm import tqdm

    return tqdm(total=total, initial=done, desc=name, unit="point", dynamic_ncols=True,
                smoothing=0.1)


class _NoBar(contextlib.nullcontext):
    """The progress bar of a sweep that shows none."""

    def update(self, count: int = 1) -> None:
        pass

    def set_postfix(self, **values: Any) -> None:
        pass


class _PoolDied(Exception):
    """The process pool broke (a worker died); ``running`` were the tasks its workers were
    running, ``queued`` those waiting for a worker, and ``completed`` the tasks the pool had
    finished before."""

    def __init__(self, running: list[TaskKey], queued: list[TaskKey], completed: int):
        super().__init__(f"{len(running)} task(s) lost with a worker process")
        self.running, self.queued, self.completed = running, queued, completed


#: Threads of the sweep's process that write the arrived points' folders, so that waiting for
#: the disk (each file is flushed before its folder is swapped in) never delays handing the
#: workers their next tasks; their flushes overlap too.
WRITER_THREADS = 4


def _drive(sweep: Sweep, store: SweepStore, scheduler: ContinuationScheduler, pool: WorkerPool,
           warm_start: bool, bar: Any, failures: int) -> int:
    """Keep ``pool`` busy until every task is saved; returns the running count of failures.

    Finished tasks are marked done and new ones dispatched before the finished ones are written,
    by :data:`WRITER_THREADS` threads, so the workers compute while this process writes. Every
    write has ended when this returns or raises; the first write that failed raises its error.
    """
    with concurrent.futures.ThreadPoolExecutor(WRITER_THREADS, "jumpopt-save") as writers:
        saves: list[concurrent.futures.Future] = []
        try:
            return _dispatch(sweep, store, scheduler, pool, warm_start, bar, failures, writers,
                             saves)
        finally:
            concurrent.futures.wait(saves)
            _raise_failed(saves)


def _raise_failed(saves: list[concurrent.futures.Future]) -> None:
    """Raise the error of the first finished write in ``saves`` that failed, if any."""
    for save in saves:
        if save.done() and save.exception() is not None:
            raise save.exception()


def _finished(running: dict[concurrent.futures.Future, Any],
              pool: WorkerPool) -> set[concurrent.futures.Future]:
    """Wait until some of ``running`` have finished, calling ``pool.watch()`` every second
    meanwhile (see :class:`~jumpopt.sweep.pools.WorkerPool`)."""
    while True:
        finished, _ = concurrent.futures.wait(running, timeout=1.0,
                                              return_when=concurrent.futures.FIRST_COMPLETED)
        if finished:
            return finished
        pool.watch()


def _in_flight(submitted: list[TaskKey], arrived: list[tuple[TaskKey, Any, Any]],
               capacity: int) -> tuple[list[TaskKey], list[TaskKey]]:
    """The tasks a pool that broke did not finish (``submitted``, in the order submitted, less
    those that ``arrived``), split into those its workers were running and those that were
    waiting queued: a process pool runs its tasks in the order submitted, so the first
    ``capacity`` unfinished ones were the running ones."""
    done = {key for key, _, _ in arrived}
    unfinished = [key for key in submitted if key not in done]
    return unfinished[:capacity], unfinished[capacity:]


def _dispatch(sweep: Sweep, store: SweepStore, scheduler: ContinuationScheduler,
              pool: WorkerPool, warm_start: bool, bar: Any, failures: int,
              writers: concurrent.futures.Executor, saves: list[concurrent.futures.Future]) -> int:
    """The loop of :func:`_drive`: ``saves`` collects the futures of the writes it hands to
    ``writers``; a write that failed stops the loop with its error."""
    running: dict[concurrent.futures.Future, tuple[TaskKey, TaskKey | None]] = {}
    recent = _RecentFiles(store, size=8 * pool.capacity)

    def fill() -> None:
        while len(running) < pool.capacity + pool.queued:
            key = scheduler.next_task(direct_only=len(running) >= pool.capacity)
            if key is None:
                return
            warm = scheduler.warm_start(key) if warm_start and scheduler.warms(key) else None
            warm_files = recent.get(warm) if warm else None
            task = _task(sweep, key, warm_files, store.folder_of(*warm) if warm else None,
                         _previous(sweep, scheduler, recent, store, key, warm, warm_files))
            running[pool.submit(solve_point, task)] = (key, warm)

    completed = 0
    while True:
        fill()
        if not running:
            return failures
        finished = _finished(running, pool)
        submitted = [key for key, _ in running.values()]      # in the order submitted
        arrived, lost = [], []
        for future in finished:
            key, warm = running.pop(future)
            try:
                answer = future.result()
                record = _record(sweep, answer, warm)
            except BrokenProcessPool:
                lost.append(key)
                continue
            except Exception as error:       # noqa: BLE001 -- a bug or a solver crash in a worker:
                record, answer = _crash(sweep, key, warm, error), {}   # recorded, retried later
            scheduler.finish(key, record.outcome in USABLE)
            arrived.append((key, record, answer))
        _raise_failed(saves)
        for key, record, answer in arrived:
            saves.append(writers.submit(store.save, record, answer))
            if record.outcome in USABLE:
                recent.put(key, answer["files"], saves[-1])
        if not lost:
            fill()
        completed += len(arrived)
        bar.update(len(arrived))
        failures += sum(record.outcome not in USABLE for _, record, _ in arrived)
        bar.set_postfix(failed=failures, refresh=False)
        if lost:
            raise _PoolDied(*_in_flight(submitted, arrived, pool.capacity), completed)
