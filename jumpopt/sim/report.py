"""The judged simulation of one plan (:class:`SimulationReport`) and the files it writes.

``report.write(folder)`` writes, each atomically,

* ``simulation.json``: the verdict, one entry per check (value, tolerance, unit, pass), the
  measures of :class:`~jumpopt.sim.measures.SimulationMeasures`, the settings, the plan's identity
  and the versions;
* ``simulation_trace.csv``: the simulated trajectory at ``record_interval``, and at every step
  around take-off (:data:`~jumpopt.sim.measures.TRACE_COLUMNS`);
* ``simulation.png``: planned against simulated CoM height, joint angles, ground reaction and
  centre of pressure (:func:`jumpopt.sim.figure.simulation_figure`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .. import __version__
from ..fileio import write_json, write_text
from ..result import PlanResult
from .figure import simulation_figure
from .measures import FIGURE_FILE, SIMULATION_FILE, TRACE_FILE, Check, SimulationMeasures, SimulationTrace


@dataclass(frozen=True)
class SimulationReport:
    """The judged simulation of one plan: checks, measures, the trace and the plan itself."""

    plan: PlanResult
    checks: tuple[Check, ...]
    measures: SimulationMeasures
    trace: SimulationTrace
    settings: dict[str, Any]
    friction: float
    stopped_by: str
    mujoco_version: str
    version: str = __version__
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def passed(self) -> bool:
        """True when every check passed."""
        return all(check.passed for check in self.checks)

    def check(self, name: str) -> Check:
        """The check called ``name``."""
        for item in self.checks:
            if item.name == name:
                return item
        raise KeyError(f"no check named {name!r}; checks are {[c.name for c in self.checks]}")

    def to_dict(self) -> dict[str, Any]:
        """The content of ``simulation.json``."""
        problem = self.plan.problem
        return {
            "passed": self.passed,
            "checks": [asdict(check) for check in self.checks],
            "measures": self.measures.to_dict(),
            "notes": list(self.notes),
            "plan": {"method": self.plan.method, "name": problem.name, "success": self.plan.success,
                     "problem_hash": problem.digest(),
                     "robot_fingerprint": problem.robot.fingerprint(), "tilt": problem.tilt},
            "friction": self.friction,
            "stopped_by": self.stopped_by,
            "settings": self.settings,
            "jumpopt_version": self.version,
            "mujoco_version": self.mujoco_version,
        }

    def flat_row(self) -> dict[str, Any]:
        """Verdicts and measures as one flat mapping (``check.takeoff_time``, ``takeoff_time``,
        ``tracking_error_max.ankle``, …): one row of a comparison or sweep table."""
        row: dict[str, Any] = {"sim.passed": self.passed}
        for check in self.checks:
            row[f"sim.check.{check.name}"] = check.passed
        for name, value in self.measures.to_dict().items():
            if isinstance(value, dict):
                row.update({f"sim.{name}.{key}": item for key, item in value.items()})
            else:
                row[f"sim.{name}"] = value
        return row

    def figure(self):
        """The overlay figure (a matplotlib Figure; see :mod:`jumpopt.sim.figure`)."""
        return simulation_figure(self.plan, self.trace, self.measures, self.checks, self.friction)

    def write(self, folder: str | Path, figure: bool = True) -> Path:
        """Write ``simulation.json``, ``simulation_trace.csv`` and (``figure``) ``simulation.png``."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        write_text(folder / TRACE_FILE, self.trace.to_csv())
        if figure:
            self.write_figure(folder)
        write_json(folder / SIMULATION_FILE, self.to_dict())
        return folder

    def write_figure(self, folder: str | Path) -> Path:
        """Write ``simulation.png`` to ``folder`` (atomically); return its path."""
        from ..plots import save_figure

        return save_figure(self.figure(), Path(folder) / FIGURE_FILE, dpi=100)
