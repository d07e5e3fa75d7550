"""The whole jump as one NLP: push-off, flight and (optionally) landing (``phases`` in a problem).

:class:`JumpNLP` extends the push-off transcription of :class:`jumpopt.collocation.CollocationNLP`
with further phases, each with its own free duration, trapezoidal collocation and N knots:

* **flight**: the leg is a free-floating chain, Q = (x0, y0, θ1, θ3, θ4, θ5) with the foot's
  planar pose; its dynamics are the floating-base Newton–Euler pass with τ on the joints only
  (generalized forces [0, 0, 0, τ]), so the CoM is ballistic and the angular momentum about it
  conserved by construction (tested). It starts at the take-off state (the foot at rest, flat at
  the origin; joint angles, rates and torques continuous) and keeps toe and heel above the plane;
  at touchdown the CoM is back down at (or below) its take-off height above the plane, the toe is
  on the landing plane and the sole within ``attitude_tolerance`` of it (exactly flat when a
  landing phase follows), with the CoG's projection inside the landed foot;
* **landing**: a plastic, flat touchdown stops the foot (the impact map of the floating-base mass
  matrix: the joints' generalized momentum is continuous; the impulse on the foot is compressive,
  inside the friction cone and with its centre of pressure on the sole), then the fixed-base
  dynamics on the landed foot (the same point function as the push-off, relative to the landed
  toe) brings the body to rest in the given crouch, with the same ground and torque constraints.

The objective terms integrate over all phases (``time`` is the whole jump's duration).
"""

from __future__ import annotations

import math

import casadi as ca

from .collocation import (
    ENERGY_SMOOTHING,
    GROUND_CONSTRAINTS,
    CollocationNLP,
    point_function,
)
from .layout import Layout

#: Typical flight and landing durations [s], for the scaling of their defects.
REFERENCE_FLIGHT = 0.1
REFERENCE_LANDING = 0.3


