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


#: The largest input file read [bytes]: robot, problem and sweep files are a few kB.
MAX_FILE_BYTES = 1_000_000
#: The deepest nesting of mappings and lists in an input file.
MAX_DEPTH = 50
#: The most values (every mapping, list and scalar, each alias counted as what it stands for) and
#: characters of scalar text that a file may expand to: an alias bomb is refused before anything
#: is built from it.
MAX_EXPANDED_NODES = 100_000
MAX_EXPANDED_CHARS = 2_000_000
#: An error message is cut to this many characters (a value quoted in it may be long).
MAX_MESSAGE = 400
#: The YAML parser: libyaml's (C) where PyYAML was built with it, else the pure-Python one (the
#: same events, nodes, marks and errors; the C one reads a problem file about 10 times faster).
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _short(text: str, limit: int = 120) -> str:
    """``text`` cut to ``limit`` characters (with an ellipsis and the full length)."""
    return text if len(text) <= limit else f"{text[:limit]}… ({len(text)} characters)"


def _line(node_or_event: Any) -> int:
    return node_or_event.start_mark.line + 1


def _check_depth(text: str, path: Path) -> None:
    """Refuse nesting deeper than :data:`MAX_DEPTH` (read as events, without recursion)."""
    loader = _LOADER(text)
    depth = 0
    try:
        while loader.check_event():
            event = loader.get_event()
            if isinstance(event, yaml.MappingStartEvent | yaml.SequenceStartEvent):
                depth += 1
                if depth > MAX_DEPTH:
                    raise ProblemError(f"{path}: line {_line(event)}: nested deeper than "
                                       f"{MAX_DEPTH} levels of mappings and lists")
            elif isinstance(event, yaml.MappingEndEvent | yaml.SequenceEndEvent):
                depth -= 1
    except yaml.MarkedYAMLError as exc:
        # libyaml 0.2.5 and later refuse nesting beyond 1000 levels while scanning ahead, before
        # the events above reach the cap: the same refusal, in the same words
        if "maximum nesting depth" not in str(exc) or exc.problem_mark is None:
            raise
        raise ProblemError(f"{path}: line {exc.problem_mark.line + 1}: nested deeper than "
                           f"{MAX_DEPTH} levels of mappings and lists") from None
    finally:
        loader.dispose()


def _check_nodes(root: yaml.Node, path: Path) -> None:
    """Refuse duplicate keys (naming their line), recursive aliases, and a document expanding
    (aliases counted as what they stand for) past the caps; linear in the distinct nodes."""
    sizes: dict[int, tuple[int, int]] = {}
    open_nodes: set[int] = set()

    def size(node: yaml.Node) -> tuple[int, int]:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in open_nodes:
            raise ProblemError(f"{path}: line {_line(node)}: an alias refers to a value that "
                               "contains it (a recursive structure)")
        if isinstance(node, yaml.ScalarNode):
            sizes[key] = (1, len(node.value))
            return sizes[key]
        open_nodes.add(key)
        if isinstance(node, yaml.MappingNode):
            children = [item for pair in node.value for item in pair]
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if isinstance(key_node, yaml.ScalarNode) and key_node.tag != "tag:yaml.org,2002:merge":
                    name = (key_node.tag, key_node.value)
                    if name in seen:
                        raise ProblemError(f"{path}: line {_line(key_node)}: duplicate key "
                                           f"{_short(repr(key_node.value))} (first on line "
                                           f"{seen[name]}): each key may appear once")
                    seen[name] = _line(key_node)
        else:
            children = list(node.value)
        nodes, chars = 1, 0
        for child in children:
            n, c = size(child)
            nodes, chars = nodes + n, chars + c
        open_nodes.discard(key)
        sizes[key] = (nodes, chars)
        if nodes > MAX_EXPANDED_NODES or chars > MAX_EXPANDED_CHARS:
            raise ProblemError(f"{path}: line {_line(node)}: expands to more than "
                               f"{MAX_EXPANDED_NODES} values or {MAX_EXPANDED_CHARS} characters "
                               "(aliases counted as what they repeat); is it an alias bomb?")
        return sizes[key]

    size(root)


def parse_yaml(text: str, path: Path) -> Any:
    """The data of one YAML document, checked against the caps above before it is built."""
    _check_depth(text, path)
    loader = _LOADER(text)
    try:
        root = loader.get_single_node()
        if root is None:
            return None
        _check_nodes(root, path)
        return loader.construct_document(root)
    finally:
        loader.dispose()


def load_yaml_mapping(path: Path, what: str) -> dict[str, Any]:
    """Read ``path`` as a YAML mapping; ``what`` names the kind of file in messages.

    Refuses a file over :data:`MAX_FILE_BYTES`, nesting over :data:`MAX_DEPTH`, duplicate keys and
    aliases that expand past :data:`MAX_EXPANDED_NODES` values, before anything is built.
    """
    path = Path(path)
    if not path.is_file():
        raise ProblemError(f"{path}: {what} file not found")
    try:
        with open(path, "rb") as stream:
            raw = stream.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ProblemError(f"{path}: cannot read the {what} file: {exc.strerror}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ProblemError(f"{path}: a {what} file may hold at most {MAX_FILE_BYTES} bytes; this "
                           "one is larger")
    try:
        data = parse_yaml(raw.decode("utf-8"), path)
    except yaml.YAMLError as exc:
        raise ProblemError(_short(f"{path}: not valid YAML: {exc}", MAX_MESSAGE)) from None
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
    if kind == "finite_number":
        message = f"must be a finite number, got {_short(repr(error.get('input')))}"
    text = f"{where}: {message}" if where else message   # model-level checks name their fields
    return _short(text, MAX_MESSAGE)


def validate(schema: type[Model], data: Any, source: str,
             context: dict[str, Any] | None = None) -> Model:
    """Validate ``data`` against ``schema``; raise one readable :class:`ProblemError` naming ``source``.

    ``context`` is passed to the validators (e.g. the folder relative paths are resolved against).
    """
    try:
        return schema.model_validate(data, context=context)
    except ValidationError as exc:
        lines = [_format_error(error) for error in exc.errors(include_url=False)[:5]]
        raise ProblemError(f"{source}: " + "; ".join(lines)) from None


def check_tilt(value: float) -> float:
    """A plane's tilt φ [rad] must satisfy |φ| < π/2; a bare number over that is a unit mistake."""
    if not abs(value) < math.pi / 2:
        raise ValueError(f"{value!r} rad is not a tilt a foot can stand on (|φ| < π/2); "
                         "a bare number is in radians: write e.g. '10 deg' for degrees")
    return value
