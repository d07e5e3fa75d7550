"""The robot: its description (a validated robot file) and its symbolic kinematics and dynamics.

This module is the one place that owns the leg's geometry and dynamics. Both planners, the metric
code and the exporters use the CasADi functions of :class:`LegModel`; nothing else writes a
kinematic or dynamic equation.

Conventions (docs/model.md; Miyadaira et al. 2018, Fig. 1):

* planar, sagittal; frame S0 at the **toe tip**; **x vertical (up), y horizontal**; gravity −g·e_x;
* a serial chain of five links: the foot (sole part, link 1, and upright part, link 2, both fixed
  while the foot is on the ground) then shank, thigh and trunk, driven by the ankle (θ3), knee (θ4)
  and hip (θ5) joints;
* a link with absolute angle a points along (x, y) = (cos a, sin a); absolute angles are cumulative
  sums of joint angles; the sole lies at θ1 = −φ − π/2 on a plane tilted by φ (for φ > 0 the heel is
  lower than the toe) and the upright part at θ2 = π/2 relative to it;
* angular quantities (ω, L, moments) are about +z = x × y.

All quantities are SI: m, kg, kg·m², s, rad, N, N·m.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import casadi as ca
import numpy as np
from pydantic import Field, field_validator, model_validator

from .columns import Columns
from .errors import RobotError
from .plane import normal as plane_normal
from .plane import normal_tangential, sole_angle
from .solvercache import functions as cached_functions
from .validation import Angle, StrictModel, load_yaml_mapping, validate

#: Joint names of the three actuated joints, in chain order (paper: θ3, θ4, θ5).
JOINTS = ("ankle", "knee", "hip")
#: Options of every SX function of the model and of the NLP's point functions: each common
#: subexpression evaluated once (CasADi's ``cse``). The recursive Newton–Euler equations repeat
#: products of one link's terms in several others; folding them halves the stance point function
#: (467 to 252 instructions) and its Jacobian (2070 to 1081). The values are the same bit for bit
#: (an expression folded is an expression computed once); derivatives generated on the folded
#: graph agree with the unfolded ones to rounding.
SX_OPTIONS = {"cse": True}
#: Directory of the robot files that ship with jumpopt (``robot: NAME`` resolves here).
BUILTIN_ROBOTS = Path(__file__).parent / "data" / "robots"
#: A length above this (m) is taken as a unit mistake (millimetres given as metres).
_MAX_PLAUSIBLE_LENGTH = 5.0

PositiveFloat = Annotated[float, Field(gt=0)]
#: Plausibility ranges of a robot's physical values (SI): far wider than any leg, narrow enough
#: that no product or square of them overflows or underflows on the way to the solver.
Length = Annotated[float, Field(ge=1e-4)]
Mass = Annotated[float, Field(ge=1e-6, le=1e4)]
Inertia = Annotated[float, Field(ge=0, le=1e3)]
Speed = Annotated[float, Field(gt=0, le=1e4)]            # rad/s
Torque = Annotated[float, Field(gt=0, le=1e5)]           # N·m
Gravity = Annotated[float, Field(ge=0.1, le=100.0)]      # m/s² (the Moon 1.6, Jupiter 25)


# --------------------------------------------------------------------------------------------
# The robot file
# --------------------------------------------------------------------------------------------
class LinkSpec(StrictModel):
    """One rigid link: length l, CoM distance lc from its proximal joint, mass m, inertia I_z."""

    length: Length
    com: Annotated[float, Field(ge=0)]
    mass: Mass
    inertia: Inertia

    @field_validator("length", "com")
    @classmethod
    def _plausible_length(cls, value: float) -> float:
        if value > _MAX_PLAUSIBLE_LENGTH:
            raise ValueError(f"{value} m is implausibly long for a leg link: lengths are in metres "
                             "(did you give millimetres?)")
        return value

    @model_validator(mode="after")
    def _com_on_link(self) -> LinkSpec:
        if self.com > self.length:
            raise ValueError(f"com = {self.com} m lies beyond the link's length {self.length} m")
        return self


class ActuatorSpec(StrictModel):
    """A joint's motor as seen at the joint: |τ| ≤ stall_torque·(1 − |q̇|/no_load_speed)."""

    stall_torque: Torque              # N·m at the joint
    no_load_speed: Speed              # rad/s at the joint


