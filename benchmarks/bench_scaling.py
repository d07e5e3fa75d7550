"""Benchmark of how a cold solve grows with N, and of MUMPS' fill-reducing orderings and FATROP
beside IPOPT's default, as ratios to IPOPT with MUMPS' default ordering at the same N.

For case 03 (``problems/optimized/case03.yaml``: trapezoidal, inverse dynamics) at each N, every
configuration's solver is built first (one set of derivative functions for all IPOPT orderings),
then the cold solves run interleaved, every one on the expanded SX (the build is not timed);
each figure is the median solver time (``t_wall_total``, IPOPT or FATROP) with its iterations and
objective. Every configuration must reach the reference's objective (printed as the relative
difference). ``--warm`` adds, per solver, the iterations of a warm re-solve 1° away from the
first solution.

Run from the repository root: ``python benchmarks/bench_scaling.py [--knots 50 200 400]
[--repeats 3] [--only auto FATROP] [--warm] [--json results/benchmarks/bench_scaling.json]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from _timing import machine  # noqa: E402

from jumpopt.optimizer import CollocationPlanner  # noqa: E402
from jumpopt.problem import load_problem, with_overrides  # noqa: E402

CASE = REPO / "problems" / "optimized" / "case03.yaml"
#: IPOPT's ``mumps_pivot_order``: 7 lets MUMPS choose (the default).
ORDERINGS = {"auto": 7, "AMD": 0, "AMF": 2, "PORD": 4, "QAMD": 6}


REFERENCE = "IPOPT, MUMPS auto"


def configurations(knots: int, only: list[str] | None = None) -> dict[str, object]:
    """The problems to time, by name (``only``: ordering names and/or ``FATROP``)."""
    base = load_problem(CASE)
    fixed = {"collocation.knots": knots, "collocation.refine": False}     # N knots, one mesh
    problems = {f"IPOPT, MUMPS {name}": with_overrides(base, {
        **fixed, "collocation.ipopt_options": {"mumps_pivot_order": order}})
        for name, order in ORDERINGS.items() if not only or name in only or name == "auto"}
    if not only or "FATROP" in only:
        problems["FATROP"] = with_overrides(base, {**fixed, "collocation.solver": "fatrop"})
    return problems


def measure(knots: int, repeats: int, only: list[str] | None = None,
            warm: bool = False) -> dict[str, dict[str, float]]:
    planner = CollocationPlanner("expanded")   # every repeat on the same evaluation
    problems = configurations(knots, only)
    for problem in problems.values():
        planner.prepare(problem)
        if warm:
            planner.prepare(problem, warm=True)
    samples: dict[str, list] = {name: [] for name in problems}
    for _ in range(repeats):
        for name, problem in problems.items():
            samples[name].append(planner.solve(problem))
    figures = {}
    for name, results in samples.items():
        runs = [result.solver for result in results]
        time = statistics.median(run["time_total"] for run in runs)
        figures[name] = {"time": time, "iterations": runs[0]["iterations"],
                         "time_per_iteration": time / max(runs[0]["iterations"], 1),
                         "objective": runs[0]["objective"],
                         "success": all(run["success"] for run in runs)}
        if warm:
            near = problems[name].model_copy(update={"tilt": problems[name].tilt
                                                     + math.radians(1)})
            again = planner.solve(near, warm_start=results[0]).solver
            figures[name].update(warm_iterations=again["iterations"],
                                 warm_success=again["success"])
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--knots", type=int, nargs="+", default=[50, 200, 400])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--only", nargs="+", choices=[*ORDERINGS, "FATROP"],
                        help="configurations to time (IPOPT with MUMPS' choice always runs)")
    parser.add_argument("--warm", action="store_true", help="also a warm re-solve 1° away")
    parser.add_argument("--json", default=str(REPO / "results" / "benchmarks" /
                                              "bench_scaling.json"))
    args = parser.parse_args()
    start = machine()
    load = start["load_average"][0]
    print(f"machine: {start['cpu']}, {start['cores']} cores; load average {load:.2f}")
    results = {}
    for knots in args.knots:
        figures = measure(knots, args.repeats, args.only, args.warm)
        results[knots] = figures
        reference = figures[REFERENCE]
        print(f"N = {knots} (reference: {REFERENCE})")
        for name, figure in figures.items():
            gap = abs(figure["objective"] - reference["objective"]) / abs(reference["objective"])
            warm = (f"  warm {figure['warm_iterations']:2d} it." + ("" if figure["warm_success"]
                                                                    else " FAILED")
                    if "warm_iterations" in figure else "")
            print(f"  {name:<18} {figure['time'] * 1e3:9.1f} ms "
                  f"{figure['time'] / reference['time']:6.2f}x  {figure['iterations']:4d} "
                  f"iterations {figure['time_per_iteration'] * 1e3:7.1f} ms/it  objective "
                  f"{gap:.1e} rel." + warm + ("" if figure["success"] else "  FAILED"))
    after = os.getloadavg()[0]
    print(f"load average before {load:.2f}, after {after:.2f}")
    Path(args.json).write_text(json.dumps({"machine": {**start, "load_average_after": after},
                                           "repeats": args.repeats,
                                           "unit": "s (medians of solver time)",
                                           "results": results}, indent=1) + "\n")


if __name__ == "__main__":
    main()
