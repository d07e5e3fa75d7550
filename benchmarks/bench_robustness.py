"""Benchmark of the robustness campaign: runs per second on 2 worker processes beside 1 worker.

Both are measured in the same run, on the same plan (the paper's case 3, heuristic: a push-off
and its flight to touchdown) with the default perturbations; each campaign starts in an empty
folder, so the workers' start (spawning, importing jumpopt) is included, and each plays its
nominal (unperturbed) run in this process at the end. Prints medians over
repeats, each as a ratio to the campaign run in this process (no workers), and writes them to
``results/benchmarks/bench_robustness.json`` (``--json``). Run:
``python benchmarks/bench_robustness.py [--runs 8] [--repeats 3]`` (needs the ``sim`` extra).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from _timing import RESULTS, machine, median_time, ratio_line, row, write_medians

SERIAL = "in this process (serial)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=8, help="runs per campaign")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", default=str(RESULTS / "bench_robustness.json"))
    args = parser.parse_args()
    start = machine()

    from jumpopt.planners import solve
    from jumpopt.robust import run_campaign

    plan = solve("problems/paper/case03.yaml")

    def campaign(workers: int, executor: str = "process") -> None:
        with tempfile.TemporaryDirectory() as folder:
            run_campaign(plan, args.runs, Path(folder) / "store", workers=workers, executor=executor)

    figures = {SERIAL: median_time(lambda: campaign(1, "serial"), args.repeats),
               "1 worker process": median_time(lambda: campaign(1), args.repeats),
               "2 worker processes": median_time(lambda: campaign(2), args.repeats)}
    references = {SERIAL: figures[SERIAL]}
    print(f"{args.runs} runs of case03 (heuristic), default perturbations, median of "
          f"{args.repeats}; machine {start}")
    for name, seconds in figures.items():
        print(ratio_line(name, seconds, figures[SERIAL], SERIAL, width=28)
              + f"  {args.runs / seconds:5.2f} runs/s")
    print(f"  2 workers: {figures['1 worker process'] / figures['2 worker processes']:.2f}x the "
          "single worker's speed")
    write_medians(args.json, "bench_robustness", start, references,
                  {name: row(seconds, SERIAL, references, runs_per_second=args.runs / seconds)
                   for name, seconds in figures.items()}, runs=args.runs, repeats=args.repeats)


if __name__ == "__main__":
    main()
