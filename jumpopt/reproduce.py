"""Reproduction of the paper's Tables II–IV (Miyadaira et al. 2018) with the heuristic planner.

Each of the ten cases of Table II is planned twice: in ``exact`` mode (analytic rates, 201 samples,
the physically right evaluation) and in ``paper`` mode (30 samples, backward differences, the
sampling behind the printed tables; docs/model.md). Every printed cell is set beside both values and
their relative errors, (value − printed)/|printed|.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from .fileio import atomic_folder, write_text
from .heuristic import plan_heuristic
from .problem import JumpProblem, load_problem
from .result import PlanResult

PAPER_DATA = Path(__file__).parent / "data"
CASES = tuple(range(1, 11))
TABLES = ("table2", "table3", "table4")
#: Column titles as the paper prints them, with the printed unit.
TITLES = {
    "com_y": "y_CoM [m]", "momentum": "L_total(t_to) [kg·m²/s]", "ankle_y_mm": "y_Tob(t_at) [mm]",
    "margin": "Stability margin [m]", "tau_ankle": "τ3 max [N·m]", "tau_knee": "τ4 max [N·m]",
    "tau_hip": "τ5 max [N·m]", "qd_ankle": "θ̇3 max [rad/s]", "qd_knee": "θ̇4 max [rad/s]",
    "qd_hip": "θ̇5 max [rad/s]", "qdd_ankle": "θ̈3 max [rad/s²]", "qdd_knee": "θ̈4 max [rad/s²]",
    "qdd_hip": "θ̈5 max [rad/s²]",
}
CSV_HEADER = ("case", "column", "paper", "exact", "paper_sampling", "rel_err_exact",
              "rel_err_paper_sampling")


@dataclass(frozen=True)
class Cell:
    """One printed cell beside jumpopt's two evaluations of it."""

    case: int
    column: str
    paper: float
    exact: float
    paper_sampling: float

    @staticmethod
    def relative(value: float, printed: float) -> float:
        return (value - printed) / abs(printed)

    @property
    def rel_err_exact(self) -> float:
        return self.relative(self.exact, self.paper)

    @property
    def rel_err_paper_sampling(self) -> float:
        return self.relative(self.paper_sampling, self.paper)


def case_problem(case: int, mode: str = "exact") -> JumpProblem:
    """The problem of Table II's ``case`` (1–10), evaluated in ``mode`` (``exact`` or ``paper``)."""
    problem = load_problem(PAPER_DATA / "paper" / f"case{case:02d}.yaml")
    return problem.model_copy(update={"evaluation": problem.evaluation.model_copy(
        update={"mode": mode, "samples": None})})


def printed_tables() -> dict[str, dict[str, object]]:
    """The paper's printed Tables II–IV (``jumpopt/data/paper_tables.yaml``)."""
    return yaml.safe_load((PAPER_DATA / "paper_tables.yaml").read_text(encoding="utf-8"))


def table_values(result: PlanResult) -> dict[str, float]:
    """The quantities of Tables II–IV from one result, in the printed units."""
    metrics, landing = result.metrics, result.landing
    values = {
        "com_y": result.problem.target_com_y,
        "momentum": metrics.momentum_takeoff,
        "ankle_y_mm": landing.ankle_y * 1e3 if landing is not None else math.nan,
        "margin": metrics.zmp_margin_paper,
    }
    for block, prefix in (("peak_torque", "tau"), ("peak_velocity", "qd"),
                          ("peak_acceleration", "qdd")):
        for joint, value in getattr(metrics, block).to_dict().items():
            values[f"{prefix}_{joint}"] = value
    return values


@dataclass(frozen=True)
class Reproduction:
    """All cells of Tables II–IV, and the plans behind them (by case and mode)."""

    cells: dict[str, tuple[Cell, ...]]
    results: dict[tuple[int, str], PlanResult]

    def max_error(self, table: str, mode: str, cases: tuple[int, ...] = CASES,
                  columns: tuple[str, ...] | None = None) -> float:
        """Largest |relative error| of ``table`` in ``mode`` over ``cases`` and ``columns``."""
        attribute = "rel_err_exact" if mode == "exact" else "rel_err_paper_sampling"
        errors = [abs(getattr(c, attribute)) for c in self.cells[table]
                  if c.case in cases and (columns is None or c.column in columns)]
        return max(errors)


def reproduce() -> Reproduction:
    """Plan every case in both modes and compare with the printed tables."""
    printed = printed_tables()
    results = {(case, mode): plan_heuristic(case_problem(case, mode))
               for case in CASES for mode in ("exact", "paper")}
    cells: dict[str, tuple[Cell, ...]] = {}
    for table in TABLES:
        columns = printed[table]["columns"]
        rows = []
        for case in CASES:
            exact = table_values(results[(case, "exact")])
            sampled = table_values(results[(case, "paper")])
            for column, value in zip(columns, printed[table]["cases"][case], strict=True):
                rows.append(Cell(case, column, float(value), exact[column], sampled[column]))
        cells[table] = tuple(rows)
    return Reproduction(cells=cells, results=results)


