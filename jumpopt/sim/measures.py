"""What a simulation measured: its checks, its measures and its trace, as plain data.

Also the names of the files a simulation writes (:data:`SIMULATION_FILE`, :data:`TRACE_FILE`,
:data:`FIGURE_FILE`) and the columns of the trace (:data:`TRACE_COLUMNS`). Frames and signs are
jumpopt's (docs/model.md): x up, y horizontal, the foot's pitch about +z relative to its rest on
the plane, positive when the heel rises above the toe.
"""

from __future__ import annotations

import csv
import io
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..metrics import JointValues

SIMULATION_FILE = "simulation.json"
TRACE_FILE = "simulation_trace.csv"
FIGURE_FILE = "simulation.png"
#: Columns of ``simulation_trace.csv`` (foot_* = slide along the plane, lift along its normal, pitch).
TRACE_COLUMNS = ("t", "q_ankle", "q_knee", "q_hip", "q_ref_ankle", "q_ref_knee", "q_ref_hip",
                 "tau_ankle", "tau_knee", "tau_hip", "com_x", "com_y", "com_vx", "com_vy",
                 "grf_normal", "grf_tangential", "cop_y", "foot_slide", "foot_lift", "foot_pitch",
                 "contact")


@dataclass(frozen=True)
class Check:
    """One check: ``value`` against ``tolerance`` (both in ``unit``; ``value`` None = not reached)."""

    name: str
    passed: bool
    value: float | None
    tolerance: float
    unit: str
    description: str


@dataclass(frozen=True)
class SimulationMeasures:
    """What the simulation measured, beside the plan's value where the plan has one. SI units.

    Take-off: ``takeoff_time`` [s] (None if the leg never left the ground), ``takeoff_velocity``
    {x, y} [m/s] of the CoM, ``momentum_takeoff`` L about the CoM [kg·m²/s]. Flight:
    ``apex_height`` [m] the highest CoM height; ``flight_rotation`` [rad] ∫L/I' dt from take-off
    to touchdown (the rotation of the body with its inertia locked, the paper's β of eq. 28);
    ``trunk_rotation`` [rad] the trunk's own rotation. Touchdown: ``touchdown_time`` [s],
    ``touchdown_pitch`` [rad] (foot relative to the plane, heel up positive) and the
    ``touchdown_pitch_expected``, ``touchdown_first_contact`` ("toe", "heel" or "flat"),
    ``touchdown_ankle_y`` [m] against the paper's estimate (eq. 37). Foot during push-off:
    ``slip_max`` [m] and ``slip_speed_max`` [m/s] along the plane since placement,
    ``heel_lift_max`` / ``toe_lift_max`` [m] the largest gap between heel / toe and the plane from
    t = 0 to take-off, ``foot_rotation_max`` [rad] the foot's largest rotation since t = 0,
    ``settle_sink`` [m] and ``settle_pitch`` [rad] of the settled contact at t = 0,
    ``heel_unload_time`` [s] the first instant the rear half of the sole carries no load before
    take-off (None if never; compare the plan's ``zmp_exit_time_plan``, when its ZMP reaches the
    toe), ``normal_at_heel_unload`` N/(M·g) then. Control, over the planned push-off (t = 0 to the
    earlier of planned and simulated take-off): ``tracking_error_max`` per joint [rad],
    ``max_abs_torque`` per joint [N·m], ``torque_saturation_fraction`` of the steps with a torque at
    its limit; ground: ``friction_ratio_max`` max |F_t|/N over the steps with N ≥ 10 % M·g.
    ``normal_after_plan_max``: the largest N/(M·g) between the planned and the simulated take-off
    (the foot still on the ground after the plan has ended; None if it left before).

    A whole jump with its landing (``landing_played``; otherwise these are None): ``crouch`` the
    plan's final joint angles [rad]; ``landing_tracking_error_max`` per joint [rad] from the planned
    touchdown to the plan's end. From the simulated touchdown to the end of the hold:
    ``landing_airborne_max`` [s] the longest stretch without contact, ``landing_slip_max`` [m] the
    sole's largest displacement along the plane, ``landing_lift_max`` [m] the largest height of its
    lowest point above the plane, ``landing_flat_time`` [s] the first instant both halves of the
    sole carry load and ``landing_roll_max`` [m] the largest gap at either end from then on,
    ``landing_friction_ratio_max`` max |F_t|/N with N ≥ 10 % M·g. At the end of the hold (None if
    the run did not reach it): ``final_posture_error`` |q − crouch| per joint [rad],
    ``final_pitch`` [rad] the foot's attitude on the plane, and ``final_rate_max`` [rad/s] the
    largest |q̇| over the last ``rest_window``.
    """

    takeoff_time_plan: float
    takeoff_time: float | None
    takeoff_velocity_plan: dict[str, float]
    takeoff_velocity: dict[str, float] | None
    momentum_takeoff_plan: float
    momentum_takeoff: float | None
    apex_height_plan: float
    apex_height: float | None
    flight_rotation_plan: float | None
    flight_rotation: float | None
    trunk_rotation: float | None
    touchdown_time_plan: float | None
    touchdown_time: float | None
    touchdown_pitch_expected: float
    touchdown_pitch: float | None
    touchdown_first_contact: str | None
    touchdown_ankle_y_plan: float | None
    touchdown_ankle_y: float | None
    slip_max: float
    slip_speed_max: float
    heel_lift_max: float
    toe_lift_max: float
    foot_rotation_max: float
    settle_sink: float
    settle_pitch: float
    heel_unload_time: float | None
    normal_at_heel_unload: float | None
    zmp_exit_time_plan: float
    tracking_error_max: JointValues
    max_abs_torque: JointValues
    torque_saturation_fraction: float
    friction_ratio_max: float
    friction_ratio_max_plan: float
    normal_after_plan_max: float | None
    landing_played: bool = False
    crouch: JointValues | None = None
    landing_tracking_error_max: JointValues | None = None
    landing_airborne_max: float | None = None
    landing_slip_max: float | None = None
    landing_lift_max: float | None = None
    landing_roll_max: float | None = None
    landing_flat_time: float | None = None
    landing_friction_ratio_max: float | None = None
    final_posture_error: JointValues | None = None
    final_rate_max: float | None = None
    final_pitch: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class SimulationTrace:
    """The simulated trajectory at ``record_interval`` (at every step from 6 ms before to 3 ms
    after take-off): ``t`` (n,) [s], ``q``, ``q_ref``, ``tau``
    (n, 3), ``com``, ``com_velocity`` (n, 2) in S0, ``grf_normal``, ``grf_tangential`` [N] on the
    tilted plane (as the plan's), ``cop_y`` [m] (NaN in the air), ``foot`` (n, 3) = slide along the
    plane [m], lift along its normal [m], pitch [rad], ``contact`` (n,) bool."""

    t: np.ndarray
    q: np.ndarray
    q_ref: np.ndarray
    tau: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    grf_normal: np.ndarray
    grf_tangential: np.ndarray
    cop_y: np.ndarray
    foot: np.ndarray
    contact: np.ndarray

    def to_csv(self) -> str:
        """CSV text with :data:`TRACE_COLUMNS`, 10 significant digits (NaN written as ``nan``)."""
        columns = np.column_stack([self.t, self.q, self.q_ref, self.tau, self.com,
                                   self.com_velocity, self.grf_normal, self.grf_tangential,
                                   self.cop_y, self.foot, self.contact.astype(float)])
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(TRACE_COLUMNS)
        for row in columns:
            writer.writerow([format(float(v), ".10g") for v in row])
        return buffer.getvalue()
