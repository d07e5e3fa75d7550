"""Benchmark of a sweep: the 41-point, 3-planner tilt sweep (problems/sweeps/paper_tilt.yaml).

Each run is a fresh ``python -m jumpopt sweep`` process into a new folder, so process start, imports,
worker start, loading the solvers and the writing of every result are included (the solver cache
and Python's bytecode cache are filled by an untimed first run); figures are left out
(``--no-figures``) and timed separately. For 1 and 2 workers, with and without warm starts,
prints the median wall time over the repeats as a ratio to ``python -c "import casadi, numpy"``
(timed before every sweep run, the median of them all), and from the last run of each the
per-point median solve time and iterations per planner and the parallel efficiency (planner time
/ workers·wall). Writes the medians to ``results/benchmarks/bench_sweep.json`` (``--json``).

Run: ``python benchmarks/bench_sweep.py [--repeats 3] [--out results/sweeps/bench_sweep.txt]``.
The machine's load average is printed: on a shared machine other processes inflate the times.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import sys
import tempfile
from pathlib import Path

from _timing import RESULTS, machine, write_medians
from _timing import row as median_row
from bench_process import BARE, BYTECODE, process_time

REPO = Path(__file__).resolve().parents[1]
SWEEP = REPO / "problems" / "sweeps" / "paper_tilt.yaml"
#: The solver cache of every timed run (set by :func:`main`: a scratch folder).
CACHE: dict[str, Path] = {}
#: The bare import's times, one before every timed sweep.
BARE_TIMES: list[float] = []


def run_sweep(folder: Path, workers: int, warm: bool, figures: bool = False) -> float:
    """Wall time [s] of one ``jumpopt sweep`` process, after one timed bare import."""
    BARE_TIMES.append(process_time([sys.executable, "-c", "import casadi, numpy"], CACHE["path"]))
    command = [sys.executable, "-m", "jumpopt", "sweep", str(SWEEP), "--out", str(folder),
               "--workers", str(workers), "--quiet"] + ([] if warm else ["--cold"]) \
        + ([] if figures else ["--no-figures"])
    return process_time(command, CACHE["path"])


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
    parser.add_argument("--json", default=str(RESULTS / "bench_sweep.json"))
    args = parser.parse_args()
    start = machine()

    lines = [f"jumpopt sweep {SWEEP.relative_to(REPO)}: 41 points x 3 planners = 123 solves; "
             f"{os.cpu_count()} cores; load average before: "
             + " ".join(f"{v:.2f}" for v in os.getloadavg()), ""]
    lines.append("| workers | warm starts | wall [s] (median of "
                 f"{args.repeats}) | runs [s] | parallel efficiency |")
    lines.append("|---:|---|---:|---|---:|")
    details, walls_of = {}, {}
    with tempfile.TemporaryDirectory() as scratch:
        BYTECODE["prefix"] = Path(scratch) / "pycache"
        CACHE["path"] = Path(scratch) / "cache"
        run_sweep(Path(scratch) / "untimed", 2, True)          # fills both caches
        BARE_TIMES.clear()
        for workers in (1, 2):
            for warm in (True, False):
                walls = []
                for repeat in range(args.repeats):
                    folder = Path(scratch) / f"w{workers}-{warm}-{repeat}"
                    walls.append(run_sweep(folder, workers, warm))
                details[(workers, warm)] = per_point(folder)
                busy = sum(v["total_s"] for v in details[(workers, warm)].values())
                wall = statistics.median(walls)
                walls_of[f"{workers} worker{'s' * (workers > 1)}, "
                         f"{'warm' if warm else 'cold'}, no figures"] = wall
                lines.append(f"| {workers} | {'yes' if warm else 'no'} | {wall:.2f} | "
                             + ", ".join(f"{w:.2f}" for w in walls)
                             + f" | {busy / (workers * wall):.0%} |")
        figures = Path(scratch) / "figures"
        with_figures = [run_sweep(figures / str(k), 2, True, figures=True)
                        for k in range(args.repeats)]
    walls_of["2 workers, warm, with the figures"] = statistics.median(with_figures)
    bare = statistics.median(BARE_TIMES)
    references = {BARE: bare}
    lines += ["", f"2 workers, warm, with the figures: {statistics.median(with_figures):.2f} s "
              "(median)", "", f"As ratios to the {BARE} (median of {len(BARE_TIMES)}, one before "
              f"every sweep: {bare:.3f} s):", ""]
    lines += [f"  {name}: {wall:.2f} s = {wall / bare:.1f}x" for name, wall in walls_of.items()]
    lines += ["",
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
    write_medians(args.json, "bench_sweep", start, references,
                  {name: median_row(wall, BARE, references) for name, wall in walls_of.items()},
                  repeats=args.repeats, sweep=str(SWEEP.relative_to(REPO)),
                  per_point={f"{w} worker{'s' * (w > 1)}, {'warm' if h else 'cold'}": value
                             for (w, h), value in details.items()})


if __name__ == "__main__":
    main()
