"""Initial guesses: a continuous motion per stage, sampled onto any mesh by the stage itself.

A *stage motion* is a callable ``motion(t) -> (q, q̇, q̈, τ)`` of stage-local time t (n,) [s],
each array (n, rows), with its ``duration`` [s]. Guesses come from

* the paper's heuristic plan or the optimized push-off (push-off); its take-off state flown
  freely, the joints moving on from take-off to rest in the take-off posture (flight); from the
  rates the impact leaves, a smooth move into the crouch (landing);
* an earlier solution's interpolants (a warm start on another mesh, or the previous round of mesh
  refinement): the same motion resampled.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..flight import paper_landing_estimate
from ..freeflight import FreeFlight, JointMotion, fly_joints
from ..heuristic import HeuristicPlan
from ..robot import LegModel
from .stages import StageInterpolant, impact

#: Initial guess of the landing's duration [s].
LANDING_GUESS_DURATION = 0.3


@dataclass(frozen=True)
class StageMotion:
    """A continuous guess of one stage: ``motion(t) -> (q, q̇, q̈, τ)`` over [0, ``duration``]."""

    motion: Callable
    duration: float

    @classmethod
    def of(cls, interpolant: StageInterpolant) -> StageMotion:
        return cls(interpolant, interpolant.duration)

    def end(self):
        """(q, q̇, q̈, τ) at the stage's end, each (rows,)."""
        return tuple(a[0] for a in self.motion(np.array([self.duration])))


def heuristic_pushoff(plan: HeuristicPlan) -> StageMotion:
    """The heuristic's push-off with its inverse-dynamics torques."""
    def motion(t):
        q, qd, qdd = plan.states(np.asarray(t, dtype=float))
        return q, qd, qdd, plan.model.evaluate(q, qd, qdd, plan.phi)["tau"]

    return StageMotion(motion, plan.takeoff_time)


@dataclass(frozen=True)
class FlightGuess:
    """What the flight's guess is made of, as plain arrays (so that it may be computed on a forked
    copy of the process and sent back): the joints' quintic and the chain flown along it."""

    joints: JointMotion
    flown: FreeFlight


def flight_guess(model: LegModel, phi: float, pushoff: StageMotion) -> FlightGuess:
    """The take-off state (q, q̇, q̈) at the end of ``pushoff`` flown freely: the foot leaves the
    plane at rest, and the joints continue from their take-off angles, rates and accelerations
    along a quintic back to rest in the take-off posture over the paper's estimated flight time
    (with the ankle levelled as eq. 39 intends when the take-off has angular momentum). So the
    guess meets the lift-off junction (continuous joint motion, the foot at rest) and lands near
    the take-off height."""
    q_to, qd_to, qdd_to = (np.asarray(a, dtype=float) for a in pushoff.end()[:3])
    com_velocity = np.asarray(model.com_velocity(q_to, qd_to, phi)).ravel()
    estimate = paper_landing_estimate(model, phi, q_to, qd_to, com_velocity)
    correction = estimate.ankle_correction if abs(estimate.rotation) > 1e-6 else 0.0
    joints = JointMotion(q_to, np.array([correction, 0.0, 0.0]), qd_to, qdd_to,
                         estimate.flight_time)
    return FlightGuess(joints, fly_joints(model, phi, joints, np.zeros(3)))


def free_flight(model: LegModel, guess: FlightGuess) -> StageMotion:
    """The flight stage's guess motion of :func:`flight_guess`'s ``guess``, its torques the joint
    rows of the floating chain's inverse dynamics."""
    joints, flown = guess.joints, guess.flown
    floating = model.floating

    def motion(t):
        t = np.asarray(t, dtype=float)
        q, qd, qdd = joints(t)
        base = [np.interp(t, flown.t, flown.Q[:, j]) for j in range(3)]
        rates = [np.interp(t, flown.t, flown.dQ[:, j]) for j in range(3)]
        accelerations = [np.interp(t, flown.t, flown.ddQ[:, j]) for j in range(3)]
        Q = np.column_stack([*base, q])
        dQ = np.column_stack([*rates, qd])
        ddQ = np.column_stack([*accelerations, qdd])
        tau = floating.evaluate(Q, dQ, ddQ)["forces"][:, 3:]
        return Q, dQ, ddQ, tau

    return StageMotion(motion, float(flown.t[-1]))


def into_crouch(model: LegModel, phi: float, flight: StageMotion, crouch: np.ndarray,
                duration: float = LANDING_GUESS_DURATION) -> StageMotion:
    """From the flight's touchdown into ``crouch`` (joint angles): the joints start at the rates
    the plastic impact leaves (:func:`jumpopt.ocp.stages.impact`) and the accelerations the
    flight's last torques give on the landed foot, and come to rest along a quintic."""
    Q, dQ, _, tau = flight.end()
    rates = np.asarray(impact(model, Q, dQ, phi)[0]).ravel()
    q = Q[3:]
    accelerations = np.asarray(model.forward_dynamics(q, rates, tau, phi)).ravel()
    joints = JointMotion(q, np.asarray(crouch) - q, rates, accelerations, duration)

    def motion(t):
        q, qd, qdd = joints(t)
        tau = np.asarray(model.inverse_dynamics.map(len(q))(q.T, qd.T, qdd.T, phi)).T
        return q, qd, qdd, tau

    return StageMotion(motion, duration)


def whole_jump(model: LegModel, phi: float, phases: tuple[str, ...], pushoff: StageMotion,
               crouch: np.ndarray | None, flight: FlightGuess | None = None
               ) -> dict[str, StageMotion]:
    """Stage motions of every phase, continuing a push-off guess: its take-off flown freely
    (``flight``: :func:`flight_guess` of ``pushoff``, when the caller has it), then a move from
    touchdown into the crouch."""
    motions = {"pushoff": pushoff}
    if "flight" in phases:
        if flight is None:
            flight = flight_guess(model, phi, pushoff)
        motions["flight"] = free_flight(model, flight)
    if "landing" in phases:
        motions["landing"] = into_crouch(model, phi, motions["flight"], crouch)
    return motions
