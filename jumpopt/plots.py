"""Figures of one or more plans, overlaid: passive functions from results to matplotlib figures.

Every ``*_figure`` function takes a list of :class:`PlottedPlan` (from :func:`plotted_plans`) and
returns a :class:`matplotlib.figure.Figure`; nothing is shown and nothing global is set (figures are
made with the Agg canvas, not pyplot). :func:`write_figures` writes them all, as PNG and PDF, and
:func:`write_animation` an animated GIF (Pillow's writer, one palette); each file is written to a
temporary name and renamed, so an image is never half written. In a command's own process the
figures are drawn on processes forked from it, a few figures each (:func:`jumpopt.forking.run_jobs`;
the same files). matplotlib is imported only here, and only when a figure is made.

The curves are the plans' motion on the dense grid the metrics are judged on
(:func:`jumpopt.judge.dense_motion`); plans sampled in the paper's mode are drawn at their samples.
Axes: time in ms; positions in mm, horizontal y (from the toe) against height x, as docs/model.md.
"""

from __future__ import annotations

import functools
import io
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .errors import ProblemError
from .fileio import atomic_path
from .flight import FlightPath, flight_path
from .forking import run_jobs
from .judge import dense_motion, judge
from .metrics import DENSE_SAMPLES
from .plane import normal as plane_normal
from .plane import sole_angle
from .result import PlanResult
from .robot import JOINTS, LegModel, leg_model
from .trajectory import Trajectory

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: Figure files written by :func:`write_figures` (stems; each as .png and .pdf), and the GIF.
FIGURES = ("overview", "joint_angles", "joint_velocities", "joint_accelerations", "joint_torques",
           "zmp_momentum", "ground_reaction", "flight", "pushoff_strip")
ANIMATION = "jump.gif"
_STYLES = ("-", "--", "-.", ":")
_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
_JOINT_SYMBOLS = {"ankle": "θ3", "knee": "θ4", "hip": "θ5"}
_QUANTITIES = {   # trajectory field: (title, symbol prefix/suffix, unit)
    "q": ("Joint angles", "", "rad"),
    "qd": ("Joint velocities (paper Fig. 10)", "d/dt ", "rad/s"),
    "qdd": ("Joint accelerations (paper Fig. 11)", "d²/dt² ", "rad/s²"),
    "tau": ("Joint torques (paper Fig. 9)", "τ ", "N·m"),
}


@dataclass(frozen=True)
class PlottedPlan:
    """A plan ready to draw: its label, its judged result, its dense motion and its model."""

    label: str
    result: PlanResult
    motion: Trajectory
    model: LegModel
    color: str
    style: str

    @property
    def phi(self) -> float:
        return self.result.problem.tilt

    @property
    def weight(self) -> float:
        """Body weight M·g [N]."""
        return self.model.total_mass * self.model.gravity

    def line(self) -> dict[str, object]:
        return {"color": self.color, "linestyle": self.style, "label": self.label}


def plotted_plans(results: Mapping[str, PlanResult],
                  samples: int = DENSE_SAMPLES) -> list[PlottedPlan]:
    """Judge each result (by label) on the dense grid and keep its dense motion for drawing.

    A plan that cannot be judged between its samples (paper-mode samples of a planner without a
    continuous motion, :func:`jumpopt.judge.plan_motion`) is drawn at its push-off samples, as
    reported (its motion, as the dense one, is the push-off's)."""
    plans = []
    for k, (label, result) in enumerate(results.items()):
        try:
            motion = dense_motion(result, samples)
            judged = judge(result, samples, motion)
        except ProblemError:
            motion, judged = result.trajectory.select("pushoff"), result
        plans.append(PlottedPlan(label=label, result=judged, motion=motion,
                                 model=leg_model(result.problem.robot),
                                 color=_COLORS[k % len(_COLORS)], style=_STYLES[k % len(_STYLES)]))
    return plans


