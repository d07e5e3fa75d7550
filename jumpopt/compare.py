"""The comparison harness: one problem, several plan variants, judged by one metric code.

:func:`compare` plans a base problem with each :class:`~jumpopt.variants.PlanVariant` (by default
:data:`~jumpopt.variants.STANDARD_VARIANTS`: the paper's heuristic without and with the y_CoM
adjustment, and the optimizer), judges every plan on the same dense grid
(:func:`jumpopt.judge.judge`) and returns a :class:`Comparison`. :meth:`Comparison.write` writes a
folder::

    comparison.json   the base problem, the variants, every plan's metrics and gains
    comparison.csv    one row per plan (every scalar of PlanResult.flat_row, then the gains)
    comparison.md     the headline metrics side by side, with each plan's gain over the baseline
    plans/NAME/       each plan's result folder (its own samples, its judged metrics)
    *.png, *.pdf, jump.gif   the figures of jumpopt.plots

The gain of a plan over the baseline is, for a metric where less is better, (|b| − |p|)/|b| (a
fraction, compared by magnitude), and where more is better (the margins, signed quantities whose
ratio means nothing when the baseline is near zero or negative), the difference p − b in the
metric's own unit (SI): positive always means better. A relative gain is undefined (NaN) when the
baseline is a numerical zero (:attr:`MetricColumn.zero`; e.g. the friction ratio a heuristic needs
on flat ground, 0 up to 3e-9).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from . import __version__
from .errors import ProblemError, ResultError
from .fileio import atomic_folder, rows_csv, write_json, write_text
from .forking import run_jobs
from .judge import judge
from .metrics import DENSE_SAMPLES
from .planners import Planner, make_planner
from .problem import JumpProblem, problem_from_data
from .result import PlanResult
from .robot import JOINTS
from .validation import validate
from .variants import STANDARD_VARIANTS, PlanVariant

#: The most instants of the dense judging grid (each instant is a row of every plan's metrics).
MAX_DENSE_SAMPLES = 100_000

COMPARISON_FILE = "comparison.json"
TABLE_FILE = "comparison.csv"
REPORT_FILE = "comparison.md"
SIMULATION_FOLDER = "simulation"
ROBUSTNESS_FOLDER = "robustness"
PLANS_FOLDER = "plans"


@dataclass(frozen=True)
class MetricColumn:
    """A headline metric: its key in :meth:`PlanResult.flat_row`, how to print it, which way is better.

    ``scale`` turns the SI value into ``unit``; ``better`` is ``lower`` (compared by magnitude),
    ``higher`` or None (no gain, e.g. the take-off time); ``digits`` after the decimal point;
    ``zero`` [SI]: a baseline this small is a numerical zero (no relative gain over it).
    """

    key: str
    label: str
    unit: str
    scale: float = 1.0
    better: Literal["lower", "higher"] | None = "lower"
    digits: int = 4
    zero: float = 1e-12

    def gain(self, value: float, baseline: float) -> float:
        """Gain of ``value`` over ``baseline`` (positive: better; see the module docstring):
        relative for ``lower``, the difference [SI] for ``higher``; NaN when undefined."""
        if self.better is None or not (math.isfinite(value) and math.isfinite(baseline)):
            return math.nan
        if self.better == "higher":
            return value - baseline
        if abs(baseline) <= self.zero:
            return 0.0 if abs(value) <= self.zero else math.nan
        return (abs(baseline) - abs(value)) / abs(baseline)


_DEG = 180.0 / math.pi
#: The metrics of comparison.md, in order (comparison.csv holds every metric).
HEADLINE: tuple[MetricColumn, ...] = (
    MetricColumn("takeoff_time", "take-off time", "ms", 1e3, None, 2),
    *(MetricColumn(f"max_abs_torque.{j}", f"peak |τ| {j}", "N·m") for j in JOINTS),
    MetricColumn("max_abs_torque_sum", "Σ of the joints' peak |τ|", "N·m"),
    *(MetricColumn(f"rms_torque.{j}", f"RMS τ {j}", "N·m") for j in JOINTS),
    MetricColumn("positive_work_total", "positive work, all joints", "J"),
    *(MetricColumn(f"max_abs_velocity.{j}", f"peak |q̇| {j}", "rad/s", digits=3) for j in JOINTS),
    MetricColumn("zmp_margin", "ZMP margin while N ≥ threshold", "mm", 1e3, "higher", 2),
    MetricColumn("zmp_margin_paper", "ZMP margin, paper style (t_to·28/29)", "mm", 1e3, "higher", 2),
    MetricColumn("friction_ratio_max", "required friction, max |F_t|/N", "", digits=4, zero=1e-6),
    MetricColumn("momentum_takeoff", "L about the CoM at take-off", "kg·m²/s", digits=5),
    MetricColumn("flight_rotation", "flight rotation β", "deg", _DEG, digits=3),
    MetricColumn("landing_attitude_error", "landing sole tilt, joints held", "deg", _DEG, digits=3),
    MetricColumn("landing_attitude_error_corrected", "landing sole tilt, eq. 39 correction", "deg",
                 _DEG, digits=4),
    MetricColumn("landing_margin", "landing CoG margin in the foot", "mm", 1e3, "higher", 2),
)


@dataclass(frozen=True)
class Comparison:
    """Plans of one base problem, judged on one dense grid.

    ``results[i]`` is the judged plan of ``variants[i]``; ``baseline`` names the variant that the
    gains are relative to; ``dense_samples`` the uniform instants of the grid.
    """

    problem: JumpProblem
    variants: tuple[PlanVariant, ...]
    results: tuple[PlanResult, ...]
    baseline: str
    dense_samples: int = DENSE_SAMPLES
    simulations: dict[str, Any] = field(default_factory=dict)   # name → SimulationReport
    robustness: dict[str, Any] = field(default_factory=dict)    # name → RobustnessResult

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.variants)

    def result(self, name: str) -> PlanResult:
        """The judged plan of the variant called ``name``."""
        if name not in self.names:
            raise KeyError(f"no plan named {name!r}; plans are {list(self.names)}")
        return self.results[self.names.index(name)]

    @property
    def plans(self) -> dict[str, PlanResult]:
        """The judged plans by variant name, in order."""
        return dict(zip(self.names, self.results, strict=True))

    def gains(self) -> dict[str, dict[str, float]]:
        """Per plan, the gain of each headline metric over the baseline (see the module docstring)."""
        base = self.result(self.baseline).flat_row()
        out = {}
        for name, result in self.plans.items():
            row = result.flat_row()
            out[name] = {c.key: c.gain(float(row[c.key]), float(base[c.key])) for c in HEADLINE
                         if c.better is not None}
        return out

    def rows(self) -> list[dict[str, Any]]:
        """One flat row per plan: ``plan``, every scalar of :meth:`PlanResult.flat_row`, the gains."""
        gains = self.gains()
        return [{"plan": name, **result.flat_row(),
                 **{f"gain.{key}": value for key, value in gains[name].items()},
                 **_robustness_row(self.robustness.get(name))}
                for name, result in self.plans.items()]

    def to_data(self) -> dict[str, Any]:
        """The content of comparison.json."""
        return {
            "jumpopt_version": __version__,
            "problem_hash": self.problem.digest(),
            "baseline": self.baseline,
            "dense_samples": self.dense_samples,
            "variants": [v.model_dump(mode="json") for v in self.variants],
            "plans": {row["plan"]: row for row in self.rows()},
            "problem": self.problem.to_data(),
        }

    def to_csv(self) -> str:
        """The text of comparison.csv: a header, then one row per plan (empty cell for NaN/None)."""
        return rows_csv(self.rows(), _csv_cell)

    def to_markdown(self) -> str:
        """The text of comparison.md."""
        return _markdown(self)

    def write(self, folder: str | Path, figures: bool = True) -> Path:
        """Write the comparison folder (see the module docstring); return its path."""
        folder = Path(folder)
        with atomic_folder(folder, lambda f: (f / COMPARISON_FILE).is_file(),
                           "comparison") as temporary:
            self._write_files(temporary, figures)
        return folder

    def _write_files(self, folder: Path, figures: bool) -> None:
        drawings: list[Callable[[], Any]] = []      # the figures, drawn at the end, all at once
        for name, result in self.plans.items():
            result.write(folder / PLANS_FOLDER / name)
            if name in self.simulations:        # MuJoCo's verdicts and overlay figure
                where = folder / PLANS_FOLDER / name / SIMULATION_FOLDER
                self.simulations[name].write(where, figure=False)
                if figures:
                    drawings.append(functools.partial(self.simulations[name].write_figure, where))
            if name in self.robustness:         # the Monte-Carlo playback's summary and figures
                self.robustness[name].write(folder / PLANS_FOLDER / name / ROBUSTNESS_FOLDER,
                                            figures=figures)
        write_text(folder / TABLE_FILE, self.to_csv())
        write_text(folder / REPORT_FILE, self.to_markdown())
        if figures:
            from .plots import figure_jobs  # matplotlib only when figures are asked for

            run_jobs([*figure_jobs(self.plans, folder), *drawings])   # the longest first
        write_json(folder / COMPARISON_FILE, self.to_data())

    @classmethod
    def read(cls, folder: str | Path) -> Comparison:
        """Read a folder written by :meth:`write`; :class:`ResultError` names a missing or bad file."""
        folder = Path(folder)
        path = folder / COMPARISON_FILE
        if not path.is_file():
            raise ResultError(f"{path}: missing (not a comparison folder)")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            problem = problem_from_data(data["problem"], f"{path}: problem")
            variants = tuple(PlanVariant.model_validate(v) for v in data["variants"])
            baseline, samples = data["baseline"], int(data["dense_samples"])
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ResultError(f"{path}: not valid JSON ({exc})") from None
        except ProblemError as exc:
            raise ResultError(str(exc)) from None
        except (KeyError, TypeError, ValueError) as exc:
            raise ResultError(f"{path}: missing or malformed entry {exc}") from None
        results = tuple(PlanResult.read(folder / PLANS_FOLDER / v.name) for v in variants)
        return cls(problem=problem, variants=variants, results=results, baseline=baseline,
                   dense_samples=samples)


def compare(problem: JumpProblem, variants: tuple[PlanVariant, ...] = STANDARD_VARIANTS,
            baseline: str | None = None, samples: int = DENSE_SAMPLES,
            simulate: bool | None = None, robustness: int | None = None,
            workers: int | None = None, robustness_executor: str = "process") -> Comparison:
    """Plan ``problem`` with each variant and judge every plan on one dense grid.

    One planner session per method is shared by the variants that use it. ``baseline`` names the
    variant the gains are relative to (default ``heuristic`` when there is one, else the first).
    A planner that fails returns a result with ``success`` False, which is compared like any
    other; bad input raises :class:`ProblemError`. ``simulate``: play every successful plan back in
    MuJoCo (:func:`jumpopt.sim.simulate_result`); None (default) does so when the ``sim`` extra is
    installed, True insists (a clear error without it), False skips it. ``robustness``: play
    every successful plan that many times under the default perturbations
    (:func:`jumpopt.robust.run_campaign`, seed 0, on ``workers`` processes, or as
    ``robustness_executor`` says: ``process``, ``dask`` or ``serial``).
    """
    if isinstance(samples, bool) or not isinstance(samples, int) \
            or not 2 <= samples <= MAX_DENSE_SAMPLES:
        raise ProblemError(f"--samples: the dense grid needs 2 to {MAX_DENSE_SAMPLES} instants, "
                           f"got {samples!r}")
    names = [v.name for v in variants]
    if not names:
        raise ProblemError("variants: at least one plan variant is needed")
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ProblemError(f"variants: names must be unique, repeated: {duplicates}")
    if baseline is None:
        baseline = "heuristic" if "heuristic" in names else names[0]
    elif baseline not in names:
        raise ProblemError(f"baseline: {baseline!r} is not one of the variants {names}")
    sessions: dict[str, Planner] = {}
    results = []
    for variant in variants:
        planned = variant.apply(problem)
        if planned.method not in sessions:
            sessions[planned.method] = make_planner(planned.method)
        results.append(judge(sessions[planned.method].solve(planned), samples))
    simulations = {}
    if simulate is not False and _simulator_available(required=bool(simulate)):
        from .sim import simulate_result

        played = [(v.name, r) for v, r in zip(variants, results, strict=True) if r.success]
        reports = run_jobs([functools.partial(simulate_result, r) for _, r in played])
        # a report simulated on a forked copy comes back with a copy of its plan: the plan itself
        simulations = {name: dataclasses.replace(report, plan=r)
                       for (name, r), report in zip(played, reports, strict=True)}
    campaigns = (_campaigns(variants, results, robustness, workers, robustness_executor)
                 if robustness is not None else {})
    return Comparison(problem=problem, variants=tuple(variants), results=tuple(results),
                      baseline=baseline, dense_samples=samples, simulations=simulations,
                      robustness=campaigns)


def _campaigns(variants, results, runs: int, workers: int | None, executor: str) -> dict[str, Any]:
    """Each successful plan's robustness campaign (stores in a temporary folder)."""
    import tempfile

    from .robust import run_campaign

    with tempfile.TemporaryDirectory(prefix="jumpopt-robustness-") as scratch:
        return {v.name: run_campaign(r, runs, Path(scratch) / v.name, source=v.name, workers=workers,
                                     executor=executor)
                for v, r in zip(variants, results, strict=True) if r.success}


