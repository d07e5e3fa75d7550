"""The optimizer as a planner session: build NLPs once, solve many problems, refine meshes until
every check holds between the knots, report failures as data.

:class:`CollocationPlanner` keeps one :class:`~jumpopt.ocp.transcription.Transcription` per
:class:`~jumpopt.ocp.transcription.Structure` (which includes the meshes) and one CasADi solver per
option set, so a sweep over tilt, speed, μ or limits re-solves one built NLP with new parameter
values and bounds. A solve starts from the heuristic's plan (or, for a whole jump, from the
optimized push-off), or from an earlier result: primal and dual when the structure is the same,
else its interpolants resampled. With ``collocation.refine`` (the default), the solution is then
checked between its knots (:mod:`jumpopt.ocp.refine`) and the NLP re-solved on a mesh refined
where a check fails, until every check holds or the cap is reached. Its result is an ordinary
:class:`~jumpopt.result.PlanResult` whose samples come from the stages' interpolants.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from . import solvercache
from .errors import ProblemError
from .flight import paper_landing_estimate
from .forking import Ahead, computed_ahead
from .heuristic import HeuristicPlan, backward_differences
from .metrics import PAPER_MARGIN_FRACTION, evaluate_samples, summarize, threshold_crossings
from .ocp.guess import FlightGuess, StageMotion, flight_guess, heuristic_pushoff, whole_jump
from .ocp.junctions import crouch_posture
from .ocp.mesh import Mesh
from .ocp.refine import measure
from .ocp.samples import stance_samples
from .ocp.samples import whole_jump as whole_jump_samples
from .ocp.stages import StageInterpolant, takeoff_height
from .ocp.transcription import (
    Structure,
    Transcription,
    initial_meshes,
    parameter_vector,
    variable_bounds,
)
from .problem import JumpProblem
from .result import PlanResult, WarmStart
from .robot import JOINTS, LegModel, leg_model

#: A whole jump's push-off solved alone (:meth:`CollocationPlanner._solved_pushoff`): its stage's
#: data (None where it failed), the session's solve counts after it, and its flight guess.
SolvedPushoff = tuple[dict | None, dict, FlightGuess | None]
#: IPOPT settings of a warm start (primal and dual from a neighbouring solution). With the adaptive
#: μ a re-solve 1° away takes 3 iterations and matches a cold solve to 1e-8 in the objective
#: (benchmarks/bench_collocation.py). MUMPS' permuting and scaling of the KKT matrix (ICNTL(6),
#: computed when IPOPT has MUMPS analyse the matrix, once per solve) is off: it weighs on a solve
#: of 3 iterations, which went from 37 to 33 ms at N = 50 without it (case 01/03/07 at -10°, 0°
#: and +10°: the same iterations and objectives). Cold solves keep MUMPS' default (no gain there:
#: the 10 optimized cases took 1.29 s with it, 1.33 s without).
WARM_START_OPTIONS = {"warm_start_init_point": "yes", "mu_init": 1e-6, "mu_strategy": "adaptive",
                      "warm_start_bound_push": 1e-9, "warm_start_bound_frac": 1e-9,
                      "warm_start_slack_bound_push": 1e-9, "warm_start_slack_bound_frac": 1e-9,
                      "warm_start_mult_bound_push": 1e-9, "mumps_permuting_scaling": 0}
#: IPOPT settings of a cold start: the adaptive barrier strategy, bound multipliers from μ, and an
#: initial μ of 1e-3 instead of IPOPT's 0.1. Measured on 43 push-offs and whole jumps that
#: converge (the ten cases at −10°, 0° and +10°, other objectives, the actuator envelope,
#: Hermite–Simpson, forward dynamics, N = 200 and 400, a refinement case, v_to = 1 m/s, the three
#: whole jumps): 627 iterations against 767 with μ0 = 0.1 (the 30 cases 365 against 460;
#: N = 200: 13 against 23; N = 400: 13 against 18), the same optima to 2e-9 relative; 3e-3 and
#: 3e-4 gave 616 and 668.
#: Two problems that fail with either (tilt scenarios at ±2° on case 3, v_to = 1.2 m/s at −8°)
#: still fail.
COLD_START_OPTIONS = {"mu_strategy": "adaptive", "bound_mult_init_method": "mu-based",
                      "mu_init": 1e-3}
#: IPOPT settings added for a whole jump (more than one stage): MUMPS without its scaling of the
#: KKT matrix (ICNTL(8) = 0). Measured on the whole jump at nine tilts from −10° to +10° (the
#: MX graph, one session): 136 iterations against 231 (14–16 at every tilt against 16–42), 8.9
#: against 14.6 s, the same optima to 1.6e-8 relative. On push-offs it changes no iteration
#: count and costs 8 % (the ten cases at −10°, 0° and +10°, expanded: 3.61 against 3.33 s), so
#: they keep MUMPS' automatic scaling.
MULTI_STAGE_OPTIONS = {"mumps_scaling": 0}
#: FATROP runs to a tenth of ``collocation.tolerance``: it measures complementarity unscaled and
#: stops when its barrier parameter is about tol/11, so its objective lies above the optimum by
#: that times the active bounds (about 600 at N = 1000: 5e-6 relative at 1e-8; 2e-7 at 1e-9).
FATROP_TOLERANCE_FACTOR = 0.1
#: FATROP settings of a warm start (it takes the primal point only: a small initial barrier
#: parameter and bound push keep it near the neighbouring solution).
FATROP_WARM_START_OPTIONS = {"mu_init": 1e-6, "bound_push": 1e-9, "bound_frac": 1e-9}
#: Solves of one structure that a session evaluates on the MX graph before it switches to the
#: expanded SX (see :mod:`jumpopt.solvercache`). Loading the expanded functions costs about what
#: a cold and four warm solves save on them (case 03, N = 50, warm re-solves 0.5° apart, 3
#: iterations: 83 ms of evaluations in four warm solves on the graph against 20 ms expanded, about
#: 60 ms saved on the cold solve; preparing the graph 0.12 s, loading the expanded functions
#: 0.27 s), so a process that solves a structure once or a few times (``jumpopt solve``, a whole
#: jump's rounds) never expands it.
#: A sweep's sessions are reproducible and expand from the first solve (see ``CollocationPlanner``).
GRAPH_SOLVES = 4
#: Statuses CasADi reports for a converged IPOPT or FATROP solve.
_CONVERGED = {"Solve_Succeeded", "Solved_To_Acceptable_Level", "Success"}
#: Limit families a failure report tries relaxing, one at a time.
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
    evaluation: str                   # graph, expanded or compiled: see :mod:`jumpopt.solvercache`
    violations: np.ndarray            # each constraint's violation at x (Transcription.violations)


@dataclass(frozen=True)
class Attempt:
    """One solve on one mesh: the transcription, its parameters and bounds, the outcome."""

    transcription: Transcription
    params: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    guess: np.ndarray
    outcome: SolveOutcome
    warm: bool


class CollocationPlanner:
    """A planner session for ``method: collocation`` (see :class:`jumpopt.planners.Planner`)."""

    def __init__(self, evaluation: str | None = None) -> None:
        """``evaluation``: ``graph`` or ``expanded`` for every solve (``collocation.jit`` aside),
        so that a result does not depend on what this session solved before (a sweep's workers,
        which take its points in any order, use ``expanded``: the graph and the expanded SX agree
        to rounding, not bit for bit); None: the graph for a structure's first
        :data:`GRAPH_SOLVES` solves, then expanded."""
        if evaluation not in (None, "graph", "expanded"):
            raise ValueError(f"evaluation: {evaluation!r} is not graph, expanded or None")
        self._evaluation = evaluation
        self._nlps: dict[Structure, Transcription] = {}
        self._solvers: dict[tuple[Structure, str, str], tuple[ca.Function, str]] = {}
        self._solves: dict[Structure, int] = {}

    # -- building ------------------------------------------------------------------------------
    def nlp(self, problem: JumpProblem, meshes: tuple[Mesh, ...] | None = None) -> Transcription:
        """The built transcription of ``problem``'s structure on ``meshes`` (default: its initial meshes)."""
        structure = Structure.of(problem, meshes)
        if structure not in self._nlps:
            self._nlps[structure] = Transcription(leg_model(problem.robot), structure)
        return self._nlps[structure]

    def prepare(self, problem: JumpProblem, warm: bool = False) -> None:
        """Build (or load) everything ``problem`` needs on its initial meshes, without solving."""
        self._solver(problem, self.nlp(problem), warm)

    def evaluation(self, problem: JumpProblem, structure: Structure) -> str:
        """How the next solve of ``structure`` evaluates the NLP (see :mod:`jumpopt.solvercache`):
        compiled with ``collocation.jit``; else the session's fixed evaluation if it has one;
        else the MX graph for the first :data:`GRAPH_SOLVES` solves of a structure in this
        session, then the expanded SX."""
        if problem.collocation.jit:
            return "compiled"
        if self._evaluation is not None:
            return self._evaluation
        return "graph" if self._solves.get(structure, 0) < GRAPH_SOLVES else "expanded"

    def _solver(self, problem: JumpProblem, nlp: Transcription,
                warm: bool) -> tuple[ca.Function, str]:
        """The solver of ``nlp``'s next solve and the evaluation it uses (``expanded`` where a
        compiled one fell back: no C compiler)."""
        settings = problem.collocation
        options = _solver_options(problem, warm)
        evaluation = self.evaluation(problem, nlp.structure)
        key = (nlp.structure, repr(sorted(options.items())), evaluation)
        if key not in self._solvers:
            extra = ({"structure_detection": "auto", "equality": nlp.equality}
                     if settings.solver == "fatrop" else None)
            self._solvers[key] = solvercache.solver_and_evaluation(
                nlp.structure.key(), nlp.nlp(), settings.solver, options, extra, evaluation)
        return self._solvers[key]

    # -- solving -------------------------------------------------------------------------------
    def solve(self, problem: JumpProblem,
              warm_start: PlanResult | WarmStart | None = None) -> PlanResult:
        if problem.method != "collocation":
            problem = problem.model_copy(update={"method": "collocation"})
        model = leg_model(problem.robot)
        plan = HeuristicPlan.build(problem)
        start = _start_posture(plan)
        check_limits(problem, model, start)
        crouch = crouch_posture(problem, model) if "landing" in problem.phases else None
        started = time.perf_counter()
        if isinstance(warm_start, PlanResult):
            warm_start = WarmStart.of(warm_start)
        initial_structure = Structure.of(problem).key()
        meshes, guess_source = self._initial_meshes(problem, warm_start, initial_structure)
        started_from = _started_from(warm_start, guess_source)
        attempt = self._attempt(problem, meshes, start, crouch, plan, guess_source)
        settings = problem.collocation.refine
        rounds: list[dict] = []
        iterations = int(attempt.outcome.stats.get("iter_count", 0))
        note = ""
        while settings.enabled and attempt.outcome.success:
            report = measure(problem, model, attempt.transcription, attempt.outcome.x)
            rounds.append(report.summary())
            if report.ok:
                break
            if len(rounds) > settings.max_rounds:
                note = (f"mesh refinement stopped after {settings.max_rounds} rounds "
                        f"(collocation.refine.max_rounds) with checks failing between the knots: "
                        f"{report.describe()}")
                break
            refined = tuple(mesh.split(report.intervals.get(stage.name, ()))
                            for mesh, stage in zip(meshes, attempt.transcription.stages,
                                                   strict=True))
            if max(mesh.knots for mesh in refined) > settings.max_knots:
                note = (f"mesh refinement stopped at the knot cap {settings.max_knots} "
                        f"(collocation.refine.max_knots) with checks failing between the knots: "
                        f"{report.describe()}")
                break
            previous = attempt.transcription.interpolants(attempt.outcome.x)
            meshes = refined
            attempt = self._attempt(problem, meshes, start, crouch, plan,
                                    {name: StageMotion.of(i) for name, i in previous.items()})
            iterations += int(attempt.outcome.stats.get("iter_count", 0))
        message = ""
        if not attempt.outcome.success:
            message = self._diagnose(problem, attempt)
        elif note:
            message = note
        elapsed = time.perf_counter() - started
        refinement = {"enabled": settings.enabled, "rounds": rounds, "iterations": iterations,
                      "knots": {stage.name: stage.knots
                                for stage in attempt.transcription.stages},
                      "converged": bool(not note and (not rounds or rounds[-1]["ok"]))}
        return build_result(problem, model, attempt, message, elapsed, refinement,
                            refined_ok=not note, started_from=started_from,
                            initial_structure=initial_structure)

    def _initial_meshes(self, problem: JumpProblem, warm_start: WarmStart | None,
                        initial_structure: str):
        """The meshes to start on and the guess: ``None`` (the heuristic), the warm start's
        solution (a dict) or its stage motions; ``initial_structure`` is the key of
        ``problem``'s structure on its initial meshes.

        A warm start's meshes (perhaps refined) and solution are taken when it was planned with
        the structure ``problem`` has on its initial meshes (the same knot counts among the
        rest); otherwise its motions are sampled on ``problem``'s initial meshes, so that a
        result always has the knots its problem asks for."""
        initial = initial_meshes(problem)
        if warm_start is None or warm_start.unusable():
            return initial, None
        solution = warm_start.solution or {}
        meshes = solution.get("meshes")
        if meshes and solution.get("initial_structure") == initial_structure:
            candidate = tuple(Mesh(tuple(m)) for m in meshes)
            if Structure.of(problem, candidate).key() == solution.get("structure"):
                return candidate, solution
        motions = {name: StageMotion.of(StageInterpolant.from_data(data))
                   for name, data in warm_start.stages.items() if name in problem.phases}
        return initial, (motions or None)

    def _attempt(self, problem, meshes, start, crouch, plan, source) -> Attempt:
        pushoff = self._pushoff_ahead(problem, source)
        nlp = self.nlp(problem, meshes)
        params = parameter_vector(nlp, problem)
        lbx, ubx = variable_bounds(nlp, problem, start, crouch)
        duals = None
        if isinstance(source, dict) and "x" in source:
            guess = np.asarray(source["x"])
            duals = (np.asarray(source["lam_g"]), np.asarray(source["lam_x"]))
        else:
            if pushoff is not None and pushoff.forked:
                self._solver(problem, nlp, warm=False)     # built while the push-off solves
            guess = self._guess(problem, nlp, plan, crouch, source, pushoff)
        outcome = self._run(problem, nlp, guess, duals, params, lbx, ubx)
        return Attempt(nlp, params, lbx, ubx, guess, outcome, warm=duals is not None)

    def _guess(self, problem, nlp: Transcription, plan: HeuristicPlan, crouch,
               motions: dict[str, StageMotion] | None,
               pushoff: Ahead[SolvedPushoff] | None = None) -> np.ndarray:
        """The initial decision vector: ``motions`` where given, the rest from the push-off guess
        (``pushoff``: a whole jump's push-off started by :meth:`_pushoff_ahead`)."""
        motions = dict(motions or {})
        flight = None
        if "pushoff" not in motions:
            motions["pushoff"], flight = self._pushoff_guess(problem, plan, pushoff)
        if any(name not in motions for name in problem.phases):
            motions = {**whole_jump(plan.model, plan.phi, tuple(problem.phases),
                                    motions["pushoff"], crouch, flight), **motions}
        return pack_guess(nlp, motions, problem.tilt)

    def _pushoff_ahead(self, problem: JumpProblem,
                       source) -> Ahead[SolvedPushoff] | None:
        """A whole jump's optimized push-off (the guess of its push-off stage), started now: in a
        forked copy of this session where :func:`~jumpopt.forking.computed_ahead` may fork (a
        command's own process), so that it solves while the whole jump's NLP and solver are
        built; None where no guess is given or needed (one stage, or ``source`` holds one)."""
        if len(problem.phases) == 1 or (isinstance(source, dict)
                                        and ("x" in source or "pushoff" in source)):
            return None
        return computed_ahead(functools.partial(self._solved_pushoff, problem))

    def _solved_pushoff(self, problem: JumpProblem) -> SolvedPushoff:
        """The push-off of whole-jump ``problem`` optimized alone: its stage's data (None where it
        fails), this session's solve counts after it (they choose the evaluation of later
        solves, :meth:`evaluation`, and must not depend on where it was solved) and, with a
        flight, that push-off's take-off flown freely (:func:`~jumpopt.ocp.guess.flight_guess`:
        about 55 ms that a forked copy spends while this process builds the solver)."""
        pushoff = self.solve(problem.model_copy(update={"phases": ("pushoff",)}))
        data = pushoff.details["stages"]["pushoff"] if pushoff.success else None
        flight = None
        if data is not None and "flight" in problem.phases:
            flight = flight_guess(leg_model(problem.robot), problem.tilt,
                                  StageMotion.of(StageInterpolant.from_data(data)))
        return data, dict(self._solves), flight

    def _pushoff_guess(self, problem: JumpProblem, plan: HeuristicPlan,
                       pushoff: Ahead[SolvedPushoff] | None = None
                       ) -> tuple[StageMotion, FlightGuess | None]:
        """The heuristic's push-off; for a whole jump, the optimized push-off when it solves
        (``pushoff``'s, when started ahead), and its flight guess (None: to be flown from the
        push-off returned)."""
        if len(problem.phases) > 1:
            data, solves, flight = (self._solved_pushoff(problem) if pushoff is None
                                    else pushoff.result())
            self._solves.update(solves)
            if data is not None:
                return StageMotion.of(StageInterpolant.from_data(data)), flight
        return heuristic_pushoff(plan), None

    def _run(self, problem, nlp, x0, duals, params, lbx, ubx) -> SolveOutcome:
        solver, evaluation = self._solver(problem, nlp, warm=duals is not None)
        self._solves[nlp.structure] = self._solves.get(nlp.structure, 0) + 1
        arguments = {"x0": x0, "p": params, "lbx": lbx, "ubx": ubx, "lbg": nlp.lbg, "ubg": nlp.ubg}
        if duals is not None:
            arguments.update(lam_g0=duals[0], lam_x0=duals[1])
        raw = solver(**arguments)
        stats = dict(solver.stats())
        status = stats.get("return_status", "unknown")
        if not isinstance(status, str):            # FATROP reports an integer flag
            status = f"{problem.collocation.solver} return flag {status}"
        x = np.asarray(raw["x"]).ravel()
        violations = nlp.violations(x, params)
        violation = _max_violation(nlp, x, lbx, ubx, violations)[0]
        converged = stats.get("unified_return_status") == "SOLVER_RET_SUCCESS" \
            or status in _CONVERGED
        success = bool(stats.get("success", False)) and converged and violation <= 1e-5
        return SolveOutcome(x=x, lam_g=np.asarray(raw["lam_g"]).ravel(),
                            lam_x=np.asarray(raw["lam_x"]).ravel(), status=status,
                            success=success, stats=stats, evaluation=evaluation,
                            violations=violations)

    def _diagnose(self, problem: JumpProblem, attempt: Attempt) -> str:
        """Name the largest violated constraint group and, by relaxing one limit family at a
        time, the limit that makes the problem infeasible."""
        nlp, outcome = attempt.transcription, attempt.outcome
        value, where = _max_violation(nlp, outcome.x, attempt.lbx, attempt.ubx,
                                      outcome.violations)
        lines = [f"the optimizer did not converge ({outcome.status}); the largest violation at "
                 f"the last iterate is {where} ({value:.3g})"]
        for family in _LIMIT_FAMILIES:
            params, lbx, ubx = relax(nlp, family, attempt.params, attempt.lbx, attempt.ubx)
            trial = self._run(problem, nlp, attempt.guess, None, params, lbx, ubx)
            if trial.success:
                lines.append(f"relaxing {family} makes it solvable: "
                             + _needed(nlp, problem, family, trial.x))
                break
        else:
            lines.append("no single limit family, relaxed alone, makes it solvable")
        return "; ".join(lines)


