"""Adaptive mesh refinement: measure every check between the knots, and say where to split.

:func:`measure` samples each stage's interpolant inside every interval and evaluates, with the
shared metric code and the verdict's checks (:mod:`jumpopt.verdict`, with the refinement's own
tolerances), what the NLP constrains only at its collocation points:

* stance stages: each joint's torque (the plan's, and the inverse dynamics of the written
  motion, which the verdict judges), speed and position limit and the actuator's torque–speed
  envelope; the ZMP margin and the friction ratio while the ground carries at least
  ``metrics.zmp_force_threshold`` of the weight; N ≥ 0; in the push-off, the same at each tilt
  scenario (:func:`jumpopt.scenarios.scenario_checks`, the torque the motion needs there);
* the flight: the joint limits; toe and heel above the plane by the clearance, as the NLP
  requires it after lift-off and before touchdown (:func:`jumpopt.problem.required_clearance`);
* every stage: the **dynamics residual** at the quarter points of each interval: the generalized
  forces the written motion needs minus those the written torques supply (fixed base: the joint
  torques; flight: the foot's force and moment, which must vanish, and the joint torques).

Each check has a tolerance (:class:`jumpopt.problem.RefineSettings`); intervals holding a sample
beyond it are refined.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..metrics import evaluate_samples
from ..problem import JumpProblem, RefineSettings, required_clearance
from ..robot import JOINTS, LegModel
from ..scenarios import scenario_checks
from ..verdict import CheckSeries, Tolerances, clearance_checks, ground_checks, joint_checks
from .samples import flight_samples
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


def _torque_limits(problem: JumpProblem) -> np.ndarray:
    """Each joint's torque limit [N·m], (3,): the scale of its dynamics residual."""
    return np.array([link.limits.torque for link in problem.robot.links])


#: Each verdict check's name in the refinement report, the :class:`RefineSettings` tolerance that
#: judges it, and the unit of that tolerance.
REPORTED = {"torque_limit": ("torque_limit", "relative", "of the limit"),
            "velocity_limit": ("velocity_limit", "relative", "of the limit"),
            "position_limit": ("position_limit", "relative", "of the range"),
            "actuator_envelope": ("actuator_envelope", "relative", "of the stall torque"),
            "friction": ("friction", "relative", "of μ"),
            "zmp": ("zmp_margin", "distance", "m"),
            "normal_force": ("normal_force", "residual", "of M·g"),
            "flight_clearance": ("clearance", "distance", "m")}


def refine_tolerances(settings: RefineSettings) -> Tolerances:
    """The verdict's tolerances set to the refinement's own (``collocation.refine``)."""
    return Tolerances(length=settings.distance, limit_fraction=settings.relative,
                      friction_fraction=settings.relative, weight_fraction=settings.residual)


def fold(report: MeshReport, stage: str, checks: list[CheckSeries], owners: np.ndarray,
         settings: RefineSettings, prefix: str = "", mask: np.ndarray | None = None) -> None:
    """Fold verdict series (built with :func:`refine_tolerances`) into ``report``: each series'
    excess in the unit of its refinement tolerance (its tolerance is that tolerance times the
    limit it is relative to: the limit, μ, M·g, or 1 m), at the intervals ``owners`` of its
    instants; ``mask`` (n,) bool: the instants where the checks apply (elsewhere −inf)."""
    for series in checks:
        name, tolerance_name, unit = REPORTED[series.check]
        tolerance = getattr(settings, tolerance_name)
        excess = series.excess / (series.tolerance / tolerance)
        if mask is not None:
            excess = np.where(mask, excess, -np.inf)
        joint = series.joint if series.check != "flight_clearance" else None   # toe, heel: one
        label = ".".join(filter(None, [prefix + name, joint]))
        report.record(stage, label, excess, owners, tolerance, unit)


def _stance(report: MeshReport, problem: JumpProblem, model: LegModel, stage: Stage,
            interpolant: StageInterpolant) -> None:
    settings = problem.collocation.refine
    tolerances = refine_tolerances(settings)
    instants, owners = interior_instants(interpolant, settings.samples_per_interval)
    q, qd, qdd, tau = interpolant(instants)
    # the written motion with the torque it needs (what the verdict judges), and with the plan's
    motion = evaluate_samples(model, problem.tilt, instants, q, qd, qdd)
    planned = replace(motion, tau=tau)
    fold(report, stage.name, joint_checks(problem, planned, stage.name, tolerances), owners,
         settings)
    # a push-off's last instant is the take-off, where the junction makes the ground force vanish
    before_end = instants < interpolant.duration if stage.name == "pushoff" else \
        np.ones(instants.shape, bool)
    fold(report, stage.name, ground_checks(model, problem, planned, stage.name,
                                           problem.collocation.zmp_margin, tolerances),
         owners, settings, mask=before_end)
    needs = [series for series in joint_checks(problem, motion, stage.name, tolerances)
             if series.check == "torque_limit"]
    fold(report, stage.name, needs, owners, settings, prefix="motion_")
    if stage.name == "pushoff":
        # the same motion at each tilt scenario, with the torque it needs there
        for index, tilt in enumerate(problem.scenario_tilts):
            scenario = evaluate_samples(model, tilt, instants, q, qd, qdd)
            fold(report, stage.name, scenario_checks(model, problem, tilt, scenario,
                                                     problem.collocation.zmp_margin, tolerances),
                 owners, settings, prefix=f"tilt{index}.")
    residual_instants, residual_owners = _residual_instants(interpolant)
    q, qd, qdd, tau = interpolant(residual_instants)
    needed = model.evaluate(q, qd, qdd, problem.tilt)["tau"]
    limits = _torque_limits(problem)
    for k, joint in enumerate(JOINTS):
        report.record(stage.name, f"dynamics.{joint}", np.abs(needed[:, k] - tau[:, k]) / limits[k],
                      residual_owners, settings.residual, "of the torque limit")


def _flight(report: MeshReport, problem: JumpProblem, model: LegModel, stage: Stage,
            interpolant: StageInterpolant) -> None:
    settings = problem.collocation.refine
    tolerances = refine_tolerances(settings)
    instants, owners = interior_instants(interpolant, settings.samples_per_interval)
    samples = flight_samples(model, interpolant, instants)
    # the clearance above the take-off plane, as the NLP requires it
    required = required_clearance(problem.flight.clearance, instants, interpolant.duration)
    fold(report, stage.name, joint_checks(problem, samples, stage.name, tolerances)
         + clearance_checks(model, problem, samples, required, tolerances), owners, settings)
    residual_instants, residual_owners = _residual_instants(interpolant)
    Q, dQ, ddQ, tau = interpolant(residual_instants)
    forces = model.floating.evaluate(Q, dQ, ddQ)["forces"]
    weight = model.total_mass * model.gravity
    report.record(stage.name, "dynamics.foot_force",
                  np.abs(forces[:, :2]).max(axis=1) / weight, residual_owners, settings.residual,
                  "of M·g")
    report.record(stage.name, "dynamics.foot_moment",
                  np.abs(forces[:, 2]) / (weight * model.foot_length), residual_owners,
                  settings.residual, "of M·g·l_foot")
    limits = _torque_limits(problem)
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
