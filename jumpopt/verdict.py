"""The one verdict: does a plan keep every limit of its robot and its ground, sample by sample?

:func:`sample_checks` checks a trajectory table (one phase: the push-off, a flight, or a landing on
the landed foot) against its problem, sample by sample, and returns one :class:`CheckSeries` per
check and joint. :func:`touchdown_checks` checks a whole jump's touchdown. :func:`verdict_of` turns
checks into a :class:`Verdict`: ``ok`` only when every check holds at every sample it applies to.
:func:`jumpopt.judge.plan_verdict` assembles the checks of a plan from its own dense motion; the
optimizer's mesh refinement calls the same checks on its interpolant between the knots
(:func:`jumpopt.ocp.refine.measure`, with its own tolerances).

The checks (``check`` names; ``joint`` is the joint, or the point of the foot for a clearance):

===================  ========  ===========================================================  ======
check                phases    holds when                                                   unit
===================  ========  ===========================================================  ======
torque_limit         all       |τ_j| ≤ τ_max,j                                              N·m
velocity_limit       all       |q̇_j| ≤ q̇_max,j                                              rad/s
position_limit       all       lower_j ≤ q_j ≤ upper_j                                      rad
actuator_envelope    all       |τ_j| ≤ τ_stall,j·(1 − |q̇_j|/ω_0,j) (robot file ``actuator``)  N·m
friction             stance    |F_t|/N ≤ μ, while N ≥ threshold·M·g                         1
zmp                  stance    ZMP at least ``zmp_margin`` inside the sole, same samples       m
normal_force         stance    N ≥ 0                                                        N
flight_clearance     flight    toe and heel at least ``clearance`` above the take-off plane  m
touchdown_attitude   touchdown |sole angle to the plane| ≤ flight.attitude_tolerance         rad
touchdown_cog        touchdown the CoG's projection inside the landed foot                  m
===================  ========  ===========================================================  ======

"threshold" is the problem's ``metrics.zmp_force_threshold`` (the ZMP is singular as N → 0 at
take-off, so balance is judged while the ground still carries that share of the weight). The ZMP
and the support interval are those of :mod:`jumpopt.metrics` (``support_margin``) and
:meth:`jumpopt.robot.LegModel.support_interval`; a landing's ZMP is taken relative to the landed
toe (the trajectory's ``foot`` columns, as :func:`jumpopt.metrics.on_landed_foot` writes them).

Each series holds, per sample, the ``value`` (signed τ, q̇, q; |τ| for the envelope; |F_t|/N; the
ZMP's distance inside the sole; N; the height above the plane), the ``limit`` it is compared with,
and the ``excess``: how far beyond the limit the value lies, in the check's unit (≤ 0: the check
holds there). A sample where a check does not apply (friction and ZMP while N < threshold·M·g)
has excess −inf; a non-finite value where the check applies has excess +inf (a violation). A check
fails when its excess exceeds its ``tolerance`` (:data:`TOLERANCES`) at any sample.

Tolerances (:class:`Tolerances`, the defaults of :data:`TOLERANCES`): what a careful engineer
would not call a violation, stated once.

* ZMP, clearance and the CoG over the foot: 0.5 mm; the touchdown attitude: the angle that lifts
  the heel 0.5 mm over the sole's length (0.5 mm / l_foot rad);
* torque, speed and actuator envelope: 0.1 % of the limit (of the stall torque for the envelope);
  position: 0.1 % of the joint's range (upper − lower);
* friction ratio: 0.1 % of μ; normal force: N ≥ −0.1 % of M·g.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .metrics import support_margin
from .problem import JumpProblem
from .robot import JOINTS, LegModel
from .trajectory import Trajectory

#: The phases :func:`sample_checks` knows: stance phases have ground forces, a flight has none.
STANCE_PHASES = ("pushoff", "landing")
PHASE_LABELS = {"pushoff": "push-off", "flight": "flight", "landing": "landing",
                "touchdown": "touchdown"}


@dataclass(frozen=True)
class Tolerances:
    """How far beyond a limit a sample may lie before it counts as a violation (see the module
    docstring). ``length`` [m]; the others are fractions of the limit named."""

    length: float = 5e-4               # ZMP, clearance, CoG over the foot [m]
    limit_fraction: float = 1e-3       # of |τ|, |q̇| limits and the stall torque; of a joint's range
    friction_fraction: float = 1e-3    # of μ
    weight_fraction: float = 1e-3      # of M·g, for N ≥ 0


#: The stated default tolerances.
TOLERANCES = Tolerances()


@dataclass(frozen=True)
class CheckSeries:
    """One check of one joint (or point) over the samples of one phase.

    ``t`` (n,) [s]; ``value`` (n,) and ``limit`` (n,) or a scalar, in ``unit``; ``excess`` (n,):
    how far beyond the limit, in ``unit`` (≤ 0 holds; −inf where the check does not apply, +inf
    where it applies to a non-finite value); ``tolerance`` in ``unit``.
    """

    check: str
    joint: str | None
    phase: str
    unit: str
    t: np.ndarray
    value: np.ndarray
    limit: np.ndarray | float
    excess: np.ndarray
    tolerance: float

    @property
    def applies(self) -> np.ndarray:
        """(n,) bool: the samples the check applies to."""
        return self.excess > -math.inf

    @property
    def violated(self) -> np.ndarray:
        """(n,) bool: the samples beyond the limit by more than the tolerance."""
        return self.excess > self.tolerance

    @property
    def holds(self) -> bool:
        return not bool(np.any(self.violated))

    @property
    def worst(self) -> int | None:
        """Index of the sample with the largest excess among those it applies to (None: none)."""
        if not np.any(self.applies):
            return None
        return int(np.argmax(self.excess))

    def limit_at(self, index: int) -> float:
        return float(np.broadcast_to(self.limit, self.t.shape)[index])

    def violation(self) -> Violation | None:
        """The violation at the worst sample, or None when the check holds."""
        if self.holds:
            return None
        k = self.worst
        assert k is not None
        bad = self.t[self.violated]
        where = ", ".join(filter(None, [PHASE_LABELS.get(self.phase, self.phase), self.joint,
                                        f"t = {self.t[k]:.6g} s"]))
        span = (f"from t = {bad.min():.6g} s to {bad.max():.6g} s" if bad.size > 1
                else "at that instant only")
        message = (f"{_describe(self, k)} ({where}; beyond the tolerance {self.tolerance:.3g} "
                   f"{self.unit} {span})")
        return Violation(check=self.check, where=where, value=float(self.value[k]),
                         limit=self.limit_at(k), unit=self.unit, message=message)


def _describe(series: CheckSeries, k: int) -> str:
    """One clause stating the worst sample's violation in the check's own words."""
    value, limit, joint = float(series.value[k]), series.limit_at(k), series.joint
    check = series.check
    if check == "torque_limit":
        return f"{joint} torque |{value:.4g}| N·m exceeds its limit {limit:.4g} N·m"
    if check == "velocity_limit":
        return f"{joint} speed |{value:.4g}| rad/s exceeds its limit {limit:.4g} rad/s"
    if check == "position_limit":
        return f"{joint} angle {value:.4g} rad lies beyond its limit {limit:.4g} rad"
    if check == "actuator_envelope":
        return (f"{joint} torque {value:.4g} N·m exceeds the actuator's torque-speed line, "
                f"{limit:.4g} N·m at that speed")
    if check == "friction":
        return f"the plan needs friction |F_t|/N = {value:.4g}, more than μ = {limit:.4g}"
    if check == "zmp":
        side = "outside" if value < 0 else "inside"
        return (f"the ZMP lies {1e3 * abs(value):.2f} mm {side} the sole, needs {1e3 * limit:.2f} "
                f"mm inside, while the ground carries ≥ the threshold share of the weight")
    if check == "normal_force":
        return f"the ground would have to pull: N = {value:.4g} N < 0"
    if check == "flight_clearance":
        return (f"the {joint} is {1e3 * value:.2f} mm above the take-off plane, needs "
                f"{1e3 * limit:.2f} mm")
    if check == "touchdown_attitude":
        return (f"the sole lands {math.degrees(value):+.3f}° off the plane, more than "
                f"{math.degrees(limit):.3f}°")
    if check == "touchdown_cog":
        return f"the CoG's projection lies {1e3 * value:.2f} mm inside the landed foot (< 0: outside)"
    return f"{check} {value:.4g} {series.unit} beyond {limit:.4g} {series.unit}"


@dataclass(frozen=True)
class Violation:
    """A failed check at its worst sample: ``value`` and ``limit`` in ``unit``, ``where`` the
    phase, joint and instant, ``message`` one sentence for people."""

    check: str
    where: str
    value: float
    limit: float
    unit: str
    message: str

    def to_data(self) -> dict[str, Any]:
        return {"check": self.check, "where": self.where, "value": _finite_or_none(self.value),
                "limit": _finite_or_none(self.limit), "unit": self.unit, "message": self.message}

    @classmethod
    def from_data(cls, data: dict[str, Any]) -> Violation:
        return cls(check=str(data["check"]), where=str(data["where"]),
                   value=math.nan if data["value"] is None else float(data["value"]),
                   limit=math.nan if data["limit"] is None else float(data["limit"]),
                   unit=str(data["unit"]), message=str(data["message"]))


@dataclass(frozen=True)
class Verdict:
    """``ok`` when every check holds; ``violations`` one per failed check (worst sample);
    ``checked`` says what was checked (phases, how many instants, from which motion)."""

    ok: bool
    violations: tuple[Violation, ...] = ()
    checked: str = ""

    def to_data(self) -> dict[str, Any]:
        return {"ok": self.ok, "violations": [v.to_data() for v in self.violations],
                "checked": self.checked}

    @classmethod
    def from_data(cls, data: dict[str, Any]) -> Verdict:
        return cls(ok=bool(data["ok"]),
                   violations=tuple(Violation.from_data(v) for v in data["violations"]),
                   checked=str(data.get("checked", "")))

    def lines(self) -> list[str]:
        """One line per violation (empty when ok)."""
        return [v.message for v in self.violations]


def verdict_of(checks: Sequence[CheckSeries], checked: str = "") -> Verdict:
    """The verdict of a set of checks: ok when each holds; one violation per failed check."""
    violations = tuple(v for v in (c.violation() for c in checks) if v is not None)
    return Verdict(ok=not violations, violations=violations, checked=checked)


# --------------------------------------------------------------------------------------------
# The checks
# --------------------------------------------------------------------------------------------
def _series(check: str, joint: str | None, phase: str, unit: str, t: np.ndarray,
            value: np.ndarray, limit: np.ndarray | float, excess: np.ndarray, tolerance: float,
            applies: np.ndarray | None = None) -> CheckSeries:
    excess = np.asarray(excess, dtype=float).copy()
    applies = np.ones(t.shape, dtype=bool) if applies is None else applies
    excess[~np.isfinite(excess)] = math.inf       # NaN values count against the plan
    excess[~applies] = -math.inf
    return CheckSeries(check=check, joint=joint, phase=phase, unit=unit, t=t,
                       value=np.asarray(value, dtype=float), limit=limit, excess=excess,
                       tolerance=float(tolerance))


def joint_checks(problem: JumpProblem, trajectory: Trajectory, phase: str,
                 tolerances: Tolerances = TOLERANCES) -> list[CheckSeries]:
    """Torque, speed and position limits and the actuator envelope of each joint."""
    t, out = trajectory.t, []
    fraction = tolerances.limit_fraction
    for k, (joint, link) in enumerate(zip(JOINTS, problem.robot.links, strict=True)):
        limits = link.limits
        tau, qd, q = trajectory.tau[:, k], trajectory.qd[:, k], trajectory.q[:, k]
        out.append(_series("torque_limit", joint, phase, "N·m", t, tau, limits.torque,
                           np.abs(tau) - limits.torque, fraction * limits.torque))
        out.append(_series("velocity_limit", joint, phase, "rad/s", t, qd, limits.velocity,
                           np.abs(qd) - limits.velocity, fraction * limits.velocity))
        lower, upper = limits.position
        nearer = np.where(q >= 0.5 * (lower + upper), upper, lower)
        out.append(_series("position_limit", joint, phase, "rad", t, q, nearer,
                           np.maximum(q - upper, lower - q), fraction * (upper - lower)))
        if link.actuator is not None:
            stall, speed = link.actuator.stall_torque, link.actuator.no_load_speed
            available = stall * (1.0 - np.abs(qd) / speed)
            out.append(_series("actuator_envelope", joint, phase, "N·m", t, np.abs(tau),
                               available, np.abs(tau) - available, fraction * stall))
    return out


def ground_checks(model: LegModel, problem: JumpProblem, trajectory: Trajectory, phase: str,
                  zmp_margin: float = 0.0,
                  tolerances: Tolerances = TOLERANCES) -> list[CheckSeries]:
    """Friction, ZMP and unilateral contact of a stance phase (see the module docstring)."""
    t = trajectory.t
    weight = model.total_mass * model.gravity
    normal, tangential = trajectory.grf_normal, trajectory.grf_tangential
    loaded = normal >= problem.metrics.zmp_force_threshold * weight
    mu = problem.friction_coefficient
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.abs(tangential) / normal
    toe_y = trajectory.foot[:, 1] if trajectory.foot is not None else np.zeros(len(t))
    heel_y, edge_y = model.support_interval(problem.tilt)
    inside = support_margin(trajectory.zmp_y - toe_y, heel_y, edge_y)
    return [
        _series("friction", None, phase, "1", t, ratio, mu, ratio - mu,
                tolerances.friction_fraction * mu, loaded),
        _series("zmp", None, phase, "m", t, inside, zmp_margin, zmp_margin - inside,
                tolerances.length, loaded),
        _series("normal_force", None, phase, "N", t, normal, 0.0, -normal,
                tolerances.weight_fraction * weight),
    ]


def clearance_checks(model: LegModel, problem: JumpProblem, trajectory: Trajectory,
                     clearance: float | np.ndarray = 0.0,
                     tolerances: Tolerances = TOLERANCES) -> list[CheckSeries]:
    """Toe and heel heights above the take-off plane in flight (needs the ``foot`` columns), at
    least ``clearance`` [m] (a number, or (n,) per sample: the optimizer's requirement,
    :func:`jumpopt.problem.required_clearance`, which mesh refinement passes)."""
    if trajectory.foot is None:
        raise ValueError("a flight's clearance needs the trajectory's foot columns (foot_x, "
                         "foot_y, foot_angle)")
    count = len(trajectory)
    Q = np.hstack([trajectory.foot, trajectory.q]).T
    heights = np.asarray(model.floating.plane_heights.map(count)(
        Q, np.full((1, count), problem.tilt)))               # (2, n): toe, heel [m]
    return [_series("flight_clearance", point, "flight", "m", trajectory.t, heights[row],
                    clearance, clearance - heights[row], tolerances.length)
            for row, point in enumerate(("toe", "heel"))]


def sample_checks(model: LegModel, problem: JumpProblem, trajectory: Trajectory, *,
                  zmp_margin: float = 0.0, phase: str = "pushoff", clearance: float = 0.0,
                  tolerances: Tolerances = TOLERANCES) -> list[CheckSeries]:
    """Every per-sample check of one phase of a trajectory (see the module docstring).

    ``phase``: ``pushoff`` or ``landing`` (stance: joint, friction, ZMP and normal-force checks;
    a landing's ZMP relative to the landed toe of its ``foot`` columns, or to the origin without
    them) or ``flight`` (joint checks, and toe and heel at least ``clearance`` [m] above the
    take-off plane; needs the ``foot`` columns). ``zmp_margin`` [m]: how far inside the sole the
    ZMP must stay (0: on the sole; a planner's mesh refinement passes its own margin).
    """
    if phase not in STANCE_PHASES + ("flight",):
        raise ValueError(f"phase: unknown phase {phase!r}; phases are "
                         f"{list(STANCE_PHASES) + ['flight']}")
    checks = joint_checks(problem, trajectory, phase, tolerances)
    if phase == "flight":
        return checks + clearance_checks(model, problem, trajectory, clearance, tolerances)
    return checks + ground_checks(model, problem, trajectory, phase, zmp_margin, tolerances)


def touchdown_checks(model: LegModel, problem: JumpProblem, touchdown: dict[str, Any],
                     t: float, tolerances: Tolerances = TOLERANCES) -> list[CheckSeries]:
    """The touchdown of a whole jump (:func:`jumpopt.metrics.touchdown_summary` at time ``t``
    [s]): the sole within ``flight.attitude_tolerance`` of the plane, the CoG over the foot."""
    instant = np.array([t])
    attitude = float(touchdown["attitude_error"])
    allowed = problem.flight.attitude_tolerance
    margin = float(touchdown["cog_margin"])
    return [
        _series("touchdown_attitude", None, "touchdown", "rad", instant, np.array([attitude]),
                allowed, np.array([abs(attitude) - allowed]),
                tolerances.length / model.foot_length),
        _series("touchdown_cog", None, "touchdown", "m", instant, np.array([margin]), 0.0,
                np.array([-margin]), tolerances.length),
    ]


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


__all__ = ["TOLERANCES", "CheckSeries", "Tolerances", "Verdict", "Violation", "clearance_checks",
           "ground_checks", "joint_checks", "sample_checks", "touchdown_checks", "verdict_of"]
