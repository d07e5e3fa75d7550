"""The simulation figure: planned against simulated motion of one run.

Passive: :func:`simulation_figure` returns a matplotlib Figure (Agg canvas, no ``pyplot`` state,
nothing shown); :meth:`jumpopt.sim.report.SimulationReport.write` saves it. matplotlib is imported
here, lazily.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..result import PlanResult
from ..robot import JOINTS
from .measures import Check, SimulationMeasures, SimulationTrace

_COLORS = ("tab:blue", "tab:orange", "tab:green")


def simulation_figure(result: PlanResult, trace: SimulationTrace, m: SimulationMeasures,
                      checks: Sequence[Check], friction: float):
    """Four panels over time (t = 0 at the start of the push-off): CoM height, joint angles,
    ground reaction normal and tangential to the plane, and the centre of pressure against the
    sole's extent. Dashed: the plan (and its ballistic CoM after take-off); solid: MuJoCo."""
    from matplotlib.figure import Figure

    plan, problem = result.trajectory, result.problem
    figure = Figure(figsize=(9.0, 9.5), layout="constrained")
    axes = figure.subplots(4, 1, sharex=True)
    shown = trace.t >= -0.02
    t = trace.t[shown]

    height = axes[0]
    height.plot(plan.t, plan.com[:, 0], "k--", label="plan")
    if plan.phase is None:      # a push-off plan: its ballistic flight after take-off
        g = problem.robot.gravity
        flight = np.linspace(0.0, max(float(t[-1]) - plan.t[-1], 0.0), 100)
        height.plot(plan.t[-1] + flight, plan.com[-1, 0] + plan.com_velocity[-1, 0] * flight
                    - 0.5 * g * flight**2, "k:", label="plan, ballistic after take-off")
    height.plot(t, trace.com[shown, 0], "tab:red", label="MuJoCo")
    height.set_ylabel("CoM height x [m]")

    angles = axes[1]
    for k, joint in enumerate(JOINTS):
        angles.plot(plan.t, plan.q[:, k], "--", color=_COLORS[k])
        angles.plot(t, trace.q[shown, k], color=_COLORS[k], label=joint)
    angles.set_ylabel("joint angle [rad]")

    force = axes[2]
    force.plot(plan.t, plan.grf_normal, "k--", label="plan N")
    force.plot(plan.t, plan.grf_tangential, "--", color="tab:gray", label="plan F_t")
    force.plot(t, trace.grf_normal[shown], "tab:red", label="MuJoCo N")
    force.plot(t, trace.grf_tangential[shown], "tab:purple", label="MuJoCo F_t")
    force.set_ylabel("ground reaction [N]")
    zoom = force.inset_axes([0.72, 0.3, 0.27, 0.62])
    window = (m.takeoff_time_plan - 0.006, m.takeoff_time_plan + 0.003)
    near, planned = (t >= window[0]) & (t <= window[1]), (plan.t >= window[0])
    zoom.plot(plan.t[planned], plan.grf_normal[planned], "k--")
    zoom.plot(t[near], trace.grf_normal[shown][near], "tab:red")
    if np.isfinite(m.zmp_exit_time_plan):
        zoom.axvline(m.zmp_exit_time_plan, color="tab:gray", lw=0.8, ls="-.")
    zoom.set_xlim(*window)
    zoom.set_title("N near take-off (dash-dot: the plan's\nZMP leaves the sole)", fontsize=6)
    zoom.tick_params(labelsize=6)

    pressure = axes[3]
    heel = -problem.robot.foot.length * abs(np.cos(problem.tilt))
    pressure.axhspan(heel, 0.0, color="0.92", label="sole")
    pressure.plot(plan.t[:-1], plan.zmp_y[:-1], "k--", label="plan ZMP")
    pressure.plot(t, trace.cop_y[shown], "tab:red", label="MuJoCo CoP")
    pressure.set_ylim(heel - 0.03, 0.03)
    pressure.set_ylabel("ZMP / CoP y [m]")
    pressure.set_xlabel("time since the start of the push-off [s]")

    for axis in axes:
        axis.axvline(m.takeoff_time_plan, color="k", lw=0.8, ls="--")
        if m.takeoff_time is not None:
            axis.axvline(m.takeoff_time, color="tab:red", lw=0.8)
        if m.touchdown_time is not None:
            axis.axvline(m.touchdown_time, color="tab:red", lw=0.8, ls=":")
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7, loc="best")
    failed = [c.name for c in checks if not c.passed]
    verdict = "fails: " + ", ".join(failed) if failed else "all checks pass"
    figure.suptitle(f"{problem.name or 'plan'} ({result.method}), φ = {problem.tilt:.4g} rad, "
                    f"μ = {friction:g}: {verdict}\nvertical lines: take-off planned (black "
                    "dashed), simulated (red), touchdown (red dotted)", fontsize=9)
    return figure
