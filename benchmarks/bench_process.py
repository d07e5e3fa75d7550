"""Benchmark of process start, solver builds and the solver cache, as ratios to references
measured in the same run.

Every figure is the median of interleaved repeats (one repeat runs every configuration once, in
turn, so a change of the machine's load touches them all alike) and is printed beside its
reference:

* process times (new ``python`` processes): ``python -c "import casadi, numpy"`` is the reference;
  ``jumpopt --help``, ``import jumpopt.optimizer`` and ``jumpopt solve problems/optimized/case03.yaml``
  with an empty solver cache and with a filled one (a one-shot solve evaluates the MX graph, built
  in the process, so the cache holds only the robot model's functions for it), and
  the same problem with ``collocation.jit: true`` and a filled cache (loads the compiled library;
  the one compile that fills it is not timed), and case 03 at a tilt of 1° from the heuristic's
  plan and with ``--warm-start`` the result at 0° (the whole jump as a process:
  ``bench_whole_jump.py``);
* in-process solver preparation for case 03 (N = 50, IPOPT): building a cold and a warm solver as
  before the cache (two ``nlpsol`` with ``expand``, each deriving its own functions) is the
  reference; the cache building one set of expanded functions for both, loading it from disk,
  and building the MX graph's functions (a session's first solves: never stored);
* the 41-point, 3-planner sweep ``problems/sweeps/paper_tilt.yaml`` with 2 workers and warm starts
  (process start, worker spawn and writing included), with an empty cache as the reference, a
  filled one (its workers load the solver instead of building it), and a filled one writing the
  figures too (the command as a user types it); each beside the bare import, with its non-solver
  share: 1 − Σ solve times / (2 × wall), read from the sweep's own ``sweep.csv``, and its CPU
  time (parent and workers, user + system: less sensitive to other processes than the wall);
  with ``--before``, the filled-cache sweep run by that checkout's code too.

Run from the repository root: ``python benchmarks/bench_process.py [--repeats 5]
[--sweep-repeats 3] [--before CHECKOUT] [--json results/benchmarks/bench_process.json]``, where
``--before`` names a checkout of an earlier commit whose ``jumpopt solve`` is timed as well, with
an empty and a filled solver cache, and whose filled-cache sweep is timed beside this code's (run
from that folder, so it imports that code; e.g. ``git worktree add --detach /tmp/before 7687dfc``).
The machine (CPU, cores) and its load average before and after are printed and stored: other
processes inflate the times. Every timed process keeps Python's bytecode in the scratch folder
(``PYTHONPYCACHEPREFIX``, as an installed package has its ``.pyc`` files; the untimed first runs
fill it), whatever the calling shell sets; one row times the solve without a bytecode cache
(``PYTHONDONTWRITEBYTECODE=1``: every process compiles jumpopt's sources, about 0.3 s).
"""

from __future__ import annotations

import argparse
import csv
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from _timing import machine, write_medians
from _timing import row as median_row

REPO = Path(__file__).resolve().parents[1]
CASE = REPO / "problems" / "optimized" / "case03.yaml"
SWEEP = REPO / "problems" / "sweeps" / "paper_tilt.yaml"
CACHE_VARIABLE = "JUMPOPT_CACHE_DIR"
#: The reference of each group of figures (the first configuration each group times).
BARE = "bare import casadi, numpy"
BUILT = "cold + warm solver, each built (before the cache)"
EMPTY_CACHE_SWEEP = "paper_tilt sweep, 2 workers, empty cache"


#: Where the timed processes keep their bytecode (set by :func:`main`): Python's own cache, as an
#: installed package has it, in the scratch folder instead of the repository; None: no bytecode
#: cache (``PYTHONDONTWRITEBYTECODE``), every process compiling jumpopt's sources again.
BYTECODE: dict[str, Path | None] = {"prefix": None}


def process_time(command: list[str], cache: Path, cwd: Path = REPO,
                 bytecode: bool = True) -> float:
    """Wall time [s] of one process run in ``cwd`` (default: this repository) with solver cache
    ``cache``; ``bytecode``: with Python's bytecode cache (see :data:`BYTECODE`)."""
    env = {**os.environ, CACHE_VARIABLE: str(cache)}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env.pop("PYTHONPYCACHEPREFIX", None)
    if bytecode and BYTECODE["prefix"] is not None:
        env["PYTHONPYCACHEPREFIX"] = str(BYTECODE["prefix"])
    else:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    start = time.perf_counter()
    subprocess.run(command, cwd=cwd, env=env, check=True, capture_output=True)
    return time.perf_counter() - start


def interleaved(configurations: dict[str, Callable[[], float]], repeats: int) -> dict[str, float]:
    """Median of each configuration's times over ``repeats`` rounds, each round running every
    configuration once in turn."""
    samples: dict[str, list[float]] = {name: [] for name in configurations}
    for _ in range(repeats):
        for name, run in configurations.items():
            samples[name].append(run())
    return {name: statistics.median(values) for name, values in samples.items()}


