"""The ``jumpopt`` command: a thin layer over the Python API.

Exit codes: 0 success; 1 the planner ran but failed (e.g. the solver did not converge);
2 bad input (a malformed or impossible problem, a missing file), with one message naming the cause.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from . import __version__
from .errors import JumpoptError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def _solve(args: argparse.Namespace) -> int:
    from .planners import make_planner
    from .problem import load_problem, with_overrides

    problem = load_problem(Path(args.problem))
    if args.verbose:
        problem = with_overrides(problem, {"collocation.verbose": True}, str(args.problem))
    result = make_planner(problem.method).solve(problem)
    result.write(args.out)
    metrics = result.metrics
    print(f"{result.method}: {result.status}; take-off {metrics.takeoff_time:.6f} s, "
          f"peak torque [N·m] " + ", ".join(f"{k} {v:+.4f}" for k, v in
                                           metrics.peak_torque.to_dict().items())
          + f"; written to {args.out}")
    if not result.success:
        print(f"jumpopt: {result.message}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce, write_reproduction

    reproduction = reproduce()
    folder = write_reproduction(reproduction, args.out)
    print(f"Tables II-IV reproduced in {folder}: paper sampling within "
          f"{100 * reproduction.max_error('table3', 'paper'):.2f} % (Table III) and "
          f"{100 * reproduction.max_error('table4', 'paper'):.2f} % (Table IV); see report.md")
    return EXIT_OK


def _sweep(args: argparse.Namespace) -> int:
    from .sweep import run_sweep

    result = run_sweep(Path(args.sweep), args.out, workers=args.workers, executor=args.executor,
                       scheduler=args.scheduler, warm_start=not args.cold, progress=not args.quiet,
                       figures=not args.no_figures)
    counts = result.counts()
    print(f"{result.sweep.name}: {result.sweep.point_count} points x {len(result.sweep.variants)} "
          "variants: " + ", ".join(f"{counts[o]} {o}" for o in counts)
          + f"; sweep.csv, report.md{'' if args.no_figures else ' and figures'} in {args.out}")
    if not result.complete:
        print(f"jumpopt: {counts['crash']} point(s) crashed (tracebacks in their point.json); "
              "run the same command again to retry them", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jumpopt", description="Plan the squat jump of a 3-DOF leg on an inclined plane.")
    parser.add_argument("--version", action="version", version=f"jumpopt {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)

    solve = commands.add_parser("solve", help="plan one problem file and write its result folder")
    solve.add_argument("problem", help="problem YAML file")
    solve.add_argument("--out", required=True, help="result folder to write")
    solve.add_argument("--verbose", action="store_true", help="show the NLP solver's output")
    solve.set_defaults(run=_solve)

    reproduce = commands.add_parser("reproduce", help="reproduce the paper's Tables II-IV")
    reproduce.add_argument("--out", default="results/paper_reproduction",
                           help="folder for table2.csv, table3.csv, table4.csv and report.md")
    reproduce.set_defaults(run=_reproduce)

    sweep = commands.add_parser("sweep", help="run a sweep file: many problems, several planners")
    sweep.add_argument("sweep", help="sweep YAML file")
    sweep.add_argument("--out", required=True,
                       help="output folder (run again into the same folder to resume)")
    sweep.add_argument("--workers", type=_positive_int, default=None,
                       help="worker processes (default: one per core)")
    sweep.add_argument("--executor", choices=("process", "dask", "serial"), default="process",
                       help="process pool (default), Dask cluster, or this process")
    sweep.add_argument("--scheduler", default=None,
                       help="address of a Dask scheduler, e.g. tcp://host:8786 (implies dask)")
    sweep.add_argument("--cold", action="store_true",
                       help="no warm starts: every solve starts cold")
    sweep.add_argument("--no-figures", action="store_true", help="write no figures")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    sweep.set_defaults(run=_sweep)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``jumpopt`` console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    run: Callable[[argparse.Namespace], int] = args.run
    try:
        return run(args)
    except JumpoptError as exc:
        print(f"jumpopt: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        print(f"jumpopt: error: {exc.filename or ''}: {exc.strerror}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
