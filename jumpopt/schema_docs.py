"""Every field of the input files, with its type, unit, default, constraint and meaning.

:func:`schema_fields` walks a pydantic schema (the problem, the robot, the sweep file) and returns
one :class:`FieldDoc` per field, nested fields by their dotted path (list items as ``[]``). Types,
defaults and constraints come from the schema itself; units and meanings from :data:`FIELD_DOCS`,
the one table that states them. ``jumpopt init`` (:mod:`jumpopt.starter`) and the field reference
(:mod:`jumpopt.reference`, docs/reference.md) are both generated from here.
"""

from __future__ import annotations

import math
import types
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import annotated_types
from pydantic import BaseModel
from pydantic_core import PydanticUndefined

#: Unit and meaning of each field, by schema name and dotted path ("[]" stands for a list item).
#: Angles accept radians or strings such as "pi/18" and "10 deg"; the unit given is the SI one.
FIELD_DOCS: dict[str, dict[str, tuple[str, str]]] = {
    "problem": {
        "name": ("", "a label for the plan, written into its results"),
        "method": ("", "the planner: heuristic (the paper's) or collocation (the optimizer)"),
        "robot": ("", "a built-in robot's name (miyadaira2018), a robot file (.yaml) or a URDF "
                      "(.urdf) of a planar three-joint leg, relative to the problem file"),
        "tilt": ("rad", "φ, the plane's tilt; θ1 = −φ − π/2, the heel below the toe for φ > 0"),
        "takeoff_velocity": ("m/s", "vertical CoM speed at take-off, v_CoM(t_to) > 0"),
        "initial_hip_angle": ("rad", "θ5 at the start (the crouch); the knee follows θ4 = −θ5"),
        "final_hip_angle": ("rad", "θ5 at take-off, in (0, π/2)"),
        "com_y": ("m", "horizontal CoM position from the toe, held through the push-off "
                       "(−l_foot·|cos φ| ≤ y ≤ 0)"),
        "adjust_com_y": ("", "shift com_y for the tilt (the paper's eq. 23)"),
        "takeoff_velocity_y": ("m/s", "horizontal CoM speed at take-off (the heuristic needs 0)"),
        "friction_coefficient": ("1", "μ of the ground; every plan's verdict checks |F_t|/N ≤ μ"),
        "evaluation": ("", "how the plan is sampled for trajectory.csv and its metrics"),
        "evaluation.mode": ("", "exact (analytic rates) or paper (30 samples, backward "
                                "differences, as the paper's tables)"),
        "evaluation.samples": ("", "samples of trajectory.csv per phase (default 201 exact, "
                                   "30 paper)"),
        "metrics": ("", "settings of the shared metric code"),
        "metrics.zmp_force_threshold": ("1", "the ZMP margin, friction ratio and their verdict "
                                             "checks apply while N ≥ this fraction of M·g"),
        "collocation": ("", "the optimizer (method: collocation)"),
        "collocation.knots": ("", "collocation knots N of the push-off"),
        "collocation.scheme": ("", "trapezoidal or hermite_simpson"),
        "collocation.dynamics": ("", "inverse (q̈ and τ variables) or forward (τ the control)"),
        "collocation.objective": ("", "a term (torque_squared, peak_torque, energy, time) or a "
                                      "mapping of terms to weights"),
        "collocation.duration": ("", "bounds of the free push-off duration"),
        "collocation.duration.min": ("s", "shortest push-off"),
        "collocation.duration.max": ("s", "longest push-off"),
        "collocation.final_hip_angle": ("", "fixed at final_hip_angle, or free within (0, π/2) "
                                            "and the joint limits"),
        "collocation.zmp_margin": ("m", "the planned ZMP stays this far inside the sole"),
        "collocation.torque_rate_limit": ("N·m/s", "bound on |τ̇| between knots"),
        "collocation.takeoff_momentum": ("kg·m²/s", "angular momentum about the CoM at take-off"),
        "collocation.solver": ("", "ipopt or fatrop"),
        "collocation.jit": ("", "compile the NLP's functions (cached on disk)"),
        "collocation.max_iterations": ("", "solver iteration limit"),
        "collocation.tolerance": ("", "solver tolerance"),
        "collocation.ipopt_options": ("", "numerical IPOPT options only (an allowlist, docs/files.md)"),
        "collocation.verbose": ("", "print the solver's output"),
        "collocation.refine": ("", "adaptive mesh refinement until every check holds between the "
                                   "knots (false: one solve on the uniform mesh)"),
        "collocation.refine.enabled": ("", "refine (true) or solve once (false)"),
        "collocation.refine.max_rounds": ("", "most re-solves on refined meshes"),
        "collocation.refine.max_knots": ("", "most knots of any stage"),
        "collocation.refine.samples_per_interval": ("", "instants checked inside each interval"),
        "collocation.refine.distance": ("m", "tolerance of the ZMP margin and the flight clearance"),
        "collocation.refine.relative": ("1", "tolerance of torque, speed, position and actuator "
                                             "limits and of the friction ratio, as a fraction"),
        "collocation.refine.residual": ("1", "tolerance of the dynamics residual between knots: a "
                                             "fraction of M·g (forces), of the torque limit "
                                             "(torques)"),
        "collocation.tilt_scenarios": ("rad", "tilts (a list, at most 9) at which the same push-off "
                                              "motion must keep its torques and ground "
                                              "constraints too; or {nominal, spread, count}"),
        "collocation.tilt_scenarios.nominal": ("rad", "centre of the spread (default: tilt)"),
        "collocation.tilt_scenarios.spread": ("rad", "half-width: count tilts evenly over "
                                                     "nominal ± spread"),
        "collocation.tilt_scenarios.count": ("", "how many tilts, 2 to 9"),
        "phases": ("", "[pushoff], [pushoff, flight] or [pushoff, flight, landing]"),
        "flight": ("", "the optimizer's flight phase"),
        "flight.knots": ("", "collocation knots of the flight (its first and last intervals a "
                             "quarter of the others: docs/full_jump.md)"),
        "flight.duration": ("", "bounds of the free flight time"),
        "flight.duration.min": ("s", "shortest flight"),
        "flight.duration.max": ("s", "longest flight"),
        "flight.attitude_tolerance": ("rad", "the sole within this angle of the plane at "
                                             "touchdown (also the verdict's limit)"),
        "flight.cog_margin": ("m", "the CoG's projection this far inside the landed foot"),
        "flight.clearance": ("m", "toe and heel this high above the plane in flight; the "
                                  "requirement grows like t³ after lift-off (the foot leaves at "
                                  "rest) and falls linearly before touchdown (docs/full_jump.md)"),
        "flight.landing_height": ("m", "the landing plane's offset along its normal (> 0: a "
                                       "step up)"),
        "landing": ("", "the optimizer's landing phase, to rest in a crouch"),
        "landing.knots": ("", "collocation knots of the landing"),
        "landing.duration": ("", "bounds of the free landing time"),
        "landing.duration.min": ("s", "shortest landing"),
        "landing.duration.max": ("s", "longest landing"),
        "landing.hip_angle": ("rad", "θ5 of the final crouch (θ4 = −θ5)"),
        "landing.com_y": ("m", "horizontal CoM position of the crouch from the landed toe"),
    },
    "robot": {
        "name": ("", "the robot's name"),
        "source": ("", "where its numbers come from"),
        "gravity": ("m/s²", "g"),
        "foot": ("", "the two-piece foot, fixed on the ground in stance"),
        "foot.length": ("m", "l_foot, the sole from toe to heel"),
        "foot.sole": ("", "link 1: from the toe along the sole to under the ankle"),
        "foot.upright": ("", "link 2: from the sole up to the ankle"),
        "links": ("", "the three actuated links, proximal to distal (shank, thigh, trunk)"),
        "links[].name": ("", "the link's name"),
        "links[].joint": ("", "the joint at its base: ankle, knee, hip in that order"),
        "links[].limits": ("", "the joint's limits (every plan's verdict checks them)"),
        "links[].limits.position": ("rad", "[lower, upper] joint angle"),
        "links[].limits.velocity": ("rad/s", "bound on |q̇|"),
        "links[].limits.torque": ("N·m", "bound on |τ|"),
        "links[].actuator": ("", "optional motor line |τ| ≤ τ_stall·(1 − |q̇|/ω_0)"),
        "links[].actuator.stall_torque": ("N·m", "τ_stall at the joint"),
        "links[].actuator.no_load_speed": ("rad/s", "ω_0 at the joint"),
    },
    "sweep": {
        "name": ("", "the sweep's name"),
        "base": ("", "the base problem: a problem file (relative to the sweep file), a built-in "
                     "problem's name (paper:case03) or an inline mapping"),
        "combine": ("", "product (the full grid of the axes) or zip (walk them together)"),
        "axes": ("", "the swept fields"),
        "axes[].field": ("", "a field path of the problem, e.g. tilt or "
                             "robot.links[knee].limits.torque"),
        "axes[].values": ("", "a list, {start, stop, num} or {start, stop, step}; angle fields "
                              "accept angle strings"),
        "variants": ("", "planner variants: standard names (heuristic, heuristic_adjusted, "
                         "optimized) or {name, overrides} mappings (default: all)"),
        "simulate": ("", "play every point back in MuJoCo"),
    },
}
#: A link's fields (the foot's sole and upright parts and the actuated links share them).
LINK_DOCS = {"length": ("m", "the link's length l"),
             "com": ("m", "distance lc of its CoM from its proximal joint, along the link"),
             "mass": ("kg", "m"), "inertia": ("kg·m²", "I_z about its CoM")}


