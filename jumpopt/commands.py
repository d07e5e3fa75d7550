"""The toolkit's commands, registered on the ``jumpopt`` parser: list, validate, init, reference,
export-plan. Each runs a function of its own module, imported only when the command runs, so
``jumpopt --help`` stays light."""

from __future__ import annotations

import argparse
from importlib import import_module

_EXAMPLES = argparse.RawDescriptionHelpFormatter


def _lazy(module: str, function: str):
    """A ``run(args)`` that imports ``jumpopt.MODULE`` and calls its ``FUNCTION(args)``."""
    def run(args: argparse.Namespace) -> int:
        return getattr(import_module(f"jumpopt.{module}"), function)(args)

    return run


def register(commands) -> None:
    """Add the toolkit's subcommands to the ``commands`` subparsers of the jumpopt parser."""
    listing = commands.add_parser(
        "list", help="list the built-in problems (paper:case01 ... paper:case10, ...)",
        description="List the problems that ship with jumpopt; any command that takes a problem "
        "file takes one of these names.", formatter_class=_EXAMPLES,
        epilog="example:\n  jumpopt list\n  jumpopt solve paper:case03 --out out/case03")
    listing.set_defaults(run=_lazy("validate_files", "run_list"))

    check = commands.add_parser(
        "validate", help="check problem and sweep files without solving (exit 0 valid, 2 not)",
        description="Check problem and sweep files (and built-in names) without solving: each "
        "valid file gets one line, each bad one a message naming the file, the key and the fix.",
        epilog="example:\n  jumpopt validate my_jump.yaml problems/sweeps/paper_tilt.yaml",
        formatter_class=_EXAMPLES)
    check.add_argument("files", nargs="+", help="problem or sweep files, or built-in names")
    check.set_defaults(run=_lazy("validate_files", "run_validate"))

    init = commands.add_parser(
        "init", help="write a commented starter problem file (every field, unit and default)",
        description="Write a commented starter problem file with every field, its unit, "
        "constraint and default.", formatter_class=_EXAMPLES,
        epilog="example:\n  jumpopt init my_jump.yaml --from paper:case03")
    init.add_argument("file", help="problem file to write (refused if it exists, unless --force)")
    init.add_argument("--from", dest="source", default=None, metavar="NAME",
                      help="start from this problem's values: a built-in name (jumpopt list) or "
                      "a problem file (default: the defaults)")
    init.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    init.set_defaults(run=_lazy("starter", "run_init"))

    reference = commands.add_parser(
        "reference", help="write docs/reference.md (every field, column and key with its unit)",
        description="Write the field reference generated from the schemas and result writers.",
        epilog="example:\n  jumpopt reference --check", formatter_class=_EXAMPLES)
    reference.add_argument("--check", action="store_true",
                           help="exit 1 when the page differs from what the code generates")
    reference.add_argument("--out", default=None, help="page to write (default docs/reference.md)")
    reference.set_defaults(run=_lazy("reference", "run"))

    export = commands.add_parser(
        "export-plan", help="write a result's plan on a controller's fixed-rate grid (CSV or JSON)",
        description="Sample a result's plan at HZ from t = 0 to the end of its last phase: t, "
        "phase, joint angles, rates and feed-forward torques from the plan's own interpolant, "
        "with a header (robot, tilt, joint order, units, the PD gains `jumpopt simulate` uses).",
        epilog="example:\n  jumpopt solve optimized:case01 --out out/opt01\n  jumpopt export-plan "
        "out/opt01 --rate 1000 --out opt01_1kHz.csv", formatter_class=_EXAMPLES)
    export.add_argument("result", help="result folder (trajectory.csv + summary.json)")
    export.add_argument("--rate", type=float, required=True,
                        help="controller rate HZ, 0 < HZ <= 100000 [Hz]")
    export.add_argument("--out", required=True, help="file to write")
    export.add_argument("--format", choices=("csv", "json"), default=None,
                        help="csv (default; header as # lines) or json (default for a .json --out)")
    export.set_defaults(run=_lazy("planexport", "run_export_plan"))
