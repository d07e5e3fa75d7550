"""From a raw run to its report: the events, the measures and the checks of a simulation.

Events. Take-off is the first instant after t = 0 that starts a contact-free interval of at least
``flight_confirmation``; touchdown is the next instant with contact. "During push-off" means from
the foot's placement (slip) or from t = 0 (tip, tracking) up to the simulated take-off.
"""

from __future__ import annotations

import math

import numpy as np

from ..metrics import JointValues
from ..plane import normal_tangential
from ..result import PlanResult
from .measures import Check, SimulationMeasures, SimulationTrace
from .report import SimulationReport
from .run import RawRun
from .settings import SimulationSettings


# --------------------------------------------------------------------------------------------
# From a raw run to the report
# --------------------------------------------------------------------------------------------
def _events(t: np.ndarray, contact: np.ndarray, confirm: int) -> tuple[int | None, int | None]:
    """Indices of take-off (first contact-free step of a ≥ ``confirm``-step gap after t = 0) and
    of touchdown (the next step with contact)."""
    free = ~contact & (t >= 0.0)
    for k in np.flatnonzero(free):
        gap = free[k:k + confirm]
        if gap.all() and (gap.size == confirm or k + gap.size == t.size):
            later = np.flatnonzero(contact[k:])
            return int(k), (int(k + later[0]) if later.size else None)
    return None, None


def _plane_components(force: np.ndarray, phi: float) -> tuple[np.ndarray, np.ndarray]:
    """(N, F_t) of S0 forces (n, 2): n = (cos φ, −sin φ), t = (sin φ, cos φ) (docs/model.md)."""
    return normal_tangential(force[:, 0], force[:, 1], phi)


def _foot_motion(root: np.ndarray, foot_length: float, start: int, stop: int,
                 dt: float) -> dict[str, float]:
    """How the sole moved before take-off (index ``stop``).

    Slip: the toe's and the heel's largest displacement along the plane since placement. Lift: the
    largest gap between the toe or the heel and the plane (0 while pressed in) from ``start``
    (t = 0) on; the toe sits at the foot's origin, the heel l_foot behind it, so the heel's height
    above the plane is the normal slide + l_foot·sin(pitch).
    """
    if stop <= start:                       # no step after t = 0 (a run that diverged at once)
        return dict.fromkeys(("slip_max", "slip_speed_max", "heel_lift_max", "toe_lift_max",
                              "foot_rotation_max", "settle_sink", "settle_pitch"), math.nan)
    slide, normal, pitch = root[:stop, 0], root[:stop, 1], root[:stop, 2]
    heel_slide = slide - foot_length * np.cos(pitch)
    slip = float(max(np.abs(slide - slide[0]).max(), np.abs(heel_slide - heel_slide[0]).max()))
    speed = float(np.abs(np.diff(slide)).max() / dt) if slide.size > 1 else 0.0
    toe_gap = normal[start:]
    heel_gap = normal[start:] + foot_length * np.sin(pitch[start:])
    return {"slip_max": slip, "slip_speed_max": speed,
            "heel_lift_max": float(max(heel_gap.max(initial=0.0), 0.0)),
            "toe_lift_max": float(max(toe_gap.max(initial=0.0), 0.0)),
            "foot_rotation_max": float(np.abs(pitch[start:] - pitch[start]).max(initial=0.0)),
            "settle_sink": float(-root[start, 1]), "settle_pitch": float(root[start, 2])}


def _heel_unload(t: np.ndarray, heel_force: np.ndarray, start: int, stop: int) -> float | None:
    """The first instant from ``start`` (t = 0) on at which the rear half of the sole carries no
    load while the foot is still on the ground (before take-off, index ``stop``); None if never."""
    unloaded = np.flatnonzero(heel_force[start:stop] <= 0.0)
    return float(t[start + int(unloaded[0])]) if unloaded.size else None


def _gaps(root: np.ndarray, foot_length: float) -> tuple[np.ndarray, np.ndarray]:
    """Heights of the toe and the heel above the plane (n,) [m] (negative: pressed in)."""
    return root[:, 1], root[:, 1] + foot_length * np.sin(root[:, 2])


def _column_max(values: np.ndarray) -> np.ndarray:
    """Largest value of each column of (n, k) ``values``; NaN for no rows."""
    return values.max(axis=0) if values.shape[0] else np.full(values.shape[1], math.nan)


