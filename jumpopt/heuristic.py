"""The paper's heuristic push-off planner (Miyadaira et al. 2018, §III; docs/model.md).

1. Postures (eqs. 8–9): θ4 = −θ5 always; the ankle angle θ3 puts the CoM at the requested
   horizontal position y_CoM, at the initial hip angle θ5(t0) and at the take-off hip angle.
2. CoM law (eqs. 10–11): ẍ_CoM(t) = a1·t³ + b1·t² from rest, with ẍ(t_to) = −g, ẋ(t_to) = v_to and
   x(t_to) − x(0) = Δx.
3. Inverse kinematics along the push-off: (θ3, θ5) from (x_CoM(t), y_CoM) with θ4 = −θ5; exact
   joint rates and accelerations through the CoM Jacobian, or the paper's backward differences.
4. Torques, momentum, ZMP and ground reaction by the shared metric code; the landing estimate by
   :mod:`jumpopt.flight`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .columns import NUMPY_FROM, Columns
from .errors import PostureError, ProblemError
from .flight import Landing, paper_landing_estimate
from .freeflight import FLIGHT_MODES, fly
from .metrics import (
    PAPER_MARGIN_FRACTION,
    evaluate_flight_samples,
    evaluate_samples,
    flight_summary,
    summarize,
    threshold_crossings,
    touchdown_summary,
)
from .plane import sole_angle
from .problem import JumpProblem
from .result import PlanResult
from .robot import LegModel, leg_model, sx_function
from .trajectory import Trajectory

#: q = S·r maps the reduced coordinates r = (θ3, θ5) to (θ3, θ4, θ5) with θ4 = −θ5.
_REDUCED_TO_JOINTS = np.array([[1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
_IK_TOLERANCE = 1e-13      # m, CoM position residual
_IK_MAX_ITERATIONS = 50


@dataclass(frozen=True)
class ComLaw:
    """The closed form of eqs. 10–11: ẍ(t) = a1·t³ + b1·t² on [0, T], T = t_to.

    With ẍ(T) = −g, ẋ(T) = v and x(T) − x(0) = Δx, the definite integrals give
    0.05·g·T² + 0.4·v·T = Δx, a1·T³ = −12·v/T − 4·g and b1·T² = 3·g + 12·v/T.
    """

    a1: float
    b1: float
    takeoff_time: float
    start_height: float

    @classmethod
    def solve(cls, rise: float, velocity: float, gravity: float, start_height: float) -> ComLaw:
        if not rise > 0.0:
            raise PostureError(
                f"the take-off posture's CoM is not above the initial one (Δx = {rise:.6g} m): "
                "final_hip_angle must extend the leg")
        a, b = 0.05 * gravity, 0.4 * velocity
        T = 2.0 * rise / (b + math.sqrt(b * b + 4.0 * a * rise))   # stable root of aT² + bT − Δx
        a1 = (-12.0 * velocity / T - 4.0 * gravity) / T**3
        b1 = (3.0 * gravity + 12.0 * velocity / T) / T**2
        return cls(a1=a1, b1=b1, takeoff_time=T, start_height=start_height)

    def acceleration(self, t: np.ndarray) -> np.ndarray:
        return self.a1 * t**3 + self.b1 * t**2

    def velocity(self, t: np.ndarray) -> np.ndarray:
        return self.a1 * t**4 / 4.0 + self.b1 * t**3 / 3.0

    def height(self, t: np.ndarray) -> np.ndarray:
        return self.start_height + self.a1 * t**5 / 20.0 + self.b1 * t**4 / 12.0


class _ReducedKinematics:
    """CasADi functions of the reduced coordinates r = (θ3, θ5), built once per model."""

    def __init__(self, model: LegModel):
        r, phi = ca.SX.sym("r", 2), ca.SX.sym("phi")
        target, com_velocity, com_acceleration = (ca.SX.sym(name, 2) for name in
                                                   ("target", "com_velocity", "com_acceleration"))
        S = ca.DM(_REDUCED_TO_JOINTS)
        q = ca.mtimes(S, r)
        jac = ca.mtimes(model.com_jacobian(q, phi), S)
        rd = ca.solve(jac, com_velocity)
        bias = model.com_acceleration(q, ca.mtimes(S, rd), ca.SX.zeros(3), phi)   # J̇·q̇
        self.newton = Columns(sx_function("ik_newton", [r, target, phi],
                                          [model.com(q, phi) - target, jac],
                                          ["r", "target", "phi"], ["residual", "jacobian"]))
        self.rates = Columns(sx_function("ik_rates", [r, com_velocity, com_acceleration, phi],
                                         [rd, ca.solve(jac, com_acceleration - bias)],
                                         ["r", "com_velocity", "com_acceleration", "phi"],
                                         ["rd", "rdd"]))


@functools.lru_cache(maxsize=8)
def _reduced(model: LegModel) -> _ReducedKinematics:
    return _ReducedKinematics(model)


def ankle_angle_for_com_y(model: LegModel, phi: float, hip: float, com_y: float) -> float:
    """θ3 that puts the CoM at horizontal position ``com_y`` with θ5 = ``hip``, θ4 = −hip (eq. 8).

    The links above the ankle turn rigidly with θ3, so their CoM offset from the ankle is a fixed
    vector rotated by θ3; of the two solutions the one with the CoM above the ankle is returned.
    """
    base = np.array([0.0, -hip, hip])
    total = model.total_mass
    foot_mass = model.spec.foot.sole.mass + model.spec.foot.upright.mass
    link_coms = np.asarray(model.link_coms(base, phi))
    foot_com = (link_coms[:, :2] @ np.array([model.spec.foot.sole.mass,
                                             model.spec.foot.upright.mass])) / foot_mass
    ankle = np.asarray(model.joint_positions(base, phi))[:, 2]
    upper_mass = total - foot_mass
    upper_com = (total * np.asarray(model.com(base, phi)).ravel() - foot_mass * foot_com) / upper_mass
    offset = upper_com - ankle
    radius, angle = math.hypot(*offset), math.atan2(offset[1], offset[0])
    needed = (total * com_y - foot_mass * foot_com[1]) / upper_mass - ankle[1]
    reach = needed / radius
    if abs(reach) > 1.0:
        low = (foot_mass * foot_com[1] + upper_mass * (ankle[1] - radius)) / total
        high = (foot_mass * foot_com[1] + upper_mass * (ankle[1] + radius)) / total
        raise PostureError(
            f"com_y = {com_y:.6g} m cannot be reached with the hip at {hip:.6g} rad: the CoM's "
            f"horizontal reach is [{low:.6g}, {high:.6g}] m")
    return math.asin(reach) - angle


def solve_inverse_kinematics(model: LegModel, phi: float, heights: np.ndarray, com_y: float,
                             start: np.ndarray, end: np.ndarray,
                             span: tuple[float, float] | None = None) -> np.ndarray:
    """Reduced coordinates r = (θ3, θ5), shape (n, 2), putting the CoM at (heights[i], com_y).

    Newton's iteration (:func:`_newton`) from a guess interpolated linearly in height between the
    ``start`` and ``end`` postures, which put the CoM at the heights ``span`` [m] (default: the
    first and the last of ``heights``): on numpy vectors of all the samples, or on Python floats
    one sample after the other below :data:`jumpopt.columns.NUMPY_FROM` samples, where the
    functions' own evaluation runs on floats too (a root search's single instant: 0.07 ms instead
    of 0.45 ms). Raises :class:`PostureError` where it fails.
    """
    count = heights.shape[0]
    low, high = (heights[0], heights[-1]) if span is None else span
    fraction = (heights - low) / (high - low) if high != low else np.zeros(count)
    guess = start[None, :] + fraction[:, None] * (end - start)[None, :]
    newton = _reduced(model).newton
    failures: list[tuple[float, int]] = []
    if count < NUMPY_FROM:
        solved = []
        for k, ((r1, r2), height) in enumerate(zip(guess.tolist(), heights.tolist(),
                                                   strict=True)):
            r, residual = _newton(_one_sample(newton, [height, com_y], phi), r1, r2, _ON_FLOATS)
            solved.append(r)
            if r is None:
                failures.append((max(abs(residual[0]), abs(residual[1])), k))
        if not failures:
            return np.array(solved)
    else:
        targets = np.vstack([heights, np.full(count, com_y)])

        def evaluate(r1: np.ndarray, r2: np.ndarray):
            return newton(np.vstack([r1, r2]), targets, phi)
        with np.errstate(all="ignore"):                # a singular step: inf, then a failure
            r, residual = _newton(evaluate, guess[:, 0], guess[:, 1], _ON_VECTORS)
        if r is not None:
            return np.column_stack(r)
        worst = np.maximum(np.abs(residual[0]), np.abs(residual[1]))
        failures.append((float(np.max(worst)), int(np.argmax(worst))))
    worst = max(failures)[1]
    raise PostureError(f"the CoM path cannot be followed: inverse kinematics fails at sample "
                       f"{worst} (CoM height {heights[worst]:.6g} m, y = {com_y:.6g} m)")


def _one_sample(newton: Columns, target: list[float], phi: float) -> Callable:
    """``evaluate`` of :func:`_newton` on floats: one sample's CoM ``target`` [m] on tilt ``phi``."""
    return lambda r1, r2: newton.one([r1, r2], target, [phi])


