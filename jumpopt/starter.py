"""``jumpopt init``: a commented starter problem file with every field, its unit and default.

:func:`starter_text` writes every field of :func:`jumpopt.schema_docs.problem_fields` as YAML,
each with a comment giving its unit, constraint and meaning, nested settings as nested mappings.
The values are the defaults, or those of a problem (``--from paper:case03``); the file validates
as it is (tested), so a user edits values rather than looking up keys.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import yaml

from .errors import ProblemError
from .fileio import write_text
from .problem import JumpProblem, load_problem
from .robot import load_robot
from .schema_docs import FieldDoc, problem_fields

#: The values of the required fields in a starter written without ``--from``.
STARTER_VALUES: dict[str, Any] = {"name": "my_jump", "robot": "miyadaira2018",
                                  "takeoff_velocity": 0.5}


def _scalar(value: Any) -> str:
    """One YAML value on one line (flow style for lists and mappings)."""
    text = yaml.safe_dump(value, default_flow_style=True, allow_unicode=True, width=10_000)
    return text.strip().removesuffix("...").strip()


def _comment(row: FieldDoc) -> str:
    parts = [f"[{row.unit}]" if row.unit and row.unit != "1" else "",
             row.constraint, row.meaning]
    if row.default not in ("required", "(see its fields)"):
        parts.append(f"default {row.default}")
    return "  # " + "; ".join(p for p in parts if p)


def _robot_value(problem: JumpProblem | None) -> Any:
    """The ``robot:`` entry: the built-in robot's name when the problem's robot is it."""
    if problem is None or problem.robot == load_robot("miyadaira2018"):
        return "miyadaira2018"
    return problem.robot.model_dump(mode="json")


def starter_text(problem: JumpProblem | None = None, origin: str = "") -> str:
    """The text of a starter problem file: the defaults, or the values of ``problem``."""
    values = problem.to_data() if problem is not None else {}
    lines = ["# A jumpopt problem file: every field, with its unit, constraint and default.",
             "# Angles in radians or strings such as 'pi/18' or '10 deg'; SI units elsewhere.",
             "# The field reference: docs/reference.md. Check it with `jumpopt validate FILE`.",
             f"# Values from {origin}." if origin else "# Values: the defaults."]
    for row in problem_fields():
        if row.path == "overrides":
            lines += ["# overrides:                  # field paths set after loading, e.g.",
                      "#   robot.links[knee].limits.torque: 1.0"]
            continue
        depth = row.path.count(".")
        key = row.path.rsplit(".", 1)[-1]
        indent = "  " * depth
        if depth and _unset(problem, values, row.path.rsplit(".", 1)[0]):
            # a key of a form the field above may take (collocation.tilt_scenarios), unset here
            lines.append(f"{indent}# {key}:{_comment(row)}")
            continue
        if row.model:
            lines.append(f"{indent}{key}:{_comment(row)}")
            continue
        if row.path == "robot":
            value = _robot_value(problem)
        elif problem is not None:
            value = _lookup(values, row.path)
        elif row.path in STARTER_VALUES:
            value = STARTER_VALUES[row.path]
        else:
            value = yaml.safe_load(json.dumps(_plain_default(row)))
        lines.append(f"{indent}{key}: {_scalar(value)}{_comment(row)}")
    return "\n".join(lines) + "\n"


def _unset(problem: JumpProblem | None, values: dict[str, Any], path: str) -> bool:
    """Whether the field at ``path`` is null in ``problem`` (in the defaults without one)."""
    if problem is None:
        from .problem import problem_from_data

        values = problem_from_data(dict(STARTER_VALUES), "starter").to_data()
    return _lookup(values, path) is None


def _lookup(data: dict[str, Any], path: str) -> Any:
    node: Any = data
    for step in path.split("."):
        node = node[step]
    return node


def _plain_default(row: FieldDoc) -> Any:
    """A field's default as plain data, from a problem built with the starter values."""
    from .problem import problem_from_data

    problem = problem_from_data(dict(STARTER_VALUES), "starter")
    value = _lookup(problem.to_data(), row.path)
    return value


def run_init(args: argparse.Namespace) -> int:
    """``jumpopt init FILE [--from NAME] [--force]``."""
    path = Path(args.file)
    if path.exists() and not args.force:
        raise ProblemError(f"{path}: already exists; choose another name or add --force")
    problem = load_problem(args.source) if args.source else None
    text = starter_text(problem, args.source or "")
    write_text(path, text)
    print(f"starter problem written to {path}: edit it, then `jumpopt validate {path}` and "
          f"`jumpopt solve {path} --out DIR`")
    return 0
