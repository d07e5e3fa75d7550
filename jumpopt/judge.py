"""Judging a plan: its metrics recomputed by the one metric code on a dense grid.

A planner reports metrics on its own samples (the heuristic on 201 exact instants, an optimizer
perhaps only at its knots). To compare plans fairly, :func:`judge` evaluates every plan the same
way, from nothing but what its result holds (the problem and the sampled q, q̇, q̈): the motion is
interpolated between the samples and evaluated densely (:func:`jumpopt.metrics.evaluate_dense`),
then summarized (:func:`jumpopt.metrics.summarize`). A result folder therefore judges the same as
the result in memory.
"""

from __future__ import annotations

from dataclasses import replace

from .errors import ProblemError
from .metrics import DENSE_SAMPLES, evaluate_dense, summarize, takeoff_landing
from .result import PlanResult
from .robot import leg_model
from .trajectory import Trajectory


def dense_motion(result: PlanResult, samples: int = DENSE_SAMPLES) -> Trajectory:
    """The plan's motion evaluated on the dense grid of :func:`jumpopt.metrics.evaluate_dense`.

    Raises :class:`ProblemError` for a plan sampled in ``paper`` mode: its backward differences
    are not the derivatives of its angles, so there is no motion to interpolate between samples.
    """
    problem = result.problem
    if problem.evaluation.mode == "paper":
        raise ProblemError(
            f"{problem.name or 'problem'}: evaluation.mode: 'paper' samples joint rates by backward "
            "differences, which are not the derivatives of the sampled angles; judging a plan "
            "between its samples needs evaluation.mode: exact")
    model = leg_model(problem.robot)
    return evaluate_dense(model, problem.tilt, result.trajectory, problem.metrics, samples)


def judge(result: PlanResult, samples: int = DENSE_SAMPLES,
          motion: Trajectory | None = None) -> PlanResult:
    """``result`` with its metrics and landing recomputed on the dense grid.

    The trajectory stays the plan's own samples; ``details["judged"]`` records the grid.
    ``motion`` is :func:`dense_motion` of ``result``, when the caller already has it.
    """
    if motion is None:
        motion = dense_motion(result, samples)
    problem = result.problem
    model = leg_model(problem.robot)
    landing = takeoff_landing(model, problem.tilt, result.trajectory)
    metrics = summarize(model, problem.tilt, motion, problem.metrics, landing=landing)
    judged = {"dense_samples": samples, "instants": len(motion)}
    return replace(result, metrics=metrics, landing=landing,
                   details={**result.details, "judged": judged})
