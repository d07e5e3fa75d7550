"""Play a plan back in MuJoCo: the exported leg on its plane, planned torques plus joint PD.

:func:`simulate_result` is the one call: it builds the MJCF of the plan's robot on the plan's tilt
(:mod:`jumpopt.export`, the foot free in the sagittal plane), places the leg at rest at the plan's
initial posture with the sole on the plane, lets the contact settle for ``settle_time`` while
holding that posture, then from t = 0 applies at every step

    τ = clip(τ_plan(t) + K_p·(q_ref(t) − q) + K_d·(q̇_ref(t) − q̇), ±τ_max),

with (q_ref, q̇_ref, τ_plan) the plan interpolated in time (cubic Hermite for q and q̇, linear for
τ; :class:`PlanReference`). The controller follows the plan's clock: after the plan's last sample
(its take-off, for the push-off plans of today) the feed-forward is zero and the PD tracks a
:class:`FlightReference` (the take-off posture held, with the ankle moved by the plan's landing
correction by default). The run stops at touchdown. What is measured, and the checks, are in
:mod:`jumpopt.simreport`.

MuJoCo (the ``jumpopt[sim]`` extra) is imported only here, when a simulation runs; no MuJoCo object
leaves this module: the result is plain arrays and numbers.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from .errors import MissingDependencyError, ResultError, RobotError
from .export import BODIES, ROOT_JOINTS, ContactSettings, MjcfOptions, mjcf_text
from .result import SUMMARY_FILE, PlanResult
from .robot import JOINTS, RobotSpec, load_robot
from .simreport import SimulationReport, SimulationTolerances, build_report
from .validation import StrictModel

NonNegative = Annotated[float, Field(ge=0)]
PositiveFloat = Annotated[float, Field(gt=0)]
Gains = tuple[NonNegative, NonNegative, NonNegative]


class SimulationSettings(StrictModel):
    """Every setting of a simulation, with its default (SI units).

    * ``kp`` [N·m/rad], ``kd`` [N·m·s/rad]: joint PD gains (ankle, knee, hip; a single number
      applies to all three);
    * ``timestep`` [s] of MuJoCo's integrator (the controller runs at every step);
    * ``settle_time`` [s]: the leg rests at the initial posture this long before the plan starts;
    * ``flight``: the joint reference after the plan's end (its planned take-off):
      ``plan`` (the plan's landing correction of the ankle, eq. 39 with the sign that levels the
      foot, ``landing.ankle_correction`` = +β), ``hold`` (the plan's last posture) or
      ``eq39_printed`` (the ankle moves by −β, as eq. 39 is printed, which turns the foot further
      instead of back); see :class:`FlightReference`;
    * ``friction``: μ of the sole on the plane; ``None`` takes the problem's ``friction_coefficient``;
    * ``contact``: MuJoCo's soft-contact parameters (:class:`jumpopt.export.ContactSettings`);
    * ``max_flight_time`` [s]: the run stops this long after the plan's end if the leg has not
      landed (or not left the ground);
    * ``flight_confirmation`` [s]: take-off is the start of the first contact-free interval at least
      this long (shorter gaps are contact chatter);
    * ``record_interval`` [s]: spacing of the samples kept in the trace (events and the measures are
      taken at every step);
    * ``tolerances``: the checks' tolerances (:class:`jumpopt.simreport.SimulationTolerances`).
    """

    kp: Gains = (20.0, 20.0, 20.0)
    kd: Gains = (1.0, 1.0, 1.0)
    timestep: PositiveFloat = 1e-4
    settle_time: NonNegative = 0.1
    flight: Literal["plan", "hold", "eq39_printed"] = "plan"
    friction: PositiveFloat | None = None
    contact: ContactSettings = ContactSettings()
    max_flight_time: PositiveFloat = 1.0
    flight_confirmation: PositiveFloat = 0.005
    record_interval: PositiveFloat = 1e-3
    tolerances: SimulationTolerances = SimulationTolerances()

    @model_validator(mode="after")
    def _resolved_contact(self) -> SimulationSettings:
        if self.contact.time_constant < 2.0 * self.timestep:
            raise ValueError(f"contact.time_constant ({self.contact.time_constant} s) must be at least "
                             f"twice the timestep ({self.timestep} s): MuJoCo would stiffen it "
                             "silently; lower the timestep")
        return self

    @field_validator("kp", "kd", mode="before")
    @classmethod
    def _scalar_gain(cls, value: Any) -> Any:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return (value, value, value)
        return value


def import_mujoco():
    """The ``mujoco`` module, or :class:`MissingDependencyError` saying how to install it."""
    try:
        import mujoco
    except ImportError:
        raise MissingDependencyError(
            "simulation needs MuJoCo, which is not installed: pip install 'jumpopt[sim]' "
            "(the mujoco package from PyPI; CPU only, no display needed)") from None
    return mujoco


# --------------------------------------------------------------------------------------------
# Robot consistency
# --------------------------------------------------------------------------------------------
def _flatten(data: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(data, dict):
        out: dict[str, Any] = {}
        for key, value in data.items():
            out.update(_flatten(value, f"{prefix}.{key}" if prefix else str(key)))
        return out
    if isinstance(data, list | tuple):
        out = {}
        for index, value in enumerate(data):
            out.update(_flatten(value, f"{prefix}[{index}]"))
        return out
    return {prefix: data}


def robot_differences(planned: RobotSpec, current: RobotSpec, limit: int = 4) -> list[str]:
    """The fields in which two robot specs differ, as ``path: planned → current`` (at most ``limit``)."""
    old, new = _flatten(planned.model_dump(mode="json")), _flatten(current.model_dump(mode="json"))
    keys = sorted(set(old) | set(new))
    changes = [f"{key}: {old.get(key)!r} → {new.get(key)!r}" for key in keys
               if old.get(key) != new.get(key)]
    return changes[:limit] + ([f"and {len(changes) - limit} more"] if len(changes) > limit else [])


def check_robot(result: PlanResult, robot: RobotSpec, source: str = "robot") -> None:
    """Raise :class:`RobotError` when ``robot`` is not the robot ``result`` was planned for."""
    planned = result.problem.robot
    if robot.fingerprint() == planned.fingerprint():
        return
    changes = "; ".join(robot_differences(planned, robot))
    raise RobotError(f"{source}: this robot (fingerprint {robot.fingerprint()}) is not the one the "
                     f"plan was made for (fingerprint {planned.fingerprint()}): {changes}. "
                     "Re-plan with this robot, or simulate with the robot file the plan was made for")


def read_plan(folder: str | Path, robot_file: str | Path | None = None) -> PlanResult:
    """Read a result folder for simulation and check that its robot is consistent.

    The robot fingerprint stored in ``summary.json`` must match the robot embedded there, and, when
    ``robot_file`` is given, that file's robot. Raises :class:`ResultError` or :class:`RobotError`.
    """
    folder = Path(folder)
    result = PlanResult.read(folder)
    summary_path = folder / SUMMARY_FILE
    stored = json.loads(summary_path.read_text(encoding="utf-8")).get("robot_fingerprint")
    embedded = result.problem.robot.fingerprint()
    if stored != embedded:
        raise ResultError(f"{summary_path}: robot_fingerprint {stored!r} does not match the robot "
                          f"embedded in the file ({embedded}): the summary was edited or is corrupt; "
                          "re-plan the problem")
    if robot_file is not None:
        check_robot(result, load_robot(robot_file), str(robot_file))
    return result


# --------------------------------------------------------------------------------------------
# The reference the controller tracks
# --------------------------------------------------------------------------------------------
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


# --------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------
#: Names and widths of the per-step records of a run (world quantities already in jumpopt's frame).
RECORDS: tuple[tuple[str, int], ...] = (
    ("q", 3), ("qd", 3), ("q_ref", 3), ("tau", 3), ("root", 3), ("com", 2), ("com_velocity", 2),
    ("ankle", 2), ("momentum", 1), ("inertia_com", 1), ("ground_force", 2), ("cop_y", 1),
    ("heel_force", 1), ("contact_count", 1),
)


@dataclass(frozen=True)
class RawRun:
    """Every step of a run: ``t`` (n,) [s] and the arrays of :data:`RECORDS`, each (n,) or (n, k).

    ``q_ref`` is the reference the controller tracked; ``root`` = (slide along the plane heel → toe
    [m], slide along the normal [m], foot pitch about +z [rad], positive = heel up); ``com``,
    ``com_velocity``, ``ankle`` in S0 (x up, y horizontal); ``ground_force`` (x, y) [N] on the robot
    in S0; ``cop_y`` [m] the centre of pressure's horizontal coordinate (NaN without contact);
    ``heel_force`` [N] the normal force on the rear half of the sole; ``momentum`` [kg·m²/s] about
    the CoM and ``inertia_com`` I' [kg·m²]. ``flight_start`` [s]: when the flight reference took
    over; ``stopped_by``: ``touchdown`` or ``max_flight_time``.
    """

    t: np.ndarray
    values: dict[str, np.ndarray]
    friction: float
    flight: FlightReference
    flight_start: float | None
    stopped_by: str


class _Leg:
    """The compiled MuJoCo model with the indices a run needs."""

    def __init__(self, mujoco, robot: RobotSpec, options: MjcfOptions):
        self.mujoco = mujoco
        self.model = mujoco.MjModel.from_xml_string(mjcf_text(robot, options))
        self.data = mujoco.MjData(self.model)
        obj = mujoco.mjtObj

        def address(kind, name, table):
            return int(table[mujoco.mj_name2id(self.model, kind, name)])

        self.qpos_joints = [address(obj.mjOBJ_JOINT, j, self.model.jnt_qposadr) for j in JOINTS]
        self.qvel_joints = [address(obj.mjOBJ_JOINT, j, self.model.jnt_dofadr) for j in JOINTS]
        self.qpos_root = [address(obj.mjOBJ_JOINT, j, self.model.jnt_qposadr) for j in ROOT_JOINTS]
        self.sole = mujoco.mj_name2id(self.model, obj.mjOBJ_GEOM, "sole")
        self.foot = mujoco.mj_name2id(self.model, obj.mjOBJ_BODY, "foot")
        self.ankle = mujoco.mj_name2id(self.model, obj.mjOBJ_SITE, "ankle")
        self.toe = mujoco.mj_name2id(self.model, obj.mjOBJ_SITE, "toe")
        self.bodies = [mujoco.mj_name2id(self.model, obj.mjOBJ_BODY, b) for b in BODIES]
        self.limits = np.array([link.limits.torque for link in robot.links])
        self.normal = np.array([-np.sin(options.tilt), 0.0, np.cos(options.tilt)])
        self.tangent = np.array([np.cos(options.tilt), 0.0, np.sin(options.tilt)])
        self.heel_half = -robot.foot.length / 2.0
        self._force = np.zeros(6)

    def contact_wrench(self) -> tuple[np.ndarray, float, float, int]:
        """Ground force on the sole (world X, Z) [N], CoP world X [m], rear-half normal force [N],
        number of loaded contacts; valid after ``mj_step2`` for the state it started from."""
        mujoco, model, data = self.mujoco, self.model, self.data
        total, moment_x, normal_sum, heel, count = np.zeros(3), 0.0, 0.0, 0.0, 0
        toe = data.site_xpos[self.toe]
        for i in range(data.ncon):
            contact = data.contact[i]
            if self.sole not in (contact.geom1, contact.geom2):
                continue
            mujoco.mj_contactForce(model, data, i, self._force)
            force = contact.frame.reshape(3, 3).T @ self._force[:3]   # the force on geom2
            if contact.geom1 == self.sole:
                force = -force
            pressure = float(force @ self.normal)
            if pressure <= 0.0:
                continue
            count += 1
            total += force
            normal_sum += pressure
            moment_x += pressure * contact.pos[0]
            if float((contact.pos - toe) @ self.tangent) < self.heel_half:
                heel += pressure
        cop = moment_x / normal_sum if normal_sum > 0.0 else np.nan
        return total[[0, 2]], cop, heel, count


def _time_grid(result: PlanResult, settings: SimulationSettings) -> np.ndarray:
    start = float(result.trajectory.t[0]) - settings.settle_time
    stop = float(result.trajectory.t[-1]) + settings.max_flight_time
    count = int(np.ceil((stop - start) / settings.timestep)) + 1
    return start + settings.timestep * np.arange(count)


def run_simulation(result: PlanResult, settings: SimulationSettings) -> RawRun:
    """Simulate ``result`` with ``settings``; return every step (see :class:`RawRun`)."""
    mujoco = import_mujoco()
    problem = result.problem
    friction = settings.friction if settings.friction is not None else problem.friction_coefficient
    options = MjcfOptions(tilt=problem.tilt, friction=friction, base="planar",
                          timestep=settings.timestep, contact=settings.contact)
    leg = _Leg(mujoco, problem.robot, options)
    played = playback_view(result)
    plan = PlanReference.build(played, _time_grid(played, settings))
    flight = FlightReference.build(result, settings.flight)
    model, data, t = leg.model, leg.data, plan.t
    data.qpos[leg.qpos_joints] = plan.q[0]
    kp, kd = np.array(settings.kp), np.array(settings.kd)
    count = t.size
    values = {name: np.full((count, width), np.nan) for name, width in RECORDS}
    masses = model.body_mass[leg.bodies]
    planar_inertia = model.body_inertia[leg.bodies, 1]
    confirm = int(round(settings.flight_confirmation / settings.timestep))
    airborne, flown, flight_start = 0, False, None
    stopped_by, last = "max_flight_time", count
    for k in range(count):
        mujoco.mj_step1(model, data)
        mujoco.mj_subtreeVel(model, data)
        if flight_start is None and t[k] > plan.plan_end:
            flight_start = float(t[k])
        if flight_start is None:
            q_ref, qd_ref, feed_forward = plan.q[k], plan.qd[k], plan.tau[k]
        else:
            (q_ref, qd_ref), feed_forward = flight.at(t[k] - flight_start), 0.0
        q, qd = data.qpos[leg.qpos_joints], data.qvel[leg.qvel_joints]
        tau = np.clip(feed_forward + kp * (q_ref - q) + kd * (qd_ref - qd), -leg.limits, leg.limits)
        data.ctrl[:] = tau
        com = data.subtree_com[leg.foot].copy()
        offsets = data.xipos[leg.bodies] - com
        values["q"][k], values["qd"][k], values["q_ref"][k], values["tau"][k] = q, qd, q_ref, tau
        values["root"][k] = data.qpos[leg.qpos_root]
        values["com"][k] = com[[2, 0]]
        values["ankle"][k] = data.site_xpos[leg.ankle][[2, 0]]
        values["com_velocity"][k] = data.subtree_linvel[leg.foot][[2, 0]]
        values["momentum"][k] = data.subtree_angmom[leg.foot][1]
        values["inertia_com"][k] = float(planar_inertia.sum()
                                         + masses @ (offsets[:, 0]**2 + offsets[:, 2]**2))
        mujoco.mj_step2(model, data)
        force, cop, heel, contacts = leg.contact_wrench()
        values["ground_force"][k] = force[[1, 0]]
        values["cop_y"][k], values["heel_force"][k] = cop, heel
        values["contact_count"][k] = contacts
        if t[k] < 0.0:
            continue
        airborne = 0 if contacts else airborne + 1
        flown = flown or airborne >= confirm
        if flown and contacts:
            stopped_by, last = "touchdown", k + 1
            break
    values = {name: (array[:last, 0] if array.shape[1] == 1 else array[:last])
              for name, array in values.items()}
    return RawRun(t=t[:last], values=values, friction=friction, flight=flight,
                  flight_start=flight_start, stopped_by=stopped_by)


def simulate_result(result: PlanResult, settings: SimulationSettings | None = None,
                    robot: RobotSpec | None = None) -> SimulationReport:
    """Simulate a plan in MuJoCo and judge it (see the module docstring and
    :mod:`jumpopt.simreport`). ``robot``, when given, must be the robot the plan was made for
    (:class:`RobotError` otherwise). Returns plain data; ``report.write(folder)`` saves it."""
    settings = settings or SimulationSettings()
    if robot is not None:
        check_robot(result, robot)
    return build_report(result, run_simulation(result, settings), settings)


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


def simulate_folder(folder: str | Path, settings: SimulationSettings | None = None,
                    robot_file: str | Path | None = None) -> SimulationReport:
    """Read a result folder (checked by :func:`read_plan`) and simulate it."""
    return simulate_result(read_plan(folder, robot_file), settings)