class JumpNLP(CollocationNLP):
    """The multi-phase jump (see the module docstring); the push-off blocks keep their names."""

    # -- layouts -----------------------------------------------------------------------------
    def _variable_layout(self, n: int) -> Layout:
        layout = super()._variable_layout(n)
        flight = self.structure.flight_knots
        layout.add_stages([("flight_Q", 6, flight, 1.0), ("flight_dQ", 6, flight, 5.0),
                           ("flight_ddQ", 6, flight, 100.0), ("flight_tau", 3, flight, 1.0)])
        layout.add("flight_duration", 1, 1, 0.1)
        if self.has_landing:
            landing = self.structure.landing_knots
            layout.add_stages([("landing_q", 3, landing, 1.0), ("landing_qd", 3, landing, 10.0),
                               ("landing_qdd", 3, landing, 100.0),
                               ("landing_tau", 3, landing, 1.0)])
            layout.add("landing_duration", 1, 1, 0.1)
        return layout

    @property
    def has_landing(self) -> bool:
        return "landing" in self.structure.phases

    def _parameter_layout(self) -> Layout:
        layout = super()._parameter_layout()
        for name in ("landing_height", "heel_lift", "cog_margin", "clearance"):
            layout.add(name, 1)
        return layout

    def _constraint_scales(self) -> dict[str, float]:
        scales = super()._constraint_scales()
        flight_step = REFERENCE_FLIGHT / (self.structure.flight_knots - 1)
        scales.update({
            "flight_collocation_Q": flight_step * 5.0, "flight_collocation_dQ": flight_step * 100.0,
            "flight_dynamics": 1.0, "flight_start_pose": 1.0, "flight_start_rate": 1.0,
            "flight_start_torque": 1.0, "flight_torque_rate_up": 0.1,
            "flight_torque_rate_down": 0.1, "flight_clearance": 0.01, "touchdown_toe": 0.01,
            "touchdown_heel": 0.01, "touchdown_heel_lift": 0.01, "touchdown_cog_heel": 0.01,
            "touchdown_cog_toe": 0.01, "touchdown_com_height": 0.01, "flight_peak_torque_up": 1.0,
            "flight_peak_torque_down": 1.0,
        })
        if self.has_landing:
            landing_step = REFERENCE_LANDING / (self.structure.landing_knots - 1)
            weight = self.model.total_mass * self.model.gravity
            moment = weight * self.model.foot_length
            scales.update({
                "landing_collocation_q": landing_step * 10.0,
                "landing_collocation_qd": landing_step * 100.0,
                "landing_inverse_dynamics": 1.0, "landing_start_q": 1.0,
                "landing_start_torque": 1.0, "impact_joint_momentum": 0.1,
                "impact_normal": 0.1, "impact_friction_up": 0.1, "impact_friction_down": 0.1,
                "impact_cop_toe": 0.1 * self.model.foot_length,
                "impact_cop_heel": 0.1 * self.model.foot_length,
                "landing_torque_rate_up": 0.1, "landing_torque_rate_down": 0.1,
                "landing_rest": 1.0, "landing_actuator": 1.0,
                "landing_peak_torque_up": 1.0, "landing_peak_torque_down": 1.0,
                **{f"landing_{name}": (weight if name in ("normal_force", "friction_up",
                                                          "friction_down") else moment)
                   for name in GROUND_CONSTRAINTS},
            })
        return scales

    # -- constraints -------------------------------------------------------------------------
    def _constraints(self, v, par):
        groups, lower, upper = super()._constraints(v, par)

        def add(name: str, expr: ca.MX, low: float, high: float) -> None:
            groups[name], lower[name], upper[name] = expr, low, high

        self._flight_constraints(v, par, add)
        if self.has_landing:
            self._landing_constraints(v, par, add)
        return groups, lower, upper

    def _torque_rate(self, tau, step, par, prefix, add) -> None:
        change = tau[:, 1:] - tau[:, :-1]
        rate = par["torque_rate_limit"]
        add(f"{prefix}torque_rate_up", change - rate * step, -math.inf, 0.0)
        add(f"{prefix}torque_rate_down", -change - rate * step, -math.inf, 0.0)

    def _peak(self, tau, v, prefix, add) -> None:
        if "peak" in v:
            slack = ca.repmat(v["peak"], 1, tau.shape[1])
            add(f"{prefix}peak_torque_up", tau - slack, -math.inf, 0.0)
            add(f"{prefix}peak_torque_down", -tau - slack, -math.inf, 0.0)

    def _flight_constraints(self, v, par, add) -> None:
        floating = self.model.floating
        n, nf = self.structure.knots, self.structure.flight_knots
        phi = par["tilt"]
        Q, dQ, ddQ, tau = v["flight_Q"], v["flight_dQ"], v["flight_ddQ"], v["flight_tau"]
        h = v["flight_duration"] / (nf - 1)
        for name, defect in zip(("flight_collocation_Q", "flight_collocation_dQ"),
                                _trapezoid_defects(Q, dQ, ddQ, h), strict=True):
            add(name, defect, 0.0, 0.0)
        forces = floating.inverse_dynamics.map(nf)(Q, dQ, ddQ)
        add("flight_dynamics", forces - ca.vertcat(ca.MX.zeros(3, nf), tau), 0.0, 0.0)
        last = n - 1
        foot = ca.vertcat(0, 0, -phi - math.pi / 2)
        add("flight_start_pose", Q[:, 0] - ca.vertcat(foot, v["q"][:, last]), 0.0, 0.0)
        add("flight_start_rate", dQ[:, 0] - ca.vertcat(ca.MX.zeros(3), v["qd"][:, last]), 0.0, 0.0)
        add("flight_start_torque", tau[:, 0] - self._knot_outputs[1][:, last], 0.0, 0.0)
        self._torque_rate(tau, h, par, "flight_", add)
        heights = floating.plane_heights.map(nf)(Q, ca.repmat(phi, 1, nf))
        if nf > 2:
            add("flight_clearance", heights[:, 1:nf - 1] - par["clearance"], 0.0, math.inf)
        touchdown = heights[:, nf - 1] - par["landing_height"]
        add("touchdown_toe", touchdown[0], 0.0, 0.0)
        if self.has_landing:
            add("touchdown_heel", touchdown[1], 0.0, 0.0)
        else:
            add("touchdown_heel", touchdown[1], 0.0, math.inf)
            add("touchdown_heel_lift", touchdown[1] - par["heel_lift"], -math.inf, 0.0)
        # the body comes back down at least to its take-off height above the plane (the paper's
        # flight, eqs. 30–34): without it the cheapest "flight" reaches the toe straight back down
        normal = ca.vertcat(ca.cos(phi), -ca.sin(phi))
        takeoff_height = ca.dot(normal, self.model.com(v["q"][:, last], phi))
        touchdown_height = ca.dot(normal, floating.com(Q[:, nf - 1])) - par["landing_height"]
        add("touchdown_com_height", touchdown_height - takeoff_height, -math.inf, 0.0)
        sole = floating.sole(Q[:, nf - 1])
        cog = floating.com(Q[:, nf - 1])
        toe_y, heel_y = sole[1, 0], sole[1, 1]
        margin = par["cog_margin"]
        add("touchdown_cog_heel", cog[1] - heel_y - margin, 0.0, math.inf)
        add("touchdown_cog_toe", toe_y - margin - cog[1], 0.0, math.inf)
        self._peak(tau, v, "flight_", add)

    def _landing_constraints(self, v, par, add) -> None:
        floating = self.model.floating
        nf, nl = self.structure.flight_knots, self.structure.landing_knots
        phi = par["tilt"]
        q, qd, qdd, tau = v["landing_q"], v["landing_qd"], v["landing_qdd"], v["landing_tau"]
        h = v["landing_duration"] / (nl - 1)
        for name, defect in zip(("landing_collocation_q", "landing_collocation_qd"),
                                _trapezoid_defects(q, qd, qdd, h), strict=True):
            add(name, defect, 0.0, 0.0)
        point = point_function(self.model, self.parameters, inverse=True)
        out = point.map(nl)(q, qd, ca.vertcat(qdd, tau), ca.repmat(self._p, 1, nl))
        self._landing_outputs = out
        add("landing_inverse_dynamics", out[6], 0.0, 0.0)
        Q_td, dQ_td = v["flight_Q"][:, nf - 1], v["flight_dQ"][:, nf - 1]
        add("landing_start_q", q[:, 0] - Q_td[3:], 0.0, 0.0)
        add("landing_start_torque", tau[:, 0] - v["flight_tau"][:, nf - 1], 0.0, 0.0)
        # plastic impact: the foot stops; the joints' generalized momentum is continuous
        mass = floating.mass_matrix(Q_td)
        jump = ca.vertcat(ca.MX.zeros(3), qd[:, 0]) - dQ_td
        add("impact_joint_momentum", ca.mtimes(mass[3:, :], jump), 0.0, 0.0)
        impulse = ca.mtimes(mass[:3, :], jump)             # on the foot: force (2), toe moment
        normal = impulse[0] * ca.cos(phi) - impulse[1] * ca.sin(phi)
        tangential = impulse[0] * ca.sin(phi) + impulse[1] * ca.cos(phi)
        mu, margin = par["friction"], par["zmp_margin"]
        toe_offset = margin / ca.cos(phi)
        heel_offset = self.model.foot_length - margin / ca.cos(phi)
        add("impact_normal", normal, 0.0, math.inf)
        add("impact_friction_up", tangential - mu * normal, -math.inf, 0.0)
        add("impact_friction_down", -tangential - mu * normal, -math.inf, 0.0)
        add("impact_cop_toe", impulse[2] - toe_offset * normal, 0.0, math.inf)
        add("impact_cop_heel", heel_offset * normal - impulse[2], 0.0, math.inf)
        self._impulse = impulse
        for row, (name, (low, high)) in enumerate(GROUND_CONSTRAINTS.items()):
            add(f"landing_{name}", out[2][row, :], low, high)
        if self.structure.actuated:
            add("landing_actuator", out[3], -math.inf, 0.0)
        self._torque_rate(tau, h, par, "landing_", add)
        add("landing_rest", tau[:, nl - 1] - self.model.gravity_torque(q[:, nl - 1], phi), 0.0, 0.0)
        self._peak(tau, v, "landing_", add)

    # -- objective -----------------------------------------------------------------------------
    def _terms(self, v, par) -> list[ca.MX]:
        pushoff = dict(zip(self.structure.terms, super()._terms(v, par), strict=True))
        flight_tau, flight_dQ = v["flight_tau"], v["flight_dQ"]
        phases = [(v["flight_duration"], ca.sum1(flight_tau**2),
                   _smoothed_power(flight_tau, flight_dQ[3:, :]))]
        if self.has_landing:
            out = self._landing_outputs
            phases.append((v["landing_duration"], out[4], out[5]))
        effort = sum((_trapezoid(sq, duration) for duration, sq, _ in phases), ca.MX(0))
        extra = {
            "torque_squared": effort,
            "energy": sum((_trapezoid(power, duration) for duration, _, power in phases), ca.MX(0)),
            "time": sum((duration for duration, _, _ in phases), ca.MX(0)),
            "peak_torque": 1e-3 * effort,
        }
        return [pushoff[name] + extra[name] for name in self.structure.terms]

    def phase_function(self) -> ca.Function:
        """(x, p) → the impact impulse on the foot at touchdown (3; zeros without landing)."""
        impulse = self._impulse if self.has_landing else ca.MX.zeros(3)
        return ca.Function("phases", [self._x, self._p], [impulse])


def _trapezoid_defects(x: ca.MX, xd: ca.MX, xdd: ca.MX, h: ca.MX) -> tuple[ca.MX, ca.MX]:
    """The trapezoidal collocation defects of positions and rates over consecutive knots."""
    left, right = slice(0, x.shape[1] - 1), slice(1, x.shape[1])
    return (x[:, right] - x[:, left] - h / 2 * (xd[:, left] + xd[:, right]),
            xd[:, right] - xd[:, left] - h / 2 * (xdd[:, left] + xdd[:, right]))


def _trapezoid(values: ca.MX, duration: ca.MX) -> ca.MX:
    count = values.shape[1]
    h = duration / (count - 1)
    return h / 2 * ca.sum2(values[:, :count - 1] + values[:, 1:])


def _smoothed_power(tau: ca.MX, rates: ca.MX) -> ca.MX:
    return ca.sum1(ca.sqrt((tau * rates) ** 2 + ENERGY_SMOOTHING**2) - ENERGY_SMOOTHING)