# --------------------------------------------------------------------------------------------
# Plumbing
# --------------------------------------------------------------------------------------------
def new_figure(width: float, height: float, layout: str | None = "constrained") -> Figure:
    """A figure on the Agg canvas, outside pyplot (no global state, never shown)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), layout=layout)
    FigureCanvasAgg(figure)
    return figure


def save_figure(figure: Figure, target: str | Path, dpi: int = 120) -> Path:
    """Write ``figure`` to ``target`` (format from its suffix) atomically; return the path."""
    target = Path(target)
    with atomic_path(target, suffix=target.suffix) as temporary:
        figure.savefig(temporary, dpi=dpi)
    return target


def save_formats(figure: Figure, stem: Path, formats: Sequence[str]) -> list[Path]:
    """Write ``figure`` to ``stem.<format>`` for each of ``formats``, each atomically, in one
    layout: the first file's (the constrained layout computed once, with that file's renderer,
    instead of again for each format: a PNG and a PDF in 16 % less time; the PDF's axes
    then sit where the PNG's do, within 1 % of the figure of where their own layout would put
    them)."""
    paths = []
    for k, suffix in enumerate(formats):
        paths.append(save_figure(figure, stem.with_name(f"{stem.name}.{suffix}")))
        if k == 0:
            figure.set_layout_engine("none")            # keep the positions just computed
    return paths


def _ms(t: np.ndarray) -> np.ndarray:
    return 1e3 * np.asarray(t)


def _limit_lines(axes: Axes, plan: PlottedPlan, quantity: str, k: int) -> None:
    """The robot's limit of joint ``k`` on ``quantity`` (q: the position interval; qd, tau: ±
    the bound) as dashed lines labelled "limit"."""
    limits = plan.result.problem.robot.links[k].limits
    values = {"q": limits.position, "qd": (-limits.velocity, limits.velocity),
              "tau": (-limits.torque, limits.torque)}.get(quantity)
    if values is None:
        return
    for n, value in enumerate(values):
        axes.axhline(value, color="0.35", linestyle=(0, (4, 3)), linewidth=0.9,
                     label="joint limit" if n == 0 else None)


def _takeoff_marks(axes: Axes, plans: Sequence[PlottedPlan]) -> None:
    for plan in plans:
        axes.axvline(_ms(plan.motion.t[-1]), color=plan.color, linewidth=0.6, linestyle=":")


# --------------------------------------------------------------------------------------------
# Time series
# --------------------------------------------------------------------------------------------
def joint_figure(plans: Sequence[PlottedPlan], quantity: str) -> Figure:
    """One panel per joint of ``quantity`` (``q``, ``qd``, ``qdd`` or ``tau``) against time."""
    title, prefix, unit = _QUANTITIES[quantity]
    figure = new_figure(11.0, 3.4)
    axes = figure.subplots(1, 3, sharex=True)
    for k, joint in enumerate(JOINTS):
        for plan in plans:
            axes[k].plot(_ms(plan.motion.t), getattr(plan.motion, quantity)[:, k], **plan.line())
        axes[k].set_title(f"{joint} ({_JOINT_SYMBOLS[joint]})")
        axes[k].set_xlabel("t [ms]")
        axes[k].set_ylabel(f"{prefix}{_JOINT_SYMBOLS[joint]} [{unit}]")
        axes[k].grid(alpha=0.3)
        _takeoff_marks(axes[k], plans)
        _limit_lines(axes[k], plans[0], quantity, k)
    axes[0].legend(fontsize=8)
    figure.suptitle(title + (" (dashed: the robot's joint limits)" if quantity != "qdd" else ""))
    return figure


def _zmp_panel(axes: Axes, plans: Sequence[PlottedPlan]) -> None:
    """ZMP against the sole's extent; the band of the optimizer's required margin hatched."""
    first = plans[0]
    heel, toe = (1e3 * v for v in first.model.support_interval(first.phi))
    band = 1e3 * first.result.problem.collocation.zmp_margin
    axes.axhspan(heel, toe, color="0.9", label="sole (eq. 25)")
    for low, high in ((heel, heel + band), (toe - band, toe)):
        axes.axhspan(low, high, facecolor="none", edgecolor="0.6", hatch="///", linewidth=0)
    axes.axhline(toe, color="0.4", linewidth=0.8)
    axes.axhline(heel, color="0.4", linewidth=0.8)
    low, high = heel - 40.0, toe + 40.0
    clipped_any = False
    for plan in plans:
        motion, metrics = plan.motion, plan.result.metrics
        threshold = metrics.zmp_force_threshold * plan.weight
        loaded = motion.grf_normal >= threshold
        shown = motion.grf_normal >= 0.02 * plan.weight
        zmp = np.where(shown, 1e3 * motion.zmp_y, np.nan)
        outside = shown & ((zmp > high) | (zmp < low))
        axes.plot(_ms(motion.t), np.clip(zmp, low, high), color=plan.color,
                  linestyle=plan.style,
                  label=f"{plan.label} (margin {1e3 * metrics.zmp_margin:+.1f} mm)")
        if outside.any():             # off the scale: clipped to its edge, marked where it leaves
            clipped_any = True
            first = np.flatnonzero(outside)[0]
            edge = high if zmp[first] > high else low
            axes.plot(_ms(motion.t[first]), edge, marker="^" if edge == high else "v",
                      color=plan.color, markersize=8, linestyle="none")
        if loaded.any():
            last = np.flatnonzero(loaded)[-1]
            axes.plot(_ms(motion.t[last]), np.clip(1e3 * motion.zmp_y[last], low, high),
                      marker="x", color=plan.color)
    axes.set_ylim(low - 5.0, high + 5.0)
    if clipped_any:
        axes.text(0.01, 0.98, "▲▼: off the scale from here on (clipped)", va="top",
                  transform=axes.transAxes, fontsize=7)
    axes.set_ylabel("y_ZMP [mm]")
    axes.set_title(f"ZMP (× : N falls to {plans[0].result.metrics.zmp_force_threshold:g}·M·g; "
                   f"hatched: {band:g} mm margin band)", fontsize=9)
    axes.grid(alpha=0.3)


def _momentum_panel(axes: Axes, plans: Sequence[PlottedPlan]) -> None:
    for plan in plans:
        axes.plot(_ms(plan.motion.t), plan.motion.momentum, **plan.line())
        axes.plot(_ms(plan.motion.t[-1]), plan.motion.momentum[-1], marker="o", color=plan.color)
    axes.axhline(0.0, color="0.5", linewidth=0.6)
    axes.set_ylabel("L about the CoM [kg·m²/s]")
    axes.grid(alpha=0.3)


def zmp_momentum_figure(plans: Sequence[PlottedPlan]) -> Figure:
    """The ZMP against the foot's extent with the margin band, and the momentum (paper Fig. 8)."""
    figure = new_figure(7.5, 6.5)
    top, bottom = figure.subplots(2, 1, sharex=True)
    _zmp_panel(top, plans)
    top.legend(fontsize=8, loc="lower left")
    _momentum_panel(bottom, plans)
    bottom.set_xlabel("t [ms]")
    bottom.set_title("Angular momentum about the CoM (● take-off)", fontsize=9)
    figure.suptitle("ZMP and angular momentum (paper Fig. 8)")
    return figure


