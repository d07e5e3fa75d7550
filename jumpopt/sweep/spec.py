"""Batch sweeps: one base problem, axes of field values, planner variants, results per point.

A sweep file (``problems/sweeps/paper_tilt.yaml``)::

    name: paper_tilt
    base: ../paper/case03.yaml        # a problem file (relative to this file) or an inline mapping
    combine: product                  # the full grid of the axes, or zip (walk them together)
    axes:
      - field: tilt                   # a field path of the problem (see jumpopt.problem.with_overrides)
        values: {start: -pi/18, stop: pi/18, num: 41}   # or {start, stop, step}, or a list
    variants: [heuristic, heuristic_adjusted, optimized]  # names of STANDARD_VARIANTS or
                                                          # {name, overrides} mappings (default: all)

Every value goes through the problem's own validation, so angle fields accept ``"pi/18"`` or
``"10 deg"`` (in a range too; a range of a non-angle field takes plain numbers). Loading expands the
axes into points and validates the problem of every point and variant before any work starts: bad
input raises one :class:`~jumpopt.errors.ProblemError` naming the file and the key.

This module is the specification only: it imports nothing else of :mod:`jumpopt.sweep`.
:func:`jumpopt.sweep.run.run_sweep` runs it.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import numpy as np
from pydantic import BaseModel, Field, field_validator

from ..angles import parse_angle
from ..catalog import is_builtin_name
from ..errors import ProblemError
from ..problem import (
    ItemName,
    JumpProblem,
    field_path_steps,
    field_value,
    load_problem,
    problem_from_data,
    with_overrides,
)
from ..validation import Angle, StrictModel, load_yaml_mapping, validate
from ..variants import STANDARD_VARIANTS, PlanVariant

#: How the axes combine into points.
COMBINE_MODES = ("product", "zip")
#: The most points a sweep may have (over all axes; each point is validated before any work
#: starts, about a millisecond each), and the most values of one axis.
MAX_POINTS = 10_000
MAX_AXIS_VALUES = MAX_POINTS
_RANGE_KEYS = ({"start", "stop", "num"}, {"start", "stop", "step"})
#: Units of the numeric problem fields, by field path or by the last step of the path.
FIELD_UNITS = {"takeoff_velocity": "m/s", "takeoff_velocity_y": "m/s", "com_y": "m",
               "torque": "N·m", "velocity": "rad/s", "stall_torque": "N·m",
               "no_load_speed": "rad/s", "length": "m", "com": "m", "mass": "kg",
               "inertia": "kg·m²", "gravity": "m/s²", "zmp_margin": "m", "min": "s", "max": "s",
               "torque_rate_limit": "N·m/s", "takeoff_momentum": "kg·m²/s",
               "zmp_force_threshold": "× M·g"}
#: The validator that marks an angle field (``jumpopt.validation.Angle``).
_ANGLE_MARKER = get_args(Angle)[1]


class AxisSpec(StrictModel):
    """One axis of a sweep file: a field path and its values (a list or a range mapping)."""

    field: str
    values: Any

    @field_validator("values")
    @classmethod
    def _list_or_range(cls, value: Any) -> Any:
        if not isinstance(value, list | dict):
            raise ValueError("must be a list of values or a range {start, stop, num} or "
                             f"{{start, stop, step}}, got {value!r}")
        return value


class SweepSpec(StrictModel):
    """The sweep file as written (see the module docstring); :func:`load_sweep` expands it."""

    name: str = ""
    base: Any
    combine: Literal["product", "zip"] = "product"
    axes: Annotated[list[AxisSpec], Field(min_length=1)]
    variants: list[Any] | None = None
    simulate: bool = False

    @field_validator("base")
    @classmethod
    def _path_or_mapping(cls, value: Any) -> Any:
        if not isinstance(value, str | dict):
            raise ValueError("must be the path of a problem file (relative to the sweep file) or "
                             f"a problem mapping, got {value!r}")
        return value


@dataclass(frozen=True)
class SweepAxis:
    """An expanded axis: ``values`` as the problem holds them (angles in rad, SI units)."""

    field: str
    values: tuple[Any, ...]
    angle: bool

    @property
    def label(self) -> str:
        """Axis label for figures: the field and its unit (angles plotted in degrees)."""
        if self.angle:
            return f"{self.field} [deg]"
        last = field_path_steps(self.field)[-1]
        unit = FIELD_UNITS.get(self.field, FIELD_UNITS.get(str(last), ""))
        return f"{self.field} [{unit}]" if unit else self.field


@dataclass(frozen=True)
class Sweep:
    """A validated, expanded sweep: the problem of every point and variant, ready to run.

    ``positions[i]`` holds point i's index into each axis; ``problems[(variant, i)]`` its problem.
    Points are numbered in C order of the axes (the last axis fastest) for ``product``.
    """

    name: str
    source: str
    base: JumpProblem
    combine: str
    axes: tuple[SweepAxis, ...]
    variants: tuple[PlanVariant, ...]
    positions: tuple[tuple[int, ...], ...]
    problems: dict[tuple[str, int], JumpProblem]
    simulate: bool = False

    @property
    def point_count(self) -> int:
        return len(self.positions)

    def tasks(self) -> list[tuple[str, int]]:
        """Every (variant name, point index) to run, variant by variant."""
        return [(variant.name, index) for variant in self.variants
                for index in range(self.point_count)]

    def values(self, index: int) -> dict[str, Any]:
        """The swept values of point ``index``, by field path."""
        return {axis.field: axis.values[k] for axis, k in zip(self.axes, self.positions[index],
                                                              strict=True)}

    def chain(self, variant: str, index: int) -> tuple[tuple[Any, ...], int]:
        """The continuation chain of a task and its position along the first axis.

        Points of one variant that differ only in the first axis form a chain (for ``zip``, all
        points of the variant); an optimizer solve starts from a finished neighbour in its chain.
        """
        positions = self.positions[index]
        if self.combine == "zip":
            return (variant,), positions[0]
        return (variant, *positions[1:]), positions[0]

    def digest(self) -> str:
        """A hash of every task's problem: two sweeps with equal digests run the same problems."""
        payload = json.dumps([[name, index, self.problems[(name, index)].digest()]
                              for name, index in self.tasks()])
        return hashlib.sha256(payload.encode()).hexdigest()[:16]

    def describe(self) -> dict[str, Any]:
        """Plain data describing the sweep (for the output folder's ``sweep.json``)."""
        return {"name": self.name, "source": self.source, "combine": self.combine,
                "axes": [{"field": a.field, "values": list(a.values), "angle": a.angle}
                         for a in self.axes],
                "variants": [v.model_dump(mode="json") for v in self.variants],
                "simulate": self.simulate,
                "points": self.point_count, "digest": self.digest(),
                "base_problem": self.base.to_data()}