def _landing(result: PlanResult, raw: RawRun, normal: np.ndarray, tangential: np.ndarray,
             k_td: int | None, settings: SimulationSettings) -> dict:
    """The measures of a played landing and hold (see :class:`SimulationMeasures`; those not
    reached are left out, None): from the touchdown (index ``k_td``; None: the leg never landed)
    to the end of the run."""
    values, t, robot = raw.values, raw.t, result.problem.robot
    plan = result.trajectory
    crouch = plan.q[-1]
    touchdown_plan = float(plan.select("flight").t[-1])
    planned = (t >= touchdown_plan) & (t <= float(plan.t[-1]))
    error = np.abs(values["q"][planned] - values["q_ref"][planned])
    out = {"landing_played": True, "crouch": JointValues.from_array(crouch),
           "landing_tracking_error_max": JointValues.from_array(_column_max(error))}
    if raw.stopped_by == "end_of_hold":
        window = t >= t[-1] - settings.tolerances.rest_window
        out.update(final_posture_error=JointValues.from_array(np.abs(values["q"][-1] - crouch)),
                   final_rate_max=float(np.abs(values["qd"][window]).max()),
                   final_pitch=float(values["root"][-1, 2]))
    if k_td is None:
        return out
    after = slice(k_td, t.size)
    root = values["root"][after]
    slide = root[:, 0]
    heel_slide = slide - robot.foot.length * np.cos(root[:, 2])
    toe_gap, heel_gap = _gaps(root, robot.foot.length)
    front = normal[after] - values["heel_force"][after]
    flat = np.flatnonzero((values["heel_force"][after] > 0.0) & (front > 0.0))
    weight = robot.total_mass * robot.gravity
    loaded = normal[after] >= 0.1 * weight
    ratio = np.abs(tangential[after][loaded]) / normal[after][loaded]
    free = np.flatnonzero(values["contact_count"][after] == 0)
    runs = np.split(free, np.flatnonzero(np.diff(free) > 1) + 1) if free.size else []
    out.update(
        landing_airborne_max=float(max((r.size for r in runs), default=0) * settings.timestep),
        landing_slip_max=float(max(np.abs(slide - slide[0]).max(),
                                   np.abs(heel_slide - heel_slide[0]).max())),
        landing_lift_max=float(max(np.minimum(toe_gap, heel_gap).max(), 0.0)),
        landing_friction_ratio_max=float(ratio.max()) if ratio.size else None)
    if flat.size:
        roll = np.maximum(toe_gap, heel_gap)[flat[0]:]
        out.update(landing_flat_time=float(t[k_td + flat[0]]),
                   landing_roll_max=float(max(roll.max(), 0.0)))
    return out


