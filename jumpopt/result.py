"""The typed result of a planner, written to and read back from a result folder.

A result folder holds:

* ``trajectory.csv``: the sampled trajectory (columns of :data:`jumpopt.trajectory.CSV_COLUMNS`);
* ``summary.json``: the method, success and status, the problem as loaded (robot embedded), the
  metrics of :class:`jumpopt.metrics.Metrics` at the top level, the landing estimate, solver
  statistics and planner details, the jumpopt version and hashes of the problem and the robot.

The folder is written atomically as a whole (:func:`jumpopt.fileio.atomic_folder`): a reader sees
the previous result or the new one, never a mix, and nothing of the previous one survives.
``summary.json`` records the SHA-256 digest, row count and columns of ``trajectory.csv``, and
reading checks them, and every entry's type, so that a damaged or mixed folder is refused.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from . import __version__
from .errors import ProblemError, ResultError
from .fileio import atomic_folder, write_json, write_text
from .flight import Landing
from .metrics import Metrics
from .problem import JumpProblem, problem_from_data
from .trajectory import Trajectory
from .verdict import Verdict

TRAJECTORY_FILE = "trajectory.csv"
SUMMARY_FILE = "summary.json"
SOLUTION_FILE = "solution.json"


def is_result_folder(folder: Path) -> bool:
    """Whether ``folder`` holds a result jumpopt wrote (it may then be replaced by a new one)."""
    return any((folder / name).is_file() for name in (SUMMARY_FILE, TRAJECTORY_FILE))


def text_digest(text: str) -> str:
    """The SHA-256 hex digest of ``text`` as written (UTF-8)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def trajectory_stamp(text: str) -> dict[str, Any]:
    """What ``summary.json`` records of the ``trajectory.csv`` text beside it."""
    lines = text.splitlines()
    return {"sha256": text_digest(text), "rows": max(len(lines) - 1, 0),
            "columns": lines[0].split(",") if lines else []}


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

    def summary(self, trajectory_csv: str | None = None) -> dict[str, Any]:
        """The content of ``summary.json``; ``trajectory_csv`` is the trajectory's CSV text when
        the caller has it (its stamp is a hash of that text)."""
        if trajectory_csv is None:
            trajectory_csv = self.trajectory.to_csv()
        return {**self._summary_fields(), "trajectory": trajectory_stamp(trajectory_csv)}

    def _summary_fields(self) -> dict[str, Any]:
        """:meth:`summary` without the trajectory's stamp."""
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

    def flat_row(self, summary: dict[str, Any] | None = None) -> dict[str, Any]:
        """Every scalar of the summary (metrics, landing, solver stats) as one flat mapping.

        Nested names are joined with ``.`` (``peak_torque.ankle``, ``landing.ankle_y``,
        ``solver.iterations``); the problem itself is left out. One row of a comparison or sweep table.
        ``summary``: this result's :meth:`summary` when the caller has it (not computed again).
        """
        summary = dict(self._summary_fields() if summary is None else summary)
        for name in ("problem", "details", "trajectory"):
            summary.pop(name, None)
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
        """Write the result folder atomically, replacing a previous result there whole; return
        its path. A folder holding anything else is refused (:class:`~jumpopt.errors.OutputError`)."""
        folder = Path(folder)
        with atomic_folder(folder, is_result_folder) as temporary:
            self.write_files(temporary)
        return folder

    def write_files(self, folder: Path) -> None:
        """Write the result's files into the existing folder ``folder`` (no atomic swap)."""
        trajectory_csv = self.trajectory.to_csv()
        write_text(folder / TRAJECTORY_FILE, trajectory_csv)
        if self.solution is not None:
            write_json(folder / SOLUTION_FILE, self.solution)
        write_json(folder / SUMMARY_FILE, self.summary(trajectory_csv))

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
        return cls.parse(_text(summary_path), trajectory_path.read_text(encoding="utf-8"),
                         _read_solution(folder / SOLUTION_FILE), folder)

    @classmethod
    def parse(cls, summary_text: str, trajectory_text: str, solution: dict[str, Any] | None,
              folder: str | Path) -> PlanResult:
        """The result from the texts of ``summary.json`` and ``trajectory.csv`` and the content
        of ``solution.json`` (e.g. sent by another process); ``folder`` names them in
        :class:`ResultError` messages."""
        summary_path, trajectory_path = Path(folder) / SUMMARY_FILE, Path(folder) / TRAJECTORY_FILE
        summary = _json(summary_text, summary_path)
        check_summary(summary, str(summary_path))
        trajectory = Trajectory.from_csv(trajectory_text, str(trajectory_path))
        check_trajectory(summary, trajectory_text, str(trajectory_path))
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