class JointLimits(StrictModel):
    """Limits of one joint: position interval [rad], speed bound [rad/s], torque bound [N·m]."""

    position: tuple[Angle, Angle]
    velocity: Speed
    torque: Torque

    @model_validator(mode="after")
    def _ordered(self) -> JointLimits:
        lower, upper = self.position
        if not lower < upper:
            raise ValueError(f"position limits must satisfy lower < upper, got [{lower}, {upper}]")
        return self


class ActuatedLinkSpec(LinkSpec):
    """A link driven by the joint at its proximal end."""

    name: str
    joint: str
    limits: JointLimits
    actuator: ActuatorSpec | None = None


class FootSpec(StrictModel):
    """The two-piece foot: sole length (toe to heel), the sole part and the upright part."""

    length: Length
    sole: LinkSpec
    upright: LinkSpec


class RobotSpec(StrictModel):
    """A robot file (see ``problems/robots/miyadaira2018.yaml``): Table I of the paper as data."""

    name: str
    source: str = ""
    gravity: Gravity = 9.81
    foot: FootSpec
    links: tuple[ActuatedLinkSpec, ActuatedLinkSpec, ActuatedLinkSpec]

    @field_validator("links", mode="before")
    @classmethod
    def _three_links(cls, value: object) -> object:
        if isinstance(value, list | tuple) and len(value) != 3:
            raise ValueError(f"jumpopt models a three-joint leg (ankle, knee, hip): expected 3 "
                             f"actuated links, got {len(value)}")
        return value

    @model_validator(mode="after")
    def _joint_names(self) -> RobotSpec:
        names = tuple(link.joint for link in self.links)
        if names != JOINTS:
            raise ValueError(f"the actuated links' joints must be {list(JOINTS)} in chain order, "
                             f"got {list(names)}")
        return self

    @property
    def total_mass(self) -> float:
        """M = Σ m_j over all five links, foot included (eq. 1) [kg]."""
        return self.foot.sole.mass + self.foot.upright.mass + sum(k.mass for k in self.links)

    def fingerprint(self) -> str:
        """A short hash of the physical content, to tell whether a saved plan matches this robot."""
        payload = json.dumps(self.model_dump(mode="json"), sort_keys=True)
        return hashlib.sha256(payload.encode()).hexdigest()[:16]

    def dynamics_fingerprint(self) -> str:
        """A short hash of what the robot's dynamics depend on: everything but the joints' limits
        and actuators (which are bounds and parameters of an NLP, not part of its functions)."""
        robot = self.model_dump(mode="json")
        for link in robot["links"]:
            link.pop("limits")
            link.pop("actuator")
        return hashlib.sha256(json.dumps(robot, sort_keys=True).encode()).hexdigest()[:16]


def resolve_robot_path(reference: str, relative_to: Path | None = None) -> Path:
    """Turn a ``robot:`` entry into a file path.

    A bare name without a suffix or separator (``miyadaira2018``) names a built-in robot file;
    anything else is a path, relative to ``relative_to`` (the problem file's folder) when not absolute.
    """
    suffixed = reference.lower().endswith((".yaml", ".yml", ".urdf"))
    if "/" not in reference and "\\" not in reference and not suffixed:
        path = BUILTIN_ROBOTS / f"{reference}.yaml"
        if not path.is_file():
            known = sorted(p.stem for p in BUILTIN_ROBOTS.glob("*.yaml"))
            raise RobotError(f"robot: no built-in robot named {reference!r}; built-in robots are "
                             f"{known}, or give a path to a robot file")
        return path
    path = Path(reference)
    if not path.is_absolute() and relative_to is not None:
        path = relative_to / path
    return path


def load_robot(reference: str | Path, relative_to: Path | None = None) -> RobotSpec:
    """Load and validate a robot file (a path, or the name of a built-in robot)."""
    path = resolve_robot_path(str(reference), relative_to)
    data = load_yaml_mapping(path, "robot")
    try:
        return validate(RobotSpec, data, str(path))
    except RobotError:
        raise
    except ValueError as exc:
        raise RobotError(str(exc)) from None


