"""The true free flight of a take-off state, integrated with the floating-base model.

The paper estimates flight and landing geometrically (eqs. 26–39, :mod:`jumpopt.flight`). Here the
same take-off state is flown with the floating-base dynamics (:class:`jumpopt.robot.FloatingBase`):
the joints follow a prescribed motion, the foot's pose (x0, y0, θ1) responds through the base rows
of the dynamics, H_bb·Q̈_b = −(H_bj·q̈ + b_b), and touchdown is the first instant the toe or the
heel reaches the inclined plane. Two joint motions:

* ``locked``: the joints lock at take-off. This is an internal impulse: the base's generalized
  momentum, and so the angular momentum about the CoM, is conserved through it. The leg then flies
  as one rigid body, which is the paper's assumption (rotation at ω = L/I' about the ballistic CoM).
* ``eq39``: as ``locked``, then the ankle turns by the correction of eq. 39 along a smooth
  quintic (zero rate and acceleration at both ends) over the paper's estimated flight time, and
  holds. The correction is Δθ3 = +β, the sign that levels the foot in jumpopt's convention (docs/model.md)
  (the body, and the foot with it, pitches by +β in flight; θ1 = a3 − π/2 − θ3, so the foot
  turns back when θ3 grows).
  Eq. 39 prints θ3(t_at) = θ3(t_to) − β; flown as printed (``eq39_printed``), it doubles the
  foot's attitude error instead (docs/full_jump.md).

Integration: classical Runge–Kutta 4 on (Q_b, Q̇_b) with step ``step`` (default 0.5 ms; the
results agree to 7 digits with 0.05 ms); the touchdown instant is refined by bisection on the
step that crosses the plane.
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np

from .flight import Landing
from .plane import sole_angle
from .robot import LegModel

FLIGHT_MODES = ("locked", "eq39", "eq39_printed")


@dataclass(frozen=True)
class Touchdown:
    """The instant the foot meets the plane in a true free flight. SI, S0 of the take-off foot.

    ``attitude_error``: the sole's angle minus the plane's (θ1 + φ + π/2) [rad], positive when the
    toe is lower than the heel; ``first_contact``: ``toe``, ``heel`` (or ``both`` within 1e-9 m);
    ``ankle_y``/``ankle_x``: the ankle's position; ``cog_y``: the CoM's horizontal position;
    ``toe_y``/``heel_y``: the horizontal extent of the sole; ``cog_inside``: whether the CoG lies
    between them; ``rotation``: the sole's rotation since take-off [rad].
    """

    time: float
    attitude_error: float
    first_contact: str
    ankle_x: float
    ankle_y: float
    cog_y: float
    toe_y: float
    heel_y: float
    cog_inside: bool
    rotation: float
    momentum: float
    energy_drift: float

    def to_dict(self) -> dict[str, float | str | bool]:
        return asdict(self)


@dataclass(frozen=True)
class FreeFlight:
    """A sampled free flight: ``t`` (n,), ``Q``, ``dQ`` (n, 6), and its :class:`Touchdown`."""

    mode: str
    t: np.ndarray
    Q: np.ndarray
    dQ: np.ndarray
    touchdown: Touchdown


class _BaseDynamics:
    """Base accelerations of the floating chain under prescribed joint motion, built once."""

    def __init__(self, model: LegModel):
        floating = model.floating
        Q, dQ, qdd = ca.SX.sym("Q", 6), ca.SX.sym("dQ", 6), ca.SX.sym("qdd", 3)
        H = floating.mass_matrix(Q)
        forces = floating.inverse_dynamics(Q, dQ, ca.vertcat(ca.SX.zeros(3), qdd))
        base_accel = -ca.solve(H[:3, :3], forces[:3])
        self.accelerate = ca.Function("base_accel", [Q, dQ, qdd], [base_accel])
        self.lock = ca.Function("lock", [Q, dQ], [ca.solve(H[:3, :3], ca.mtimes(H[:3, 3:], dQ[3:]))
                                                  + dQ[:3]])


@functools.lru_cache(maxsize=8)
def _dynamics(model: LegModel) -> _BaseDynamics:
    return _BaseDynamics(model)


def _joint_motion(mode: str, q0: np.ndarray, correction: float, duration: float):
    """The prescribed joints: q(t), q̇(t), q̈(t) (the ankle's correction as a minimum-jerk quintic)."""
    def motion(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, qd, qdd = q0.copy(), np.zeros(3), np.zeros(3)
        if mode != "locked" and duration > 0:
            s = min(max(t / duration, 0.0), 1.0)
            inside = 0.0 < t < duration
            q[0] += correction * (10 * s**3 - 15 * s**4 + 6 * s**5)
            qd[0] = correction * 30 * s**2 * (1 - s) ** 2 / duration if inside else 0.0
            qdd[0] = correction * 60 * s * (1 - s) * (1 - 2 * s) / duration**2 if inside else 0.0
        return q, qd, qdd
    return motion


def fly(model: LegModel, phi: float, q: np.ndarray, qd: np.ndarray, mode: str = "locked",
        landing: Landing | None = None, step: float = 5e-4, max_time: float = 2.0) -> FreeFlight:
    """Fly the take-off state (joint angles ``q``, rates ``qd``; foot flat at the origin, at rest)
    until the foot meets the plane. ``landing``: the paper's estimate, needed by ``eq39`` (β and
    the estimated flight time)."""
    if mode not in FLIGHT_MODES:
        raise ValueError(f"unknown flight mode {mode!r}; valid modes are {list(FLIGHT_MODES)}")
    dynamics = _dynamics(model)
    floating = model.floating
    q = np.asarray(q, dtype=float)
    base = np.array([0.0, 0.0, sole_angle(phi)])
    taken_off = np.concatenate([base, q])
    base_rate = np.asarray(dynamics.lock(taken_off, np.concatenate([np.zeros(3), qd]))).ravel()
    correction = 0.0
    if mode != "locked" and landing is not None:
        correction = landing.ankle_correction if mode == "eq39" else -landing.ankle_correction
    duration = landing.flight_time if landing is not None else 0.0
    motion = _joint_motion(mode, q, correction, duration)

    def full(t, y):
        joints, rates, accel = motion(t)
        return np.concatenate([y[:3], joints]), np.concatenate([y[3:], rates]), accel

    def derivative(t, y):
        Q, dQ, accel = full(t, y)
        return np.concatenate([y[3:], np.asarray(dynamics.accelerate(Q, dQ, accel)).ravel()])

    def rk4(t, y, h):
        k1 = derivative(t, y)
        k2 = derivative(t + h / 2, y + h / 2 * k1)
        k3 = derivative(t + h / 2, y + h / 2 * k2)
        k4 = derivative(t + h, y + h * k3)
        return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def lowest(t, y):
        return float(np.min(np.asarray(floating.plane_heights(full(t, y)[0], phi))))

    y = np.concatenate([base, base_rate])
    times, states = [0.0], [y]
    t = 0.0
    while t < max_time:
        following = rk4(t, y, step)
        if t > 10 * step and lowest(t + step, following) <= 0.0:
            low, high = 0.0, step          # refine the crossing on this step
            for _ in range(60):
                mid = (low + high) / 2
                if lowest(t + mid, rk4(t, y, mid)) > 0.0:
                    low = mid
                else:
                    high = mid
            t, y = t + high, rk4(t, y, high)
            times.append(t)
            states.append(y)
            break
        t, y = t + step, following
        times.append(t)
        states.append(y)
    else:
        raise ValueError(f"the foot does not return to the plane within {max_time} s")
    t_arr = np.array(times)
    Q = np.array([full(ti, yi)[0] for ti, yi in zip(times, states, strict=True)])
    dQ = np.array([full(ti, yi)[1] for ti, yi in zip(times, states, strict=True)])
    return FreeFlight(mode=mode, t=t_arr, Q=Q, dQ=dQ,
                      touchdown=_touchdown(model, phi, t_arr, Q, dQ))


def _touchdown(model: LegModel, phi: float, t: np.ndarray, Q: np.ndarray,
               dQ: np.ndarray) -> Touchdown:
    floating = model.floating
    final, rates = Q[-1], dQ[-1]
    heights = np.asarray(floating.plane_heights(final, phi)).ravel()
    toe_h, heel_h = heights
    first = "both" if abs(toe_h - heel_h) <= 1e-9 else ("toe" if toe_h < heel_h else "heel")
    sole = np.asarray(floating.sole(final))
    ankle = np.asarray(floating.joint_positions(final))[:, 2]
    cog = np.asarray(floating.com(final)).ravel()
    toe_y, heel_y = float(sole[1, 0]), float(sole[1, 1])
    energies = [sum(float(e) for e in floating.energy(Q[k], dQ[k])) for k in (0, -1)]
    plane_angle = sole_angle(phi)
    return Touchdown(
        time=float(t[-1]), attitude_error=float(final[2] - plane_angle), first_contact=first,
        ankle_x=float(ankle[0]), ankle_y=float(ankle[1]), cog_y=float(cog[1]),
        toe_y=toe_y, heel_y=heel_y, cog_inside=bool(min(toe_y, heel_y) <= cog[1] <= max(toe_y, heel_y)),
        rotation=float(final[2] - Q[0, 2]), momentum=float(floating.momentum(final, rates)),
        energy_drift=energies[1] - energies[0],
    )
