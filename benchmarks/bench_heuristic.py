"""Benchmark of the heuristic planner: model build, one plan, and the whole reproduction.

Prints medians over repeats (wall clock, one process). Run: ``python benchmarks/bench_heuristic.py``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys

from _timing import median_time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()

    import casadi  # noqa: F401  (import time is not model build time)

    from jumpopt.heuristic import plan_heuristic
    from jumpopt.reproduce import case_problem
    from jumpopt.robot import LegModel, load_robot

    spec = load_robot("miyadaira2018")
    build = median_time(lambda: LegModel(spec), max(3, args.repeats // 10))
    problem = case_problem(1, "exact")
    plan_heuristic(problem)      # build the model and the mapped functions once
    plan = median_time(lambda: plan_heuristic(problem), args.repeats)
    paper = median_time(lambda: plan_heuristic(case_problem(1, "paper")), args.repeats)

    def reproduce_command() -> None:
        subprocess.run([sys.executable, "-m", "jumpopt.cli", "reproduce", "--out",
                        "/tmp/jumpopt-bench-reproduction"], check=True, capture_output=True)

    reproduction = median_time(reproduce_command, 5)
    print(f"model build (symbolic, fixed base)      : {build * 1e3:8.1f} ms (median of "
          f"{max(3, args.repeats // 10)})")
    print(f"heuristic plan, exact, 201 samples      : {plan * 1e3:8.2f} ms (median of "
          f"{args.repeats}; aim < 20 ms)")
    print(f"heuristic plan, paper sampling, 30      : {paper * 1e3:8.2f} ms (median of "
          f"{args.repeats}; includes loading the case file)")
    print(f"jumpopt reproduce (new process, 20 plans): {reproduction:8.2f} s  (median of 5; "
          f"aim < 10 s)")


if __name__ == "__main__":
    main()