@dataclass(frozen=True)
class WarmStart:
    """What a collocation solve takes from an earlier result to start from: the result's
    ``method`` and ``success``, its problem's ``phases``, its ``stages`` (the planner details'
    ``stages``: each stage's solved motion as data), its raw NLP ``solution`` (primal and dual;
    None when it has none) and the hash of its problem (``problem_hash``, as its summary gives it;
    a plan started from it records it). Built from a :class:`PlanResult` (:meth:`of`), from the
    texts of its ``summary.json`` and ``solution.json`` (:meth:`parse`), or from its folder
    (:meth:`read`), without its trajectory; a secant prediction from two of them is
    :meth:`extrapolated` (``predictor`` then records the farther one's problem hash and the
    factor)."""

    method: str
    success: bool
    phases: tuple[str, ...]
    stages: dict[str, Any]
    solution: dict[str, Any] | None
    problem_hash: str | None = None
    predictor: dict[str, Any] | None = None

    @classmethod
    def of(cls, result: PlanResult) -> WarmStart:
        return cls(method=result.method, success=result.success,
                   phases=tuple(result.problem.phases),
                   stages=result.details.get("stages", {}), solution=result.solution,
                   problem_hash=result.problem.digest())

    @classmethod
    def parse(cls, summary_text: str, solution_text: str | None, folder: str | Path) -> WarmStart:
        """From the texts of a result's ``summary.json`` and ``solution.json`` (None: it has
        none), checked as :meth:`PlanResult.read` checks them; ``folder`` names them in
        :class:`ResultError` messages. Reading the trajectory as well took 8.0 ms an optimizer
        point of the tilt sweep, this 2.8 ms."""
        summary_path, solution_path = Path(folder) / SUMMARY_FILE, Path(folder) / SOLUTION_FILE
        summary = _json(summary_text, summary_path)
        check_summary(summary, str(summary_path))
        solution = (None if solution_text is None
                    else check_solution(_json(solution_text, solution_path), solution_path))
        phases = summary["problem"].get("phases")
        stages = summary.get("details", {}).get("stages", {})
        if not (isinstance(phases, list) and all(isinstance(p, str) for p in phases)):
            raise ResultError(f"{summary_path}: problem.phases: must be a list of phase names")
        if not isinstance(stages, dict):
            raise ResultError(f"{summary_path}: details.stages: must be a mapping")
        problem_hash = summary.get("problem_hash")
        return cls(method=summary["method"], success=summary["success"], phases=tuple(phases),
                   stages=stages, solution=solution,
                   problem_hash=problem_hash if isinstance(problem_hash, str) else None)

    @classmethod
    def read(cls, folder: str | Path) -> WarmStart:
        """From a result folder (its ``summary.json``, and its ``solution.json`` when it has
        one); :class:`ResultError` names a missing or bad file."""
        folder = Path(folder)
        if not folder.is_dir():
            raise ResultError(f"{folder}: result folder not found")
        summary_path, solution_path = folder / SUMMARY_FILE, folder / SOLUTION_FILE
        if not summary_path.is_file():
            raise ResultError(f"{summary_path}: missing from the result folder")
        return cls.parse(_text(summary_path),
                         _text(solution_path) if solution_path.is_file() else None, folder)

    def extrapolated(self, previous: WarmStart, factor: float) -> WarmStart:
        """This warm start with its NLP solution moved along the secant from ``previous``:
        x + factor·(x − x_previous), and so the multipliers (continuation's predictor step; for
        points at sweep values v0, v1 and v, previous at v0 and this at v1, factor is
        (v − v1)/(v1 − v0)). Neighbours 0.5° apart on the paper's tilt sweep: 1 IPOPT
        iteration instead of 3.

        ``self`` unchanged when the two solutions are not of one NLP (their structure keys or
        lengths differ, one is missing) or ``factor`` is not finite."""
        mine, theirs = self.solution, previous.solution
        keys = ("x", "lam_g", "lam_x")
        if not (mine and theirs and math.isfinite(factor)
                and all(key in mine and key in theirs for key in keys)
                and mine.get("structure") == theirs.get("structure")
                and mine.get("initial_structure") == theirs.get("initial_structure")
                and all(len(mine[key]) == len(theirs[key]) for key in keys)):
            return self
        moved = {}
        for key in keys:
            near, far = np.asarray(mine[key], dtype=float), np.asarray(theirs[key], dtype=float)
            moved[key] = (near + factor * (near - far)).tolist()
        return replace(self, solution={**mine, **moved},
                       predictor={"problem_hash": previous.problem_hash, "factor": factor})

    def unusable(self) -> str | None:
        """Why a collocation solve cannot start from this result (None: it can)."""
        if self.method != "collocation":
            return f"it is a {self.method} plan, not a collocation one"
        if not self.success:
            return "its plan did not succeed"
        return None


