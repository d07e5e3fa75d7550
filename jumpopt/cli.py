"""The ``jumpopt`` command: a thin layer over the Python API.

Exit codes: 0 success (every plan keeps every check of its verdict); 1 the planner ran but failed
(e.g. the solver did not converge); 2 bad input or usage (a malformed or impossible problem, a
missing or damaged file, a write that failed), with one line naming the file and the cause; 3
planned, but the plan violates a check of its verdict (:mod:`jumpopt.verdict`; the violations are
listed); 4 an internal error (a bug), with the path of a log file holding its traceback. See
docs/files.md.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

from . import __version__
from . import commands as toolkit
from .errors import JumpoptError, ProblemError, ResultError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_VIOLATES = 0, 1, 2, 3
#: A bug in jumpopt (an exception it did not expect): one line and the path of a log file.
EXIT_INTERNAL = 4
#: Set to ``__all__`` for a command's process where the environment does not set it: pydantic then
#: loads no plugins. Its search for them reads the entry points of every installed distribution,
#: 38 ms of each process here, for models that are jumpopt's own and that no plugin serves; the
#: variable set to anything else (``PYDANTIC_DISABLE_PLUGINS=`` loads them all) is kept.
PLUGINS_VARIABLE = "PYDANTIC_DISABLE_PLUGINS"
#: Bounds of ``simulate --timestep`` [s]: MuJoCo's step, 10 times finer to 100 times coarser
#: than the default 1e-4 s.
MIN_TIMESTEP, MAX_TIMESTEP = 1e-5, 1e-2
EXIT_CODES_HELP = """exit codes:
  0  ok: planned, and every plan keeps every check of its verdict (joint torque, speed and
     position limits, actuator envelope, friction, ZMP on the sole, N >= 0, flight clearance,
     touchdown attitude and CoG over the foot)
  1  a planner ran but failed (e.g. the solver did not converge); its message names why
  2  bad input or usage: a malformed or impossible problem, a missing or damaged file, a write
     that failed (the message names the file and the key path)
  3  planned, but a plan violates a check (the violations are listed on stderr)
  4  internal error (a bug): the message names a log file with the traceback (--debug shows it)"""


def _solve(args: argparse.Namespace) -> int:
    from .forking import owned_process

    with owned_process():       # before numpy: a whole jump forks its push-off's solve
        return _solve_problem(args)


def _solve_problem(args: argparse.Namespace) -> int:
    from .judge import with_verdict
    from .planners import make_planner
    from .problem import load_problem, with_overrides

    problem = load_problem(args.problem)
    if args.verbose:
        problem = with_overrides(problem, {"collocation.verbose": True}, str(args.problem))
    warm_start = None if args.warm_start is None else _warm_start(args, problem)
    result = with_verdict(make_planner(problem.method).solve(problem, warm_start=warm_start))
    result.write(args.out)
    metrics = result.metrics
    print(f"{result.method}: {verdict_word(result)}; take-off {metrics.takeoff_time:.6f} s, "
          f"peak torque [N·m] " + ", ".join(f"{k} {v:+.4f}" for k, v in
                                           metrics.peak_torque.to_dict().items())
          + f"; written to {args.out}")
    return report_verdict(result)


def _warm_start(args: argparse.Namespace, problem):
    """The :class:`~jumpopt.result.WarmStart` of ``--warm-start`` for ``problem``: a successful
    collocation result's folder (ProblemError naming the folder otherwise)."""
    from .result import WarmStart

    option = f"--warm-start {args.warm_start}"
    if problem.method != "collocation":
        raise ProblemError(f"{option}: {args.problem} has method: {problem.method}, which plans "
                           "directly; only method: collocation starts from an earlier result")
    try:
        warm_start = WarmStart.read(args.warm_start)
    except ResultError as exc:
        raise ProblemError(f"--warm-start: {exc}") from None
    reason = warm_start.unusable()
    if reason is not None:
        raise ProblemError(f"{option}: {reason}; name the folder of a successful collocation "
                           "result")
    return warm_start


