"""One transcription: the stages a problem's ``phases`` name, joined by their junctions, as one NLP.

The decision vector is ordered stage by stage over the *global* knot index: knot g holds the
state of the stage it belongs to, then that stage's controls over interval g (or, at a stage's
last knot, the junction controls into the next stage). The constraints are ordered the same way,
each knot's transitions first. That is the structure FATROP detects; IPOPT solves the same NLP.

Everything a sweep varies (tilt, take-off speed, μ, margin, rate limit, momentum target, actuator
envelope, term weights, the flight's targets, the tilt scenarios' tilts and the torque limits
they are held to) is an NLP *parameter* or a variable bound (every other limit; with FATROP the
torque-rate limit too, see :mod:`jumpopt.ocp.stages`), so one built NLP serves a whole sweep.
What forces a rebuild is the :class:`Structure`, which includes each stage's mesh.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np

from ..layout import Layout
from ..problem import OBJECTIVE_TERMS, JumpProblem
from ..robot import LegModel
from .costs import COST_TERMS, smoothness
from .junctions import junctions_of
from .mesh import Mesh, initial_mesh
from .scheme import Scheme
from .stages import FlightStage, Stage, StageInterpolant, StageSymbols, StanceStage

#: The NLP parameters, each one number unless given: (name, rows).
PARAMETERS = (("tilt", 1), ("takeoff_velocity", 1), ("takeoff_velocity_y", 1), ("friction", 1),
              ("zmp_margin", 1), ("torque_rate_limit", 1), ("takeoff_momentum", 1),
              ("stall_torque", 3), ("no_load_speed", 3), ("landing_height", 1), ("heel_lift", 1),
              ("cog_margin", 1), ("clearance", 1), ("torque_limit", 3), ("load_threshold", 1))


@dataclass(frozen=True)
class Structure:
    """What a built NLP depends on; problems with equal structures share one NLP and solver."""

    robot: str                          # fingerprint of the robot's dynamic constants
    phases: tuple[str, ...]
    meshes: tuple[tuple[float, ...], ...]
    scheme: str
    dynamics: str
    terms: tuple[str, ...]
    actuated: bool
    solver: str
    jit: bool
    scenarios: int = 0                  # how many tilt scenarios (their tilts are parameters)

    @classmethod
    def of(cls, problem: JumpProblem, meshes: tuple[Mesh, ...] | None = None) -> Structure:
        """The structure of ``problem``, on its initial meshes (:func:`initial_meshes`) unless
        given."""
        settings = problem.collocation
        if meshes is None:
            meshes = initial_meshes(problem)
        return cls(
            robot=problem.robot.dynamics_fingerprint(), phases=tuple(problem.phases),
            meshes=tuple(mesh.fractions for mesh in meshes), scheme=settings.scheme,
            dynamics=settings.dynamics,
            terms=tuple(t for t in OBJECTIVE_TERMS if t in settings.objective_weights),
            actuated=all(link.actuator is not None for link in problem.robot.links),
            solver=settings.solver, jit=settings.jit, scenarios=len(problem.scenario_tilts))

    def key(self) -> str:
        """16 hex digits of the SHA-256 of the structure's fields (the solver cache's key)."""
        return _structure_key(self)


@functools.lru_cache(maxsize=64)
def _structure_key(structure: Structure) -> str:
    """:meth:`Structure.key`, computed once per distinct structure (a sweep asks three times a
    point, and the hash of the meshes' JSON costs 0.7 ms)."""
    text = json.dumps(asdict(structure), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def stage_knots(problem: JumpProblem) -> tuple[int, ...]:
    """The knot count of each phase of ``problem``."""
    counts = {"pushoff": problem.collocation.knots, "flight": problem.flight.knots,
              "landing": problem.landing.knots}
    return tuple(counts[name] for name in problem.phases)


def initial_meshes(problem: JumpProblem) -> tuple[Mesh, ...]:
    """The mesh each phase of ``problem`` starts on (:func:`jumpopt.ocp.mesh.initial_mesh`)."""
    return tuple(initial_mesh(name, knots)
                 for name, knots in zip(problem.phases, stage_knots(problem), strict=True))


def parameter_layout(terms: tuple[str, ...], scenarios: int = 0) -> Layout:
    """Layout of the NLP parameter vector (physical units, no scaling): :data:`PARAMETERS`, the
    term weights, and the ``scenarios`` tilt scenarios (``tilt_scenarios``) when there are any."""
    layout = Layout()
    for name, rows in PARAMETERS:
        layout.add(name, rows)
    layout.add("weights", len(terms))
    if scenarios:
        layout.add("tilt_scenarios", scenarios)
    return layout


class Transcription:
    """The NLP of one :class:`Structure` on one robot model.

    Layouts: ``variables`` (blocks ``<stage>.<block>``, rows × columns), ``parameters`` and
    ``constraints`` (groups ``<stage>.<group>``). ``stages`` are the stage objects in order.
    """

    def __init__(self, model: LegModel, structure: Structure):
        self.model, self.structure = model, structure
        self.parameters = parameter_layout(structure.terms, structure.scenarios)
        self.stages = self._stages()
        self.junctions = junctions_of(self.stages)
        self.variables = self._variable_layout()
        self._x = ca.MX.sym("x", self.variables.size)
        self._p = ca.MX.sym("p", self.parameters.size)
        par = self.parameters.symbolic(self._p)
        v, raw = self.stage_symbols()
        for stage in self.stages:
            stage.build(StageSymbols(v[stage.name], raw[stage.name]), par, self._p)
        for junction in self.junctions:
            junction.build(v, raw, par)
        self._assemble_constraints()
        terms = [COST_TERMS[name](self.stages, v) for name in structure.terms]
        weights = par["weights"]
        self.f = sum((weights[i] * term for i, term in enumerate(terms)), smoothness(self.stages, v))
        self.terms_function = ca.Function("terms", [self._x, self._p], [ca.vertcat(*terms)])
        self.constraint_function = ca.Function("g", [self._x, self._p], [self.g])

    # -- construction ------------------------------------------------------------------------------
    def _stages(self) -> list[Stage]:
        s = self.structure
        scheme = Scheme(s.scheme)
        peak = "peak_torque" in s.terms
        stages: list[Stage] = []
        offset = 0
        for name, fractions in zip(s.phases, s.meshes, strict=True):
            common = dict(name=name, model=self.model, mesh=Mesh(fractions), scheme=scheme,
                          inverse=s.dynamics == "inverse", peak=peak, offset=offset,
                          rate_bounds=s.solver == "fatrop")
            if name == "flight":
                stage = FlightStage(**common)
            else:
                stage = StanceStage(**common, actuated=s.actuated,
                                    ground_until_end=name != "pushoff",
                                    parameters=self.parameters,
                                    scenarios=s.scenarios if name == "pushoff" else 0)
            stages.append(stage)
            offset += stage.knots
        return stages

    def _variable_layout(self) -> Layout:
        states, controls = [], []
        for stage in self.stages:
            for block in stage.state_blocks():
                states.append((f"{stage.name}.{block.name}", block.rows, stage.knots, block.scale,
                               stage.offset))
            for block in stage.control_blocks():
                controls.append((f"{stage.name}.{block.name}", block.rows, stage.knots - 1,
                                 block.scale, stage.offset))
        for junction in self.junctions:
            for block in junction.control_blocks():
                controls.append((f"{junction.before.name}.{junction.label}_{block.name}",
                                 block.rows, 1, block.scale, junction.before.last))
        layout = Layout()
        layout.add_stages(states + controls)
        return layout

    def stage_symbols(self) -> tuple[dict, dict]:
        """Per stage: its blocks of the symbolic decision vector, physical and solver units."""
        physical = self.variables.symbolic(self._x)
        solver = self.variables.symbolic(self._x, scaled=False)
        v: dict[str, dict] = {stage.name: {} for stage in self.stages}
        raw: dict[str, dict] = {stage.name: {} for stage in self.stages}
        for name in physical:
            stage, block = name.split(".", 1)
            v[stage][block], raw[stage][block] = physical[name], solver[name]
        return v, raw

    def _assemble_constraints(self) -> None:
        groups = {name: group for stage in self.stages for name, group in stage.groups.items()}
        ordered = sorted(groups.items(), key=lambda item: not item[1].transition)
        self.constraints = Layout()
        self.constraints.add_stages([(name, g.expr.shape[0], g.expr.shape[1], g.scale, g.first)
                                     for name, g in ordered])
        blocks = self.constraints.blocks
        positions = np.concatenate([blocks[name].indices.T.ravel() for name, _ in ordered])
        stacked = ca.vertcat(*[ca.vec(g.expr) / g.scale for _, g in ordered])
        inverse = np.empty_like(positions)
        inverse[positions] = np.arange(positions.size)
        self.g = stacked[ca.DM(inverse.tolist())] if positions.size else stacked
        size = self.constraints.size
        self.lbg, self.ubg, self.constraint_scales = (np.empty(size) for _ in range(3))
        for name, g in ordered:
            index = blocks[name].indices
            self.lbg[index], self.ubg[index], self.constraint_scales[index] = g.low, g.high, g.scale

    # -- the NLP -----------------------------------------------------------------------------------
    def nlp(self) -> dict[str, ca.MX]:
        return {"x": self._x, "p": self._p, "f": self.f, "g": self.g}

    @property
    def equality(self) -> list[bool]:
        """For each constraint: is it an equality (FATROP's ``equality`` option)?"""
        return [bool(low == high) for low, high in zip(self.lbg, self.ubg, strict=True)]

    # -- numeric -------------------------------------------------------------------------------
    def unpack(self, x: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
        """Per stage: its blocks of a numeric decision vector, physical units."""
        flat = self.variables.unpack(x)
        out: dict[str, dict[str, np.ndarray]] = {stage.name: {} for stage in self.stages}
        for name, value in flat.items():
            stage, block = name.split(".", 1)
            out[stage][block] = value
        return out

    def pack(self, values: dict[str, dict[str, np.ndarray]], fill: float = 0.0) -> np.ndarray:
        """A decision vector (solver units) from per-stage block values (physical units)."""
        return self.variables.pack({f"{stage}.{block}": value for stage, blocks in values.items()
                                    for block, value in blocks.items()}, fill=fill)

    def interpolants(self, x: np.ndarray) -> dict[str, StageInterpolant]:
        """Each stage's motion between its knots, from a numeric decision vector."""
        values = self.unpack(x)
        return {stage.name: stage.interpolant(values[stage.name]) for stage in self.stages}

    def violations(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """How far each constraint of ``x`` lies outside its bounds, physical units (0: inside)."""
        g = np.asarray(self.constraint_function(x, p)).ravel()
        return np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0) * self.constraint_scales


def variable_bounds(transcription: Transcription, problem: JumpProblem, start: np.ndarray,
                    crouch: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the decision vector: joint limits; the torque-rate limit on the torque
    polynomials' slopes (when they are the controls); each stage's duration; at rest in the start
    posture; the take-off hip angle; at rest in the crouch at the end of a landing."""
    links = problem.robot.links
    q_low = np.array([link.limits.position[0] for link in links])
    q_high = np.array([link.limits.position[1] for link in links])
    speed = np.array([link.limits.velocity for link in links])
    torque = np.array([link.limits.torque for link in links])
    rate = np.full(3, problem.collocation.torque_rate_limit)
    durations = {"pushoff": problem.collocation.duration, "flight": problem.flight.duration,
                 "landing": problem.landing.duration}
    lower: dict[str, dict[str, np.ndarray]] = {}
    upper: dict[str, dict[str, np.ndarray]] = {}
    for stage in transcription.stages:
        free = np.full(stage.coordinates - 3, math.inf)
        limits = {"q": (np.concatenate([-free, q_low]), np.concatenate([free, q_high])),
                  "qd": (np.concatenate([-free, -speed]), np.concatenate([free, speed])),
                  "tau": (-torque, torque), "peak": (np.zeros(3), np.full(3, math.inf))}
        limits["tau_end"] = limits["tau_mid"] = limits["tau"]
        limits["tau_rate"] = limits["tau_rate_start"] = limits["tau_rate_end"] = (-rate, rate)
        bound = durations[stage.name]
        limits["duration"] = (np.array([bound.min]), np.array([bound.max]))
        low, high = {}, {}
        columns = {block.name: stage.knots for block in stage.state_blocks()}
        columns.update({block.name: stage.knots - 1 for block in stage.control_blocks()})
        for name, count in columns.items():
            if name in limits:
                low[name] = np.repeat(limits[name][0][:, None], count, axis=1)
                high[name] = np.repeat(limits[name][1][:, None], count, axis=1)
        lower[stage.name], upper[stage.name] = low, high
    for junction in transcription.junctions:
        for block in junction.control_blocks():
            if block.name == "next_duration":
                bound = durations[junction.after.name]
                name = f"{junction.label}_next_duration"
                lower[junction.before.name][name] = np.array([[bound.min]])
                upper[junction.before.name][name] = np.array([[bound.max]])
    pushoff_low, pushoff_high = lower["pushoff"], upper["pushoff"]
    pushoff_low["q"][:, 0] = pushoff_high["q"][:, 0] = start
    pushoff_low["qd"][:, 0] = pushoff_high["qd"][:, 0] = 0.0
    hip_low, hip_high = final_hip_bounds(problem)
    pushoff_low["q"][2, -1], pushoff_high["q"][2, -1] = hip_low, hip_high
    if "landing" in lower:
        lower["landing"]["q"][:, -1] = upper["landing"]["q"][:, -1] = crouch
        lower["landing"]["qd"][:, -1] = upper["landing"]["qd"][:, -1] = 0.0
    return (transcription.pack(lower, fill=-math.inf), transcription.pack(upper, fill=math.inf))


def final_hip_bounds(problem: JumpProblem) -> tuple[float, float]:
    """The take-off hip angle: fixed at the problem's value, or free in (0, π/2) and its limits."""
    if problem.collocation.final_hip_angle == "fixed":
        return problem.final_hip_angle, problem.final_hip_angle
    lower, upper = problem.robot.links[2].limits.position
    return max(lower, 1e-3), min(upper, math.pi / 2 - 1e-3)


def parameter_vector(transcription: Transcription, problem: JumpProblem) -> np.ndarray:
    """The NLP parameter vector of ``problem``."""
    settings = problem.collocation
    links = problem.robot.links
    actuated = all(link.actuator is not None for link in links)
    weights = settings.objective_weights
    flight = problem.flight
    scenarios = {"tilt_scenarios": list(problem.scenario_tilts)} if problem.scenario_tilts else {}
    return transcription.parameters.pack({
        "tilt": problem.tilt, "takeoff_velocity": problem.takeoff_velocity,
        "takeoff_velocity_y": problem.takeoff_velocity_y, "friction": problem.friction_coefficient,
        "zmp_margin": settings.zmp_margin, "torque_rate_limit": settings.torque_rate_limit,
        "takeoff_momentum": settings.takeoff_momentum,
        "stall_torque": [link.actuator.stall_torque if actuated else 1.0 for link in links],
        "no_load_speed": [link.actuator.no_load_speed if actuated else 1.0 for link in links],
        "landing_height": flight.landing_height,
        "heel_lift": problem.robot.foot.length * math.sin(flight.attitude_tolerance),
        "cog_margin": flight.cog_margin, "clearance": flight.clearance,
        "weights": [weights[name] for name in transcription.structure.terms],
        "torque_limit": [link.limits.torque for link in links],
        "load_threshold": problem.metrics.zmp_force_threshold, **scenarios,
    })
