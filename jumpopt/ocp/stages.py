"""Stages of the jump: each owns its variables, transitions, path constraints, bounds, guess and
interpolant.

A stage is a chain of knots on a :class:`~jumpopt.ocp.mesh.Mesh` over its free duration T. At knot
k its **state** is x_k = (q, q̇, q̈, τ, T[, extra carried values]); over interval k its **controls**
u_k are the acceleration at the interval's other collocation points (its end, and its midpoint for
Hermite–Simpson) and the interval's torque polynomial. The transition x_{k+1} = F(x_k, u_k)
integrates the acceleration polynomial exactly (:mod:`jumpopt.ocp.scheme`), so the stage's
interpolant is the motion itself and the NLP has the explicit stage-wise structure that FATROP
exploits.

The torque polynomial over an interval, and so the torque-rate limit |τ̇| ≤ τ̇_max (exact: the
slope of a polynomial of degree ≤ 2 is extreme at the interval's ends), has two equivalent
transcriptions, one per solver (``rate_bounds``):

* **values** (IPOPT): the controls are the torque at the interval's other collocation points
  (``tau_end``, ``tau_mid``, bounded by the torque limits), and the limit is the inequality
  |τ'(0)·h|, |τ'(h)·h| ≤ τ̇_max·h on them, with h = T·Δs;
* **slopes** (FATROP): the controls are the polynomial's end slopes (``tau_rate``, or
  ``tau_rate_start`` and ``tau_rate_end``), bounded by ±τ̇_max; τ at the interval's end and
  midpoint follow from the knot's torque (:meth:`~jumpopt.ocp.scheme.Scheme.from_slopes`), and
  the midpoint's torque limit is an inequality. Written on the values, each active rate limit is
  a strongly weighted inequality tying a knot's state (τ_k and the duration T) to the control;
  FATROP's Riccati recursion then needed inertia corrections larger than the reduced Hessian's
  eigenvalues (which shrink like the interval) and stopped converging from N = 400 and on
  Hermite–Simpson. Written on the slopes, the duration enters the transition τ_{k+1} = τ_k + h·s
  instead, and the Hessian's curvature along the slopes shrinks like h³: IPOPT's sparse
  factorization then needs more iterations and time from N ≈ 1000 (measured in
  docs/optimizer.md).

Both reach the same optimum (tested).

* :class:`StanceStage`: the foot flat on the plane (push-off, landing): q = (θ3, θ4, θ5); the fixed-
  base dynamics (inverse: H·q̈ + C·q̇ + G = τ, or forward: q̈ = H⁻¹(τ − C·q̇ − G)) at every
  collocation point; the ground constraints (N ≥ 0, |F_t| ≤ μN, the ZMP inside the sole with a
  margin, multiplied out as a·N ≤ M_toe ≤ b·N so that they stay defined as N → 0); the actuator's
  torque–speed envelope.
* :class:`FlightStage`: the free-floating chain, Q = (x0, y0, θ1, θ3, θ4, θ5), τ on the joints only;
  toe and heel above the plane by a clearance.

Block names are the stage's name and the block's (``pushoff.q``, ``flight.dQ``); arrays of a block
are rows × columns (a column per knot, interval or point).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..plane import height, normal_tangential
from ..problem import required_clearance
from ..robot import LegModel, sx_function
from .mesh import Mesh
from .scheme import Scheme

#: Scales (value/scale is what the solver sees) of the stance and flight blocks.
STANCE_SCALES = {"q": 1.0, "qd": 10.0, "qdd": 100.0, "tau": 1.0, "tau_rate": 10.0,
                 "duration": 0.1, "peak": 1.0}
FLIGHT_SCALES = {"q": 1.0, "qd": 5.0, "qdd": 100.0, "tau": 1.0, "tau_rate": 10.0, "duration": 0.1,
                 "peak": 1.0,
                 "takeoff_height": 0.1}
#: Smoothing of |τ·q̇| in the ``energy`` term [W].
ENERGY_SMOOTHING = 0.05

#: The ground constraints of every stance point, in rows of the point function's ``ground``
#: output, with their bounds: N ≥ 0; F_t − μN ≤ 0; −F_t − μN ≤ 0; M − a·N ≥ 0 (ZMP off the toe by
#: the margin); b·N − M ≥ 0 (ZMP off the heel by the margin).
GROUND_CONSTRAINTS = {"normal_force": (0.0, math.inf), "friction_up": (-math.inf, 0.0),
                      "friction_down": (-math.inf, 0.0), "zmp_toe": (0.0, math.inf),
                      "zmp_heel": (0.0, math.inf)}


@dataclass(frozen=True)
class Block:
    """A block of variables: ``rows`` entries per column, scaled by ``scale``."""

    name: str
    rows: int
    scale: float


@dataclass
class Group:
    """A constraint group of a stage: ``expr`` rows × columns, bounds, the global stage index of
    its first column, its characteristic size, and whether it is a transition."""

    expr: ca.MX
    low: float
    high: float
    first: int
    scale: float
    transition: bool = False


@dataclass
class StageSymbols:
    """A stage's symbolic blocks (physical units) and the same in solver units (``raw``)."""

    values: dict[str, ca.MX]
    raw: dict[str, ca.MX]


