"""docs/reference.md, generated: every input field and every output column and key, with units.

``python -m jumpopt.reference`` (or ``jumpopt reference``) writes the page; ``--check`` exits 1
when the committed page differs from what the code generates (a test runs it). The input tables
come from the schemas (:mod:`jumpopt.schema_docs`); the output tables from the writers' own
column lists (:data:`jumpopt.trajectory.CSV_COLUMNS`, the fields of
:class:`jumpopt.metrics.Metrics` and :class:`jumpopt.flight.Landing`, the comparison's headline
metrics, the sweep record), with the units stated once here. A column or metric without a unit
entry here makes generation fail, so the page cannot silently fall behind the writers.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import fields
from pathlib import Path

from .schema_docs import FieldDoc, problem_fields, robot_fields, sweep_fields

PAGE = Path(__file__).resolve().parents[1] / "docs" / "reference.md"

#: trajectory.csv: unit and meaning of each column (joint columns by their prefix).
COLUMN_DOCS: dict[str, tuple[str, str]] = {
    "t": ("s", "time from the start of the push-off"),
    "q": ("rad", "joint angle θ3 (ankle), θ4 (knee), θ5 (hip)"),
    "qd": ("rad/s", "joint rate"),
    "qdd": ("rad/s²", "joint acceleration"),
    "tau": ("N·m", "joint torque"),
    "com_x": ("m", "whole-body CoM, vertical (S0: toe at the origin, x up)"),
    "com_y": ("m", "whole-body CoM, horizontal from the toe"),
    "com_vx": ("m/s", "CoM velocity, vertical"),
    "com_vy": ("m/s", "CoM velocity, horizontal"),
    "zmp_y": ("m", "horizontal position of the ZMP (centre of pressure); empty (NaN) in flight"),
    "momentum": ("kg·m²/s", "angular momentum about the CoM"),
    "grf_normal": ("N", "ground reaction normal to the plane (0 in flight)"),
    "grf_tangential": ("N", "ground reaction along the plane, heel → toe positive"),
    "foot_x": ("m", "toe position, vertical, in S0 of the take-off foot (whole jumps)"),
    "foot_y": ("m", "toe position, horizontal (whole jumps)"),
    "foot_angle": ("rad", "the sole's absolute angle θ1 (whole jumps)"),
    "phase": ("", "pushoff, flight or landing (whole jumps); a touchdown with a landing appears "
                  "twice, before and after the impact"),
}

#: summary.json's metrics (at its top level; per joint as NAME.ankle / .knee / .hip).
METRIC_DOCS: dict[str, tuple[str, str]] = {
    "takeoff_time": ("s", "t_to, the end of the push-off"),
    "takeoff_velocity": ("m/s", "CoM velocity at take-off, {x (vertical), y}"),
    "momentum_takeoff": ("kg·m²/s", "angular momentum about the CoM at take-off"),
    "zmp_margin": ("m", "smallest distance of the ZMP inside the sole while N ≥ threshold·M·g "
                        "(< 0: outside)"),
    "zmp_margin_paper": ("m", "the ZMP's distance from the toe at t_to·28/29 (the paper's "
                              "Table II)"),
    "peak_torque": ("N·m", "per joint, the signed extremum on the side of the signal's mean "
                           "(Tables III–IV)"),
    "peak_velocity": ("rad/s", "per joint, signed extremum of q̇"),
    "peak_acceleration": ("rad/s²", "per joint, signed extremum of q̈"),
    "max_abs_torque": ("N·m", "per joint, max |τ| over the push-off"),
    "max_abs_velocity": ("rad/s", "per joint, max |q̇|"),
    "max_abs_torque_sum": ("N·m", "Σ over the joints of max |τ|"),
    "friction_ratio_max": ("1", "max |F_t|/N while N ≥ threshold·M·g: the μ the plan needs"),
    "min_normal_force": ("N", "smallest N before take-off"),
    "zmp_force_threshold": ("1", "the threshold, a fraction of M·g"),
    "zmp_exit_time": ("s", "first instant the ZMP leaves the sole (empty: never)"),
    "zmp_exit_normal_ratio": ("1", "N/(M·g) at that instant"),
    "rms_torque": ("N·m", "per joint, √(∫τ²dt / t_to)"),
    "work": ("J", "per joint, ∫τ·q̇ dt"),
    "positive_work": ("J", "per joint, ∫max(τ·q̇, 0) dt"),
    "positive_work_total": ("J", "Σ over the joints of the positive work"),
    "flight_rotation": ("rad", "β = ω·t_flight of the paper's flight estimate"),
    "landing_attitude_error": ("rad", "the sole's angle to the ground at touchdown, joints held"),
    "landing_attitude_error_corrected": ("rad", "the same with eq. 39's ankle correction"),
    "landing_stable": ("", "the CoG's projection lies in the landed foot (estimate)"),
    "landing_margin": ("m", "its distance to the nearer edge of the foot"),
}

#: summary.json's ``landing`` (the paper's flight estimate of the take-off state).
LANDING_DOCS: dict[str, tuple[str, str]] = {
    "ankle_y": ("m", "ankle's horizontal position at touchdown (Table II)"),
    "ankle_x": ("m", "ankle's vertical position at touchdown"),
    "flight_time": ("s", "rise + fall"), "rise_time": ("s", "to the apex"),
    "fall_time": ("s", "from the apex"), "rotation": ("rad", "β, the body's rotation in flight"),
    "ankle_correction": ("rad", "the change of θ3 that lands the sole flat, +β"),
    "corrected_ankle_angle": ("rad", "θ3 at touchdown with the correction"),
    "toe_y": ("m", "the landed toe, horizontal"), "heel_y": ("m", "the landed heel"),
    "cog_y": ("m", "the CoG's projection at touchdown"),
    "stable": ("", "the CoG lies between heel and toe"),
    "stability_margin": ("m", "its distance to the nearer edge"),
    "com_ankle_distance": ("m", "l_CoM_Tob (eq. 26)"), "gamma_takeoff": ("rad", "γ(t_to) (eq. 27)"),
    "angular_velocity": ("rad/s", "ω (eq. 29)"),
    "inertia_takeoff": ("kg·m²", "I' about the CoM at take-off"),
}

#: summary.json's other top-level keys.
SUMMARY_DOCS: list[tuple[str, str, str]] = [
    ("method", "", "the planner"),
    ("success", "", "false when the planner failed (its last iterate is written)"),
    ("status", "", "the planner's status (ok, failed)"),
    ("message", "", "why it failed, naming the binding limit when it can"),
    ("verdict.ok", "", "every check of the plan's verdict holds (docs/verdict.md)"),
    ("verdict.violations[]", "", "one per failed check: check, where (phase, joint, t), value "
                                 "and limit (in unit), unit, message"),
    ("verdict.checked", "", "what was checked: phases and instants"),
    ("jumpopt_version", "", "the version that wrote the result"),
    ("problem_hash", "", "hash of the problem as loaded"),
    ("robot_fingerprint", "", "hash of the robot's physical content"),
    ("phases", "", "whole jumps: per phase durations; flight: duration, apex_height [m], "
                   "foot_rotation [rad], momentum_drift [kg·m²/s], touchdown {attitude_error "
                   "[rad], toe/heel heights [m], cog_margin [m], momentum, impact_impulse [N·s]}; "
                   "landing: peak and max |τ| [N·m], zmp_margin [m], friction_ratio_max, "
                   "min_normal_force [N]"),
    ("solver", "", "solver statistics: status, iterations, objective and its terms, "
                   "constraint_violation, times [s], warm_start, evaluation (graph, "
                   "expanded or compiled)"),
    ("details", "", "planner specific: the heuristic's CoM law; the optimizer's stages (each "
                    "stage's knots: scheme, t [s], q, qd, qdd, tau, and qdd_mid, tau_mid for "
                    "Hermite–Simpson), structure, refinement and warm_start "
                    "(the problem_hash of the result it started from, what of it the guess "
                    "took, its solution or its stage motions, and the predictor that moved that "
                    "solution in a sweep: the farther neighbour's problem_hash and the factor, "
                    "null for none; null: the heuristic's plan); the judged grid"),
    ("problem", "", "the problem as loaded, robot embedded (the fields above, SI, radians)"),
]

#: sweep.csv's own columns, before the result's flat row.
SWEEP_DOCS: list[tuple[str, str, str]] = [
    ("variant", "", "the planner variant"), ("point", "", "the point's index"),
    ("FIELD", "SI", "the swept value of each axis (angles in rad)"),
    ("outcome", "", "ok, violates, failed, error or crash (docs/sweeps.md)"),
    ("feasible", "", "the plan's verdict holds (outcome ok)"),
    ("reason", "", "the violations, the failure or the error"),
    ("warm_start", "", "the point whose result seeded this solve (empty: cold; its "
                       "`summary.json` names the predictor's second point, if any)"),
    ("solve_time", "s", "wall time of the planner's solve"),
    ("limits.torque_ratio", "1", "max |τ|/τ_max over joints and samples"),
    ("limits.velocity_ratio", "1", "max |q̇|/q̇_max"),
    ("limits.actuator_ratio", "1", "max |τ| over the actuator line (empty without actuators)"),
    ("limits.position_excess", "rad", "how far the plan leaves the position limits (0 inside)"),
]


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    def cell(text: str) -> str:
        return str(text).replace("|", "\\|").replace("\n", " ")

    return (["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            + ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows])


def _field_rows(rows: list[FieldDoc]) -> list[list[str]]:
    return [[f"`{r.path}`", r.type, r.unit, r.default, r.constraint, r.meaning] for r in rows]


def _documented(name: str, docs: dict[str, tuple[str, str]], what: str) -> tuple[str, str]:
    if name not in docs:
        raise KeyError(f"{what} {name!r} has no unit entry in jumpopt/reference.py")
    return docs[name]


def trajectory_rows() -> list[list[str]]:
    from .trajectory import CSV_COLUMNS, FOOT_COLUMNS

    rows = []
    for column in (*CSV_COLUMNS, *FOOT_COLUMNS, "phase"):
        prefix = column.split("_")[0] if column.startswith(("q_", "qd_", "qdd_", "tau_")) else column
        unit, meaning = _documented(prefix, COLUMN_DOCS, "trajectory.csv column")
        rows.append([f"`{column}`", unit, meaning])
    return rows


def metric_rows() -> list[list[str]]:
    from .flight import Landing
    from .metrics import Metrics

    rows = []
    for item in fields(Metrics):
        unit, meaning = _documented(item.name, METRIC_DOCS, "metric")
        suffix = (".ankle/.knee/.hip" if item.type == "JointValues" else
                  (".x/.y" if item.name == "takeoff_velocity" else ""))
        rows.append([f"`{item.name}{suffix}`", unit, meaning])
    for item in fields(Landing):
        unit, meaning = _documented(item.name, LANDING_DOCS, "landing key")
        rows.append([f"`landing.{item.name}`", unit, meaning])
    return rows + [[f"`{k}`", u, m] for k, u, m in SUMMARY_DOCS]


def comparison_rows() -> list[list[str]]:
    from .compare import HEADLINE

    rows = [["`plan`", "", "the variant's name"],
            ["every scalar of summary.json", "as above", "nested names joined with `.` "
             "(`peak_torque.ankle`, `landing.ankle_y`, `verdict.ok`, `solver.iterations`); "
             "the problem and details left out"]]
    rows += [[f"`gain.{c.key}`", "1" if c.better == "lower" else "SI (m)",
              f"gain of {c.label} over the baseline, "
              f"{'(|b| − |p|)/|b|' if c.better == 'lower' else 'the difference p − b'}: positive "
              "is better"] for c in HEADLINE if c.better is not None]
    return rows


def export_rows() -> list[list[str]]:
    from .planexport import COLUMNS, UNITS

    meanings = {"t": "time from the start of the push-off, k/rate", "phase": "pushoff, flight "
                "or landing", "q": "joint angle", "qd": "joint rate", "tau": "feed-forward "
                "joint torque (the plan's inverse dynamics)"}
    return [[f"`{c}`", UNITS[c], meanings[c.split("_")[0] if "_" in c else c]] for c in COLUMNS]


def markdown() -> str:
    """The text of docs/reference.md."""
    lines = [
        "# Reference: every field, column and key",
        "",
        "Generated by `python -m jumpopt.reference` from the schemas and the result writers; a "
        "test fails when this page is stale. Units are SI. Angle fields accept radians or "
        "strings such as `\"pi/18\"` or `\"10 deg\"`. Unknown keys are errors. A field path "
        "(sweeps' `axes[].field`, `overrides:`, `compare --variant`) joins nested names with `.` "
        "and indexes lists with `[k]`; a link may be named by its joint: "
        "`robot.links[knee].limits.torque`.",
        "",
        "## Problem files",
        "",
        "A problem file is YAML; `jumpopt init FILE` writes one with every field, `jumpopt "
        "validate FILE` checks it, and a built-in name (`jumpopt list`) may stand for one.",
        "",
        *_table(["field", "type", "unit", "default", "constraint", "meaning"],
                _field_rows(problem_fields())),
        "",
        "## Robot files",
        "",
        "`robot:` names a built-in robot (`miyadaira2018`), a robot file, or a URDF of a planar "
        "three-joint leg (`jumpopt.urdf`). A link (the foot's two parts and the three actuated "
        "links) has `length`, `com`, `mass`, `inertia`.",
        "",
        *_table(["field", "type", "unit", "default", "constraint", "meaning"],
                _field_rows(robot_fields())),
        "",
        "## Sweep files",
        "",
        *_table(["field", "type", "unit", "default", "constraint", "meaning"],
                _field_rows(sweep_fields())),
        "",
        "## `trajectory.csv`",
        "",
        "One row per sample, full float precision; joint columns for ankle, knee and hip "
        "(`q_ankle`, …). The foot and phase columns appear in whole-jump results.",
        "",
        *_table(["column", "unit", "meaning"], trajectory_rows()),
        "",
        "## `summary.json`",
        "",
        "Metrics of the push-off at the top level (as the planner sampled them; `compare` "
        "rewrites them on its dense grid), then the landing estimate and the other keys.",
        "",
        *_table(["key", "unit", "meaning"], metric_rows()),
        "",
        "## `comparison.csv`",
        "",
        "One row per plan of `jumpopt compare`.",
        "",
        *_table(["column", "unit", "meaning"], comparison_rows()),
        "",
        "## `sweep.csv`",
        "",
        "One row per point and variant, then every scalar of the point's summary.json (as "
        "`comparison.csv`).",
        "",
        *_table(["column", "unit", "meaning"], [[f"`{k}`", u, m] for k, u, m in SWEEP_DOCS]),
        "",
        "## `jumpopt export-plan` files",
        "",
        "The plan at a fixed rate from t = 0 to the end of its last phase (the last row at or "
        "before it), from the plan's own interpolant; a header (CSV: `# key: value` lines; JSON: "
        "`header`) names the robot and its fingerprint, the tilt [rad], the joint order, the "
        "units, the rate, the phases' spans [s], the PD gains `jumpopt simulate` uses by default "
        "and the plan's verdict.",
        "",
        *_table(["column", "unit", "meaning"], export_rows()),
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m jumpopt.reference",
                                     description="Write docs/reference.md, or check it.")
    parser.add_argument("--check", action="store_true",
                        help="exit 1 when the page differs from what the code generates")
    parser.add_argument("--out", default=str(PAGE), help="page to write (default docs/reference.md)")
    args = parser.parse_args(argv)
    return run(args)


def run(args: argparse.Namespace) -> int:
    text = markdown()
    path = Path(args.out) if args.out else PAGE
    if args.check:
        current = path.read_text(encoding="utf-8") if path.is_file() else ""
        if current != text:
            print(f"{path} is stale: regenerate it with `python -m jumpopt.reference`",
                  file=sys.stderr)
            return 1
        print(f"{path} is up to date")
        return 0
    from .fileio import write_text

    write_text(path, text)
    print(f"{path} written")
    return 0


if __name__ == "__main__":
    sys.exit(main())