# -- axis values --------------------------------------------------------------------------------
def _member_models(annotation: Any) -> list[Any]:
    """The alternatives of a union annotation (or the annotation itself)."""
    if get_origin(annotation) in (Union, types.UnionType):
        return [arg for arg in get_args(annotation) if arg is not type(None)]
    return [annotation]


def is_angle_field(path: str) -> bool:
    """Whether the problem field at ``path`` is an angle (accepts ``"pi/18"``, ``"10 deg"``)."""
    annotation: Any = JumpProblem
    metadata: tuple[Any, ...] = ()
    for step in field_path_steps(path):
        if get_origin(annotation) is Annotated:
            annotation = get_args(annotation)[0]
        candidates = _member_models(annotation)
        if isinstance(step, ItemName):      # links[knee]: every link has the same schema
            step = 0
        if isinstance(step, int):
            container = next((c for c in candidates if get_origin(c) in (tuple, list)), None)
            if container is None:
                return False
            args = get_args(container)
            item = args[0] if get_origin(container) is list or args[-1] is Ellipsis else args[step]
            annotation, metadata = item, ()
        else:
            model = next((c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)
                          and step in c.model_fields), None)
            if model is None:
                return False
            info = model.model_fields[step]
            annotation, metadata = info.annotation, tuple(info.metadata)
    if get_origin(annotation) is Annotated:
        metadata += get_args(annotation)[1:]
    return _ANGLE_MARKER in metadata


def _range_number(value: Any, angle: bool, where: str) -> float:
    if angle:
        try:
            return parse_angle(value)
        except ValueError as exc:
            raise ProblemError(f"{where}: {exc}") from None
    if isinstance(value, str):          # YAML 1.1 reads 1e-3 (no dot) as text
        try:
            value = float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ProblemError(f"{where}: must be a finite number (this field is not an angle, so "
                           f"angle strings are not accepted), got {value!r}")
    return value


