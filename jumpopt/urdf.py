"""Robot files from URDF: a planar three-joint leg (foot, ankle, knee, hip) read into a RobotSpec.

``robot: my_leg.urdf`` in a problem file reads a URDF of the form :func:`jumpopt.export.urdf_text`
writes (its frames: jumpopt's x is the world's Z, y is X, angles about +Y):

* a **foot** link, the parent of the first revolute joint, with its origin at the **toe**: the sole
  runs from the toe along its −X (a ``collision`` box whose X size is the sole's length l_foot and
  whose centre lies at X = −l_foot/2); it may hang from a root link by a fixed joint (ignored: the
  problem file sets the tilt);
* three **revolute** joints in a chain, ankle, knee and hip in that order (their names in the file
  do not matter), each turning about **+Y** (``axis 0 1 0``): the leg is planar with parallel
  axes. The ankle's origin in the foot is (−l1, 0, l2) (l1 along the sole, l2 up the upright part);
  each later joint sits at (0, 0, l) in its parent, l the parent link's length; no rotation;
* the shank, thigh and trunk: the links the three joints move, each with its CoM on its local +Z
  axis (``inertial`` origin (0, 0, lc)) and its in-plane moment of inertia ``iyy`` about the CoM;
  the trunk's length from its ``visual`` cylinder (``length``) or box (Z size);
* ``limit`` of each joint: ``lower``, ``upper`` [rad], ``effort`` [N·m], ``velocity`` [rad/s].

The foot is one rigid body in a URDF but two links in a robot file (the sole, link 1, and the
upright part, link 2). The foot's mass, CoM and inertia are split between the two so that their
sum is the URDF's body exactly (the dynamics see only the sum): the CoM of each part lies on its
link, with the mass fraction w on the sole chosen in the middle of the interval that allows it,
and the whole in-plane inertia beyond the parts' point masses on the sole. Anything else is
refused with a message naming what was found. The file is parsed with the standard library;
a document type declaration (where XML entities would be declared) is refused, so no entity
is ever expanded, and files over :data:`MAX_BYTES` are refused.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .errors import RobotError
from .robot import JOINTS, RobotSpec, load_robot, resolve_robot_path
from .validation import validate

#: A URDF longer than this is refused (a leg's URDF is a few kB).
MAX_BYTES = 2_000_000
#: Tolerance of the geometric checks (an axis, an offset that must be zero) [m or -].
_EXACT = 1e-9


def _floats(text: str | None, count: int, what: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in (text or "").split()])
    except ValueError:
        raise RobotError(f"{what}: {text!r} is not {count} numbers") from None
    if values.shape != (count,) or not np.all(np.isfinite(values)):
        raise RobotError(f"{what}: {text!r} is not {count} finite numbers")
    return values


def _origin(element: ET.Element, what: str) -> tuple[np.ndarray, np.ndarray]:
    origin = element.find("origin")
    if origin is None:
        return np.zeros(3), np.zeros(3)
    return (_floats(origin.get("xyz", "0 0 0"), 3, f"{what} origin xyz"),
            _floats(origin.get("rpy", "0 0 0"), 3, f"{what} origin rpy"))


def parse_urdf_text(text: str, source: str) -> ET.Element:
    """The root ``robot`` element of URDF ``text``; refuses DOCTYPE/ENTITY declarations."""
    if "<!DOCTYPE" in text.upper() or "<!ENTITY" in text.upper():
        raise RobotError(f"{source}: a document type declaration is not accepted in a URDF "
                         "(jumpopt expands no XML entities): remove the <!DOCTYPE ...> block")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RobotError(f"{source}: not valid XML ({exc})") from None
    if root.tag != "robot":
        raise RobotError(f"{source}: not a URDF: the root element is <{root.tag}>, not <robot>")
    return root


class _Leg:
    """The links and joints of a URDF, by name."""

    def __init__(self, root: ET.Element, source: str):
        self.source = source
        self.links = {link.get("name"): link for link in root.findall("link")}
        self.joints = root.findall("joint")
        self.revolute = [j for j in self.joints if j.get("type") in ("revolute", "continuous")]
        kinds = sorted({j.get("type") or "?" for j in self.joints})
        if len(self.revolute) != 3:
            raise RobotError(f"{source}: jumpopt reads a planar three-joint leg (ankle, knee, "
                             f"hip); found {len(self.revolute)} revolute joints "
                             f"({len(self.joints)} joints of types {kinds})")
        others = [j.get("name") for j in self.joints if j not in self.revolute
                  and j.get("type") != "fixed"]
        if others:
            raise RobotError(f"{source}: joints {others} are neither revolute nor fixed: jumpopt "
                             "reads a planar three-joint leg")

    def parent(self, joint: ET.Element) -> str:
        return self._end(joint, "parent")

    def child(self, joint: ET.Element) -> str:
        return self._end(joint, "child")

    def _end(self, joint: ET.Element, tag: str) -> str:
        element = joint.find(tag)
        name = element.get("link") if element is not None else None
        if name not in self.links:
            raise RobotError(f"{self.source}: joint {joint.get('name')!r}: its {tag} link "
                             f"{name!r} is not defined")
        return name

    def chain(self) -> list[ET.Element]:
        """The revolute joints from the foot outwards (ankle, knee, hip)."""
        children = {self.child(j) for j in self.revolute}
        first = [j for j in self.revolute if self.parent(j) not in children]
        if len(first) != 1:
            raise RobotError(f"{self.source}: the three revolute joints do not form one chain "
                             "from the foot (found more than one first joint)")
        chain = first
        while len(chain) < 3:
            following = [j for j in self.revolute if self.parent(j) == self.child(chain[-1])]
            if len(following) != 1:
                raise RobotError(f"{self.source}: the revolute joints do not form a serial chain:"
                                 f" after {chain[-1].get('name')!r} come {len(following)} joints")
            chain.append(following[0])
        return chain


def _inertial(link: ET.Element, what: str) -> tuple[float, np.ndarray, float]:
    """Mass [kg], CoM in the link frame (3) [m] and in-plane inertia iyy about the CoM [kg·m²]."""
    inertial = link.find("inertial")
    if inertial is None:
        raise RobotError(f"{what}: no <inertial>: every link of the leg needs a mass and inertia")
    com, rpy = _origin(inertial, what + " inertial")
    if np.any(np.abs(rpy) > _EXACT):
        raise RobotError(f"{what}: the inertial frame is rotated (rpy {rpy.tolist()}); jumpopt "
                         "needs it aligned with the link frame")
    mass = inertial.find("mass")
    inertia = inertial.find("inertia")
    if mass is None or inertia is None:
        raise RobotError(f"{what}: <inertial> needs <mass> and <inertia>")
    value = _floats(mass.get("value"), 1, f"{what} mass")[0]
    iyy = _floats(inertia.get("iyy"), 1, f"{what} inertia iyy")[0]
    for name in ("ixy", "iyz"):
        if abs(float(inertia.get(name, "0"))) > _EXACT:
            raise RobotError(f"{what}: inertia {name} = {inertia.get(name)}: the out-of-plane "
                             "products of inertia must be zero for a planar leg")
    return float(value), com, float(iyy)


def _length_from_visual(link: ET.Element, what: str) -> float:
    for geometry in link.iter("geometry"):
        cylinder, box = geometry.find("cylinder"), geometry.find("box")
        if cylinder is not None and cylinder.get("length"):
            return float(_floats(cylinder.get("length"), 1, f"{what} cylinder length")[0])
        if box is not None and box.get("size"):
            return float(_floats(box.get("size"), 3, f"{what} box size")[2])
    raise RobotError(f"{what}: the last link's length is not given: add a <visual> cylinder "
                     "(length) or box (Z size) along the link")


def _joint_data(joint: ET.Element, source: str) -> tuple[np.ndarray, dict[str, object]]:
    what = f"{source}: joint {joint.get('name')!r}"
    axis = joint.find("axis")
    direction = _floats(axis.get("xyz") if axis is not None else "1 0 0", 3, f"{what} axis")
    direction = direction / np.linalg.norm(direction)
    if np.max(np.abs(direction - [0.0, 1.0, 0.0])) > _EXACT:
        raise RobotError(f"{what}: axis {direction.tolist()}; jumpopt reads planar legs whose "
                         "joints all turn about +Y (axis 0 1 0, parallel axes)")
    offset, rpy = _origin(joint, what)
    if np.any(np.abs(rpy) > _EXACT) or abs(offset[1]) > _EXACT:
        raise RobotError(f"{what}: origin xyz {offset.tolist()} rpy {rpy.tolist()}; a planar leg's "
                         "joint lies in the X-Z plane of its parent, unrotated")
    limit = joint.find("limit")
    if limit is None or joint.get("type") != "revolute":
        raise RobotError(f"{what}: needs type revolute with <limit lower upper effort velocity>")
    values = {name: _floats(limit.get(name), 1, f"{what} limit {name}")[0]
              for name in ("lower", "upper", "effort", "velocity")}
    limits = {"position": [float(values["lower"]), float(values["upper"])],
              "velocity": float(values["velocity"]), "torque": float(values["effort"])}
    return offset, limits


def _split_foot(mass: float, com: np.ndarray, inertia: float, sole: float, upright: float,
                source: str) -> tuple[dict[str, float], dict[str, float]]:
    """The sole (link 1) and upright (link 2) parts whose sum is the foot body (see the module
    docstring); ``com`` is (X, Y, Z) in the foot frame, the toe at the origin."""
    x, z = float(com[0]), float(com[2])
    low = max(1.0 + x / sole, 0.0) if -x <= sole else math.inf
    high = 1.0 - z / upright if z >= 0.0 else -math.inf
    if not low <= high or abs(float(com[1])) > _EXACT:
        raise RobotError(f"{source}: the foot's CoM at (X, Y, Z) = {com.tolist()} m cannot be carried"
                         f" by a sole of {sole} m and an upright part of {upright} m: jumpopt's "
                         "foot needs its CoM within the L they form (−l1 ≤ X ≤ 0, 0 ≤ Z ≤ l2)")
    w = 0.5 * (low + min(high, 1.0))
    if w >= 1.0:
        raise RobotError(f"{source}: the foot's CoM lies at its toe ({com.tolist()} m): jumpopt's "
                         "foot needs it behind the toe, within the sole and the upright part")
    sole_x = (x + (1.0 - w) * sole) / w
    parts = [(w, np.array([sole_x, 0.0])), (1.0 - w, np.array([-sole, z / (1.0 - w)]))]
    centre = np.array([x, z])
    spread = sum(f * mass * float((c - centre) @ (c - centre)) for f, c in parts)
    if inertia - spread < 0.0:
        raise RobotError(f"{source}: the foot's inertia iyy = {inertia} kg·m² is smaller than its "
                         f"mass spread needs ({spread:.6g} kg·m²) in jumpopt's two-part foot")
    sole_part = {"length": sole, "com": float(-sole_x), "mass": w * mass,
                 "inertia": inertia - spread}
    upright_part = {"length": upright, "com": float(z / (1.0 - w)), "mass": (1.0 - w) * mass,
                    "inertia": 0.0}
    return sole_part, upright_part


def robot_from_urdf_text(text: str, source: str, gravity: float = 9.81) -> RobotSpec:
    """The :class:`RobotSpec` of a URDF's text (see the module docstring); ``source`` names it."""
    root = parse_urdf_text(text, source)
    leg = _Leg(root, source)
    chain = leg.chain()
    foot_name = leg.parent(chain[0])
    foot = leg.links[foot_name]
    mass, com, inertia = _inertial(foot, f"{source}: link {foot_name!r} (the foot)")
    offsets, limits = zip(*(_joint_data(j, source) for j in chain), strict=True)
    ankle = offsets[0]
    sole, upright = -float(ankle[0]), float(ankle[2])
    if not (sole > 0 and upright > 0):
        raise RobotError(f"{source}: joint {chain[0].get('name')!r} (the ankle) at xyz "
                         f"{ankle.tolist()} in the foot: jumpopt's ankle lies behind the toe "
                         "(X < 0) and above the sole (Z > 0)")
    for offset, joint in zip(offsets[1:], chain[1:], strict=True):
        if abs(offset[0]) > _EXACT or offset[2] <= 0:
            raise RobotError(f"{source}: joint {joint.get('name')!r} at xyz {offset.tolist()} in "
                             "its parent: each joint after the ankle lies on its parent's +Z axis")
    links = []
    for k, joint in enumerate(chain):
        name = leg.child(joint)
        what = f"{source}: link {name!r}"
        link_mass, link_com, link_inertia = _inertial(leg.links[name], what)
        if abs(link_com[0]) > _EXACT or abs(link_com[1]) > _EXACT:
            raise RobotError(f"{what}: its CoM at {link_com.tolist()} is off the link's +Z axis; "
                             "jumpopt's links carry their CoM on the line between their joints")
        length = (float(offsets[k + 1][2]) if k < 2
                  else _length_from_visual(leg.links[name], what))
        links.append({"name": name, "joint": JOINTS[k], "length": length,
                      "com": float(link_com[2]), "mass": link_mass, "inertia": link_inertia,
                      "limits": limits[k]})
    sole_part, upright_part = _split_foot(mass, com, inertia, sole, upright, source)
    data = {"name": root.get("name") or Path(source).stem, "source": f"URDF {Path(source).name}",
            "gravity": gravity,
            "foot": {"length": _sole_length(foot, f"{source}: link {foot_name!r} (the foot)"),
                     "sole": sole_part, "upright": upright_part},
            "links": links}
    return validate(RobotSpec, data, source)


