"""The output folder of a sweep: one record per point as it finishes, resumable, and its table.

Layout of ``DIR``::

    sweep.json                          the sweep (axes, variants, base problem) and its digest
    points/<variant>/<index>/           one folder per point and variant:
        trajectory.csv, summary.json    the PlanResult (absent when the planner raised an error),
        solution.json                   and the optimizer's NLP solution (warm starts its neighbours)
        point.json                      the sweep's record: outcome, reason, warm start, time, row
    sweep.csv                           one row per point and variant (see SweepResult.rows)
    figures/*.png, report.md            written by jumpopt.sweep.report

Each point's folder is written whole and renamed into place (``point.json`` last in it), so a point
is done exactly when its ``point.json`` exists. On a restart :meth:`SweepStore.open` checks that
``DIR`` holds the same sweep (the whole specification: axes, variants and their overrides,
``simulate``, every point's problem; a difference is refused, naming what changed), removes the
partial folders of points that were in flight and the leftovers of interrupted writes, and reports
the done ones, which are skipped. A done point whose result files are damaged (they do not match
the digest in their ``summary.json``) runs again, as do points whose worker crashed (``crash``).
"""

from __future__ import annotations

import json
import math
import shutil
from collections import Counter
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..errors import ProblemError, ResultError
from ..fileio import (
    atomic_folder,
    is_leftover,
    json_text,
    remove_leftovers,
    rows_csv,
    write_json,
    write_new,
    write_text,
)
from ..result import (
    SOLUTION_FILE,
    SUMMARY_FILE,
    TRAJECTORY_FILE,
    PlanResult,
    check_summary,
    check_trajectory,
)
from ..sim import SIMULATION_FILE
from .spec import Sweep

MANIFEST_FILE = "sweep.json"
RECORD_FILE = "point.json"
TABLE_FILE = "sweep.csv"
#: Outcomes of a point. ``ok``: planned, and the plan's verdict holds (every check of
#: :mod:`jumpopt.verdict`: joint limits, actuator envelope, friction, ZMP, N ≥ 0, flight and
#: touchdown); ``violates``: planned, but the plan violates a check (the reason lists them);
#: ``failed``: the planner returned ``success=False`` (infeasible, solver failure); ``error``: the
#: planner rejected the problem (a ProblemError, e.g. an unreachable posture); ``crash``: anything
#: else went wrong in the worker (recorded with its traceback, retried on a restart).
OUTCOMES = ("ok", "violates", "failed", "error", "crash")
#: Outcomes whose result may seed a neighbour's solve (warm start).
USABLE = ("ok", "violates")


@dataclass(frozen=True)
class PointRecord:
    """What the sweep knows about one (variant, point) task.

    ``values``: the swept values by field path (SI, angles in rad); ``warm_start``: the index of
    the point whose result seeded this solve (None: cold start); ``solve_time`` [s]: wall time of
    the planner's ``solve`` in the worker; ``limits``: the largest fraction of the robot's torque
    and speed limits the plan uses (``torque_ratio``, ``velocity_ratio``, > 1 means over the limit)
    and how far it leaves the position limits (``position_excess`` [rad]); ``row``: the result's
    :meth:`~jumpopt.result.PlanResult.flat_row` (empty without a result); ``worker``: host and pid.
    """

    variant: str
    point: int
    values: dict[str, Any]
    outcome: str
    reason: str = ""
    warm_start: int | None = None
    solve_time: float | None = None
    limits: dict[str, float | None] = field(default_factory=dict)
    row: dict[str, Any] = field(default_factory=dict)
    worker: dict[str, Any] = field(default_factory=dict)

    @property
    def feasible(self) -> bool:
        """Planned successfully, and the plan's verdict holds (:mod:`jumpopt.verdict`)."""
        return self.outcome == "ok"

    def table_row(self) -> dict[str, Any]:
        """One row of ``sweep.csv``: identity, swept values, outcome, limits, then the flat result."""
        return {"variant": self.variant, "point": self.point, **self.values,
                "outcome": self.outcome, "feasible": self.feasible, "reason": self.reason,
                "warm_start": self.warm_start, "solve_time": self.solve_time,
                **{f"limits.{k}": v for k, v in self.limits.items()}, **self.row}

    def to_data(self) -> dict[str, Any]:
        """The record as plain data (``point.json``): its fields by name, the dicts as they are
        (:func:`dataclasses.asdict` would deep-copy them: 0.5 ms a point in the sweep's
        process, for the same text)."""
        return {item.name: getattr(self, item.name) for item in fields(self)}

    @classmethod
    def from_data(cls, data: dict[str, Any], source: str) -> PointRecord:
        try:
            record = cls(**data)
        except TypeError as exc:
            raise ResultError(f"{source}: malformed point record ({exc})") from None
        if record.outcome not in OUTCOMES:
            raise ResultError(f"{source}: unknown outcome {record.outcome!r}")
        return record


