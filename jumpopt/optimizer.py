"""The optimizer as a planner session: build NLPs once, solve many problems, report failures as data.

:class:`CollocationPlanner` keeps one :class:`~jumpopt.collocation.CollocationNLP` per
:class:`~jumpopt.collocation.Structure` and one CasADi solver per option set, so a sweep over tilt,
speed, μ or limits re-solves one built NLP with new parameter values and bounds. A solve starts
from the heuristic's plan resampled to the knots, or from an earlier result (primal and dual, with
IPOPT's warm-start settings, when the structure is the same). Its result is an ordinary
:class:`~jumpopt.result.PlanResult` whose trajectory is the collocation solution re-evaluated on a
dense grid by the shared metric code.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from . import solvercache
from .collocation import CollocationNLP, Structure
from .errors import ProblemError
from .flight import paper_landing_estimate
from .fulljump import JumpNLP
from .heuristic import HeuristicPlan, backward_differences
from .interpolation import dense_states
from .metrics import PAPER_MARGIN_FRACTION, evaluate_samples, summarize, threshold_crossings
from .phased import assemble, crouch_posture, phase_bounds, phase_guess, phase_parameters
from .problem import JumpProblem
from .result import PlanResult
from .robot import JOINTS, LegModel, leg_model
from .stagewise import StagewiseNLP

#: IPOPT settings of a warm start (primal and dual from a neighbouring solution). With the adaptive
#: μ a re-solve 1° away takes 3 iterations (12 ms) and matches a cold solve to 6e-9 in the
#: objective; the monotone μ took 6 (21 ms) and matched to 1e-7 (benchmarks/bench_collocation.py).
WARM_START_OPTIONS = {"warm_start_init_point": "yes", "mu_init": 1e-6, "mu_strategy": "adaptive",
                      "warm_start_bound_push": 1e-9, "warm_start_bound_frac": 1e-9,
                      "warm_start_slack_bound_push": 1e-9, "warm_start_slack_bound_frac": 1e-9,
                      "warm_start_mult_bound_push": 1e-9}
#: IPOPT settings of a cold start (measured: ~14 iterations on the paper cases against ~40 with the
#: defaults; benchmarks/bench_collocation.py).
COLD_START_OPTIONS = {"mu_strategy": "adaptive", "bound_mult_init_method": "mu-based"}
#: Statuses CasADi reports for a converged IPOPT or FATROP solve.
_CONVERGED = {"Solve_Succeeded", "Solved_To_Acceptable_Level", "Success"}
#: Constraint groups a failure report names, with the limit family that relaxing would address.
_LIMIT_FAMILIES = ("torque_limit", "velocity_limit", "position_limit", "torque_rate_limit",
                   "actuator_envelope", "friction", "zmp_margin", "duration")


@dataclass(frozen=True)
class SolveOutcome:
    """The raw outcome of one NLP solve (solver units) and its statistics."""

    x: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    status: str
    success: bool
    stats: dict[str, Any]


class CollocationPlanner:
    """A planner session for ``method: collocation`` (see :class:`jumpopt.planners.Planner`)."""

    def __init__(self) -> None:
        self._nlps: dict[Structure, CollocationNLP] = {}
        self._solvers: dict[tuple[Structure, str], ca.Function] = {}

    # -- building ------------------------------------------------------------------------------
    def nlp(self, problem: JumpProblem) -> CollocationNLP:
        """The built NLP of ``problem``'s structure (built on first use)."""
        structure = Structure.of(problem)
        if structure not in self._nlps:
            model = leg_model(problem.robot)
            if "flight" in structure.phases:
                if structure.solver == "fatrop":
                    raise ProblemError("collocation.solver: fatrop solves the push-off alone; a "
                                       "problem with a flight phase needs ipopt")
                self._nlps[structure] = JumpNLP(model, structure)
            elif structure.solver == "fatrop":
                settings = problem.collocation
                if (settings.scheme, settings.dynamics) != ("trapezoidal", "inverse"):
                    raise ProblemError(
                        "collocation.solver: fatrop solves the stage-wise form of the trapezoidal, "
                        f"inverse-dynamics NLP; got scheme {settings.scheme!r}, dynamics "
                        f"{settings.dynamics!r}")
                self._nlps[structure] = StagewiseNLP(model, structure)
            else:
                self._nlps[structure] = CollocationNLP(model, structure)
        return self._nlps[structure]

    def prepare(self, problem: JumpProblem, warm: bool = False) -> None:
        """Build (or load) everything ``problem`` needs, without solving it."""
        self._solver(problem, warm)

    def _solver(self, problem: JumpProblem, warm: bool) -> ca.Function:
        nlp = self.nlp(problem)
        settings = problem.collocation
        options = _solver_options(problem, warm)
        key = (nlp.structure, repr(sorted(options.items())))
        if key not in self._solvers:
            extra = ({"structure_detection": "auto", "equality": nlp.equality}
                     if settings.solver == "fatrop" else None)
            self._solvers[key] = solvercache.solver(nlp.structure.key(), nlp.nlp(), settings.solver,
                                                    options, extra, jit=settings.jit)
        return self._solvers[key]

    # -- solving -------------------------------------------------------------------------------
    def solve(self, problem: JumpProblem, warm_start: PlanResult | None = None) -> PlanResult:
        if problem.method != "collocation":
            problem = problem.model_copy(update={"method": "collocation"})
        model = leg_model(problem.robot)
        plan = HeuristicPlan.build(problem)
        start = _start_posture(plan)
        check_limits(problem, model, start)
        crouch = crouch_posture(problem, model) if "landing" in problem.phases else None
        nlp = self.nlp(problem)
        params = parameter_vector(nlp, problem)
        lbx, ubx = variable_bounds(nlp, problem, start, crouch)
        guess, duals = self._initial_point(nlp, problem, plan, warm_start, crouch)
        started = time.perf_counter()
        outcome = self._run(problem, nlp, guess, duals, params, lbx, ubx)
        message = ""
        if not outcome.success:
            message = self._diagnose(problem, nlp, outcome, params, lbx, ubx, guess)
        elapsed = time.perf_counter() - started
        return build_result(problem, model, nlp, outcome, params, message, elapsed,
                            warm=duals is not None)

    def _initial_point(self, nlp: CollocationNLP, problem: JumpProblem, plan: HeuristicPlan,
                       warm_start: PlanResult | None, crouch: np.ndarray | None):
        solution = (warm_start.solution if warm_start is not None else None) or {}
        if solution.get("structure") == nlp.structure.key() and solution.get("success", False):
            duals = (np.asarray(solution["lam_g"]), np.asarray(solution["lam_x"]))
            return np.asarray(solution["x"]), duals
        if warm_start is not None and warm_start.success and warm_start.method == "collocation" \
                and not isinstance(nlp, JumpNLP):
            return _resample_result(nlp, warm_start), None
        if isinstance(nlp, JumpNLP):         # stage the guess on the optimized push-off
            pushoff_problem = problem.model_copy(update={"phases": ("pushoff",)})
            pushoff = self.solve(pushoff_problem)
            if pushoff.success:
                return staged_guess(nlp, self.nlp(pushoff_problem), pushoff, crouch), None
        return heuristic_guess(nlp, plan, crouch), None

    def _run(self, problem, nlp, x0, duals, params, lbx, ubx) -> SolveOutcome:
        solver = self._solver(problem, warm=duals is not None)
        arguments = {"x0": x0, "p": params, "lbx": lbx, "ubx": ubx, "lbg": nlp.lbg, "ubg": nlp.ubg}
        if duals is not None:
            arguments.update(lam_g0=duals[0], lam_x0=duals[1])
        raw = solver(**arguments)
        stats = dict(solver.stats())
        status = stats.get("return_status", "unknown")
        if not isinstance(status, str):            # FATROP reports an integer flag
            status = f"{problem.collocation.solver} return flag {status}"
        x = np.asarray(raw["x"]).ravel()
        violation = _max_violation(nlp, x, params, lbx, ubx)[0]
        converged = stats.get("unified_return_status") == "SOLVER_RET_SUCCESS" \
            or status in _CONVERGED
        success = bool(stats.get("success", False)) and converged and violation <= 1e-5
        return SolveOutcome(x=x, lam_g=np.asarray(raw["lam_g"]).ravel(),
                            lam_x=np.asarray(raw["lam_x"]).ravel(), status=status,
                            success=success, stats=stats)

    def _diagnose(self, problem, nlp, outcome, params, lbx, ubx, guess) -> str:
        """Name the largest violated constraint group and, by relaxing one limit family at a
        time, the limit that makes the problem infeasible."""
        value, where = _max_violation(nlp, outcome.x, params, lbx, ubx)
        lines = [f"the optimizer did not converge ({outcome.status}); the largest violation at "
                 f"the last iterate is {where} ({value:.3g})"]
        for family in _LIMIT_FAMILIES:
            relaxed_params, relaxed_lbx, relaxed_ubx = relax(nlp, problem, family, params, lbx, ubx)
            trial = self._run(problem, nlp, guess, None, relaxed_params, relaxed_lbx, relaxed_ubx)
            if trial.success:
                lines.append(f"relaxing {family} makes it solvable: "
                             + _needed(nlp, problem, family, trial.x))
                break
        else:
            lines.append("no single limit family, relaxed alone, makes it solvable")
        return "; ".join(lines)


