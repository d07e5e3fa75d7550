"""What a simulation measured, the checks it passed, and the files it writes.

A :class:`SimulationReport` is plain data (numbers, strings, NumPy arrays and the
:class:`~jumpopt.result.PlanResult` it judged; no MuJoCo object). ``report.write(folder)`` writes

* ``simulation.json``: the verdict, one entry per check (value, tolerance, unit, pass), the
  measures of :class:`SimulationMeasures`, the settings, the plan's identity and the versions;
* ``simulation_trace.csv``: the simulated trajectory at ``record_interval``, and at every step
  around take-off (:data:`TRACE_COLUMNS`);
* ``simulation.png``: planned against simulated CoM height, joint angles, ground reaction and
  centre of pressure (:func:`jumpopt.simfigure.simulation_figure`),

each atomically. Frames and signs are jumpopt's (MODEL.md): x up, y horizontal, the foot's pitch
about +z relative to its rest on the plane, positive when the heel rises above the toe.

Events. Take-off is the first instant after t = 0 that starts a contact-free interval of at least
``flight_confirmation``; touchdown is the next instant with contact. "During push-off" means from
the foot's placement (slip) or from t = 0 (tip, tracking) up to the simulated take-off.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
from pydantic import Field

from . import __version__
from .fileio import atomic_path, write_json, write_text
from .metrics import JointValues
from .plane import normal_tangential
from .result import PlanResult
from .validation import StrictModel

if TYPE_CHECKING:
    from .sim import RawRun, SimulationSettings

SIMULATION_FILE = "simulation.json"
TRACE_FILE = "simulation_trace.csv"
FIGURE_FILE = "simulation.png"
PositiveFloat = Annotated[float, Field(gt=0)]
#: Columns of ``simulation_trace.csv`` (foot_* = slide along the plane, lift along its normal, pitch).
TRACE_COLUMNS = ("t", "q_ankle", "q_knee", "q_hip", "q_ref_ankle", "q_ref_knee", "q_ref_hip",
                 "tau_ankle", "tau_knee", "tau_hip", "com_x", "com_y", "com_vx", "com_vy",
                 "grf_normal", "grf_tangential", "cop_y", "foot_slide", "foot_lift", "foot_pitch",
                 "contact")


class SimulationTolerances(StrictModel):
    """Tolerances of the simulation's checks (fractions are of the planned value).

    * ``takeoff_time``: |t_sim − t_plan| ≤ this fraction of t_plan;
    * ``takeoff_velocity``: |v_sim − v_plan| (the CoM velocity vector) ≤ this fraction of |v_plan|;
    * ``slip`` [m]: the sole's largest displacement along the plane before take-off;
    * ``tip`` [m]: the largest gap that opens between the heel or the toe and the plane from t = 0
      to take-off (the foot rolling about its other end);
    * ``tracking`` [rad]: the largest |q − q_ref| of any joint over the planned push-off;
    * ``apex``: |apex_sim − apex_plan| ≤ this fraction of the planned rise v_to²/(2g);
    * ``touchdown_attitude`` [rad]: |foot pitch at touchdown − the expected pitch| (0 with the
      eq. 39 correction, the predicted rotation β when the posture is held).
    """

    takeoff_time: PositiveFloat = 0.05
    takeoff_velocity: PositiveFloat = 0.05
    slip: PositiveFloat = 1e-3
    tip: PositiveFloat = 1e-3
    tracking: PositiveFloat = 0.05
    apex: PositiveFloat = 0.10
    touchdown_attitude: PositiveFloat = 0.05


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


@dataclass(frozen=True)
class SimulationReport:
    """The judged simulation of one plan: checks, measures, the trace and the plan itself."""

    plan: PlanResult
    checks: tuple[Check, ...]
    measures: SimulationMeasures
    trace: SimulationTrace
    settings: dict[str, Any]
    friction: float
    stopped_by: str
    mujoco_version: str
    version: str = __version__
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def passed(self) -> bool:
        """True when every check passed."""
        return all(check.passed for check in self.checks)

    def check(self, name: str) -> Check:
        """The check called ``name``."""
        for item in self.checks:
            if item.name == name:
                return item
        raise KeyError(f"no check named {name!r}; checks are {[c.name for c in self.checks]}")

    def to_dict(self) -> dict[str, Any]:
        """The content of ``simulation.json``."""
        problem = self.plan.problem
        return {
            "passed": self.passed,
            "checks": [asdict(check) for check in self.checks],
            "measures": self.measures.to_dict(),
            "notes": list(self.notes),
            "plan": {"method": self.plan.method, "name": problem.name, "success": self.plan.success,
                     "problem_hash": problem.digest(),
                     "robot_fingerprint": problem.robot.fingerprint(), "tilt": problem.tilt},
            "friction": self.friction,
            "stopped_by": self.stopped_by,
            "settings": self.settings,
            "jumpopt_version": self.version,
            "mujoco_version": self.mujoco_version,
        }

    def flat_row(self) -> dict[str, Any]:
        """Verdicts and measures as one flat mapping (``check.takeoff_time``, ``takeoff_time``,
        ``tracking_error_max.ankle``, …): one row of a comparison or sweep table."""
        row: dict[str, Any] = {"sim.passed": self.passed}
        for check in self.checks:
            row[f"sim.check.{check.name}"] = check.passed
        for name, value in self.measures.to_dict().items():
            if isinstance(value, dict):
                row.update({f"sim.{name}.{key}": item for key, item in value.items()})
            else:
                row[f"sim.{name}"] = value
        return row

    def figure(self):
        """The overlay figure (a matplotlib Figure; see :mod:`jumpopt.simfigure`)."""
        from .simfigure import simulation_figure

        return simulation_figure(self)

    def write(self, folder: str | Path, figure: bool = True) -> Path:
        """Write ``simulation.json``, ``simulation_trace.csv`` and (``figure``) ``simulation.png``."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        write_text(folder / TRACE_FILE, self.trace.to_csv())
        if figure:
            image = self.figure()          # a bare Figure: no pyplot state to close
            with atomic_path(folder / FIGURE_FILE, suffix=".png") as temporary:
                image.savefig(temporary, dpi=100)
        write_json(folder / SIMULATION_FILE, self.to_dict())
        return folder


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
    normal, tangential = normal_tangential(force[:, 0], force[:, 1], phi)
    return normal, tangential