def build_report(result: PlanResult, raw: RawRun, settings: SimulationSettings) -> SimulationReport:
    """Measure ``raw`` against the plan ``result`` and run the checks of ``settings.tolerances``."""
    import mujoco

    problem, metrics, landing = result.problem, result.metrics, result.landing
    values, t = raw.values, raw.t
    robot = problem.robot
    g, weight = robot.gravity, robot.total_mass * robot.gravity
    dt = settings.timestep
    contact = values["contact_count"] > 0
    confirm = max(1, int(round(settings.flight_confirmation / dt)))
    k_to, k_td = _events(t, contact, confirm)
    start = int(np.searchsorted(t, 0.0 - 0.5 * dt))
    stance_end = k_to if k_to is not None else t.size
    normal, tangential = _plane_components(values["ground_force"], raw.tilt)
    foot = _foot_motion(values["root"], robot.foot.length, start, stance_end, dt)
    heel_unload = _heel_unload(t, values["heel_force"], start, stance_end)
    heel_index = int(np.searchsorted(t, heel_unload)) if heel_unload is not None else None
    planned_end = int(np.searchsorted(t, metrics.takeoff_time, side="right"))
    pushoff = slice(start, min(stance_end, planned_end))          # the planned push-off, on the ground
    transient = normal[planned_end:stance_end] / weight            # planned → simulated take-off
    error = _column_max(np.abs(values["q"][pushoff] - values["q_ref"][pushoff]))
    limits = np.array([link.limits.torque for link in robot.links])
    torque = np.abs(values["tau"][pushoff]).reshape(-1, 3)
    loaded = normal[pushoff] >= 0.1 * weight
    ratio = np.abs(tangential[pushoff][loaded]) / normal[pushoff][loaded]

    v_plan = dict(metrics.takeoff_velocity)
    plan_height = float(result.trajectory.select("pushoff").com[-1, 0])   # at the planned take-off
    rise_plan = max(v_plan["x"], 0.0) ** 2 / (2.0 * g)
    expected_pitch = raw.flight.expected_pitch
    phases = result.trajectory.phase or ()
    touchdown_plan = (float(result.trajectory.select("flight").t[-1]) if "flight" in phases
                      else (metrics.takeoff_time + landing.flight_time) if landing else None)
    takeoff = flight = None
    if k_to is not None:
        velocity = values["com_velocity"][k_to]
        takeoff = {"time": float(t[k_to]), "velocity": {"x": float(velocity[0]),
                                                        "y": float(velocity[1])},
                   "momentum": float(values["momentum"][k_to])}
        end = k_td if k_td is not None else t.size - 1
        air = slice(k_to, end + 1)
        rate = values["momentum"][air] / values["inertia_com"][air]
        trunk = values["root"][:, 2] + values["q"].sum(axis=1)
        flight = {"apex": float(values["com"][air, 0].max()),
                  "rotation": float(np.sum(0.5 * (rate[1:] + rate[:-1])) * dt),
                  "trunk": float(trunk[end] - trunk[k_to])}
    touchdown = None
    if k_td is not None:
        pitch = float(values["root"][k_td, 2])
        first = "flat" if abs(pitch) * robot.foot.length < 1e-4 else ("toe" if pitch > 0 else "heel")
        touchdown = {"time": float(t[k_td]), "pitch": pitch, "first": first,
                     "ankle_y": float(values["ankle"][k_td, 1])}

    measures = SimulationMeasures(
        takeoff_time_plan=metrics.takeoff_time,
        takeoff_time=takeoff["time"] if takeoff else None,
        takeoff_velocity_plan=v_plan,
        takeoff_velocity=takeoff["velocity"] if takeoff else None,
        momentum_takeoff_plan=metrics.momentum_takeoff,
        momentum_takeoff=takeoff["momentum"] if takeoff else None,
        apex_height_plan=plan_height + rise_plan,
        apex_height=flight["apex"] if flight else None,
        flight_rotation_plan=landing.rotation if landing is not None else None,
        flight_rotation=flight["rotation"] if flight else None,
        trunk_rotation=flight["trunk"] if flight else None,
        touchdown_time_plan=touchdown_plan,
        touchdown_time=touchdown["time"] if touchdown else None,
        touchdown_pitch_expected=expected_pitch,
        touchdown_pitch=touchdown["pitch"] if touchdown else None,
        touchdown_first_contact=touchdown["first"] if touchdown else None,
        touchdown_ankle_y_plan=landing.ankle_y if landing is not None else None,
        touchdown_ankle_y=touchdown["ankle_y"] if touchdown else None,
        **foot,
        heel_unload_time=heel_unload,
        normal_at_heel_unload=(float(normal[heel_index] / weight) if heel_index is not None
                               else None),
        zmp_exit_time_plan=metrics.zmp_exit_time,
        tracking_error_max=JointValues.from_array(error),
        max_abs_torque=JointValues.from_array(_column_max(torque)),
        torque_saturation_fraction=(float(np.mean(np.any(torque >= limits - 1e-12, axis=1)))
                                    if torque.size else math.nan),
        friction_ratio_max=float(ratio.max()) if ratio.size else math.nan,
        friction_ratio_max_plan=metrics.friction_ratio_max,
        normal_after_plan_max=float(transient.max()) if transient.size else None,
        **(_landing(result, raw, normal, tangential, k_td, settings) if raw.landing else {}),
    )
    checks = _checks(measures, settings, rise_plan)
    return SimulationReport(
        plan=result, checks=checks, measures=measures,
        trace=_trace(raw, normal, tangential, settings, _takeoff_window(measures)),
        settings=settings.model_dump(mode="json"), friction=raw.friction,
        stopped_by=raw.stopped_by, mujoco_version=mujoco.__version__,
        notes=_notes(result, raw, measures, settings),
    )


def _notes(result: PlanResult, raw: RawRun, m: SimulationMeasures,
           settings: SimulationSettings) -> tuple[str, ...]:
    notes = []
    airborne = m.landing_airborne_max
    if airborne is not None and airborne >= settings.flight_confirmation:
        notes.append(f"after the first contact at t = {m.touchdown_time:.4f} s the foot left the plane "
                     f"again for {1e3 * airborne:.1f} ms (a graze or a bounce): the touchdown and "
                     "landing measures start at that first contact")
    if not result.success:
        notes.append(f"the plan did not converge ({result.status}: {result.message})")
    if raw.stopped_by == "max_flight_time":
        notes.append("the run ended at max_flight_time without a take-off and touchdown")
    if raw.stopped_by == "diverged":
        when = f"after t = {raw.t[-1]:.6g} s" if raw.t.size else "at its first step"
        cause = raw.warning or "a non-finite or huge state"
        notes.append(f"the simulation diverged {when} (MuJoCo: {cause}); the checks judge what "
                     "ran before")
    return tuple(notes)