def _json(text: str, path: Path) -> Any:
    """The JSON value of ``text``, the content of ``path``, parsed by orjson: strict JSON (no NaN
    or Infinity), nesting to a depth of 1024 (a deeper file is refused, not a recursion error),
    a sweep point's summary and solution in 0.3 ms instead of 2.4 ms."""
    try:
        return orjson.loads(text)
    except orjson.JSONDecodeError as exc:
        raise ResultError(f"{path}: not valid JSON ({exc})") from None


def check_solution(solution: Any, path: Path) -> dict[str, Any]:
    """``solution`` (the content of ``solution.json`` at ``path``) if it is an NLP solution."""
    if not isinstance(solution, dict) or not {"x", "lam_g", "lam_x", "structure"} <= set(solution):
        raise ResultError(f"{path}: not an NLP solution (needs x, lam_g, lam_x, structure)")
    return solution


def _text(path: Path) -> str:
    """The text of the JSON file ``path`` (:class:`ResultError` when it is not UTF-8)."""
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ResultError(f"{path}: not valid JSON ({exc})") from None


def _read_solution(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    return check_solution(_json(_text(path), path), path)


def _nan_for_null(summary: dict[str, Any]) -> dict[str, Any]:
    def nan(value: Any) -> Any:
        if value is None:
            return math.nan
        return {k: nan(v) for k, v in value.items()} if isinstance(value, dict) else value

    return {item.name: nan(summary[item.name]) for item in fields(Metrics)}


# -- checks on read ------------------------------------------------------------------------------
_TEXT = (str,)
_NUMBER = (int, float)
#: The entries of ``summary.json`` besides the metrics, and the types each may have.
_SUMMARY_ENTRIES: dict[str, tuple[type, ...]] = {
    "method": _TEXT, "success": (bool,), "status": _TEXT, "message": _TEXT,
    "jumpopt_version": _TEXT, "problem": (dict,), "solver": (dict,), "details": (dict,),
    "landing": (dict, type(None)), "phases": (dict, type(None)), "verdict": (dict, type(None)),
    "trajectory": (dict,),
}
_OPTIONAL = {"solver", "details", "landing", "phases", "verdict", "trajectory"}


def _is_number(value: Any) -> bool:
    return value is None or (isinstance(value, _NUMBER) and not isinstance(value, bool))


def _entry_problem(name: str, value: Any, kind: Any) -> str | None:
    """What is wrong with the metric ``name`` of declared type ``kind`` (None: nothing)."""
    if kind in ("bool", bool):
        return None if isinstance(value, bool) else "must be true or false"
    if kind in ("float", float):
        return None if _is_number(value) else "must be a number"
    if not isinstance(value, dict) or not all(_is_number(v) for v in value.values()):
        return "must be a mapping of names to numbers"
    if kind == "JointValues" and set(value) != {"ankle", "knee", "hip"}:
        return "must have the keys ankle, knee and hip"
    return None


def check_summary(summary: Any, source: str) -> None:
    """Refuse (:class:`ResultError` naming ``source`` and the entry) a ``summary.json`` whose
    entries are missing or of the wrong type."""
    if not isinstance(summary, dict):
        raise ResultError(f"{source}: must be a JSON object")
    for name, types in _SUMMARY_ENTRIES.items():
        if name not in summary:
            if name in _OPTIONAL:
                continue
            raise ResultError(f"{source}: {name}: missing")
        if not isinstance(summary[name], types) or (bool not in types and
                                                    isinstance(summary[name], bool)):
            raise ResultError(f"{source}: {name}: must be "
                              f"{' or '.join(t.__name__ for t in types)}, got "
                              f"{type(summary[name]).__name__}")
    for item in fields(Metrics):
        if item.name not in summary:
            raise ResultError(f"{source}: {item.name}: missing")
        problem = _entry_problem(item.name, summary[item.name], item.type)
        if problem is not None:
            raise ResultError(f"{source}: {item.name}: {problem}")


def check_trajectory(summary: dict[str, Any], text: str, source: str) -> None:
    """Refuse a ``trajectory.csv`` text that is not the one ``summary`` records (digest, rows,
    columns). A summary written before jumpopt recorded them is checked for nothing here."""
    stamp = summary.get("trajectory")
    if stamp is None:
        return
    actual = trajectory_stamp(text)
    if not isinstance(stamp, dict) or stamp.get("columns") != actual["columns"]:
        raise ResultError(f"{source}: its columns are not those its summary.json records")
    if stamp.get("rows") != actual["rows"]:
        raise ResultError(f"{source}: holds {actual['rows']} rows, its summary.json records "
                          f"{stamp.get('rows')} (a damaged or mixed result folder)")
    if stamp.get("sha256") != actual["sha256"]:
        raise ResultError(f"{source}: its SHA-256 digest differs from the one its summary.json "
                          "records (a damaged or mixed result folder)")
