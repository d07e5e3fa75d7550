"""Tilt scenarios: the push-off's motion judged on planes tilted otherwise than planned.

A servo leg tracks joint angles, so a plan made for the tilt φ moves its joints the same way on a
plane whose tilt is φ_s ≠ φ. Its motion relative to the foot is then the same, and only gravity's
direction in the foot's frame changes: the torques it needs (the inverse dynamics
H·q̈ + C·q̇ + G(φ_s)), the ground reaction, the ZMP and the friction ratio are those of the same
q, q̇, q̈ evaluated at φ_s by the shared metric code (:func:`jumpopt.metrics.evaluate_samples`).
``collocation.tilt_scenarios`` (:attr:`jumpopt.problem.JumpProblem.scenario_tilts`) lists the
tilts a plan must hold at.

:func:`scenario_checks` are the checks of :mod:`jumpopt.verdict` that depend on the tilt (the
joints' torque limits and actuator envelopes, friction, ZMP and N ≥ 0; positions and speeds are
the plan's own) on such a trajectory, with one difference: **N ≥ 0 is judged until the load
falls below** ``metrics.zmp_force_threshold``·M·g **for the last time**. At take-off the planned
motion leaves the nominal plane with zero force; at another tilt the same motion needs
N_s = M·g·(cos φ_s − cos φ) there, a pull of ≈ M·g·sin φ·|φ_s − φ| for the tilt that is steeper
(0.7 % of M·g at 10° + 2°): the foot leaves that plane that much earlier, with the ground carrying
less than the threshold share of the weight, which is no failure of the plan. The verdict
(:func:`jumpopt.judge.plan_checks`) and the optimizer's mesh refinement
(:func:`jumpopt.ocp.refine.measure`) both use these checks; :func:`scenario_margins` reads each
scenario's margins from them.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .problem import JumpProblem
from .robot import JOINTS, LegModel
from .trajectory import Trajectory
from .verdict import TOLERANCES, CheckSeries, Tolerances, ground_checks, joint_checks

#: The checks of :mod:`jumpopt.verdict` that depend on the tilt, judged for each scenario.
SCENARIO_CHECKS = ("torque_limit", "actuator_envelope", "friction", "zmp", "normal_force")


def scenario_phase(tilt: float) -> str:
    """The phase label of a scenario's checks (it names the scenario in a violation)."""
    return f"push-off at the scenario tilt φ = {math.degrees(tilt):.6g}°"


def scenario_checks(model: LegModel, problem: JumpProblem, tilt: float, trajectory: Trajectory,
                    zmp_margin: float = 0.0,
                    tolerances: Tolerances = TOLERANCES) -> list[CheckSeries]:
    """The tilt-dependent checks of the push-off ``trajectory`` evaluated at ``tilt`` [rad] (its
    torques the inverse dynamics at that tilt; see the module docstring), phase
    :func:`scenario_phase`. ``zmp_margin`` [m] as in :func:`jumpopt.verdict.sample_checks`."""
    at_tilt = problem.model_copy(update={"tilt": float(tilt)})
    phase = scenario_phase(tilt)
    checks = [series for series in joint_checks(at_tilt, trajectory, phase, tolerances)
              if series.check in SCENARIO_CHECKS]
    weight = model.total_mass * model.gravity
    loaded = trajectory.grf_normal >= problem.metrics.zmp_force_threshold * weight
    unloaded = float(trajectory.t[loaded].max()) if np.any(loaded) else -math.inf
    for series in ground_checks(model, at_tilt, trajectory, phase, zmp_margin, tolerances):
        if series.check == "normal_force":
            series = replace(series, excess=np.where(series.t <= unloaded, series.excess,
                                                     -math.inf))
        checks.append(series)
    return checks


def scenario_margins(tilt: float, checks: list[CheckSeries]) -> dict:
    """A scenario's margins from its :func:`scenario_checks` on a dense grid: the ZMP's smallest
    distance inside the sole [m] and the largest friction ratio while loaded, the peak |τ| per
    joint [N·m], the smallest normal force before the take-off instant [N] (slightly negative for
    a steeper tilt after the load's last fall below the threshold: see the module docstring), and
    whether every check holds."""
    def over(name: str, joint: str | None = None) -> np.ndarray:
        series = next(s for s in checks if s.check == name and s.joint == joint)
        return series.value[series.applies]

    normal = next(s for s in checks if s.check == "normal_force")

    def extreme(values: np.ndarray, pick) -> float | None:
        return float(pick(values)) if values.size else None

    return {"tilt": float(tilt), "holds": all(series.holds for series in checks),
            "zmp_margin": extreme(over("zmp"), np.min),
            "friction_ratio_max": extreme(over("friction"), np.max),
            "peak_torque": {joint: float(np.max(np.abs(over("torque_limit", joint))))
                            for joint in JOINTS},
            "min_normal_force": float(np.min(normal.value[normal.t < normal.t.max()]))}


__all__ = ["SCENARIO_CHECKS", "scenario_checks", "scenario_margins", "scenario_phase"]
