"""Benchmark of the collocation optimizer: build, cold solve, warm re-solve.

For N = 25, 50, 100 knots and φ ∈ {−π/18, 0, π/18} (the paper's case without y_CoM adjustment):
build time (NLP and solver construction), cold-solve median, warm re-solve median at φ + 1°
(primal-dual warm start from the solution at φ), IPOPT iterations and the share of the solve spent
in function evaluations; interpreted (expanded SX) against compiled (JIT, cache warm) evaluation;
forward against inverse dynamics; trapezoidal against Hermite–Simpson at N = 50. Every solve
evaluates the expanded SX (a sweep's evaluation; a one-shot ``jumpopt solve`` evaluates the MX
graph, timed as a process by ``bench_process.py``).

Times are wall-clock medians of repeats in this process (the IPOPT time as CasADi reports it, and
the whole planner call including the initial guess and the dense re-evaluation). Run on an idle
machine: ``python benchmarks/bench_collocation.py [--repeats 7] [--no-jit]``. Each row gives its
cold and warm IPOPT times as ratios to the reference row (N = 50, φ = 0, default settings,
measured first in the same process); the machine and its load are printed, and every row's
medians are written to ``results/benchmarks/bench_collocation.json`` (``--json``).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

from _timing import RESULTS, machine, write_medians

from jumpopt.optimizer import CollocationPlanner
from jumpopt.problem import with_overrides
from jumpopt.reproduce import case_problem

TILTS = (-math.pi / 18, 0.0, math.pi / 18)


def problem(knots: int, tilt: float, **settings):
    overrides = {"method": "collocation", "tilt": tilt, "collocation.knots": knots}
    overrides.update({f"collocation.{k}": v for k, v in settings.items()})
    return with_overrides(case_problem(3, "exact"), overrides)


def measure(planner: CollocationPlanner, knots: int, tilt: float, repeats: int, **settings):
    base = problem(knots, tilt, **settings)
    start = time.perf_counter()
    planner.prepare(base)
    planner.prepare(base, warm=True)
    build = time.perf_counter() - start
    cold_wall, cold_ipopt = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        cold = planner.solve(base)
        cold_wall.append(time.perf_counter() - start)
        cold_ipopt.append(cold.solver["time_total"])
    neighbour = with_overrides(base, {"tilt": tilt + math.radians(1)})
    warm_wall, warm_ipopt = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        warm = planner.solve(neighbour, warm_start=cold)
        warm_wall.append(time.perf_counter() - start)
        warm_ipopt.append(warm.solver["time_total"])
    share = cold.solver["time_function_evaluations"] / max(cold.solver["time_total"], 1e-12)
    return {
        "build": build, "cold": statistics.median(cold_ipopt),
        "cold_call": statistics.median(cold_wall), "cold_iterations": cold.solver["iterations"],
        "warm": statistics.median(warm_ipopt), "warm_call": statistics.median(warm_wall),
        "warm_iterations": warm.solver["iterations"], "evaluation_share": share,
        "success": cold.success and warm.success,
    }


def line(label: str, figures: dict, reference: dict) -> str:
    """One configuration's figures; ``x ref``: its cold and warm IPOPT times as ratios to the
    reference configuration's cold time (N = 50, φ = 0, default settings, measured first)."""
    ratios = (f"x ref {figures['cold'] / reference['cold']:5.2f} / "
              f"{figures['warm'] / reference['cold']:5.2f}")
    return (f"{label:<38} {ratios} | build {figures['build'] * 1e3:7.0f} ms"
            f" | cold {figures['cold'] * 1e3:6.1f} ms"
            f" ({figures['cold_iterations']:3d} it, call {figures['cold_call'] * 1e3:6.1f} ms)"
            f" | warm {figures['warm'] * 1e3:6.1f} ms ({figures['warm_iterations']:2d} it, call "
            f"{figures['warm_call'] * 1e3:6.1f} ms) | eval share {figures['evaluation_share']:4.0%}"
            + ("" if figures["success"] else "  [FAILED]"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--no-jit", action="store_true", help="skip the compiled runs")
    parser.add_argument("--json", default=str(RESULTS / "bench_collocation.json"))
    args = parser.parse_args()
    start = machine()
    print("jumpopt collocation benchmark: medians of", args.repeats, "repeats; IPOPT time (whole "
          "planner call in parentheses); machine", start)
    planner = CollocationPlanner("expanded")   # every repeat on the same evaluation
    reference = measure(planner, 50, 0.0, args.repeats)
    rows = {}

    def row(label: str, figures: dict, reference: dict) -> str:
        rows[label] = {**figures, "cold_ratio": figures["cold"] / reference["cold"],
                       "warm_ratio": figures["warm"] / reference["cold"]}
        return line(label, figures, reference)

    print(row("reference: N= 50 phi= +0.0 deg", reference, reference))
    print("\n-- trapezoidal, inverse dynamics, interpreted (default) --")
    for knots in (25, 50, 100):
        for tilt in TILTS:
            print(row(f"N={knots:3d} phi={math.degrees(tilt):+5.1f} deg", measure(
                planner, knots, tilt, args.repeats), reference))
    print("\n-- dynamics form and scheme, phi = 0 --")
    for knots in (25, 50, 100):
        print(row(f"N={knots:3d} forward dynamics", measure(
            planner, knots, 0.0, args.repeats, dynamics="forward"), reference))
    print(row("N= 50 Hermite-Simpson, inverse", measure(
        planner, 50, 0.0, args.repeats, scheme="hermite_simpson"), reference))
    if not args.no_jit:
        print("\n-- compiled evaluation (JIT; the first build compiles, later runs load the cache) --")
        for knots in (25, 50, 100):
            print(row(f"N={knots:3d} phi=+0.0 deg, JIT", measure(
                planner, knots, 0.0, args.repeats, jit=True), reference))
    print("\n-- FATROP --")
    try:
        print(row("N= 50 phi=+0.0 deg, FATROP", measure(planner, 50, 0.0, args.repeats,
                                                         solver="fatrop"), reference))
    except Exception as exc:   # reported, not hidden: FATROP needs a stage-wise NLP
        print(f"FATROP not measured: {exc}")
    print("load average after:", [round(x, 2) for x in os.getloadavg()])
    write_medians(args.json, "bench_collocation", start,
                  {"reference: N= 50 phi= +0.0 deg, cold IPOPT time": reference["cold"]}, rows,
                  repeats=args.repeats, ratios="cold and warm IPOPT times / the reference's cold")


if __name__ == "__main__":
    main()