def pack_guess(nlp: Transcription, motions: dict[str, StageMotion], phi: float) -> np.ndarray:
    """A decision vector sampling each stage's guess motion on its mesh (with the junction
    controls and the peak slacks that follow from them); ``phi`` the tilt [rad]."""
    values: dict[str, dict[str, np.ndarray]] = {}
    for stage in nlp.stages:
        motion = motions[stage.name]
        extra = {}
        if "takeoff_height" in stage.carried:
            q_to = motions["pushoff"].end()[0]
            extra["takeoff_height"] = float(takeoff_height(nlp.model, q_to, phi))
        values[stage.name] = stage.guess(motion.motion, motion.duration, extra)
    for junction in nlp.junctions:
        for block in junction.control_blocks():
            after = motions[junction.after.name]
            name = f"{junction.label}_{block.name}"
            if block.name == "next_duration":
                values[junction.before.name][name] = np.array([[after.duration]])
            elif block.name == "next_qdd":
                first = after.motion(np.array([0.0]))[2][0]
                values[junction.before.name][name] = first[:, None]
    if "peak_torque" in nlp.structure.terms:
        peak = np.max([np.abs(values[s.name]["tau"]).max(axis=1) for s in nlp.stages], axis=0)
        for stage in nlp.stages:
            values[stage.name]["peak"] = np.repeat(peak[:, None], stage.knots, axis=1)
    return nlp.pack(values)