# --------------------------------------------------------------------------------------------
# Symbolic kinematics (shared by the fixed-base and the floating-base models)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Chain:
    """Symbolic positions of a five-link chain: joints (2×6: toe, sole end, ankle, knee, hip, head),
    link CoMs (2×5) and absolute link angles (5)."""

    joints: ca.SX
    coms: ca.SX
    angles: ca.SX


def sx_function(name: str, inputs: list[ca.SX], outputs: list[ca.SX], in_names: list[str],
                out_names: list[str]) -> ca.Function:
    """An SX function of the model's kind (:data:`SX_OPTIONS`)."""
    return ca.Function(name, inputs, outputs, in_names, out_names, SX_OPTIONS)


def _link_list(spec: RobotSpec) -> list[LinkSpec]:
    return [spec.foot.sole, spec.foot.upright, *spec.links]


def _chain(spec: RobotSpec, base_xy: ca.SX, base_angle: ca.SX, q: ca.SX) -> _Chain:
    """Forward kinematics from the toe at ``base_xy`` with the sole at absolute angle ``base_angle``."""
    relative = [base_angle, ca.SX(math.pi / 2), q[0], q[1], q[2]]
    angle = ca.SX(0)
    point = base_xy
    joints, coms, angles = [point], [], []
    for link, rel in zip(_link_list(spec), relative, strict=True):
        angle = angle + rel
        axis = ca.vertcat(ca.cos(angle), ca.sin(angle))
        coms.append(point + link.com * axis)
        point = point + link.length * axis
        joints.append(point)
        angles.append(angle)
    return _Chain(ca.horzcat(*joints), ca.horzcat(*coms), ca.vertcat(*angles))


def _cross(a: ca.SX, b: ca.SX) -> ca.SX:
    """z-component of the planar cross product a × b with (x, y) components."""
    return a[0] * b[1] - a[1] * b[0]


@dataclass(frozen=True)
class _NewtonEuler:
    """Outputs of the recursive Newton–Euler pass on the fixed-base chain."""

    tau: ca.SX                  # joint torques (3)
    force: ca.SX                # ground force on the robot, S0 (2)
    moment: ca.SX               # ground moment about the toe
    com_acceleration: ca.SX     # whole-body CoM acceleration (2)


def _perp(u: ca.SX) -> ca.SX:
    """u turned by +90° (the derivative of (cos a, sin a) with respect to a)."""
    return ca.vertcat(-u[1], u[0])


def _newton_euler(spec: RobotSpec, base: ca.SX, base_rate: ca.SX, base_accel: ca.SX, q: ca.SX,
                  qd: ca.SX, qdd: ca.SX) -> _NewtonEuler:
    """Planar recursive Newton–Euler pass from the toe.

    ``base`` = (x0, y0, θ1): the toe's position and the sole's absolute angle, with their rates
    and accelerations (all zero, θ1 = −φ − π/2, for the foot fixed on the plane). Gravity enters as
    an upward acceleration g·e_x of the base, so each link's inertial force m·(a + g·e_x) includes
    its weight. The backward pass accumulates, about each joint, the moment needed to drive the
    links beyond it: at the actuated joints this is τ; at the toe, the force and the moment that
    must act on the foot (the ground reaction in stance; the generalized forces of the base
    coordinates, zero in flight).
    """
    links = _link_list(spec)
    relative = [base[2], ca.SX(math.pi / 2), q[0], q[1], q[2]]
    rates = [base_rate[2], ca.SX(0), qd[0], qd[1], qd[2]]
    accelerations = [base_accel[2], ca.SX(0), qdd[0], qdd[1], qdd[2]]
    angle, omega, alpha = ca.SX(0), ca.SX(0), ca.SX(0)
    origin = base[:2]
    origin_acc = base_accel[:2] + ca.vertcat(spec.gravity, 0)
    frames = []
    for link, rel, rate, acc in zip(links, relative, rates, accelerations, strict=True):
        angle, omega, alpha = angle + rel, omega + rate, alpha + acc
        axis = ca.vertcat(ca.cos(angle), ca.sin(angle))
        normal = _perp(axis)
        com_acc = origin_acc + link.com * (alpha * normal - omega**2 * axis)
        frames.append((origin, origin + link.com * axis, com_acc, alpha))
        origin = origin + link.length * axis
        origin_acc = origin_acc + link.length * (alpha * normal - omega**2 * axis)
    force, moment, distal_origin = ca.SX.zeros(2), ca.SX(0), origin
    torques = []
    for link, (joint, com, com_acc, alpha) in zip(reversed(links), reversed(frames), strict=True):
        inertial = link.mass * com_acc
        moment = (link.inertia * alpha + _cross(com - joint, inertial)
                  + _cross(distal_origin - joint, force) + moment)
        force = force + inertial
        torques.append(moment)
        distal_origin = joint
    total = spec.total_mass
    return _NewtonEuler(tau=ca.vertcat(*reversed(torques[:3])), force=force, moment=moment,
                        com_acceleration=force / total - ca.vertcat(spec.gravity, 0))


