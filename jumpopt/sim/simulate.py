"""The one call: simulate a plan (or a result folder) in MuJoCo and judge it."""

from __future__ import annotations

from pathlib import Path

from ..result import PlanResult
from ..robot import RobotSpec
from .disturbance import Disturbance
from .evaluate import build_report
from .plan import check_robot, read_plan
from .report import SimulationReport
from .run import run_simulation
from .settings import SimulationSettings


def simulate_result(result: PlanResult, settings: SimulationSettings | None = None,
                    robot: RobotSpec | None = None,
                    disturbance: Disturbance | None = None) -> SimulationReport:
    """Simulate a plan in MuJoCo and judge it (:mod:`jumpopt.sim.run`, :mod:`jumpopt.sim.evaluate`).

    ``robot``, when given, must be the robot the plan was made for (:class:`RobotError`
    otherwise); ``disturbance`` perturbs the simulated world (default: none). A plan that lands on
    another plane than it takes off from is refused (:class:`ProblemError` naming
    ``flight.landing_height``). Returns plain data; ``report.write(folder)`` saves it."""
    settings = settings or SimulationSettings()
    if robot is not None:
        check_robot(result, robot)
    return build_report(result, run_simulation(result, settings, disturbance), settings)


def simulate_folder(folder: str | Path, settings: SimulationSettings | None = None,
                    robot_file: str | Path | None = None) -> SimulationReport:
    """Read a result folder (checked by :func:`read_plan`) and simulate it."""
    return simulate_result(read_plan(folder, robot_file), settings)
