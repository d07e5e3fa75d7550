"""``jumpopt export-plan``: a plan on a controller's fixed-rate grid, from its own interpolant.

:func:`export_plan` samples a result's plan at t = k/rate, k = 0, 1, … up to the end of its last
phase (the last row lies at or before that end): the phase, the joint angles, rates and the
feed-forward torques, one row per instant.

* the optimizer's plans, every phase: its stage interpolants (``details.stages``: the scheme's
  polynomials and the plan's torque polynomial), the same as trajectory.csv at its samples;
* the heuristic's push-off: its CoM law and inverse kinematics (:func:`jumpopt.judge.plan_motion`),
  with the torques of its inverse dynamics (:func:`jumpopt.metrics.evaluate_samples`);
* other phases (the heuristic's flight): the phase's samples of trajectory.csv, angles and rates
  interpolated as :func:`jumpopt.metrics.interpolate_samples` does (cubic Hermite with the
  samples' own slopes), torques linearly; an instant on a phase boundary belongs to the later
  phase (after a touchdown's impact).

The header gives the robot (name, fingerprint), the tilt, the joint order, the units, the grid,
and the PD gains :mod:`jumpopt.sim` uses by default to track the plan (``SimulationSettings``).
CSV: the header as ``# key: value`` comment lines, then the columns; JSON: ``{"header": {...},
"columns": [...], "rows": [[...], ...]}``.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ProblemError
from .fileio import write_text
from .judge import plan_motion
from .metrics import evaluate_samples, interpolate_samples
from .result import PlanResult
from .robot import JOINTS, leg_model

#: The highest rate export-plan accepts [Hz] (and so at most 100 000 rows per second of plan).
MAX_RATE = 100_000.0
PHASE_ORDER = ("pushoff", "flight", "landing")
COLUMNS = ("t", "phase", *(f"q_{j}" for j in JOINTS), *(f"qd_{j}" for j in JOINTS),
           *(f"tau_{j}" for j in JOINTS))
UNITS = {"t": "s", "phase": "", **{f"q_{j}": "rad" for j in JOINTS},
         **{f"qd_{j}": "rad/s" for j in JOINTS}, **{f"tau_{j}": "N·m" for j in JOINTS}}


@dataclass(frozen=True)
class ExportedPlan:
    """The plan on a uniform grid: ``t`` (n,) [s], ``phase`` (n,), ``q``, ``qd``, ``tau`` (n, 3)
    [rad, rad/s, N·m]; ``header`` plain data (see the module docstring)."""

    t: np.ndarray
    phase: tuple[str, ...]
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    header: dict[str, Any]

    def rows(self) -> list[list[Any]]:
        return [[float(self.t[i]), self.phase[i], *map(float, self.q[i]), *map(float, self.qd[i]),
                 *map(float, self.tau[i])] for i in range(len(self.t))]

    def to_csv(self) -> str:
        lines = [f"# {key}: {json.dumps(value, ensure_ascii=False)}"
                 for key, value in self.header.items()]
        lines.append(",".join(COLUMNS))
        for row in self.rows():
            lines.append(",".join(v if isinstance(v, str) else repr(v) for v in row))
        return "\n".join(lines) + "\n"

    def to_json(self) -> str:
        return json.dumps({"header": self.header, "columns": list(COLUMNS), "rows": self.rows()},
                          ensure_ascii=False, indent=1) + "\n"


def check_rate(rate: float) -> float:
    if not (math.isfinite(rate) and 0.0 < rate <= MAX_RATE):
        raise ProblemError(f"--rate: {rate} Hz is not a controller rate: give 0 < HZ ≤ "
                           f"{MAX_RATE:g} (e.g. --rate 1000)")
    return rate


def _phase_spans(result: PlanResult) -> list[tuple[str, float, float]]:
    trajectory = result.trajectory
    labels = set(trajectory.phase) if trajectory.phase is not None else {"pushoff"}
    phases = [p for p in PHASE_ORDER if p in labels]
    spans = []
    for phase in phases:
        part = trajectory.select(phase)
        spans.append((phase, float(part.t[0]), float(part.t[-1])))
    return spans


def _suggested_gains() -> dict[str, list[float]]:
    from .sim.settings import SimulationSettings  # plain pydantic: no MuJoCo

    settings = SimulationSettings()
    return {"kp [N·m/rad]": list(settings.kp), "kd [N·m·s/rad]": list(settings.kd)}


def _stage_interpolants(result: PlanResult) -> dict:
    """The optimizer's stage interpolants by phase (empty for other planners)."""
    if result.method != "collocation" or not result.details.get("stages"):
        return {}
    from .ocp.stages import StageInterpolant  # the optimizer's wing, imported when needed

    return {name: StageInterpolant.from_data(data)
            for name, data in result.details["stages"].items()}