def case_variant(scratch: Path, name: str, old: str, new: str) -> Path:
    """Case 03 with the text ``old`` replaced by ``new``, as ``scratch/NAME.yaml`` (the robot by
    absolute path)."""
    text = CASE.read_text(encoding="utf-8")
    text = text.replace("robot: ../robots/", f"robot: {CASE.parent.parent / 'robots'}/")
    path = scratch / f"{name}.yaml"
    path.write_text(text.replace(old, new), "utf-8")
    return path


def compiled_case(scratch: Path) -> Path:
    """Case 03 with ``collocation.jit: true``."""
    return case_variant(scratch, "case03_jit", "\ncollocation:\n", "\ncollocation:\n  jit: true\n")


def neighbour_case(scratch: Path) -> Path:
    """Case 03 at a tilt of 1°."""
    return case_variant(scratch, "case03_1deg", "\ntilt: 0\n", "\ntilt: 1 deg\n")


def process_figures(scratch: Path, repeats: int, before: Path | None) -> dict[str, float]:
    python = sys.executable
    solve = [python, "-m", "jumpopt", "solve", str(CASE), "--out", str(scratch / "out")]
    neighbour = [python, "-m", "jumpopt", "solve", str(neighbour_case(scratch)), "--out",
                 str(scratch / "out_1deg")]
    source = scratch / "case03_result"
    compiled = [python, "-m", "jumpopt", "solve", str(compiled_case(scratch)), "--out",
                str(scratch / "out_jit")]
    filled = scratch / "filled"
    process_time(solve, filled)                                      # fill it once, untimed
    process_time(compiled, filled)
    process_time(solve[:-1] + [str(source)], filled)               # the warm start, untimed
    counter = iter(range(10**6))

    def empty() -> Path:
        return scratch / f"empty{next(counter)}"

    configurations = {
        BARE: lambda: process_time(
            [python, "-c", "import casadi, numpy"], filled),
        "jumpopt --help": lambda: process_time([python, "-m", "jumpopt", "--help"], filled),
        "import jumpopt.optimizer": lambda: process_time(
            [python, "-c", "import jumpopt.optimizer"], filled),
        "jumpopt solve case03, empty cache": lambda: process_time(solve, empty()),
        "jumpopt solve case03, filled cache": lambda: process_time(solve, filled),
        "jumpopt solve case03 (jit), filled cache": lambda: process_time(compiled, filled),
        "jumpopt solve case03, filled cache, no bytecode cache": lambda: process_time(
            solve, filled, bytecode=False),
        "jumpopt solve case03 at 1 deg, filled cache": lambda: process_time(neighbour, filled),
        "same, --warm-start the 0 deg result": lambda: process_time(
            neighbour + ["--warm-start", str(source)], filled),
    }
    if before is not None:
        before_filled = scratch / "before_filled"
        process_time(solve, before_filled, cwd=before)              # fill it once, untimed
        configurations[f"jumpopt solve case03, code of {before}, empty cache"] = \
            lambda: process_time(solve, scratch / f"before{next(counter)}", cwd=before)
        configurations[f"jumpopt solve case03, code of {before}, filled cache"] = \
            lambda: process_time(solve, before_filled, cwd=before)
    return interleaved(configurations, repeats)


def preparation_figures(scratch: Path, repeats: int) -> dict[str, float]:
    """In-process preparation of case 03's cold and warm IPOPT solvers (N = 50)."""
    sys.path.insert(0, str(REPO))
    import casadi as ca

    from jumpopt import solvercache
    from jumpopt.optimizer import CollocationPlanner, _solver_options
    from jumpopt.problem import load_problem

    problem = load_problem(CASE)
    nlp = CollocationPlanner().nlp(problem)
    options = [_solver_options(problem, warm) for warm in (False, True)]
    counter = iter(range(10**6))

    def previous() -> float:
        start = time.perf_counter()
        for option in options:
            ca.nlpsol("collocation", "ipopt", nlp.nlp(), {**option, "expand": True})
        return time.perf_counter() - start

    def cached(folder: Callable[[], Path], evaluation: str = "expanded") -> Callable[[], float]:
        def run() -> float:
            os.environ[CACHE_VARIABLE] = str(folder())
            solvercache.clear_memory()
            start = time.perf_counter()
            for option in options:
                solvercache.solver(nlp.structure.key(), nlp.nlp(), "ipopt", option,
                                   evaluation=evaluation)
            return time.perf_counter() - start
        return run

    filled = scratch / "prepared"
    cached(lambda: filled)()
    return interleaved({
        BUILT: previous,
        "cold + warm solver, one build shared, stored": cached(
            lambda: scratch / f"build{next(counter)}"),
        "cold + warm solver, loaded from disk": cached(lambda: filled),
        "cold + warm solver, MX graph (built here, not stored)": cached(
            lambda: scratch / f"graph{next(counter)}", "graph"),
    }, repeats)


