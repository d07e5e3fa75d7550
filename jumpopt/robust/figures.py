"""The campaign's figures: success against each perturbation's size, and the distributions of
take-off speed and landing attitude. Passive: each function returns a matplotlib Figure (Agg, no
``pyplot`` state); :func:`jumpopt.robust.campaign.run_robustness` saves them."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .draw import perturbation_size
from .spec import PERTURBATIONS
from .summary import wilson_interval

SUCCESS_FIGURE = "success_vs_perturbation.png"
DISTRIBUTION_FIGURE = "distributions.png"
#: How each perturbation's size is shown: (axis label, factor from SI).
_AXES = {"tilt_error": ("tilt error [deg]", 180 / math.pi), "friction": ("friction μ", 1.0),
         "mass": ("largest |mass error| [%]", 100.0),
         "com_offset": ("largest |CoM offset| [% of the link]", 100.0),
         "delay": ("actuator delay [ms]", 1e3), "torque_noise": ("torque noise σ [N·m]", 1.0),
         "posture_error": ("largest |posture error| [deg]", 180 / math.pi)}


def _size(record: dict[str, Any], name: str) -> float:
    return perturbation_size(record["perturbation"], name)


def success_figure(records: list[dict[str, Any]], title: str, bins: int = 6):
    """One panel per perturbation that varies across the runs: the success rate in ``bins``
    equal-count bins of its size, with 95 % Wilson intervals."""
    from matplotlib.figure import Figure

    passed = np.array([r["passed"] for r in records])
    varying = [name for name in PERTURBATIONS
               if np.ptp([_size(r, name) for r in records]) > 0.0]
    figure = Figure(figsize=(10.0, 2.6 * math.ceil(max(len(varying), 1) / 3) + 0.6),
                    layout="constrained")
    axes = figure.subplots(math.ceil(max(len(varying), 1) / 3), 3, squeeze=False).ravel()
    for axis, name in zip(axes, varying, strict=False):
        label, factor = _AXES[name]
        size = np.array([_size(r, name) for r in records]) * factor
        edges = np.unique(np.quantile(size, np.linspace(0.0, 1.0, bins + 1)))
        which = np.clip(np.searchsorted(edges, size, side="right") - 1, 0, edges.size - 2)
        for b in range(edges.size - 1):
            inside = which == b
            if not inside.any():
                continue
            low, high = wilson_interval(int(passed[inside].sum()), int(inside.sum()))
            rate = passed[inside].mean()
            middle = 0.5 * (edges[b] + edges[b + 1])
            axis.errorbar(middle, rate, yerr=[[rate - low], [high - rate]], fmt="o", color="tab:blue",
                          capsize=3)
            axis.hlines(rate, edges[b], edges[b + 1], color="tab:blue", lw=0.8)
        axis.set_xlabel(label, fontsize=8)
        axis.set_ylim(-0.05, 1.05)
        axis.set_ylabel("success rate", fontsize=8)
        axis.grid(alpha=0.3)
    for axis in axes[len(varying):]:
        axis.set_visible(False)
    low, high = wilson_interval(int(passed.sum()), passed.size)
    figure.suptitle(f"{title}: {passed.sum()} of {passed.size} runs pass "
                    f"({100 * passed.mean():.0f} %, 95 % interval {100 * low:.0f}–{100 * high:.0f} %)"
                    f"; bins of equal counts", fontsize=9)
    return figure


def distribution_figure(records: list[dict[str, Any]], nominal: dict[str, Any], title: str):
    """Histograms of the take-off speed |v_CoM| and the landing attitude (foot pitch at
    touchdown), runs that pass and runs that fail apart; dashed: the nominal run."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(10.0, 3.4), layout="constrained")
    axes = figure.subplots(1, 2)
    for axis, key, label, factor in ((axes[0], "takeoff_speed", "take-off speed |v_CoM| [m/s]", 1.0),
                                     (axes[1], "touchdown_pitch", "landing attitude: foot pitch at "
                                      "touchdown [deg]", 180 / math.pi)):
        values = {state: [r[key] * factor for r in records
                          if r["passed"] is state and r[key] is not None] for state in (True, False)}
        both = values[True] + values[False]
        if both:
            edges = np.histogram_bin_edges(both, bins=20)
            axis.hist([values[True], values[False]], bins=edges, stacked=True,
                      color=["tab:green", "tab:red"], label=["pass", "fail"])
        if nominal.get(key) is not None:
            axis.axvline(nominal[key] * factor, color="k", ls="--", lw=1, label="nominal run")
        axis.set_xlabel(label, fontsize=8)
        axis.set_ylabel("runs", fontsize=8)
        axis.legend(fontsize=7)
        axis.grid(alpha=0.3)
    figure.suptitle(title, fontsize=9)
    return figure