# -- options, limits and failure diagnosis ---------------------------------------------------------
def _solver_options(problem: JumpProblem, warm: bool) -> dict[str, Any]:
    settings = problem.collocation
    if settings.solver == "fatrop":
        fatrop = {"print_level": 10 if settings.verbose else 0,
                  "max_iter": settings.max_iterations,
                  "tol": settings.tolerance * FATROP_TOLERANCE_FACTOR,
                  "constr_viol_tol": settings.tolerance}
        if warm:
            fatrop.update(FATROP_WARM_START_OPTIONS)
        return {"print_time": False, "error_on_fail": False, "fatrop": fatrop}
    ipopt = {"print_level": 5 if settings.verbose else 0, "sb": "yes",
             "max_iter": settings.max_iterations, "tol": settings.tolerance,
             "constr_viol_tol": settings.tolerance}
    ipopt.update(WARM_START_OPTIONS if warm else COLD_START_OPTIONS)
    if len(problem.phases) > 1:
        ipopt.update(MULTI_STAGE_OPTIONS)
    ipopt.update(settings.ipopt_options)
    return {"print_time": False, "error_on_fail": False, "ipopt": ipopt}


def _start_posture(plan: HeuristicPlan) -> np.ndarray:
    ankle, hip = plan.start
    return np.array([ankle, -hip, hip])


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
    for tilt in problem.scenario_tilts:
        _check_scenario(problem, model, start, tilt)
    heel, toe = model.support_interval(phi)
    margin = problem.collocation.zmp_margin
    com_y = float(np.asarray(model.com(start, phi))[1, 0])
    if not heel + margin <= com_y <= toe - margin:
        raise ProblemError(f"collocation.zmp_margin: {margin:.6g} m is not met by the start "
                           f"posture itself (ZMP at y = {com_y:.6g} m, sole [{heel:.6g}, 0] m)")