def _robustness_row(campaign: Any) -> dict[str, Any]:
    """The robustness columns of one plan (none without a campaign)."""
    if campaign is None:
        return {}
    from .robust.summary import summary_columns

    return summary_columns(campaign.summary)


def _simulator_available(required: bool) -> bool:
    from .sim import import_mujoco

    try:
        import_mujoco()
    except ImportError:
        if required:
            raise
        return False
    return True


def parse_variant(text: str) -> PlanVariant:
    """A variant from ``NAME:path=value,path=value`` (values read as YAML scalars), e.g.
    ``optimized_peak:method=collocation,collocation.objective=peak_torque``."""
    name, _, assignments = text.partition(":")
    overrides: dict[str, Any] = {}
    for assignment in filter(None, (a.strip() for a in _split_top_level(assignments))):
        path, equals, value = assignment.partition("=")
        if not equals or not path.strip():
            raise ProblemError(f"variant {text!r}: {assignment!r} is not of the form path=value")
        try:
            overrides[path.strip()] = yaml.safe_load(value)
        except yaml.YAMLError:
            raise ProblemError(f"variant {text!r}: {value!r} is not a value") from None
    if not name.strip():
        raise ProblemError(f"variant {text!r}: needs a name before ':'")
    return validate(PlanVariant, {"name": name.strip(), "overrides": overrides},
                    f"--variant {text[:80]!r}")


