"""What a campaign's runs add up to: the success rate with its Wilson interval, the failures per
check, and the files ``robustness.json`` and ``robustness.csv``."""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

from ..fileio import rows_csv

#: z of a two-sided 95 % interval.
Z95 = 1.959963984540054
JSON_FILE = "robustness.json"
CSV_FILE = "robustness.csv"


def wilson_interval(successes: int, runs: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (``successes`` of ``runs``; 95 % by
    default): (p̂ + z²/2n ± z·√(p̂(1 − p̂)/n + z²/4n²)) / (1 + z²/n). Unlike p̂ ± z·√(p̂(1 − p̂)/n)
    it stays inside [0, 1] and does not collapse to a point at 0 or n successes."""
    if runs < 1 or not 0 <= successes <= runs:
        raise ValueError(f"need 0 ≤ successes ≤ runs and runs ≥ 1, got {successes} of {runs}")
    p = successes / runs
    denominator = 1.0 + z * z / runs
    centre = (p + z * z / (2 * runs)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / runs + z * z / (4 * runs * runs)) / denominator
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == runs else min(1.0, centre + half)
    return low, high


def summarize(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Success count, rate and 95 % Wilson interval; failure counts per check and per reason."""
    runs = len(records)
    passed = sum(1 for r in records if r["passed"])
    low, high = wilson_interval(passed, runs)
    checks = Counter(name for r in records for name in r["failed_checks"])
    reasons = Counter(r["reason"] if not r["reason"].startswith("error") else "error"
                      for r in records)
    return {"runs": runs, "successes": passed, "success_rate": passed / runs,
            "wilson95": [low, high], "failures_per_check": dict(sorted(checks.items())),
            "failures_per_reason": {k: reasons[k] for k in ("checks", "diverged", "error")
                                    if reasons[k]}}


def summary_columns(summary: dict[str, Any]) -> dict[str, Any]:
    """A campaign's :func:`summarize` as the flat columns of a comparison or sweep row."""
    return {"robustness.runs": summary["runs"], "robustness.success_rate": summary["success_rate"],
            "robustness.wilson95_low": summary["wilson95"][0],
            "robustness.wilson95_high": summary["wilson95"][1]}


def flat_row(record: dict[str, Any]) -> dict[str, Any]:
    """One run as a flat row: index, seed, passed, reason, failed checks, the perturbation's
    columns, the take-off and landing measures, and every check's value (``check.NAME``)."""
    row = {key: record[key] for key in ("index", "seed", "passed", "reason")}
    row["failed_checks"] = ";".join(record["failed_checks"])
    row.update(record["perturbation"])
    row.update({key: record[key] for key in ("takeoff_time", "takeoff_speed", "touchdown_pitch",
                                             "final_pitch", "stopped_by")})
    row.update({f"check.{name}": value for name, value in record["checks"].items()})
    return row


def _cell(value: Any) -> str:
    return "" if value is None else (repr(value) if isinstance(value, float) else str(value))


def csv_text(records: list[dict[str, Any]]) -> str:
    """The text of ``robustness.csv``: one :func:`flat_row` per run (empty cell: not reached)."""
    return rows_csv([flat_row(record) for record in records], _cell)
