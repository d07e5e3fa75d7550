"""export-plan: the plan on a controller's fixed-rate grid, equal to trajectory.csv where they meet."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest

from conftest import make_problem
from jumpopt.cli import main
from jumpopt.heuristic import plan_heuristic
from jumpopt.planexport import COLUMNS, export_plan
from jumpopt.result import PlanResult


def read_csv(path):
    lines = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    return list(csv.DictReader(io.StringIO("\n".join(lines))))


def test_export_equals_trajectory_csv_at_shared_instants(tmp_path, capsys):
    """At rate 200/t_to the grid falls on trajectory.csv's 201 samples."""
    folder = plan_heuristic(make_problem(tilt="pi/18")).write(tmp_path / "r")
    saved = PlanResult.read(folder)
    rate = 200 / float(saved.trajectory.t[-1])
    assert main(["export-plan", str(folder), "--rate", repr(rate), "--out",
                 str(tmp_path / "plan.csv")]) == 0
    rows = read_csv(tmp_path / "plan.csv")
    assert len(rows) == 201 and list(rows[0]) == list(COLUMNS)
    for block in ("q", "qd", "tau"):
        for k, joint in enumerate(("ankle", "knee", "hip")):
            exported = np.array([float(r[f"{block}_{joint}"]) for r in rows])
            assert np.allclose(exported, getattr(saved.trajectory, block)[:, k], rtol=1e-9,
                               atol=1e-9), (block, joint)
    header = (tmp_path / "plan.csv").read_text().splitlines()
    assert '# joints: ["ankle", "knee", "hip"]' in header
    assert any(line.startswith("# suggested PD gains") and '"kp [N·m/rad]": [20.0' in line
               for line in header)


def test_a_whole_jump_at_1_khz(tmp_path):
    plan = plan_heuristic(make_problem(phases=["pushoff", "flight"]))
    exported = export_plan(plan, 1000.0)
    end = float(plan.trajectory.t[-1])
    assert np.allclose(np.diff(exported.t), 1e-3) and exported.t[0] == 0.0
    assert end - 1e-3 < exported.t[-1] <= end
    takeoff = float(plan.trajectory.select("pushoff").t[-1])
    labels = np.array(exported.phase)
    assert set(labels[exported.t < takeoff]) == {"pushoff"} and set(labels[exported.t > takeoff]) \
        == {"flight"}
    assert np.all(np.isfinite(exported.q)) and np.all(np.isfinite(exported.tau))
    data = json.loads(exported.to_json())
    assert data["columns"] == list(COLUMNS) and len(data["rows"]) == len(exported.t)
    assert data["header"]["phases [s]"]["flight"] == [takeoff, end]


@pytest.mark.parametrize("rate", ["0", "-5", "200000", "nan"])
def test_a_rate_out_of_range_exits_2(tmp_path, capsys, rate):
    folder = plan_heuristic(make_problem()).write(tmp_path / "r")
    assert main(["export-plan", str(folder), "--rate", rate, "--out", str(tmp_path / "p.csv")]) == 2
    err = capsys.readouterr().err
    assert "--rate: " in err and "is not a controller rate: give 0 < HZ ≤ 100000" in err
    assert not (tmp_path / "p.csv").exists()
