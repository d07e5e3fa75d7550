"""Reading a result folder for simulation, and checking that its robot is the one it was made for."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..errors import ResultError, RobotError
from ..result import SUMMARY_FILE, PlanResult
from ..robot import RobotSpec, load_robot


def _flatten(data: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(data, dict):
        out: dict[str, Any] = {}
        for key, value in data.items():
            out.update(_flatten(value, f"{prefix}.{key}" if prefix else str(key)))
        return out
    if isinstance(data, list | tuple):
        out = {}
        for index, value in enumerate(data):
            out.update(_flatten(value, f"{prefix}[{index}]"))
        return out
    return {prefix: data}


def robot_differences(planned: RobotSpec, current: RobotSpec, limit: int = 4) -> list[str]:
    """The fields in which two robot specs differ, as ``path: planned → current`` (at most ``limit``)."""
    old, new = _flatten(planned.model_dump(mode="json")), _flatten(current.model_dump(mode="json"))
    keys = sorted(set(old) | set(new))
    changes = [f"{key}: {old.get(key)!r} → {new.get(key)!r}" for key in keys
               if old.get(key) != new.get(key)]
    return changes[:limit] + ([f"and {len(changes) - limit} more"] if len(changes) > limit else [])


def check_robot(result: PlanResult, robot: RobotSpec, source: str = "robot") -> None:
    """Raise :class:`RobotError` when ``robot`` is not the robot ``result`` was planned for."""
    planned = result.problem.robot
    if robot.fingerprint() == planned.fingerprint():
        return
    changes = "; ".join(robot_differences(planned, robot))
    raise RobotError(f"{source}: this robot (fingerprint {robot.fingerprint()}) is not the one the "
                     f"plan was made for (fingerprint {planned.fingerprint()}): {changes}. "
                     "Re-plan with this robot, or simulate with the robot file the plan was made for")


def read_plan(folder: str | Path, robot_file: str | Path | None = None) -> PlanResult:
    """Read a result folder for simulation and check that its robot is consistent.

    The robot fingerprint stored in ``summary.json`` must match the robot embedded there, and, when
    ``robot_file`` is given, that file's robot. Raises :class:`ResultError` or :class:`RobotError`.
    """
    folder = Path(folder)
    result = PlanResult.read(folder)
    summary_path = folder / SUMMARY_FILE
    stored = json.loads(summary_path.read_text(encoding="utf-8")).get("robot_fingerprint")
    embedded = result.problem.robot.fingerprint()
    if stored != embedded:
        raise ResultError(f"{summary_path}: robot_fingerprint {stored!r} does not match the robot "
                          f"embedded in the file ({embedded}): the summary was edited or is corrupt; "
                          "re-plan the problem")
    if robot_file is not None:
        check_robot(result, load_robot(robot_file), str(robot_file))
    return result