@dataclass
class Stage:
    """What every stage shares (see the module docstring); subclasses add the physics."""

    name: str
    model: LegModel
    mesh: Mesh
    scheme: Scheme
    inverse: bool = True
    peak: bool = False
    rate_bounds: bool = False        # the torque by its slopes, the rate limit as bounds (FATROP)
    offset: int = 0                  # global stage index of knot 0 (set by the transcription)
    groups: dict[str, Group] = field(default_factory=dict)
    coordinates = 3
    scales = STANCE_SCALES
    carried: tuple[str, ...] = ()   # extra state blocks copied unchanged along the stage

    # -- variables -------------------------------------------------------------------------------
    def state_blocks(self) -> list[Block]:
        n, s = self.coordinates, self.scales
        blocks = [Block("q", n, s["q"]), Block("qd", n, s["qd"]), Block("qdd", n, s["qdd"]),
                  Block("tau", 3, s["tau"]), Block("duration", 1, s["duration"])]
        blocks += [Block(name, 1, s[name]) for name in self.carried]   # one number each
        if self.peak:
            blocks.append(Block("peak", 3, s["peak"]))
        return blocks

    def control_blocks(self) -> list[Block]:
        n, s = self.coordinates, self.scales
        blocks = [Block("qdd_end", n, s["qdd"])]
        if self.scheme.has_midpoint:
            blocks.append(Block("qdd_mid", n, s["qdd"]))
        return blocks + [Block(name, 3, s["tau_rate"] if self.rate_bounds else s["tau"])
                         for name in self.torque_blocks]

    @property
    def torque_blocks(self) -> tuple[str, ...]:
        """The controls that give each interval's torque polynomial with its knot's torque: its
        values ``tau_end`` (and ``tau_mid``) [N·m], or with ``rate_bounds`` its end slopes
        ``tau_rate`` (or ``tau_rate_start``, ``tau_rate_end``) [N·m/s]."""
        if self.rate_bounds:
            return ("tau_rate_start", "tau_rate_end") if self.scheme.has_midpoint \
                else ("tau_rate",)
        return ("tau_end", "tau_mid") if self.scheme.has_midpoint else ("tau_end",)

    @property
    def knots(self) -> int:
        return self.mesh.knots

    @property
    def last(self) -> int:
        """Global stage index of the last knot."""
        return self.offset + self.knots - 1

    # -- interval polynomials ----------------------------------------------------------------------
    def steps(self, v: dict[str, ca.MX], rows: int) -> ca.MX:
        """Interval lengths h_k = T·Δs_k, repeated over ``rows`` (rows × (N−1))."""
        steps = ca.DM(self.mesh.steps).T
        return ca.repmat(v["duration"][:, :-1] * steps, rows, 1)

    def acceleration(self, v, h) -> tuple:
        values = (v["qdd"][:, :-1], v["qdd_mid"], v["qdd_end"]) if self.scheme.has_midpoint \
            else (v["qdd"][:, :-1], v["qdd_end"])
        return self.scheme.coefficients(values, h)

    def torque_values(self, v) -> tuple:
        if self.scheme.has_midpoint:
            return v["tau"][:, :-1], v["tau_mid"], v["tau_end"]
        return v["tau"][:, :-1], v["tau_end"]

    def _torque_points(self, v) -> None:
        """With ``rate_bounds``, add to ``v`` the torque at each interval's end (``tau_end``) and,
        for Hermite–Simpson, midpoint (``tau_mid``), 3 × (N−1), from the knot's torque and the end
        slopes."""
        if not self.rate_bounds:
            return
        h = self.steps(v, 3)
        values = self.scheme.from_slopes(v["tau"][:, :-1],
                                         tuple(v[name] for name in self.torque_blocks), h)
        v["tau_end"] = values[-1]
        if self.scheme.has_midpoint:
            v["tau_mid"] = values[1]

    def midpoint_motion(self, v):
        """(q, q̇) at the interval midpoints (Hermite–Simpson), rows × (N−1)."""
        h = self.steps(v, self.coordinates)
        q, qd, _ = self.scheme.integrate(v["q"][:, :-1], v["qd"][:, :-1], self.acceleration(v, h),
                                         h / 2)
        return q, qd

    # -- constraints ---------------------------------------------------------------------------------
    def add(self, name: str, expr, low: float, high: float, first: int, scale: float,
            transition: bool = False) -> None:
        self.groups[f"{self.name}.{name}"] = Group(expr, low, high, first, scale, transition)

    def build(self, symbols: StageSymbols, par: dict[str, ca.MX], p: ca.MX) -> None:
        """Register the stage's transitions and path constraints in :attr:`groups`."""
        self.groups = {}
        v, raw = symbols.values, symbols.raw
        self._torque_points(v)
        n = self.coordinates
        h = self.steps(v, n)
        q_next, qd_next, _ = self.scheme.integrate(v["q"][:, :-1], v["qd"][:, :-1],
                                                   self.acceleration(v, h), h)
        following = {"q": q_next, "qd": qd_next, "qdd": v["qdd_end"], "tau": v["tau_end"],
                     "duration": v["duration"][:, :-1]}
        following.update({name: v[name][:, :-1] for name in self.carried})
        if self.peak:
            following["peak"] = v["peak"][:, :-1]
        for name, value in following.items():
            self.add(f"transition_{name}", raw[name][:, 1:] - value / self.scales[name], 0.0, 0.0,
                     self.offset, 1.0, transition=True)
        if self.rate_bounds:
            self._midpoint_torque_limits(v, par)
        else:
            self._rate_constraints(v, par)
        self._path_constraints(v, par, p)
        if self.peak:
            slack = v["peak"]
            self.add("peak_up", v["tau"] - slack, -math.inf, 0.0, self.offset, 1.0)
            self.add("peak_down", -v["tau"] - slack, -math.inf, 0.0, self.offset, 1.0)
            if self.scheme.has_midpoint:
                self.add("peak_mid_up", v["tau_mid"] - slack[:, :-1], -math.inf, 0.0, self.offset,
                         1.0)
                self.add("peak_mid_down", -v["tau_mid"] - slack[:, :-1], -math.inf, 0.0,
                         self.offset, 1.0)

    def _rate_constraints(self, v, par) -> None:
        """|τ̇| ≤ τ̇_max over each interval, on the torque values: the torque polynomial's end
        slopes (its derivative is at most linear, so its extremes are at the ends), times h."""
        h = self.steps(v, 3)
        coefficients = self.scheme.coefficients(self.torque_values(v), h)
        rate = par["torque_rate_limit"] * h
        for label, s in (("start", 0), ("end", h)):
            if label == "end" and not self.scheme.has_midpoint:
                continue                         # a linear torque has one slope
            change = self.scheme.slope(coefficients, s) * h
            self.add(f"torque_rate_{label}_up", change - rate, -math.inf, 0.0, self.offset, 0.1)
            self.add(f"torque_rate_{label}_down", -change - rate, -math.inf, 0.0, self.offset, 0.1)

    def _midpoint_torque_limits(self, v, par) -> None:
        """|τ| ≤ τ_max at the Hermite–Simpson midpoints, with ``rate_bounds`` (the knots' torques
        are bounded variables; the midpoint's follows from a knot's torque and the slopes)."""
        if not self.scheme.has_midpoint:
            return
        limit = ca.repmat(par["torque_limit"], 1, self.knots - 1)
        self.add("torque_mid_up", v["tau_mid"] - limit, -math.inf, 0.0, self.offset, 1.0)
        self.add("torque_mid_down", -v["tau_mid"] - limit, -math.inf, 0.0, self.offset, 1.0)

    def _path_constraints(self, v, par, p) -> None:
        raise NotImplementedError

    # -- objective terms -----------------------------------------------------------------------------
    def effort(self, v) -> ca.MX:
        """∫ |τ|² dt over the stage (exact for the torque polynomial)."""
        h = self.steps(v, 3)
        return ca.sum1(ca.sum2(self.scheme.square_integral(self.torque_values(v), h)))

    def jerkiness(self, v) -> ca.MX:
        """∫ |q̈|² dt over the stage (every coordinate; exact for the acceleration polynomial)."""
        h = self.steps(v, self.coordinates)
        middle = (v["qdd_mid"],) if self.scheme.has_midpoint else ()
        values = (v["qdd"][:, :-1], *middle, v["qdd_end"])
        return ca.sum1(ca.sum2(self.scheme.square_integral(values, h)))

    def energy(self, v, powers: tuple) -> ca.MX:
        """∫ Σ_j |τ_j·q̇_j| dt (smoothed) from the power at the collocation points (1 × columns)."""
        h = self.steps(v, 1)
        return ca.sum2(self.scheme.quadrature(powers, h))

    def duration(self, v) -> ca.MX:
        return v["duration"][0, 0]

    # -- numeric: bounds, guesses, interpolants ----------------------------------------------------
    def guess(self, motion, duration: float, extra: dict[str, np.ndarray] | None = None
              ) -> dict[str, np.ndarray]:
        """Block values (physical units) sampling ``motion(t) -> (q, q̇, q̈, τ)`` (each (n, rows),
        stage-local time [s]) at the knots and collocation points of this stage's mesh."""
        t = self.mesh.times(duration)
        q, qd, qdd, tau = motion(t)
        values = {"q": q.T, "qd": qd.T, "qdd": qdd.T, "tau": tau.T,
                  "duration": np.full((1, self.knots), duration), "qdd_end": qdd[1:].T}
        torques = (tau[:-1].T, tau[1:].T)
        if self.scheme.has_midpoint:
            _, _, qdd_mid, tau_mid = motion((t[:-1] + t[1:]) / 2)
            values["qdd_mid"] = qdd_mid.T
            torques = (tau[:-1].T, tau_mid.T, tau[1:].T)
        if self.rate_bounds:
            controls = self.scheme.end_slopes(torques, np.diff(t)[None, :])
        else:
            controls = (torques[-1], *torques[1:-1])                  # tau_end[, tau_mid]
        values.update(zip(self.torque_blocks, controls, strict=True))
        for name, value in (extra or {}).items():
            values[name] = np.repeat(np.reshape(value, (-1, 1)), self.knots, axis=1)
        return values

    def interpolant(self, values: dict[str, np.ndarray]) -> StageInterpolant:
        """The stage's motion between its knots, from its unpacked block values."""
        duration = float(values["duration"][0, 0])
        middle = self.scheme.has_midpoint
        t = self.mesh.times(duration)
        tau_mid = values.get("tau_mid")
        if self.rate_bounds and middle:
            tau_mid = self.scheme.from_slopes(values["tau"][:, :-1],
                                              tuple(values[name] for name in self.torque_blocks),
                                              np.diff(t)[None, :])[1]
        return StageInterpolant(
            scheme=self.scheme.name, t=t, q=values["q"].T,
            qd=values["qd"].T, qdd=values["qdd"].T, tau=values["tau"].T,
            qdd_mid=values["qdd_mid"].T if middle else None,
            tau_mid=tau_mid.T if middle else None)