def _relative(value: float | None, reference: float) -> float | None:
    return None if value is None else abs(value - reference) / abs(reference)


def _checks(m: SimulationMeasures, settings: SimulationSettings,
            rise_plan: float) -> tuple[Check, ...]:
    tol = settings.tolerances
    velocity_error = None
    if m.takeoff_velocity is not None:
        plan = np.array([m.takeoff_velocity_plan["x"], m.takeoff_velocity_plan["y"]])
        sim = np.array([m.takeoff_velocity["x"], m.takeoff_velocity["y"]])
        velocity_error = float(np.linalg.norm(sim - plan) / np.linalg.norm(plan))
    apex_error = (None if m.apex_height is None or rise_plan <= 0.0
                  else abs(m.apex_height - m.apex_height_plan) / rise_plan)
    attitude = (None if m.touchdown_pitch is None
                else abs(m.touchdown_pitch - m.touchdown_pitch_expected))
    tip = max(m.heel_lift_max, m.toe_lift_max)
    tracking = float(m.tracking_error_max.to_array().max())

    def check(name, value, tolerance, unit, description):
        passed = value is not None and math.isfinite(value) and value <= tolerance
        return Check(name, bool(passed), value, tolerance, unit, description)

    checks = (
        check("takeoff_time", _relative(m.takeoff_time, m.takeoff_time_plan), tol.takeoff_time,
              "fraction", "|t_to,sim − t_to,plan| / t_to,plan"),
        check("takeoff_velocity", velocity_error, tol.takeoff_velocity, "fraction",
              "|v_CoM,sim − v_CoM,plan| / |v_CoM,plan| at take-off"),
        check("no_slip", m.slip_max, tol.slip, "m",
              "largest displacement of the sole along the plane from placement to take-off"),
        check("no_tip", tip, tol.tip, "m",
              "largest gap between heel or toe and the plane, from t = 0 to take-off"),
        check("tracking", tracking, tol.tracking, "rad",
              "largest |q − q_ref| of any joint over the planned push-off"),
        check("apex", apex_error, tol.apex, "fraction",
              "|apex_sim − apex_plan| / (v_to²/2g)"),
        check("touchdown_attitude", attitude, tol.touchdown_attitude, "rad",
              "|foot pitch at touchdown − expected| (0 with eq. 39, β when holding)"),
    )
    if not m.landing_played:
        return checks
    liftoff = (None if m.landing_lift_max is None or m.landing_roll_max is None
               else max(m.landing_lift_max, m.landing_roll_max))
    posture = (None if m.final_posture_error is None
               else float(m.final_posture_error.to_array().max()))
    return checks + (
        check("landing_slip", m.landing_slip_max, tol.landing_slip, "m",
              "largest displacement of the sole along the plane from touchdown to the end of the hold"),
        check("no_liftoff", liftoff, tol.liftoff, "m",
              "after touchdown, the largest height of the sole's lowest point above the plane and, "
              "once both halves of the sole carry load, the largest gap at either end"),
        check("final_posture", posture, tol.final_posture, "rad",
              "largest |q − q_crouch| of any joint at the end of the hold"),
        check("final_rest", m.final_rate_max, tol.final_rate, "rad/s",
              f"largest |q̇| of any joint over the hold's last {tol.rest_window:g} s"),
    )


def _takeoff_window(m: SimulationMeasures) -> tuple[float, float]:
    """From 6 ms before the planned take-off to 3 ms after the later of planned and simulated."""
    later = max(m.takeoff_time_plan, m.takeoff_time or m.takeoff_time_plan)
    return m.takeoff_time_plan - 6e-3, later + 3e-3


def _trace(raw: RawRun, normal: np.ndarray, tangential: np.ndarray, settings: SimulationSettings,
           window: tuple[float, float]) -> SimulationTrace:
    """The run at ``record_interval``, and at every step inside ``window`` [s] (around take-off)."""
    stride = max(1, int(round(settings.record_interval / settings.timestep)))
    near = np.flatnonzero((raw.t >= window[0]) & (raw.t <= window[1]))   # every step near take-off
    last = [raw.t.size - 1] if raw.t.size else []
    keep = np.unique(np.concatenate([np.arange(0, raw.t.size, stride), near, last]).astype(int))
    v = raw.values
    return SimulationTrace(
        t=raw.t[keep], q=v["q"][keep], q_ref=v["q_ref"][keep], tau=v["tau"][keep],
        com=v["com"][keep], com_velocity=v["com_velocity"][keep], grf_normal=normal[keep],
        grf_tangential=tangential[keep], cop_y=v["cop_y"][keep], foot=v["root"][keep],
        contact=v["contact_count"][keep] > 0,
    )