def _foot_motion(root: np.ndarray, foot_length: float, start: int, stop: int,
                 dt: float) -> dict[str, float]:
    """How the sole moved before take-off (index ``stop``).

    Slip: the toe's and the heel's largest displacement along the plane since placement. Lift: the
    largest gap between the toe or the heel and the plane (0 while pressed in) from ``start``
    (t = 0) on; the toe sits at the foot's origin, the heel l_foot behind it, so the heel's height
    above the plane is the normal slide + l_foot·sin(pitch).
    """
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
    normal, tangential = _plane_components(values["ground_force"], problem.tilt)
    foot = _foot_motion(values["root"], robot.foot.length, start, stance_end, dt)
    heel_unload = _heel_unload(t, values["heel_force"], start, stance_end)
    heel_index = int(np.searchsorted(t, heel_unload)) if heel_unload is not None else None
    planned_end = int(np.searchsorted(t, metrics.takeoff_time, side="right"))
    pushoff = slice(start, min(stance_end, planned_end))          # the planned push-off, on the ground
    transient = normal[planned_end:stance_end] / weight            # planned → simulated take-off
    error = np.abs(values["q"][pushoff] - values["q_ref"][pushoff])
    limits = np.array([link.limits.torque for link in robot.links])
    torque = np.abs(values["tau"][pushoff])
    loaded = normal[pushoff] >= 0.1 * weight
    ratio = np.abs(tangential[pushoff][loaded]) / normal[pushoff][loaded]

    v_plan = dict(metrics.takeoff_velocity)
    plan_height = float(result.trajectory.select("pushoff").com[-1, 0])   # at the planned take-off
    rise_plan = max(v_plan["x"], 0.0) ** 2 / (2.0 * g)
    expected_pitch = raw.flight.expected_pitch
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
        touchdown_time_plan=(metrics.takeoff_time + landing.flight_time) if landing else None,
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
        tracking_error_max=JointValues.from_array(error.max(axis=0)),
        max_abs_torque=JointValues.from_array(torque.max(axis=0)),
        torque_saturation_fraction=float(np.mean(np.any(torque >= limits - 1e-12, axis=1))),
        friction_ratio_max=float(ratio.max()) if ratio.size else math.nan,
        friction_ratio_max_plan=metrics.friction_ratio_max,
        normal_after_plan_max=float(transient.max()) if transient.size else None,
    )
    checks = _checks(measures, settings, rise_plan)
    return SimulationReport(
        plan=result, checks=checks, measures=measures,
        trace=_trace(raw, normal, tangential, settings, _takeoff_window(measures)),
        settings=settings.model_dump(mode="json"), friction=raw.friction,
        stopped_by=raw.stopped_by, mujoco_version=mujoco.__version__, notes=_notes(result, raw),
    )


def _notes(result: PlanResult, raw: RawRun) -> tuple[str, ...]:
    notes = []
    if not result.success:
        notes.append(f"the plan did not converge ({result.status}: {result.message})")
    if raw.stopped_by != "touchdown":
        notes.append("the run ended at max_flight_time without a take-off and touchdown")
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

    return (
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


def _takeoff_window(m: SimulationMeasures) -> tuple[float, float]:
    """From 6 ms before the planned take-off to 3 ms after the later of planned and simulated."""
    later = max(m.takeoff_time_plan, m.takeoff_time or m.takeoff_time_plan)
    return m.takeoff_time_plan - 6e-3, later + 3e-3


def _trace(raw: RawRun, normal: np.ndarray, tangential: np.ndarray, settings: SimulationSettings,
           window: tuple[float, float]) -> SimulationTrace:
    """The run at ``record_interval``, and at every step inside ``window`` [s] (around take-off)."""
    stride = max(1, int(round(settings.record_interval / settings.timestep)))
    near = np.flatnonzero((raw.t >= window[0]) & (raw.t <= window[1]))   # every step near take-off
    keep = np.unique(np.concatenate([np.arange(0, raw.t.size, stride), near, [raw.t.size - 1]]))
    v = raw.values
    return SimulationTrace(
        t=raw.t[keep], q=v["q"][keep], q_ref=v["q_ref"][keep], tau=v["tau"][keep],
        com=v["com"][keep], com_velocity=v["com_velocity"][keep], grf_normal=normal[keep],
        grf_tangential=tangential[keep], cop_y=v["cop_y"][keep], foot=v["root"][keep],
        contact=v["contact_count"][keep] > 0,
    )
