"""What mesh refinement costs: rounds, knots, iterations and time, beside a single solve.

For each plan (the paper's case 3 push-off at φ = 0 and −π/18, the peak-torque push-off at −7°
with 2 N·m motors, and the whole jump at φ = 0), the planner call with ``collocation.refine`` on
is timed beside the same call with it off, interleaved in one process, solvers built beforehand,
medians of ``--repeats``. Prints each ratio and writes results/benchmarks/bench_refinement.json.
Run from the repository root: ``python benchmarks/bench_refinement.py [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

from _timing import RESULTS, machine, row, write_medians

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
    parser.add_argument("--json", default=str(RESULTS / "bench_refinement.json"))
    args = parser.parse_args()
    host = machine()
    planner = CollocationPlanner("expanded")   # every repeat on the same evaluation
    references, rows = {}, {}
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
        single_label = f"{label}: a single solve"
        references[single_label] = medians[False]
        rows[single_label] = row(medians[False], single_label, references,
                                 iterations=single.details["refinement"]["iterations"])
        rows[f"{label}: refined"] = row(medians[True], single_label, references,
                                        rounds=len(refinement["rounds"]),
                                        knots=refinement["knots"],
                                        iterations=refinement["iterations"],
                                        success=refined.success)
        print(f"{label}: {len(refinement['rounds'])} round(s), knots {refinement['knots']}, "
              f"iterations {refinement['iterations']} vs "
              f"{single.details['refinement']['iterations']}, time {medians[True]:.3f} s vs "
              f"{medians[False]:.3f} s = {medians[True] / medians[False]:.2f}x")
    write_medians(args.json, "bench_refinement", host, references, rows, repeats=args.repeats)

if __name__ == "__main__":
    main()