def _normal_panel(axes: Axes, plans: Sequence[PlottedPlan]) -> None:
    for plan in plans:
        axes.plot(_ms(plan.motion.t), plan.motion.grf_normal / plan.weight, **plan.line())
    axes.axhline(plans[0].result.metrics.zmp_force_threshold, color="0.4", linewidth=0.8,
                 linestyle="--", label="margin threshold")
    axes.set_ylabel("N / (M·g)")
    axes.grid(alpha=0.3)


def ground_reaction_figure(plans: Sequence[PlottedPlan]) -> Figure:
    """Normal force, and the friction ratio |F_t|/N the plan needs against μ."""
    figure = new_figure(7.5, 6.0)
    top, bottom = figure.subplots(2, 1, sharex=True)
    _normal_panel(top, plans)
    top.legend(fontsize=8)
    top.set_title("Normal ground force (to the tilted plane)", fontsize=9)
    for plan in plans:
        motion = plan.motion
        loaded = motion.grf_normal >= plan.result.metrics.zmp_force_threshold * plan.weight
        ratio = np.where(loaded, np.abs(motion.grf_tangential) / np.where(loaded, motion.grf_normal, 1.0),
                         np.nan)
        bottom.plot(_ms(motion.t), ratio, **plan.line())
    problem = plans[0].result.problem
    bottom.axhline(problem.friction_coefficient, color="k", linewidth=1.0,
                   label=f"μ = {problem.friction_coefficient:g} (friction_coefficient)")
    bottom.axhline(abs(math.tan(problem.tilt)), color="0.4", linewidth=0.8, linestyle=":",
                   label=f"tan|φ| = {abs(math.tan(problem.tilt)):.4f} (paper eq. 16)")
    bottom.set_ylim(0.0, max(1.1 * problem.friction_coefficient, 0.05))
    bottom.set_ylabel("|F_t| / N")
    bottom.set_xlabel("t [ms]")
    bottom.set_title("Friction ratio needed (while N ≥ threshold)", fontsize=9)
    bottom.legend(fontsize=8)
    bottom.grid(alpha=0.3)
    figure.suptitle("Ground reaction")
    return figure


def overview_figure(plans: Sequence[PlottedPlan]) -> Figure:
    """The headline: joint torques (top row); ZMP, momentum and normal force (bottom row)."""
    figure = new_figure(13.0, 7.0)
    axes = figure.subplots(2, 3)
    for k, joint in enumerate(JOINTS):
        for plan in plans:
            peak = getattr(plan.result.metrics.max_abs_torque, joint)
            axes[0, k].plot(_ms(plan.motion.t), plan.motion.tau[:, k], color=plan.color,
                            linestyle=plan.style, label=f"{plan.label} (peak |τ| {peak:.3f})")
        _limit_lines(axes[0, k], plans[0], "tau", k)
        axes[0, k].set_title(f"torque, {joint} ({_JOINT_SYMBOLS[joint]}; dashed: limit)",
                             fontsize=10)
        axes[0, k].set_ylabel("τ [N·m]")
        axes[0, k].legend(fontsize=7)
        axes[0, k].grid(alpha=0.3)
    _zmp_panel(axes[1, 0], plans)
    axes[1, 0].legend(fontsize=7, loc="lower left")
    _momentum_panel(axes[1, 1], plans)
    axes[1, 1].set_title("angular momentum about the CoM", fontsize=10)
    _normal_panel(axes[1, 2], plans)
    axes[1, 2].set_title("normal ground force", fontsize=10)
    for ax in axes[1]:
        ax.set_xlabel("t [ms]")
    problem = plans[0].result.problem
    figure.suptitle(f"{problem.name or 'plan'}: φ = {math.degrees(problem.tilt):.3g}°, "
                    f"v_to = {problem.takeoff_velocity:g} m/s")
    return figure