def verdict_word(result) -> str:
    """``ok`` only for a successful plan whose verdict holds; otherwise what went wrong."""
    if not result.success:
        return f"planner failed ({result.status})"
    if result.verdict is not None and not result.verdict.ok:
        count = len(result.verdict.violations)
        return f"planned, but violates {count} check{'s' if count != 1 else ''}"
    return "ok"


def report_verdict(result, label: str = "") -> int:
    """Print a plan's failure or violations to stderr; its exit code (0, 1 or 3)."""
    prefix = f"{label}: " if label else ""
    if not result.success:
        print(f"jumpopt: {prefix}{result.message or result.status}", file=sys.stderr)
        return EXIT_FAILED
    if result.verdict is not None and not result.verdict.ok:
        for line in result.verdict.lines():
            print(f"jumpopt: {prefix}violates: {line}", file=sys.stderr)
        return EXIT_VIOLATES
    return EXIT_OK


def _reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce, write_reproduction

    reproduction = reproduce()
    folder = write_reproduction(reproduction, args.out)
    print(f"Tables II-IV reproduced in {folder}: paper sampling within "
          f"{100 * reproduction.max_error('table3', 'paper'):.2f} % (Table III) and "
          f"{100 * reproduction.max_error('table4', 'paper'):.2f} % (Table IV); see report.md")
    return EXIT_OK


def _export_model(args: argparse.Namespace) -> int:
    from .export import MjcfOptions, export_model
    from .urdf import load_leg
    from .validation import validate

    robot = load_leg(args.robot)
    fields = {"tilt": args.tilt, "friction": args.friction, "base": args.base}
    options = validate(MjcfOptions, {k: v for k, v in fields.items() if v is not None},
                       "export-model")
    path = export_model(robot, args.format, args.out, options)
    print(f"{args.format.upper()} of robot '{robot.name}' (mass {robot.total_mass:.6g} kg, tilt "
          f"{options.tilt:.6g} rad) written to {path}")
    return EXIT_OK


def _simulate(args: argparse.Namespace) -> int:
    from .sim import SimulationSettings, simulate_folder
    from .validation import validate

    fields = {"kp": args.kp, "kd": args.kd, "friction": args.friction, "flight": args.flight,
              "timestep": args.timestep}
    if args.contact_time_constant is not None:
        fields["contact"] = {"time_constant": args.contact_time_constant}
    settings = validate(SimulationSettings, {k: v for k, v in fields.items() if v is not None},
                        "simulate")
    if args.timestep is not None and not MIN_TIMESTEP <= args.timestep <= MAX_TIMESTEP:
        raise ProblemError(f"--timestep: must lie in [{MIN_TIMESTEP:g}, {MAX_TIMESTEP:g}] s (the "
                           f"trace holds a row per step), got {args.timestep!r}")
    digest = _plan_digest(Path(args.result))
    report = simulate_folder(args.result, settings, robot_file=args.robot)
    folder = _write_simulation(report, Path(args.result), args.out, digest)
    for check in report.checks:
        value = "not reached" if check.value is None else f"{check.value:.4g}"
        print(f"{'pass' if check.passed else 'FAIL'}  {check.name}: {value} "
              f"(tolerance {check.tolerance:g} {check.unit})")
    print(f"simulation.json, simulation_trace.csv and simulation.png written to {folder}")
    return EXIT_OK if report.passed else EXIT_FAILED


def _plan_digest(folder: Path) -> str | None:
    """The SHA-256 digest of a result folder's ``summary.json`` (None when there is none)."""
    from .result import SUMMARY_FILE, text_digest

    path = folder / SUMMARY_FILE
    try:
        return text_digest(path.read_text(encoding="utf-8")) if path.is_file() else None
    except (OSError, UnicodeDecodeError):
        return None


