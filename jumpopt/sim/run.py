"""One MuJoCo run of a plan: the exported leg on its plane, planned torques plus joint PD.

:func:`run_simulation` builds the MJCF of the plan's robot on the plan's tilt
(:mod:`jumpopt.export`, the foot free in the sagittal plane), places the leg at rest at the plan's
initial posture with the sole on the plane, lets the contact settle for ``settle_time`` while
holding that posture, then from t = 0 applies at every step

    τ = clip(τ_plan(t) + K_p·(q_ref(t) − q) + K_d·(q̇_ref(t) − q̇), ±τ_max),

with (q_ref, q̇_ref, τ_plan) the plan interpolated in time (cubic Hermite for q and q̇, linear for
τ; :class:`jumpopt.sim.reference.PlanReference`). The controller follows the plan's clock: after
the plan's last played sample the feed-forward is zero and the PD tracks a
:class:`jumpopt.sim.reference.FlightReference`. The run stops at touchdown. What is measured, and
the checks, are in :mod:`jumpopt.sim.evaluate`.

MuJoCo (the ``jumpopt[sim]`` extra) is imported only here, when a simulation runs; no MuJoCo object
leaves this module: the result is plain arrays and numbers (:class:`RawRun`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import MissingDependencyError, ProblemError
from ..export import BODIES, ROOT_JOINTS, MjcfOptions, mjcf_text
from ..result import PlanResult
from ..robot import JOINTS, RobotSpec
from .disturbance import DISTURBED_BODIES, Disturbance
from .reference import FlightReference, PlanReference
from .settings import SimulationSettings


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
    the CoM and ``inertia_com`` I' [kg·m²]. ``flight_start`` [s]: when the reference after the
    plan (:class:`FlightReference`) took over; ``stopped_by``: ``touchdown``, ``max_flight_time``,
    ``end_of_hold`` (a whole jump with its landing, held ``hold_time`` after the plan's end) or
    ``diverged`` (the state became non-finite or MuJoCo's accelerations blew up; the records end
    at the last finite step; ``warning`` holds MuJoCo's message). ``tilt`` [rad] is the true
    plane's tilt and ``friction`` its μ; ``landing`` is True when the plan's landing was played.
    """

    t: np.ndarray
    values: dict[str, np.ndarray]
    friction: float
    flight: FlightReference
    flight_start: float | None
    stopped_by: str
    tilt: float = 0.0
    landing: bool = False
    warning: str | None = None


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
        number of loaded contacts; valid after ``mj_step2`` for the state it started from.

        Each contact's force is its constraint force in the contact frame (elliptic cone, condim
        3: normal, then the two tangents, as ``mj_contactForce`` returns it), rotated to the world
        (the frame's rows are the normal and the tangents). Scalar code: at most four contacts."""
        data = self.data
        ncon = data.ncon
        if ncon == 0:
            return np.zeros(2), math.nan, 0.0, 0
        contacts, efc = data.contact, data.efc_force
        geom1, geom2 = contacts.geom1.tolist(), contacts.geom2.tolist()
        address, frames, positions = (contacts.efc_address.tolist(), contacts.frame.tolist(),
                                      contacts.pos.tolist())
        nx, nz, tx, tz = self.normal[0], self.normal[2], self.tangent[0], self.tangent[2]
        toe_x, toe_z = data.site_xpos[self.toe, 0], data.site_xpos[self.toe, 2]
        fx = fz = moment_x = normal_sum = heel = 0.0
        count = 0
        for i in range(ncon):
            a = address[i]
            if a < 0 or self.sole not in (geom1[i], geom2[i]):
                continue
            f0, f1, f2 = efc[a], efc[a + 1], efc[a + 2]
            r = frames[i]
            x = f0 * r[0] + f1 * r[3] + f2 * r[6]              # the force on geom2, world X
            z = f0 * r[2] + f1 * r[5] + f2 * r[8]              # world Z (the plane's normal has no Y)
            if geom1[i] == self.sole:
                x, z = -x, -z
            pressure = x * nx + z * nz
            if pressure <= 0.0:
                continue
            px, pz = positions[i][0], positions[i][2]
            count += 1
            fx, fz = fx + x, fz + z
            normal_sum += pressure
            moment_x += pressure * px
            if (px - toe_x) * tx + (pz - toe_z) * tz < self.heel_half:
                heel += pressure
        cop = moment_x / normal_sum if normal_sum > 0.0 else math.nan
        return np.array([fx, fz]), cop, heel, count


def has_landing(result: PlanResult) -> bool:
    """True for a whole jump whose trajectory carries its landing (played, then held)."""
    return "landing" in (result.trajectory.phase or ())


def check_simulable(result: PlanResult) -> None:
    """Raise :class:`ProblemError` for a plan the exported ground cannot carry: a flight onto a
    plane offset from the take-off plane (the MJCF ground is one plane)."""
    problem = result.problem
    height = problem.flight.landing_height
    if "flight" in (result.trajectory.phase or ()) and height != 0.0:
        raise ProblemError(
            f"flight.landing_height: the plan lands on a plane {height:g} m along the normal from "
            "its take-off plane, but the simulated ground is one plane; simulate plans that land "
            "where they take off (flight.landing_height: 0)")


def _time_grid(result: PlanResult, settings: SimulationSettings) -> np.ndarray:
    start = float(result.trajectory.t[0]) - settings.settle_time
    after = settings.hold_time if has_landing(result) else settings.max_flight_time
    stop = float(result.trajectory.t[-1]) + after
    count = int(np.ceil((stop - start) / settings.timestep)) + 1
    return start + settings.timestep * np.arange(count)


def _disturb(leg: _Leg, disturbance: Disturbance) -> None:
    """Edit the compiled model's masses, inertias and CoMs as ``disturbance`` says."""
    model, mujoco = leg.model, leg.mujoco
    for name, scale, shift in zip(DISTURBED_BODIES, disturbance.mass_scale, disturbance.com_shift,
                                  strict=True):
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        model.body_mass[body] *= scale
        model.body_inertia[body] *= scale
        axis = 0 if name == "foot" else 2          # the sole along local X, links along local Z
        model.body_ipos[body, axis] += shift
    mujoco.mj_setConst(model, leg.data)


def _warnings(mujoco) -> tuple[int, ...]:
    """MuJoCo's warnings of a blown-up state: non-finite or huge positions, velocities or
    accelerations (MuJoCo then resets the state to the model's reference)."""
    kinds = mujoco.mjtWarning
    return tuple(int(k) for k in (kinds.mjWARN_BADQPOS, kinds.mjWARN_BADQVEL, kinds.mjWARN_BADQACC))


def _diverged(data, warnings: tuple[int, ...]) -> bool:
    """True once MuJoCo has raised one of ``warnings`` (:func:`_warnings`) in this run."""
    return any(data.warning[k].number for k in warnings)


def _block(addresses: list[int]) -> slice:
    """The slice of consecutive ``addresses`` (the exported model's joints are declared in order)."""
    if addresses != list(range(addresses[0], addresses[0] + len(addresses))):
        raise RuntimeError(f"the exported model's joint addresses {addresses} are not consecutive")
    return slice(addresses[0], addresses[0] + len(addresses))


def data_com(values: dict[str, np.ndarray], last: int) -> np.ndarray:
    """The recorded whole-body CoM of the first ``last`` steps in MuJoCo's world axes (n, 1, 3)."""
    com = values["com"][:last]
    return np.stack([com[:, 1], np.zeros(last), com[:, 0]], axis=1)[:, None, :]


def run_simulation(result: PlanResult, settings: SimulationSettings,
                   disturbance: Disturbance | None = None) -> RawRun:
    """Simulate ``result`` with ``settings`` (and ``disturbance``, default none); return every step
    (see :class:`RawRun`). Raises :class:`ProblemError` for a plan :func:`check_simulable` refuses.

    MuJoCo's warnings are caught for the run (by default MuJoCo prints them and appends them to a
    ``MUJOCO_LOG.TXT`` in the working directory, a file nobody asked for); the last one is kept in
    the record."""
    check_simulable(result)
    mujoco = import_mujoco()
    messages: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(messages.append)
    try:
        raw = _run(mujoco, result, settings, disturbance)
    finally:
        mujoco.set_mju_user_warning(previous)
    return replace(raw, warning=messages[-1]) if messages else raw


def _run(mujoco, result: PlanResult, settings: SimulationSettings,
         disturbance: Disturbance | None) -> RawRun:
    disturbance = disturbance or Disturbance()
    problem = result.problem
    friction = settings.friction if settings.friction is not None else problem.friction_coefficient
    tilt = problem.tilt + disturbance.tilt_error
    options = MjcfOptions(tilt=tilt, friction=friction, base="planar",
                          timestep=settings.timestep, contact=settings.contact)
    leg = _Leg(mujoco, problem.robot, options)
    if not disturbance.is_nominal:
        _disturb(leg, disturbance)
    landing = has_landing(result)
    plan = PlanReference.build(result, _time_grid(result, settings))
    flight = FlightReference.build(result, settings.flight)
    model, data, t = leg.model, leg.data, plan.t
    data.qpos[leg.qpos_joints] = plan.q[0] + np.asarray(disturbance.posture_error)
    kp, kd = np.array(settings.kp), np.array(settings.kd)
    count = t.size
    values = {name: np.full((count, width), np.nan) for name, width in RECORDS}
    masses = model.body_mass[leg.bodies]
    planar_inertia = model.body_inertia[leg.bodies, 1]
    confirm = int(round(settings.flight_confirmation / settings.timestep))
    lag = int(round(disturbance.delay / settings.timestep))
    commands = np.zeros((lag + 1, 3))              # ring buffer of the delayed commands
    noise = (np.random.default_rng(disturbance.seed).normal(0.0, disturbance.torque_noise, (count, 3))
             if disturbance.torque_noise > 0.0 else np.zeros((count, 3)))
    warnings = _warnings(mujoco)
    airborne, flown, flight_start = 0, False, None
    stopped_by, last = ("end_of_hold" if landing else "max_flight_time"), count
    joints, rates, roots = (_block(leg.qpos_joints), _block(leg.qvel_joints),
                            _block(leg.qpos_root))
    body_com = np.full((count, len(leg.bodies), 3), np.nan)      # each body's CoM (world)
    upper, lower = -leg.limits, leg.limits
    for k in range(count):
        mujoco.mj_step1(model, data)
        mujoco.mj_subtreeVel(model, data)
        if flight_start is None and t[k] > plan.plan_end:
            flight_start = float(t[k])
        if flight_start is None:
            q_ref, qd_ref, feed_forward = plan.q[k], plan.qd[k], plan.tau[k]
        else:
            (q_ref, qd_ref), feed_forward = flight.at(t[k] - flight_start), flight.feed_forward
        q, qd = data.qpos[joints], data.qvel[rates]
        command = feed_forward + kp * (q_ref - q) + kd * (qd_ref - qd)
        if lag:
            commands[k % (lag + 1)] = command
            command = commands[(k + 1) % (lag + 1)] if k >= lag else commands[0]
        tau = np.minimum(np.maximum(command + noise[k], upper), lower)
        data.ctrl[:] = tau
        values["q"][k], values["qd"][k], values["q_ref"][k], values["tau"][k] = q, qd, q_ref, tau
        values["root"][k] = data.qpos[roots]
        com = data.subtree_com[leg.foot]
        values["com"][k] = com[2], com[0]
        ankle = data.site_xpos[leg.ankle]
        values["ankle"][k] = ankle[2], ankle[0]
        velocity = data.subtree_linvel[leg.foot]
        values["com_velocity"][k] = velocity[2], velocity[0]
        values["momentum"][k] = data.subtree_angmom[leg.foot][1]
        body_com[k] = data.xipos[leg.bodies]
        mujoco.mj_step2(model, data)
        if _diverged(data, warnings):
            stopped_by, last = "diverged", k
            break
        force, cop, heel, contacts = leg.contact_wrench()
        values["ground_force"][k] = force[[1, 0]]
        values["cop_y"][k], values["heel_force"][k] = cop, heel
        values["contact_count"][k] = contacts
        if t[k] < 0.0:
            continue
        airborne = 0 if contacts else airborne + 1
        flown = flown or airborne >= confirm
        if flown and contacts and not landing:
            stopped_by, last = "touchdown", k + 1
            break
    offsets = body_com[:last] - data_com(values, last)                       # (n, bodies, 3)
    values["inertia_com"][:last, 0] = (planar_inertia.sum()
                                       + (offsets[..., 0]**2 + offsets[..., 2]**2) @ masses)
    values = {name: (array[:last, 0] if array.shape[1] == 1 else array[:last])
              for name, array in values.items()}
    return RawRun(t=t[:last], values=values, friction=friction, flight=flight,
                  flight_start=flight_start, stopped_by=stopped_by, tilt=tilt, landing=landing)