#: The paper's claimed torque variation over φ ∈ [−π/18, π/18] (§IV, after Table III), in %.
CLAIMED_VARIATION = {"without": {"ankle": 35.82, "knee": 5.45, "hip": 4.13},
                     "with": {"ankle": 2.59, "knee": 0.45, "hip": 0.33}}


def torque_variation(reproduction: Reproduction, mode: str, adjusted: bool) -> dict[str, float]:
    """(max − min)/min of |peak torque| per joint over the five tilts, in % (the paper's measure)."""
    cases = range(6, 11) if adjusted else range(1, 6)
    out = {}
    for joint in ("ankle", "knee", "hip"):
        peaks = [abs(getattr(reproduction.results[(case, mode)].metrics.peak_torque, joint))
                 for case in cases]
        out[joint] = 100.0 * (max(peaks) - min(peaks)) / min(peaks)
    return out


def _csv_text(cells: tuple[Cell, ...]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_HEADER)
    for c in cells:
        numbers = (c.paper, c.exact, c.paper_sampling, c.rel_err_exact, c.rel_err_paper_sampling)
        writer.writerow([c.case, c.column, *(repr(float(v)) for v in numbers)])
    return buffer.getvalue()


def _markdown_table(cells: tuple[Cell, ...]) -> list[str]:
    lines = ["| case | quantity | paper | exact | err | paper sampling | err |",
             "|---:|---|---:|---:|---:|---:|---:|"]
    for c in cells:
        lines.append(f"| {c.case} | {TITLES[c.column]} | {c.paper:.6g} | {c.exact:.6g} | "
                     f"{100 * c.rel_err_exact:+.2f} % | {c.paper_sampling:.6g} | "
                     f"{100 * c.rel_err_paper_sampling:+.2f} % |")
    return lines


def report_markdown(reproduction: Reproduction) -> str:
    """A readable report: the summary of errors, then every cell."""
    r = reproduction
    later = tuple(range(2, 11))
    lines = [
        "# Reproduction of Miyadaira et al. (2018), Tables II–IV",
        "",
        "Generated by `jumpopt reproduce`. *exact*: analytic joint rates, 201 samples. "
        "*paper sampling*: 30 samples, backward differences (docs/model.md). "
        "Errors are (value − printed)/|printed|. See docs/reproduction.md for the discussion.",
        "",
        "## Largest |relative error|",
        "",
        "| table | quantity | exact | paper sampling |",
        "|---|---|---:|---:|",
    ]
    printed = printed_tables()
    for table in TABLES:
        for column in printed[table]["columns"]:
            exact = r.max_error(table, "exact", columns=(column,))
            sampled = r.max_error(table, "paper", columns=(column,))
            lines.append(f"| {table} | {TITLES[column]} | {100 * exact:.2f} % | "
                         f"{100 * sampled:.2f} % |")
    lines += [
        "",
        f"Cases 2–10 only (case 1's printed landing value is off the pattern): exact landing "
        f"ankle y within {100 * r.max_error('table2', 'exact', later, ('ankle_y_mm',)):.2f} %, "
        f"exact L_total within "
        f"{100 * r.max_error('table2', 'exact', later, ('momentum',)):.2f} %.",
        "",
    ]
    lines += ["## The paper's torque-variation claim (φ from −π/18 to π/18)", "",
              "(max − min)/min of the peak |τ| per joint over the five tilts.", "",
              "| y_CoM | joint | paper | exact | paper sampling |", "|---|---|---:|---:|---:|"]
    for label, adjusted in (("without", False), ("with", True)):
        exact, sampled = (torque_variation(r, mode, adjusted) for mode in ("exact", "paper"))
        for joint in ("ankle", "knee", "hip"):
            lines.append(f"| {label} adjustment | {joint} | "
                         f"{CLAIMED_VARIATION[label][joint]:.2f} % | {exact[joint]:.2f} % | "
                         f"{sampled[joint]:.2f} % |")
    lines.append("")
    lines += ["## What the exact evaluation adds", "",
              "| case | ZMP leaves the sole [ms before take-off] | N/(M·g) then | "
              "ZMP margin while N ≥ 10 % M·g [mm] | friction ratio needed |",
              "|---:|---:|---:|---:|---:|"]
    for case in CASES:
        m = r.results[(case, "exact")].metrics
        lines.append(f"| {case} | {1e3 * (m.takeoff_time - m.zmp_exit_time):.2f} | "
                     f"{m.zmp_exit_normal_ratio:.3f} | {1e3 * m.zmp_margin:+.2f} | "
                     f"{m.friction_ratio_max:.4f} |")
    lines.append("")
    for table, title in zip(TABLES, ("Table II", "Table III", "Table IV"), strict=True):
        lines += [f"## {title}", "", *_markdown_table(r.cells[table]), ""]
    return "\n".join(lines)


def write_reproduction(reproduction: Reproduction, folder: str | Path) -> Path:
    """Write ``table2.csv``, ``table3.csv``, ``table4.csv`` and ``report.md`` atomically."""
    folder = Path(folder)
    with atomic_folder(folder, lambda f: (f / "report.md").is_file() and
                       (f / "table2.csv").is_file(), "reproduction") as temporary:
        for table in TABLES:
            write_text(temporary / f"{table}.csv", _csv_text(reproduction.cells[table]))
        write_text(temporary / "report.md", report_markdown(reproduction))
    return folder
