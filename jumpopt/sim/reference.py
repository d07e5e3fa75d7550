"""What the controller tracks: the plan interpolated in time, and the reference after its end.

:func:`playback_view` cuts a plan to what is played back with feed-forward torques;
:class:`PlanReference` samples it on the simulation's time grid; :class:`FlightReference` is the
joint reference after the plan's end.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..result import PlanResult


def _hermite(t_knots: np.ndarray, value: np.ndarray, slope: np.ndarray,
             t: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of ``value`` (m, k) with derivative ``slope`` at times ``t``."""
    index = np.clip(np.searchsorted(t_knots, t, side="right") - 1, 0, t_knots.size - 2)
    h = (t_knots[index + 1] - t_knots[index])[:, None]
    s = ((t - t_knots[index])[:, None]) / h
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return (h00 * value[index] + h10 * h * slope[index] + h01 * value[index + 1]
            + h11 * h * slope[index + 1])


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
        for k in range(3):
            tau[during, k] = np.interp(t[during], plan.t, plan.tau[:, k])
        q[after], qd[after], tau[after] = np.nan, np.nan, np.nan
        return cls(t=t, q=q, qd=qd, tau=tau, plan_end=end)


@dataclass(frozen=True)
class FlightReference:
    """The joint reference after the plan's end, its planned take-off (no feed-forward torque).

    The controller follows the plan's clock, as a robot without contact sensing would: from the
    plan's last instant the knee and hip hold its last posture ``posture`` (3,) [rad] with zero
    reference speed, and the ankle moves by ``ankle_change`` [rad] along a smoothstep over
    ``duration`` [s] (the predicted flight time). ``expected_pitch`` [rad] is the foot's attitude at
    touchdown that this choice predicts (heel up positive).
    """

    mode: str
    posture: np.ndarray
    ankle_change: float
    duration: float
    expected_pitch: float

    @classmethod
    def build(cls, result: PlanResult, mode: str) -> FlightReference:
        landing = result.landing
        trajectory = result.trajectory
        if trajectory.phase is not None and "flight" in trajectory.phase:
            # a whole-jump plan: its flight is played back like its push-off (feed-forward and
            # PD, :func:`playback_view`); after its touchdown the leg holds the touchdown posture
            touchdown = (result.phases or {}).get("flight", {}).get("touchdown", {})
            return cls("hold", trajectory.select("flight").q[-1], 0.0, 1.0,
                       float(touchdown.get("attitude_error", 0.0)))
        if landing is None:
            return cls("hold", result.trajectory.q[-1], 0.0, 1.0, 0.0)
        beta = landing.rotation
        change, expected = {"plan": (landing.ankle_correction, 0.0), "hold": (0.0, beta),
                            "eq39_printed": (-landing.ankle_correction, 0.0)}[mode]   # meant to land flat
        return cls(mode, result.trajectory.q[-1], change, landing.flight_time, expected)

    def at(self, elapsed: float) -> tuple[np.ndarray, np.ndarray]:
        """(q_ref, q̇_ref) ``elapsed`` seconds after lift-off."""
        u = min(max(elapsed / self.duration, 0.0), 1.0)
        delta = np.array([self.ankle_change, 0.0, 0.0])
        return (self.posture + (3 * u**2 - 2 * u**3) * delta,
                (6 * u - 6 * u**2) / self.duration * delta)


def playback_view(result: PlanResult) -> PlanResult:
    """The plan with its trajectory cut to what is played back with feed-forward torques: the
    push-off and, for a whole-jump plan, its flight (the landing is not played back); a plan
    without phases is returned as it is."""
    trajectory = result.trajectory
    if trajectory.phase is None:
        return result
    keep = np.array([phase in ("pushoff", "flight") for phase in trajectory.phase])
    fields = {name: (value[keep] if isinstance(value, np.ndarray) else value)
              for name, value in trajectory.__dict__.items()}
    fields["phase"] = tuple(p for p, k in zip(trajectory.phase, keep, strict=True) if k)
    return replace(result, trajectory=type(trajectory)(**fields))
