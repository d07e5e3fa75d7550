"""Benchmark of the robustness campaign: runs per second on 2 worker processes beside 1 worker.

Both are measured in the same run, on the same plan (the paper's case 3, heuristic: a push-off
and its flight to touchdown) with the default perturbations; each campaign starts in an empty
folder, so the workers' start (spawning, importing jumpopt) is included, and each plays its
nominal (unperturbed) run in this process at the end. Prints medians over
repeats. Run: ``python benchmarks/bench_robustness.py [--runs 8] [--repeats 3]`` (needs the
``sim`` extra).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from _timing import median_time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=8, help="runs per campaign")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    from jumpopt.planners import solve
    from jumpopt.robust import run_campaign

    plan = solve("problems/paper/case03.yaml")

    def campaign(workers: int, executor: str = "process") -> None:
        with tempfile.TemporaryDirectory() as folder:
            run_campaign(plan, args.runs, Path(folder) / "store", workers=workers, executor=executor)

    serial = median_time(lambda: campaign(1, "serial"), args.repeats)
    one = median_time(lambda: campaign(1), args.repeats)
    two = median_time(lambda: campaign(2), args.repeats)
    print(f"{args.runs} runs of case03 (heuristic), default perturbations, median of {args.repeats}:")
    print(f"  in this process (serial)   : {serial:7.2f} s  {args.runs / serial:5.2f} runs/s")
    print(f"  1 worker process           : {one:7.2f} s  {args.runs / one:5.2f} runs/s")
    print(f"  2 worker processes         : {two:7.2f} s  {args.runs / two:5.2f} runs/s "
          f"({one / two:.2f}x the single worker)")


if __name__ == "__main__":
    main()