@dataclass(frozen=True)
class SweepResult:
    """All records of a sweep, with a table view; ``folder`` holds the result folders."""

    sweep: Sweep
    folder: Path
    records: dict[tuple[str, int], PointRecord]

    def rows(self) -> list[dict[str, Any]]:
        """One flat row per task, in the sweep's task order (missing tasks left out)."""
        return [self.records[key].table_row() for key in self.sweep.tasks() if key in self.records]

    def to_csv(self) -> str:
        """The table as CSV: the union of the rows' columns, floats at full precision."""
        rows = self.rows()
        return rows_csv(rows, _cell)

    def counts(self) -> Counter[str]:
        """Number of tasks per outcome."""
        return Counter(record.outcome for record in self.records.values())

    @property
    def complete(self) -> bool:
        """Every task has a record that is not a crash."""
        return all(key in self.records and self.records[key].outcome != "crash"
                   for key in self.sweep.tasks())

    def plan_result(self, variant: str, point: int) -> PlanResult:
        """The :class:`PlanResult` of one task, read from its folder."""
        return PlanResult.read(point_folder(self.folder, self.sweep, variant, point))

    def series(self, variant: str, column: str) -> dict[tuple[Any, ...], list[tuple[Any, Any]]]:
        """Values of ``column`` along the first axis for ``variant``, one list of
        (first-axis value, value) per combination of the other axes' values, in axis order
        (one list for ``zip``, whose axes move together).

        The value is None where the task is missing or not usable (failed, error, crash): a
        failed solve's last iterate is never reported as a result.
        """
        out: dict[tuple[Any, ...], list[tuple[Any, Any]]] = {}
        for index in range(self.sweep.point_count):
            values = list(self.sweep.values(index).values())
            record = self.records.get((variant, index))
            value = (record.table_row().get(column)
                     if record is not None and record.outcome in USABLE else None)
            others = () if self.sweep.combine == "zip" else tuple(values[1:])
            out.setdefault(others, []).append((values[0], value))
        return out

    def variation(self, variant: str, column: str) -> dict[tuple[Any, ...], float]:
        """(max − min)/min of |column| along the first axis, in % (the paper's torque-variation
        measure), per combination of the other axes; NaN where a point is missing or failed."""
        out = {}
        for others, pairs in self.series(variant, column).items():
            magnitudes = [abs(v) if isinstance(v, int | float) else math.nan for _, v in pairs]
            if any(map(math.isnan, magnitudes)):
                out[others] = math.nan
            else:
                out[others] = 100.0 * (max(magnitudes) - min(magnitudes)) / min(magnitudes)
        return out


def _cell(value: Any) -> str:
    """A CSV cell: floats at full precision (numpy scalars as plain numbers), NaN and None empty."""
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, float | np.floating):
        return repr(float(value)) if math.isfinite(value) else ""
    if isinstance(value, np.integer):
        return str(int(value))
    return str(value)


#: Outcomes whose point folder holds the result files (``trajectory.csv``, ``summary.json``).
_WITH_FILES = ("ok", "violates", "failed")
#: Entries of ``sweep.json`` that must be equal to resume (``source`` may differ: another cwd).
_SPEC_KEYS = ("combine", "axes", "variants", "simulate", "points", "base_problem", "digest")


