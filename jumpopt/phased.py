"""Bounds, initial guess and result assembly for the flight and landing phases of a
:class:`jumpopt.fulljump.JumpNLP` (the push-off parts live in :mod:`jumpopt.optimizer`)."""

from __future__ import annotations

import math

import numpy as np

from .errors import ProblemError
from .flight import paper_landing_estimate
from .freeflight import fly
from .heuristic import ankle_angle_for_com_y
from .interpolation import trapezoidal_states
from .metrics import (
    evaluate_flight_samples,
    evaluate_samples,
    flight_summary,
    landing_summary,
    on_landed_foot,
    touchdown_summary,
)
from .problem import JumpProblem
from .robot import JOINTS, LegModel
from .trajectory import Trajectory

#: Initial guess of the landing phase's duration [s].
LANDING_GUESS_DURATION = 0.3


def crouch_posture(problem: JumpProblem, model: LegModel) -> np.ndarray:
    """The landing's final crouch (θ3, θ4 = −θ5, θ5), checked against the joint limits and the ZMP
    margin; :class:`ProblemError` names the field when it cannot be held."""
    landing = problem.landing
    try:
        ankle = ankle_angle_for_com_y(model, problem.tilt, landing.hip_angle, landing.com_y)
    except ProblemError as exc:
        raise ProblemError(f"landing.com_y: {exc}") from None
    posture = np.array([ankle, -landing.hip_angle, landing.hip_angle])
    for k, (link, joint) in enumerate(zip(problem.robot.links, JOINTS, strict=True)):
        low, high = link.limits.position
        if not low <= posture[k] <= high:
            raise ProblemError(f"landing.hip_angle: the crouch puts the {joint} at "
                               f"{posture[k]:.6g} rad, outside its limits [{low:.6g}, {high:.6g}]")
    heel, _ = model.support_interval(problem.tilt)
    margin = problem.collocation.zmp_margin
    if not heel + margin <= landing.com_y <= -margin:
        raise ProblemError(f"landing.com_y: {landing.com_y} m is not {margin} m inside the sole "
                           f"[{heel:.6g}, 0] m")
    return posture


def phase_parameters(problem: JumpProblem) -> dict[str, float]:
    flight = problem.flight
    return {"landing_height": flight.landing_height,
            "heel_lift": problem.robot.foot.length * math.sin(flight.attitude_tolerance),
            "cog_margin": flight.cog_margin, "clearance": flight.clearance}


def phase_bounds(nlp, problem: JumpProblem, crouch: np.ndarray | None,
                 lower: dict[str, np.ndarray], upper: dict[str, np.ndarray]) -> None:
    """Add the bounds of the flight and landing blocks (joint limits, the crouch at rest)."""
    links = problem.robot.links
    q_low = np.array([link.limits.position[0] for link in links])
    q_high = np.array([link.limits.position[1] for link in links])
    speed = np.array([link.limits.velocity for link in links])
    torque = np.array([link.limits.torque for link in links])
    nf = nlp.structure.flight_knots
    free = np.full((3, nf), math.inf)
    lower["flight_Q"] = np.vstack([-free, np.repeat(q_low[:, None], nf, axis=1)])
    upper["flight_Q"] = np.vstack([free, np.repeat(q_high[:, None], nf, axis=1)])
    lower["flight_dQ"] = np.vstack([-free, np.repeat(-speed[:, None], nf, axis=1)])
    upper["flight_dQ"] = np.vstack([free, np.repeat(speed[:, None], nf, axis=1)])
    lower["flight_ddQ"], upper["flight_ddQ"] = np.full((6, nf), -math.inf), np.full((6, nf), math.inf)
    lower["flight_tau"] = np.repeat(-torque[:, None], nf, axis=1)
    upper["flight_tau"] = np.repeat(torque[:, None], nf, axis=1)
    duration = problem.flight.duration
    lower["flight_duration"], upper["flight_duration"] = [[duration.min]], [[duration.max]]
    if not nlp.has_landing:
        return
    nl = nlp.structure.landing_knots
    lower["landing_q"] = np.repeat(q_low[:, None], nl, axis=1)
    upper["landing_q"] = np.repeat(q_high[:, None], nl, axis=1)
    lower["landing_qd"] = np.repeat(-speed[:, None], nl, axis=1)
    upper["landing_qd"] = np.repeat(speed[:, None], nl, axis=1)
    lower["landing_qdd"], upper["landing_qdd"] = np.full((3, nl), -math.inf), np.full((3, nl), math.inf)
    lower["landing_tau"] = np.repeat(-torque[:, None], nl, axis=1)
    upper["landing_tau"] = np.repeat(torque[:, None], nl, axis=1)
    lower["landing_q"][:, -1] = upper["landing_q"][:, -1] = crouch
    lower["landing_qd"][:, -1] = upper["landing_qd"][:, -1] = 0.0
    duration = problem.landing.duration
    lower["landing_duration"], upper["landing_duration"] = [[duration.min]], [[duration.max]]


