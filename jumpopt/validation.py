"""Shared plumbing for validated input files: YAML loading, angle fields, readable errors.

Every file jumpopt reads (robot, problem, sweep) goes through :func:`load_yaml_mapping` and
:func:`validate`, so that every bad input gives one message of the form
``path/to/file.yaml: key.path: what is wrong`` and is raised as a :class:`~jumpopt.errors.ProblemError`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, TypeVar

import yaml
from pydantic import BaseModel, BeforeValidator, ConfigDict, ValidationError

from .angles import parse_angle
from .errors import ProblemError

Model = TypeVar("Model", bound=BaseModel)


def _angle(value: object) -> float:
    return parse_angle(value)


#: A float field given in radians or as an angle string (see :mod:`jumpopt.angles`).
Angle = Annotated[float, BeforeValidator(_angle)]


class StrictModel(BaseModel):
    """Base of every input schema: unknown keys, NaN and infinity are errors; instances are frozen."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


def load_yaml_mapping(path: Path, what: str) -> dict[str, Any]:
    """Read ``path`` as a YAML mapping; ``what`` names the kind of file in messages."""
    if not path.is_file():
        raise ProblemError(f"{path}: {what} file not found")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ProblemError(f"{path}: not valid YAML: {exc}") from None
    except UnicodeDecodeError:
        raise ProblemError(f"{path}: not a UTF-8 text file") from None
    if not isinstance(data, dict):
        raise ProblemError(f"{path}: a {what} file must be a YAML mapping of keys to values")
    return data


def _format_location(loc: tuple[Any, ...]) -> str:
    parts = []
    for item in loc:
        if isinstance(item, int):
            parts.append(f"[{item}]")
        else:
            parts.append(("." if parts else "") + str(item))
    return "".join(parts)


def _format_error(error: dict[str, Any]) -> str:
    loc = tuple(part for part in error["loc"] if not str(part).startswith("function-"))
    kind = error["type"]
    where = _format_location(loc)
    if kind == "extra_forbidden":
        return f"{where}: unknown key (check its spelling; every field is listed in docs/reference.md)"
    if kind == "missing":
        return f"{where}: required key is missing"
    message = error["msg"]
    for prefix in ("Value error, ", "Assertion failed, "):
        if message.startswith(prefix):
            message = message[len(prefix):]
    if kind in ("finite_number",) or "nan" in str(error.get("input", "")).lower():
        message = f"must be a finite number, got {error.get('input')!r}"
    return f"{where}: {message}" if where else message   # model-level checks name their fields


def validate(schema: type[Model], data: Any, source: str,
             context: dict[str, Any] | None = None) -> Model:
    """Validate ``data`` against ``schema``; raise one readable :class:`ProblemError` naming ``source``.

    ``context`` is passed to the validators (e.g. the folder relative paths are resolved against).
    """
    try:
        return schema.model_validate(data, context=context)
    except ValidationError as exc:
        lines = [_format_error(error) for error in exc.errors()]
        raise ProblemError(f"{source}: " + "; ".join(lines)) from None


def check_tilt(value: float) -> float:
    """A plane's tilt φ [rad] must satisfy |φ| < π/2; a bare number over that is a unit mistake."""
    if not abs(value) < math.pi / 2:
        raise ValueError(f"{value!r} rad is not a tilt a foot can stand on (|φ| < π/2); "
                         "a bare number is in radians: write e.g. '10 deg' for degrees")
    return value