def spec_changes(stored: dict[str, Any], sweep: Sweep) -> list[str]:
    """What differs between a stored ``sweep.json`` and ``sweep`` (empty: the same sweep)."""
    current = json.loads(json_text(sweep.describe()))
    changed = []
    for key in _SPEC_KEYS:
        if key not in stored:
            continue
        old, new = stored[key], current[key]
        if old == new:
            continue
        if key == "variants":
            names = [v.get("name") for v in old if isinstance(v, dict)] \
                if isinstance(old, list) else old
            changes = [f"variant {v['name']!r} overrides {_short(v['overrides'])}" for v in new
                       if v not in old]
            changed.append(f"variants: was {_short(names)}" + (
                f", now {'; '.join(changes)}" if changes else f", now {[v['name'] for v in new]}"))
        elif key == "digest":
            if not changed:
                changed.append("the problems of the points (the base problem or its robot)")
        elif key == "base_problem":
            keys = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k)) \
                if isinstance(old, dict) else ["base_problem"]
            changed.append(f"base problem: {', '.join(keys)}")
        else:
            changed.append(f"{key}: was {_short(old)}, now {_short(new)}")
    return changed


def _short(value: Any, limit: int = 120) -> str:
    text = json.dumps(value) if not isinstance(value, str) else value
    return text if len(text) <= limit else text[:limit] + "…"


def _leftover(entry: Path) -> bool:
    """A temporary file of an interrupted write (jumpopt's own, or of the manifest or table)."""
    return is_leftover(entry) or entry.name.startswith((f".{MANIFEST_FILE}.", f".{TABLE_FILE}."))


def _remove_own_leftovers(folder: Path) -> None:
    if folder.is_dir():
        for entry in folder.iterdir():
            if _leftover(entry) and entry.is_file():
                entry.unlink()
        remove_leftovers(folder)


def _intact(where: Path, record: PointRecord) -> bool:
    """Whether a done point's result files are whole: both present, and the trajectory the one
    its summary records (damaged points run again)."""
    if record.outcome not in _WITH_FILES:
        return True
    try:
        summary_text = (where / SUMMARY_FILE).read_text(encoding="utf-8")
        summary = json.loads(summary_text)
        check_summary(summary, str(where / SUMMARY_FILE))
        check_trajectory(summary, (where / TRAJECTORY_FILE).read_text(encoding="utf-8"),
                         str(where / TRAJECTORY_FILE))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, ResultError):
        return False
    return True


def point_folder(folder: Path, sweep: Sweep, variant: str, point: int) -> Path:
    """``folder/points/<variant>/<index>``, the index zero-padded to the sweep's size."""
    width = max(4, len(str(sweep.point_count - 1)))
    return folder / "points" / variant / f"{point:0{width}d}"