@dataclass(frozen=True)
class StageInterpolant:
    """A stage's solution between its knots: the scheme's acceleration and torque polynomials and
    their exact integrals (:mod:`jumpopt.ocp.scheme`).

    ``t`` (N,) knot times from the stage's start [s]; ``q``, ``qd``, ``qdd`` (N, n) the knots'
    coordinates, rates and accelerations; ``tau`` (N, 3) torques [N·m]; for Hermite–Simpson
    ``qdd_mid`` (N−1, n) and ``tau_mid`` (N−1, 3) at the interval midpoints.
    """

    scheme: str
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    qdd_mid: np.ndarray | None = None
    tau_mid: np.ndarray | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def locate(self, instants: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Interval index, local time and interval length of each instant (clipped to [0, T])."""
        instants = np.clip(np.asarray(instants, dtype=float), 0.0, self.duration)
        k = np.clip(np.searchsorted(self.t, instants, side="right") - 1, 0, len(self.t) - 2)
        h = self.t[k + 1] - self.t[k]
        return k, instants - self.t[k], h

    def __call__(self, instants: np.ndarray):
        """(q, q̇, q̈, τ) at ``instants`` (n,) [s], each (n, rows)."""
        scheme = Scheme(self.scheme)
        k, s, h = self.locate(instants)
        s, h = s[:, None], h[:, None]

        def values(knot, middle):
            if scheme.has_midpoint:
                return knot[k], middle[k], knot[k + 1]
            return knot[k], knot[k + 1]

        acceleration = scheme.coefficients(values(self.qdd, self.qdd_mid), h)
        q, qd, qdd = scheme.integrate(self.q[k], self.qd[k], acceleration, s)
        tau = scheme.polynomial(scheme.coefficients(values(self.tau, self.tau_mid), h), s)
        return q, qd, qdd, tau

    def motion(self, instants: np.ndarray):
        """(q, q̇, q̈) at ``instants``: the :data:`jumpopt.metrics.Motion` of this stage."""
        return self(instants)[:3]

    def to_data(self) -> dict:
        data = {"scheme": self.scheme, "t": self.t.tolist(), "q": self.q.tolist(),
                "qd": self.qd.tolist(), "qdd": self.qdd.tolist(), "tau": self.tau.tolist()}
        if self.qdd_mid is not None:
            data.update(qdd_mid=self.qdd_mid.tolist(), tau_mid=self.tau_mid.tolist())
        return data

    @classmethod
    def from_data(cls, data: dict) -> StageInterpolant:
        arrays = {name: np.asarray(data[name], dtype=float) for name in
                  ("t", "q", "qd", "qdd", "tau", "qdd_mid", "tau_mid") if name in data}
        return cls(scheme=str(data["scheme"]), **arrays)


def _ground_terms(model: LegModel, q, qd, qdd, phi, par):
    """(N, F_t − μN, −F_t − μN, M − a·N, b·N − M) at tilt ``phi``: the rows of
    :data:`GROUND_CONSTRAINTS` (see :func:`stance_point_function`), and N."""
    normal, tangential = model.ground_reaction(q, qd, qdd, phi)
    _, moment = model.ground_wrench(q, qd, qdd, phi)
    mu, margin = par["friction"], par["zmp_margin"]
    toe_offset = margin / ca.cos(phi)
    heel_offset = model.foot_length - margin / ca.cos(phi)
    return [normal, tangential - mu * normal, -tangential - mu * normal,
            moment - toe_offset * normal, heel_offset * normal - moment], normal


def _actuator_terms(tau, qd, par):
    """±τ ± (τ_stall/ω_0)·q̇ − τ_stall (≤ 0: inside the torque–speed envelope), 12 rows."""
    slope = par["stall_torque"] / par["no_load_speed"]
    return ca.vertcat(*[sign_tau * tau + sign_qd * slope * qd - par["stall_torque"]
                        for sign_tau in (1, -1) for sign_qd in (1, -1)])


def stance_point_function(model: LegModel, parameters, inverse: bool) -> ca.Function:
    """(q, q̇, q̈, τ, p) → dynamics residual (3), ground terms (5), actuator terms (12), smoothed
    |τ·q̇| (1) at one stance point.

    The residual is H·q̈ + C·q̇ + G − τ (inverse form) or q̈ − H⁻¹(τ − C·q̇ − G) (forward form).
    The ground terms are those of :data:`GROUND_CONSTRAINTS`: with σ = M_toe/N the centre of
    pressure's distance from the toe along the sole and m the horizontal margin,
    a = m/cos φ ≤ σ ≤ l_foot − m/cos φ = b, multiplied by N. The actuator terms are
    ±τ ± (τ_stall/ω_0)·q̇ − τ_stall ≤ 0 (the torque–speed envelope).
    """
    q, qd, qdd, tau = (ca.SX.sym(name, 3) for name in ("q", "qd", "qdd", "tau"))
    p = ca.SX.sym("p", parameters.size)
    par = parameters.symbolic(p)
    phi = par["tilt"]
    if inverse:
        residual = model.inverse_dynamics(q, qd, qdd, phi) - tau
    else:
        residual = qdd - model.forward_dynamics(q, qd, tau, phi)
    ground = ca.vertcat(*_ground_terms(model, q, qd, qdd, phi, par)[0])
    actuator = _actuator_terms(tau, qd, par)
    power = ca.sum1(ca.sqrt((tau * qd) ** 2 + ENERGY_SMOOTHING**2) - ENERGY_SMOOTHING)
    return sx_function("stance_point", [q, qd, qdd, tau, p], [residual, ground, actuator, power],
                       ["q", "qd", "qdd", "tau", "p"], ["residual", "ground", "actuator", "power"])


#: Smoothing of the load deficit (N_1 − N)₊ of a scenario's relaxed ground terms, as a fraction
#: of M·g.
LOAD_SMOOTHING = 1e-3
#: N_1, where a scenario's friction and ZMP rows start to relax, as a fraction of the load
#: threshold N_0 the verdict judges them above: below N_0 but above N_1 they are still exact, so
#: that a knot there holds them as the verdict does between the knots, where N crosses N_0.
LOAD_RELAXATION_START = 0.8


def scenario_point_function(model: LegModel, parameters, scenario: int) -> ca.Function:
    """(q, q̇, q̈, p) → torque terms (6), ground terms (5), actuator terms (12) of the same motion
    on a plane tilted by the ``scenario``-th entry of the ``tilt_scenarios`` parameter.

    The torque is the inverse dynamics τ_s = H·q̈ + C·q̇ + G(φ_s) (the motion is the plan's; only
    gravity's direction in the foot's frame changes); its terms are ±τ_s − τ_max ≤ 0. The ground
    terms are those of :data:`GROUND_CONSTRAINTS` at φ_s, the friction and ZMP rows relaxed while
    the load is well below the threshold N_0 = threshold·M·g the verdict judges them at: with
    N_1 = :data:`LOAD_RELAXATION_START`·N_0, r = d²/N_1, d = (N_1 − N_s)₊ (smoothed by
    :data:`LOAD_SMOOTHING`; r ≤ 0 above N_1, so there the rows are exact or, by a few µm of ZMP,
    stricter), |F_t| ≤ μ·(N_s + r) and a·N_s − l_foot·r ≤ M_s ≤ b·N_s + l_foot·r. The relaxation
    grows quadratically below N_1 and reaches μ·N_1 and l_foot·N_1 as N_s → 0. (At a
    tilt other than the take-off's the ground still carries ≈ M·g·|φ_s − φ| tangentially and a
    moment ≈ M·g·h·|φ_s − φ| (h the CoM's height) as the normal force vanishes, so the
    unrelaxed rows could not hold at the knots just before take-off.)
    """
    q, qd, qdd = (ca.SX.sym(name, 3) for name in ("q", "qd", "qdd"))
    p = ca.SX.sym("p", parameters.size)
    par = parameters.symbolic(p)
    phi = par["tilt_scenarios"][scenario]
    tau = model.inverse_dynamics(q, qd, qdd, phi)
    limit = par["torque_limit"]
    torque = ca.vertcat(tau - limit, -tau - limit)
    rows, normal = _ground_terms(model, q, qd, qdd, phi, par)
    weight = model.total_mass * model.gravity
    smoothing = LOAD_SMOOTHING * weight
    start = LOAD_RELAXATION_START * par["load_threshold"] * weight          # N_1 [N]
    deficit = start - normal
    short = (deficit + ca.sqrt(deficit**2 + smoothing**2)) / 2          # smoothed (·)₊ [N]
    relax = (short**2 - smoothing**2 / 4) / start                       # ≤ 0 above N_1 [N]
    mu = par["friction"]
    ground = ca.vertcat(rows[0], rows[1] - mu * relax, rows[2] - mu * relax,
                        rows[3] + model.foot_length * relax, rows[4] + model.foot_length * relax)
    return sx_function("scenario_point", [q, qd, qdd, p],
                       [torque, ground, _actuator_terms(tau, qd, par)],
                       ["q", "qd", "qdd", "p"], ["torque", "ground", "actuator"])


@dataclass
class StanceStage(Stage):
    """The foot flat on the plane (see the module docstring). ``ground_until_end``: whether the
    ground constraints hold at the last knot too (a landing's; a push-off's last knot is the
    take-off, where the ground force vanishes by the junction's constraints). ``scenarios``: how
    many tilt scenarios (the ``tilt_scenarios`` parameter) the same motion must also hold at
    (:func:`scenario_point_function`): their torque and actuator terms at every point, their
    ground terms where the stage's own hold."""

    actuated: bool = False
    ground_until_end: bool = True
    parameters: object = None
    scenarios: int = 0

    def _points(self, v, p):
        """The stance point function at the knots and (Hermite–Simpson) the midpoints."""
        point = stance_point_function(self.model, self.parameters, self.inverse)
        n = self.knots
        knots = point.map(n)(v["q"], v["qd"], v["qdd"], v["tau"], ca.repmat(p, 1, n))
        if not self.scheme.has_midpoint:
            return knots, None
        q_mid, qd_mid = self.midpoint_motion(v)
        middle = point.map(n - 1)(q_mid, qd_mid, v["qdd_mid"], v["tau_mid"],
                                  ca.repmat(p, 1, n - 1))
        return knots, middle

    def _path_constraints(self, v, par, p) -> None:
        weight = self.model.total_mass * self.model.gravity
        moment = weight * self.model.foot_length
        knots, middle = self._points(v, p)
        self._powers = (knots[3], middle[3] if middle is not None else None)
        grounded = self.knots if self.ground_until_end else self.knots - 1
        sets = [("", knots, grounded)] + ([("mid_", middle, self.knots - 1)] if middle else [])
        for prefix, out, columns in sets:
            self.add(f"{prefix}dynamics", out[0], 0.0, 0.0, self.offset, 1.0)
            for row, (name, (low, high)) in enumerate(GROUND_CONSTRAINTS.items()):
                scale = weight if row < 3 else moment
                self.add(f"{prefix}{name}", out[1][row, :columns], low, high, self.offset, scale)
            if self.actuated:
                self.add(f"{prefix}actuator", out[2], -math.inf, 0.0, self.offset, 1.0)
        for scenario in range(self.scenarios):
            self._scenario_constraints(v, p, scenario)

    def _scenario_constraints(self, v, p, scenario: int) -> None:
        """The torque, ground and actuator terms of tilt scenario ``scenario`` (see the class)."""
        weight = self.model.total_mass * self.model.gravity
        moment = weight * self.model.foot_length
        point = scenario_point_function(self.model, self.parameters, scenario)
        n = self.knots
        sets = [("", point.map(n)(v["q"], v["qd"], v["qdd"], ca.repmat(p, 1, n)),
                 self.knots if self.ground_until_end else self.knots - 1)]
        if self.scheme.has_midpoint:
            q_mid, qd_mid = self.midpoint_motion(v)
            sets.append(("mid_", point.map(n - 1)(q_mid, qd_mid, v["qdd_mid"],
                                                  ca.repmat(p, 1, n - 1)), n - 1))
        for prefix, out, columns in sets:
            name = f"{prefix}tilt{scenario}"
            self.add(f"{name}_torque", out[0], -math.inf, 0.0, self.offset, 1.0)
            for row, (label, (low, high)) in enumerate(GROUND_CONSTRAINTS.items()):
                scale = weight if row < 3 else moment
                self.add(f"{name}_{label}", out[1][row, :columns], low, high, self.offset, scale)
            if self.actuated:
                self.add(f"{name}_actuator", out[2], -math.inf, 0.0, self.offset, 1.0)

    def energy_term(self, v) -> ca.MX:
        knots, middle = self._powers
        values = (knots[:, :-1], middle, knots[:, 1:]) if middle is not None \
            else (knots[:, :-1], knots[:, 1:])
        return self.energy(v, values)


@dataclass
class FlightStage(Stage):
    """The free-floating chain (see the module docstring). Its first knot's dynamics are implied
    by the take-off (zero ground wrench: the fixed-base and free dynamics coincide), so they are
    not repeated there. It carries the take-off CoM height above the plane for the touchdown."""

    coordinates = 6
    scales = FLIGHT_SCALES
    carried: tuple[str, ...] = ("takeoff_height",)

    def _path_constraints(self, v, par, p) -> None:
        floating = self.model.floating
        n = self.knots
        phi = par["tilt"]
        forces = floating.inverse_dynamics.map(n)(v["q"], v["qd"], v["qdd"])
        actuation = ca.vertcat(ca.MX.zeros(3, n), v["tau"])
        self.add("dynamics", (forces - actuation)[:, 1:], 0.0, 0.0, self.offset + 1, 1.0)
        heights = floating.plane_heights.map(n)(v["q"], ca.repmat(phi, 1, n))
        fractions = np.asarray(self.mesh.fractions)
        if n > 2:
            # each knot's own copy of the duration, so the constraint stays stage-wise (FATROP)
            required = self._required_clearance(par, v["duration"][:, 1:n - 1], fractions[1:-1])
            self.add("clearance", heights[:, 1:n - 1] - required, 0.0, math.inf, self.offset + 1,
                     0.01)
        powers = [_smoothed_power(v["tau"], v["qd"][3:, :])]
        if self.scheme.has_midpoint:
            q_mid, qd_mid = self.midpoint_motion(v)
            forces_mid = floating.inverse_dynamics.map(n - 1)(q_mid, qd_mid, v["qdd_mid"])
            actuation_mid = ca.vertcat(ca.MX.zeros(3, n - 1), v["tau_mid"])
            self.add("mid_dynamics", forces_mid - actuation_mid, 0.0, 0.0, self.offset, 1.0)
            heights_mid = floating.plane_heights.map(n - 1)(q_mid, ca.repmat(phi, 1, n - 1))
            middles = (fractions[:-1] + fractions[1:]) / 2
            required = self._required_clearance(par, v["duration"][:, :-1], middles)
            self.add("mid_clearance", heights_mid - required, 0.0, math.inf, self.offset, 0.01)
            powers.append(_smoothed_power(v["tau_mid"], qd_mid[3:, :]))
        self._powers = powers

    @staticmethod
    def _required_clearance(par, duration, fractions):
        """The height toe and heel need at flight-time ``fractions`` (2 × len(fractions)), with
        ``duration`` the flight's duration as carried by the knot of each column (1 × len):
        :func:`jumpopt.problem.required_clearance` of ``flight.clearance``."""
        t = duration * ca.DM(fractions).T
        return ca.repmat(required_clearance(par["clearance"], t, duration), 2, 1)

    def energy_term(self, v) -> ca.MX:
        knots = self._powers[0]
        if self.scheme.has_midpoint:
            return self.energy(v, (knots[:, :-1], self._powers[1], knots[:, 1:]))
        return self.energy(v, (knots[:, :-1], knots[:, 1:]))


def _smoothed_power(tau, rates):
    return ca.sum1(ca.sqrt((tau * rates) ** 2 + ENERGY_SMOOTHING**2) - ENERGY_SMOOTHING)


def takeoff_height(model: LegModel, q, phi):
    """The CoM's height above the plane at the stance posture ``q`` [m]."""
    com = model.com(q, phi)
    return height(com[0], com[1], phi)


@functools.lru_cache(maxsize=8)
def _impact_function(model: LegModel) -> ca.Function:
    Q, dQ, phi = ca.SX.sym("Q", 6), ca.SX.sym("dQ", 6), ca.SX.sym("phi")
    mass = model.floating.mass_matrix(Q)
    joints = ca.solve(mass[3:, 3:], ca.mtimes(mass[3:, :], dQ))     # a symbolic 3×3 solve
    jump = ca.vertcat(ca.SX.zeros(3), joints) - dQ
    impulse = ca.mtimes(mass[:3, :], jump)
    normal, tangential = normal_tangential(impulse[0], impulse[1], phi)
    return sx_function("impact", [Q, dQ, phi], [joints, ca.vertcat(normal, tangential, impulse[2])],
                       ["Q", "dQ", "phi"], ["joints", "impulse"])


def impact(model: LegModel, Q, dQ, phi):
    """A plastic, flat touchdown of the flying chain (Q, dQ−) (6 each): the joints' rates after
    the impact (the foot stops; the joints' generalized momentum is continuous) and the impulse on
    the foot: (normal, tangential, moment about the toe) [N·s, N·s, N·m·s]."""
    return _impact_function(model)(Q, dQ, phi)