#: How :func:`_newton` asks whether a test holds everywhere and whether values are finite, on
#: Python floats and on numpy vectors.
_ON_FLOATS: tuple[Callable, Callable] = (bool, math.isfinite)
_ON_VECTORS: tuple[Callable, Callable] = (np.all, np.isfinite)


def _newton(evaluate: Callable, r1: Any, r2: Any, on: tuple[Callable, Callable]
            ) -> tuple[tuple[Any, Any] | None, Any]:
    """Newton's iteration on the CoM residual from r = (θ3, θ5) = (``r1``, ``r2``): floats (one
    sample, ``on`` = :data:`_ON_FLOATS`) or numpy vectors (every sample, iterated until all have
    converged; :data:`_ON_VECTORS`).

    ``evaluate(r1, r2)`` gives the residual (f1, f2) [m] and the 2×2 Jacobian J column-major
    (J11, J21, J12, J22); each step solves J·Δr = f by Cramer's rule, the same operations on
    floats and on vectors. Returns (r, None) once |f| ≤ :data:`_IK_TOLERANCE`, or (None, the last
    residual) when the iteration fails (a singular step, a non-finite iterate, too many steps).
    """
    everywhere, finite = on
    residual = None
    for _ in range(_IK_MAX_ITERATIONS):
        residual, (a, c, b, d) = evaluate(r1, r2)
        f1, f2 = residual
        if everywhere((abs(f1) <= _IK_TOLERANCE) & (abs(f2) <= _IK_TOLERANCE)):
            return (r1, r2), None
        det = a * d - b * c
        try:
            r1, r2 = r1 - (d * f1 - b * f2) / det, r2 - (a * f2 - c * f1) / det
        except ZeroDivisionError:                      # floats: a singular Jacobian
            break
        if not everywhere(finite(r1) & finite(r2)):
            break
    return None, residual


