"""Results written to a folder and read back; atomic writes; bad result folders."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import make_problem
from jumpopt.errors import ResultError
from jumpopt.fileio import atomic_path, write_text
from jumpopt.heuristic import plan_heuristic
from jumpopt.result import PlanResult
from jumpopt.trajectory import CSV_COLUMNS


@pytest.fixture(scope="module")
def result():
    return plan_heuristic(make_problem(tilt="pi/18", adjust_com_y=True))


def test_round_trip_is_exact(tmp_path, result):
    result.write(tmp_path / "r")
    back = PlanResult.read(tmp_path / "r")
    for name, column in result.trajectory.columns().items():
        assert np.array_equal(back.trajectory.columns()[name], column), name
    assert back.metrics == result.metrics
    assert back.landing == result.landing
    assert back.problem == result.problem
    assert back.summary() == result.summary()


def test_files_have_the_documented_layout(tmp_path, result):
    result.write(tmp_path / "r")
    header = (tmp_path / "r" / "trajectory.csv").read_text().splitlines()[0]
    assert header.split(",") == list(CSV_COLUMNS)
    assert header == ("t,q_ankle,q_knee,q_hip,qd_ankle,qd_knee,qd_hip,qdd_ankle,qdd_knee,qdd_hip,"
                      "tau_ankle,tau_knee,tau_hip,com_x,com_y,com_vx,com_vy,zmp_y,momentum,"
                      "grf_normal,grf_tangential")
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    for key in ("method", "problem", "takeoff_time", "takeoff_velocity", "momentum_takeoff",
                "zmp_margin", "zmp_margin_paper", "peak_torque", "peak_velocity",
                "peak_acceleration", "landing", "friction_ratio_max"):
        assert key in summary, key
    assert set(summary["peak_torque"]) == {"ankle", "knee", "hip"}
    assert set(summary["landing"]) >= {"ankle_y", "flight_time", "rotation", "ankle_correction"}
    assert summary["problem"]["tilt"] == pytest.approx(math.pi / 18)
    assert summary["problem"]["robot"]["name"] == "miyadaira2018"


def test_a_failed_write_leaves_the_old_file(tmp_path):
    target = tmp_path / "file.txt"
    write_text(target, "old content")
    with pytest.raises(RuntimeError), atomic_path(target) as temporary:
        temporary.write_text("half of the new")
        raise RuntimeError("crash in the middle")
    assert target.read_text() == "old content"
    assert [p.name for p in tmp_path.iterdir()] == ["file.txt"]


def test_missing_files_are_named(tmp_path, result):
    with pytest.raises(ResultError, match="result folder not found"):
        PlanResult.read(tmp_path / "nowhere")
    folder = result.write(tmp_path / "r")
    (folder / "trajectory.csv").unlink()
    with pytest.raises(ResultError, match=r"trajectory\.csv: missing"):
        PlanResult.read(folder)


@pytest.mark.parametrize("name, content, message", [
    ("summary.json", "{not json", r"summary\.json: not valid JSON"),
    ("summary.json", "{}", r"summary\.json: method: missing"),
    ("trajectory.csv", "", r"trajectory\.csv: empty file"),
    ("trajectory.csv", "a,b\n1,2\n3,4\n", r"trajectory\.csv: unexpected columns"),
    ("trajectory.csv", ",".join(CSV_COLUMNS) + "\n1,2\n", r"trajectory\.csv: needs at least two"),
    ("trajectory.csv", ",".join(CSV_COLUMNS) + "\n" + "x," * 20 + "1\n" + "1," * 20 + "1\n",
     r"trajectory\.csv: a row is incomplete or holds a non-number"),
])
def test_corrupt_files_are_named(tmp_path, result, name, content, message):
    folder = result.write(tmp_path / "r")
    (folder / name).write_text(content)
    with pytest.raises(ResultError, match=message):
        PlanResult.read(folder)


def test_flat_row_has_every_scalar(result):
    row = result.flat_row()
    assert row["peak_torque.ankle"] == result.metrics.peak_torque.ankle
    assert row["landing.ankle_y"] == result.landing.ankle_y
    assert row["method"] == "heuristic" and "problem" not in row
    assert all(not isinstance(v, dict | list) for v in row.values())


def test_standard_variants_apply_to_a_problem(result):
    from jumpopt.variants import STANDARD_VARIANTS

    problems = {v.name: v.apply(result.problem) for v in STANDARD_VARIANTS}
    assert problems["heuristic"].adjust_com_y is False
    assert problems["heuristic_adjusted"].adjust_com_y is True
    assert problems["optimized"].method == "collocation"
