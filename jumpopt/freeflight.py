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
results agree to 7 digits with 0.05 ms), 64 steps per call of one CasADi function (a ``mapaccum``
of the step, with the lowest point of the foot after each); the touchdown instant is refined by
bisection on the step that crosses the plane.
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np

from .flight import Landing
from .plane import sole_angle
from .robot import LegModel, sx_function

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
    """A sampled free flight: ``t`` (n,), ``Q``, ``dQ``, ``ddQ`` (n, 6), and its
    :class:`Touchdown`."""

    mode: str
    t: np.ndarray
    Q: np.ndarray
    dQ: np.ndarray
    ddQ: np.ndarray
    touchdown: Touchdown


#: RK4 steps per call of the stepping function while searching for touchdown.
_CHUNK = 64
#: Bisections that refine the touchdown instant on the step that crosses the plane.
_BISECTIONS = 60


@functools.cache
def _quintic() -> ca.Function:
    """``joints(t, q0, change, v0, a0, duration)`` → (q, q̇, q̈) (3 each): the quintic from
    (q0, v0, a0) at t = 0 to rest at q0 + change at t = ``duration`` [s], held after it."""
    t, duration = ca.SX.sym("t"), ca.SX.sym("duration")
    q0, change, v0, a0 = (ca.SX.sym(name, 3) for name in ("q0", "change", "v0", "a0"))
    s = ca.fmin(ca.fmax(t / duration, 0.0), 1.0)
    # the quintic's Hermite basis: to the change, from the rate, from the acceleration
    return ca.Function(
        "joints", [t, q0, change, v0, a0, duration],
        [q0 + change * (10 * s**3 - 15 * s**4 + 6 * s**5)
         + v0 * duration * (s - 6 * s**3 + 8 * s**4 - 3 * s**5)
         + a0 * duration**2 * (s**2 / 2 - 1.5 * s**3 + 1.5 * s**4 - s**5 / 2),
         change * 30 * s**2 * (1 - s) ** 2 / duration
         + v0 * (1 - 18 * s**2 + 32 * s**3 - 15 * s**4)
         + a0 * duration * (s - 4.5 * s**2 + 6 * s**3 - 2.5 * s**4),
         change * 60 * s * (1 - s) * (1 - 2 * s) / duration**2
         + v0 * (-36 * s + 96 * s**2 - 60 * s**3) / duration
         + a0 * (1 - 9 * s + 18 * s**2 - 10 * s**3)],
        ["t", "q0", "change", "v0", "a0", "duration"], ["q", "qd", "qdd"])


class _BaseDynamics:
    """The flight under prescribed joint motion, as CasADi functions built once per model.

    The integrator state is s = (Q_b, Q̇_b, t) (7,): the base's pose and rate, and the time since
    take-off [s]. The joint motion (:attr:`joints`, :class:`JointMotion`) is a quintic from the
    angles ``q0`` (3,), rates ``v0`` and accelerations ``a0`` at take-off to rest at ``q0`` +
    ``change`` after ``duration`` [s], held after it."""

    def __init__(self, model: LegModel):
        floating = model.floating
        Q, dQ, qdd = ca.SX.sym("Q", 6), ca.SX.sym("dQ", 6), ca.SX.sym("qdd", 3)
        H = floating.mass_matrix(Q)
        forces = floating.inverse_dynamics(Q, dQ, ca.vertcat(ca.SX.zeros(3), qdd))
        base_accel = -ca.solve(H[:3, :3], forces[:3])
        self.accelerate = sx_function("base_accel", [Q, dQ, qdd], [base_accel],
                                      ["Q", "dQ", "qdd"], ["base_accel"])
        self.lock = sx_function("lock", [Q, dQ],
                                [ca.solve(H[:3, :3], ca.mtimes(H[:3, 3:], dQ[3:])) + dQ[:3]],
                                ["Q", "dQ"], ["base_rate"])
        self.joints = _quintic()
        # the step calls the functions above (MX: building it inlines nothing)
        state, h, phi = ca.MX.sym("state", 7), ca.MX.sym("h"), ca.MX.sym("phi")
        motion = [ca.MX.sym(name, 3) for name in ("q0", "change", "v0", "a0")] \
            + [ca.MX.sym("duration")]

        def full(t, y):
            joints, rates, accel = self.joints(t, *motion)
            return ca.vertcat(y[:3], joints), ca.vertcat(y[3:], rates), accel

        def derivative(t, y):
            Q, dQ, accel = full(t, y)
            return ca.vertcat(y[3:], self.accelerate(Q, dQ, accel))

        y, t0 = state[:6], state[6]
        k1 = derivative(t0, y)
        k2 = derivative(t0 + h / 2, y + h / 2 * k1)
        k3 = derivative(t0 + h / 2, y + h / 2 * k2)
        k4 = derivative(t0 + h, y + h * k3)
        stepped = ca.vertcat(y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), t0 + h)
        #: one classical RK4 step of ``h`` [s] from ``state``
        self.step = ca.Function("rk4_step", [state, h, *motion], [stepped])
        after = ca.MX.sym("after", 7)
        Q_after = full(after[6], after[:6])[0]
        #: the lower of toe and heel above the plane tilted by ``phi``, at ``state`` [m]
        self.lowest = ca.Function("lowest", [after, *motion, phi],
                                  [ca.mmin(floating.plane_heights(Q_after, phi))])
        #: ``_CHUNK`` steps from ``state``: every state after a step (7, _CHUNK), and the
        #: lowest point after each (1, _CHUNK)
        steps = self.step.mapaccum(_CHUNK)
        chunk_states = steps(state, h, *motion)
        heights = self.lowest.map(_CHUNK)(chunk_states, *motion, phi)
        self.chunk = ca.Function("rk4_chunk", [state, h, *motion, phi], [chunk_states, heights])
        #: the lowest point after one step of ``h`` from ``state`` (the touchdown's bisection)
        self.probe = ca.Function("probe", [state, h, *motion, phi],
                                 [self.lowest(self.step(state, h, *motion), *motion, phi)])