def _joint_rates(model: LegModel, phi: float, r: np.ndarray, law: ComLaw, t: np.ndarray,
                 com_y_velocity: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Exact (q̇, q̈) along the plan: ṙ = J_r⁻¹·ċ, r̈ = J_r⁻¹·(c̈ − J̇·q̇) with c = (x(t), y_CoM)."""
    count = t.shape[0]
    velocity = np.vstack([law.velocity(t), np.full(count, com_y_velocity)])
    acceleration = np.vstack([law.acceleration(t), np.zeros(count)])
    rd, rdd = _reduced(model).rates(r.T, velocity, acceleration, phi)
    S = _REDUCED_TO_JOINTS
    return rd.T @ S.T, rdd.T @ S.T


def backward_differences(values: np.ndarray, step: float) -> np.ndarray:
    """The paper's sampled derivative: (v_k − v_{k−1})/step, with 0 at the first sample."""
    out = np.zeros_like(values)
    out[1:] = np.diff(values, axis=0) / step
    return out


@dataclass(frozen=True)
class HeuristicPlan:
    """The heuristic's continuous plan: the CoM law and the postures it joins, on tilt ``phi``.

    :meth:`states` gives the exact joint motion at any instants of [0, t_to].
    """

    model: LegModel
    phi: float
    com_y: float
    law: ComLaw
    start: np.ndarray      # r = (θ3, θ5) at t0
    end: np.ndarray        # r at t_to

    @classmethod
    def build(cls, problem: JumpProblem) -> HeuristicPlan:
        """The plan of ``problem``, built once per process for what it depends on (the robot, the
        tilt, y_CoM, the two hip angles and the take-off speed): the judge of a heuristic result
        then reuses the plan its planner built (1.9 ms a build, mostly the two postures' root
        searches)."""
        return _build_plan(problem.robot, problem.tilt, problem.target_com_y,
                           problem.initial_hip_angle, problem.final_hip_angle,
                           problem.takeoff_velocity)

    @property
    def takeoff_time(self) -> float:
        return self.law.takeoff_time

    @functools.cached_property
    def heights(self) -> tuple[float, float]:
        """The CoM heights [m] of the ``start`` and ``end`` postures (at t0 and t_to)."""
        return self.law.start_height, float(self.law.height(np.array([self.law.takeoff_time]))[0])

    def joint_angles(self, t: np.ndarray) -> np.ndarray:
        """q (n, 3) at times ``t`` (n,) by inverse kinematics of the CoM path."""
        r = solve_inverse_kinematics(self.model, self.phi, self.law.height(t), self.com_y,
                                     self.start, self.end, self.heights)
        return r @ _REDUCED_TO_JOINTS.T

    def states(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact (q, q̇, q̈), each (n, 3), at times ``t`` (n,) [s]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        q = self.joint_angles(t)
        qd, qdd = _joint_rates(self.model, self.phi, q[:, [0, 2]], self.law, t)
        return q, qd, qdd

    def sampled_states(self, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The paper's sampling (docs/model.md): ``count`` instants, backward differences."""
        t = np.linspace(0.0, self.takeoff_time, count)
        q = self.joint_angles(t)
        step = t[1] - t[0]
        qd = backward_differences(q, step)
        return t, q, qd, backward_differences(qd, step)


@functools.lru_cache(maxsize=16)
def _build_plan(robot, phi: float, com_y: float, initial_hip: float, final_hip: float,
                speed: float) -> HeuristicPlan:
    model = leg_model(robot)
    postures = [np.array([ankle_angle_for_com_y(model, phi, hip, com_y), hip])
                for hip in (initial_hip, final_hip)]
    heights = [float(model.com(_REDUCED_TO_JOINTS @ r, phi)[0]) for r in postures]
    law = ComLaw.solve(heights[1] - heights[0], speed, model.gravity, heights[0])
    for posture in postures:
        posture.setflags(write=False)              # one plan serves every caller of its problem
    return HeuristicPlan(model=model, phi=phi, com_y=com_y, law=law, start=postures[0],
                         end=postures[1])


def with_free_flight(model: LegModel, phi: float, pushoff: Trajectory, landing: Landing,
                     count: int) -> tuple[Trajectory, dict]:
    """The push-off followed by its true free flight, the ankle levelled as eq. 39 intends, and the
    ``phases`` summary, which also records the flight with locked joints and as eq. 39 prints."""
    flights = {mode: fly(model, phi, pushoff.q[-1], pushoff.qd[-1], mode, landing)
               for mode in FLIGHT_MODES}
    flown = flights["eq39"]
    t = np.linspace(0.0, flown.t[-1], count)
    Q = np.column_stack([np.interp(t, flown.t, flown.Q[:, j]) for j in range(6)])
    dQ = np.column_stack([np.interp(t, flown.t, flown.dQ[:, j]) for j in range(6)])
    ddQ = np.gradient(dQ, t, axis=0)
    flight = evaluate_flight_samples(model, pushoff.t[-1] + t, Q, dQ, ddQ)
    fields = dict(pushoff.__dict__)
    fields["foot"] = np.tile([0.0, 0.0, sole_angle(phi)], (len(pushoff), 1))
    trajectory = Trajectory.concatenate([Trajectory(**fields), flight], ["pushoff", "flight"])
    phases = {
        "pushoff": {"duration": float(pushoff.t[-1])},
        "flight": {**flight_summary(flight), "mode": "eq39",
                   "touchdown": touchdown_summary(model, phi, flown.Q[-1], flown.dQ[-1])},
        "free_flight": {mode: f.touchdown.to_dict() for mode, f in flights.items()},
    }
    return trajectory, phases


def plan_heuristic(problem: JumpProblem) -> PlanResult:
    """Plan ``problem`` with the paper's heuristic; evaluate it as ``problem.evaluation`` says.

    ``exact`` mode samples the continuous plan on a uniform grid and reads the paper-style margin
    at its exact instant; ``paper`` mode reproduces the sampling behind Tables III–IV.
    """
    if problem.takeoff_velocity_y != 0.0:
        raise ProblemError(f"takeoff_velocity_y: the heuristic holds y_CoM fixed (eq. 8), so it "
                           f"needs 0 m/s, got {problem.takeoff_velocity_y}; use method: collocation")
    if "landing" in problem.phases:
        raise ProblemError("phases: the paper's heuristic plans no landing phase (it estimates the "
                           "flight, eqs. 26–39); use method: collocation for [pushoff, flight, "
                           "landing]")
    plan = HeuristicPlan.build(problem)
    model, phi = plan.model, plan.phi
    count = problem.evaluation.sample_count
    if problem.evaluation.mode == "paper":
        t, q, qd, qdd = plan.sampled_states(count)
        probe = None      # the paper's instant t_to·28/29 is a sample when count = 30
    else:
        t = np.linspace(0.0, plan.takeoff_time, count)
        q, qd, qdd = plan.states(t)
        t_probe = np.array([plan.takeoff_time * PAPER_MARGIN_FRACTION])
        probe = evaluate_samples(model, phi, t_probe, *plan.states(t_probe))
    trajectory = evaluate_samples(model, phi, t, q, qd, qdd)
    crossings = (None if problem.evaluation.mode == "paper" else
                 threshold_crossings(model, phi, plan.states, trajectory, problem.metrics))
    landing = paper_landing_estimate(model, phi, q[-1], qd[-1], trajectory.com_velocity[-1])
    metrics = summarize(model, phi, trajectory, problem.metrics, probe=probe, landing=landing,
                        crossings=crossings)
    phases = None
    if "flight" in problem.phases:
        trajectory, phases = with_free_flight(model, phi, trajectory, landing, count)
    law = plan.law
    return PlanResult(
        method="heuristic", problem=problem, trajectory=trajectory, metrics=metrics,
        landing=landing, phases=phases,
        details={"com_law": {"a1": law.a1, "b1": law.b1, "takeoff_time": law.takeoff_time,
                             "start_height": law.start_height},
                 "target_com_y": plan.com_y, "com_y_adjustment": problem.com_y_adjustment,
                 "initial_posture": (plan.start @ _REDUCED_TO_JOINTS.T).tolist(),
                 "final_posture": (plan.end @ _REDUCED_TO_JOINTS.T).tolist(),
                 "evaluation": problem.evaluation.mode, "samples": count},
    )