def range_values(spec: dict[str, Any], angle: bool, where: str) -> list[Any]:
    """The values of a range ``{start, stop, num}`` (``num`` evenly spaced values, both ends
    included) or ``{start, stop, step}`` (start + k·step up to stop, stop included when it falls
    on the grid); ``where`` names the key in messages."""
    if set(spec) not in _RANGE_KEYS:
        raise ProblemError(f"{where}: a range needs the keys start, stop and num (or start, stop "
                           f"and step), got {sorted(spec)}")
    start = _range_number(spec["start"], angle, f"{where}.start")
    stop = _range_number(spec["stop"], angle, f"{where}.stop")
    if "num" in spec:
        num = spec["num"]
        if isinstance(num, bool) or not isinstance(num, int):
            raise ProblemError(f"{where}.num: must be a whole number of values, got {num!r}")
        if num < 1:
            raise ProblemError(f"{where}.num: the axis is empty: num must be at least 1, got {num}")
        if num > MAX_AXIS_VALUES:
            raise ProblemError(f"{where}.num: {num} values; an axis may have at most "
                               f"{MAX_AXIS_VALUES}")
        return np.linspace(start, stop, num).tolist() if num > 1 else [start]
    if angle and isinstance(spec["step"], int | float) and not isinstance(spec["step"], bool) \
            and any(isinstance(spec[key], str) for key in ("start", "stop")):
        raise ProblemError(f"{where}.step: {spec['step']!r} is a bare number, so radians, while "
                           f"start {spec['start']!r} and stop {spec['stop']!r} are written as "
                           f"angles: write the step as an angle too, e.g. '{spec['step']} deg'")
    step = _range_number(spec["step"], angle, f"{where}.step")
    if step == 0 or (stop - start) * step < 0:
        raise ProblemError(f"{where}.step: the axis is empty: step {step!r} does not lead from "
                           f"start {start!r} to stop {stop!r}")
    ratio = (stop - start) / step
    if not ratio < MAX_AXIS_VALUES:
        raise ProblemError(f"{where}.step: {step!r} from {start!r} to {stop!r} makes more than "
                           f"{MAX_AXIS_VALUES} values, the most an axis may have")
    count = int(math.floor(ratio + 1e-9)) + 1
    values = [start + k * step for k in range(count)]
    if all(isinstance(v, int) for v in (start, stop, step)):
        return [int(v) for v in values]
    return values


def _axis_raw_values(axis: AxisSpec, angle: bool, where: str) -> list[Any]:
    values = (list(axis.values) if isinstance(axis.values, list)
              else range_values(axis.values, angle, f"{where}.values"))
    if not values:
        raise ProblemError(f"{where}.values: the axis {axis.field!r} is empty: give at least one "
                           "value")
    if len(values) > MAX_AXIS_VALUES:
        raise ProblemError(f"{where}.values: {len(values)} values; an axis may have at most "
                           f"{MAX_AXIS_VALUES}")
    return values


# -- loading ------------------------------------------------------------------------------------
def _resolve_variants(spec: SweepSpec, source: str) -> tuple[PlanVariant, ...]:
    if spec.variants is None:
        return STANDARD_VARIANTS
    if not spec.variants:
        raise ProblemError(f"{source}: variants: the list is empty; leave it out to run "
                           f"{[v.name for v in STANDARD_VARIANTS]}")
    standard = {v.name: v for v in STANDARD_VARIANTS}
    variants = []
    for k, item in enumerate(spec.variants):
        where = f"{source}: variants[{k}]"
        if isinstance(item, str):
            if item not in standard:
                raise ProblemError(f"{where}: unknown variant {item!r}; standard variants are "
                                   f"{sorted(standard)} (or give a mapping {{name, overrides}})")
            variants.append(standard[item])
        else:
            variants.append(validate(PlanVariant, item, where))
    names = [v.name for v in variants]
    if len(set(names)) != len(names):
        raise ProblemError(f"{source}: variants: names must be unique, got {names}")
    return tuple(variants)