@dataclass(frozen=True)
class _Mechanics:
    """Energy, CoM and momentum of a chain in generalized coordinates Q (velocities dQ)."""

    kinetic: ca.SX
    potential: ca.SX
    com: ca.SX
    com_velocity: ca.SX
    momentum: ca.SX           # about the whole-body CoM (eq. 6)
    inertia_com: ca.SX        # whole-body inertia about the CoM, I' = Σ(I_j + m_j|r_j|²)


def _mechanics(spec: RobotSpec, chain: _Chain, Q: ca.SX, dQ: ca.SX) -> _Mechanics:
    links = _link_list(spec)
    masses = [link.mass for link in links]
    com = sum((m * chain.coms[:, j] for j, m in enumerate(masses)), ca.SX.zeros(2)) / sum(masses)
    com_velocity = ca.jtimes(com, Q, dQ)
    kinetic, potential, momentum, inertia_com = ca.SX(0), ca.SX(0), ca.SX(0), ca.SX(0)
    for j, link in enumerate(links):
        position = chain.coms[:, j]
        velocity = ca.jtimes(position, Q, dQ)
        omega = ca.jtimes(chain.angles[j], Q, dQ)
        offset = position - com
        kinetic += 0.5 * link.mass * ca.dot(velocity, velocity) + 0.5 * link.inertia * omega**2
        potential += link.mass * spec.gravity * position[0]
        momentum += link.mass * _cross(offset, velocity - com_velocity) + link.inertia * omega
        inertia_com += link.inertia + link.mass * ca.dot(offset, offset)
    return _Mechanics(kinetic=kinetic, potential=potential, com=com, com_velocity=com_velocity,
                      momentum=momentum, inertia_com=inertia_com)


def _christoffel(mass_matrix: ca.SX, Q: ca.SX, dQ: ca.SX) -> ca.SX:
    """C(Q, dQ) from the Christoffel symbols ½(∂H_ij/∂q_k + ∂H_ik/∂q_j − ∂H_jk/∂q_i)·q̇_k."""
    n = Q.shape[0]
    dH = [ca.jacobian(mass_matrix[:, k], Q) for k in range(n)]   # dH[k][i, l] = ∂H_ik/∂Q_l
    coriolis = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(n):
            coriolis[i, j] = sum(0.5 * (dH[j][i, k] + dH[k][i, j] - dH[k][j, i]) * dQ[k]
                                 for k in range(n))
    return coriolis


# --------------------------------------------------------------------------------------------
# The model
# --------------------------------------------------------------------------------------------
#: Names and sizes of the outputs of :meth:`LegModel.evaluate`, in order.
EVALUATION_OUTPUTS: tuple[tuple[str, int], ...] = (
    ("tau", 3), ("com", 2), ("com_velocity", 2), ("com_acceleration", 2),
    ("momentum", 1), ("inertia_com", 1), ("ground_force", 2), ("ground_moment", 1),
    ("grf_normal", 1), ("grf_tangential", 1), ("zmp_y", 1), ("ankle", 2),
    ("kinetic_energy", 1), ("potential_energy", 1),
)