# -- options, parameters and bounds --------------------------------------------------------------
def _solver_options(problem: JumpProblem, warm: bool) -> dict[str, Any]:
    settings = problem.collocation
    if settings.solver == "fatrop":
        return {"print_time": False, "error_on_fail": False,
                "fatrop": {"print_level": 10 if settings.verbose else 0,
                           "max_iter": settings.max_iterations, "tol": settings.tolerance}}
    ipopt = {"print_level": 5 if settings.verbose else 0, "sb": "yes",
             "max_iter": settings.max_iterations, "tol": settings.tolerance,
             "constr_viol_tol": settings.tolerance}
    ipopt.update(WARM_START_OPTIONS if warm else COLD_START_OPTIONS)
    ipopt.update(settings.ipopt_options)
    return {"print_time": False, "error_on_fail": False, "ipopt": ipopt}


def parameter_vector(nlp: CollocationNLP, problem: JumpProblem) -> np.ndarray:
    """The NLP parameter vector of ``problem``."""
    settings = problem.collocation
    links = problem.robot.links
    actuated = all(link.actuator is not None for link in links)
    weights = settings.objective_weights
    phase_values = phase_parameters(problem) if isinstance(nlp, JumpNLP) else {}
    return nlp.parameters.pack({
        **phase_values,
        "tilt": problem.tilt, "takeoff_velocity": problem.takeoff_velocity,
        "takeoff_velocity_y": problem.takeoff_velocity_y, "friction": problem.friction_coefficient,
        "zmp_margin": settings.zmp_margin, "torque_rate_limit": settings.torque_rate_limit,
        "takeoff_momentum": settings.takeoff_momentum,
        "stall_torque": [link.actuator.stall_torque if actuated else 1.0 for link in links],
        "no_load_speed": [link.actuator.no_load_speed if actuated else 1.0 for link in links],
        "weights": [weights[name] for name in nlp.structure.terms],
    })


