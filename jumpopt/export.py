"""The leg as a simulator model: MJCF (MuJoCo) and URDF text generated from a robot file.

Frames. jumpopt's S0 (docs/model.md: toe at the origin, x vertical, y horizontal, angles about
+z = x × y) is mapped into a z-up world: **jumpopt x → world Z, jumpopt y → world X**, so a point
(x, y) sits at (X, Y, Z) = (y, 0, x) and jumpopt's +z is the world's +Y. A positive jumpopt angle is
then a positive rotation about +Y, and a link at absolute angle a points along (sin a, 0, cos a),
which is R_y(a)·e_Z (``tests/test_export.py`` checks this against ``LegModel``).

Bodies. Every body's frame sits at its proximal joint with its local +Z along its link, so the
hinge about local +Y reads the paper's joint angle directly (qpos = θ3, θ4, θ5):

* ``foot`` (links 1 and 2 as one rigid body): origin at the **toe**, rotated R_y(−φ), so local +Z is
  the plane's normal (the upright part, link 2) and the sole (link 1) runs along local −X from the
  toe; the ankle is at (−l1, 0, l2). Its contact geometry is a box of the sole's length l_foot whose
  bottom face is the sole, from the toe (X = 0) to the heel (X = −l_foot).
* ``shank``, ``thigh``, ``trunk``: hinges ``ankle``, ``knee``, ``hip``; CoMs at lc along local +Z.

Inertia. Each body's mass and CoM are the robot file's; the foot's two links are combined (parallel
axis theorem). The in-plane moment (about Y) is the robot file's I_z about the body's CoM. The two
out-of-plane principal moments are set equal to it: they do not enter planar motion (every joint
turns about Y), and equal values satisfy MuJoCo's triangle inequality. Geoms carry no mass.

MJCF only: a ground plane through the toe tilted by φ (normal (−sin φ, 0, cos φ), the same as
docs/model.md's n = (cos φ, −sin φ)), friction μ on the plane and the sole, an elliptic friction cone,
the hinges driven by torque motors limited to the robot file's torque bounds, the position limits
as joint ranges, and, with ``base: planar``, the foot free in the sagittal plane: a slide along the
plane's tangent (heel → toe), a slide along its normal and a hinge about the toe (``foot_*``).
Only the sole collides (the links' capsules are visual). URDF: the fixed-base chain (the foot
welded to a ``ground`` link by a fixed joint rotated by −φ), with the joint and velocity limits.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, field_validator

from .fileio import write_text
from .robot import JOINTS, RobotSpec
from .validation import Angle, StrictModel, check_tilt

PositiveFloat = Annotated[float, Field(gt=0)]
#: Export formats by name.
FORMATS = ("mjcf", "urdf")
#: Names of the foot's planar root joints in the MJCF (tangent slide, normal slide, pitch hinge).
ROOT_JOINTS = ("foot_tangent", "foot_normal", "foot_pitch")
#: Body names in chain order (the foot, then the bodies moved by the ankle, knee and hip).
BODIES = ("foot", "shank", "thigh", "trunk")
_LINK_RADIUS = 0.006   # m, visual capsules only


class ContactSettings(StrictModel):
    """MuJoCo's soft-contact parameters for the sole–ground contact (MuJoCo's defaults).

    ``time_constant`` and ``damping_ratio`` are ``solref`` (s, −): the contact behaves as a
    mass–spring–damper of that time constant; ``impedance`` is ``solimp`` (d0, d_width, width [m]);
    ``impratio`` is the ratio of frictional to normal impedance (MuJoCo's ``option/impratio``:
    larger values stiffen static friction; MuJoCo's soft friction lets a loaded contact creep).
    """

    time_constant: PositiveFloat = 0.02
    damping_ratio: PositiveFloat = 1.0
    impedance: tuple[float, float, float] = (0.9, 0.95, 0.001)
    impratio: PositiveFloat = 1.0


class MjcfOptions(StrictModel):
    """What the MJCF adds to the robot file: the ground, the contact and the integrator.

    * ``tilt`` φ [rad]; ``friction`` μ of the sole on the plane (sliding coefficient);
    * ``base``: ``planar`` (the foot free in the sagittal plane) or ``fixed`` (welded at the toe);
    * ``timestep`` [s]; ``contact``: :class:`ContactSettings`;
    * ``foot_width``, ``foot_thickness`` [m]: the sole box's out-of-plane width and height (they do
      not affect the planar motion).
    """

    tilt: Angle = 0.0
    friction: PositiveFloat = 0.7
    base: Literal["planar", "fixed"] = "planar"
    timestep: PositiveFloat = 1e-4
    contact: ContactSettings = ContactSettings()
    foot_width: PositiveFloat = 0.04
    foot_thickness: PositiveFloat = 0.01

    @field_validator("tilt")
    @classmethod
    def _plausible_tilt(cls, value: float) -> float:
        return check_tilt(value)


@dataclass(frozen=True)
class BodyInertia:
    """One exported body: mass [kg], CoM in the body frame (X, Y, Z) [m], I about the CoM [kg·m²]."""

    name: str
    mass: float
    com: tuple[float, float, float]
    inertia: float


def body_inertias(robot: RobotSpec) -> tuple[BodyInertia, ...]:
    """The four exported bodies (foot = links 1 + 2 combined, shank, thigh, trunk) in body frames."""
    sole, upright = robot.foot.sole, robot.foot.upright
    parts = [(sole.mass, np.array([-sole.com, 0.0]), sole.inertia),                       # (X, Z)
             (upright.mass, np.array([-sole.length, upright.com]), upright.inertia)]
    mass = sum(m for m, _, _ in parts)
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = sum(i + m * float((c - com) @ (c - com)) for m, c, i in parts)
    foot = BodyInertia("foot", mass, (float(com[0]), 0.0, float(com[1])), inertia)
    links = [BodyInertia(name, link.mass, (0.0, 0.0, link.com), link.inertia)
             for name, link in zip(BODIES[1:], robot.links, strict=True)]
    return (foot, *links)


def _fmt(*values: float) -> str:
    return " ".join(repr(float(v)) for v in values)


def _joint_offsets(robot: RobotSpec) -> list[tuple[float, float, float]]:
    """Position of each actuated body's frame in its parent's frame: ankle, knee, hip."""
    sole, upright = robot.foot.sole, robot.foot.upright
    return [(-sole.length, 0.0, upright.length),
            (0.0, 0.0, robot.links[0].length), (0.0, 0.0, robot.links[1].length)]


def mjcf_text(robot: RobotSpec, options: MjcfOptions | None = None) -> str:
    """The MJCF of ``robot`` on the plane of ``options`` (see the module docstring)."""
    options = options or MjcfOptions()
    phi, mu = options.tilt, options.friction
    friction = _fmt(mu, 0.005, 0.0001)
    contact = options.contact
    root = ET.Element("mujoco", model=robot.name)
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="true")
    ET.SubElement(root, "option", timestep=_fmt(options.timestep),
                  gravity=_fmt(0.0, 0.0, -robot.gravity), integrator="Euler", cone="elliptic",
                  impratio=_fmt(contact.impratio))
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "geom", contype="0", conaffinity="0", rgba="0.6 0.6 0.7 1")
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "geom", name="ground", type="plane", size="0 0 0.05",
                  axisangle=_fmt(0, 1, 0, -phi), friction=friction, contype="1", conaffinity="1",
                  solref=_fmt(contact.time_constant, contact.damping_ratio),
                  solimp=_fmt(*contact.impedance), rgba="0.8 0.8 0.8 1")
    parent = ET.SubElement(world, "body", name="foot", pos="0 0 0", axisangle=_fmt(0, 1, 0, -phi))
    if options.base == "planar":
        for name, kind, axis in zip(ROOT_JOINTS, ("slide", "slide", "hinge"),
                                    ("1 0 0", "0 0 1", "0 1 0"), strict=True):
            ET.SubElement(parent, "joint", name=name, type=kind, axis=axis, pos="0 0 0",
                          limited="false")
    inertias = body_inertias(robot)
    _add_inertial(parent, inertias[0])
    sole, upright = robot.foot.sole, robot.foot.upright
    length = robot.foot.length
    ET.SubElement(parent, "geom", name="sole", type="box",
                  size=_fmt(length / 2, options.foot_width / 2, options.foot_thickness / 2),
                  pos=_fmt(-length / 2, 0, options.foot_thickness / 2), friction=friction,
                  contype="1", conaffinity="1",
                  solref=_fmt(contact.time_constant, contact.damping_ratio),
                  solimp=_fmt(*contact.impedance), rgba="0.3 0.3 0.35 1")
    ET.SubElement(parent, "geom", name="foot_upright", type="capsule", size=_fmt(_LINK_RADIUS),
                  fromto=_fmt(-sole.length, 0, 0, -sole.length, 0, upright.length))
    ET.SubElement(parent, "site", name="toe", pos="0 0 0", size="0.003")
    ET.SubElement(parent, "site", name="heel", pos=_fmt(-length, 0, 0), size="0.003")
    for body, link, offset, joint_name in zip(inertias[1:], robot.links, _joint_offsets(robot),
                                              JOINTS, strict=True):
        parent = ET.SubElement(parent, "body", name=body.name, pos=_fmt(*offset))
        lower, upper = link.limits.position
        ET.SubElement(parent, "joint", name=joint_name, type="hinge", axis="0 1 0", pos="0 0 0",
                      range=_fmt(lower, upper))
        _add_inertial(parent, body)
        ET.SubElement(parent, "geom", name=f"{body.name}_link", type="capsule",
                      size=_fmt(_LINK_RADIUS), fromto=_fmt(0, 0, 0, 0, 0, link.length))
        ET.SubElement(parent, "site", name=joint_name, pos="0 0 0", size="0.003")
    ET.SubElement(parent, "site", name="trunk_tip", pos=_fmt(0, 0, robot.links[-1].length),
                  size="0.003")
    actuators = ET.SubElement(root, "actuator")
    for link in robot.links:
        limit = link.limits.torque
        ET.SubElement(actuators, "motor", name=link.joint, joint=link.joint, gear="1",
                      ctrlrange=_fmt(-limit, limit))
    return _serialize(root, f"jumpopt export of robot '{robot.name}' (fingerprint "
                            f"{robot.fingerprint()}), tilt {phi!r} rad, friction {mu!r}; frames: "
                            "jumpopt x -> Z, y -> X, angles about +Y")


def _add_inertial(parent: ET.Element, body: BodyInertia) -> None:
    ET.SubElement(parent, "inertial", pos=_fmt(*body.com), mass=_fmt(body.mass),
                  diaginertia=_fmt(body.inertia, body.inertia, body.inertia))


def urdf_text(robot: RobotSpec, tilt: float = 0.0) -> str:
    """The URDF of ``robot``: the fixed-base chain, the foot welded to ``ground`` on tilt φ [rad]."""
    root = ET.Element("robot", name=robot.name)
    ET.SubElement(root, "link", name="ground")
    inertias = body_inertias(robot)
    links = [None, *robot.links]
    for body, link in zip(inertias, links, strict=True):
        element = ET.SubElement(root, "link", name=body.name)
        inertial = ET.SubElement(element, "inertial")
        ET.SubElement(inertial, "origin", xyz=_fmt(*body.com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=_fmt(body.mass))
        ET.SubElement(inertial, "inertia", ixx=_fmt(body.inertia), iyy=_fmt(body.inertia),
                      izz=_fmt(body.inertia), ixy="0", ixz="0", iyz="0")
        if link is None:
            length = robot.foot.length
            box = _fmt(length, 0.04, 0.01)
            for tag in ("visual", "collision"):
                shape = ET.SubElement(element, tag)
                ET.SubElement(shape, "origin", xyz=_fmt(-length / 2, 0, 0.005), rpy="0 0 0")
                ET.SubElement(ET.SubElement(shape, "geometry"), "box", size=box)
        else:
            visual = ET.SubElement(element, "visual")
            ET.SubElement(visual, "origin", xyz=_fmt(0, 0, link.length / 2), rpy="0 0 0")
            ET.SubElement(ET.SubElement(visual, "geometry"), "cylinder",
                          radius=_fmt(_LINK_RADIUS), length=_fmt(link.length))
    fixed = ET.SubElement(root, "joint", name="ground_to_foot", type="fixed")
    ET.SubElement(fixed, "parent", link="ground")
    ET.SubElement(fixed, "child", link="foot")
    ET.SubElement(fixed, "origin", xyz="0 0 0", rpy=_fmt(0, -tilt, 0))
    for parent, child, link, offset in zip(BODIES[:-1], BODIES[1:], robot.links,
                                           _joint_offsets(robot), strict=True):
        joint = ET.SubElement(root, "joint", name=link.joint, type="revolute")
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
        ET.SubElement(joint, "origin", xyz=_fmt(*offset), rpy="0 0 0")
        ET.SubElement(joint, "axis", xyz="0 1 0")
        lower, upper = link.limits.position
        ET.SubElement(joint, "limit", lower=_fmt(lower), upper=_fmt(upper),
                      effort=_fmt(link.limits.torque), velocity=_fmt(link.limits.velocity))
    return _serialize(root, f"jumpopt export of robot '{robot.name}' (fingerprint "
                            f"{robot.fingerprint()}), tilt {tilt!r} rad; frames: jumpopt x -> Z, "
                            "y -> X, angles about +Y")


def _serialize(root: ET.Element, comment: str) -> str:
    root.insert(0, ET.Comment(f" {comment} "))
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def model_text(robot: RobotSpec, fmt: str, options: MjcfOptions | None = None) -> str:
    """The model of ``robot`` in format ``fmt`` (``mjcf`` or ``urdf``; URDF uses only the tilt)."""
    if fmt == "mjcf":
        return mjcf_text(robot, options)
    if fmt == "urdf":
        return urdf_text(robot, (options or MjcfOptions()).tilt)
    raise ValueError(f"format: unknown model format {fmt!r}; valid formats are {list(FORMATS)}")


def export_model(robot: RobotSpec, fmt: str, path: str | Path,
                 options: MjcfOptions | None = None) -> Path:
    """Write the model of ``robot`` to ``path`` atomically; return the path."""
    path = Path(path)
    write_text(path, model_text(robot, fmt, options))
    return path


def world_from_plane(points: np.ndarray) -> np.ndarray:
    """jumpopt points (..., 2) as (x up, y horizontal) → world points (..., 3) as (X, Y, Z)."""
    points = np.asarray(points, dtype=float)
    zeros = np.zeros(points.shape[:-1])
    return np.stack([points[..., 1], zeros, points[..., 0]], axis=-1)


def plane_from_world(points: np.ndarray) -> np.ndarray:
    """World points (..., 3) → jumpopt points (..., 2) as (x, y) = (Z, X)."""
    points = np.asarray(points, dtype=float)
    return np.stack([points[..., 2], points[..., 0]], axis=-1)


__all__ = ["BODIES", "FORMATS", "ROOT_JOINTS", "BodyInertia", "ContactSettings", "MjcfOptions",
           "body_inertias", "export_model", "mjcf_text", "model_text", "plane_from_world",
           "urdf_text", "world_from_plane"]