class LegModel:
    """Symbolic kinematics and dynamics of the leg on a plane tilted by φ, as CasADi Functions.

    The functions are built once, with the tilt ``phi`` as a symbolic input, and shared by every
    planner. Inputs: ``q``, ``qd``, ``qdd`` (3×1: ankle θ3, knee θ4, hip θ5, rad, rad/s, rad/s²),
    ``tau`` (3×1, N·m), ``phi`` (rad). All positions are in S0 (toe at the origin, x up).

    Fixed-base functions (foot on the ground):

    * ``joint_positions(q, phi)`` → 2×6 (toe, sole end, ankle, knee, hip, trunk tip);
      ``link_coms(q, phi)`` → 2×5; ``link_angles(q, phi)`` → 5×1 absolute angles;
    * ``com(q, phi)`` → 2×1, ``com_jacobian(q, phi)`` → 2×3,
      ``com_velocity(q, qd, phi)``, ``com_acceleration(q, qd, qdd, phi)`` → 2×1;
    * ``mass_matrix(q, phi)`` → H 3×3, ``coriolis_matrix(q, qd, phi)`` → C 3×3 (Christoffel),
      ``coriolis(q, qd, phi)`` → C·q̇ 3×1, ``gravity(q, phi)`` → G 3×1 (eq. 7);
    * ``inverse_dynamics(q, qd, qdd, phi)`` → τ 3×1; ``forward_dynamics(q, qd, tau, phi)`` → q̈ 3×1;
    * ``momentum(q, qd, phi)`` → L about the whole-body CoM (eq. 6), kg·m²/s;
      ``inertia_com(q, phi)`` → I' about the CoM, kg·m²;
    * ``ground_wrench(q, qd, qdd, phi)`` → (F 2×1 in S0, moment about the toe) exerted by the ground;
      ``ground_reaction(q, qd, qdd, phi)`` → (normal N, tangential F_t) on the tilted plane, F_t
      positive up the slope from heel to toe, along (sin φ, cos φ);
      ``zmp_y(q, qd, qdd, phi)`` → horizontal coordinate of the centre of pressure on the sole
      (equals eq. 24 whenever the ground force is vertical, as in the paper's plans);
    * ``energy(q, qd, phi)`` → (kinetic, potential), J.

    :meth:`evaluate` evaluates all of the above for many samples in one call.
    """

    def __init__(self, spec: RobotSpec):
        self.spec = spec
        self.total_mass = spec.total_mass
        self.gravity = spec.gravity
        self.foot_length = spec.foot.length
        functions = cached_functions(f"fixed-base leg {spec.dynamics_fingerprint()}",
                                     FIXED_BASE_FUNCTIONS, lambda: _fixed_base_functions(spec))
        for name, function in functions.items():
            setattr(self, name, function)

    @functools.cached_property
    def floating(self) -> FloatingBase:
        """The free-floating chain (flight): see :class:`FloatingBase`. Built on first use."""
        return FloatingBase(self.spec)

    # -- numeric helpers ---------------------------------------------------------------------
    @functools.cached_property
    def _columns(self) -> Columns:
        return Columns(self._evaluate)

    def evaluate(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                 phi: float) -> dict[str, np.ndarray]:
        """Evaluate every fixed-base quantity at ``n`` samples in one call.

        ``q``, ``qd``, ``qdd``: arrays of shape (n, 3). Returns a dict of arrays, each of shape
        (n,) or (n, k), keyed by the names of :data:`EVALUATION_OUTPUTS`.
        """
        q, qd, qdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd))
        out = self._columns(q.T, qd.T, qdd.T, phi)[0].T
        result, row = {}, 0
        for name, size in EVALUATION_OUTPUTS:
            block = out[:, row:row + size]
            result[name] = block[:, 0] if size == 1 else block
            row += size
        return result

    def support_interval(self, phi: float) -> tuple[float, float]:
        """Horizontal extent of the sole, (y_heel, y_toe) = (−l_foot·|cos φ|, 0) (eq. 25) [m]."""
        return -self.foot_length * abs(math.cos(phi)), 0.0


