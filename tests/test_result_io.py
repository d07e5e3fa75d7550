"""Results written to a folder and read back; atomic writes; bad result folders."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import make_problem
from jumpopt.errors import ResultError
from jumpopt.fileio import atomic_path, write_text
from jumpopt.heuristic import plan_heuristic
from jumpopt.result import PlanResult
from jumpopt.trajectory import CSV_COLUMNS, FOOT_COLUMNS, Trajectory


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
    ("summary.json", "[" * 100_000, r"summary\.json: not valid JSON \(depth limit exceeded"),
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


def test_flat_row_from_the_summary_a_writer_has_is_the_flat_row(result):
    """A sweep's worker builds the row from the summary it wrote: the same row, and the summary
    stays as it was written."""
    summary = result.summary()
    written = dict(summary)
    assert result.flat_row(summary) == result.flat_row()
    assert summary == written and "trajectory.sha256" not in result.flat_row(summary)


def test_standard_variants_apply_to_a_problem(result):
    from jumpopt.variants import STANDARD_VARIANTS

    problems = {v.name: v.apply(result.problem) for v in STANDARD_VARIANTS}
    assert problems["heuristic"].adjust_com_y is False
    assert problems["heuristic_adjusted"].adjust_com_y is True
    assert problems["optimized"].method == "collocation"


def _csv_writer_text(trajectory: Trajectory) -> str:
    """trajectory.csv as Python's csv writer gives it (the reference of :meth:`Trajectory.to_csv`)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    foot, phase = trajectory.foot is not None, trajectory.phase is not None
    writer.writerow([*CSV_COLUMNS, *(FOOT_COLUMNS if foot else ()), *(["phase"] if phase else [])])
    columns = trajectory.columns()
    for k in range(len(trajectory)):
        row = [repr(float(columns[name][k])) for name in CSV_COLUMNS]
        row += [repr(float(v)) for v in trajectory.foot[k]] if foot else []
        writer.writerow(row + ([trajectory.phase[k]] if phase else []))
    return buffer.getvalue()


@settings(max_examples=60, deadline=None)
@given(count=st.integers(0, 4), seed=st.integers(0, 2**32 - 1), foot=st.booleans(),
       labels=st.none() | st.lists(st.text(st.sampled_from(["a", "é", " ", ",", "\"", "\r", "\n"]),
                                           max_size=4), min_size=1, max_size=3))
def test_the_csv_text_is_the_csv_writers(count, seed, foot, labels):
    """to_csv joins the fields itself; the text is the csv module's, NaN, infinities, tiny and huge
    floats and phase labels that need quoting (commas, quotes, line breaks) included."""
    rng = np.random.default_rng(seed)
    special = np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 1e-300, 1e300, 5e-324])

    def block(*shape):
        values = rng.normal(size=shape) * 10.0 ** rng.integers(-20, 20, size=shape)
        mask = rng.random(shape) < 0.2
        return np.where(mask, rng.choice(special, size=shape), values)

    phase = None if labels is None else tuple(labels[k % len(labels)] for k in range(count))
    trajectory = Trajectory(
        t=block(count), q=block(count, 3), qd=block(count, 3), qdd=block(count, 3),
        tau=block(count, 3), com=block(count, 2), com_velocity=block(count, 2),
        zmp_y=block(count), momentum=block(count), grf_normal=block(count),
        grf_tangential=block(count), foot=block(count, 3) if foot else None, phase=phase)
    assert trajectory.to_csv() == _csv_writer_text(trajectory)


def _warm(x, structure="s", **solution):
    from jumpopt.result import WarmStart

    values = {"x": x, "lam_g": [2 * v for v in x], "lam_x": [-v for v in x],
              "structure": structure, "initial_structure": structure, **solution}
    return WarmStart(method="collocation", success=True, phases=("pushoff",), stages={},
                     solution=values, problem_hash=f"hash of {x}")


def test_a_warm_start_extrapolates_primal_and_duals_along_the_secant():
    near, far = _warm([1.0, 2.0]), _warm([0.5, 2.5])
    moved = near.extrapolated(far, 2.0)
    assert moved.solution["x"] == [2.0, 1.0]
    assert moved.solution["lam_g"] == [4.0, 2.0] and moved.solution["lam_x"] == [-2.0, -1.0]
    assert moved.solution["structure"] == "s" and moved.problem_hash == near.problem_hash
    assert moved.predictor == {"problem_hash": far.problem_hash, "factor": 2.0}
    assert near.predictor is None and near.solution["x"] == [1.0, 2.0]


def test_a_warm_start_does_not_extrapolate_across_nlps():
    near = _warm([1.0, 2.0])
    for far in (_warm([1.0, 2.0], structure="other"), _warm([1.0, 2.0, 3.0]),
                _warm([1.0, 2.0], initial_structure="other")):
        assert near.extrapolated(far, 1.0) is near
    assert near.extrapolated(near, math.nan) is near
    assert near.extrapolated(dataclasses.replace(near, solution=None), 1.0) is near
