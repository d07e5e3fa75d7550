"""The push-off as a direct-collocation NLP (CasADi), built once per structure, solved many times.

Transcription (docs/optimizer.md writes it out):

* N knots on [0, T] with T free (h = T/(N−1)); states q, q̇ (3 each) at every knot;
  **forward** dynamics: τ is the control, q̈ = H⁻¹(τ − C·q̇ − G) (a symbolic 3×3 solve);
  **inverse** dynamics: q̈ and τ are both variables and H·q̈ + C·q̇ + G − τ = 0 a constraint;
* **trapezoidal** collocation, or **Hermite–Simpson** (separated: midpoint states and controls
  are variables, which keeps the Hessian sparse);
* path constraints at every knot before take-off (and every midpoint): N ≥ 0, |F_t| ≤ μ·N, the ZMP
  inside the sole with a margin in the multiplied-out form a·N ≤ M_toe ≤ b·N (well defined as
  N → 0), the actuator's torque–speed envelope when the robot file gives one; knot-to-knot torque
  rate |Δτ| ≤ τ̇_max·Δt; joint position, speed and torque limits as variable bounds;
* at t = 0: the heuristic's start posture at rest, holding it (τ = G(q0));
  at take-off: zero ground force and moment, CoM velocity (v_to, v_y), angular momentum about the
  CoM equal to its target, the hip angle fixed or free;
* objective: a weighted sum of named terms (``torque_squared`` ∫|τ|²dt, ``peak_torque``
  Σ_j max|τ_j| through slacks plus 1e-3·∫|τ|²dt, ``energy`` ∫Σ|τ_j·q̇_j|dt smoothed, ``time`` T).

Everything that a sweep varies (tilt, take-off speed, μ, margin, rate limit, momentum target,
actuator envelope, term weights) is an NLP *parameter*, and every limit a variable bound, so one
built solver serves a whole sweep. What forces a rebuild is the :class:`Structure`.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np

from .layout import Layout
from .problem import OBJECTIVE_TERMS, JumpProblem
from .robot import LegModel

#: Scales of the decision variables (value/scale is what the solver sees).
SCALES = {"q": 1.0, "qd": 10.0, "qdd": 100.0, "tau": 1.0, "duration": 0.1, "peak": 1.0}
#: A typical push-off duration [s], for the scaling of the collocation defects.
REFERENCE_DURATION = 0.2
#: Weight of the effort term that accompanies ``peak_torque`` (MODEL: min–max alone leaves T loose).
PEAK_EFFORT_WEIGHT = 1e-3
#: Smoothing of |τ·q̇| in the ``energy`` term [W].
ENERGY_SMOOTHING = 0.05


@dataclass(frozen=True)
class Structure:
    """What a built NLP depends on; problems with equal structures share one solver."""

    robot: str                 # fingerprint of the robot's dynamic constants
    knots: int
    scheme: str
    dynamics: str
    terms: tuple[str, ...]
    actuated: bool
    solver: str
    jit: bool
    phases: tuple[str, ...] = ("pushoff",)
    flight_knots: int = 0
    landing_knots: int = 0

    @classmethod
    def of(cls, problem: JumpProblem) -> Structure:
        settings = problem.collocation
        robot = problem.robot.model_dump(mode="json")
        for link in robot["links"]:
            link.pop("limits")
            link.pop("actuator")
        payload = json.dumps(robot, sort_keys=True)
        return cls(
            robot=hashlib.sha256(payload.encode()).hexdigest()[:16], knots=settings.knots,
            scheme=settings.scheme, dynamics=settings.dynamics,
            terms=tuple(t for t in OBJECTIVE_TERMS if t in settings.objective_weights),
            actuated=all(link.actuator is not None for link in problem.robot.links),
            solver=settings.solver, jit=settings.jit, phases=tuple(problem.phases),
            flight_knots=problem.flight.knots if "flight" in problem.phases else 0,
            landing_knots=problem.landing.knots if "landing" in problem.phases else 0)

    def key(self) -> str:
        return hashlib.sha256(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()[:16]


#: The ground constraints of every path point, in the rows of the point function's ``ground``
#: output, with their bounds: N ≥ 0; F_t − μN ≤ 0; −F_t − μN ≤ 0; M − a·N ≥ 0 (ZMP off the toe by
#: the margin); b·N − M ≥ 0 (ZMP off the heel by the margin).
GROUND_CONSTRAINTS = {"normal_force": (0.0, math.inf), "friction_up": (-math.inf, 0.0),
                      "friction_down": (-math.inf, 0.0), "zmp_toe": (0.0, math.inf),
                      "zmp_heel": (0.0, math.inf)}


def point_function(model: LegModel, parameters: Layout, inverse: bool) -> ca.Function:
    """(q, q̇, u, p) → q̈, τ, ground terms (5), actuator terms (12), |τ|², smoothed |τ·q̇|, residual.

    u = τ (forward form: q̈ = H⁻¹(τ − C·q̇ − G)) or [q̈; τ] (inverse form, with the residual
    H·q̈ + C·q̇ + G − τ). The ground terms are those of :data:`GROUND_CONSTRAINTS`, the CoP bounds
    multiplied out so that they stay defined as N → 0: with σ = M_toe/N the CoP's distance from
    the toe along the sole and m the horizontal margin, a = m/cos φ ≤ σ ≤ l_foot − m/cos φ = b.
    The actuator terms are ±τ ± (τ_stall/ω_0)·q̇ − τ_stall ≤ 0 (the torque–speed envelope).
    """
    q, qd = ca.SX.sym("q", 3), ca.SX.sym("qd", 3)
    u = ca.SX.sym("u", 6 if inverse else 3)
    p = ca.SX.sym("p", parameters.size)
    par = parameters.symbolic(p)
    phi = par["tilt"]
    if inverse:
        qdd, tau = u[:3], u[3:]
        residual = model.inverse_dynamics(q, qd, qdd, phi) - tau
    else:
        tau = u
        qdd = model.forward_dynamics(q, qd, tau, phi)
        residual = ca.SX.zeros(0, 1)
    normal, tangential = model.ground_reaction(q, qd, qdd, phi)
    _, moment = model.ground_wrench(q, qd, qdd, phi)
    mu, margin = par["friction"], par["zmp_margin"]
    toe_offset = margin / ca.cos(phi)
    heel_offset = model.foot_length - margin / ca.cos(phi)
    ground = ca.vertcat(normal, tangential - mu * normal, -tangential - mu * normal,
                        moment - toe_offset * normal, heel_offset * normal - moment)
    slope = par["stall_torque"] / par["no_load_speed"]
    actuator = ca.vertcat(*[sign_tau * tau + sign_qd * slope * qd - par["stall_torque"]
                            for sign_tau in (1, -1) for sign_qd in (1, -1)])
    power = ca.sum1(ca.sqrt((tau * qd) ** 2 + ENERGY_SMOOTHING**2) - ENERGY_SMOOTHING)
    return ca.Function("point", [q, qd, u, p],
                       [qdd, tau, ground, actuator, ca.sumsqr(tau), power, residual],
                       ["q", "qd", "u", "p"],
                       ["qdd", "tau", "ground", "actuator", "tau2", "power", "residual"])


def takeoff_residuals(model: LegModel, q, qd, qdd, par) -> dict[str, ca.MX]:
    """The take-off equalities at the last knot: zero ground force and moment, the CoM velocity,
    the angular momentum about the CoM."""
    phi = par["tilt"]
    force, moment = model.ground_wrench(q, qd, qdd, phi)
    velocity = model.com_velocity(q, qd, phi)
    return {
        "takeoff_force": force,
        "takeoff_moment": moment,
        "takeoff_velocity": velocity - ca.vertcat(par["takeoff_velocity"],
                                                  par["takeoff_velocity_y"]),
        "takeoff_momentum": model.momentum(q, qd, phi) - par["takeoff_momentum"],
    }


def constraint_scales(model: LegModel, knots: int) -> dict[str, float]:
    """Characteristic size of each constraint group (the solver sees the value divided by it).

    Defects are measured against the change over one step of a 0.2 s push-off; forces against
    the body weight, moments against weight × foot length, torques in N·m.
    """
    step = REFERENCE_DURATION / (knots - 1)
    weight = model.total_mass * model.gravity
    moment = weight * model.foot_length
    return {
        "midpoint_q": step * SCALES["qd"], "midpoint_qd": step * SCALES["qdd"],
        "collocation_q": step * SCALES["qd"], "collocation_qd": step * SCALES["qdd"],
        "collocation_qdd": step * SCALES["qdd"], "collocation_tau": 0.1,
        "collocation_duration": SCALES["duration"], "collocation_peak": 1.0,
        "inverse_dynamics": 1.0, "start_equilibrium": 1.0,
        "normal_force": weight, "friction_up": weight, "friction_down": weight,
        "zmp_toe": moment, "zmp_heel": moment, "actuator": 1.0,
        "torque_rate_up": 0.1, "torque_rate_down": 0.1,
        "takeoff_force": weight, "takeoff_moment": moment, "takeoff_velocity": 1.0,
        "takeoff_momentum": 0.01, "peak_torque_up": 1.0, "peak_torque_down": 1.0,
    }


def parameter_layout(terms: tuple[str, ...]) -> Layout:
    """Layout of the NLP parameter vector (physical units, no scaling)."""
    layout = Layout()
    for name in ("tilt", "takeoff_velocity", "takeoff_velocity_y", "friction", "zmp_margin",
                 "torque_rate_limit", "takeoff_momentum"):
        layout.add(name, 1)
    layout.add("stall_torque", 3)
    layout.add("no_load_speed", 3)
    layout.add("weights", len(terms))
    return layout


class CollocationNLP:
    """The NLP of one :class:`Structure` on one robot model: layouts, expressions and the solver.

    Layouts: ``variables`` (decision vector), ``parameters``, ``constraints`` (each constraint
    group a block: ``collocation_q`` at interval k, ``zmp_heel`` at point k, …). Path points are the
    knots 0…N−2 and, for Hermite–Simpson, the N−1 midpoints (block ``*_mid``).
    """

    def __init__(self, model: LegModel, structure: Structure):
        self.model = model
        self.structure = structure
        n = structure.knots
        self.hermite = structure.scheme == "hermite_simpson"
        self.inverse = structure.dynamics == "inverse"
        self.variables = self._variable_layout(n)
        self.parameters = self._parameter_layout()
        x = ca.MX.sym("x", self.variables.size)
        p = ca.MX.sym("p", self.parameters.size)
        self._x, self._p = x, p
        v, par = self.variables.symbolic(x), self.parameters.symbolic(p)
        self._point = point_function(model, self.parameters, self.inverse)
        groups, lower, upper = self._constraints(v, par)
        scales = self._constraint_scales()
        self.constraints = Layout()
        for name, expr in groups.items():
            self.constraints.add(name, expr.shape[0], expr.shape[1], scales[name.removesuffix("_mid")])
        # the solver sees each group divided by its characteristic size
        self.g = ca.vertcat(*[ca.vec(expr) / self.constraints.blocks[name].scale
                              for name, expr in groups.items()])
        self.constraint_scales = np.concatenate([np.full(b.indices.size, b.scale)
                                                 for b in self.constraints.blocks.values()])
        self.lbg = np.concatenate([np.full(expr.numel(), lower[name])
                                   for name, expr in groups.items()])
        self.ubg = np.concatenate([np.full(expr.numel(), upper[name])
                                   for name, expr in groups.items()])
        self.term_values = self._terms(v, par)
        weights = par["weights"]
        self.f = sum((weights[i] * self.term_values[i] for i in range(len(structure.terms))),
                     ca.MX(0))
        self.terms_function = ca.Function("terms", [x, p], [ca.vertcat(*self.term_values)])
        self.constraint_function = ca.Function("g", [x, p], [self.g])

    # -- layouts -----------------------------------------------------------------------------
    def _parameter_layout(self) -> Layout:
        return parameter_layout(self.structure.terms)

    def _constraint_scales(self) -> dict[str, float]:
        return constraint_scales(self.model, self.structure.knots)

    def _variable_layout(self, n: int) -> Layout:
        layout = Layout()
        knot = [("q", 3, n, SCALES["q"]), ("qd", 3, n, SCALES["qd"])]
        if self.inverse:
            knot.append(("qdd", 3, n, SCALES["qdd"]))
        knot.append(("tau", 3, n, SCALES["tau"]))
        if self.hermite:
            knot += [(name + "_mid", rows, n - 1, scale) for name, rows, _, scale in knot]
        layout.add_stages(knot)
        layout.add("duration", 1, 1, SCALES["duration"])
        if "peak_torque" in self.structure.terms:
            layout.add("peak", 3, 1, SCALES["peak"])
        return layout

    def _evaluate_points(self, q, qd, qdd, tau, p):
        """Map the point function over columns; returns its outputs as matrices."""
        count = q.shape[1]
        u = ca.vertcat(qdd, tau) if self.inverse else tau
        return self._point.map(count)(q, qd, u, ca.repmat(p, 1, count))

    # -- constraints --------------------------------------------------------------------------
    def _constraints(self, v, par):
        n = self.structure.knots
        h = v["duration"] / (n - 1)
        model = self.model
        p = self._p
        groups: dict[str, ca.MX] = {}
        lower: dict[str, float] = {}
        upper: dict[str, float] = {}

        def add(name: str, expr: ca.MX, low: float, high: float) -> None:
            groups[name], lower[name], upper[name] = expr, low, high

        knot = self._evaluate_points(v["q"], v["qd"], v.get("qdd"), v["tau"], p)
        qdd, tau = knot[0], knot[1]
        self._knot_outputs = knot
        q, qd = v["q"], v["qd"]
        left, right = slice(0, n - 1), slice(1, n)
        if self.hermite:
            mid = self._evaluate_points(v["q_mid"], v["qd_mid"], v.get("qdd_mid"), v["tau_mid"], p)
            qdd_mid, tau_mid = mid[0], mid[1]
            self._mid_outputs = mid
            add("midpoint_q", v["q_mid"] - (q[:, left] + q[:, right]) / 2
                - h / 8 * (qd[:, left] - qd[:, right]), 0.0, 0.0)
            add("midpoint_qd", v["qd_mid"] - (qd[:, left] + qd[:, right]) / 2
                - h / 8 * (qdd[:, left] - qdd[:, right]), 0.0, 0.0)
            add("collocation_q", q[:, right] - q[:, left]
                - h / 6 * (qd[:, left] + 4 * v["qd_mid"] + qd[:, right]), 0.0, 0.0)
            add("collocation_qd", qd[:, right] - qd[:, left]
                - h / 6 * (qdd[:, left] + 4 * qdd_mid + qdd[:, right]), 0.0, 0.0)
        else:
            add("collocation_q", q[:, right] - q[:, left]
                - h / 2 * (qd[:, left] + qd[:, right]), 0.0, 0.0)
            add("collocation_qd", qd[:, right] - qd[:, left]
                - h / 2 * (qdd[:, left] + qdd[:, right]), 0.0, 0.0)
        if self.inverse:
            add("inverse_dynamics", knot[6], 0.0, 0.0)
            if self.hermite:
                add("inverse_dynamics_mid", mid[6], 0.0, 0.0)
        add("start_equilibrium", tau[:, 0] - model.gravity_torque(q[:, 0], par["tilt"]), 0.0, 0.0)
        point_sets = [("", knot[2][:, :n - 1])] + ([("_mid", mid[2])] if self.hermite else [])
        for suffix, ground in point_sets:
            for row, (name, (low, high)) in enumerate(GROUND_CONSTRAINTS.items()):
                add(name + suffix, ground[row, :], low, high)
        if self.structure.actuated:
            add("actuator", knot[3], -math.inf, 0.0)
            if self.hermite:
                add("actuator_mid", mid[3], -math.inf, 0.0)
        rate = par["torque_rate_limit"]
        if self.hermite:
            steps = [(tau[:, left], tau_mid), (tau_mid, tau[:, right])]
            dt = h / 2
        else:
            steps = [(tau[:, left], tau[:, right])]
            dt = h
        change = ca.horzcat(*[after - before for before, after in steps])
        add("torque_rate_up", change - rate * dt, -math.inf, 0.0)
        add("torque_rate_down", -change - rate * dt, -math.inf, 0.0)
        last = n - 1
        for name, expr in takeoff_residuals(model, q[:, last], qd[:, last], qdd[:, last],
                                            par).items():
            add(name, expr, 0.0, 0.0)
        if "peak" in v:
            every = ca.horzcat(tau, tau_mid) if self.hermite else tau
            slack = ca.repmat(v["peak"], 1, every.shape[1])
            add("peak_torque_up", every - slack, -math.inf, 0.0)
            add("peak_torque_down", -every - slack, -math.inf, 0.0)
        return groups, lower, upper

    # -- objective -----------------------------------------------------------------------------
    def _quadrature(self, knot_values: ca.MX, mid_values: ca.MX | None, duration: ca.MX) -> ca.MX:
        """∫ over [0, T] of a quantity given at the knots (and midpoints): trapezoid or Simpson."""
        n = self.structure.knots
        h = duration / (n - 1)
        ends = knot_values[:, :n - 1] + knot_values[:, 1:]
        if self.hermite:
            return h / 6 * (ca.sum2(ends) + 4 * ca.sum2(mid_values))
        return h / 2 * ca.sum2(ends)

    def _terms(self, v, par) -> list[ca.MX]:
        knot = self._knot_outputs
        mid = self._mid_outputs if self.hermite else (None,) * 7
        duration = v["duration"]
        effort = self._quadrature(knot[4], mid[4], duration)
        values = {
            "torque_squared": effort,
            "energy": self._quadrature(knot[5], mid[5], duration),
            "time": duration,
        }
        if "peak" in v:
            values["peak_torque"] = ca.sum1(v["peak"]) + PEAK_EFFORT_WEIGHT * effort
        return [values[name] for name in self.structure.terms]

    # -- numeric evaluation of the knots --------------------------------------------------------
    def knot_accelerations(self, x: np.ndarray, p: np.ndarray) -> dict[str, np.ndarray]:
        """q̈ and τ (3×N, and 3×(N−1) at midpoints) of a numeric decision vector."""
        if not hasattr(self, "_knot_function"):
            outputs = [self._knot_outputs[0], self._knot_outputs[1]]
            if self.hermite:
                outputs += [self._mid_outputs[0], self._mid_outputs[1]]
            self._knot_function = ca.Function("knots", [self._x, self._p], outputs)
        values = [np.asarray(a) for a in self._knot_function(x, p)]
        out = {"qdd": values[0], "tau": values[1]}
        if self.hermite:
            out.update({"qdd_mid": values[2], "tau_mid": values[3]})
        return out

    def complete_guess(self, values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """A guess given at the knots (and midpoints) needs nothing more in this form."""
        return values

    def nlp(self) -> dict[str, ca.MX]:
        return {"x": self._x, "p": self._p, "f": self.f, "g": self.g}