@dataclass(frozen=True)
class FieldDoc:
    """One field of a schema: dotted ``path``, ``type``, ``default`` (text, "required" when
    there is none), ``unit``, ``constraint`` (text) and ``meaning``; ``model`` True when the
    field is itself a mapping of fields (its children follow it)."""

    path: str
    type: str
    default: str
    unit: str
    constraint: str
    meaning: str
    model: bool = False


def _strip(annotation: Any) -> tuple[Any, list[Any]]:
    metadata: list[Any] = []
    while get_origin(annotation) is Annotated:
        args = get_args(annotation)
        annotation, metadata = args[0], metadata + list(args[1:])
    return annotation, metadata


def _type_name(annotation: Any, extra: list[Any] | None = None) -> str:
    annotation, metadata = _strip(annotation)
    if any(type(m).__name__ == "BeforeValidator" for m in metadata + (extra or [])):
        return "angle"
    origin = get_origin(annotation)
    if origin is Literal:
        return " or ".join(repr(a) for a in get_args(annotation))
    if origin in (Union, types.UnionType):
        return " or ".join(_type_name(a) for a in get_args(annotation))
    if origin in (tuple, list):
        args = [a for a in get_args(annotation) if a is not Ellipsis]
        inner = sorted({_type_name(a) for a in args})
        return f"list of {' or '.join(inner)}" + (f" ({len(args)})" if origin is tuple
                                                  and Ellipsis not in get_args(annotation) else "")
    if origin is dict:
        key, value = get_args(annotation)
        return f"mapping {_type_name(key)} → {_type_name(value)}"
    if annotation is Any:
        return "any"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return "mapping"
    return getattr(annotation, "__name__", str(annotation)).replace("NoneType", "none")


