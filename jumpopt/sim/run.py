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

from dataclasses import dataclass

import numpy as np

from ..errors import MissingDependencyError
from ..export import BODIES, ROOT_JOINTS, MjcfOptions, mjcf_text
from ..result import PlanResult
from ..robot import JOINTS, RobotSpec
from .reference import FlightReference, PlanReference, playback_view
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
