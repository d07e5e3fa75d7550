"""The one metric code: every plan, from every planner, is judged here.

:func:`evaluate_samples` turns sampled joint motion (q, q̇, q̈ at times t) into the full trajectory
table through the symbolic model (torques by inverse dynamics, CoM, ZMP, momentum, ground
reaction); :func:`summarize` turns a trajectory table into the push-off and landing metrics. Both
planners call these two functions and nothing else, so their numbers compare fairly.

:func:`evaluate_dense` evaluates a plan's continuous motion on a dense grid, refined where the
normal force crosses the margin's threshold, so that what happens between a planner's samples or
an optimizer's knots is seen. The comparison harness judges every plan this way
(:mod:`jumpopt.judge` supplies each plan's continuous motion).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields

import numpy as np

from .errors import PostureError
from .flight import Landing, landing_attitude_errors, paper_landing_estimate
from .plane import sole_angle
from .problem import MetricSettings
from .robot import JOINTS, LegModel
from .trajectory import Trajectory

#: The paper's stability margin is read at the last of its 30 samples before take-off (docs/model.md).
PAPER_MARGIN_FRACTION = 1.0 - 1.0 / 29.0
#: Uniform instants of the dense grid on which :func:`evaluate_dense` judges a plan (0.1 ms apart
#: for the paper's 0.21 s push-off); the plan's own samples are added to them.
DENSE_SAMPLES = 2001


@dataclass(frozen=True)
class JointValues:
    """One number per joint (ankle θ3, knee θ4, hip θ5)."""

    ankle: float
    knee: float
    hip: float

    @classmethod
    def from_array(cls, values: np.ndarray) -> JointValues:
        return cls(*(float(v) for v in values))

    def to_array(self) -> np.ndarray:
        return np.array([self.ankle, self.knee, self.hip])

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class Metrics:
    """Push-off metrics of a plan, all SI.

    * ``takeoff_time`` [s]; ``takeoff_velocity`` CoM velocity at take-off {x (vertical), y} [m/s];
    * ``momentum_takeoff``: angular momentum about the CoM at take-off [kg·m²/s] (Table II);
    * ``zmp_margin`` [m]: the smallest horizontal distance from the ZMP to the nearer edge of the
      support interval (eq. 25) over the samples whose normal force is at least
      ``zmp_force_threshold``·M·g; negative when the ZMP leaves the sole;
    * ``zmp_margin_paper`` [m]: the ZMP's distance from the toe at t = t_to·(1 − 1/29), the value
      the paper's Table II prints (docs/model.md);
    * ``peak_torque`` / ``peak_velocity`` / ``peak_acceleration``: per joint, the signed extremum on
      the side of the printed sign of Tables III–IV: the side of the signal's time average (the
      paper's θ̈4 max is the accelerating peak, not the take-off dip);
    * ``max_abs_torque`` / ``max_abs_velocity`` [N·m, rad/s]: per joint, max |·| over the push-off;
      ``max_abs_torque_sum`` [N·m] = Σ_j max|τ_j| (what the optimizer's ``peak_torque`` term
      minimizes);
    * ``friction_ratio_max``: max |F_t|/N over the same samples as the margin (the friction
      coefficient the plan needs);
    * ``min_normal_force`` [N]: the smallest normal force over the push-off before take-off;
    * ``zmp_exit_time`` [s]: the first instant the ZMP leaves the sole before take-off (linear
      interpolation between samples; NaN if it never does), and ``zmp_exit_normal_ratio`` the
      normal force then, as a fraction of M·g;
    * ``rms_torque`` [N·m]: per joint, √(∫τ² dt / t_to) (trapezoidal rule over the samples);
    * ``work`` [J]: per joint, the net mechanical work ∫τ·q̇ dt; ``positive_work`` [J]: per joint,
      ∫max(τ·q̇, 0) dt (what a motor that cannot recover energy spends); ``positive_work_total``
      their sum over the joints;
    * landing, from the paper's flight estimate of the take-off sample (:mod:`jumpopt.flight`,
      eqs. 26–39): ``flight_rotation`` β = ω·t_flight [rad] (eq. 28); ``landing_attitude_error``
      [rad], the sole's angle to the ground at touchdown with the joints held at their take-off
      angles (= β in the paper's rigid-body estimate; > 0: the toe lands first);
      ``landing_attitude_error_corrected`` [rad], the same with the ankle correction of eq. 39
      applied in flight, i.e. what the paper's neglect of the foot's reaction leaves (first order,
      :func:`jumpopt.flight.landing_attitude_errors`); ``landing_stable``: the CoG's projection
      lies inside the landed foot; ``landing_margin`` [m], its distance to the nearer edge
      (negative outside). NaN (and not stable) when the plan does not take off upwards.
    """

    takeoff_time: float
    takeoff_velocity: dict[str, float]
    momentum_takeoff: float
    zmp_margin: float
    zmp_margin_paper: float
    peak_torque: JointValues
    peak_velocity: JointValues
    peak_acceleration: JointValues
    max_abs_torque: JointValues
    max_abs_velocity: JointValues
    max_abs_torque_sum: float
    friction_ratio_max: float
    min_normal_force: float
    zmp_force_threshold: float
    zmp_exit_time: float
    zmp_exit_normal_ratio: float
    rms_torque: JointValues
    work: JointValues
    positive_work: JointValues
    positive_work_total: float
    flight_rotation: float
    landing_attitude_error: float
    landing_attitude_error_corrected: float
    landing_stable: bool
    landing_margin: float

    def to_dict(self) -> dict[str, object]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> Metrics:
        values = {}
        for item in fields(cls):
            value = data[item.name]
            values[item.name] = JointValues(**value) if item.type == "JointValues" else value
        return cls(**values)


def evaluate_samples(model: LegModel, phi: float, t: np.ndarray, q: np.ndarray, qd: np.ndarray,
                     qdd: np.ndarray, tau: np.ndarray | None = None) -> Trajectory:
    """The trajectory table of sampled joint motion on a plane tilted by ``phi``.

    ``t`` (n,) [s]; ``q``, ``qd``, ``qdd`` (n, 3) [rad, rad/s, rad/s²]. ``tau`` (n, 3) [N·m] is
    the plan's own torque when it has one; by default the torque is the inverse dynamics
    τ = H·q̈ + C·q̇ + G of the sampled motion (eq. 7).
    """
    values = model.evaluate(q, qd, qdd, phi)
    return Trajectory(
        t=np.asarray(t, dtype=float), q=np.asarray(q, dtype=float),
        qd=np.asarray(qd, dtype=float), qdd=np.asarray(qdd, dtype=float),
        tau=values["tau"] if tau is None else np.asarray(tau, dtype=float),
        com=values["com"], com_velocity=values["com_velocity"], zmp_y=values["zmp_y"],
        momentum=values["momentum"], grf_normal=values["grf_normal"],
        grf_tangential=values["grf_tangential"],
    )


def signed_peak(values: np.ndarray) -> np.ndarray:
    """Per column of ``values`` (n, k): the extremum on the side of the column's mean."""
    values = np.atleast_2d(values)
    upper, lower = values.max(axis=0), values.min(axis=0)
    return np.where(values.mean(axis=0) >= 0.0, upper, lower)


def support_margin(zmp_y: np.ndarray, heel_y: float, toe_y: float = 0.0) -> np.ndarray:
    """Horizontal distance of each ZMP sample to the nearer edge of [heel_y, toe_y] (<0 outside)."""
    return np.minimum(toe_y - zmp_y, zmp_y - heel_y)


def zmp_exit(trajectory: Trajectory, heel_y: float, toe_y: float,
             weight: float) -> tuple[float, float]:
    """First instant before take-off at which the ZMP leaves [heel_y, toe_y], and N/(M·g) then."""
    margin = support_margin(trajectory.zmp_y[:-1], heel_y, toe_y)
    outside = np.flatnonzero(margin < 0.0)
    if outside.size == 0:
        return math.nan, math.nan
    k = int(outside[0])
    if k == 0:
        return float(trajectory.t[0]), float(trajectory.grf_normal[0] / weight)
    share = margin[k - 1] / (margin[k - 1] - margin[k])
    time = trajectory.t[k - 1] + share * (trajectory.t[k] - trajectory.t[k - 1])
    normal = trajectory.grf_normal[k - 1] + share * (trajectory.grf_normal[k]
                                                     - trajectory.grf_normal[k - 1])
    return float(time), float(normal / weight)


def paper_margin(trajectory: Trajectory, probe: Trajectory | None = None) -> float:
    """The ZMP's distance from the toe at t_to·(1 − 1/29), as Table II prints it (docs/model.md).

    ``probe`` is the trajectory evaluated at exactly that instant, when the planner can give it;
    otherwise the ZMP is interpolated between the samples that bracket it (exact when a sample
    falls on it, as with the paper's 30 samples).
    """
    if probe is not None:
        return float(-probe.zmp_y[0])
    instant = float(trajectory.t[-1]) * PAPER_MARGIN_FRACTION
    before = trajectory.t < float(trajectory.t[-1])
    return float(-np.interp(instant, trajectory.t[before], trajectory.zmp_y[before]))


def integrate(values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """∫ values dt over the samples by the trapezoidal rule; ``values`` (n,) or (n, k), ``t`` (n,)."""
    values = np.asarray(values, dtype=float)
    steps = np.diff(t).reshape((-1,) + (1,) * (values.ndim - 1))
    return np.sum(0.5 * (values[1:] + values[:-1]) * steps, axis=0)


def takeoff_landing(model: LegModel, phi: float, trajectory: Trajectory) -> Landing | None:
    """The paper's landing estimate from the take-off (last) sample; None if there is no flight."""
    try:
        return paper_landing_estimate(model, phi, trajectory.q[-1], trajectory.qd[-1],
                                      trajectory.com_velocity[-1])
    except PostureError:      # the CoM does not leave the ground upwards, or never lands
        return None


def summarize(model: LegModel, phi: float, trajectory: Trajectory, settings: MetricSettings,
              probe: Trajectory | None = None, landing: Landing | None = None,
              crossings: Trajectory | None = None) -> Metrics:
    """The push-off and landing metrics of ``trajectory`` (its last sample is the take-off instant).

    ``probe``: the plan evaluated at t_to·(1 − 1/29) for the paper-style margin (optional).
    ``landing``: the paper's landing estimate of the take-off sample; computed here when not given.
    ``crossings``: the plan evaluated where its normal force crosses the threshold
    (:func:`threshold_crossings`); the ZMP margin and the friction ratio include them, since the
    ZMP runs away steeply as the force falls and its extreme lies at the crossing itself.
    """
    if landing is None:
        landing = takeoff_landing(model, phi, trajectory)
    weight = model.total_mass * model.gravity
    loaded = trajectory.grf_normal >= settings.zmp_force_threshold * weight
    zmp, normal, tangential = (trajectory.zmp_y[loaded], trajectory.grf_normal[loaded],
                               trajectory.grf_tangential[loaded])
    if crossings is not None:
        zmp = np.concatenate([zmp, crossings.zmp_y])
        normal = np.concatenate([normal, crossings.grf_normal])
        tangential = np.concatenate([tangential, crossings.grf_tangential])
    heel_y, toe_y = model.support_interval(phi)
    margin = support_margin(zmp, heel_y, toe_y)
    friction = np.abs(tangential) / normal
    exit_time, exit_ratio = zmp_exit(trajectory, heel_y, toe_y, weight)
    return Metrics(
        takeoff_time=float(trajectory.t[-1]),
        takeoff_velocity={"x": float(trajectory.com_velocity[-1, 0]),
                          "y": float(trajectory.com_velocity[-1, 1])},
        momentum_takeoff=float(trajectory.momentum[-1]),
        zmp_margin=float(margin.min()) if margin.size else math.nan,
        zmp_margin_paper=paper_margin(trajectory, probe),
        peak_torque=JointValues.from_array(signed_peak(trajectory.tau)),
        peak_velocity=JointValues.from_array(signed_peak(trajectory.qd)),
        peak_acceleration=JointValues.from_array(signed_peak(trajectory.qdd)),
        max_abs_torque=JointValues.from_array(np.abs(trajectory.tau).max(axis=0)),
        max_abs_velocity=JointValues.from_array(np.abs(trajectory.qd).max(axis=0)),
        max_abs_torque_sum=float(np.abs(trajectory.tau).max(axis=0).sum()),
        friction_ratio_max=float(friction.max()) if friction.size else math.nan,
        min_normal_force=float(trajectory.grf_normal[:-1].min()),
        zmp_force_threshold=settings.zmp_force_threshold,
        zmp_exit_time=exit_time,
        zmp_exit_normal_ratio=exit_ratio,
        **_effort(trajectory),
        **_landing_metrics(model, phi, trajectory, landing),
    )


def _effort(trajectory: Trajectory) -> dict[str, object]:
    """RMS torque, net and positive mechanical work per joint (trapezoidal rule)."""
    t = trajectory.t
    duration = float(t[-1] - t[0])
    power = trajectory.tau * trajectory.qd                       # (n, 3) [W]
    positive = integrate(np.maximum(power, 0.0), t)
    return {
        "rms_torque": JointValues.from_array(np.sqrt(integrate(trajectory.tau**2, t) / duration)),
        "work": JointValues.from_array(integrate(power, t)),
        "positive_work": JointValues.from_array(positive),
        "positive_work_total": float(positive.sum()),
    }


def _landing_metrics(model: LegModel, phi: float, trajectory: Trajectory,
                     landing: Landing | None) -> dict[str, object]:
    if landing is None:
        return {"flight_rotation": math.nan, "landing_attitude_error": math.nan,
                "landing_attitude_error_corrected": math.nan, "landing_stable": False,
                "landing_margin": math.nan}
    held, corrected = landing_attitude_errors(model, phi, trajectory.q[-1], landing)
    return {"flight_rotation": landing.rotation, "landing_attitude_error": held,
            "landing_attitude_error_corrected": corrected, "landing_stable": landing.stable,
            "landing_margin": landing.stability_margin}


# --------------------------------------------------------------------------------------------
# Judging a plan on a dense grid
# --------------------------------------------------------------------------------------------
#: A plan's continuous motion: times (m,) [s] → (q, q̇, q̈), each (m, 3).
Motion = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def _cubic_hermite(t: np.ndarray, values: np.ndarray, slopes: np.ndarray, k: np.ndarray,
                   s: np.ndarray, h: np.ndarray) -> np.ndarray:
    """The cubic through values[k], values[k+1] with slopes[k], slopes[k+1], at s ∈ [0, 1]."""
    s, h = s[:, None], h[:, None]
    h00, h10 = (1 + 2 * s) * (1 - s) ** 2, s * (1 - s) ** 2
    h01, h11 = s**2 * (3 - 2 * s), s**2 * (s - 1)
    return (h00 * values[k] + h10 * h * slopes[k] + h01 * values[k + 1]
            + h11 * h * slopes[k + 1])


def interpolate_samples(t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                        instants: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sampled motion between its samples, each quantity interpolated as a value of its own.

    ``t`` (n,) increasing [s]; ``q``, ``qd``, ``qdd`` (n, 3); ``instants`` (m,) within
    [t[0], t[-1]]. q is the cubic Hermite interpolant with slopes q̇, q̇ the one with slopes q̈, q̈
    linear; at a sample every value is the sample's. Nothing is differentiated, so samples whose
    rates are not exactly the derivatives of their angles (a collocation solution's are not, to
    the order of its scheme) are not amplified into spurious accelerations.
    """
    t, instants = np.asarray(t, dtype=float), np.asarray(instants, dtype=float)
    if instants.min() < t[0] or instants.max() > t[-1]:
        raise ValueError("interpolation instants must lie within the sampled interval")
    k = np.clip(np.searchsorted(t, instants, side="right") - 1, 0, len(t) - 2)
    h = t[k + 1] - t[k]
    s = (instants - t[k]) / h
    angles = _cubic_hermite(t, q, qd, k, s, h)
    rates = _cubic_hermite(t, qd, qdd, k, s, h)
    accelerations = qdd[k] + (qdd[k + 1] - qdd[k]) * s[:, None]
    nearest = np.clip(np.searchsorted(t, instants), 0, len(t) - 1)
    hit = t[nearest] == instants
    for array, sampled in ((angles, q), (rates, qd), (accelerations, qdd)):
        array[hit] = sampled[nearest[hit]]
    return angles, rates, accelerations


def sampled_motion(trajectory: Trajectory) -> Motion:
    """The :data:`Motion` of a trajectory table between its samples (:func:`interpolate_samples`)."""
    def motion(instants: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return interpolate_samples(trajectory.t, trajectory.q, trajectory.qd, trajectory.qdd,
                                   instants)

    return motion


def dense_instants(t: np.ndarray, samples: int = DENSE_SAMPLES) -> np.ndarray:
    """The dense grid of a plan sampled at ``t`` (n,), increasing: every sample of ``t``, plus
    ``samples`` uniform instants over [t[0], t[-1]] and the paper's margin instant t_to·(1 − 1/29),
    leaving out those closer than 1e-9·(t[-1] − t[0]) to a sample."""
    t = np.asarray(t, dtype=float)
    extra = np.append(np.linspace(t[0], t[-1], samples), float(t[-1]) * PAPER_MARGIN_FRACTION)
    extra = extra[(extra > t[0]) & (extra < t[-1])]
    upper = np.clip(np.searchsorted(t, extra), 1, len(t) - 1)
    nearest = np.minimum(np.abs(extra - t[upper - 1]), np.abs(t[upper] - extra))
    return sorted_union(t, extra[nearest > 1e-9 * float(t[-1] - t[0])])


def sorted_union(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The sorted distinct values of ``a`` and ``b`` (as :func:`numpy.union1d`, which imports
    ``numpy.ma`` on its first call: 50 ms of a process that plans once)."""
    values = np.sort(np.concatenate([np.ravel(a), np.ravel(b)]))
    if values.size == 0:
        return values
    return values[np.concatenate(([True], values[1:] != values[:-1]))]


def evaluate_dense(model: LegModel, phi: float, motion: Motion, instants: np.ndarray,
                   settings: MetricSettings) -> Trajectory:
    """A plan's continuous ``motion`` evaluated at ``instants`` (increasing, the last one the
    take-off) and at every instant where the normal force crosses ``settings.zmp_force_threshold``·M·g.

    Torques are the inverse dynamics of the motion (eq. 7). The crossings are found by bisection on
    the motion, keeping the loaded side: the ZMP margin and the friction ratio are extrema over the
    samples with N above the threshold, and the ZMP runs away steeply as the force falls, so they
    are read at the boundary itself, not at whichever sample happens to lie nearest to it.
    """
    dense = evaluate_samples(model, phi, instants, *motion(instants))
    crossings = _force_crossings(model, phi, motion, dense,
                                 settings.zmp_force_threshold * model.total_mass * model.gravity)
    known = np.clip(np.searchsorted(instants, crossings), 0, len(instants) - 1)
    crossings = crossings[instants[known] != crossings]        # a bracket end already sampled
    if crossings.size == 0:
        return dense
    return _merged(dense, evaluate_samples(model, phi, crossings, *motion(crossings)))


def _merged(first: Trajectory, second: Trajectory) -> Trajectory:
    """The samples of two trajectories without phases or foot (distinct instants), in time order."""
    order = np.argsort(np.concatenate([first.t, second.t]), kind="stable")
    return Trajectory(**{name: np.concatenate([getattr(first, name), getattr(second, name)])[order]
                         for name in ("t", "q", "qd", "qdd", "tau", "com", "com_velocity",
                                      "zmp_y", "momentum", "grf_normal", "grf_tangential")})


def threshold_crossings(model: LegModel, phi: float, motion: Motion, trajectory: Trajectory,
                        settings: MetricSettings) -> Trajectory | None:
    """The plan's continuous ``motion`` evaluated where the normal force of ``trajectory``'s samples
    crosses ``settings.zmp_force_threshold``·M·g (loaded side, by bisection); None if it never does."""
    force = settings.zmp_force_threshold * model.total_mass * model.gravity
    instants = _force_crossings(model, phi, motion, trajectory, force)
    if instants.size == 0:
        return None
    return evaluate_samples(model, phi, instants, *motion(instants))


def _force_crossings(model: LegModel, phi: float, motion: Motion, dense: Trajectory,
                     force: float, iterations: int = 60) -> np.ndarray:
    """Instants where the motion's normal force crosses ``force`` [N]: for each dense interval
    whose ends lie on both sides, a bracketing root search (Illinois regula falsi: the bracket
    shrinks to 1e-12 of the interval in a few steps on the smooth N(t)), returning the bracket's
    end on the side N ≥ ``force``.

    A trial never lies closer to a bracket end than the tolerance (Brent's minimal step): a secant
    step that lands next to the root rounds onto the end itself, and bisecting from there took 24
    evaluations on an optimized push-off where the minimal step takes 5."""
    loaded = dense.grf_normal >= force
    change = np.flatnonzero(loaded[1:] != loaded[:-1])
    if change.size == 0:
        return np.empty(0)
    inside = np.where(loaded[change], dense.t[change], dense.t[change + 1])
    outside = np.where(loaded[change], dense.t[change + 1], dense.t[change])
    f_in = np.where(loaded[change], dense.grf_normal[change], dense.grf_normal[change + 1]) - force
    f_out = np.where(loaded[change], dense.grf_normal[change + 1],
                     dense.grf_normal[change]) - force
    tolerance = np.maximum(1e-12 * np.abs(outside - inside), 4.0 * np.spacing(np.abs(outside)))
    side = np.zeros(change.size)           # which end stayed twice in a row (Illinois halving)
    for _ in range(iterations):
        if np.all(np.abs(outside - inside) <= tolerance):
            break
        low, high = np.minimum(inside, outside), np.maximum(inside, outside)
        trial = outside - f_out * (outside - inside) / (f_out - f_in)
        trial = np.where(np.isfinite(trial) & (low <= trial) & (trial <= high), trial,
                         0.5 * (inside + outside))
        step = np.minimum(tolerance, 0.25 * (high - low))      # strictly inside, by > 1 ulp
        trial = np.minimum(np.maximum(trial, low + step), high - step)
        value = evaluate_samples(model, phi, trial, *motion(trial)).grf_normal - force
        above = value >= 0.0
        f_out = np.where(above & (side > 0), 0.5 * f_out, f_out)
        f_in = np.where(~above & (side < 0), 0.5 * f_in, f_in)
        side = np.where(above, 1.0, -1.0)
        inside, f_in = np.where(above, trial, inside), np.where(above, value, f_in)
        outside, f_out = np.where(above, outside, trial), np.where(above, f_out, value)
    return inside


def evaluate_flight_samples(model: LegModel, t: np.ndarray, Q: np.ndarray, dQ: np.ndarray,
                            ddQ: np.ndarray, tau: np.ndarray | None = None) -> Trajectory:
    """The trajectory table of a free flight: ``Q``, ``dQ``, ``ddQ`` (n, 6) of the floating chain.

    ``tau`` (n, 3) [N·m] is the plan's own torque when it has one; by default the torques are the
    joint rows of the floating-base inverse dynamics of the motion. The ZMP is undefined (NaN)
    and the ground reaction zero; ``foot`` holds the toe's position and the sole's angle.
    """
    floating = model.floating
    count = len(t)
    Q, dQ, ddQ = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (Q, dQ, ddQ))
    values = floating.evaluate(Q, dQ, ddQ)
    forces = values["forces"]
    return Trajectory(
        t=np.asarray(t, dtype=float), q=Q[:, 3:], qd=dQ[:, 3:], qdd=ddQ[:, 3:],
        tau=forces[:, 3:] if tau is None else np.asarray(tau, dtype=float),
        com=values["com"], com_velocity=values["com_velocity"],
        zmp_y=np.full(count, math.nan),
        momentum=values["momentum"],
        grf_normal=np.zeros(count), grf_tangential=np.zeros(count), foot=Q[:, :3].copy())


def on_landed_foot(trajectory: Trajectory, toe: np.ndarray, phi: float) -> Trajectory:
    """A fixed-base trajectory computed relative to a landed toe, moved into S0 of the take-off
    foot (the dynamics do not depend on where along the plane the foot stands)."""
    count = len(trajectory)
    return Trajectory(
        t=trajectory.t, q=trajectory.q, qd=trajectory.qd, qdd=trajectory.qdd, tau=trajectory.tau,
        com=trajectory.com + toe[None, :], com_velocity=trajectory.com_velocity,
        zmp_y=trajectory.zmp_y + toe[1], momentum=trajectory.momentum,
        grf_normal=trajectory.grf_normal, grf_tangential=trajectory.grf_tangential,
        foot=np.tile([toe[0], toe[1], sole_angle(phi)], (count, 1)))


def touchdown_summary(model: LegModel, phi: float, Q: np.ndarray, dQ: np.ndarray,
                      landing_height: float = 0.0) -> dict[str, float | bool | str]:
    """The foot at touchdown: attitude error against the plane [rad] (positive: toe lower), toe
    position and heights above the landing plane [m], the CoG's horizontal position relative to the
    landed foot and its margin to the nearer edge [m], the angular momentum [kg·m²/s]."""
    floating = model.floating
    heights = np.asarray(floating.plane_heights(Q, phi)).ravel() - landing_height
    sole = np.asarray(floating.sole(Q))
    cog_y = float(np.asarray(floating.com(Q))[1, 0])
    toe_y, heel_y = float(sole[1, 0]), float(sole[1, 1])
    margin = min(max(toe_y, heel_y) - cog_y, cog_y - min(toe_y, heel_y))
    return {
        "attitude_error": float(Q[2] - sole_angle(phi)),
        "toe_x": float(sole[0, 0]), "toe_y": toe_y, "heel_y": heel_y,
        "toe_height": float(heights[0]), "heel_height": float(heights[1]),
        "first_contact": "both" if abs(heights[0] - heights[1]) <= 1e-9 else
        ("toe" if heights[0] < heights[1] else "heel"),
        "cog_y": cog_y, "cog_from_toe": cog_y - toe_y, "cog_margin": margin,
        "cog_inside": bool(margin >= 0.0),
        "momentum": float(floating.momentum(Q, dQ)),
    }


def flight_summary(trajectory: Trajectory) -> dict[str, float]:
    """Duration, apex of the CoM, rotation of the foot, and how well momentum is conserved."""
    momentum = trajectory.momentum
    return {
        "duration": float(trajectory.t[-1] - trajectory.t[0]),
        "apex_height": float(trajectory.com[:, 0].max()),
        "foot_rotation": float(trajectory.foot[-1, 2] - trajectory.foot[0, 2]),
        "momentum_drift": float(np.abs(momentum - momentum[0]).max()),
    }


def landing_summary(model: LegModel, phi: float, trajectory: Trajectory,
                    settings: MetricSettings) -> dict[str, object]:
    """Peak torques, ZMP margin and friction ratio over a landing on a foot at the plane's tilt."""
    weight = model.total_mass * model.gravity
    loaded = trajectory.grf_normal >= settings.zmp_force_threshold * weight
    toe_y = float(trajectory.foot[0, 1])
    heel_y, _ = model.support_interval(phi)
    margin = support_margin(trajectory.zmp_y[loaded] - toe_y, heel_y, 0.0)
    friction = np.abs(trajectory.grf_tangential[loaded]) / trajectory.grf_normal[loaded]
    return {
        "duration": float(trajectory.t[-1] - trajectory.t[0]),
        "peak_torque": JointValues.from_array(signed_peak(trajectory.tau)).to_dict(),
        "max_abs_torque": JointValues.from_array(np.abs(trajectory.tau).max(axis=0)).to_dict(),
        "zmp_margin": float(margin.min()) if margin.size else math.nan,
        "friction_ratio_max": float(friction.max()) if friction.size else math.nan,
        "min_normal_force": float(trajectory.grf_normal.min()),
    }


__all__ = ["DENSE_SAMPLES", "JOINTS", "JointValues", "Metrics", "Motion", "dense_instants",
           "evaluate_dense", "evaluate_flight_samples", "evaluate_samples", "flight_summary",
           "integrate", "interpolate_samples", "landing_summary", "on_landed_foot", "paper_margin",
           "sampled_motion", "signed_peak", "summarize", "support_margin", "takeoff_landing",
           "threshold_crossings", "touchdown_summary", "zmp_exit"]