def _constraint(metadata: list[Any]) -> str:
    words = []
    for item in metadata:
        for attr, symbol in (("gt", ">"), ("ge", "≥"), ("lt", "<"), ("le", "≤")):
            value = getattr(item, attr, None)
            if value is not None and isinstance(item, annotated_types.BaseMetadata):
                words.append(f"{symbol} {value:g}")
        if isinstance(item, annotated_types.MinLen):
            words.append(f"at least {item.min_length} item(s)")
    return ", ".join(words)


def _default_value(info: Any) -> Any:
    value = info.default
    if value is PydanticUndefined and info.default_factory is not None:
        value = info.default_factory()
    return value


def _default(info: Any, value: Any) -> str:
    if info.is_required() and value is PydanticUndefined:
        return "required"
    if isinstance(value, BaseModel):
        return "(see its fields)"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else str(value)
    if isinstance(value, tuple):
        value = list(value)
    if value is None:
        return "none"
    return str(value) if not isinstance(value, str) else (value if value else '""')


def _model_of(annotation: Any) -> tuple[type[BaseModel] | None, bool]:
    """The schema a field holds (directly or as list items), and whether as list items."""
    annotation, _ = _strip(annotation)
    origin = get_origin(annotation)
    if origin in (Union, types.UnionType):
        for arg in get_args(annotation):
            found, listed = _model_of(arg)
            if found is not None:
                return found, listed
        return None, False
    if origin in (tuple, list):
        for arg in get_args(annotation):
            found, _ = _model_of(arg)
            if found is not None:
                return found, True
        return None, False
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation, False
    return None, False


