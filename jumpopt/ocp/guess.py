"""Initial guesses: a continuous motion per stage, sampled onto any mesh by the stage itself.

A *stage motion* is a callable ``motion(t) -> (q, q̇, q̈, τ)`` of stage-local time t (n,) [s],
each array (n, rows), with its ``duration`` [s]. Guesses come from

* the paper's heuristic plan (push-off), its take-off state flown freely with the joints locked
  (or the ankle levelled as eq. 39 intends) and a smooth move into the crouch (landing);
* an earlier solution's interpolants (a warm start on another mesh, or the previous round of mesh
  refinement): the same motion resampled.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..flight import paper_landing_estimate
from ..freeflight import fly
from ..heuristic import HeuristicPlan
from ..robot import LegModel
from .stages import StageInterpolant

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


def free_flight(model: LegModel, phi: float, q_to: np.ndarray, qd_to: np.ndarray) -> StageMotion:
    """The take-off state (``q_to``, ``qd_to``) flown freely: joints locked, or the ankle levelled
    as eq. 39 intends when the take-off has angular momentum."""
    com_velocity = np.asarray(model.com_velocity(q_to, qd_to, phi)).ravel()
    estimate = paper_landing_estimate(model, phi, q_to, qd_to, com_velocity)
    mode = "eq39" if abs(estimate.rotation) > 1e-6 else "locked"
    flown = fly(model, phi, q_to, qd_to, mode, estimate)
    inverse = model.floating.inverse_dynamics

    def motion(t):
        t = np.asarray(t, dtype=float)
        Q = np.column_stack([np.interp(t, flown.t, flown.Q[:, j]) for j in range(6)])
        dQ = np.column_stack([np.interp(t, flown.t, flown.dQ[:, j]) for j in range(6)])
        ddQ = np.column_stack([np.interp(t, flown.t, np.gradient(flown.dQ[:, j], flown.t))
                               for j in range(6)])
        tau = np.asarray(inverse.map(len(t))(Q.T, dQ.T, ddQ.T))[3:, :].T
        return Q, dQ, ddQ, tau

    return StageMotion(motion, float(flown.t[-1]))


def into_crouch(model: LegModel, phi: float, start: np.ndarray, crouch: np.ndarray,
                duration: float = LANDING_GUESS_DURATION) -> StageMotion:
    """A quintic move at rest-to-rest from ``start`` into ``crouch`` (joint angles)."""
    change = (np.asarray(crouch) - np.asarray(start))[None, :]

    def motion(t):
        s = (np.asarray(t, dtype=float) / duration)[:, None]
        q = start[None, :] + change * (10 * s**3 - 15 * s**4 + 6 * s**5)
        qd = change * 30 * s**2 * (1 - s) ** 2 / duration
        qdd = change * 60 * s * (1 - s) * (1 - 2 * s) / duration**2
        tau = np.asarray(model.inverse_dynamics.map(len(s))(q.T, qd.T, qdd.T, phi)).T
        return q, qd, qdd, tau

    return StageMotion(motion, duration)


def whole_jump(model: LegModel, phi: float, phases: tuple[str, ...], pushoff: StageMotion,
               crouch: np.ndarray | None) -> dict[str, StageMotion]:
    """Stage motions of every phase, continuing a push-off guess: its take-off flown freely, then
    a move from touchdown into the crouch."""
    motions = {"pushoff": pushoff}
    if "flight" in phases:
        q_to, qd_to, _, _ = pushoff.end()
        motions["flight"] = free_flight(model, phi, q_to, qd_to)
    if "landing" in phases:
        Q_td = motions["flight"].end()[0]
        motions["landing"] = into_crouch(model, phi, Q_td[3:], crouch)
    return motions
