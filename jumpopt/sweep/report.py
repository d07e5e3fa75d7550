"""Figures and a short report of a sweep: passive functions of a :class:`SweepResult`.

Figures (matplotlib, imported when called; built on :class:`matplotlib.figure.Figure` with the Agg
canvas, never shown), each against the sweep's first axis (angles in degrees), one line per
variant (per variant and combination of the other axes' values when there are several axes):

* ``peak_torque``: the signed peak torque of each joint (Table III's quantity);
* ``margin_momentum``: the ZMP margin (while N ≥ the threshold), the paper-style margin, and the
  angular momentum about the CoM at take-off;
* ``feasibility`` (two axes in a full grid only): per variant, a heat map of the largest fraction
  of a joint's torque limit the plan uses, the contour where it reaches the limit, crosses where
  the planner failed and circles where a plan within the torque limits exceeds another limit.

Points that failed are left out of the curves (gaps), so a curve never shows a failed solve.
"""

from __future__ import annotations

import io
import math
import statistics
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..fileio import atomic_path, write_text
from ..robot import JOINTS
from .store import OUTCOMES, USABLE, SweepResult

#: Figure names (files ``<name>.png``), in the order they are written.
FIGURES = ("peak_torque", "margin_momentum", "feasibility")
#: The resolution [dots per inch] of the figures' PNG files.
FIGURE_DPI = 110
#: Fixed margins (fractions of the figure) of the line figures, a row of three panels 4 in high
#: with titles and a suptitle: matplotlib's constrained layout, which measures every tick label
#: at each draw, took 0.68 of the 1.44 s the two figures of the tilt sweep took to write.
PANEL_MARGINS = {"left": 0.06, "right": 0.985, "bottom": 0.13, "top": 0.83, "wspace": 0.3}


def _axis_numbers(result: SweepResult, values: Sequence[Any]) -> list[float]:
    """First-axis values as plot coordinates: degrees for angles, positions for non-numbers."""
    axis = result.sweep.axes[0]
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in axis.values):
        scale = 180.0 / math.pi if axis.angle else 1.0
        return [float(v) * scale for v in values]
    return [float(axis.values.index(v)) for v in values]


def _set_first_axis(result: SweepResult, axes: Any) -> None:
    axis = result.sweep.axes[0]
    axes.set_xlabel(axis.label)
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in axis.values):
        axes.set_xticks(range(len(axis.values)), [str(v) for v in axis.values])


def _curves(result: SweepResult, variant: str, column: str) -> list[tuple[str, list[float],
                                                                          list[float]]]:
    """(label, x, y) per combination of the other axes; failed points are NaN (gaps)."""
    others = [] if result.sweep.combine == "zip" else [a.field for a in result.sweep.axes[1:]]
    out = []
    for key, pairs in result.series(variant, column).items():
        x = _axis_numbers(result, [first for first, _ in pairs])
        y = [float(v) if isinstance(v, int | float) else math.nan for _, v in pairs]
        label = ", ".join(f"{f} = {v:.4g}" if isinstance(v, float) else f"{f} = {v}"
                          for f, v in zip(others, key, strict=True))
        out.append((label, x, y))
    return out


def _plot_lines(result: SweepResult, axes: Any, column: str, scale: float = 1.0) -> None:
    from matplotlib import colormaps
    from matplotlib.colors import to_rgb

    palette = colormaps["tab10"]
    for v, variant in enumerate(result.sweep.variants):
        curves = _curves(result, variant.name, column)
        base = to_rgb(palette(v % 10))
        for g, (label, x, y) in enumerate(curves):
            if all(math.isnan(value) for value in y):
                continue
            fade = 0.6 * g / max(1, len(curves) - 1)
            colour = tuple(c + (1.0 - c) * fade for c in base)
            name = variant.name + (f" ({label})" if label and g in (0, len(curves) - 1)
                                            else "")
            axes.plot(x, [value * scale for value in y], "-", color=colour, lw=1.4,
                      marker="." if len(x) <= 60 else None, ms=3,
                      label=name if g in (0, len(curves) - 1) else None)


def _legend(axes: Any, loc: str = "best") -> None:
    if axes.get_legend_handles_labels()[0]:
        axes.legend(fontsize=7, loc=loc)