@functools.lru_cache(maxsize=8)
def _dynamics(model: LegModel) -> _BaseDynamics:
    return _BaseDynamics(model)


@dataclass(frozen=True)
class JointMotion:
    """Prescribed joints in flight: from the angles ``start`` [rad], rates ``rate`` [rad/s] and
    accelerations ``acceleration`` [rad/s²] at take-off (each (3,)) along a quintic to rest at
    ``start`` + ``change`` after ``duration`` [s], held after it."""

    start: np.ndarray
    change: np.ndarray
    rate: np.ndarray
    acceleration: np.ndarray
    duration: float

    @classmethod
    def locked(cls, q: np.ndarray) -> JointMotion:
        zero = np.zeros(3)
        return cls(np.asarray(q, dtype=float), zero, zero, zero, 1.0)

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Angles, rates and accelerations at the times ``t`` (n,) [s], each (n, 3)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return tuple(np.asarray(a).T for a in _quintic().map(len(t))(t, *self.arguments()))

    def arguments(self) -> tuple:
        """The joint motion's arguments of the flight's CasADi functions."""
        return (self.start, self.change, self.rate, self.acceleration, self.duration)


def fly(model: LegModel, phi: float, q: np.ndarray, qd: np.ndarray, mode: str = "locked",
        landing: Landing | None = None, step: float = 5e-4, max_time: float = 2.0) -> FreeFlight:
    """Fly the take-off state (joint angles ``q``, rates ``qd``; foot flat at the origin, at rest)
    until the foot meets the plane. ``landing``: the paper's estimate, needed by ``eq39`` (β and
    the estimated flight time)."""
    if mode not in FLIGHT_MODES:
        raise ValueError(f"unknown flight mode {mode!r}; valid modes are {list(FLIGHT_MODES)}")
    q = np.asarray(q, dtype=float)
    base = np.array([0.0, 0.0, sole_angle(phi)])
    base_rate = np.asarray(_dynamics(model).lock(np.concatenate([base, q]),
                                                 np.concatenate([np.zeros(3), qd]))).ravel()
    motion = JointMotion.locked(q)
    if mode != "locked" and landing is not None and landing.flight_time > 0:
        correction = landing.ankle_correction if mode == "eq39" else -landing.ankle_correction
        motion = JointMotion(q, np.array([correction, 0.0, 0.0]), np.zeros(3), np.zeros(3),
                             landing.flight_time)
    return fly_joints(model, phi, motion, base_rate, mode, step, max_time)


def fly_joints(model: LegModel, phi: float, motion: JointMotion, base_rate: np.ndarray,
               mode: str = "prescribed", step: float = 5e-4, max_time: float = 2.0) -> FreeFlight:
    """Fly the chain with its joints following ``motion``, from the foot flat at the origin with
    the base's rate ``base_rate`` (ẋ0, ẏ0, θ̇1) (3,), until the foot meets the plane (after the
    first ten steps); ``mode`` names the flight in the result."""
    dynamics = _dynamics(model)
    arguments = motion.arguments()
    base = np.array([0.0, 0.0, sole_angle(phi)])
    states = [np.concatenate([base, base_rate, [0.0]])[:, None]]
    while True:
        start = states[-1][:, -1]
        stepped, heights = (np.asarray(a) for a in dynamics.chunk(start, step, *arguments, phi))
        before = np.concatenate([[start[6]], stepped[6, :-1]])      # each step's start time
        beyond = np.flatnonzero(before >= max_time)
        landed = np.flatnonzero((before > 10 * step) & (heights.ravel() <= 0.0))
        if landed.size and (not beyond.size or landed[0] < beyond[0]):
            k = int(landed[0])
            states.append(stepped[:, :k])
            states.append(_touchdown_state(dynamics, stepped[:, k - 1] if k else start, step,
                                           arguments, phi)[:, None])
            break
        if beyond.size:
            raise ValueError(f"the foot does not return to the plane within {max_time} s")
        states.append(stepped)
    flown = np.concatenate(states, axis=1)
    t_arr = flown[6]
    joints, rates, accelerations = motion(t_arr)
    Q = np.column_stack([flown[:3].T, joints])
    dQ = np.column_stack([flown[3:6].T, rates])
    base = np.asarray(dynamics.accelerate.map(len(t_arr))(Q.T, dQ.T, accelerations.T)).T
    return FreeFlight(mode=mode, t=t_arr, Q=Q, dQ=dQ, ddQ=np.column_stack([base, accelerations]),
                      touchdown=_touchdown(model, phi, t_arr, Q, dQ))


def _touchdown_state(dynamics: _BaseDynamics, state: np.ndarray, step: float, arguments: tuple,
                     phi: float) -> np.ndarray:
    """The state where the foot meets the plane within the step of ``step`` from ``state`` (7,),
    by bisection on the step's length."""
    low, high = 0.0, step
    for _ in range(_BISECTIONS):
        mid = (low + high) / 2
        if float(dynamics.probe(state, mid, *arguments, phi)) > 0.0:
            low = mid
        else:
            high = mid
    return np.asarray(dynamics.step(state, high, *arguments)).ravel()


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
