"""Written samples are the plan: every trajectory sample comes from the stages' interpolants.

States, rates and accelerations are the scheme's polynomials (consistent with each other by
construction) and the torques the plan's own torque polynomial, so integrating the written flight
torques from the written take-off state reproduces the written flight, to the dynamics residual
that mesh refinement bounds. Ground reaction, ZMP, CoM and momentum are those of the written
motion, by the shared metric code.
"""

from __future__ import annotations

import numpy as np

from ..metrics import (
    evaluate_flight_samples,
    evaluate_samples,
    flight_summary,
    landing_summary,
    on_landed_foot,
    touchdown_summary,
)
from ..plane import sole_angle
from ..problem import JumpProblem
from ..robot import LegModel
from ..trajectory import Trajectory
from .stages import StageInterpolant, impact


def stance_samples(model: LegModel, phi: float, interpolant: StageInterpolant, t: np.ndarray,
                   start: float = 0.0) -> Trajectory:
    """A stance stage at stage-local instants ``t`` (n,) [s], stamped ``start + t``."""
    q, qd, qdd, tau = interpolant(t)
    return evaluate_samples(model, phi, start + t, q, qd, qdd, tau=tau)


def flight_samples(model: LegModel, interpolant: StageInterpolant, t: np.ndarray,
                   start: float = 0.0) -> Trajectory:
    """The flight stage at stage-local instants ``t`` (n,) [s], stamped ``start + t``."""
    Q, dQ, ddQ, tau = interpolant(t)
    return evaluate_flight_samples(model, start + t, Q, dQ, ddQ, tau=tau)


def with_foot(trajectory: Trajectory, phi: float) -> Trajectory:
    """A push-off trajectory with its (resting, flat) foot columns."""
    fields = dict(trajectory.__dict__)
    fields["foot"] = np.tile([0.0, 0.0, sole_angle(phi)], (len(trajectory), 1))
    return Trajectory(**fields)


def impact_impulse(model: LegModel, phi: float, Q: np.ndarray, dQ: np.ndarray) -> np.ndarray:
    """(normal, tangential, moment about the toe) of a plastic, flat touchdown [N·s, N·m·s]."""
    return np.asarray(impact(model, Q, dQ, phi)[1]).ravel()


def whole_jump(problem: JumpProblem, model: LegModel, interpolants: dict[str, StageInterpolant],
               pushoff: Trajectory) -> tuple[Trajectory, dict]:
    """The whole jump's trajectory (phase-labelled; the push-off as given) and its ``phases``
    summary: durations, the flight (apex, rotation, momentum drift), the touchdown, the impact
    impulse and the landing's metrics."""
    phi, count = problem.tilt, problem.evaluation.sample_count
    takeoff = float(pushoff.t[-1])
    flight_plan = interpolants["flight"]
    flight = flight_samples(model, flight_plan, np.linspace(0.0, flight_plan.duration, count),
                            takeoff)
    Q_td, dQ_td = flight_plan.q[-1], flight_plan.qd[-1]
    summary = {"pushoff": {"duration": takeoff},
               "flight": {**flight_summary(flight),
                          "touchdown": touchdown_summary(model, phi, Q_td, dQ_td,
                                                         problem.flight.landing_height)}}
    parts, labels = [with_foot(pushoff, phi), flight], ["pushoff", "flight"]
    if "landing" in interpolants:
        landing_plan = interpolants["landing"]
        relative = stance_samples(model, phi, landing_plan,
                                  np.linspace(0.0, landing_plan.duration, count),
                                  takeoff + flight_plan.duration)
        landing = on_landed_foot(relative, Q_td[:2], phi)
        parts.append(landing)
        labels.append("landing")
        normal, tangential, moment = impact_impulse(model, phi, Q_td, dQ_td)
        summary["flight"]["touchdown"]["impact_impulse"] = {
            "normal": float(normal), "tangential": float(tangential),
            "moment_about_toe": float(moment)}
        summary["landing"] = landing_summary(model, phi, landing, problem.metrics)
    return Trajectory.concatenate(parts, labels), summary
