"""``jumpopt validate FILE…`` and ``jumpopt list``: check input files without solving; name the
built-in problems.

A file is a sweep file when its mapping has ``axes`` (validated with every point's problem,
:func:`jumpopt.sweep.load_sweep`), else a problem file (:func:`jumpopt.problem.load_problem`);
built-in names (``paper:case01``) are accepted like files.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .catalog import GROUPS, builtin_problems, description, is_builtin_name
from .errors import JumpoptError
from .validation import load_yaml_mapping


def validate_file(reference: str) -> str:
    """One line describing a valid file; raises :class:`JumpoptError` naming what is wrong."""
    from .problem import load_problem

    if not is_builtin_name(reference):
        data = load_yaml_mapping(Path(reference), "problem or sweep")
        if "axes" in data:
            from .sweep import load_sweep

            sweep = load_sweep(Path(reference))
            return (f"sweep {sweep.name!r}: {sweep.point_count} points x {len(sweep.variants)} "
                    "variants, every problem valid")
    problem = load_problem(reference)
    return (f"problem {problem.name or '(unnamed)'!r}: method {problem.method}, robot "
            f"{problem.robot.name!r}, tilt {problem.tilt:.6g} rad, phases {list(problem.phases)}")


def run_validate(args: argparse.Namespace) -> int:
    """Exit 0 when every file is valid, 2 when one is not (each bad file gets one line)."""
    bad = 0
    for reference in args.files:
        try:
            print(f"{reference}: ok: {validate_file(reference)}")
        except JumpoptError as exc:
            print(f"jumpopt: error: {exc}", file=sys.stderr)
            bad += 1
        except OSError as exc:
            print(f"jumpopt: error: {exc.filename or reference}: {exc.strerror}",
                  file=sys.stderr)
            bad += 1
    return 2 if bad else 0


def run_list(args: argparse.Namespace) -> int:
    problems = builtin_problems()
    for group, meaning in GROUPS.items():
        print(f"{group}: {meaning}")
        for name, path in problems.items():
            if name.startswith(f"{group}:"):
                print(f"  {name:22s} {description(path)}")
    print("Use a name wherever a problem file is expected, e.g. `jumpopt solve paper:case03 "
          "--out out/case03`; `jumpopt init FILE --from NAME` copies one to edit.")
    return 0