#: The functions of :class:`LegModel`, by attribute name (``_evaluate`` stacks
#: :data:`EVALUATION_OUTPUTS`).
FIXED_BASE_FUNCTIONS = (
    "joint_positions", "link_coms", "link_angles", "com", "com_jacobian", "com_velocity",
    "com_acceleration", "mass_matrix", "coriolis_matrix", "coriolis", "gravity_torque",
    "inverse_dynamics", "forward_dynamics", "momentum", "inertia_com", "ground_wrench",
    "ground_reaction", "zmp_y", "energy", "_evaluate")


def _fixed_base_functions(spec: RobotSpec) -> dict[str, ca.Function]:
    """Build the functions of :data:`FIXED_BASE_FUNCTIONS` (symbolic Newton–Euler passes: about
    0.1 s, ten times what loading them from the cache costs)."""
    q, qd, qdd = ca.SX.sym("q", 3), ca.SX.sym("qd", 3), ca.SX.sym("qdd", 3)
    tau, phi = ca.SX.sym("tau", 3), ca.SX.sym("phi")
    chain = _chain(spec, ca.SX.zeros(2), sole_angle(phi), q)
    mech = _mechanics(spec, chain, q, qd)
    foot, still = ca.vertcat(0, 0, sole_angle(phi)), ca.SX.zeros(3)
    dynamics = _newton_euler(spec, foot, still, still, q, qd, qdd)
    torque, force, moment = dynamics.tau, dynamics.force, dynamics.moment
    mass_matrix = ca.jacobian(torque, qdd)            # τ is linear in q̈: exactly H(q)
    at_rest = _newton_euler(spec, foot, still, still, q, still, still)
    unaccelerated = _newton_euler(spec, foot, still, still, q, qd, still)
    bias = unaccelerated.tau - at_rest.tau            # C(q, q̇)·q̇
    gravity_torque = at_rest.tau                      # G(q)
    normal, tangential = normal_tangential(force[0], force[1], phi)
    zmp_y = -moment * ca.cos(phi) / normal

    fn = sx_function                     # a short name for the table below

    out: dict[str, ca.Function] = {}
    q_phi, q_qd_phi = [q, phi], [q, qd, phi]
    full = [q, qd, qdd, phi]
    out["joint_positions"] = fn("joint_positions", q_phi, [chain.joints], ["q", "phi"], ["p"])
    out["link_coms"] = fn("link_coms", q_phi, [chain.coms], ["q", "phi"], ["c"])
    out["link_angles"] = fn("link_angles", q_phi, [chain.angles], ["q", "phi"], ["a"])
    out["com"] = fn("com", q_phi, [mech.com], ["q", "phi"], ["com"])
    out["com_jacobian"] = fn("com_jacobian", q_phi, [ca.jacobian(mech.com, q)],
                             ["q", "phi"], ["J"])
    out["com_velocity"] = fn("com_velocity", q_qd_phi, [mech.com_velocity],
                             ["q", "qd", "phi"], ["v"])
    out["com_acceleration"] = fn("com_acceleration", full, [dynamics.com_acceleration],
                                 ["q", "qd", "qdd", "phi"], ["a"])
    out["mass_matrix"] = fn("mass_matrix", q_phi, [mass_matrix], ["q", "phi"], ["H"])
    out["coriolis_matrix"] = fn("coriolis_matrix", q_qd_phi,
                                [_christoffel(mass_matrix, q, qd)], ["q", "qd", "phi"], ["C"])
    out["coriolis"] = fn("coriolis", q_qd_phi, [bias], ["q", "qd", "phi"], ["Cqd"])
    out["gravity_torque"] = fn("gravity", q_phi, [gravity_torque], ["q", "phi"], ["G"])
    out["inverse_dynamics"] = fn("inverse_dynamics", full, [torque],
                                 ["q", "qd", "qdd", "phi"], ["tau"])
    out["forward_dynamics"] = fn(
        "forward_dynamics", [q, qd, tau, phi],
        [ca.solve(mass_matrix, tau - unaccelerated.tau)],
        ["q", "qd", "tau", "phi"], ["qdd"])
    out["momentum"] = fn("momentum", q_qd_phi, [mech.momentum], ["q", "qd", "phi"], ["L"])
    out["inertia_com"] = fn("inertia_com", q_phi, [mech.inertia_com], ["q", "phi"], ["I"])
    out["ground_wrench"] = fn("ground_wrench", full, [force, moment],
                              ["q", "qd", "qdd", "phi"], ["force", "moment"])
    out["ground_reaction"] = fn("ground_reaction", full, [normal, tangential],
                                ["q", "qd", "qdd", "phi"], ["normal", "tangential"])
    out["zmp_y"] = fn("zmp_y", full, [zmp_y], ["q", "qd", "qdd", "phi"], ["zmp_y"])
    out["energy"] = fn("energy", q_qd_phi, [mech.kinetic, mech.potential],
                       ["q", "qd", "phi"], ["kinetic", "potential"])
    values = {
        "tau": torque, "com": mech.com, "com_velocity": mech.com_velocity,
        "com_acceleration": dynamics.com_acceleration, "momentum": mech.momentum,
        "inertia_com": mech.inertia_com, "ground_force": force, "ground_moment": moment,
        "grf_normal": normal, "grf_tangential": tangential, "zmp_y": zmp_y,
        "ankle": chain.joints[:, 2], "kinetic_energy": mech.kinetic,
        "potential_energy": mech.potential,
    }
    stacked = ca.vertcat(*[values[name] for name, _ in EVALUATION_OUTPUTS])
    out["_evaluate"] = fn("evaluate", full, [stacked], ["q", "qd", "qdd", "phi"], ["out"])
    return out


