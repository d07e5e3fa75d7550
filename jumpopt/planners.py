"""The planner registry: ``solve(problem)`` dispatches on ``problem.method``.

Every planner is a function ``JumpProblem -> PlanResult`` registered under one name in
:data:`PLANNERS`; adding a planner is one entry here (and its name in
:data:`jumpopt.problem.METHODS`, which the problem schema validates against).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Protocol

from .errors import ProblemError
from .heuristic import plan_heuristic
from .judge import with_verdict
from .problem import JumpProblem, load_problem
from .result import PlanResult, WarmStart


class Planner(Protocol):
    """A planner session: builds what it needs once, then solves many problems.

    ``solve(problem, warm_start)`` returns a :class:`PlanResult`; ``warm_start`` is an earlier
    result of the same planner (a neighbouring problem), or its :class:`WarmStart`, that an
    iterative planner may start from, and that a direct one ignores. A session holds solver
    objects and must not cross processes: make one per process with :func:`make_planner`.
    """

    def solve(self, problem: JumpProblem,
              warm_start: PlanResult | WarmStart | None = None) -> PlanResult: ...


class FunctionPlanner:
    """A :class:`Planner` around a plain function ``JumpProblem -> PlanResult`` (no warm start)."""

    def __init__(self, function: Callable[[JumpProblem], PlanResult]):
        self._function = function

    def solve(self, problem: JumpProblem,
              warm_start: PlanResult | WarmStart | None = None) -> PlanResult:
        return self._function(problem)


def _collocation_planner(reproducible: bool) -> Planner:
    from .optimizer import CollocationPlanner  # imported on demand: builds NLPs

    return CollocationPlanner("expanded" if reproducible else None)


#: Planner factories by method name; the argument asks for a reproducible session (see
#: :func:`make_planner`).
PLANNERS: dict[str, Callable[[bool], Planner]] = {
    "heuristic": lambda reproducible: FunctionPlanner(plan_heuristic),
    "collocation": _collocation_planner,
}


#: The methods whose planners start from a warm start; every other planner is direct
#: (a :class:`FunctionPlanner`: it ignores one).
WARM_STARTED_METHODS = ("collocation",)


def takes_warm_start(method: str) -> bool:
    """Whether the planner of ``method`` uses a warm start (see :data:`WARM_STARTED_METHODS`)."""
    return method in WARM_STARTED_METHODS


def make_planner(method: str, reproducible: bool = False) -> Planner:
    """A new planner session for ``method``; unknown names list the valid ones.

    ``reproducible``: each result depends only on its problem and warm start, never on what the
    session solved before (a sweep's workers take its points in any order). The collocation
    planner then always evaluates the expanded SX instead of the MX graph for its first solves:
    the two agree to rounding, not bit for bit."""
    try:
        factory = PLANNERS[method]
    except KeyError:
        raise ProblemError(f"method: unknown planner {method!r}; valid methods are "
                           f"{sorted(PLANNERS)}") from None
    return factory(reproducible)


def solve(problem: JumpProblem | str | Path) -> PlanResult:
    """Plan ``problem`` (a :class:`JumpProblem` or the path of a problem file) with its method;
    the result carries its verdict (:func:`jumpopt.judge.plan_verdict`)."""
    if not isinstance(problem, JumpProblem):
        problem = load_problem(problem)
    return with_verdict(make_planner(problem.method).solve(problem))