def _start_posture(plan: HeuristicPlan) -> np.ndarray:
    ankle, hip = plan.start
    return np.array([ankle, -hip, hip])


def _final_hip_bounds(problem: JumpProblem) -> tuple[float, float]:
    if problem.collocation.final_hip_angle == "fixed":
        return problem.final_hip_angle, problem.final_hip_angle
    lower, upper = problem.robot.links[2].limits.position
    return max(lower, 1e-3), min(upper, math.pi / 2 - 1e-3)


def variable_bounds(nlp: CollocationNLP, problem: JumpProblem, start: np.ndarray,
                    crouch: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the decision vector: joint limits, the start at rest, the take-off hip angle."""
    n = nlp.structure.knots
    links = problem.robot.links
    q_low = np.array([link.limits.position[0] for link in links])
    q_high = np.array([link.limits.position[1] for link in links])
    speed = np.array([link.limits.velocity for link in links])
    torque = np.array([link.limits.torque for link in links])
    lower: dict[str, np.ndarray] = {}
    upper: dict[str, np.ndarray] = {}
    columns = {name: block.columns for name, block in nlp.variables.blocks.items()}
    for suffix in ("", "_mid") if nlp.hermite else ("",):
        count = columns["q" + suffix]
        lower["q" + suffix] = np.repeat(q_low[:, None], count, axis=1)
        upper["q" + suffix] = np.repeat(q_high[:, None], count, axis=1)
        lower["qd" + suffix] = np.repeat(-speed[:, None], count, axis=1)
        upper["qd" + suffix] = np.repeat(speed[:, None], count, axis=1)
        lower["tau" + suffix] = np.repeat(-torque[:, None], count, axis=1)
        upper["tau" + suffix] = np.repeat(torque[:, None], count, axis=1)
        if nlp.inverse:
            lower["qdd" + suffix] = np.full((3, count), -math.inf)
            upper["qdd" + suffix] = np.full((3, count), math.inf)
    lower["q"][:, 0] = upper["q"][:, 0] = start
    lower["qd"][:, 0] = upper["qd"][:, 0] = 0.0
    hip_low, hip_high = _final_hip_bounds(problem)
    lower["q"][2, n - 1], upper["q"][2, n - 1] = hip_low, hip_high
    duration = problem.collocation.duration
    lower["duration"], upper["duration"] = np.array([[duration.min]]), np.array([[duration.max]])
    if "peak" in nlp.variables:
        lower["peak"], upper["peak"] = np.zeros((3, 1)), np.full((3, 1), math.inf)
    if isinstance(nlp, JumpNLP):
        phase_bounds(nlp, problem, crouch, lower, upper)
    return nlp.variables.pack(lower, fill=-math.inf), nlp.variables.pack(upper, fill=math.inf)


def check_limits(problem: JumpProblem, model: LegModel, start: np.ndarray) -> None:
    """Catch limits that contradict each other on their face, before any solve."""
    phi = problem.tilt
    static = np.asarray(model.gravity_torque(start, phi)).ravel()
    for k, (link, joint) in enumerate(zip(problem.robot.links, JOINTS, strict=True)):
        path = f"robot.links[{k}]"
        low, high = link.limits.position
        if not low <= start[k] <= high:
            raise ProblemError(f"{path}.limits.position: the start posture's {joint} angle "
                               f"{start[k]:.6g} rad lies outside [{low:.6g}, {high:.6g}] rad")
        if abs(static[k]) > link.limits.torque:
            raise ProblemError(
                f"{path}.limits.torque: {link.limits.torque:.6g} N·m is below the static torque "
                f"{abs(static[k]):.6g} N·m that holds the start posture at the {joint}")
        if link.actuator is not None and abs(static[k]) > link.actuator.stall_torque:
            raise ProblemError(
                f"{path}.actuator.stall_torque: {link.actuator.stall_torque:.6g} N·m is below "
                f"the static torque {abs(static[k]):.6g} N·m at the {joint}")
    hip_low, hip_high = problem.robot.links[2].limits.position
    if problem.collocation.final_hip_angle == "fixed" and \
            not hip_low <= problem.final_hip_angle <= hip_high:
        raise ProblemError(f"final_hip_angle: {problem.final_hip_angle:.6g} rad lies outside the "
                           f"hip's limits [{hip_low:.6g}, {hip_high:.6g}] rad")
    needed = abs(math.tan(phi))
    if problem.friction_coefficient < needed:
        raise ProblemError(f"friction_coefficient: μ = {problem.friction_coefficient:.6g} is below "
                           f"tan|φ| = {needed:.6g}: the foot slips on the plane even at rest")
    heel, toe = model.support_interval(phi)
    margin = problem.collocation.zmp_margin
    com_y = float(np.asarray(model.com(start, phi))[1, 0])
    if not heel + margin <= com_y <= toe - margin:
        raise ProblemError(f"collocation.zmp_margin: {margin:.6g} m is not met by the start "
                           f"posture itself (ZMP at y = {com_y:.6g} m, sole [{heel:.6g}, 0] m)")


def relax(nlp: CollocationNLP, problem: JumpProblem, family: str, params: np.ndarray,
          lbx: np.ndarray, ubx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Copies of (parameters, bounds) with one limit family relaxed (for failure diagnosis)."""
    params, lbx, ubx = params.copy(), lbx.copy(), ubx.copy()
    blocks = nlp.variables.blocks
    suffixes = ("", "_mid") if nlp.hermite else ("",)

    def widen(name: str, factor: float | None) -> None:
        """Scale the bounds of a block by ``factor`` (None: remove them); fixed entries stay."""
        for suffix in suffixes:
            indices = blocks[name + suffix].indices
            free = indices[lbx[indices] != ubx[indices]]
            if factor is None:
                lbx[free], ubx[free] = -math.inf, math.inf
            else:
                lbx[free] *= factor
                ubx[free] *= factor

    layout = nlp.parameters.blocks
    if family == "torque_limit":
        widen("tau", 10.0)
    elif family == "velocity_limit":
        widen("qd", 10.0)
    elif family == "position_limit":
        widen("q", None)
    elif family == "torque_rate_limit":
        params[layout["torque_rate_limit"].indices] *= 100.0
    elif family == "actuator_envelope":
        params[layout["stall_torque"].indices] *= 10.0
        params[layout["no_load_speed"].indices] *= 10.0
    elif family == "friction":
        params[layout["friction"].indices] = 10.0
    elif family == "zmp_margin":
        params[layout["zmp_margin"].indices] = 0.0
    elif family == "duration":
        block = blocks["duration"].indices
        lbx[block], ubx[block] = 1e-3 / blocks["duration"].scale, 10.0 / blocks["duration"].scale
    return params, lbx, ubx


def _needed(nlp: CollocationNLP, problem: JumpProblem, family: str, x: np.ndarray) -> str:
    """What the relaxed solution needs, in the words of the limit it exceeds."""
    values = nlp.variables.unpack(x)
    links = problem.robot.links
    if family in ("torque_limit", "velocity_limit"):
        name, attribute, unit = (("tau", "torque", "N·m") if family == "torque_limit"
                                 else ("qd", "velocity", "rad/s"))
        peaks = np.abs(values[name]).max(axis=1)
        over = [f"{family} {joint} (the relaxed plan uses {peak:.3g} {unit}, limit "
                f"{getattr(link.limits, attribute):.3g} {unit})"
                for joint, peak, link in zip(JOINTS, peaks, links, strict=True)
                if peak > getattr(link.limits, attribute) * (1 + 1e-6)]
        return ", ".join(over) or f"{family} (close to every joint's limit)"
    return family


def constraint_violations(nlp: CollocationNLP, x: np.ndarray, params: np.ndarray) -> np.ndarray:
    """How far each constraint of ``x`` lies outside its bounds, in physical units (0 if inside)."""
    g = np.asarray(nlp.constraint_function(x, params)).ravel()
    scaled = np.maximum(np.maximum(nlp.lbg - g, g - nlp.ubg), 0.0)
    return scaled * nlp.constraint_scales


def _max_violation(nlp: CollocationNLP, x: np.ndarray, params: np.ndarray, lbx: np.ndarray,
                   ubx: np.ndarray) -> tuple[float, str]:
    """The largest constraint or bound violation of ``x`` and where it is, in words."""
    violation = constraint_violations(nlp, x, params)
    bound = np.maximum(np.maximum(lbx - x, x - ubx), 0.0)
    if violation.size and violation.max() >= bound.max(initial=0.0):
        index = int(np.argmax(violation))
        name, column, row = nlp.constraints.locate(index)
        block = nlp.constraints.blocks[name]
        where = name + (f" at point {column}" if block.columns > 1 else "")
        if block.rows == 3:
            where += f" ({JOINTS[row]})"
        return float(violation[index]), where
    index = int(np.argmax(bound))
    name, column, row = nlp.variables.locate(index)
    return float(bound[index]), f"bound of {name} at knot {column}"


# -- guesses and results --------------------------------------------------------------------------
def heuristic_guess(nlp: CollocationNLP, plan: HeuristicPlan,
                    crouch: np.ndarray | None = None) -> np.ndarray:
    """The heuristic's plan resampled to the knots (and midpoints), as a decision vector."""
    n = nlp.structure.knots
    duration = plan.takeoff_time
    times = {"": np.linspace(0.0, duration, n)}
    if nlp.hermite:
        times["_mid"] = (times[""][:-1] + times[""][1:]) / 2
    values: dict[str, np.ndarray] = {"duration": np.array([[duration]])}
    for suffix, t in times.items():
        q, qd, qdd = plan.states(t)
        tau = plan.model.evaluate(q, qd, qdd, plan.phi)["tau"]
        values.update({"q" + suffix: q.T, "qd" + suffix: qd.T, "tau" + suffix: tau.T})
        if nlp.inverse:
            values["qdd" + suffix] = qdd.T
    if "peak" in nlp.variables:
        values["peak"] = np.abs(values["tau"]).max(axis=1, keepdims=True)
    if isinstance(nlp, JumpNLP):
        q_to, qd_to, _ = plan.states(np.array([duration]))
        phase_guess(nlp, plan.model, plan.phi, q_to[0], qd_to[0], crouch, values)
    return nlp.variables.pack(nlp.complete_guess(values))


def staged_guess(nlp: JumpNLP, pushoff_nlp: CollocationNLP, pushoff: PlanResult,
                 crouch: np.ndarray | None) -> np.ndarray:
    """A whole-jump guess from an optimized push-off: its solution for the push-off blocks, then
    its take-off flown freely (zero momentum: the held leg lands flat) and a move into the crouch."""
    values = pushoff_nlp.variables.unpack(np.asarray(pushoff.solution["x"]))
    knots = pushoff.details["knots"]
    q_to, qd_to = np.asarray(knots["q"][-1]), np.asarray(knots["qd"][-1])
    phase_guess(nlp, pushoff_nlp.model, pushoff.problem.tilt, q_to, qd_to, crouch, values)
    return nlp.variables.pack(nlp.complete_guess(values))


def _resample_result(nlp: CollocationNLP, result: PlanResult) -> np.ndarray:
    """A decision vector from an earlier result's trajectory (another structure)."""
    tr = result.trajectory
    n = nlp.structure.knots
    duration = float(tr.t[-1])
    times = {"": np.linspace(0.0, duration, n)}
    if nlp.hermite:
        times["_mid"] = (times[""][:-1] + times[""][1:]) / 2
    values: dict[str, np.ndarray] = {"duration": np.array([[duration]])}
    for suffix, t in times.items():
        for name, array in (("q", tr.q), ("qd", tr.qd), ("qdd", tr.qdd), ("tau", tr.tau)):
            if name == "qdd" and not nlp.inverse:
                continue
            values[name + suffix] = np.vstack([np.interp(t, tr.t, array[:, j]) for j in range(3)])
    if "peak" in nlp.variables:
        values["peak"] = np.abs(values["tau"]).max(axis=1, keepdims=True)
    return nlp.variables.pack(nlp.complete_guess(values))


def _solver_statistics(outcome: SolveOutcome, objective_terms: dict[str, float], elapsed: float,
                       violation: float, warm: bool) -> dict[str, Any]:
    stats = outcome.stats
    evaluations = sum(float(value) for key, value in stats.items()
                      if key.startswith("t_wall_nlp_") or key.startswith("t_wall_callback"))
    total = float(stats.get("t_wall_total", stats.get("fatrop", {}).get("time_total", elapsed)))
    return {
        "status": outcome.status, "success": outcome.success,
        "iterations": int(stats.get("iter_count", -1)),
        "objective": float(sum(objective_terms.values())) if objective_terms else math.nan,
        "objective_terms": objective_terms, "constraint_violation": violation,
        "time_total": total, "time_function_evaluations": evaluations,
        "time_solver": max(total - evaluations, 0.0), "time_wall": elapsed, "warm_start": warm,
    }


def build_result(problem: JumpProblem, model: LegModel, nlp: CollocationNLP,
                 outcome: SolveOutcome, params: np.ndarray, message: str, elapsed: float,
                 warm: bool) -> PlanResult:
    """The :class:`PlanResult` of a solve: dense re-evaluation, metrics, solver statistics."""
    values = nlp.variables.unpack(outcome.x)
    knots = nlp.knot_accelerations(outcome.x, params)
    duration = float(values["duration"][0, 0])
    phi = problem.tilt
    count = problem.evaluation.sample_count
    if problem.evaluation.mode == "paper":
        t = np.linspace(0.0, duration, count)
        q = dense_states(nlp, values, knots, t)[0]
        qd = backward_differences(q, t[1] - t[0])
        qdd = backward_differences(qd, t[1] - t[0])
        probe = None
    else:
        t = np.linspace(0.0, duration, count)
        q, qd, qdd = dense_states(nlp, values, knots, t)
        t_probe = np.array([duration * PAPER_MARGIN_FRACTION])
        probe = evaluate_samples(model, phi, t_probe, *dense_states(nlp, values, knots, t_probe))
    trajectory = evaluate_samples(model, phi, t, q, qd, qdd)
    crossings = None
    if problem.evaluation.mode != "paper":
        def motion(instants):
            return dense_states(nlp, values, knots, instants)
        crossings = threshold_crossings(model, phi, motion, trajectory, problem.metrics)
    metrics = summarize(model, phi, trajectory, problem.metrics, probe=probe, crossings=crossings)
    try:
        landing = paper_landing_estimate(model, phi, q[-1], qd[-1], trajectory.com_velocity[-1])
    except ProblemError:
        landing = None
    phases = None
    if isinstance(nlp, JumpNLP):
        impulse = np.asarray(nlp.phase_function()(outcome.x, params)).ravel()
        trajectory, phases = assemble(problem, model, nlp, values, impulse, trajectory)
    terms = np.asarray(nlp.terms_function(outcome.x, params)).ravel()
    weights = problem.collocation.objective_weights
    objective_terms = {name: float(weights[name] * value)
                       for name, value in zip(nlp.structure.terms, terms, strict=True)}
    violation = float(constraint_violations(nlp, outcome.x, params).max(initial=0.0))
    settings = problem.collocation
    return PlanResult(
        method="collocation", problem=problem, trajectory=trajectory, metrics=metrics,
        landing=landing, success=outcome.success,
        status="ok" if outcome.success else "failed", message=message,
        solver=_solver_statistics(outcome, objective_terms, elapsed, violation, warm),
        details={"knots": {"t": np.linspace(0.0, duration, nlp.structure.knots).tolist(),
                           "q": values["q"].T.tolist(), "qd": values["qd"].T.tolist(),
                           "qdd": knots["qdd"].T.tolist(), "tau": knots["tau"].T.tolist()},
                 "structure": {"key": nlp.structure.key(), "knots": settings.knots,
                               "scheme": settings.scheme, "dynamics": settings.dynamics,
                               "solver": settings.solver, "jit": settings.jit},
                 "objective": weights},
        phases=phases,
        solution={"structure": nlp.structure.key(), "success": outcome.success,
                  "x": outcome.x.tolist(), "lam_g": outcome.lam_g.tolist(),
                  "lam_x": outcome.lam_x.tolist()},
    )
