"""The paper's flight-phase and landing estimate (Miyadaira et al. 2018, eqs. 26–39).

After take-off the body rotates about its CoM at ω = L(t_to)/I'(t_to) (eq. 29) while the CoM flies
ballistically; the ankle is carried rigidly at the distance l_CoM_Tob from the CoM (eq. 26) at the
angle γ(t) = γ(t_to) + ω·t from the vertical (eqs. 27–28). The fall time solves eq. 33, the ankle's
landing position follows from eqs. 37–38, and the ankle angle is corrected by the body's rotation
(eq. 39) so that the sole lands flat (with the sign that levels the foot: see ``Landing``).

Three misprints of the paper are corrected here: eq. 36 lacks the t of the velocity term, the
ground-height term of eq. 33 is **+tan φ**·(…) for θ1 = −φ − π/2 (both docs/model.md), and eq. 39's
sign. β = ω·t_flight is a rotation in the sense of jumpopt's angles (L and ω about +z, the sense in
which γ grows in eqs. 27–28 and the ankle moves back in eq. 37, as Table II's landing values need).
Joints held, the body and the foot turn by +β, which tilts the sole toe-down by β (the paper's
Fig. 7: "the toe touches the ground before the heel"). The shank's angle to the sole is θ3, so the
sole lands flat when the ankle opens by the same amount: θ3(t_at) = θ3(t_to) **+** β. The printed
θ3(t_to) − β would tilt the sole by 2β. (:func:`flight_path` shows both; a test checks it with the
model's kinematics.)

A horizontal take-off velocity v_y (zero in the paper) is carried along consistently:
y_CoM(t) = y_CoM(t_to) + v_y·t; with v_y = 0 every formula is the paper's.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .errors import PostureError
from .robot import LegModel


@dataclass(frozen=True)
class Landing:
    """The paper's landing estimate. Positions in S0 of the take-off foot [m], times [s], angles [rad].

    * ``ankle_y``: ankle's horizontal position at touchdown, y_Tob(t_at) of Table II (eq. 37);
    * ``flight_time`` = ``rise_time`` + ``fall_time`` (eqs. 30, 33, 34);
    * ``rotation``: β(t_flight) = ω·t_flight, the body's rotation in the air (eq. 28);
    * ``ankle_correction``: the change of θ3 that lands the sole flat, +β (eq. 39, whose printed
      −β has the opposite sign in jumpopt's convention, docs/model.md: the body and foot pitch by +β
      in flight, and θ1 = a3 − π/2 − θ3, so the foot turns back by +Δθ3; docs/full_jump.md);
    * ``corrected_ankle_angle``: θ3(t_at) = θ3(t_to) + β;
    * ``toe_y``, ``heel_y``: the landed foot's extent; ``cog_y`` the CoG's projection at touchdown;
      ``stable``: the CoG lies between heel and toe; ``stability_margin``: its distance to the nearer;
    * ``com_ankle_distance`` l_CoM_Tob (eq. 26), ``gamma_takeoff`` γ(t_to) (eq. 27),
      ``angular_velocity`` ω (eq. 29), ``inertia_takeoff`` I'(t_to).
    """

    ankle_y: float
    ankle_x: float
    flight_time: float
    rise_time: float
    fall_time: float
    rotation: float
    ankle_correction: float
    corrected_ankle_angle: float
    toe_y: float
    heel_y: float
    cog_y: float
    stable: bool
    stability_margin: float
    com_ankle_distance: float
    gamma_takeoff: float
    angular_velocity: float
    inertia_takeoff: float

    def to_dict(self) -> dict[str, float | bool]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, float | bool]) -> Landing:
        return cls(**{name: data[name] for name in cls.__dataclass_fields__})


def _fall_time(residual, upper: float) -> float:
    """The smallest positive root of ``residual`` (positive at 0+, decreasing), by bisection."""
    low, high = 0.0, upper
    while residual(high) > 0.0:
        high *= 2.0
        if high > 1e3:
            raise PostureError("the flight estimate finds no landing: the foot never returns to "
                               "the plane (eq. 33 has no root)")
    for _ in range(200):
        mid = 0.5 * (low + high)
        if residual(mid) > 0.0:
            low = mid
        else:
            high = mid
        if high - low <= 1e-15 * max(high, 1e-3):
            break
    return 0.5 * (low + high)


def paper_landing_estimate(model: LegModel, phi: float, q: np.ndarray, qd: np.ndarray,
                           com_velocity: np.ndarray) -> Landing:
    """Estimate flight and landing from the take-off state (eqs. 26–39).

    ``q``, ``qd`` (3,): joint angles [rad] and rates [rad/s] at take-off; ``com_velocity`` (2,):
    the CoM velocity (vertical v_to, horizontal v_y) at take-off [m/s].
    """
    g = model.gravity
    com = np.asarray(model.com(q, phi)).ravel()
    ankle = np.asarray(model.joint_positions(q, phi))[:, 2]
    momentum = float(model.momentum(q, qd, phi))
    inertia = float(model.inertia_com(q, phi))
    v_up, v_side = float(com_velocity[0]), float(com_velocity[1])
    if not v_up > 0.0:
        raise PostureError(f"the take-off CoM velocity is not upward ({v_up:.6g} m/s): no flight")

    dy, dx = com[1] - ankle[1], com[0] - ankle[0]
    distance = math.hypot(dx, dy)                              # eq. 26
    gamma_to = math.atan2(dy, dx)                              # eq. 27
    omega = momentum / inertia                                 # eq. 29
    rise = v_up / g                                            # eq. 30
    gamma_rise = gamma_to + omega * rise
    apex = v_up**2 / (2 * g) + distance * (math.cos(gamma_to) - math.cos(gamma_rise))  # eq. 31
    slope = math.tan(phi)

    def residual(fall: float) -> float:   # eq. 33 (with +tan φ): ankle height − ground height
        gamma = gamma_rise + omega * fall
        ankle_height = (apex + distance * (math.cos(gamma_rise) - math.cos(gamma))
                        - 0.5 * g * fall**2)
        ankle_shift = distance * (math.sin(gamma_to) - math.sin(gamma)) + v_side * (rise + fall)
        return ankle_height - slope * ankle_shift

    fall = _fall_time(residual, upper=max(rise, 1e-3))
    flight = rise + fall                                       # eq. 34
    beta = omega * flight                                      # eq. 28
    com_y = com[1] + v_side * flight                           # eq. 35
    com_x = com[0] + v_up * flight - 0.5 * g * flight**2       # eq. 36 (with its t restored)
    ankle_y = com_y - distance * math.sin(gamma_to + beta)     # eq. 37
    ankle_x = com_x - distance * math.cos(gamma_to + beta)     # eq. 38
    rest_ankle = np.asarray(model.joint_positions(np.zeros(3), phi))[:, 2]
    toe_y = ankle_y - rest_ankle[1]              # toe ahead of the ankle by l1·cosφ + l2·sinφ
    heel_y = toe_y - abs(math.cos(phi)) * model.foot_length
    margin = min(toe_y - com_y, com_y - heel_y)
    return Landing(
        ankle_y=ankle_y, ankle_x=ankle_x, flight_time=flight, rise_time=rise, fall_time=fall,
        rotation=beta, ankle_correction=beta, corrected_ankle_angle=float(q[0]) + beta,
        toe_y=toe_y, heel_y=heel_y, cog_y=com_y, stable=bool(margin >= 0.0),
        stability_margin=margin, com_ankle_distance=distance, gamma_takeoff=gamma_to,
        angular_velocity=omega, inertia_takeoff=inertia,
    )


def landing_attitude_errors(model: LegModel, phi: float, q: np.ndarray,
                            landing: Landing) -> tuple[float, float]:
    """The sole's angle to the ground at touchdown [rad], as the paper's estimate predicts it:
    (joints held at take-off, ankle corrected by eq. 39). Positive: the toe lands first.

    ``q`` (3,): the take-off joint angles. The paper's flight is rigid: held joints, the sole turns
    with the body by β, so the first value is β. The correction opens the ankle by β in flight; the
    paper neglects the foot's reaction (its Δθ_body = 0.043·Δθ_foot). With the momentum about the
    CoM conserved, L = I'·α̇ + b·θ̇3 with α the sole's angle and b = ∂L/∂θ̇3 (the fixed-base momentum
    of a unit ankle rate), so turning the ankle by Δθ3 turns the sole by −(b/I')·Δθ3 besides ω·t.
    To first order (I' and b at the take-off posture) the corrected sole lands at β·(1 − b/I').
    The true free-flight motion is another model's job; this is the estimate's own residual.
    """
    inertia = float(model.inertia_com(q, phi))
    ankle_share = float(model.momentum(q, np.array([1.0, 0.0, 0.0]), phi)) / inertia
    beta = landing.rotation
    return beta, beta * (1.0 - ankle_share)


@dataclass(frozen=True)
class FlightPath:
    """The paper's estimated flight, sampled (eqs. 28, 35–39), in S0 of the take-off foot [m].

    * ``t`` (n,): time since take-off [s], within [0, t_flight];
    * ``com`` (n, 2): the CoM's ballistic path (eqs. 35–36);
    * ``held`` (n, 2, 7): points with the joints held at take-off, the body turned rigidly by
      β(t) = ω·t about the CoM (eqs. 37–38 for the ankle): toe, sole end, ankle, knee, hip, trunk
      tip (the columns of :meth:`LegModel.joint_positions`), then the heel;
    * ``corrected`` (n, 2, 7): the same with the ankle opened by β(t) as it goes (eq. 39, applied
      gradually): the body above the ankle as ``held``, the sole parallel to the ground.
    """

    t: np.ndarray
    com: np.ndarray
    held: np.ndarray
    corrected: np.ndarray


def _with_heel(model: LegModel, joints: np.ndarray) -> np.ndarray:
    """Append the heel, l_foot from the toe along the sole, to joint positions (2, 6) → (2, 7)."""
    sole = joints[:, 1] - joints[:, 0]
    heel = joints[:, 0] + sole * (model.foot_length / np.linalg.norm(sole))
    return np.column_stack([joints, heel])


def flight_path(model: LegModel, phi: float, q: np.ndarray, com_velocity: np.ndarray,
                landing: Landing, t: np.ndarray) -> FlightPath:
    """Sample the paper's flight estimate at ``t`` (n,) [s] after take-off.

    ``q`` (3,) and ``com_velocity`` (2,) are the take-off joint angles and CoM velocity (x, y);
    ``landing`` the estimate made from them (:func:`paper_landing_estimate`).
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    g = model.gravity
    start = _with_heel(model, np.asarray(model.joint_positions(q, phi)))
    com_start = np.asarray(model.com(q, phi)).ravel()
    v_up, v_side = float(com_velocity[0]), float(com_velocity[1])
    com = np.column_stack([com_start[0] + v_up * t - 0.5 * g * t**2, com_start[1] + v_side * t])
    held, corrected = [], []
    for time, centre in zip(t, com, strict=True):
        beta = landing.angular_velocity * time
        rotation = np.array([[math.cos(beta), -math.sin(beta)], [math.sin(beta), math.cos(beta)]])
        turned = rotation @ (start - com_start[:, None]) + centre[:, None]
        opened = np.asarray(q, dtype=float) + np.array([beta, 0.0, 0.0])
        flat = _with_heel(model, np.asarray(model.joint_positions(opened, phi)))
        flat = flat + (turned[:, 2] - flat[:, 2])[:, None]      # the ankle where eqs. 37–38 put it
        held.append(turned)
        corrected.append(flat)
    return FlightPath(t=t, com=com, held=np.array(held), corrected=np.array(corrected))
