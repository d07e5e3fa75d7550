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

Importing this package imports neither MuJoCo nor matplotlib.
"""

from .disturbance import Disturbance
from .measures import FIGURE_FILE, SIMULATION_FILE, TRACE_COLUMNS, TRACE_FILE, Check
from .plan import check_robot, read_plan, robot_differences
from .reference import FlightReference, PlanReference
from .report import SimulationReport
from .run import RawRun, check_simulable, has_landing, import_mujoco, run_simulation
from .settings import SimulationSettings, SimulationTolerances
from .simulate import simulate_folder, simulate_result

__all__ = [
    "FIGURE_FILE", "SIMULATION_FILE", "TRACE_COLUMNS", "TRACE_FILE", "Check", "Disturbance",
    "FlightReference", "PlanReference", "RawRun", "SimulationReport", "SimulationSettings",
    "SimulationTolerances", "check_robot", "check_simulable", "has_landing", "import_mujoco",
    "read_plan", "robot_differences", "run_simulation", "simulate_folder", "simulate_result",
]