def sweep_figures(scratch: Path, repeats: int, before: Path | None = None
                  ) -> tuple[dict[str, float], dict[str, float], dict[str, float]]:
    """Median wall times of the paper_tilt sweep (2 workers), the median non-solver share of
    each configuration: 1 − Σ solve times / (2 × wall), the share of the two workers' time not
    spent in a planner's ``solve`` (process start, verdicts, serialization, waiting for the
    parent's writes, the figures at the end), and the median CPU time [s] of the sweep's
    processes (parent and workers: user + system). With ``before``, that checkout's code runs the
    filled-cache sweep too (its cache filled once, untimed)."""
    def command(out: Path, figures: bool) -> list[str]:
        return [sys.executable, "-m", "jumpopt", "sweep", str(SWEEP), "--out", str(out),
                "--workers", "2", "--quiet", *(() if figures else ("--no-figures",))]

    filled = scratch / "sweep_filled"
    process_time(command(scratch / "sweep_fill", False), filled)
    if before is not None:
        process_time(command(scratch / "sweep_fill_before", False), scratch / "sweep_before",
                     cwd=before)
    counter = iter(range(10**6))
    shares: dict[str, list[float]] = {}
    cpu: dict[str, list[float]] = {}

    def run(name: str, cache: Callable[[], Path], figures: bool,
            cwd: Path = REPO) -> Callable[[], float]:
        def timed() -> float:
            out = scratch / f"sweep{next(counter)}"
            used = resource.getrusage(resource.RUSAGE_CHILDREN)
            wall = process_time(command(out, figures), cache(), cwd=cwd)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu.setdefault(name, []).append(after.ru_utime - used.ru_utime
                                            + after.ru_stime - used.ru_stime)
            with (out / "sweep.csv").open(newline="", encoding="utf-8") as table:
                solving = sum(float(row["solve_time"] or 0.0) for row in csv.DictReader(table))
            shares.setdefault(name, []).append(1.0 - solving / (2 * wall))
            return wall
        return timed

    configurations = {
        EMPTY_CACHE_SWEEP: (
            lambda: scratch / f"sweep_empty{next(counter)}", False, REPO),
        "paper_tilt sweep, 2 workers, filled cache": (lambda: filled, False, REPO),
        "paper_tilt sweep, 2 workers, filled cache, figures": (lambda: filled, True, REPO),
    }
    if before is not None:
        configurations[f"paper_tilt sweep, filled cache, code of {before.name}"] = (
            lambda: scratch / "sweep_before", False, before)
    walls = interleaved({name: run(name, cache, figures, cwd)
                         for name, (cache, figures, cwd) in configurations.items()}, repeats)
    return (walls, {name: statistics.median(values) for name, values in shares.items()},
            {name: statistics.median(values) for name, values in cpu.items()})


def report(title: str, figures: dict[str, float], reference: str) -> list[str]:
    base = figures[reference]
    lines = [f"{title} (reference: {reference})"]
    for name, value in figures.items():
        lines.append(f"  {name:<52} {value * 1e3:9.1f} ms  {value / base:6.2f}x")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sweep-repeats", type=int, default=3)
    parser.add_argument("--before", type=Path, default=None,
                        help="checkout of an earlier commit, timed as a reference")
    parser.add_argument("--json", default=str(REPO / "results" / "benchmarks" /
                                              "bench_process.json"))
    args = parser.parse_args()
    before = machine()
    with tempfile.TemporaryDirectory() as folder:
        scratch = Path(folder)
        BYTECODE["prefix"] = scratch / "pycache"
        processes = process_figures(scratch, args.repeats, args.before)
        preparation = preparation_figures(scratch, args.repeats)
        sweeps, shares, cpu = sweep_figures(scratch, args.sweep_repeats, args.before)
    after = os.getloadavg()
    lines = [f"machine: {before['cpu']}, {before['cores']} cores, Python {before['python']}; "
             f"load average before {before['load_average'][0]:.2f}, after {after[0]:.2f}"]
    lines += report("process wall time", processes, BARE)
    lines += report("solver preparation, case 03, N = 50, IPOPT", preparation, BUILT)
    sweep_lines = report("sweep wall time", sweeps, EMPTY_CACHE_SWEEP)
    bare = processes[BARE]
    sweep_lines += [f"  {name:<52} {value / bare:9.1f}x the bare import, non-solver share "
                    f"{100 * shares[name]:.0f} %, CPU {cpu[name]:.1f} s"
                    for name, value in sweeps.items()]
    lines += sweep_lines
    print("\n".join(lines))
    groups = ((processes, BARE), (preparation, BUILT), (sweeps, EMPTY_CACHE_SWEEP))
    references = {label: figures[label] for figures, label in groups}
    rows = {name: median_row(value, label, references) for figures, label in groups
            for name, value in figures.items()}
    for name, value in sweeps.items():
        rows[name].update(ratio_to_bare_import=value / bare, non_solver_share=shares[name],
                          cpu_time=cpu[name])
    write_medians(args.json, "bench_process", before, references, rows, repeats=args.repeats,
                  sweep_repeats=args.sweep_repeats)


if __name__ == "__main__":
    main()