def figure_peak_torque(result: SweepResult) -> Any:
    """Signed peak torque [N·m] of each joint against the first axis."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(12, 4))
    figure.subplots_adjust(**PANEL_MARGINS)
    panels = figure.subplots(1, len(JOINTS), sharex=True)
    for panel, joint in zip(panels, JOINTS, strict=True):
        _plot_lines(result, panel, f"peak_torque.{joint}")
        panel.set_title(f"{joint} peak torque")
        panel.set_ylabel("τ [N·m]")
        _set_first_axis(result, panel)
        panel.grid(alpha=0.3)
    _legend(panels[-1])
    figure.suptitle(f"{result.sweep.name}: peak joint torque")
    return figure


def figure_margin_momentum(result: SweepResult) -> Any:
    """Against the first axis: the ZMP margin to the nearer sole edge while N ≥ threshold·M·g
    [mm], the paper-style margin (the ZMP's distance from the toe at t_to·28/29, Table II) [mm],
    and the angular momentum about the CoM at take-off [kg·m²/s]."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(14, 4))
    figure.subplots_adjust(**PANEL_MARGINS)
    margin, paper, momentum = figure.subplots(1, 3, sharex=True)
    _plot_lines(result, margin, "zmp_margin", scale=1e3)
    margin.axhline(0.0, color="k", lw=0.8)
    margin.set_title("ZMP margin to the nearer sole edge (N ≥ threshold)", fontsize=10)
    margin.set_ylabel("margin [mm]")
    _plot_lines(result, paper, "zmp_margin_paper", scale=1e3)
    paper.set_title("paper's margin: ZMP from the toe at t_to·28/29", fontsize=10)
    paper.set_ylabel("distance [mm]")
    _plot_lines(result, momentum, "momentum_takeoff")
    momentum.set_title("angular momentum about the CoM at take-off", fontsize=10)
    momentum.set_ylabel("L [kg·m²/s]")
    for panel in (margin, paper, momentum):
        _set_first_axis(result, panel)
        panel.grid(alpha=0.3)
    _legend(momentum)
    figure.suptitle(f"{result.sweep.name}: balance and take-off momentum")
    return figure


def figure_feasibility(result: SweepResult) -> Any | None:
    """Heat map of the torque-limit use over a two-axis grid, one panel per variant (None for
    other sweeps)."""
    sweep = result.sweep
    if len(sweep.axes) != 2 or sweep.combine != "product":
        return None
    import numpy as np
    from matplotlib.figure import Figure

    first, second = sweep.axes
    x = np.array(_axis_numbers(result, list(first.values)))
    y = np.array([float(v) * (180.0 / math.pi if second.angle else 1.0) for v in second.values])
    figure = Figure(figsize=(4.2 * len(sweep.variants) + 1, 4), layout="constrained")
    panels = np.atleast_1d(figure.subplots(1, len(sweep.variants), sharey=True))
    image = None
    for panel, variant in zip(panels, sweep.variants, strict=True):
        ratio = np.full((len(y), len(x)), np.nan)
        failed, other_limit = [], []
        feasible = 0
        for index, (i, j) in enumerate(sweep.positions):
            record = result.records.get((variant.name, index))
            if record is None:
                continue
            if record.outcome in USABLE:
                ratio[j, i] = record.limits["torque_ratio"]
                if record.outcome == "violates" and ratio[j, i] <= 1.0:
                    other_limit.append((x[i], y[j]))
            else:
                failed.append((x[i], y[j]))
            feasible += record.feasible
        image = panel.pcolormesh(x, y, ratio, cmap="RdYlGn_r", vmin=0.0, vmax=2.0,
                                 shading="nearest")
        if np.isfinite(ratio).sum() >= 4 and np.nanmin(ratio) < 1.0 < np.nanmax(ratio):
            panel.contour(x, y, ratio, levels=[1.0], colors="k", linewidths=1.5)
        if failed:
            panel.plot(*zip(*failed, strict=True), "kx", ms=5, label="planner failed")
        if other_limit:
            panel.plot(*zip(*other_limit, strict=True), "o", mfc="none", mec="k", ms=4,
                       label="within the torque limits, violates another check")
        _legend(panel, loc="upper left")
        panel.set_title(f"{variant.name}: {feasible}/{sweep.point_count} feasible", fontsize=10)
        panel.set_xlabel(first.label)
    panels[0].set_ylabel(second.label)
    figure.colorbar(image, ax=list(panels), label="max |τ| / torque limit (contour: 1)")
    figure.suptitle(f"{sweep.name}: where the jump fits the robot's joint limits")
    return figure


#: The function that draws each figure of :data:`FIGURES` (None where it does not apply).
_DRAW: dict[str, Callable[[SweepResult], Any]] = {
    "peak_torque": figure_peak_torque, "margin_momentum": figure_margin_momentum,
    "feasibility": figure_feasibility}


def figure_png(result: SweepResult, name: str) -> bytes | None:
    """The figure ``name`` (one of :data:`FIGURES`) of ``result`` as the PNG file
    :func:`write_figures` writes, or None where it does not apply to this sweep. It runs in any
    process (a sweep's worker draws one while another draws the next)."""
    figure = _DRAW[name](result)
    if figure is None:
        return None
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=FIGURE_DPI)
    return buffer.getvalue()


