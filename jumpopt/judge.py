"""Judging a plan: its metrics recomputed by the one metric code on one dense grid.

A planner reports metrics on its own samples: the heuristic on ``evaluation.samples`` instants, the
optimizer on its interpolant resampled likewise. Those numbers depend on the sampling (the
heuristic's ZMP margin reads +22 mm at 50 samples, −3.8 mm at 201 and −34.2 mm in the limit; see
docs/comparison.md). :func:`judge` evaluates every plan the same way instead, from nothing but what
its result holds: its continuous motion (:func:`plan_motion`) is evaluated on
:func:`jumpopt.metrics.dense_instants` refined at the force threshold
(:func:`jumpopt.metrics.evaluate_dense`) and summarized (:func:`jumpopt.metrics.summarize`).

The continuous motion of a plan is the planner's own:

* ``heuristic``: the CoM law and inverse kinematics, rebuilt from the result's problem
  (:class:`jumpopt.heuristic.HeuristicPlan`), exact at every instant;
* ``collocation``: the push-off stage's interpolant (the scheme's polynomials, exact between the
  knots), rebuilt from ``details["stages"]`` (:class:`jumpopt.ocp.stages.StageInterpolant`);
* anything else: the result's own samples, interpolated between them
  (:func:`jumpopt.metrics.sampled_motion`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .errors import ProblemError, ResultError
from .heuristic import HeuristicPlan
from .metrics import (
    DENSE_SAMPLES,
    Motion,
    dense_instants,
    evaluate_dense,
    sampled_motion,
    summarize,
    takeoff_landing,
)
from .result import PlanResult
from .robot import leg_model
from .scenarios import scenario_checks, scenario_margins, scenario_phase
from .trajectory import Trajectory
from .verdict import CheckSeries, Verdict, sample_checks, touchdown_checks, verdict_of


def plan_motion(result: PlanResult) -> tuple[str, Motion]:
    """The plan's continuous push-off motion (see the module docstring) and the name of its
    source (a whole-jump plan is judged on its push-off, the phase these metrics describe)."""
    pushoff = result.trajectory.select("pushoff")
    duration = float(pushoff.t[-1])
    if result.method == "heuristic":
        plan = HeuristicPlan.build(result.problem)
        if abs(plan.takeoff_time - duration) > 1e-9 * duration:
            raise ResultError(f"the trajectory ends at {duration:.9g} s but its problem's heuristic "
                              f"plan takes off at {plan.takeoff_time:.9g} s: the result does not "
                              "match its problem")
        return "heuristic plan", plan.states
    stage = result.details.get("stages", {}).get("pushoff")
    if result.method == "collocation" and stage:
        return "collocation interpolant", _stage_motion(stage)
    if result.problem.evaluation.mode == "paper":
        raise ProblemError(
            f"{result.problem.name or 'problem'}: evaluation.mode: 'paper' samples joint rates by "
            "backward differences, which are not the derivatives of the sampled angles; judging a "
            f"{result.method} plan between its samples needs evaluation.mode: exact")
    return "samples", sampled_motion(pushoff)


def _stage_motion(data: dict) -> Motion:
    from .ocp.stages import StageInterpolant  # the optimizer's wing, imported when needed

    try:
        return StageInterpolant.from_data(data).motion
    except (KeyError, TypeError, ValueError) as exc:
        raise ResultError(f"details.stages.pushoff: malformed collocation stage ({exc})") from None


def dense_motion(result: PlanResult, samples: int = DENSE_SAMPLES,
                 motion: Motion | None = None) -> Trajectory:
    """The plan's continuous motion (default :func:`plan_motion`) on the dense grid of :func:`judge`."""
    if motion is None:
        motion = plan_motion(result)[1]
    problem = result.problem
    model = leg_model(problem.robot)
    instants = dense_instants(result.trajectory.select("pushoff").t, samples)
    return evaluate_dense(model, problem.tilt, motion, instants, problem.metrics)


def judge(result: PlanResult, samples: int = DENSE_SAMPLES,
          motion: Trajectory | None = None) -> PlanResult:
    """``result`` with its metrics and landing recomputed on the dense grid.

    The trajectory stays the plan's own samples; ``details["judged"]`` records the grid and the
    source of the motion. ``motion`` is :func:`dense_motion` of ``result``, when the caller has it.
    """
    source, continuous = plan_motion(result)
    if motion is None:
        motion = dense_motion(result, samples, continuous)
    problem = result.problem
    model = leg_model(problem.robot)
    landing = takeoff_landing(model, problem.tilt, motion)
    metrics = summarize(model, problem.tilt, motion, problem.metrics, landing=landing)
    judged = {"dense_samples": samples, "instants": len(motion), "motion": source}
    return _judged(result, motion, source, metrics=metrics, landing=landing,
                   details={"judged": judged})