def _write_simulation(report, result: Path, out: str | None, digest: str | None) -> Path:
    """Write the simulation files atomically: into a new copy of the result folder swapped in
    whole (default), or as the folder ``out``. ``simulation.json`` records the digest of the
    ``summary.json`` it simulated; a result folder changed meanwhile is refused."""
    from .fileio import atomic_folder, write_json
    from .result import is_result_folder
    from .sim import SIMULATION_FILE

    def write(folder: Path) -> None:
        report.write(folder)
        data = json.loads((folder / SIMULATION_FILE).read_text(encoding="utf-8"))
        write_json(folder / SIMULATION_FILE, {**data, "plan": {"folder": str(result),
                                                               "summary_sha256": digest}})

    if out is not None:
        with atomic_folder(out, lambda f: (f / SIMULATION_FILE).is_file(), "simulation") as tmp:
            write(tmp)
        return Path(out)
    with atomic_folder(result, is_result_folder, copy_from=result) as temporary:
        if _plan_digest(temporary) != digest:
            raise ProblemError(f"{result}: its summary.json changed while it was simulated (another "
                               "command wrote the folder); run simulate again")
        write(temporary)
    return result


def _gains(text: str) -> float | list[float]:
    """``20`` (all joints) or ``20,20,10`` (ankle, knee, hip)."""
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a gain: give one number or three "
                                         "separated by commas (ankle,knee,hip)") from None
    if len(values) not in (1, 3):
        raise argparse.ArgumentTypeError(f"{text!r}: give one gain or three (ankle,knee,hip)")
    return values[0] if len(values) == 1 else values


