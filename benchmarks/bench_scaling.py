"""Benchmark of how a cold solve grows with N, and of MUMPS' fill-reducing orderings and FATROP
beside IPOPT's default, as ratios to IPOPT with MUMPS' default ordering at the same N.

For case 03 (``problems/optimized/case03.yaml``: trapezoidal, inverse dynamics) at each N, every
configuration's solver is built first (one set of derivative functions for all IPOPT orderings),
then the cold solves run interleaved; each figure is the median solver time (``t_wall_total``,
IPOPT or FATROP) with its iterations and objective. Every configuration must reach the reference's
objective (printed as the relative difference).

Run from the repository root: ``python benchmarks/bench_scaling.py [--knots 50 200 400]
[--repeats 3] [--json results/benchmarks/bench_scaling.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from jumpopt.optimizer import CollocationPlanner  # noqa: E402
from jumpopt.problem import load_problem, with_overrides  # noqa: E402

CASE = REPO / "problems" / "optimized" / "case03.yaml"
#: IPOPT's ``mumps_pivot_order``: 7 lets MUMPS choose (the default).
ORDERINGS = {"auto": 7, "AMD": 0, "AMF": 2, "PORD": 4, "QAMD": 6}


def configurations(knots: int) -> dict[str, object]:
    base = load_problem(CASE)
    fixed = {"collocation.knots": knots, "collocation.refine": False}     # N knots, one mesh
    problems = {f"IPOPT, MUMPS {name}": with_overrides(base, {
        **fixed, "collocation.ipopt_options": {"mumps_pivot_order": order}})
        for name, order in ORDERINGS.items()}
    problems["FATROP"] = with_overrides(base, {**fixed, "collocation.solver": "fatrop"})
    return problems


def measure(knots: int, repeats: int) -> dict[str, dict[str, float]]:
    planner = CollocationPlanner()
    problems = configurations(knots)
    for problem in problems.values():
        planner.prepare(problem)
    samples: dict[str, list[dict]] = {name: [] for name in problems}
    for _ in range(repeats):
        for name, problem in problems.items():
            samples[name].append(planner.solve(problem).solver)
    figures = {}
    for name, runs in samples.items():
        figures[name] = {"time": statistics.median(run["time_total"] for run in runs),
                         "iterations": runs[0]["iterations"], "objective": runs[0]["objective"],
                         "success": all(run["success"] for run in runs)}
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--knots", type=int, nargs="+", default=[50, 200, 400])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", default=str(REPO / "results" / "benchmarks" /
                                              "bench_scaling.json"))
    args = parser.parse_args()
    load = os.getloadavg()[0]
    results = {}
    for knots in args.knots:
        figures = measure(knots, args.repeats)
        results[knots] = figures
        reference = figures["IPOPT, MUMPS auto"]
        print(f"N = {knots} (reference: IPOPT, MUMPS auto)")
        for name, figure in figures.items():
            gap = abs(figure["objective"] - reference["objective"]) / abs(reference["objective"])
            print(f"  {name:<18} {figure['time'] * 1e3:9.1f} ms {figure['time'] / reference['time']:6.2f}x"
                  f"  {figure['iterations']:4d} iterations  objective {gap:.1e} rel."
                  + ("" if figure["success"] else "  FAILED"))
    after = os.getloadavg()[0]
    print(f"load average before {load:.2f}, after {after:.2f}")
    Path(args.json).write_text(json.dumps({"load_average": [load, after], "repeats": args.repeats,
                                           "unit": "s (medians of solver time)",
                                           "results": results}, indent=1) + "\n")


if __name__ == "__main__":
    main()
