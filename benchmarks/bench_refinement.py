"""What mesh refinement costs: rounds, knots, iterations and time, beside a single solve.

For each plan (the paper's case 3 push-off at φ = 0 and −π/18, the peak-torque push-off at −7°
with 2 N·m motors, and the whole jump at φ = 0), the planner call with ``collocation.refine`` on
is timed beside the same call with it off, interleaved in one process, solvers built beforehand,
medians of ``--repeats``. Prints each ratio and writes results/benchmarks/bench_refinement.json.
Run from the repository root: ``python benchmarks/bench_refinement.py [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from jumpopt.optimizer import CollocationPlanner
from jumpopt.problem import with_overrides
from jumpopt.reproduce import case_problem

MOTORS_2NM = {f"robot.links[{k}].limits.torque": 2.0 for k in range(3)}
PLANS = {
    "case03 push-off, φ = 0": {},
    "case03 push-off, φ = −π/18": {"tilt": "-pi/18"},
    "peak torque, φ = −7°, 2 N·m motors": {"tilt": "-7 deg", "collocation.objective": "peak_torque",
                                            **MOTORS_2NM},
    "whole jump, φ = 0": {"phases": ["pushoff", "flight", "landing"]},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    planner = CollocationPlanner("expanded")   # every repeat on the same evaluation
    report = {}
    print(f"mesh refinement against a single solve: medians of {args.repeats} interleaved repeats")
    for label, overrides in PLANS.items():
        base = with_overrides(case_problem(3, "exact"), {"method": "collocation", **overrides})
        problems = {refine: with_overrides(base, {"collocation.refine": refine})
                    for refine in (True, False)}
        for problem in problems.values():          # build every solver first
            planner.solve(problem)
        times: dict[bool, list[float]] = {True: [], False: []}
        results = {}
        for _ in range(args.repeats):
            for refine, problem in problems.items():
                start = time.perf_counter()
                results[refine] = planner.solve(problem)
                times[refine].append(time.perf_counter() - start)
        refined, single = results[True], results[False]
        refinement = refined.details["refinement"]
        medians = {refine: statistics.median(values) for refine, values in times.items()}
        row = {"rounds": len(refinement["rounds"]), "knots": refinement["knots"],
               "iterations_refined": refinement["iterations"],
               "iterations_single": single.details["refinement"]["iterations"],
               "time_refined": medians[True], "time_single": medians[False],
               "ratio": medians[True] / medians[False], "success": refined.success}
        report[label] = row
        print(f"{label}: {row['rounds']} round(s), knots {row['knots']}, iterations "
              f"{row['iterations_refined']} vs {row['iterations_single']}, time "
              f"{medians[True]:.3f} s vs {medians[False]:.3f} s = {row['ratio']:.2f}x")
    out = Path("results/benchmarks/bench_refinement.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1, ensure_ascii=False) + "\n")


if __name__ == "__main__":
    main()