def _sole_length(foot: ET.Element, what: str) -> float:
    collision = foot.find("collision")
    box = collision.find("geometry/box") if collision is not None else None
    if box is None:
        raise RobotError(f"{what}: the sole is not given: add a <collision> box from the toe "
                         "(X = 0) back to the heel (X = −l_foot) whose X size is the sole's length")
    size = _floats(box.get("size"), 3, f"{what} collision box size")
    offset, _ = _origin(collision, f"{what} collision")
    if abs(offset[0] + size[0] / 2) > _EXACT:
        raise RobotError(f"{what}: the collision box's centre lies at X = {offset[0]}, not "
                         f"−{size[0] / 2} (half its X size): the sole must run from the toe at "
                         "the foot's origin back along −X")
    return float(size[0])


def load_urdf(path: str | Path) -> RobotSpec:
    """Read a URDF file into a :class:`RobotSpec` (:class:`RobotError` names what is wrong)."""
    path = Path(path)
    if not path.is_file():
        raise RobotError(f"{path}: URDF file not found")
    if path.stat().st_size > MAX_BYTES:
        raise RobotError(f"{path}: {path.stat().st_size} bytes is too large for a leg's URDF "
                         f"(at most {MAX_BYTES})")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise RobotError(f"{path}: not a UTF-8 text file") from None
    return robot_from_urdf_text(text, str(path))


def is_urdf(reference: str | Path) -> bool:
    """Whether a ``robot:`` entry names a URDF file (by its suffix)."""
    return str(reference).lower().endswith(".urdf")


def load_leg(reference: str | Path, relative_to: Path | None = None) -> RobotSpec:
    """A ``robot:`` entry: a URDF file (``.urdf``), a robot file, or a built-in robot's name."""
    if is_urdf(reference):
        return load_urdf(resolve_robot_path(str(reference), relative_to))
    return load_robot(reference, relative_to)
