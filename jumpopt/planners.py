"""The planner registry: ``solve(problem)`` dispatches on ``problem.method``.

Every planner is a function ``JumpProblem -> PlanResult`` registered under one name in
:data:`PLANNERS`; adding a planner is one entry here (and its name in
:data:`jumpopt.problem.METHODS`, which the problem schema validates against).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from .errors import ProblemError
from .heuristic import plan_heuristic
from .problem import JumpProblem, load_problem
from .result import PlanResult

#: Planner functions by method name.
PLANNERS: dict[str, Callable[[JumpProblem], PlanResult]] = {
    "heuristic": plan_heuristic,
}


def solve(problem: JumpProblem | str | Path) -> PlanResult:
    """Plan ``problem`` (a :class:`JumpProblem` or the path of a problem file) with its method."""
    if not isinstance(problem, JumpProblem):
        problem = load_problem(problem)
    try:
        planner = PLANNERS[problem.method]
    except KeyError:
        raise ProblemError(f"method: unknown planner {problem.method!r}; valid methods are "
                           f"{sorted(PLANNERS)}") from None
    return planner(problem)
