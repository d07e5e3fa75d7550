"""Adaptive mesh refinement: measure every check between the knots, and say where to split.

:func:`measure` samples each stage's interpolant inside every interval and evaluates, with the
shared metric code, what the NLP constrains only at its collocation points:

* stance stages: each joint's torque (the plan's, and the inverse dynamics of the written
  motion, which the verdict judges), speed and position limit and the actuator's torque–speed
  envelope; the ZMP margin and the friction ratio while the ground carries at least
  ``metrics.zmp_force_threshold`` of the weight; N ≥ 0;
* the flight: the joint limits; toe and heel above the plane by the clearance, ramped in and out as
  the NLP's (:func:`jumpopt.problem.required_clearance`);
* every stage: the **dynamics residual** at the quarter points of each interval: the generalized
  forces the written motion needs minus those the written torques supply (fixed base: the joint
  torques; flight: the foot's force and moment, which must vanish, and the joint torques).

Each check has a tolerance (:class:`jumpopt.problem.RefineSettings`); intervals holding a sample
beyond it are refined.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..problem import JumpProblem, required_clearance
from ..robot import JOINTS, LegModel
from .samples import stance_samples
from .stages import Stage, StageInterpolant
from .transcription import Transcription

#: The fractions of each interval where the dynamics residual is measured.
RESIDUAL_POINTS = (0.25, 0.5, 0.75)


@dataclass
class MeshReport:
    """The worst excess of each check beyond its limit (≤ 0: holds), its tolerance and unit, and
    per stage the intervals where a check fails."""

    worst: dict[str, float] = field(default_factory=dict)
    tolerance: dict[str, float] = field(default_factory=dict)
    unit: dict[str, str] = field(default_factory=dict)
    intervals: dict[str, set[int]] = field(default_factory=dict)

    def record(self, stage: str, check: str, excess: np.ndarray, intervals: np.ndarray,
               tolerance: float, unit: str) -> None:
        """Fold the per-sample ``excess`` of ``check`` (in ``unit``) at ``intervals`` in."""
        name = f"{stage}.{check}"
        excess = np.asarray(excess, dtype=float)
        if excess.size == 0:
            return
        self.worst[name] = max(self.worst.get(name, -np.inf), float(np.nanmax(excess)))
        self.tolerance[name], self.unit[name] = tolerance, unit
        failing = np.asarray(intervals)[excess > tolerance]
        if failing.size:
            self.intervals.setdefault(stage, set()).update(int(k) for k in failing)

    @property
    def ok(self) -> bool:
        return not any(self.intervals.values())

    def failing(self) -> list[str]:
        return [name for name, value in self.worst.items() if value > self.tolerance[name]]

    def describe(self) -> str:
        return "; ".join(f"{name} exceeds its limit by {self.worst[name]:.3g} {self.unit[name]} "
                         f"(tolerance {self.tolerance[name]:.3g})" for name in self.failing())

    def summary(self) -> dict:
        return {"ok": self.ok, "split": {stage: len(found) for stage, found in
                                         self.intervals.items()},
                "checks": {name: {"worst_excess": value, "tolerance": self.tolerance[name],
                                  "unit": self.unit[name]} for name, value in self.worst.items()}}


def interior_instants(interpolant: StageInterpolant, per_interval: int
                      ) -> tuple[np.ndarray, np.ndarray]:
    """``per_interval`` instants strictly inside each interval, plus the knots; and the interval
    of each (a knot belongs to the intervals on both sides: it is listed once per side)."""
    t = interpolant.t
    fractions = (np.arange(per_interval) + 0.5) / per_interval
    h = np.diff(t)
    inside = (t[:-1, None] + h[:, None] * fractions[None, :]).ravel()
    owner = np.repeat(np.arange(len(h)), per_interval)
    knots_left, knots_right = t[:-1], t[1:]
    instants = np.concatenate([inside, knots_left, knots_right])
    owners = np.concatenate([owner, np.arange(len(h)), np.arange(len(h))])
    return instants, owners


def _limits(problem: JumpProblem):
    links = problem.robot.links
    position = np.array([link.limits.position for link in links])
    return (position, np.array([link.limits.velocity for link in links]),
            np.array([link.limits.torque for link in links]))


def _joint_checks(report: MeshReport, stage: str, problem: JumpProblem, q, qd, tau, owners,
                  relative: float) -> None:
    position, speed, torque = _limits(problem)
    span = position[:, 1] - position[:, 0]
    for k, joint in enumerate(JOINTS):
        report.record(stage, f"torque_limit.{joint}", (np.abs(tau[:, k]) - torque[k]) / torque[k],
                      owners, relative, "of the limit")
        report.record(stage, f"velocity_limit.{joint}", (np.abs(qd[:, k]) - speed[k]) / speed[k],
                      owners, relative, "of the limit")
        beyond = np.maximum(position[k, 0] - q[:, k], q[:, k] - position[k, 1]) / span[k]
        report.record(stage, f"position_limit.{joint}", beyond, owners, relative, "of the range")
        actuator = problem.robot.links[k].actuator
        if actuator is not None:
            # the NLP's four linear bounds ±τ ± (τ_stall/ω_0)·q̇ ≤ τ_stall, all at once
            slope = actuator.stall_torque / actuator.no_load_speed
            envelope = (np.abs(tau[:, k]) + slope * np.abs(qd[:, k]) - actuator.stall_torque) \
                / actuator.stall_torque
            report.record(stage, f"actuator_envelope.{joint}", envelope, owners, relative,
                          "of the stall torque")


def _stance(report: MeshReport, problem: JumpProblem, model: LegModel, stage: Stage,
            interpolant: StageInterpolant) -> None:
    settings = problem.collocation.refine
    instants, owners = interior_instants(interpolant, settings.samples_per_interval)
    samples = stance_samples(model, problem.tilt, interpolant, instants)
    _joint_checks(report, stage.name, problem, samples.q, samples.qd, samples.tau, owners,
                  settings.relative)
    weight = model.total_mass * model.gravity
    before_end = instants < interpolant.duration if stage.name == "pushoff" else \
        np.ones(instants.shape, bool)
    normal = samples.grf_normal
    report.record(stage.name, "normal_force", np.where(before_end, -normal / weight, -np.inf),
                  owners, settings.residual, "of M·g")
    loaded = before_end & (normal >= problem.metrics.zmp_force_threshold * weight)
    heel, toe = model.support_interval(problem.tilt)
    margin = np.minimum(toe - samples.zmp_y, samples.zmp_y - heel)   # relative to the stage's toe
    required = problem.collocation.zmp_margin
    report.record(stage.name, "zmp_margin", np.where(loaded, required - margin, -np.inf), owners,
                  settings.distance, "m")
    mu = problem.friction_coefficient
    ratio = np.abs(samples.grf_tangential) / np.where(loaded, normal, 1.0)
    report.record(stage.name, "friction", np.where(loaded, (ratio - mu) / mu, -np.inf), owners,
                  settings.relative, "of μ")
    residual_instants, residual_owners = _residual_instants(interpolant)
    q, qd, qdd, tau = interpolant(residual_instants)
    needed = model.evaluate(q, qd, qdd, problem.tilt)["tau"]
    _, _, limits = _limits(problem)
    # the torque the written motion needs (what the verdict judges) within the limit too
    motion_torque = model.evaluate(samples.q, samples.qd, samples.qdd, problem.tilt)["tau"]
    for k, joint in enumerate(JOINTS):
        report.record(stage.name, f"dynamics.{joint}", np.abs(needed[:, k] - tau[:, k]) / limits[k],
                      residual_owners, settings.residual, "of the torque limit")
        report.record(stage.name, f"motion_torque_limit.{joint}",
                      (np.abs(motion_torque[:, k]) - limits[k]) / limits[k], owners,
                      settings.relative, "of the limit")


def _flight(report: MeshReport, problem: JumpProblem, model: LegModel, stage: Stage,
            interpolant: StageInterpolant) -> None:
    settings = problem.collocation.refine
    instants, owners = interior_instants(interpolant, settings.samples_per_interval)
    Q, dQ, ddQ, tau = interpolant(instants)
    _joint_checks(report, stage.name, problem, Q[:, 3:], dQ[:, 3:], tau, owners,
                  settings.relative)
    heights = np.asarray(model.floating.plane_heights.map(len(instants))(Q.T, problem.tilt)).T
    # the clearance above the take-off plane, ramped in and out as the NLP's
    required = required_clearance(problem.flight.clearance, instants, interpolant.duration)
    report.record(stage.name, "clearance", (required[:, None] - heights).max(axis=1), owners,
                  settings.distance, "m")
    residual_instants, residual_owners = _residual_instants(interpolant)
    Q, dQ, ddQ, tau = interpolant(residual_instants)
    forces = np.asarray(model.floating.inverse_dynamics.map(len(residual_instants))(
        Q.T, dQ.T, ddQ.T)).T
    weight = model.total_mass * model.gravity
    report.record(stage.name, "dynamics.foot_force",
                  np.abs(forces[:, :2]).max(axis=1) / weight, residual_owners, settings.residual,
                  "of M·g")
    report.record(stage.name, "dynamics.foot_moment",
                  np.abs(forces[:, 2]) / (weight * model.foot_length), residual_owners,
                  settings.residual, "of M·g·l_foot")
    _, _, limits = _limits(problem)
    for k, joint in enumerate(JOINTS):
        report.record(stage.name, f"dynamics.{joint}",
                      np.abs(forces[:, 3 + k] - tau[:, k]) / limits[k], residual_owners,
                      settings.residual, "of the torque limit")


def _residual_instants(interpolant: StageInterpolant) -> tuple[np.ndarray, np.ndarray]:
    t, h = interpolant.t[:-1], np.diff(interpolant.t)
    fractions = np.asarray(RESIDUAL_POINTS)
    instants = (t[:, None] + h[:, None] * fractions[None, :]).ravel()
    return instants, np.repeat(np.arange(len(h)), len(fractions))


def measure(problem: JumpProblem, model: LegModel, transcription: Transcription,
            x: np.ndarray) -> MeshReport:
    """Every check of every stage between the knots of the solution ``x``."""
    report = MeshReport()
    interpolants = transcription.interpolants(x)
    for stage in transcription.stages:
        check = _flight if stage.name == "flight" else _stance
        check(report, problem, model, stage, interpolants[stage.name])
    return report