def write_figures(result: SweepResult, folder: str | Path,
                  render: Callable[[SweepResult, str], bytes | None] | None = None) -> list[Path]:
    """Write the figures as ``folder/<name>.png`` (atomically); return their paths.

    ``render(result, name)`` gives each figure's PNG (default :func:`figure_png` in this
    process; a sweep passes one that draws them on its workers, all at once)."""
    folder = Path(folder)
    paths = []
    for name in FIGURES:
        png = (render or figure_png)(result, name)
        if png is None:
            continue
        path = folder / f"{name}.png"
        with atomic_path(path, suffix=".png") as temporary:
            temporary.write_bytes(png)
        paths.append(path)
    return paths


# -- report -------------------------------------------------------------------------------------
def _number(value: Any, digits: int = 4) -> str:
    return f"{value:.{digits}g}" if isinstance(value, int | float) and math.isfinite(value) else "–"


def report_markdown(result: SweepResult) -> str:
    """A short Markdown summary: outcomes per variant, peak-torque variation along the first
    axis ((max − min)/min of |peak τ|, the paper's measure), ranges of the margin and momentum,
    and the planners' solve times."""
    sweep = result.sweep
    first = sweep.axes[0]
    lines = [f"# Sweep {sweep.name}", "",
             f"{sweep.point_count} points × {len(sweep.variants)} variants from `{sweep.source}`; "
             f"axes: " + ", ".join(f"`{a.field}` ({len(a.values)} values)" for a in sweep.axes)
             + f", combined by {sweep.combine}.", "",
             "| variant | " + " | ".join(OUTCOMES) + " |", "|---|" + "---:|" * len(OUTCOMES)]
    for variant in sweep.variants:
        counts = [sum(r.outcome == o for (name, _), r in result.records.items()
                      if name == variant.name) for o in OUTCOMES]
        lines.append(f"| {variant.name} | " + " | ".join(map(str, counts)) + " |")
    lines += ["", f"## Variation along `{first.field}`", "",
              "(max − min)/min of the peak |τ| per joint over the first axis, in %, and the range "
              "of the ZMP margin [mm] and of the take-off momentum [kg·m²/s]; – where a point "
              "is missing or failed.", "",
              "| variant | other axes | ankle | knee | hip | ZMP margin [mm] | momentum |",
              "|---|---|---:|---:|---:|---|---|"]
    for variant in sweep.variants:
        variations = {j: result.variation(variant.name, f"peak_torque.{j}") for j in JOINTS}
        margins = result.series(variant.name, "zmp_margin")
        momenta = result.series(variant.name, "momentum_takeoff")
        for others in variations[JOINTS[0]]:
            label = ", ".join(f"{a.field} = {_number(v)}" for a, v in
                              zip(sweep.axes[1:len(others) + 1], others, strict=True)) or "–"
            span = {}
            for name, series in (("margin", margins), ("momentum", momenta)):
                values = [v for _, v in series.get(others, []) if isinstance(v, int | float)]
                scale = 1e3 if name == "margin" else 1.0
                span[name] = (f"{_number(min(values) * scale)} … {_number(max(values) * scale)}"
                              if values else "–")
            lines.append(f"| {variant.name} | {label} | "
                         + " | ".join(_number(variations[j][others], 3) for j in JOINTS)
                         + f" | {span['margin']} | {span['momentum']} |")
    lines += ["", "## Solve times", "", "| variant | median solve [ms] | warm-started | "
              "median iterations |", "|---|---:|---:|---:|"]
    for variant in sweep.variants:
        records = [r for (name, _), r in result.records.items() if name == variant.name]
        times = [r.solve_time for r in records if r.solve_time is not None]
        iterations = [r.row["solver.iterations"] for r in records
                      if isinstance(r.row.get("solver.iterations"), int)]
        lines.append(f"| {variant.name} | {_number(1e3 * statistics.median(times)) if times else '–'}"
                     f" | {sum(r.warm_start is not None for r in records)} | "
                     f"{_number(statistics.median(iterations)) if iterations else '–'} |")
    return "\n".join(lines) + "\n"


def write_report(result: SweepResult, path: str | Path) -> Path:
    """Write :func:`report_markdown` to ``path`` (atomically)."""
    write_text(path, report_markdown(result))
    return Path(path)