def _add_model_commands(commands) -> None:
    export = commands.add_parser(
        "export-model", help="write the leg as MJCF (with its tilted ground) or URDF",
        epilog="examples:\n  jumpopt export-model --format mjcf --out leg.xml --tilt pi/18\n  "
        "jumpopt export-model --format urdf --out leg.urdf   # reads back as robot: leg.urdf",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    export.add_argument("--robot", default="miyadaira2018",
                        help="robot file, URDF (.urdf), or a built-in robot name (default: "
                        "miyadaira2018)")
    export.add_argument("--format", required=True, choices=["mjcf", "urdf"])
    export.add_argument("--out", required=True, help="file to write")
    export.add_argument("--tilt", help="the plane's tilt φ (radians, or e.g. 'pi/18', '10 deg')")
    export.add_argument("--friction", type=float, help="friction coefficient μ (MJCF; default 0.7)")
    export.add_argument("--base", choices=["planar", "fixed"],
                        help="MJCF: foot free in the sagittal plane (default) or welded at the toe")
    export.set_defaults(run=_export_model)

    simulate = commands.add_parser(
        "simulate", help="play a result folder back in MuJoCo (needs jumpopt[sim]); exit 1 if a "
                         "check fails",
        epilog="examples:\n  jumpopt simulate out/case01\n  jumpopt simulate out/case01 --friction "
        "0.15 --out out/case01_mu015", formatter_class=argparse.RawDescriptionHelpFormatter)
    simulate.add_argument("result", help="result folder (trajectory.csv + summary.json)")
    simulate.add_argument("--out", help="folder for simulation.json, simulation_trace.csv and "
                                        "simulation.png (default: the result folder)")
    simulate.add_argument("--robot", help="robot file the plan must match (checked by fingerprint)")
    simulate.add_argument("--kp", type=_gains, help="PD stiffness [N·m/rad], one or ankle,knee,hip")
    simulate.add_argument("--kd", type=_gains, help="PD damping [N·m·s/rad], one or ankle,knee,hip")
    simulate.add_argument("--friction", type=float, help="μ of the sole (default: the problem's)")
    simulate.add_argument("--flight", choices=["plan", "hold", "eq39_printed"],
                          help="joint reference after take-off (default: plan)")
    simulate.add_argument("--timestep", type=float, help="MuJoCo time step [s] (default 1e-4)")
    simulate.add_argument("--contact-time-constant", type=float,
                          help="contact solref time constant [s] (default 0.02)")
    simulate.set_defaults(run=_simulate)
    _add_robustness_command(commands)


def _robustness(args: argparse.Namespace) -> int:
    from .forking import owned_process
    from .sweep.pools import workers_started_ahead

    with owned_process(), workers_started_ahead("process", args.workers, args.scheduler,
                                                preload=("jumpopt.robust.runs", "mujoco")):
        from .robust import load_spec, run_robustness

        result = run_robustness(args.result, args.runs, args.out, spec=load_spec(args.perturb),
                                seed=args.seed, workers=args.workers, scheduler=args.scheduler,
                                progress=args.progress)
    s = result.summary
    low, high = s["wilson95"]
    failures = ", ".join(f"{k} {v}" for k, v in s["failures_per_check"].items()) or "none"
    print(f"{s['successes']} of {s['runs']} runs pass ({100 * s['success_rate']:.1f} %, 95 % "
          f"Wilson interval {100 * low:.1f}–{100 * high:.1f} %); failures per check: {failures}; "
          f"{result.played} runs played, {s['runs'] - result.played} resumed; written to "
          f"{result.folder}")
    return EXIT_OK


def _add_robustness_command(commands) -> None:
    robustness = commands.add_parser(
        "robustness", help="play a result folder N times in MuJoCo under drawn model and ground "
                           "errors (needs jumpopt[sim]); success rate with its 95 %% interval",
        epilog="example:\n  jumpopt robustness out/case01 --runs 50 --out out/case01_robust",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    robustness.add_argument("result", help="result folder (trajectory.csv + summary.json)")
    robustness.add_argument("--runs", type=int, required=True, help="number of runs (≥ 1)")
    robustness.add_argument("--out", required=True,
                            help="output folder (run again into the same folder to resume)")
    robustness.add_argument("--perturb", default=None,
                            help="perturbation spec YAML (default: docs/robustness.md)")
    robustness.add_argument("--seed", type=int, default=0, help="campaign seed (default 0)")
    where = robustness.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_positive_int, default=None,
                       help="worker processes (default: one per core)")
    where.add_argument("--scheduler", default=None,
                       help="address of a Dask scheduler, e.g. tcp://host:8786")
    robustness.add_argument("--progress", action="store_true", help="print each run as it ends")
    robustness.set_defaults(run=_robustness)


def _compare(args: argparse.Namespace) -> int:
    from .forking import owned_process

    with owned_process():                 # before numpy: it may fork its figures' writers
        from .compare import compare, parse_variant, select_variants
        from .metrics import DENSE_SAMPLES
        from .problem import load_problem

        samples = DENSE_SAMPLES if args.samples is None else args.samples
        names = [n.strip() for n in args.variants.split(",")] if args.variants else None
        variants = select_variants(names) + tuple(parse_variant(text) for text in args.variant)
        comparison = compare(load_problem(args.problem), variants, samples=samples,
                             simulate=args.simulate, robustness=args.robustness)
        comparison.write(args.out, figures=not args.no_figures)
    codes = []
    for name, result in comparison.plans.items():
        m = result.metrics
        torque = ", ".join(f"{k} {v:.4f}" for k, v in m.max_abs_torque.to_dict().items())
        print(f"{name}: {result.method} {verdict_word(result)}; peak |τ| [N·m] {torque}; ZMP "
              f"margin {1e3 * m.zmp_margin:+.2f} mm; L(t_to) {m.momentum_takeoff:+.5f} kg·m²/s")
        if name in comparison.simulations:
            report = comparison.simulations[name]
            print(f"    MuJoCo: {'pass' if report.passed else 'fail'} (" + ", ".join(
                f"{c.name} {'ok' if c.passed else 'FAIL'}" for c in report.checks) + ")")
        if name in comparison.robustness:
            s = comparison.robustness[name].summary
            print(f"    robustness: {s['successes']} of {s['runs']} runs pass (95 % interval "
                  f"{100 * s['wilson95'][0]:.1f}–{100 * s['wilson95'][1]:.1f} %)")
    print(f"written to {args.out} (comparison.md, comparison.csv, comparison.json, figures, plans/)")
    for name, result in comparison.plans.items():
        codes.append(report_verdict(result, name))
    if EXIT_FAILED in codes:
        return EXIT_FAILED
    return EXIT_VIOLATES if EXIT_VIOLATES in codes else EXIT_OK


def _plot(args: argparse.Namespace) -> int:
    from .forking import owned_process

    with owned_process():                 # before numpy: it may fork its figures' writers
        return _write_plots(args)


def _write_plots(args: argparse.Namespace) -> int:
    from .compare import COMPARISON_FILE, Comparison
    from .plots import write_figures
    from .result import PlanResult

    folders = [Path(f) for f in args.results]
    results = {}
    for folder in folders:
        if (folder / COMPARISON_FILE).is_file():       # a comparison folder: all of its plans
            plans = Comparison.read(folder).plans
        else:
            plans = {folder.resolve().name: PlanResult.read(folder)}
        for label, result in plans.items():
            results[label if label not in results else f"{folder}/{label}"] = result
    out = Path(args.out) if args.out else folders[0]
    written = write_figures(results, out, animation=not args.no_animation)
    print(f"{len(written)} figure files of {len(results)} plans written to {out}")
    return EXIT_OK


def _sweep(args: argparse.Namespace) -> int:
    from .forking import owned_process
    from .sweep.pools import workers_started_ahead

    with owned_process(), workers_started_ahead(args.executor, args.workers, args.scheduler,
                                                preload=("jumpopt.sweep.runner",
                                                         "jumpopt.optimizer")):
        from .sweep import run_sweep

        result = run_sweep(Path(args.sweep), args.out, workers=args.workers,
                           executor=args.executor, scheduler=args.scheduler,
                           warm_start=not args.cold, progress=not args.quiet,
                           figures=not args.no_figures, scheduler_timeout=args.scheduler_timeout)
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


def _positive_float(text: str) -> float:
    value = float(text)
    if not 0 < value < 1e6:
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jumpopt", description="Plan the squat jump of a 3-DOF leg on an inclined plane.",
        epilog=EXIT_CODES_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"jumpopt {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the Python traceback of an error instead of one line")
    commands = parser.add_subparsers(dest="command", required=True)

    solve = commands.add_parser(
        "solve", help="plan one problem file and write its result folder (exit 3: it violates a "
        "check)", description="Plan one problem, write trajectory.csv and summary.json (with the "
        "plan's verdict), print ok only when every check holds.", epilog="examples:\n  jumpopt "
        "solve paper:case01 --out out/case01\n  jumpopt solve my_jump.yaml --out out/mine "
        "--verbose\n  jumpopt solve my_jump_2deg.yaml --out out/2deg --warm-start out/mine"
        "\n\n" + EXIT_CODES_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    solve.add_argument("problem", help="problem YAML file, or a built-in name (jumpopt list)")
    solve.add_argument("--out", required=True, help="result folder to write")
    solve.add_argument("--verbose", action="store_true", help="show the NLP solver's output")
    solve.add_argument("--warm-start", metavar="RESULT",
                       help="start the optimizer from this earlier collocation result folder "
                       "(a neighbouring problem's; its solution when the NLP is the same, else "
                       "its motion): a re-solve after a small change takes a few iterations")
    solve.set_defaults(run=_solve)

    reproduce = commands.add_parser(
        "reproduce", help="reproduce the paper's Tables II-IV",
        epilog="example:\n  jumpopt reproduce --out results/paper_reproduction",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    reproduce.add_argument("--out", default="results/paper_reproduction",
                           help="folder for table2.csv, table3.csv, table4.csv and report.md")
    reproduce.set_defaults(run=_reproduce)
    _add_model_commands(commands)

    comparison = commands.add_parser(
        "compare", help="plan one problem with the heuristic (with and without the y_CoM "
        "adjustment) and the optimizer; judge them by one metric code; write tables and figures",
        epilog="examples:\n  jumpopt compare problems/compare_flat.yaml --out out/flat\n  jumpopt "
        "compare paper:case03 --out out/c3 --variant optimized_peak:method=collocation,"
        "collocation.objective=peak_torque\n\n" + EXIT_CODES_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    comparison.add_argument("problem", help="problem YAML file or built-in name (the base of "
                            "every variant)")
    comparison.add_argument("--out", required=True, help="comparison folder to write")
    comparison.add_argument("--variants", default=None,
                            help="comma-separated standard variants (default: heuristic,"
                            "heuristic_adjusted,optimized)")
    comparison.add_argument("--variant", action="append", default=[], metavar="NAME:PATH=VALUE,...",
                            help="an extra variant, e.g. optimized_peak:method=collocation,"
                            "collocation.objective=peak_torque (repeatable)")
    comparison.add_argument("--samples", type=int, default=None,
                            help="uniform instants of the dense grid every plan is judged on "
                            "(default 2001, jumpopt.metrics.DENSE_SAMPLES)")
    comparison.add_argument("--simulate", dest="simulate", action="store_true", default=None,
                            help="play every plan back in MuJoCo (default: when the sim extra is "
                            "installed)")
    comparison.add_argument("--no-simulate", dest="simulate", action="store_false",
                            help="skip the simulation")
    comparison.add_argument("--robustness", type=_positive_int, default=None, metavar="N",
                            help="play every plan N times in MuJoCo under the default model and "
                            "ground errors (docs/robustness.md); adds a robustness column")
    comparison.add_argument("--no-figures", action="store_true", help="write the tables only")
    comparison.set_defaults(run=_compare)

    plot = commands.add_parser(
        "plot", help="draw the figures of result or comparison folders from their files",
        epilog="examples:\n  jumpopt plot out/case01\n  jumpopt plot out/flat --no-animation   "
        "# a comparison folder: all its plans", formatter_class=argparse.RawDescriptionHelpFormatter)
    plot.add_argument("results", nargs="+", help="result folders or comparison folders (several "
                      "are overlaid)")
    plot.add_argument("--out", default=None, help="folder for the figures (default: the first "
                      "result folder)")
    plot.add_argument("--no-animation", action="store_true", help="skip the animated GIF")
    plot.set_defaults(run=_plot)

    sweep = commands.add_parser(
        "sweep", help="run a sweep file: many problems, several planners",
        epilog="examples:\n  jumpopt sweep problems/sweeps/paper_tilt.yaml --out out/tilt "
        "--workers 2\n  jumpopt sweep problems/sweeps/paper_tilt.yaml --out out/tilt   # again: "
        "resumes", formatter_class=argparse.RawDescriptionHelpFormatter)
    sweep.add_argument("sweep", help="sweep YAML file")
    sweep.add_argument("--out", required=True,
                       help="output folder (run again into the same folder to resume)")
    sweep.add_argument("--workers", type=_positive_int, default=None,
                       help="worker processes (default: one per core)")
    sweep.add_argument("--executor", choices=("process", "dask", "serial"), default="process",
                       help="process pool (default), Dask cluster, or this process")
    sweep.add_argument("--scheduler", default=None,
                       help="address of a Dask scheduler, e.g. tcp://host:8786 (implies dask)")
    sweep.add_argument("--scheduler-timeout", type=_positive_float, default=10.0,
                       metavar="SECONDS", help="how long the scheduler may take to answer "
                       "(default 10 s)")
    sweep.add_argument("--cold", action="store_true",
                       help="no warm starts: every solve starts cold")
    sweep.add_argument("--no-figures", action="store_true", help="write no figures")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    sweep.set_defaults(run=_sweep)
    toolkit.register(commands)
    return parser


def _os_error_text(exc: OSError) -> str:
    """``file: what failed`` of an OS error (both files of a rename)."""
    names = [str(n) for n in (exc.filename, exc.filename2) if n is not None]
    where = " -> ".join(names) if names else "(no file named)"
    return f"{where}: {exc.strerror or exc}"


def _internal_error(exc: BaseException, argv: Sequence[str] | None) -> str:
    """Write the traceback of an unexpected exception to a log file; return the file's path."""
    import tempfile
    import time
    import traceback

    text = (f"jumpopt {__version__} internal error at {time.strftime('%Y-%m-%d %H:%M:%S')}\n"
            f"command: {list(sys.argv[1:] if argv is None else argv)!r}\n\n"
            + "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)))
    handle, name = tempfile.mkstemp(prefix="jumpopt-internal-error-", suffix=".log")
    with open(handle, "w", encoding="utf-8") as stream:
        stream.write(text)
    return name


def _first_line(text: str, limit: int = 500) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= limit else line[:limit] + "…"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``jumpopt`` console script; returns the exit code.

    Every error is one line on stderr and an exit code: 2 bad input or usage (the message names
    the file and the key path), 1 a planner that failed (from the command itself), 4 a bug: an
    unexpected exception, whose traceback is written to a log file named in the line (``--debug``
    shows it instead).
    """
    args = build_parser().parse_args(argv)
    run: Callable[[argparse.Namespace], int] = args.run
    try:
        return run(args)
    except KeyboardInterrupt:
        print("jumpopt: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:             # the reader of the output left (``jumpopt list | head``)
        _drop_stdout()
        return EXIT_BROKEN_PIPE
    except Exception as exc:
        if args.debug:
            raise
        if isinstance(exc, JumpoptError):
            message = str(exc)
        elif isinstance(exc, OSError):
            message = _os_error_text(exc)
        elif isinstance(exc, MemoryError | RecursionError):
            message = (f"the input asks for more memory or nesting than this machine has "
                       f"({type(exc).__name__}); use smaller counts")
        else:
            try:
                log = _internal_error(exc, argv)
            except OSError:
                log = "(no log written: the temporary folder is not writable)"
            print(f"jumpopt: internal error: {type(exc).__name__}: {_first_line(exc, 200)} "
                  f"(traceback in {log}; please report it)", file=sys.stderr)
            return EXIT_INTERNAL
        print(f"jumpopt: error: {_first_line(message)}", file=sys.stderr)
        return EXIT_BAD_INPUT


#: The exit code of a command whose reader closed its output: 128 + SIGPIPE, as a shell reports
#: a process that signal ended.
EXIT_BROKEN_PIPE = 141


def _drop_stdout() -> None:
    """Point standard output at the null device, so that the exit's flush of what is left
    in its buffer fails neither loudly nor again."""
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):      # no real file behind sys.stdout
        pass


def command() -> NoReturn:
    """The ``jumpopt`` console script and ``python -m jumpopt``: :func:`main`, then the end of the
    process, with the objects it made frozen out of the interpreter's last garbage collections
    (:func:`gc.freeze`).

    Everything a command writes is whole and closed when :func:`main` returns (atomic writes,
    pools and forked copies stopped), and the exit still runs the ``atexit`` handlers and flushes
    the streams; what the freeze skips is collecting the process's reference cycles (modules,
    classes, CasADi and pydantic objects) only to free memory the exit frees anyway: 0.11–0.18 s
    of a ``jumpopt solve`` (a push-off, a whole jump) or a sweep, measured between :func:`main`'s
    return and the process's end, against 0.02 s frozen. Not in :func:`main` itself, which a
    test or a script may call many times in one process.

    The process loads no pydantic plugins (:data:`PLUGINS_VARIABLE`) unless its environment says
    otherwise.
    """
    os.environ.setdefault(PLUGINS_VARIABLE, "__all__")
    code = main()
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    command()