def export_plan(result: PlanResult, rate: float) -> ExportedPlan:
    """The plan of ``result`` at ``rate`` [Hz] from t = 0 to the end of its last phase."""
    rate = check_rate(rate)
    spans = _phase_spans(result)
    end = spans[-1][2]
    count = int(math.floor(end * rate * (1 + 1e-12))) + 1
    t = np.arange(count) / rate
    q, qd, tau = np.empty((count, 3)), np.empty((count, 3)), np.empty((count, 3))
    phase = np.empty(count, dtype=object)
    problem = result.problem
    model = leg_model(problem.robot)
    stages = _stage_interpolants(result)
    for k, (name, start, stop) in enumerate(spans):
        later = spans[k + 1][1] if k + 1 < len(spans) else math.inf
        mask = (t >= start) & (t < later) & (t <= stop) if k else (t < later) & (t <= stop)
        if not mask.any():
            continue
        phase[mask] = name
        instants = t[mask]
        stage = stages.get(name)
        if stage is not None:            # the optimizer's stage: its polynomials, its torques
            coordinates, rates, _, torques = stage(instants - start)
            q[mask], qd[mask], tau[mask] = coordinates[:, -3:], rates[:, -3:], torques
        elif name == "pushoff":
            angles, rates, accelerations = plan_motion(result)[1](instants)
            q[mask], qd[mask] = angles, rates
            tau[mask] = evaluate_samples(model, problem.tilt, instants, angles, rates,
                                         accelerations).tau
        else:
            part = result.trajectory.select(name)
            q[mask], qd[mask], _ = interpolate_samples(part.t, part.q, part.qd, part.qdd,
                                                       instants)
            tau[mask] = np.column_stack([np.interp(instants, part.t, part.tau[:, j])
                                         for j in range(3)])
    header = {
        "jumpopt": "plan exported for a controller",
        "robot": problem.robot.name, "robot_fingerprint": problem.robot.fingerprint(),
        "problem": problem.name, "method": result.method,
        "tilt [rad]": problem.tilt, "joints": list(JOINTS),
        "units": UNITS, "rate [Hz]": rate, "rows": count, "end [s]": end,
        "phases [s]": {name: [start, stop] for name, start, stop in spans},
        "suggested PD gains (jumpopt simulate's defaults)": _suggested_gains(),
        "verdict ok": None if result.verdict is None else result.verdict.ok,
    }
    return ExportedPlan(t=t, phase=tuple(phase), q=q, qd=qd, tau=tau, header=header)


def run_export_plan(args: argparse.Namespace) -> int:
    """``jumpopt export-plan RESULT_DIR --rate HZ --out FILE [--format csv|json]``."""
    check_rate(args.rate)
    result = PlanResult.read(args.result)
    exported = export_plan(result, args.rate)
    fmt = args.format or ("json" if str(args.out).lower().endswith(".json") else "csv")
    write_text(Path(args.out), exported.to_json() if fmt == "json" else exported.to_csv())
    print(f"{len(exported.t)} rows at {args.rate:g} Hz (t = 0 to {exported.t[-1]:.6g} s, plan "
          f"ends at {exported.header['end [s]']:.6g} s) written to {args.out}")
    return 0