def phase_guess(nlp, model: LegModel, phi: float, q_to: np.ndarray, qd_to: np.ndarray,
                crouch: np.ndarray | None, values: dict[str, np.ndarray]) -> None:
    """Add a flight and a landing to a push-off guess that takes off at (``q_to``, ``qd_to``).

    The flight is that take-off state flown freely with the joints locked, and with the ankle
    levelled as eq. 39 intends when the take-off has angular momentum; the landing a smooth
    move from touchdown into the crouch.
    """
    com_velocity = np.asarray(model.com_velocity(q_to, qd_to, phi)).ravel()
    estimate = paper_landing_estimate(model, phi, q_to, qd_to, com_velocity)
    mode = "eq39" if abs(estimate.rotation) > 1e-6 else "locked"
    flight = fly(model, phi, q_to, qd_to, mode, estimate)
    nf = nlp.structure.flight_knots
    t = np.linspace(0.0, flight.t[-1], nf)
    Q = np.column_stack([np.interp(t, flight.t, flight.Q[:, j]) for j in range(6)])
    dQ = np.column_stack([np.interp(t, flight.t, flight.dQ[:, j]) for j in range(6)])
    dQ[0] = np.concatenate([np.zeros(3), qd_to])   # the take-off state (before the joints lock)
    ddQ = np.gradient(dQ, t, axis=0)
    tau = np.asarray(model.floating.inverse_dynamics.map(nf)(Q.T, dQ.T, ddQ.T))[3:, :]
    values.update({"flight_Q": Q.T, "flight_dQ": dQ.T, "flight_ddQ": ddQ.T, "flight_tau": tau,
                   "flight_duration": [[flight.t[-1]]]})
    if not nlp.has_landing:
        return
    nl = nlp.structure.landing_knots
    s = np.linspace(0.0, 1.0, nl)
    start, duration = Q[-1, 3:], LANDING_GUESS_DURATION
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    rate = 30 * s**2 * (1 - s) ** 2 / duration
    accel = 60 * s * (1 - s) * (1 - 2 * s) / duration**2
    change = (crouch - start)[:, None]
    q, qd, qdd = start[:, None] + change * shape, change * rate, change * accel
    tau = np.asarray(model.inverse_dynamics.map(nl)(q, qd, qdd, phi))
    values.update({"landing_q": q, "landing_qd": qd, "landing_qdd": qdd, "landing_tau": tau,
                   "landing_duration": [[duration]]})


def assemble(problem: JumpProblem, model: LegModel, nlp, values: dict[str, np.ndarray],
             impulse: np.ndarray, pushoff: Trajectory) -> tuple[Trajectory, dict]:
    """The whole jump's trajectory (phase-labelled) and its ``phases`` summary."""
    phi, count = problem.tilt, problem.evaluation.sample_count
    takeoff = float(pushoff.t[-1])
    parts, labels = [_with_foot(pushoff, phi)], ["pushoff"]
    flight_time = float(values["flight_duration"][0, 0])
    t = np.linspace(0.0, flight_time, count)
    Q, dQ, ddQ = trapezoidal_states(values["flight_Q"], values["flight_dQ"], values["flight_ddQ"],
                                    flight_time, t)
    flight = evaluate_flight_samples(model, takeoff + t, Q, dQ, ddQ)
    parts.append(flight)
    labels.append("flight")
    Q_td, dQ_td = values["flight_Q"][:, -1], values["flight_dQ"][:, -1]
    summary = {"pushoff": {"duration": takeoff},
               "flight": {**flight_summary(flight),
                          "touchdown": touchdown_summary(model, phi, Q_td, dQ_td,
                                                         problem.flight.landing_height)}}
    if nlp.has_landing:
        landing_time = float(values["landing_duration"][0, 0])
        t = np.linspace(0.0, landing_time, count)
        q, qd, qdd = trapezoidal_states(values["landing_q"], values["landing_qd"],
                                        values["landing_qdd"], landing_time, t)
        relative = evaluate_samples(model, phi, takeoff + flight_time + t, q, qd, qdd)
        landing = on_landed_foot(relative, Q_td[:2], phi)
        parts.append(landing)
        labels.append("landing")
        normal = impulse[0] * math.cos(phi) - impulse[1] * math.sin(phi)
        tangential = impulse[0] * math.sin(phi) + impulse[1] * math.cos(phi)
        summary["flight"]["touchdown"]["impact_impulse"] = {
            "normal": float(normal), "tangential": float(tangential),
            "moment_about_toe": float(impulse[2])}
        summary["landing"] = landing_summary(model, phi, landing, problem.metrics)
    return Trajectory.concatenate(parts, labels), summary


def _with_foot(trajectory: Trajectory, phi: float) -> Trajectory:
    count = len(trajectory)
    fields = dict(trajectory.__dict__)
    fields["foot"] = np.tile([0.0, 0.0, -phi - math.pi / 2], (count, 1))
    return Trajectory(**fields)
