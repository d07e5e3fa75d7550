"""Benchmark of the MuJoCo check: MJCF generation and compilation, one simulation, the figure.

Prints medians over repeats (wall clock, one process). Run: ``python benchmarks/bench_sim.py``
(needs the ``sim`` extra).
"""

from __future__ import annotations

import argparse
import tempfile

from _timing import median_time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()

    import matplotlib  # noqa: F401  (import time is not figure time)
    import mujoco

    from jumpopt.export import MjcfOptions, mjcf_text
    from jumpopt.planners import solve
    from jumpopt.robot import load_robot
    from jumpopt.sim import SimulationSettings, simulate_result

    robot = load_robot("miyadaira2018")
    compile_time = median_time(
        lambda: mujoco.MjModel.from_xml_string(mjcf_text(robot, MjcfOptions())), args.repeats)
    plan = solve("problems/paper/case03.yaml")
    report = simulate_result(plan)
    simulate = median_time(lambda: simulate_result(plan), args.repeats)
    steps = report.trace.t[-1] - report.trace.t[0]
    fine = median_time(lambda: simulate_result(plan, SimulationSettings(timestep=5e-5)),
                       max(3, args.repeats // 3))
    with tempfile.TemporaryDirectory() as folder:
        write = median_time(lambda: report.write(folder), max(3, args.repeats // 3))
    print(f"MJCF text + compile                       : {compile_time * 1e3:8.2f} ms (median of "
          f"{args.repeats})")
    print(f"simulate case03, dt 1e-4 s ({steps:.3f} s sim) : {simulate * 1e3:8.1f} ms (median of "
          f"{args.repeats})")
    print(f"simulate case03, dt 5e-5 s                : {fine * 1e3:8.1f} ms")
    print(f"write simulation.json, trace, figure      : {write * 1e3:8.1f} ms")


if __name__ == "__main__":
    main()
