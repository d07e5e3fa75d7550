"""Benchmark of the MuJoCo check: MJCF generation and compilation, one simulation, the figure.

Prints medians over repeats (wall clock, one process), each as a ratio to the reference solve
measured in the same run (:func:`_timing.reference_solve`: IPOPT on a fixed problem, none of
jumpopt's code), and writes them to ``results/benchmarks/bench_sim.json`` (``--json``). Run:
``python benchmarks/bench_sim.py`` (needs the ``sim`` extra).
"""

from __future__ import annotations

import argparse
import tempfile

from _timing import REFERENCE_SOLVE, RESULTS, machine, median_time, reference_solve
from _timing import report as report_medians


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--json", default=str(RESULTS / "bench_sim.json"))
    args = parser.parse_args()
    start = machine()

    import matplotlib  # noqa: F401  (import time is not figure time)
    import mujoco

    from jumpopt.export import MjcfOptions, mjcf_text
    from jumpopt.planners import solve
    from jumpopt.robot import load_robot
    from jumpopt.sim import SimulationSettings, simulate_result

    reference = reference_solve()
    robot = load_robot("miyadaira2018")
    plan = solve("problems/paper/case03.yaml")
    report = simulate_result(plan)
    span = report.trace.t[-1] - report.trace.t[0]
    few = max(3, args.repeats // 3)
    figures = {REFERENCE_SOLVE: median_time(reference, args.repeats)}
    figures["MJCF text + compile"] = median_time(
        lambda: mujoco.MjModel.from_xml_string(mjcf_text(robot, MjcfOptions())), args.repeats)
    figures[f"simulate case03, dt 1e-4 s ({span:.3f} s simulated)"] = median_time(
        lambda: simulate_result(plan), args.repeats)
    figures["simulate case03, dt 5e-5 s"] = median_time(
        lambda: simulate_result(plan, SimulationSettings(timestep=5e-5)), few)
    with tempfile.TemporaryDirectory() as folder:
        figures["write simulation.json, trace, figure"] = median_time(
            lambda: report.write(folder), few)
    print(f"MuJoCo check: medians of {args.repeats} ({few} for the last two); machine {start}")
    report_medians(args.json, "bench_sim", start,
           {name: (seconds, REFERENCE_SOLVE) for name, seconds in figures.items()},
           repeats=args.repeats)

if __name__ == "__main__":
    main()
