"""One robustness run: draw its perturbation, play the plan in the perturbed world, judge it.

:func:`play_run` never raises for what a simulation does: a run that diverges, or that raises
inside MuJoCo or the measures, is a failed run with its reason. Its record is plain JSON data
(:class:`RunRecord` fields), so it crosses process boundaries and is written as it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..result import PlanResult
from ..sim.settings import SimulationSettings
from ..sim.simulate import simulate_result
from .draw import Perturbation
from .spec import PerturbationSpec

#: The checks that judge a run (those the simulation made: the landing's only for whole jumps).
#: Left out: ``apex``, the CoM's absolute height, which a mass or CoM error moves without any
#: change in the jump (5 % of a link's mass moves it by millimetres; the tolerance is 10 % of a
#: 13 mm rise), and ``tracking``, a diagnostic of the controller whose effects the others judge.
#: Every check's value is still recorded.
VERDICT_CHECKS = ("takeoff_time", "takeoff_velocity", "no_slip", "no_tip", "touchdown_attitude",
                  "landing_slip", "no_liftoff", "final_posture", "final_rest")


@dataclass(frozen=True)
class RunTask:
    """What a worker needs for run ``index``: the plan, the spec, the base settings and the seed."""

    plan: PlanResult
    spec: PerturbationSpec
    settings: SimulationSettings
    index: int
    seed: int


def _finite(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) and math.isfinite(value) else None


def failed_record(task: RunTask, reason: str) -> dict[str, Any]:
    """The record of a run that produced no simulation (it raised, or its worker died)."""
    return {"index": task.index, "seed": task.seed,
            "perturbation": Perturbation.draw(task.spec, task.seed).columns(), "passed": False,
            "reason": reason, "failed_checks": [], "checks": {}, "stopped_by": None,
            "takeoff_time": None, "takeoff_speed": None, "touchdown_pitch": None,
            "final_pitch": None}


def play_run(task: RunTask) -> dict[str, Any]:
    """The record of one run (JSON-ready):

    ``index``, ``seed``; ``perturbation`` (:meth:`Perturbation.columns`); ``passed`` (every check
    of :data:`VERDICT_CHECKS` that the simulation made held); ``reason`` (``ok``, ``checks`` when
    some failed, ``diverged`` when the simulation blew up, or ``error: …`` when it raised);
    ``failed_checks`` (of the verdict's); ``checks`` {name: value or None} (all of the
    simulation's); ``stopped_by``; ``takeoff_time`` [s], ``takeoff_speed`` [m/s] (|v_CoM| at
    take-off), ``touchdown_pitch`` [rad] (the landing attitude: foot against the plane, heel up
    positive) and, for whole jumps, ``final_pitch`` [rad]; None where not reached.
    """
    perturbation = Perturbation.draw(task.spec, task.seed)
    record: dict[str, Any] = {"index": task.index, "seed": task.seed,
                              "perturbation": perturbation.columns()}
    try:
        settings = task.settings.model_copy(update={"friction": perturbation.friction})
        report = simulate_result(task.plan, settings, disturbance=perturbation.disturbance(task.plan))
    except Exception as exc:                      # a failed run, never a crash of the campaign
        return failed_record(task, f"error: {type(exc).__name__}: {exc}")
    m = report.measures
    failed = [check.name for check in report.checks
              if check.name in VERDICT_CHECKS and not check.passed]
    reason = "diverged" if report.stopped_by == "diverged" else ("checks" if failed else "ok")
    speed = (math.hypot(m.takeoff_velocity["x"], m.takeoff_velocity["y"])
             if m.takeoff_velocity is not None else None)
    return {**record, "passed": not failed and reason == "ok", "reason": reason,
            "failed_checks": failed,
            "checks": {check.name: _finite(check.value) for check in report.checks},
            "stopped_by": report.stopped_by, "takeoff_time": _finite(m.takeoff_time),
            "takeoff_speed": _finite(speed), "touchdown_pitch": _finite(m.touchdown_pitch),
            "final_pitch": _finite(m.final_pitch)}
