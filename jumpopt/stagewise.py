"""The push-off NLP in stage-wise form, for FATROP (structure-exploiting interior point).

FATROP needs an optimal-control structure: stage k holds the state x_k and the control u_k, the
stages are linked by explicit transitions x_{k+1} = F(x_k, u_k), and every other constraint
involves one stage only. This module writes the **same** discretization as
:class:`jumpopt.collocation.CollocationNLP` with ``scheme: trapezoidal, dynamics: inverse`` in that
form:

* x_k = (q_k, q̇_k, q̈_k, τ_k, T [, peak slacks]) and u_k = (q̈_{k+1}, τ̇_k), with
  q̇_{k+1} = q̇_k + h/2·(q̈_k + q̈_{k+1}), q_{k+1} = q_k + h·q̇_k + h²/4·(q̈_k + q̈_{k+1})
  (the trapezoidal defects solved for the next knot), τ_{k+1} = τ_k + h·τ̇_k, T and the slacks
  carried along;
* the torque-rate limit |τ̇_k| ≤ τ̇_max is then a stage constraint (it is |Δτ| ≤ τ̇_max·h);
* every path, start and take-off constraint, the objective terms and all parameters are those of
  :mod:`jumpopt.collocation`, so IPOPT and FATROP solve one problem (a test checks it).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .collocation import (
    GROUND_CONSTRAINTS,
    PEAK_EFFORT_WEIGHT,
    SCALES,
    Structure,
    constraint_scales,
    parameter_layout,
    point_function,
    takeoff_residuals,
)
from .layout import Layout
from .robot import LegModel


class StagewiseNLP:
    """The trapezoidal, inverse-dynamics push-off NLP ordered stage by stage (see module doc)."""

    hermite = False
    inverse = True

    def __init__(self, model: LegModel, structure: Structure):
        self.model, self.structure = model, structure
        n = structure.knots
        self.has_peak = "peak_torque" in structure.terms
        self.variables = Layout()
        state = [("q", 3, n, SCALES["q"]), ("qd", 3, n, SCALES["qd"]),
                 ("qdd", 3, n, SCALES["qdd"]), ("tau", 3, n, SCALES["tau"]),
                 ("duration", 1, n, SCALES["duration"])]
        if self.has_peak:
            state.append(("peak", 3, n, SCALES["peak"]))
        controls = [("qdd_next", 3, n - 1, SCALES["qdd"]), ("torque_rate", 3, n - 1, 10.0)]
        self.variables.add_stages(state + controls)
        self.parameters = parameter_layout(structure.terms)
        x = ca.MX.sym("x", self.variables.size)
        p = ca.MX.sym("p", self.parameters.size)
        self._x, self._p = x, p
        self._x = x
        v, par = self.variables.symbolic(x), self.parameters.symbolic(p)
        groups, bounds, first = self._constraints(v, par, p)
        scales = constraint_scales(model, n)
        scales.update({f"collocation_{name}": 1.0 for name in ("q", "qd", "qdd", "tau", "duration",
                                                                "peak")})   # already in solver units
        self.constraints = Layout()
        self.constraints.add_stages([(name, expr.shape[0], expr.shape[1],
                                      scales[name], first[name]) for name, expr in groups.items()])
        entries: list[ca.MX | None] = [None] * self.constraints.size
        lbg, ubg = np.empty(self.constraints.size), np.empty(self.constraints.size)
        for name, expr in groups.items():
            block = self.constraints.blocks[name]
            for column in range(block.columns):
                for row in range(block.rows):
                    index = block.indices[row, column]
                    entries[index] = expr[row, column] / block.scale
                    lbg[index], ubg[index] = bounds[name]
        self.g = ca.vertcat(*entries)
        self.lbg, self.ubg = lbg, ubg
        self.constraint_scales = np.empty(self.constraints.size)
        for block in self.constraints.blocks.values():
            self.constraint_scales[block.indices] = block.scale
        self.term_values = self._terms(v)
        weights = par["weights"]
        self.f = sum((weights[i] * self.term_values[i] for i in range(len(structure.terms))),
                     ca.MX(0))
        self.terms_function = ca.Function("terms", [x, p], [ca.vertcat(*self.term_values)])
        self.constraint_function = ca.Function("g", [x, p], [self.g])
        self.knot_function = ca.Function("knots", [x], [v["qdd"], v["tau"]])

    @property
    def equality(self) -> list[bool]:
        """For each constraint: is it an equality (FATROP's ``equality`` option)?"""
        return [bool(low == high) for low, high in zip(self.lbg, self.ubg, strict=True)]

    def _constraints(self, v, par, p):
        n = self.structure.knots
        h = v["duration"][:, :n - 1] / (n - 1)
        q, qd, qdd, tau = v["q"], v["qd"], v["qdd"], v["tau"]
        now, after = slice(0, n - 1), slice(1, n)
        a_next, rate = v["qdd_next"], v["torque_rate"]
        groups: dict[str, ca.MX] = {}
        bounds: dict[str, tuple[float, float]] = {}
        first: dict[str, int] = {}

        def add(name, expr, low, high, stage=0):
            groups[name], bounds[name], first[name] = expr, (low, high), stage

        # transitions x_{k+1} − F(x_k, u_k), first in each stage, written in solver units so that
        # x_{k+1} enters with coefficient exactly 1 (FATROP's structure detection needs it)
        raw = self.variables.symbolic(self._x, scaled=False)
        scale = {name: block.scale for name, block in self.variables.blocks.items()}
        h_rep = ca.repmat(h, 3, 1)
        qd_next = qd[:, now] + h_rep / 2 * (qdd[:, now] + a_next)
        transitions = {
            "q": q[:, now] + h_rep * qd[:, now] + h_rep**2 / 4 * (qdd[:, now] + a_next),
            "qd": qd_next, "qdd": a_next, "tau": tau[:, now] + h_rep * rate,
            "duration": v["duration"][:, now],
        }
        if self.has_peak:
            transitions["peak"] = v["peak"][:, now]
        for name, next_value in transitions.items():
            add(f"collocation_{name}", raw[name][:, after] - next_value / scale[name], 0.0, 0.0)
        # stage constraints
        point = point_function(self.model, self.parameters, inverse=True)
        out = point.map(n)(q, qd, ca.vertcat(qdd, tau), ca.repmat(p, 1, n))
        add("inverse_dynamics", out[6], 0.0, 0.0)
        add("start_equilibrium", tau[:, 0] - self.model.gravity_torque(q[:, 0], par["tilt"]),
            0.0, 0.0)
        for row, (name, (low, high)) in enumerate(GROUND_CONSTRAINTS.items()):
            add(name, out[2][row, :n - 1], low, high)
        if self.structure.actuated:
            add("actuator", out[3], -math.inf, 0.0)
        limit = par["torque_rate_limit"]
        add("torque_rate_up", rate - limit, -math.inf, 0.0)
        add("torque_rate_down", -rate - limit, -math.inf, 0.0)
        last = n - 1
        for name, expr in takeoff_residuals(self.model, q[:, last], qd[:, last], qdd[:, last],
                                            par).items():
            add(name, expr, 0.0, 0.0, stage=last)
        if self.has_peak:
            add("peak_torque_up", tau - v["peak"], -math.inf, 0.0)
            add("peak_torque_down", -tau - v["peak"], -math.inf, 0.0)
        self._tau2, self._power = out[4], out[5]
        return groups, bounds, first

    def _terms(self, v) -> list[ca.MX]:
        n = self.structure.knots
        h = v["duration"] / (n - 1)
        weights = np.ones(n)
        weights[[0, -1]] = 0.5

        def quadrature(values):      # trapezoid, each stage with its own copy of T
            return ca.sum2(ca.DM(weights).T * h * values)

        effort = quadrature(self._tau2)
        values = {"torque_squared": effort, "energy": quadrature(self._power),
                  "time": v["duration"][0, 0]}
        if self.has_peak:
            values["peak_torque"] = ca.sum1(v["peak"][:, 0]) + PEAK_EFFORT_WEIGHT * effort
        return [values[name] for name in self.structure.terms]

    def complete_guess(self, values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Fill the controls of a guess given at the knots: q̈_{k+1} and τ̇_k = Δτ/h."""
        n = self.structure.knots
        duration = float(np.asarray(values["duration"]).ravel()[0])
        values = dict(values)
        values["qdd_next"] = values["qdd"][:, 1:]
        values["torque_rate"] = np.diff(values["tau"], axis=1) / (duration / (n - 1))
        return values

    def knot_accelerations(self, x: np.ndarray, p: np.ndarray) -> dict[str, np.ndarray]:
        qdd, tau = self.knot_function(x)
        return {"qdd": np.asarray(qdd), "tau": np.asarray(tau)}

    def nlp(self) -> dict[str, ca.MX]:
        return {"x": self._x, "p": self._p, "f": self.f, "g": self.g}