def schema_fields(schema: type[BaseModel], docs: dict[str, tuple[str, str]],
                  prefix: str = "", defaults: BaseModel | None = None) -> list[FieldDoc]:
    """One :class:`FieldDoc` per field of ``schema``, depth first (see the module docstring).

    ``defaults``: the parent's default instance of ``schema``, whose values are the defaults of
    its fields there (e.g. ``flight.duration.min`` is 0.02 s, not DurationBounds' own 0.05 s).
    """
    rows = []
    for name, info in schema.model_fields.items():
        value = (getattr(defaults, name) if defaults is not None else
                 (PydanticUndefined if info.is_required() else _default_value(info)))
        path = f"{prefix}{name}"
        annotation, metadata = _strip(info.annotation)
        metadata += list(info.metadata)
        child, listed = _model_of(annotation)
        unit, meaning = docs.get(path) or LINK_DOCS.get(name if child is None else "", ("", ""))
        if not meaning and path.rsplit(".", 1)[0] in ("foot.sole", "foot.upright", "links[]"):
            unit, meaning = LINK_DOCS.get(name, ("", ""))
        rows.append(FieldDoc(path=path, type=_type_name(info.annotation, metadata),
                             default=_default(info, value),
                             unit=unit, constraint=_constraint(metadata),
                             meaning=meaning or "(undocumented)", model=child is not None))
        if child is not None and child is not schema:
            rows += schema_fields(child, docs, f"{path}{'[]' if listed else ''}.",
                                  value if isinstance(value, BaseModel) else None)
    return rows


def problem_fields() -> list[FieldDoc]:
    """The fields of a problem file (the robot's are :func:`robot_fields`)."""
    from .problem import JumpProblem

    rows = [row for row in schema_fields(JumpProblem, FIELD_DOCS["problem"])
            if not row.path.startswith("robot.")]
    for row in rows:
        if row.path == "robot":
            rows[rows.index(row)] = FieldDoc("robot", "text | mapping", "required", "",
                                             "", row.meaning, False)
    return rows + [FieldDoc("overrides", "mapping text → any", "none", "", "",
                            "field paths set after loading, e.g. robot.links[knee].limits."
                            "torque: 1.0 (links by index or joint name)")]


def robot_fields() -> list[FieldDoc]:
    from .robot import RobotSpec

    return schema_fields(RobotSpec, FIELD_DOCS["robot"])


def sweep_fields() -> list[FieldDoc]:
    from .sweep.spec import SweepSpec

    return schema_fields(SweepSpec, FIELD_DOCS["sweep"])