class FloatingBase:
    """The leg as a free-floating planar chain, for the flight phase.

    Generalized coordinates Q = (x0, y0, θ1, θ3, θ4, θ5): the toe's position in S0 of the take-off
    foot (x up) and the sole's absolute angle, then the joint angles; velocities dQ, accelerations
    ddQ (6×1 each); τ (3×1) acts on the joints only. The same kinematics and Newton–Euler pass as
    the fixed-base model, with the base free:

    * ``inverse_dynamics(Q, dQ, ddQ)`` → generalized forces (6): the force (2) and moment about the
      toe (1) that would have to act on the foot, then the joint torques; in flight the first
      three are zero;
    * ``mass_matrix(Q)`` (6×6), ``bias(Q, dQ)`` (6, Coriolis and gravity),
      ``forward_dynamics(Q, dQ, tau)`` → ddQ in free flight;
    * ``com(Q)``, ``com_velocity(Q, dQ)``, ``momentum(Q, dQ)`` (about the CoM), ``energy(Q, dQ)``
      → (kinetic, potential);
    * ``joint_positions(Q)`` → 2×6 as the fixed-base function; ``sole(Q)`` → toe and heel (2×2);
      ``plane_heights(Q, phi)`` → heights (2) of toe and heel above the plane through the origin
      of S0 tilted by φ (measured along its normal (cos φ, −sin φ)).
    """

    def __init__(self, spec: RobotSpec):
        functions = cached_functions(f"floating leg {spec.dynamics_fingerprint()}",
                                     FLOATING_FUNCTIONS, lambda: _floating_functions(spec))
        for name, function in functions.items():
            setattr(self, name, function)

    @functools.cached_property
    def _columns(self) -> Columns:
        Q, dQ, ddQ = ca.SX.sym("Q", 6), ca.SX.sym("dQ", 6), ca.SX.sym("ddQ", 6)
        return Columns(sx_function(
            "floating_evaluate", [Q, dQ, ddQ],
            [self.inverse_dynamics(Q, dQ, ddQ), self.com(Q), self.com_velocity(Q, dQ),
             self.momentum(Q, dQ)], ["Q", "dQ", "ddQ"], list(FLOATING_EVALUATION_OUTPUTS)))

    def evaluate(self, Q: np.ndarray, dQ: np.ndarray,
                 ddQ: np.ndarray) -> dict[str, np.ndarray]:
        """:data:`FLOATING_EVALUATION_OUTPUTS` at ``n`` samples in one call: ``Q``, ``dQ``,
        ``ddQ`` (n, 6) → ``forces`` (n, 6), ``com`` (n, 2), ``com_velocity`` (n, 2), ``momentum``
        (n,); the values of the functions' own maps bit for bit (:mod:`jumpopt.columns`; at the
        2001 instants of a dense flight 2 ms instead of their maps' 40 ms)."""
        Q, dQ, ddQ = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (Q, dQ, ddQ))
        out = self._columns(Q.T, dQ.T, ddQ.T)
        values = {name: block.T for name, block in zip(FLOATING_EVALUATION_OUTPUTS, out,
                                                       strict=True)}
        values["momentum"] = values["momentum"][:, 0]
        return values