@dataclass
class SweepStore:
    """Reads and writes one sweep's output folder (see the module docstring)."""

    folder: Path
    sweep: Sweep
    done: dict[tuple[str, int], PointRecord]

    @classmethod
    def open(cls, folder: str | Path, sweep: Sweep) -> SweepStore:
        """Open ``folder`` for ``sweep``: create it, or resume the same sweep in it.

        Raises :class:`ProblemError` when the folder holds something else (another sweep, or
        files that are not a sweep's).
        """
        folder = Path(folder)
        manifest = folder / MANIFEST_FILE
        if manifest.is_file():
            try:
                stored = json.loads(manifest.read_text(encoding="utf-8"))
            except (json.JSONDecodeError, UnicodeDecodeError):
                raise ProblemError(f"{manifest}: not valid JSON; remove the folder or choose "
                                   "another --out") from None
            changed = spec_changes(stored, sweep) if isinstance(stored, dict) else ["sweep.json"]
            if changed:
                raise ProblemError(
                    f"{folder}: holds the results of a different sweep "
                    f"({stored.get('name') if isinstance(stored, dict) else None!r}); changed: "
                    f"{'; '.join(changed)}. Choose another --out folder, or remove it to start "
                    "again")
        elif folder.exists() and not folder.is_dir():
            raise ProblemError(f"{folder}: exists and is not a folder; choose another --out")
        elif folder.exists() and any(not _leftover(e) for e in folder.iterdir()):
            raise ProblemError(f"{folder}: exists and is not a sweep folder (no {MANIFEST_FILE}); "
                               "choose another --out folder")
        else:
            _remove_own_leftovers(folder)
            write_json(manifest, {**sweep.describe(), "jumpopt_version": __version__})
        store = cls(folder=folder, sweep=sweep, done={})
        store.done = store._scan(tidy=True)
        return store

    def _scan(self, tidy: bool) -> dict[tuple[str, int], PointRecord]:
        """The done records; with ``tidy``, removes the partial folders of points that were in
        flight when the sweep stopped (or crashed), so that they run again."""
        done = {}
        for variant, point in self.sweep.tasks():
            where = point_folder(self.folder, self.sweep, variant, point)
            if not where.is_dir():
                continue
            record_path = where / RECORD_FILE
            if record_path.is_file():
                try:
                    record = PointRecord.from_data(json.loads(record_path.read_text("utf-8")),
                                                   str(record_path))
                except (json.JSONDecodeError, UnicodeDecodeError, ResultError):
                    record = None
                if record is not None and record.outcome != "crash" and _intact(where, record):
                    done[(variant, point)] = record
                    continue
            if tidy:
                shutil.rmtree(where)
        if tidy:
            _remove_own_leftovers(self.folder)
            for variant in self.sweep.variants:
                remove_leftovers(self.folder / "points" / variant.name)
            for stale in self.folder.glob(f".{TABLE_FILE}.*"):
                stale.unlink()
        return done

    def folder_of(self, variant: str, point: int) -> Path:
        return point_folder(self.folder, self.sweep, variant, point)

    def save(self, record: PointRecord, answer: dict[str, Any]) -> None:
        """Write one finished task: the result files whose texts ``answer`` holds (a worker's
        answer: ``trajectory.csv``, ``solution.json``, ``summary.json``, in the order of
        :meth:`PlanResult.write`), then the record (last)."""
        where = self.folder_of(record.variant, record.point)
        files = answer.get("files") or {}
        with atomic_folder(where, lambda _: True, "sweep point") as temporary:
            for name in (TRAJECTORY_FILE, SOLUTION_FILE, SIMULATION_FILE, SUMMARY_FILE):
                if files.get(name) is not None:
                    write_new(temporary / name, files[name])
            write_new(temporary / RECORD_FILE, json_text(record.to_data()))
        if record.outcome != "crash":
            self.done[(record.variant, record.point)] = record

    def result_texts(self, variant: str, point: int) -> dict[str, str | None]:
        """The texts of a done task's result files by name (None for a missing
        ``solution.json``), as a worker's answer holds them (to send a warm start as plain data)."""
        where = self.folder_of(variant, point)
        return {name: (where / name).read_text(encoding="utf-8") if (where / name).is_file()
                else None for name in (TRAJECTORY_FILE, SOLUTION_FILE, SUMMARY_FILE)}

    def result(self) -> SweepResult:
        """The sweep's records so far (done tasks and crashes) as a :class:`SweepResult`."""
        records = dict(self.done)
        for key in self.sweep.tasks():
            record_path = self.folder_of(*key) / RECORD_FILE
            if key not in records and record_path.is_file():
                records[key] = PointRecord.from_data(json.loads(record_path.read_text("utf-8")),
                                                     str(record_path))
        return SweepResult(sweep=self.sweep, folder=self.folder, records=records)

    def write_table(self, result: SweepResult) -> Path:
        """Write ``sweep.csv`` (atomically); return its path."""
        path = self.folder / TABLE_FILE
        write_text(path, result.to_csv())
        return path


def read_sweep(folder: str | Path, sweep: Sweep) -> SweepResult:
    """The records of ``sweep`` saved in ``folder`` (e.g. to redraw figures without running)."""
    folder = Path(folder)
    manifest = folder / MANIFEST_FILE
    if not manifest.is_file():
        raise ResultError(f"{folder}: not a sweep folder (no {MANIFEST_FILE})")
    try:
        digest = json.loads(manifest.read_text(encoding="utf-8")).get("digest")
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise ResultError(f"{manifest}: not valid JSON") from None
    if digest != sweep.digest():
        raise ResultError(f"{folder}: holds a different sweep (digest {digest}, expected "
                          f"{sweep.digest()})")
    store = SweepStore(folder=folder, sweep=sweep, done={})
    store.done = store._scan(tidy=False)
    return store.result()