def _dense_phase(result: PlanResult, model, phase: str,
                 samples: int = DENSE_SAMPLES) -> Trajectory | None:
    """A whole jump's flight or landing on ``samples`` uniform instants of the optimizer's own
    stage interpolant (the landing on the landed foot); None for a plan without stages."""
    stages = result.details.get("stages") or {}
    if result.method != "collocation" or phase not in stages or "flight" not in stages:
        return None
    from .metrics import on_landed_foot  # the optimizer's wing, imported when needed
    from .ocp.samples import flight_samples, stance_samples
    from .ocp.stages import StageInterpolant

    plans = {name: StageInterpolant.from_data(data) for name, data in stages.items()}
    plan, phi = plans[phase], result.problem.tilt
    t = np.linspace(0.0, plan.duration, samples)
    start = plans["pushoff"].duration
    if phase == "flight":
        return flight_samples(model, plan, t, start)
    landed = stance_samples(model, phi, plan, t, start + plans["flight"].duration)
    return on_landed_foot(landed, plans["flight"].q[-1][:2], phi)


def plan_checks(result: PlanResult, motion: Trajectory | None = None,
                source: str | None = None) -> tuple[list[CheckSeries], str]:
    """Every check of a plan (:mod:`jumpopt.verdict`) and a sentence saying what was checked.

    The push-off is checked on the plan's own continuous motion on the dense grid
    (:func:`dense_motion`; ``motion`` and its ``source`` when the caller has them), or on its
    samples when the plan has no continuous motion to judge (a non-heuristic plan evaluated in
    paper mode); a flight and a landing on the dense grid of the optimizer's stage interpolants
    (:func:`_dense_phase`), else on their samples (the landing on the landed foot); a whole
    jump's touchdown from
    ``phases.flight.touchdown``.
    """
    problem = result.problem
    model = leg_model(problem.robot)
    if motion is None:
        try:
            source, continuous = plan_motion(result)
        except ProblemError:
            source, motion = "samples", result.trajectory.select("pushoff")
        else:
            motion = dense_motion(result, motion=continuous)
    checks = sample_checks(model, problem, motion, phase="pushoff")
    checked = [f"push-off on {len(motion)} instants ({source or 'dense motion'})"]
    for tilt, scenario in scenario_motions(result, model):
        checks += scenario_checks(model, problem, tilt, scenario)
        checked.append(f"{scenario_phase(tilt)} on {len(scenario)} instants")
    phases = result.trajectory.phase or ()
    for phase in ("flight", "landing"):
        if phase in phases:
            part = _dense_phase(result, model, phase)
            if part is None:
                part = result.trajectory.select(phase)
                checked.append(f"{phase} on its {len(part)} samples")
            else:
                checked.append(f"{phase} on {len(part)} instants of its interpolant")
            checks += sample_checks(model, problem, part, phase=phase)
    touchdown = ((result.phases or {}).get("flight") or {}).get("touchdown")
    if touchdown is not None and "flight" in phases:
        instant = float(result.trajectory.select("flight").t[-1])
        checks += touchdown_checks(model, problem, touchdown, instant)
        checked.append("touchdown")
    return checks, "; ".join(checked)


def scenario_motions(result: PlanResult, model) -> list[tuple[float, Trajectory]]:
    """Each tilt scenario of the plan's problem (:attr:`~jumpopt.problem.JumpProblem.scenario_tilts`)
    and the plan's push-off motion evaluated at it on the dense grid (the torques the motion
    needs at that tilt); empty without scenarios. A plan without a continuous motion is
    evaluated on its samples."""
    problem = result.problem
    if not problem.scenario_tilts:
        return []
    pushoff = result.trajectory.select("pushoff")
    try:
        continuous = plan_motion(result)[1]
    except ProblemError:
        continuous = sampled_motion(pushoff)
    instants = dense_instants(pushoff.t)
    return [(tilt, evaluate_dense(model, tilt, continuous, instants, problem.metrics))
            for tilt in problem.scenario_tilts]


def plan_verdict(result: PlanResult, motion: Trajectory | None = None,
                 source: str | None = None) -> Verdict:
    """The one verdict of a plan: ok only when every check of :func:`plan_checks` holds."""
    checks, checked = plan_checks(result, motion, source)
    return verdict_of(checks, checked)


def scenario_report(result: PlanResult, checks: list[CheckSeries]) -> list[dict]:
    """Each tilt scenario's margins (:func:`jumpopt.scenarios.scenario_margins`) from the
    plan's checks."""
    return [scenario_margins(tilt, [c for c in checks if c.phase == scenario_phase(tilt)])
            for tilt in result.problem.scenario_tilts]


def _judged(result: PlanResult, motion: Trajectory | None = None, source: str | None = None,
            **changes) -> PlanResult:
    """``result`` with its verdict and, for a plan with tilt scenarios, ``details.tilt_scenarios``
    (each scenario's margins)."""
    checks, checked = plan_checks(result, motion, source)
    details = {**result.details, **changes.pop("details", {})}
    if result.problem.scenario_tilts:
        details["tilt_scenarios"] = scenario_report(result, checks)
    return replace(result, verdict=verdict_of(checks, checked), details=details, **changes)


def with_verdict(result: PlanResult) -> PlanResult:
    """``result`` carrying its :func:`plan_verdict` (written to ``summary.json``) and, with tilt
    scenarios, each scenario's margins in ``details.tilt_scenarios``."""
    return _judged(result)