#: What :meth:`FloatingBase.evaluate` returns, by name.
FLOATING_EVALUATION_OUTPUTS = ("forces", "com", "com_velocity", "momentum")
#: The functions of :class:`FloatingBase`, by attribute name.
FLOATING_FUNCTIONS = ("inverse_dynamics", "mass_matrix", "bias", "forward_dynamics", "com",
                      "com_velocity", "momentum", "energy", "joint_positions", "sole",
                      "plane_heights")


def _floating_functions(spec: RobotSpec) -> dict[str, ca.Function]:
    """Build the functions of :data:`FLOATING_FUNCTIONS` (symbolic Newton–Euler passes)."""
    Q, dQ, ddQ = ca.SX.sym("Q", 6), ca.SX.sym("dQ", 6), ca.SX.sym("ddQ", 6)
    tau, phi = ca.SX.sym("tau", 3), ca.SX.sym("phi")
    chain = _chain(spec, Q[:2], Q[2], Q[3:])
    mech = _mechanics(spec, chain, Q, dQ)
    dynamics = _newton_euler(spec, Q[:3], dQ[:3], ddQ[:3], Q[3:], dQ[3:], ddQ[3:])
    generalized = ca.vertcat(dynamics.force, dynamics.moment, dynamics.tau)
    mass_matrix = ca.jacobian(generalized, ddQ)
    free = _newton_euler(spec, Q[:3], dQ[:3], ca.SX.zeros(3), Q[3:], dQ[3:], ca.SX.zeros(3))
    bias = ca.vertcat(free.force, free.moment, free.tau)
    toe = Q[:2]
    heel = toe + spec.foot.length * ca.vertcat(ca.cos(Q[2]), ca.sin(Q[2]))
    normal = plane_normal(phi)
    out: dict[str, ca.Function] = {}
    out["inverse_dynamics"] = sx_function("floating_inverse_dynamics", [Q, dQ, ddQ],
                                          [generalized], ["Q", "dQ", "ddQ"], ["forces"])
    out["mass_matrix"] = sx_function("floating_mass_matrix", [Q], [mass_matrix], ["Q"], ["H"])
    out["bias"] = sx_function("floating_bias", [Q, dQ], [bias], ["Q", "dQ"], ["b"])
    out["forward_dynamics"] = sx_function(
        "floating_forward_dynamics", [Q, dQ, tau],
        [ca.solve(mass_matrix, ca.vertcat(ca.SX.zeros(3), tau) - bias)],
        ["Q", "dQ", "tau"], ["ddQ"])
    out["com"] = sx_function("floating_com", [Q], [mech.com], ["Q"], ["com"])
    out["com_velocity"] = sx_function("floating_com_velocity", [Q, dQ], [mech.com_velocity],
                                      ["Q", "dQ"], ["v"])
    out["momentum"] = sx_function("floating_momentum", [Q, dQ], [mech.momentum], ["Q", "dQ"],
                                  ["L"])
    out["energy"] = sx_function("floating_energy", [Q, dQ], [mech.kinetic, mech.potential],
                                ["Q", "dQ"], ["kinetic", "potential"])
    out["joint_positions"] = sx_function("floating_joint_positions", [Q], [chain.joints],
                                         ["Q"], ["p"])
    out["sole"] = sx_function("floating_sole", [Q], [ca.horzcat(toe, heel)], ["Q"], ["sole"])
    out["plane_heights"] = sx_function(
        "floating_plane_heights", [Q, phi],
        [ca.vertcat(ca.dot(normal, toe), ca.dot(normal, heel))], ["Q", "phi"], ["heights"])
    return out


@functools.lru_cache(maxsize=8)
def leg_model(spec: RobotSpec) -> LegModel:
    """The :class:`LegModel` of ``spec``, built once per process and robot (specs are frozen)."""
    return LegModel(spec)
