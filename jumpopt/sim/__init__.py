"""Plans played back in MuJoCo: the exported leg free on its plane, planned torques plus joint PD.

Modules, each importing only those above it (no cycle):

* :mod:`~jumpopt.sim.settings`: every setting and check tolerance (plain pydantic models);
* :mod:`~jumpopt.sim.plan`: reading a result folder and checking its robot;
* :mod:`~jumpopt.sim.disturbance`: a run's departures from the nominal model (none by default);
* :mod:`~jumpopt.sim.reference`: what the controller tracks (the plan in time, after its end);
* :mod:`~jumpopt.sim.run`: one MuJoCo run (the only module that imports MuJoCo), plain arrays out;
* :mod:`~jumpopt.sim.measures`: checks, measures and trace as plain data; the file names;
* :mod:`~jumpopt.sim.figure`: the overlay figure; :mod:`~jumpopt.sim.report`: the report and
  its files;
* :mod:`~jumpopt.sim.evaluate`: from a raw run to its report (events, measures, checks);
* :mod:`~jumpopt.sim.simulate`: :func:`simulate_result` and :func:`simulate_folder`.

Importing this package imports neither MuJoCo nor matplotlib, nor any of its modules: the names
below are imported when first used, so that a sweep that only names :data:`SIMULATION_FILE` does
not import the simulation's machinery (about 30 ms of each sweep's start).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .disturbance import Disturbance as Disturbance
    from .measures import FIGURE_FILE as FIGURE_FILE
    from .measures import SIMULATION_FILE as SIMULATION_FILE
    from .measures import TRACE_COLUMNS as TRACE_COLUMNS
    from .measures import TRACE_FILE as TRACE_FILE
    from .measures import Check as Check
    from .plan import check_robot as check_robot
    from .plan import read_plan as read_plan
    from .plan import robot_differences as robot_differences
    from .reference import FlightReference as FlightReference
    from .reference import PlanReference as PlanReference
    from .report import SimulationReport as SimulationReport
    from .run import RawRun as RawRun
    from .run import check_simulable as check_simulable
    from .run import has_landing as has_landing
    from .run import import_mujoco as import_mujoco
    from .run import run_simulation as run_simulation
    from .settings import SimulationSettings as SimulationSettings
    from .settings import SimulationTolerances as SimulationTolerances
    from .simulate import simulate_folder as simulate_folder
    from .simulate import simulate_result as simulate_result

#: Each public name and the module of this package that defines it.
_HOMES = {
    "Disturbance": "disturbance", "FIGURE_FILE": "measures", "SIMULATION_FILE": "measures",
    "TRACE_COLUMNS": "measures", "TRACE_FILE": "measures", "Check": "measures",
    "check_robot": "plan", "read_plan": "plan", "robot_differences": "plan",
    "FlightReference": "reference", "PlanReference": "reference", "SimulationReport": "report",
    "RawRun": "run", "check_simulable": "run", "has_landing": "run", "import_mujoco": "run",
    "run_simulation": "run", "SimulationSettings": "settings",
    "SimulationTolerances": "settings", "simulate_folder": "simulate",
    "simulate_result": "simulate",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str) -> Any:
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_HOMES[name]}", __name__), name)