def _split_top_level(text: str) -> list[str]:
    """``text`` split at the commas outside brackets (so list values such as
    ``phases=[pushoff,flight,landing]`` stay whole)."""
    parts, depth, current = [], 0, []
    for char in text:
        depth += {"[": 1, "{": 1, "]": -1, "}": -1}.get(char, 0)
        if char == "," and depth == 0:
            parts.append("".join(current))
            current = []
        else:
            current.append(char)
    parts.append("".join(current))
    return parts


def select_variants(names: list[str] | None) -> tuple[PlanVariant, ...]:
    """The standard variants called ``names`` (all of them for None), in the order given."""
    if names is None:
        return STANDARD_VARIANTS
    known = {v.name: v for v in STANDARD_VARIANTS}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ProblemError(f"variants: unknown variant(s) {unknown}; the standard variants are "
                           f"{list(known)}")
    return tuple(known[n] for n in names)


# --------------------------------------------------------------------------------------------
# comparison.md
# --------------------------------------------------------------------------------------------
def _csv_cell(value: Any) -> str:
    """A CSV cell: floats in full precision (``repr``), NaN and None empty."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    return repr(float(value)) if isinstance(value, float) else str(value)


def _number(value: Any, column: MetricColumn) -> str:
    if value is None or not math.isfinite(float(value)):
        return "—"
    return f"{float(value) * column.scale:.{column.digits}f}"


def _gain_text(value: float, column: MetricColumn) -> str:
    """A relative gain in %, or a margin's difference in its column's unit."""
    if not math.isfinite(value):
        return "—"
    if column.better == "higher":
        return f"{value * column.scale:+.{column.digits}f} {column.unit}"
    return f"{100 * value:+.1f} %"


def _plan_status(result: PlanResult) -> str:
    text = result.status if result.success else f"FAILED ({result.status})"
    iterations = result.solver.get("iterations")
    return f"{result.method}: {text}" + (f", {iterations} iterations" if iterations is not None else "")


def _verdict_cell(result: PlanResult) -> str:
    """The plan's verdict: ok, or each violated check with its message."""
    verdict = result.verdict
    if verdict is None:
        return "not judged"
    if verdict.ok:
        return "ok"
    return "**violates** " + "; ".join(v.message.replace("|", "\\|") for v in verdict.violations)