# --------------------------------------------------------------------------------------------
# Geometry: flight, stick figures, animation
# --------------------------------------------------------------------------------------------
def plan_flight(plan: PlottedPlan, count: int = 9) -> FlightPath | None:
    """The paper's flight estimate of ``plan`` sampled at ``count`` instants (None: no flight),
    from its take-off: the last push-off sample (a plan that flies has samples after it)."""
    landing = plan.result.landing
    if landing is None:
        return None
    motion = plan.result.trajectory.select("pushoff")
    t = np.linspace(0.0, landing.flight_time, count)
    return flight_path(plan.model, plan.phi, motion.q[-1], motion.com_velocity[-1], landing, t)


def _ground(axes: Axes, phi: float, y_from: float, y_to: float, offset: float = 0.0,
            **style: object) -> None:
    """The inclined ground through the toe (x = y·tan φ) over [y_from, y_to] [m], drawn in mm and
    shifted by ``offset`` [m] along y."""
    y = np.array([y_from, y_to])
    axes.plot(1e3 * (y + offset), 1e3 * y * math.tan(phi),
              **({"color": "0.3", "linewidth": 1.5} | style))


def flight_figure(plans: Sequence[PlottedPlan], count: int = 9) -> Figure:
    """The foot in flight, with the joints held and with the eq. 39 correction (paper Fig. 7)."""
    columns = min(len(plans), 2)
    rows = math.ceil(len(plans) / columns)
    figure = new_figure(6.5 * columns, 2.9 * rows + 0.5)
    axes = figure.subplots(rows, columns, squeeze=False).ravel()
    for ax in axes[len(plans):]:
        ax.set_axis_off()
    for ax, plan in zip(axes, plans, strict=False):
        path = plan_flight(plan, count)
        if path is None:
            ax.text(0.5, 0.5, "no flight: the plan does not take off", ha="center",
                    transform=ax.transAxes)
            continue
        for which, color, style in (("held", "tab:red", "--"), ("corrected", "tab:blue", "-")):
            points = 1e3 * getattr(path, which)            # (n, 2, 7), see FlightPath
            for k in range(points.shape[0]):
                foot = points[k][:, [6, 0, 1, 2]]            # heel, toe, sole end, ankle
                ax.plot(foot[1, :2], foot[0, :2], color=color, linestyle=style, linewidth=1.2,
                        alpha=0.35 + 0.65 * k / max(points.shape[0] - 1, 1))
                ax.plot(foot[1, 2:], foot[0, 2:], color=color, linewidth=0.8, alpha=0.6)
            ax.plot(points[:, 1, 0], points[:, 0, 0], color=color, linestyle=style, linewidth=0.8,
                    label="sole and toe path, "
                    + ("joints held" if which == "held" else "eq. 39 correction"))
        ankle_path = 1e3 * path.held[:, :, 2]
        ax.plot(ankle_path[:, 1], ankle_path[:, 0], color="k", linewidth=0.8, label="ankle path")
        every = 1e3 * np.concatenate([path.held, path.corrected], axis=2)[:, :, [0, 2, 6, 7, 9, 13]]
        low, high = every[:, 1].min() - 25.0, every[:, 1].max() + 25.0
        _ground(ax, plan.phi, low / 1e3, high / 1e3, label="ground")
        bottom = min(every[:, 0].min(), low * math.tan(plan.phi), high * math.tan(plan.phi))
        ax.set_xlim(low, high)
        ax.set_ylim(bottom - 5.0, every[:, 0].max() + 12.0)
        landing, metrics = plan.result.landing, plan.result.metrics
        ax.set_title(f"{plan.label}: β = {math.degrees(landing.rotation):.2f}°, sole tilt "
                     f"{math.degrees(metrics.landing_attitude_error):.2f}° held, "
                     f"{math.degrees(metrics.landing_attitude_error_corrected):.3f}° corrected",
                     fontsize=8)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("y [mm]")
        ax.set_ylabel("x [mm]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="upper right")
    figure.suptitle("Foot trajectory in flight, without and with the ankle correction (paper Fig. 7)")
    return figure


def _draw_posture(ax: Axes, joints: np.ndarray, heel: np.ndarray, offset: float, color: str) -> None:
    """Links (toe → … → trunk tip) and the sole (toe → heel), shifted by ``offset`` in y [m]."""
    y, x = 1e3 * (joints[1] + offset), 1e3 * joints[0]
    ax.plot([1e3 * (heel[1] + offset), y[0]], [1e3 * heel[0], x[0]], color=color, linewidth=2.0)
    ax.plot(y, x, color=color, linewidth=1.6, marker="o", markersize=2.5)


def _strip_instants(duration: float, step: float, most: int) -> np.ndarray:
    """Instants of a strip: every ``step`` s (lengthened to a multiple of 5 ms so that there are at
    most ``most`` postures), and the take-off."""
    step = max(step, math.ceil(duration / (most - 1) / 0.005) * 0.005)
    instants = np.arange(0.0, duration, step)
    if duration - instants[-1] < 0.25 * step:
        instants = instants[:-1]
    return np.append(instants, duration)


def pushoff_strip_figure(plans: Sequence[PlottedPlan], step: float = 0.02, most: int = 13,
                         spacing: float = 0.16) -> Figure:
    """The push-off as stick figures every ``step`` s (at most ``most`` per plan), side by side
    ``spacing`` m apart, one row per plan, on the inclined ground; ● CoM, ▲ ZMP (hollow when
    outside the sole or N below the margin's threshold)."""
    rows = [_strip_instants(float(p.motion.t[-1]), step, most) for p in plans]
    extent = (max(len(r) for r in rows) - 1) * spacing + 0.2          # y range of a row [m]
    width = min(1.5 + 2.4 * extent / 0.62, 24.0)                      # a row is ~0.62 m tall
    figure = new_figure(width, 3.2 * len(plans))
    axes = figure.subplots(len(plans), 1, squeeze=False)[:, 0]
    for ax, plan, instants in zip(axes, plans, rows, strict=True):
        motion = plan.motion
        heel_y, toe_y = plan.model.support_interval(plan.phi)
        threshold = plan.result.metrics.zmp_force_threshold * plan.weight
        for k, instant in enumerate(instants):
            i = int(np.argmin(np.abs(motion.t - instant)))
            joints, heel = _posture(plan.model, motion.q[i], plan.phi)
            offset = k * spacing
            _ground(ax, plan.phi, heel_y - 0.02, toe_y + 0.03, offset)
            _draw_posture(ax, joints, heel, offset, plan.color)
            com = motion.com[i]
            ax.plot(1e3 * (com[1] + offset), 1e3 * com[0], "o", color="k", markersize=5)
            loaded = motion.grf_normal[i] >= threshold and np.isfinite(motion.zmp_y[i])
            if loaded:
                zmp = float(motion.zmp_y[i])
                inside = heel_y <= zmp <= toe_y
                zmp = min(max(zmp, heel_y - 0.02), toe_y + 0.03)
                ax.plot(1e3 * (zmp + offset), 1e3 * zmp * math.tan(plan.phi), "^", markersize=7,
                        color="tab:red", markerfacecolor="tab:red" if inside else "none")
            ax.text(1e3 * (offset - 0.05), 1e3 * (heel_y * math.tan(plan.phi)) - 30.0,
                    f"{1e3 * motion.t[i]:.0f} ms", fontsize=7, ha="center")
        shown = instants[1] - instants[0] if len(instants) > 1 else step
        ax.set_aspect("equal")
        ax.set_title(f"{plan.label}: push-off, every {1e3 * shown:g} ms (● CoM; ▲ ZMP while "
                     f"N ≥ threshold, hollow when outside the sole)", fontsize=9)
        ax.set_xlabel(f"y [mm] (postures shifted by {1e3 * spacing:g} mm)")
        ax.set_ylabel("x [mm]")
    figure.suptitle("Push-off on the inclined plane")
    return figure


def _jump_frames(plan: PlottedPlan, frame_step: float) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """(joints with heel (2, 7), CoM (2,), time [s]) per frame: a plan that flies (its trajectory
    has a flight phase) as planned, every phase; otherwise the push-off, then the paper's flight
    estimate with the ankle correction."""
    trajectory = plan.result.trajectory
    if trajectory.phase is not None and "flight" in trajectory.phase \
            and trajectory.foot is not None:
        return _planned_frames(plan, trajectory, frame_step)
    motion, model = plan.motion, plan.model
    frames = []
    for i in _frame_samples(motion.t, frame_step):
        joints, heel = _posture(model, motion.q[i], plan.phi)
        frames.append((np.column_stack([joints, heel]), motion.com[i], float(motion.t[i])))
    landing = plan.result.landing
    if landing is not None:
        count = max(int(math.ceil(landing.flight_time / frame_step)), 2) + 1
        path = plan_flight(plan, count)
        for k in range(1, count):
            frames.append((path.corrected[k], path.com[k], float(motion.t[-1] + path.t[k])))
    return frames


def _posture(model, q: np.ndarray, phi: float) -> tuple[np.ndarray, np.ndarray]:
    """The joint positions (2, 6) of the fixed-base leg at angles ``q`` (3,) on tilt ``phi`` and
    its heel (2,): the sole's length from the toe, along the sole."""
    joints = np.asarray(model.joint_positions(q, phi))
    sole = joints[:, 1] - joints[:, 0]
    return joints, joints[:, 0] + sole * model.foot_length / np.linalg.norm(sole)


def _planned_frames(plan: PlottedPlan, trajectory: Trajectory,
                    frame_step: float) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The frames of :func:`_jump_frames` from a flying plan's own samples: the foot where the
    trajectory puts it (``foot``), the sample nearest each frame's instant."""
    floating = plan.model.floating
    frames = []
    for i in _frame_samples(trajectory.t, frame_step):
        Q = np.concatenate([trajectory.foot[i], trajectory.q[i]])
        heel = np.asarray(floating.sole(Q))[:, 1]
        frames.append((np.column_stack([np.asarray(floating.joint_positions(Q)), heel]),
                       trajectory.com[i], float(trajectory.t[i])))
    return frames


def _frame_samples(t: np.ndarray, frame_step: float) -> list[int]:
    """The index of the sample of ``t`` [s] nearest each frame's instant: every ``frame_step``
    from 0, and the last sample."""
    return [int(np.argmin(np.abs(t - instant)))
            for instant in np.append(np.arange(0.0, t[-1], frame_step), t[-1])]


def write_animation(plans: Sequence[PlottedPlan], target: str | Path, frame_step: float = 0.008,
                    fps: int = 20, dpi: int = 100) -> Path:
    """An animated GIF of the whole jump, one panel per plan (a plan that flies as planned: push-off,
    flight and landing; one that stops at take-off, its push-off and then the paper's flight
    estimate with the ankle correction), written atomically: the frames of
    :func:`animation_frames` on one palette (:func:`paletted`), then Pillow's GIF writer.

    Each frame advances the plan by ``frame_step`` [s] and the GIF shows ``fps`` frames a second,
    so it plays 1/(frame_step·fps) times slower than the jump (6.25× by default); the figure says so.
    """
    frames = paletted(animation_frames(plans, frame_step, fps, dpi))
    target = Path(target)
    with atomic_path(target, suffix=".gif") as temporary:
        frames[0].save(temporary, format="GIF", save_all=True, append_images=frames[1:],
                       duration=int(1000 / fps), loop=0)
    return target


#: Every how many frames one joins the sample from which a GIF's palette is cut (:func:`paletted`).
PALETTE_SAMPLE_STEP = 16


def paletted(frames: list, colours: int = 256) -> list:
    """RGB frames (Pillow images of one size) on one palette of ``colours`` colours: Pillow's
    median cut of every :data:`PALETTE_SAMPLE_STEP`-th frame, stacked, and each pixel of every
    frame given its nearest palette colour (Euclidean in RGB), exactly. Pillow's GIF writer would
    cut a palette per frame, about 0.09 s for a frame of the comparison's jump (of 1320 × 420
    pixels, about 1,300 colours), and its own remapping to a given palette rounds the colours
    first (by up to 3 levels on average). Frames with transparency are returned as they are (the
    writer converts them itself)."""
    from PIL import Image

    if not frames or any(frame.mode != "RGB" for frame in frames):
        return frames
    width, height = frames[0].size
    sample = frames[::PALETTE_SAMPLE_STEP]
    stacked = Image.new("RGB", (width, height * len(sample)))
    for k, frame in enumerate(sample):
        stacked.paste(frame, (0, height * k))
    palette = stacked.quantize(colours).getpalette()
    entries = np.array(palette, dtype=np.int64).reshape(-1, 3)
    packed = [_packed_rgb(np.asarray(frame)) for frame in frames]
    present = np.zeros(1 << 24, dtype=bool)
    for codes in packed:
        present[codes] = True
    used = np.flatnonzero(present)
    rgb = np.stack([used >> 16, (used >> 8) & 255, used & 255], axis=1)
    nearest = np.empty(used.size, dtype=np.uint8)
    for start in range(0, used.size, 4096):          # (colours × palette entries) per block
        block = rgb[start:start + 4096]
        distances = ((block[:, None, :] - entries[None, :, :]) ** 2).sum(axis=2)
        nearest[start:start + 4096] = np.argmin(distances, axis=1)
    lookup = np.zeros(1 << 24, dtype=np.uint8)
    lookup[used] = nearest
    out = []
    for codes in packed:
        image = Image.fromarray(lookup[codes], "P")
        image.putpalette(palette)
        out.append(image)
    return out


def _packed_rgb(pixels: np.ndarray) -> np.ndarray:
    """(h, w, 3) uint8 RGB -> (h, w) uint32 codes 0xRRGGBB."""
    return ((pixels[..., 0].astype(np.uint32) << 16) | (pixels[..., 1].astype(np.uint32) << 8)
            | pixels[..., 2])


def animation_frames(plans: Sequence[PlottedPlan], frame_step: float = 0.008, fps: int = 20,
                     dpi: int = 100, blit: bool = True) -> list:
    """The GIF's frames (Pillow images, RGB where opaque, as matplotlib's Pillow writer keeps them;
    :func:`write_animation` puts them on one palette).

    The figure is drawn once without what moves (the scale bar and its label lie under the leg,
    with the ground); each frame then restores that background and draws only the stick figure
    and the clock, in the order a full draw takes them, so a frame has the pixels of a full
    redraw (``blit=False``: every frame drawn whole, as the Pillow writer does; tested equal) at
    about a quarter of the cost.
    """
    from PIL import Image

    frames = [_jump_frames(plan, frame_step) for plan in plans]
    figure = new_figure(3.2 * len(plans) + 0.4, 4.2, layout=None)   # a fixed layout: fast frames
    figure.set_dpi(dpi)
    axes = figure.subplots(1, len(plans), squeeze=False)[0]
    figure.subplots_adjust(left=0.08, right=0.98, bottom=0.12, top=0.92, wspace=0.3)
    artists, moving = [], []
    for ax, plan, plan_frames in zip(axes, plans, frames, strict=True):
        points = np.concatenate([f[0] for f in plan_frames], axis=1)
        low, high = points[1].min() - 0.03, points[1].max() + 0.03
        _ground(ax, plan.phi, low, high)
        (links,) = ax.plot([], [], color=plan.color, linewidth=2.0, marker="o", markersize=3)
        (sole,) = ax.plot([], [], color=plan.color, linewidth=2.5)
        (com,) = ax.plot([], [], "o", color="k", markersize=5)
        clock = ax.text(0.5, -0.02, "", transform=ax.transAxes, ha="center", va="top",
                        fontsize=11)                    # below the ground, clear of the bar
        ax.set_xlim(1e3 * low, 1e3 * high)
        ax.set_ylim(1e3 * (min(points[0].min(), low * math.tan(plan.phi)) - 0.02),
                    1e3 * (points[0].max() + 0.03))
        ax.set_aspect("equal")
        ax.set_title(plan.label, fontsize=12)
        ax.set_axis_off()                                # no ticks to redraw in every frame
        top = ax.get_ylim()[1]
        (bar,) = ax.plot([1e3 * high - 60.0, 1e3 * high - 10.0], [top - 40.0] * 2, color="k",
                         linewidth=2.0)
        label = ax.text(1e3 * high - 35.0, top - 35.0, "50 mm", ha="center", fontsize=10)
        for still in (bar, label):               # under the leg: drawn once, with the background
            still.set_zorder(1.5)
        artists.append((links, sole, com, clock))
        # what a full draw of the axes takes from the stick figure on: by z-order, then as added
        moving.append((ax, sorted([links, sole, com, clock],
                                  key=lambda artist: artist.get_zorder())))
    slowdown = 1.0 / (frame_step * fps)
    figure.text(0.5, 0.02, f"slow motion: {slowdown:.3g}× slower than the jump "
                f"({1e3 * frame_step:g} ms of the plan per frame, {fps} frames/s)", ha="center",
                fontsize=10)
    canvas = figure.canvas
    if blit:
        for _, items in moving:
            for artist in items:
                artist.set_animated(True)
        canvas.draw()
        background = canvas.copy_from_bbox(figure.bbox)
    size = canvas.get_width_height()
    images = []
    for k in range(max(len(f) for f in frames)):
        for (links, sole, com, clock), plan_frames in zip(artists, frames, strict=True):
            points, centre, time = plan_frames[min(k, len(plan_frames) - 1)]
            links.set_data(1e3 * points[1, :6], 1e3 * points[0, :6])
            sole.set_data(1e3 * points[1, [6, 0]], 1e3 * points[0, [6, 0]])
            com.set_data([1e3 * centre[1]], [1e3 * centre[0]])
            clock.set_text(f"t = {1e3 * time:5.1f} ms")
        if blit:
            canvas.restore_region(background)
            for ax, items in moving:
                for artist in items:
                    ax.draw_artist(artist)
            pixels = bytes(canvas.buffer_rgba())
        else:
            buffer = io.BytesIO()
            figure.savefig(buffer, format="rgba", dpi=dpi)
            pixels = buffer.getvalue()
        image = Image.frombuffer("RGBA", size, pixels, "raw", "RGBA", 0, 1)
        images.append(image if image.getextrema()[3][0] < 255 else image.convert("RGB"))
    return images


def whole_jump_figure(plans: Sequence[PlottedPlan]) -> Figure | None:
    """For plans with a flight phase: the sole's attitude against the plane, toe and heel heights
    above it, and the CoM height, over push-off, flight (and landing); None when no plan flies."""
    flying = [p for p in plans if p.result.trajectory.phase is not None
              and "flight" in p.result.trajectory.phase]
    if not flying:
        return None
    figure = new_figure(13.0, 3.6)
    attitude, heights, com = figure.subplots(1, 3)
    for plan in flying:
        tr = plan.result.trajectory
        t, foot = _ms(tr.t), tr.foot
        normal = plane_normal(plan.phi)
        heel = foot[:, :2] + plan.model.foot_length * np.column_stack(
            [np.cos(foot[:, 2]), np.sin(foot[:, 2])])
        attitude.plot(t, np.degrees(foot[:, 2] - sole_angle(plan.phi)), **plan.line())
        heights.plot(t, 1e3 * (foot[:, :2] @ normal), **plan.line())
        heights.plot(t, 1e3 * (heel @ normal), color=plan.color, linestyle=":", linewidth=1.0)
        com.plot(t, 1e3 * (tr.com @ normal), **plan.line())
        touchdown = plan.result.phases["flight"]["touchdown"]
        attitude.annotate(f"{math.degrees(touchdown['attitude_error']):+.2f}°",
                          (t[np.flatnonzero(np.array(tr.phase) == "flight")[-1]], 0.0),
                          color=plan.color, fontsize=8)
    attitude.set(title="sole against the plane (touchdown marked)", xlabel="t [ms]",
                 ylabel="attitude [deg], toe down > 0")
    heights.set(title="toe (solid) and heel (dotted) above the plane", xlabel="t [ms]",
                ylabel="height [mm]")
    com.set(title="CoM above the plane", xlabel="t [ms]", ylabel="height [mm]")
    for axes in (attitude, heights, com):
        axes.grid(alpha=0.3)
    attitude.legend(fontsize=8)
    figure.suptitle("The whole jump: push-off, flight and landing")
    return figure


def write_figures(results: Mapping[str, PlanResult], folder: str | Path,
                  formats: Sequence[str] = ("png", "pdf"), animation: bool = True,
                  samples: int = DENSE_SAMPLES) -> list[Path]:
    """Write every figure of :data:`FIGURES` (each in ``formats``), the whole jump's and the GIF to
    ``folder``, on processes forked from this one where that is safe
    (:func:`jumpopt.forking.run_jobs`); return the paths in that order."""
    written = [path for paths in run_jobs(figure_jobs(results, folder, formats, animation, samples))
               for path in paths]
    order = {stem: k for k, stem in enumerate((*FIGURES, "whole_jump", Path(ANIMATION).stem))}
    return sorted(written, key=lambda path: order[path.stem])


def figure_jobs(results: Mapping[str, PlanResult], folder: str | Path,
                formats: Sequence[str] = ("png", "pdf"), animation: bool = True,
                samples: int = DENSE_SAMPLES) -> list[Callable[[], list[Path]]]:
    """The writes of :func:`write_figures`, each a job returning the paths it wrote (the GIF, one
    figure in every format, the whole jump's figure when there is one), for
    :func:`jumpopt.forking.run_jobs`: independent of one another, each file written atomically.
    The GIF, the longest by far (6 s of a comparison's 13 s of these figures), comes first, so
    that it is not the one left running alone at the end. The plans' dense motions are computed
    here, once, for all of them."""
    folder = Path(folder)
    plans = plotted_plans(results, samples)
    makers = {
        "overview": overview_figure,
        "joint_angles": lambda p: joint_figure(p, "q"),
        "joint_velocities": lambda p: joint_figure(p, "qd"),
        "joint_accelerations": lambda p: joint_figure(p, "qdd"),
        "joint_torques": lambda p: joint_figure(p, "tau"),
        "zmp_momentum": zmp_momentum_figure,
        "ground_reaction": ground_reaction_figure,
        "flight": flight_figure,
        "pushoff_strip": pushoff_strip_figure,
        "whole_jump": whole_jump_figure,
    }

    def figure_files(stem: str) -> list[Path]:
        figure = makers[stem](plans)
        if figure is None:                     # the whole jump's figure of plans without one
            return []
        return save_formats(figure, folder / stem, formats)

    jobs: list[Callable[[], list[Path]]] = []
    if animation:
        jobs.append(lambda: [write_animation(plans, folder / ANIMATION)])
    return jobs + [functools.partial(figure_files, stem) for stem in (*FIGURES, "whole_jump")]
