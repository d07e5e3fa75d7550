"""Benchmark of a sweep: the 41-point, 3-planner tilt sweep (problems/sweeps/paper_tilt.yaml).

Each run is a fresh ``python -m jumpopt sweep`` process into a new folder, so process start, imports,
worker spawn, the model and NLP builds and the writing of every result are included; figures are
left out (``--no-figures``) and timed separately. For 1 and 2 workers, with and without warm starts,
prints the median wall time over the repeats, and from the last run of each the per-point median
solve time and iterations per planner and the parallel efficiency (planner time / workers·wall).

Run: ``python benchmarks/bench_sweep.py [--repeats 3] [--out results/sweeps/bench_sweep.txt]``.
The machine's load average is printed: on a shared machine other processes inflate the times.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SWEEP = REPO / "problems" / "sweeps" / "paper_tilt.yaml"


def run_sweep(folder: Path, workers: int, warm: bool, figures: bool = False) -> float:
    """Wall time [s] of one ``jumpopt sweep`` process."""
    command = [sys.executable, "-m", "jumpopt", "sweep", str(SWEEP), "--out", str(folder),
               "--workers", str(workers), "--quiet"] + ([] if warm else ["--cold"]) \
        + ([] if figures else ["--no-figures"])
    start = time.perf_counter()
    subprocess.run(command, cwd=REPO, check=True, capture_output=True)
    return time.perf_counter() - start


def per_point(folder: Path) -> dict[str, dict[str, float]]:
    """Per planner: median solve time [ms], median iterations, total solve time [s]."""
    rows = list(csv.DictReader((folder / "sweep.csv").open()))
    out = {}
    for variant in dict.fromkeys(row["variant"] for row in rows):
        mine = [row for row in rows if row["variant"] == variant]
        times = [float(row["solve_time"]) for row in mine]
        iterations = [int(row["solver.iterations"]) for row in mine
                      if row.get("solver.iterations")]
        out[variant] = {"median_ms": 1e3 * statistics.median(times), "total_s": sum(times),
                        "iterations": statistics.median(iterations) if iterations else float("nan")}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=None, help="also write the report here")
    args = parser.parse_args()

    lines = [f"jumpopt sweep {SWEEP.relative_to(REPO)}: 41 points x 3 planners = 123 solves; "
             f"{os.cpu_count()} cores; load average before: "
             + " ".join(f"{v:.2f}" for v in os.getloadavg()), ""]
    lines.append("| workers | warm starts | wall [s] (median of "
                 f"{args.repeats}) | runs [s] | parallel efficiency |")
    lines.append("|---:|---|---:|---|---:|")
    details = {}
    with tempfile.TemporaryDirectory() as scratch:
        for workers in (1, 2):
            for warm in (True, False):
                walls = []
                for repeat in range(args.repeats):
                    folder = Path(scratch) / f"w{workers}-{warm}-{repeat}"
                    walls.append(run_sweep(folder, workers, warm))
                details[(workers, warm)] = per_point(folder)
                busy = sum(v["total_s"] for v in details[(workers, warm)].values())
                wall = statistics.median(walls)
                lines.append(f"| {workers} | {'yes' if warm else 'no'} | {wall:.2f} | "
                             + ", ".join(f"{w:.2f}" for w in walls)
                             + f" | {busy / (workers * wall):.0%} |")
        figures = Path(scratch) / "figures"
        with_figures = [run_sweep(figures / str(k), 2, True, figures=True)
                        for k in range(args.repeats)]
    lines += ["", f"2 workers, warm, with the figures: {statistics.median(with_figures):.2f} s "
              "(median)", "",
              "Per point (last run of each setting): median solve time [ms] / median iterations",
              "", "| planner | " + " | ".join(f"{w} worker{'s' * (w > 1)}, {'warm' if h else 'cold'}"
                                            for w, h in details) + " |",
              "|---|" + "---:|" * len(details)]
    for variant in details[(1, True)]:
        cells = []
        for key in details:
            stats = details[key][variant]
            iterations = "" if stats["iterations"] != stats["iterations"] \
                else f" / {stats['iterations']:.0f}"
            cells.append(f"{stats['median_ms']:.1f}{iterations}")
        lines.append(f"| {variant} | " + " | ".join(cells) + " |")
    lines += ["", "load average after: " + " ".join(f"{v:.2f}" for v in os.getloadavg())]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out is not None:
        sys.path.insert(0, str(REPO))
        from jumpopt.fileio import write_text

        write_text(args.out, text)


if __name__ == "__main__":
    main()