def _markdown(comparison: Comparison) -> str:
    problem, base = comparison.problem, comparison.baseline
    plans = comparison.plans
    gains = comparison.gains()
    others = [name for name in plans if name != base]
    threshold = problem.metrics.zmp_force_threshold
    lines = [
        f"# Comparison: {problem.name or 'problem'}",
        "",
        f"Tilt φ = {problem.tilt:.6g} rad ({math.degrees(problem.tilt):.3g}°), take-off speed "
        f"{problem.takeoff_velocity:g} m/s, θ5 {problem.initial_hip_angle:.4g} → "
        f"{problem.final_hip_angle:.4g} rad, y_CoM {problem.com_y:g} m, μ = "
        f"{problem.friction_coefficient:g}.",
        "",
        f"Every plan is judged by the same metric code on the same dense grid "
        f"({comparison.dense_samples} uniform instants, plus the plan's own samples and the instants "
        f"where the normal force crosses {threshold:g}·M·g), from its saved samples alone. The ZMP "
        f"margin is taken while N ≥ {threshold:g}·M·g; negative means the ZMP leaves the sole. "
        f"Gains are over `{base}`; positive is better: relative (in %) for less torque, work, "
        "speed, friction, momentum and tilt, and the difference in mm for the margins.",
        "",
        "A plan's verdict is ok only when every check holds on its own dense motion: joint "
        "torque, speed and position limits, the actuator envelope, friction, the ZMP on the sole "
        f"(while N ≥ {threshold:g}·M·g), N ≥ 0, and for a whole jump the flight clearance, the "
        "landing and the touchdown (docs/verdict.md).",
        "",
        "| plan | variant | status | verdict |",
        "|---|---|---|---|",
    ]
    for variant, result in zip(comparison.variants, comparison.results, strict=True):
        overrides = ", ".join(f"`{k}: {v}`" for k, v in variant.overrides.items()) or "—"
        lines.append(f"| {variant.name} | {overrides} | {_plan_status(result)} | "
                     f"{_verdict_cell(result)} |")
    header = ["metric", "unit", base]
    for name in others:
        header += [name, "gain"]
    lines += ["", "| " + " | ".join(header) + " |",
              "|---|---|" + "---:|" * (len(header) - 2)]
    rows = {name: result.flat_row() for name, result in plans.items()}
    for column in HEADLINE:
        cells = [column.label.replace("|", "\\|"), column.unit, _number(rows[base][column.key], column)]
        for name in others:
            cells.append(_number(rows[name][column.key], column))
            cells.append(_gain_text(gains[name].get(column.key, math.nan), column))
        lines.append("| " + " | ".join(cells) + " |")
    stable = ["landing stable (CoG over the landed foot)", "",
              _yes(rows[base]["landing_stable"])]
    for name in others:
        stable += [_yes(rows[name]["landing_stable"]), ""]
    lines += ["| " + " | ".join(stable) + " |", ""]
    lines.append("Landing values come from the paper's flight estimate (eqs. 26–39) of each plan's "
                 "take-off state. The sole tilt with the joints held equals β there (a rigid body); "
                 "with eq. 39's ankle correction (θ3 + β, sign corrected) what remains is the "
                 "foot's reaction, which the paper neglects. See docs/comparison.md.")
    flying = {name: r.phases for name, r in comparison.plans.items()
              if r.phases and "flight" in r.phases}
    if flying:
        lines += ["", "## The whole jump (`phases`)", "",
                  "| plan | flight [ms] | touchdown attitude [deg] | first contact | CoG inside the "
                  "landed foot by [mm] | impact impulse normal [N·s] | landing peak \\|τ\\| "
                  "ankle / knee / hip [N·m] | landing ZMP margin [mm] |",
                  "|---|---:|---:|---|---:|---:|---|---:|"]
        for name, phases in flying.items():
            lines.append(_whole_jump_row(name, phases))
    if comparison.simulations:
        lines += ["", "## In MuJoCo (`plans/NAME/simulation/`)", "",
                  "| plan | verdict | failed checks |", "|---|---|---|"]
        for name, report in comparison.simulations.items():
            failed = ", ".join(c.name for c in report.checks if not c.passed) or "none"
            lines.append(f"| {name} | {'pass' if report.passed else 'fail'} | {failed} |")
    if comparison.robustness:
        lines += ["", "## Robustness (`plans/NAME/robustness/`, docs/robustness.md)", "",
                  "| plan | runs | success | 95 % Wilson interval | failures per check |",
                  "|---|---:|---:|---|---|"]
        for name, campaign in comparison.robustness.items():
            s = campaign.summary
            failures = ", ".join(f"{k} {v}" for k, v in s["failures_per_check"].items()) or "none"
            lines.append(f"| {name} | {s['runs']} | {100 * s['success_rate']:.1f} % | "
                         f"{100 * s['wilson95'][0]:.1f}–{100 * s['wilson95'][1]:.1f} % | {failures} |")
    return "\n".join(lines) + "\n"


def _whole_jump_row(name: str, phases: dict[str, Any]) -> str:
    """One row of comparison.md's whole-jump table."""
    touchdown = phases["flight"]["touchdown"]
    impulse = touchdown.get("impact_impulse", {}).get("normal")
    landing = phases.get("landing")
    peaks = " / ".join(f"{v:.3f}" for v in landing["max_abs_torque"].values()) if landing else "—"
    margin = f"{1e3 * landing['zmp_margin']:.1f}" if landing else "—"
    cells = [name, f"{1e3 * phases['flight']['duration']:.1f}",
             f"{math.degrees(touchdown['attitude_error']):+.3f}", touchdown["first_contact"],
             f"{1e3 * touchdown['cog_margin']:.1f}",
             "—" if impulse is None else f"{impulse:.3f}", peaks, margin]
    return "| " + " | ".join(cells) + " |"


def _yes(value: Any) -> str:
    return "yes" if value is True else "no"