def _check_scenario(problem: JumpProblem, model: LegModel, start: np.ndarray, tilt: float) -> None:
    """A tilt scenario the plan cannot hold even at rest in its start posture."""
    where = f"collocation.tilt_scenarios: at the scenario tilt {tilt:.6g} rad"
    if problem.friction_coefficient < abs(math.tan(tilt)):
        raise ProblemError(f"{where} the foot slips even at rest (friction_coefficient "
                           f"μ = {problem.friction_coefficient:.6g} < tan|φ| = "
                           f"{abs(math.tan(tilt)):.6g})")
    static = np.asarray(model.gravity_torque(start, tilt)).ravel()
    for k, (link, joint) in enumerate(zip(problem.robot.links, JOINTS, strict=True)):
        if abs(static[k]) > link.limits.torque:
            raise ProblemError(f"{where} the start posture needs {abs(static[k]):.6g} N·m at the "
                               f"{joint}, beyond its limit {link.limits.torque:.6g} N·m")


def _blocks(nlp: Transcription, *names: str) -> list:
    """Every stage's variable blocks called one of ``names``."""
    return [block for name, block in nlp.variables.blocks.items()
            if name.split(".", 1)[1] in names]


def relax(nlp: Transcription, family: str, params: np.ndarray, lbx: np.ndarray,
          ubx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Copies of (parameters, bounds) with one limit family relaxed (for failure diagnosis)."""
    params, lbx, ubx = params.copy(), lbx.copy(), ubx.copy()

    def widen(names: tuple[str, ...], factor: float | None) -> None:
        """Scale the bounds of blocks by ``factor`` (None: remove them); fixed entries stay."""
        for block in _blocks(nlp, *names):
            indices = block.indices
            free = indices[lbx[indices] != ubx[indices]]
            if factor is None:
                lbx[free], ubx[free] = -math.inf, math.inf
            else:
                lbx[free] *= factor
                ubx[free] *= factor

    layout = nlp.parameters.blocks
    if family == "torque_limit":
        widen(("tau", "tau_end", "tau_mid"), 10.0)
        params[layout["torque_limit"].indices] *= 10.0        # the tilt scenarios' torques
    elif family == "velocity_limit":
        widen(("qd",), 10.0)
    elif family == "position_limit":
        widen(("q",), None)
    elif family == "torque_rate_limit":
        params[layout["torque_rate_limit"].indices] *= 100.0
        widen(("tau_rate", "tau_rate_start", "tau_rate_end"), 100.0)
    elif family == "actuator_envelope":
        params[layout["stall_torque"].indices] *= 10.0
        params[layout["no_load_speed"].indices] *= 10.0
    elif family == "friction":
        params[layout["friction"].indices] = 10.0
    elif family == "zmp_margin":
        params[layout["zmp_margin"].indices] = 0.0
    elif family == "duration":
        for block in _blocks(nlp, "duration", "liftoff_next_duration", "impact_next_duration"):
            lbx[block.indices], ubx[block.indices] = 1e-3 / block.scale, 10.0 / block.scale
    return params, lbx, ubx


def _needed(nlp: Transcription, problem: JumpProblem, family: str, x: np.ndarray) -> str:
    """What the relaxed solution needs, in the words of the limit it exceeds."""
    if family not in ("torque_limit", "velocity_limit"):
        return family
    values = nlp.unpack(x)
    name, attribute, unit = (("tau", "torque", "N·m") if family == "torque_limit"
                             else ("qd", "velocity", "rad/s"))
    # the joints' rows are the last three of every stage (a flight's first three are the foot's)
    peaks = np.max([np.abs(values[s.name][name][-3:]).max(axis=1) for s in nlp.stages], axis=0)
    links = problem.robot.links
    over = [f"{family} {joint} (the relaxed plan uses {peak:.3g} {unit}, limit "
            f"{getattr(link.limits, attribute):.3g} {unit})"
            for joint, peak, link in zip(JOINTS, peaks, links, strict=True)
            if peak > getattr(link.limits, attribute) * (1 + 1e-6)]
    return ", ".join(over) or f"{family} (close to every joint's limit)"


def _max_violation(nlp: Transcription, x: np.ndarray, lbx: np.ndarray, ubx: np.ndarray,
                   violation: np.ndarray) -> tuple[float, str]:
    """The largest constraint or bound violation of ``x`` and where it is, in words;
    ``violation`` is :meth:`Transcription.violations` of ``x``."""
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


# -- results ---------------------------------------------------------------------------------------
def _solver_statistics(outcome: SolveOutcome, objective_terms: dict[str, float], elapsed: float,
                       violation: float, warm: bool, refinement: dict) -> dict[str, Any]:
    stats = outcome.stats
    evaluations = sum(float(value) for key, value in stats.items()
                      if key.startswith("t_wall_nlp_") or key.startswith("t_wall_callback"))
    total = float(stats.get("t_wall_total", stats.get("fatrop", {}).get("time_total", elapsed)))
    return {
        "status": outcome.status, "success": outcome.success,
        "iterations": int(stats.get("iter_count", -1)),
        "iterations_total": refinement["iterations"],
        "objective": float(sum(objective_terms.values())) if objective_terms else math.nan,
        "objective_terms": objective_terms, "constraint_violation": violation,
        "time_total": total, "time_function_evaluations": evaluations,
        "time_solver": max(total - evaluations, 0.0), "time_wall": elapsed, "warm_start": warm,
        "evaluation": outcome.evaluation,
    }


def pushoff_trajectory(problem: JumpProblem, model: LegModel, interpolant: StageInterpolant):
    """The push-off's samples (``evaluation``), probe and threshold crossings, from its
    interpolant."""
    phi, count = problem.tilt, problem.evaluation.sample_count
    duration = interpolant.duration
    t = np.linspace(0.0, duration, count)
    if problem.evaluation.mode == "paper":
        q = interpolant(t)[0]
        qd = backward_differences(q, t[1] - t[0])
        qdd = backward_differences(qd, t[1] - t[0])
        return evaluate_samples(model, phi, t, q, qd, qdd), None, None
    trajectory = stance_samples(model, phi, interpolant, t)
    probe = stance_samples(model, phi, interpolant, np.array([duration * PAPER_MARGIN_FRACTION]))
    crossings = threshold_crossings(model, phi, interpolant.motion, trajectory, problem.metrics)
    return trajectory, probe, crossings


def _started_from(warm_start: WarmStart | None, guess_source) -> dict[str, Any] | None:
    """What a solve started from, for its details (None: the heuristic's plan): the warm start's
    problem hash, what of it the guess took, its NLP ``solution`` (the same structure) or its
    ``stage motions`` (sampled on another mesh), and the ``predictor`` that moved that solution
    (:meth:`WarmStart.extrapolated`: the farther neighbour's problem hash and the factor; None
    when the solution was taken as it is or not at all)."""
    if guess_source is None or warm_start is None:
        return None
    used = "solution" if "x" in guess_source else "stage motions"
    return {"problem_hash": warm_start.problem_hash, "guess": used,
            "predictor": warm_start.predictor if used == "solution" else None}


def build_result(problem: JumpProblem, model: LegModel, attempt: Attempt, message: str,
                 elapsed: float, refinement: dict, *, initial_structure: str,
                 refined_ok: bool = True,
                 started_from: dict[str, Any] | None = None) -> PlanResult:
    """The :class:`PlanResult` of a solve: samples from the interpolants, metrics, statistics;
    ``initial_structure`` the key of the problem's structure on its initial meshes;
    ``started_from`` the warm start's record (:func:`_started_from`), None for the heuristic."""
    nlp, outcome = attempt.transcription, attempt.outcome
    interpolants = nlp.interpolants(outcome.x)
    pushoff = interpolants["pushoff"]
    phi = problem.tilt
    trajectory, probe, crossings = pushoff_trajectory(problem, model, pushoff)
    metrics = summarize(model, phi, trajectory, problem.metrics, probe=probe, crossings=crossings)
    try:
        landing = paper_landing_estimate(model, phi, pushoff.q[-1], pushoff.qd[-1],
                                         trajectory.com_velocity[-1])
    except ProblemError:
        landing = None
    phases = None
    if len(nlp.stages) > 1:
        trajectory, phases = whole_jump_samples(problem, model, interpolants, trajectory)
    terms = np.asarray(nlp.terms_function(outcome.x, attempt.params)).ravel()
    weights = problem.collocation.objective_weights
    objective_terms = {name: float(weights[name] * value)
                       for name, value in zip(nlp.structure.terms, terms, strict=True)}
    violation = float(outcome.violations.max(initial=0.0))
    settings = problem.collocation
    success = outcome.success and refined_ok
    return PlanResult(
        method="collocation", problem=problem, trajectory=trajectory, metrics=metrics,
        landing=landing, success=success, status="ok" if success else "failed", message=message,
        solver=_solver_statistics(outcome, objective_terms, elapsed, violation, attempt.warm,
                                  refinement),
        details={"stages": {name: i.to_data() for name, i in interpolants.items()},
                 "structure": {"key": nlp.structure.key(), "knots": settings.knots,
                               "scheme": settings.scheme, "dynamics": settings.dynamics,
                               "solver": settings.solver, "jit": settings.jit},
                 "refinement": refinement, "objective": weights, "warm_start": started_from},
        phases=phases,
        solution={"structure": nlp.structure.key(),
                  "initial_structure": initial_structure, "success": outcome.success,
                  "meshes": [list(m) for m in nlp.structure.meshes],
                  "x": outcome.x.tolist(), "lam_g": outcome.lam_g.tolist(),
                  "lam_x": outcome.lam_x.tolist()},
    )