def _base_problem(spec: SweepSpec, source: str, base_dir: Path) -> JumpProblem:
    if isinstance(spec.base, str):
        try:
            return load_problem(spec.base if is_builtin_name(spec.base) else base_dir / spec.base)
        except ProblemError as exc:
            raise ProblemError(f"{source}: base: {exc}") from None
    return problem_from_data(spec.base, f"{source}: base", base_dir=base_dir)


def _expand_axes(spec: SweepSpec, base: JumpProblem, variants: tuple[PlanVariant, ...],
                 source: str) -> tuple[tuple[SweepAxis, ...], list[list[Any]]]:
    """The axes with validated values, and the values as written (for the overrides)."""
    axes, raw_values, fields = [], [], set()
    overridden: dict[str, str] = {}
    for variant in variants:
        for path in variant.overrides:
            overridden.setdefault(path, variant.name)
    for i, axis in enumerate(spec.axes):
        where = f"{source}: axes[{i}]"
        field_value(base, axis.field, f"{where}.field")       # the path must exist
        if axis.field in fields:
            raise ProblemError(f"{where}.field: {axis.field!r} is already swept by another axis")
        if axis.field in overridden:
            raise ProblemError(f"{where}.field: {axis.field!r} is set by variant "
                               f"{overridden[axis.field]!r}; sweep another field or drop it there")
        fields.add(axis.field)
        angle = is_angle_field(axis.field)
        raw = _axis_raw_values(axis, angle, where)
        validated = []
        for k, value in enumerate(raw):
            problem = with_overrides(base, {axis.field: value},
                                     source=f"{where}.values[{k}] = {value!r}")
            validated.append(field_value(problem, axis.field))
        axes.append(SweepAxis(field=axis.field, values=tuple(validated), angle=angle))
        raw_values.append(raw)
    return tuple(axes), raw_values


def _positions(axes: tuple[SweepAxis, ...], combine: str, source: str) -> list[tuple[int, ...]]:
    lengths = [len(axis.values) for axis in axes]
    if combine == "product":
        if math.prod(lengths) > MAX_POINTS:
            raise ProblemError(f"{source}: axes: the grid has {math.prod(lengths)} points "
                               f"({' × '.join(map(str, lengths))}); a sweep may have at most "
                               f"{MAX_POINTS}")
        return list(itertools.product(*(range(n) for n in lengths)))
    if len(set(lengths)) != 1:
        raise ProblemError(f"{source}: combine: zip needs axes of equal length, got "
                           + ", ".join(f"{a.field}: {n}" for a, n in zip(axes, lengths, strict=True)))
    return [(k,) * len(axes) for k in range(lengths[0])]


def sweep_from_data(data: Any, source: str = "sweep", base_dir: Path | None = None) -> Sweep:
    """Validate and expand a sweep mapping; ``base_dir`` resolves a relative ``base`` path.

    Builds and validates the problem of every point and variant, so that any bad value is
    reported here, before any work starts.
    """
    if not isinstance(data, dict):
        raise ProblemError(f"{source}: a sweep must be a mapping of keys to values")
    spec = validate(SweepSpec, data, source)
    base_dir = Path(base_dir) if base_dir is not None else Path.cwd()
    base = _base_problem(spec, source, base_dir)
    variants = _resolve_variants(spec, source)
    axes, raw_values = _expand_axes(spec, base, variants, source)
    positions = _positions(axes, spec.combine, source)
    problems: dict[tuple[str, int], JumpProblem] = {}
    for index, point in enumerate(positions):
        overrides = {axis.field: raw[k] for axis, raw, k in zip(axes, raw_values, point, strict=True)}
        described = ", ".join(f"{field} = {value!r}" for field, value in overrides.items())
        problem = with_overrides(base, overrides, source=f"{source}: point {index} ({described})")
        for variant in variants:
            try:
                problems[(variant.name, index)] = variant.apply(problem)
            except ProblemError as exc:
                raise ProblemError(f"{source}: point {index} ({described}): {exc}") from None
    return Sweep(name=spec.name or Path(source).stem, source=source, base=base,
                 combine=spec.combine, axes=axes, variants=variants, positions=tuple(positions),
                 problems=problems, simulate=spec.simulate)


def load_sweep(path: str | Path) -> Sweep:
    """Load, expand and validate a sweep file (paths in it are relative to the file)."""
    path = Path(path)
    return sweep_from_data(load_yaml_mapping(path, "sweep"), str(path), base_dir=path.parent)
