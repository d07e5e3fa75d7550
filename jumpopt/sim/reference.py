"""What the controller tracks: the plan interpolated in time, and the reference after its end.

:class:`PlanReference` samples every phase of the plan (push-off, and for a whole jump its flight
and landing) on the simulation's time grid; :class:`FlightReference` is the reference after the
plan's last sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..result import PlanResult


def _interval(t_knots: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Index i of the knot interval [t_i, t_i+1) holding each ``t``. A time written twice (the
    phase junctions: take-off, and the touchdown's impact, before and after) belongs to the later
    phase, so no interval has zero length."""
    return np.clip(np.searchsorted(t_knots, t, side="right") - 1, 0, t_knots.size - 2)


def _hermite(t_knots: np.ndarray, value: np.ndarray, slope: np.ndarray,
             t: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of ``value`` (m, k) with derivative ``slope`` at times ``t``."""
    index = _interval(t_knots, t)
    h = (t_knots[index + 1] - t_knots[index])[:, None]
    s = ((t - t_knots[index])[:, None]) / h
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return (h00 * value[index] + h10 * h * slope[index] + h01 * value[index + 1]
            + h11 * h * slope[index + 1])


def _linear(t_knots: np.ndarray, value: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``value`` (m, k) at times ``t``, on the intervals of :func:`_hermite`."""
    index = _interval(t_knots, t)
    s = ((t - t_knots[index]) / (t_knots[index + 1] - t_knots[index]))[:, None]
    return (1.0 - s) * value[index] + s * value[index + 1]


@dataclass(frozen=True)
class PlanReference:
    """The plan on the simulation's time grid ``t`` (n,) [s], t = 0 at the start of the push-off.

    ``q``, ``qd`` (n, 3) [rad, rad/s] and the feed-forward ``tau`` (n, 3) [N·m]: the plan's first
    posture at rest and its first torque before t = 0 (the settling), then the plan interpolated
    up to its end ``plan_end`` [s]. After the end the rows are NaN: :class:`FlightReference` takes over.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    plan_end: float

    @classmethod
    def build(cls, result: PlanResult, t: np.ndarray) -> PlanReference:
        plan = result.trajectory
        end = float(plan.t[-1])
        q, qd, tau = np.empty((t.size, 3)), np.empty((t.size, 3)), np.empty((t.size, 3))
        before, during, after = t < plan.t[0], (t >= plan.t[0]) & (t <= end), t > end
        q[before], qd[before], tau[before] = plan.q[0], 0.0, plan.tau[0]
        q[during] = _hermite(plan.t, plan.q, plan.qd, t[during])
        qd[during] = _hermite(plan.t, plan.qd, plan.qdd, t[during])
        tau[during] = _linear(plan.t, plan.tau, t[during])
        q[after], qd[after], tau[after] = np.nan, np.nan, np.nan
        return cls(t=t, q=q, qd=qd, tau=tau, plan_end=end)


@dataclass(frozen=True)
class FlightReference:
    """The reference after the plan's last sample.

    The controller follows the plan's clock, as a robot without contact sensing would. After a
    plan that ends at take-off, the knee and hip hold its last posture ``posture`` (3,) [rad] with
    zero reference speed and no feed-forward (in the air gravity pulls every link alike, so holding
    a posture needs no torque), and the ankle moves by ``ankle_change`` [rad] along a smoothstep
    over ``duration`` [s] (the predicted flight time). After a whole jump's flight the leg holds
    the touchdown posture. After a whole jump's landing it holds the plan's final crouch with the
    plan's final torque ``feed_forward`` (3,) [N·m] (at rest: the gravity torque of the crouch).
    ``expected_pitch`` [rad] is the foot's attitude at touchdown that this choice predicts (heel
    up positive).
    """

    mode: str
    posture: np.ndarray
    ankle_change: float
    duration: float
    expected_pitch: float
    feed_forward: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def build(cls, result: PlanResult, mode: str) -> FlightReference:
        landing = result.landing
        trajectory = result.trajectory
        phases = trajectory.phase or ()
        if "flight" in phases:
            touchdown = (result.phases or {}).get("flight", {}).get("touchdown", {})
            expected = float(touchdown.get("attitude_error", 0.0))
            if "landing" in phases:
                return cls("crouch", trajectory.q[-1], 0.0, 1.0, expected, trajectory.tau[-1].copy())
            return cls("hold", trajectory.select("flight").q[-1], 0.0, 1.0, expected)
        if landing is None:
            return cls("hold", result.trajectory.q[-1], 0.0, 1.0, 0.0)
        beta = landing.rotation
        change, expected = {"plan": (landing.ankle_correction, 0.0), "hold": (0.0, beta),
                            "eq39_printed": (-landing.ankle_correction, 0.0)}[mode]   # meant to land flat
        return cls(mode, result.trajectory.q[-1], change, landing.flight_time, expected)

    def at(self, elapsed: float) -> tuple[np.ndarray, np.ndarray]:
        """(q_ref, q̇_ref) ``elapsed`` seconds after the plan's end."""
        u = min(max(elapsed / self.duration, 0.0), 1.0)
        delta = np.array([self.ankle_change, 0.0, 0.0])
        return (self.posture + (3 * u**2 - 2 * u**3) * delta,
                (6 * u - 6 * u**2) / self.duration * delta)
