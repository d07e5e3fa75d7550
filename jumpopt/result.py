"""The typed result of a planner, written to and read back from a result folder.

A result folder holds:

* ``trajectory.csv``: the sampled trajectory (columns of :data:`jumpopt.trajectory.CSV_COLUMNS`);
* ``summary.json``: the method, success and status, the problem as loaded (robot embedded), the
  metrics of :class:`jumpopt.metrics.Metrics` at the top level, the landing estimate, solver
  statistics and planner details, the jumpopt version and hashes of the problem and the robot.

Both files are written atomically; ``summary.json`` is written last, so a folder with a summary
always has the trajectory that summary describes.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import __version__
from .errors import ProblemError, ResultError
from .fileio import write_json, write_text
from .flight import Landing
from .metrics import Metrics
from .problem import JumpProblem, problem_from_data
from .trajectory import Trajectory
from .verdict import Verdict

TRAJECTORY_FILE = "trajectory.csv"
SUMMARY_FILE = "summary.json"
SOLUTION_FILE = "solution.json"


@dataclass(frozen=True)
class PlanResult:
    """What a planner returns: the trajectory, its metrics and how it was obtained.

    ``success`` is False when a solver failed; the trajectory is then its last iterate and
    ``message`` says why. ``solver`` holds solver statistics (status, iterations, times),
    ``details`` planner-specific data (e.g. the heuristic's CoM-law coefficients), ``phases`` the
    per-phase summary of a multi-phase plan (durations, touchdown, impact, landing), ``solution``
    an optimizer's raw NLP solution (primal and dual, for warm starts; ``solution.json``),
    ``verdict`` the plan's one verdict (:func:`jumpopt.judge.plan_verdict`; None until judged).
    """

    method: str
    problem: JumpProblem
    trajectory: Trajectory
    metrics: Metrics
    landing: Landing | None = None
    success: bool = True
    status: str = "ok"
    message: str = ""
    solver: dict[str, Any] = field(default_factory=dict)
    details: dict[str, Any] = field(default_factory=dict)
    phases: dict[str, Any] | None = None
    solution: dict[str, Any] | None = None
    version: str = __version__
    verdict: Verdict | None = None

    def summary(self) -> dict[str, Any]:
        """The content of ``summary.json``."""
        return {
            "method": self.method,
            "success": self.success,
            "status": self.status,
            "message": self.message,
            "verdict": self.verdict.to_data() if self.verdict is not None else None,
            "jumpopt_version": self.version,
            "problem_hash": self.problem.digest(),
            "robot_fingerprint": self.problem.robot.fingerprint(),
            **self.metrics.to_dict(),
            "landing": self.landing.to_dict() if self.landing is not None else None,
            "phases": self.phases,
            "solver": self.solver,
            "details": self.details,
            "problem": self.problem.to_data(),
        }

    def flat_row(self) -> dict[str, Any]:
        """Every scalar of the summary (metrics, landing, solver stats) as one flat mapping.

        Nested names are joined with ``.`` (``peak_torque.ankle``, ``landing.ankle_y``,
        ``solver.iterations``); the problem itself is left out. One row of a comparison or sweep table.
        """
        summary = self.summary()
        summary.pop("problem")
        summary.pop("details")
        row: dict[str, Any] = {}

        def add(prefix: str, value: Any) -> None:
            if isinstance(value, dict):
                for key, item in value.items():
                    add(f"{prefix}.{key}" if prefix else str(key), item)
            elif isinstance(value, bool | int | float | str) or value is None:
                row[prefix] = value

        add("", summary)
        return row

    def write(self, folder: str | Path) -> Path:
        """Write the result folder (created if needed); return its path."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        write_text(folder / TRAJECTORY_FILE, self.trajectory.to_csv())
        if self.solution is not None:
            write_json(folder / SOLUTION_FILE, self.solution)
        write_json(folder / SUMMARY_FILE, self.summary())
        return folder

    @classmethod
    def read(cls, folder: str | Path) -> PlanResult:
        """Read a result folder written by :meth:`write`; :class:`ResultError` names a bad file."""
        folder = Path(folder)
        if not folder.is_dir():
            raise ResultError(f"{folder}: result folder not found")
        summary_path, trajectory_path = folder / SUMMARY_FILE, folder / TRAJECTORY_FILE
        for path in (summary_path, trajectory_path):
            if not path.is_file():
                raise ResultError(f"{path}: missing from the result folder")
        try:
            summary_text = summary_path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise ResultError(f"{summary_path}: not valid JSON ({exc})") from None
        return cls.parse(summary_text, trajectory_path.read_text(encoding="utf-8"),
                         _read_solution(folder / SOLUTION_FILE), folder)

    @classmethod
    def parse(cls, summary_text: str, trajectory_text: str, solution: dict[str, Any] | None,
              folder: str | Path) -> PlanResult:
        """The result from the texts of ``summary.json`` and ``trajectory.csv`` and the content
        of ``solution.json`` (e.g. sent by another process); ``folder`` names them in
        :class:`ResultError` messages."""
        summary_path, trajectory_path = Path(folder) / SUMMARY_FILE, Path(folder) / TRAJECTORY_FILE
        try:
            summary = json.loads(summary_text, parse_constant=None)
        except json.JSONDecodeError as exc:
            raise ResultError(f"{summary_path}: not valid JSON ({exc})") from None
        trajectory = Trajectory.from_csv(trajectory_text, str(trajectory_path))
        try:
            problem = problem_from_data(summary["problem"], f"{summary_path}: problem")
            metrics = Metrics.from_dict(_nan_for_null(summary))
            landing = (Landing.from_dict(summary["landing"]) if summary.get("landing") else None)
            return cls(method=summary["method"], problem=problem, trajectory=trajectory,
                       metrics=metrics, landing=landing, success=summary["success"],
                       status=summary["status"], message=summary["message"],
                       solver=summary.get("solver", {}), details=summary.get("details", {}),
                       phases=summary.get("phases"), solution=solution,
                       version=summary["jumpopt_version"],
                       verdict=(Verdict.from_data(summary["verdict"]) if summary.get("verdict")
                                else None))
        except ProblemError as exc:
            raise ResultError(str(exc)) from None
        except (KeyError, TypeError) as exc:
            raise ResultError(f"{summary_path}: missing or malformed entry {exc}") from None


def _read_solution(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    try:
        solution = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ResultError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(solution, dict) or not {"x", "lam_g", "lam_x", "structure"} <= set(solution):
        raise ResultError(f"{path}: not an NLP solution (needs x, lam_g, lam_x, structure)")
    return solution


def _nan_for_null(summary: dict[str, Any]) -> dict[str, Any]:
    return {k: (float("nan") if v is None else v) for k, v in summary.items()}
