"""Benchmark of the heuristic planner: model build, one plan, its verdict, and the whole
reproduction, as ratios to references measured in the same run.

The in-process figures (medians over repeats, wall clock, one process) are ratios to the
reference solve (:func:`_timing.reference_solve`: IPOPT on a fixed problem, none of jumpopt's
code); ``jumpopt reproduce`` as a new process is a ratio to ``python -c "import casadi, numpy"``,
the two timed alternately. Writes the medians to ``results/benchmarks/bench_heuristic.json``
(``--json``). Run: ``python benchmarks/bench_heuristic.py [--repeats 50]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from _timing import REFERENCE_SOLVE, RESULTS, machine, median_time, reference_solve, report
from bench_process import BYTECODE, interleaved, process_time

BARE = "bare import casadi, numpy (process)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--process-repeats", type=int, default=5)
    parser.add_argument("--json", default=str(RESULTS / "bench_heuristic.json"))
    args = parser.parse_args()
    start = machine()

    from jumpopt.heuristic import plan_heuristic
    from jumpopt.judge import with_verdict
    from jumpopt.reproduce import case_problem
    from jumpopt.robot import LegModel, load_robot

    reference = reference_solve()
    spec = load_robot("miyadaira2018")
    exact, paper = case_problem(1, "exact"), case_problem(1, "paper")
    plan = plan_heuristic(exact)                # the model and its functions, built once
    few = max(3, args.repeats // 10)
    figures = {
        REFERENCE_SOLVE: (median_time(reference, args.repeats), REFERENCE_SOLVE),
        "model build (symbolic, fixed base)": (median_time(lambda: LegModel(spec), few),
                                               REFERENCE_SOLVE),
        "heuristic plan, exact, 201 samples": (median_time(lambda: plan_heuristic(exact),
                                                           args.repeats), REFERENCE_SOLVE),
        "its verdict (dense re-evaluation, checks)": (median_time(lambda: with_verdict(plan),
                                                                  args.repeats), REFERENCE_SOLVE),
        "heuristic plan, paper sampling, 30": (median_time(lambda: plan_heuristic(paper),
                                                           args.repeats), REFERENCE_SOLVE),
    }
    with tempfile.TemporaryDirectory() as folder:
        scratch = Path(folder)
        BYTECODE["prefix"] = scratch / "pycache"
        cache = scratch / "cache"
        reproduce = [sys.executable, "-m", "jumpopt", "reproduce", "--out", str(scratch / "out")]
        bare = [sys.executable, "-c", "import casadi, numpy"]
        process_time(reproduce, cache)                                   # untimed: bytecode
        medians = interleaved({BARE: lambda: process_time(bare, cache),
                               "jumpopt reproduce (new process, 20 plans)":
                                   lambda: process_time(reproduce, cache)},
                              args.process_repeats)
    figures.update({name: (value, BARE) for name, value in medians.items()})
    print(f"heuristic planner: medians of {args.repeats} in-process calls ({few} model builds) "
          f"and {args.process_repeats} interleaved processes; machine {start}")
    report(args.json, "bench_heuristic", start, figures, repeats=args.repeats,
           process_repeats=args.process_repeats)


if __name__ == "__main__":
    main()
