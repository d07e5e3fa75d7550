"""Sweeps: expansion and validation, worker processes (spawn), resumption, failures, Dask, figures."""

from __future__ import annotations

import concurrent.futures
import csv
import io
import json
import math
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import yaml

from conftest import PROBLEMS, REPO
from jumpopt.cli import main
from jumpopt.errors import ProblemError
from jumpopt.result import PlanResult
from jumpopt.sweep import is_angle_field, load_sweep, run_sweep, sweep_from_data
from jumpopt.sweep.pools import WorkerPool, worker_pool
from jumpopt.sweep.runner import (
    ContinuationScheduler,
    _drive,
    _in_flight,
    _NoBar,
    predictor_factor,
    worker_environment,
)
from jumpopt.sweep.store import RECORD_FILE, PointRecord, SweepStore

ROBOT = str(PROBLEMS / "robots" / "miyadaira2018.yaml")
HEURISTICS = ["heuristic", "heuristic_adjusted"]
#: Columns that depend on scheduling or on the machine, not on the problem.
RUN_COLUMNS = {"warm_start", "solve_time"}


def sweep_data(axes, variants=None, **fields):
    # balance judged while the ground carries 20 % of the weight: the paper's heuristic plans keep
    # their ZMP on the sole then (at the default 10 % they violate it, as the verdict test shows)
    base = {"name": "t", "robot": ROBOT, "takeoff_velocity": 0.5,
            "metrics": {"zmp_force_threshold": 0.2}}
    data = {"name": "t", "base": base, "axes": axes, **fields}
    if variants is not None:
        data["variants"] = variants
    return data


def write_sweep(tmp_path, data, name="sweep.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def table(folder):
    return list(csv.DictReader(io.StringIO((folder / "sweep.csv").read_text())))


def comparable(rows):
    return [{k: v for k, v in row.items() if k not in RUN_COLUMNS} for row in rows]


# -- the sweep file ----------------------------------------------------------------------------
def test_paper_tilt_file_expands_to_41_tilts_and_three_variants():
    sweep = load_sweep(PROBLEMS / "sweeps" / "paper_tilt.yaml")
    assert sweep.point_count == 41 and [v.name for v in sweep.variants] == [
        "heuristic", "heuristic_adjusted", "optimized"]
    assert np.allclose(sweep.axes[0].values, np.linspace(-math.pi / 18, math.pi / 18, 41),
                       rtol=0, atol=1e-15)
    assert sweep.axes[0].angle
    adjusted = sweep.problems[("heuristic_adjusted", 40)]
    assert adjusted.adjust_com_y and adjusted.tilt == pytest.approx(math.pi / 18, abs=1e-15)
    assert sweep.problems[("optimized", 0)].method == "collocation"
    assert len(sweep.tasks()) == 123


def test_tilt_speed_file_is_a_full_grid():
    sweep = load_sweep(PROBLEMS / "sweeps" / "tilt_speed.yaml")
    assert sweep.point_count == 21 * 10
    speeds = sorted({p.takeoff_velocity for (v, _), p in sweep.problems.items() if v == "heuristic"})
    assert speeds == pytest.approx(np.linspace(0.3, 1.2, 10).tolist())
    assert sweep.values(11) == {"tilt": pytest.approx(-math.pi / 18 + math.pi / 180),
                                "takeoff_velocity": pytest.approx(0.4)}


def test_optimizer_tilt_file_names_an_inline_variant():
    sweep = load_sweep(PROBLEMS / "sweeps" / "optimizer_tilt.yaml")
    assert [v.name for v in sweep.variants] == ["optimized", "optimized_adjusted"]
    adjusted = sweep.problems[("optimized_adjusted", 0)]
    assert adjusted.method == "collocation" and adjusted.adjust_com_y
    assert adjusted.target_com_y == pytest.approx(-0.04508, abs=1e-5)      # Table II, φ = −π/18


def test_ranges_by_step_angles_in_degrees_and_zip():
    sweep = sweep_from_data(sweep_data(
        [{"field": "tilt", "values": {"start": "-10 deg", "stop": "10 deg", "step": "5 deg"}},
         {"field": "takeoff_velocity", "values": [0.4, 0.5, 0.6, 0.7, 0.8]}],
        variants=["heuristic"], combine="zip"), "zip.yaml")
    assert sweep.point_count == 5
    assert list(sweep.axes[0].values) == pytest.approx(np.radians([-10, -5, 0, 5, 10]).tolist())
    assert [sweep.problems[("heuristic", k)].takeoff_velocity for k in range(5)] == [
        0.4, 0.5, 0.6, 0.7, 0.8]
    assert sweep.chain("heuristic", 3) == (("heuristic",), 3)


def test_angle_fields_are_found_through_the_schema():
    assert is_angle_field("tilt") and is_angle_field("final_hip_angle")
    assert is_angle_field("robot.links[2].limits.position[1]")
    assert not is_angle_field("takeoff_velocity")
    assert not is_angle_field("robot.links[0].limits.torque")
    assert not is_angle_field("collocation.knots")


def test_a_list_axis_over_a_nested_field_and_an_inline_variant():
    sweep = sweep_from_data(sweep_data(
        [{"field": "robot.links[1].limits.torque", "values": [1.0, 2.0]}],
        variants=[{"name": "paper", "overrides": {"evaluation.mode": "paper"}}]), "nested.yaml")
    assert [sweep.problems[("paper", k)].robot.links[1].limits.torque for k in (0, 1)] == [1.0, 2.0]
    assert sweep.problems[("paper", 0)].evaluation.mode == "paper"


@pytest.mark.parametrize("changes, message", [
    ({"axes": [{"field": "tlit", "values": [0.0]}]},
     r"sweep\.yaml: axes\[0\]\.field: unknown field path 'tlit': no field 'tlit'"),
    ({"axes": [{"field": "robot.links[5].mass", "values": [0.1]}]},
     r"axes\[0\]\.field: unknown field path 'robot\.links\[5\]\.mass': no item \[5\]"),
    ({"axes": [{"field": "tilt", "values": []}]},
     r"sweep\.yaml: axes\[0\]\.values: the axis 'tilt' is empty"),
    ({"axes": [{"field": "tilt", "values": {"start": 0, "stop": 0.1, "num": 0}}]},
     r"axes\[0\]\.values\.num: the axis is empty: num must be at least 1"),
    ({"axes": [{"field": "tilt", "values": {"start": 0.1, "stop": 0, "step": 0.05}}]},
     r"axes\[0\]\.values\.step: the axis is empty: step 0\.05 does not lead"),
    ({"axes": [{"field": "takeoff_velocity", "values": [0.5, -1.0]}]},
     r"axes\[0\]\.values\[1\] = -1\.0: takeoff_velocity: must be > 0"),
    ({"axes": [{"field": "tilt", "values": ["5 deg", "100 deg"]}]},
     r"axes\[0\]\.values\[1\] = '100 deg': tilt: .* is not a tilt a foot can stand on"),
    ({"axes": [{"field": "takeoff_velocity", "values": {"start": "pi/18", "stop": 1, "num": 3}}]},
     r"axes\[0\]\.values\.start: must be a finite number \(this field is not an angle"),
    ({"axes": [{"field": "tilt", "values": {"start": 0, "stop": 1}}]},
     r"axes\[0\]\.values: a range needs the keys start, stop and num"),
    ({"axes": [{"field": "tilt", "values": 0.1}]}, r"axes\[0\]\.values: must be a list of values or a range"),
    ({"axes": []}, r"sweep\.yaml: axes: List should have at least 1 item"),
    ({"axes": [{"field": "tilt", "values": [0.0]}, {"field": "tilt", "values": [0.1]}]},
     r"axes\[1\]\.field: 'tilt' is already swept"),
    ({"axes": [{"field": "adjust_com_y", "values": [True]}], "variants": None},
     r"axes\[0\]\.field: 'adjust_com_y' is set by variant 'heuristic'"),
    ({"combine": "zip", "axes": [{"field": "tilt", "values": [0.0, 0.1]},
                                 {"field": "com_y", "values": [-0.05]}]},
     r"combine: zip needs axes of equal length, got tilt: 2, com_y: 1"),
    ({"axes": [{"field": "tilt", "values": [0.0, "10 deg"]},
               {"field": "com_y", "values": [-0.05, -0.133]}]},
     r"point 3 \(tilt = '10 deg', com_y = -0\.133\): com_y = -0\.133 m lies outside the foot"),
    ({"variants": ["heuristics"]}, r"variants\[0\]: unknown variant 'heuristics'"),
    ({"variants": ["heuristic", {"name": "heuristic", "overrides": {}}]},
     r"variants: names must be unique"),
    ({"variants": [{"name": "a/b", "overrides": {}}]}, r"variants\[0\]: name: 'a/b' must use only"),
    ({"variants": [{"name": "x", "overrides": {"com_y": 0.02}}]},
     r"point 0 \(tilt = 0\.0\): variant 'x': com_y = 0\.02 m lies outside the foot"),
    ({"axis": []}, r"sweep\.yaml: axis: unknown key"),
    ({"base": 3}, r"sweep\.yaml: base: must be the path of a problem file .* or a problem mapping"),
    ({"base": {"robot": ROBOT, "takeoff_velocity": 0.5, "tilt": "x"}},
     r"sweep\.yaml: base: tilt: angle 'x' is not understood"),
    ({"base": "missing.yaml"}, r"sweep\.yaml: base: .*missing\.yaml: problem file not found"),
])
def test_bad_sweep_files_exit_2_with_one_message_before_any_work(tmp_path, capsys, changes,
                                                                 message):
    data = sweep_data([{"field": "tilt", "values": [0.0]}], variants=["heuristic"])
    data.update(changes)
    if data.get("variants") is None:
        data.pop("variants", None)
    out = tmp_path / "out"
    code = main(["sweep", str(write_sweep(tmp_path, data)), "--out", str(out), "--quiet"])
    _, err = capsys.readouterr()
    assert code == 2
    assert err.startswith("jumpopt: error: ") and err.count("\n") == 1, err
    assert __import__("re").search(message, err), err
    assert not out.exists()


def test_a_folder_holding_another_sweep_is_refused(tmp_path):
    first = sweep_from_data(sweep_data([{"field": "tilt", "values": [0.0]}], variants=["heuristic"]),
                            "a.yaml")
    run_sweep(first, tmp_path / "out", executor="serial", figures=False)
    other = sweep_from_data(sweep_data([{"field": "tilt", "values": [0.1]}], variants=["heuristic"]),
                            "b.yaml")
    with pytest.raises(ProblemError, match=r"out: holds the results of a different sweep"):
        run_sweep(other, tmp_path / "out", executor="serial")
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(ProblemError, match=r"other: exists and is not a sweep folder"):
        run_sweep(other, tmp_path / "other", executor="serial")


# -- continuation ------------------------------------------------------------------------------
def chain_sweep(count=7, axes=None, **fields):
    axes = axes or [{"field": "tilt", "values": {"start": -0.1, "stop": 0.1, "num": count}}]
    return sweep_from_data(sweep_data(axes, variants=["heuristic"], **fields), "chain.yaml")


def test_one_worker_walks_the_chain_warm_starting_from_the_previous_point():
    sweep = chain_sweep()
    scheduler = ContinuationScheduler(sweep, {})
    order, warm = [], []
    while (key := scheduler.next_task()) is not None:
        order.append(key[1])
        warm.append(scheduler.warm_start(key))
        scheduler.finish(key, usable=True)
    assert order == list(range(7))
    assert warm == [None] + [("heuristic", k) for k in range(6)]


def test_two_workers_extend_one_chain_from_both_ends():
    sweep = chain_sweep()
    scheduler = ContinuationScheduler(sweep, {})
    first, second = scheduler.next_task(), scheduler.next_task()
    assert (first[1], second[1]) == (0, 6)
    assert scheduler.warm_start(first) is None and scheduler.warm_start(second) is None
    scheduler.finish(second, usable=True)
    third = scheduler.next_task()
    assert third[1] == 5 and scheduler.warm_start(third) == ("heuristic", 6)
    scheduler.finish(first, usable=False)            # a failed point seeds nobody
    fourth = scheduler.next_task()
    assert fourth[1] == 1 and scheduler.warm_start(fourth) == ("heuristic", 6)


def test_chains_run_along_the_first_axis_and_resume_from_done_points():
    sweep = chain_sweep(axes=[{"field": "tilt", "values": [-0.1, 0.0, 0.1]},
                              {"field": "takeoff_velocity", "values": [0.4, 0.6]}])
    assert [sweep.chain("heuristic", k) for k in range(6)] == [
        (("heuristic", 0), 0), (("heuristic", 1), 0), (("heuristic", 0), 1),
        (("heuristic", 1), 1), (("heuristic", 0), 2), (("heuristic", 1), 2)]
    done = {("heuristic", 2): PointRecord("heuristic", 2, sweep.values(2), "ok")}
    scheduler = ContinuationScheduler(sweep, done)
    key = scheduler.next_task()
    assert key in (("heuristic", 0), ("heuristic", 4))
    assert scheduler.warm_start(key) == ("heuristic", 2)


def test_only_tasks_of_planners_without_warm_starts_may_wait_queued():
    sweep = sweep_from_data(sweep_data([{"field": "tilt", "values": [0.0, 0.01]}],
                                       variants=["heuristic", "optimized"]), "mixed.yaml")
    scheduler = ContinuationScheduler(sweep, {})
    queued = [scheduler.next_task(direct_only=True) for _ in range(3)]
    assert queued[:2] == [("heuristic", 0), ("heuristic", 1)] and queued[2] is None
    assert scheduler.next_task() == ("optimized", 0)      # the others still take any task


def test_a_chain_along_method_keeps_its_optimizer_points_warm_started():
    """A sweep along ``method`` mixes a direct planner and the optimizer in one chain: none of its
    tasks waits queued, and only the optimizer's take warm starts."""
    sweep = sweep_from_data(sweep_data(
        [{"field": "method", "values": ["heuristic", "collocation", "collocation"]}],
        variants=[{"name": "mixed", "overrides": {}}]), "method.yaml")
    scheduler = ContinuationScheduler(sweep, {})
    assert scheduler.next_task(direct_only=True) is None
    assert [scheduler.warms(("mixed", k)) for k in range(3)] == [False, True, True]


def test_a_broken_pool_counts_a_death_for_the_tasks_it_was_running_only():
    submitted = [("h", 0), ("h", 1), ("h", 2), ("h", 3)]
    running, queued = _in_flight(submitted, [(("h", 1), None, None)], capacity=2)
    assert running == [("h", 0), ("h", 2)] and queued == [("h", 3)]


def test_workers_find_direct_tasks_queued_and_warm_started_ones_sent_when_free(tmp_path):
    """A pool takes up to ``capacity + queued`` tasks of planners without warm starts (so a
    worker that finishes one starts the next at once), but a task that warm-starts is sent only
    to a free worker, after the neighbour it starts from has finished."""
    sweep = sweep_from_data(sweep_data([{"field": "tilt", "values": [0.0, 0.01, 0.02]}],
                                       variants=["heuristic", "optimized"]), "mixed.yaml")
    store = SweepStore.open(tmp_path / "out", sweep)
    seen: list[tuple[str, int, bool]] = []           # variant, tasks outstanding, warm start
    outstanding: list[concurrent.futures.Future] = []
    with concurrent.futures.ThreadPoolExecutor(1) as worker:    # one worker, in order

        def submit(function, task):
            outstanding[:] = [f for f in outstanding if not f.done()]
            seen.append((task["variant"], len(outstanding), task["warm_start"] is not None))
            outstanding.append(worker.submit(function, task))
            return outstanding[-1]

        pool = WorkerPool(submit=submit, capacity=1, queued=1)
        _drive(sweep, store, ContinuationScheduler(sweep, {}), pool, True, _NoBar(), 0)
    assert max(n for variant, n, _ in seen if variant == "heuristic") == 1
    assert [(n, warm) for variant, n, warm in seen if variant == "optimized"] == [
        (0, False), (0, True), (0, True)]
    assert len(store.done) == 6


# -- running -----------------------------------------------------------------------------------
def test_the_predictor_takes_the_neighbour_beyond_the_warm_start():
    sweep = chain_sweep()
    scheduler = ContinuationScheduler(sweep, {})
    pairs = []
    while (key := scheduler.next_task()) is not None:
        warm = scheduler.warm_start(key)
        pairs.append(scheduler.predictor(key, warm) if warm else None)
        scheduler.finish(key, usable=key[1] != 3)               # point 3 failed
    # 4 starts from 2 (3 failed), moved along 1 -> 2; 5 from 4 alone (3 beyond it failed)
    assert pairs == [None, None, ("heuristic", 0), ("heuristic", 1), ("heuristic", 1), None,
                     ("heuristic", 4)]
    backwards = ContinuationScheduler(sweep, {})
    backwards.next_task()                                          # 0, left running
    backwards.finish(backwards.next_task(), usable=True)          # 6
    backwards.finish(backwards.next_task(), usable=True)          # 5, from 6
    fourth = backwards.next_task()
    assert fourth[1] == 4 and backwards.predictor(fourth, ("heuristic", 5)) == ("heuristic", 6)


def test_the_predictor_factor_needs_numbers_on_one_line():
    line = chain_sweep(axes=[{"field": "tilt", "values": [0.0, 0.1, 0.3]}])
    assert predictor_factor(line, ("heuristic", 2), ("heuristic", 1), ("heuristic", 0)) == \
        pytest.approx(2.0)
    assert predictor_factor(line, ("heuristic", 0), ("heuristic", 1), ("heuristic", 2)) == \
        pytest.approx(0.5)
    zipped = [{"field": "tilt", "values": [0.0, 0.1, 0.2]},
              {"field": "takeoff_velocity", "values": [0.4, 0.5, 0.6]}]
    assert predictor_factor(chain_sweep(axes=zipped, combine="zip"), ("heuristic", 2),
                            ("heuristic", 1), ("heuristic", 0)) == pytest.approx(1.0)
    zipped[1]["values"] = [0.4, 0.5, 0.7]                         # not in proportion
    assert predictor_factor(chain_sweep(axes=zipped, combine="zip"), ("heuristic", 2),
                            ("heuristic", 1), ("heuristic", 0)) is None
    uneven = chain_sweep(axes=[{"field": "tilt", "values": [0.0, 0.01, 0.1]}])  # s = 9
    assert predictor_factor(uneven, ("heuristic", 2), ("heuristic", 1), ("heuristic", 0)) is None
    names = chain_sweep(axes=[{"field": "collocation.scheme",
                               "values": ["trapezoidal", "hermite_simpson", "trapezoidal"]}])
    assert predictor_factor(names, ("heuristic", 2), ("heuristic", 1), ("heuristic", 0)) is None


def test_spawned_workers_import_this_jumpopt():
    with worker_pool("process", 2, None) as pool:
        environments = [pool.submit(worker_environment).result() for _ in range(2)]
    for environment in environments:
        assert environment["pid"] != os.getpid()
        assert "pytest" not in environment["modules"]          # spawned, not forked from pytest
        assert environment["jumpopt"] == str(REPO / "jumpopt" / "__init__.py")


def test_the_command_starts_its_workers_before_it_reads_the_sweep_and_they_solve_it(
        tmp_path, monkeypatch, capsys):
    """`jumpopt sweep` starts its worker processes first (they import jumpopt while it reads and
    validates the sweep), and those processes are the ones that solve the points."""
    import jumpopt.sweep.run as run_module

    children: list[set[int]] = []
    original = run_module.load_sweep

    def load_sweep_counting_children(path):
        children.append({process.pid for process in multiprocessing.active_children()})
        return original(path)

    monkeypatch.setattr(run_module, "load_sweep", load_sweep_counting_children)
    data = sweep_data([{"field": "tilt", "values": [-0.05, 0.0, 0.05, 0.1]}],
                      variants=["heuristic"])
    out = tmp_path / "out"
    assert main(["sweep", str(write_sweep(tmp_path, data)), "--out", str(out), "--workers", "2",
                 "--quiet", "--no-figures"]) == 0
    capsys.readouterr()
    assert len(children) == 1 and len(children[0]) == 2
    solved_by = {json.loads(path.read_text())["worker"]["pid"]
                 for path in out.glob(f"points/*/*/{RECORD_FILE}")}
    assert solved_by and solved_by <= children[0]
    assert multiprocessing.active_children() == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers are forked on Linux")
def test_the_command_run_as_a_process_forks_workers_that_plan_as_spawned_ones(tmp_path, capsys):
    """`jumpopt sweep` as its own process forks its workers (numpy is not imported yet there);
    in pytest, which has imported numpy, the same command spawns them. Both give the same table
    (cold starts: no dependence on which worker finished first)."""
    data = sweep_data([{"field": "tilt", "values": [-0.1, 0.0, 0.1]}],
                      variants=["heuristic", "optimized"])
    path = write_sweep(tmp_path, data)
    command = ["sweep", str(path), "--workers", "2", "--quiet", "--no-figures", "--cold"]
    subprocess.run([sys.executable, "-m", "jumpopt", *command, "--out", str(tmp_path / "forked")],
                   check=True, capture_output=True, timeout=300, cwd=REPO)
    assert main([*command, "--out", str(tmp_path / "spawned")]) == 0
    capsys.readouterr()

    def run_free(rows):
        return [{k: v for k, v in row.items() if not k.startswith("solver.time")}
                for row in comparable(rows)]

    forked = table(tmp_path / "forked")
    assert len(forked) == 6 and run_free(forked) == run_free(table(tmp_path / "spawned"))


def test_workers_started_for_a_bad_sweep_are_stopped_at_once(tmp_path, capsys):
    data = sweep_data([{"field": "tilt", "values": []}], variants=["heuristic"])
    start = time.perf_counter()
    code = main(["sweep", str(write_sweep(tmp_path, data)), "--out", str(tmp_path / "out"),
                 "--workers", "2", "--quiet"])
    assert code == 2 and "the axis 'tilt' is empty" in capsys.readouterr().err
    assert multiprocessing.active_children() == []        # stopped, not left to finish importing
    assert time.perf_counter() - start < 30


def test_five_points_equal_five_separate_solve_commands(tmp_path, capsys):
    data = sweep_data([{"field": "tilt", "values": {"start": "-pi/18", "stop": "pi/18", "num": 5}}],
                      variants=["heuristic_adjusted", "optimized"])
    # one mesh for the sweep and the separate solves (refinement would split a warm-started
    # point's mesh along another path: a plan as valid, on other knots)
    data["base"]["collocation"] = {"refine": False}
    code = main(["sweep", str(write_sweep(tmp_path, data)), "--out", str(tmp_path / "sweep"),
                 "--workers", "2", "--quiet"])
    assert code == 0
    sweep = load_sweep(tmp_path / "sweep.yaml")
    rows = {(r["variant"], int(r["point"])): r for r in table(tmp_path / "sweep")}
    assert {r["outcome"] for r in rows.values()} == {"ok"}
    for variant, overrides in (("heuristic_adjusted", {"method": "heuristic", "adjust_com_y": True}),
                               ("optimized", {"method": "collocation"})):
        for index, tilt in enumerate(np.linspace(-math.pi / 18, math.pi / 18, 5)):
            path = tmp_path / f"{variant}{index}.yaml"
            path.write_text(yaml.safe_dump({**data["base"], "tilt": float(tilt), **overrides}))
            assert main(["solve", str(path), "--out", str(tmp_path / f"solo_{variant}{index}")]) == 0
            solo = PlanResult.read(tmp_path / f"solo_{variant}{index}")
            swept = PlanResult.read(tmp_path / "sweep" / "points" / variant / f"{index:04d}")
            assert swept.problem == solo.problem == sweep.problems[(variant, index)]
            assert rows[(variant, index)]["problem_hash"] == solo.problem.digest()
            if variant == "heuristic_adjusted":          # a direct planner: bit for bit
                assert swept.summary() == solo.summary()
                for name, column in solo.trajectory.columns().items():
                    assert np.array_equal(swept.trajectory.columns()[name], column), name
                assert float(rows[(variant, index)]["peak_torque.ankle"]) == \
                    solo.metrics.peak_torque.ankle
            else:      # warm-started from a neighbour: the same optimum, to the solver's accuracy
                assert swept.solver["objective"] == pytest.approx(solo.solver["objective"],
                                                                  rel=1e-6)
                # the objective is flat near the optimum: 1e-6 in ∫τ² leaves the ankle's peak
                # free to 0.11 % between a warm and a cold solve (measured at −π/36)
                assert swept.metrics.peak_torque.to_array() == pytest.approx(
                    solo.metrics.peak_torque.to_array(), rel=2e-3)
                assert swept.metrics.takeoff_time == pytest.approx(solo.metrics.takeoff_time,
                                                                   rel=1e-4)
    capsys.readouterr()


def test_a_failing_point_is_recorded_and_the_rest_succeed(tmp_path):
    sweep = sweep_from_data(sweep_data(
        [{"field": "tilt", "values": [-0.1, 0.0, 0.1, 0.0]},
         {"field": "takeoff_velocity_y", "values": [0.0, 0.05, 0.0, 0.0]},
         {"field": "takeoff_velocity", "values": [0.5, 0.5, 0.5, 1.1]}],
        variants=HEURISTICS, combine="zip"), "failing.yaml")
    result = run_sweep(sweep, tmp_path / "out", workers=2)
    outcomes = {key: record.outcome for key, record in result.records.items()}
    assert outcomes == {(v, k): o for v in HEURISTICS
                        for k, o in enumerate(["ok", "error", "ok", "violates"])}
    error = result.records[("heuristic", 1)]
    assert "takeoff_velocity_y: the heuristic holds y_CoM fixed" in error.reason
    assert "got 0.05" in error.reason and not error.row
    fast = result.records[("heuristic", 3)]
    assert "knee torque" in fast.reason and "exceeds its limit 2.5 N·m" in fast.reason
    assert fast.limits["torque_ratio"] == pytest.approx(
        float(np.max(np.abs(result.plan_result("heuristic", 3).trajectory.tau) / 2.5)))
    assert fast.limits["torque_ratio"] > 1.0 > result.records[("heuristic", 0)].limits["torque_ratio"]
    rows = {(r["variant"], int(r["point"])): r for r in table(tmp_path / "out")}
    assert rows[("heuristic", 1)]["outcome"] == "error" and rows[("heuristic", 1)]["reason"]
    assert rows[("heuristic", 3)]["feasible"] == "False" and rows[("heuristic", 0)]["feasible"] == "True"
    assert not (tmp_path / "out" / "points" / "heuristic" / "0001" / "summary.json").exists()
    assert result.counts() == {"ok": 4, "error": 2, "violates": 2} and result.complete


def test_optimizer_failures_are_recorded_with_the_diagnosis(tmp_path):
    sweep = sweep_from_data(sweep_data(
        [{"field": "tilt", "values": [-0.1, 0.0, 0.1, 0.0]},
         {"field": "collocation.duration.max", "values": [0.5, 0.06, 0.5, 0.5]},
         {"field": "robot.links[1].limits.torque", "values": [2.5, 2.5, 2.5, 0.8]}],
        variants=["optimized"], combine="zip"), "optimizer.yaml")
    result = run_sweep(sweep, tmp_path / "out", workers=2, figures=False)
    records = [result.records[("optimized", k)] for k in range(4)]
    assert [r.outcome for r in records] == ["ok", "failed", "ok", "error"]
    assert "Infeasible_Problem_Detected" in records[1].reason
    assert records[1].row["success"] is False and records[1].limits["torque_ratio"] > 0
    assert "below the static torque" in records[3].reason and not records[3].row
    assert records[2].warm_start in (None, 0)            # never seeded by the failed point
    assert all(r.row["solver.iterations"] > 0 for r in records[:3])


def test_warm_started_continuation_takes_fewer_iterations_than_cold(tmp_path):
    data = sweep_data([{"field": "tilt", "values": {"start": "-pi/18", "stop": "pi/18", "num": 9}}],
                      variants=["optimized"])
    sweep = sweep_from_data(data, "continuation.yaml")
    warm = run_sweep(sweep, tmp_path / "warm", workers=1, figures=False)
    cold = run_sweep(sweep, tmp_path / "cold", workers=1, warm_start=False, figures=False)
    for k in range(9):
        w, c = warm.records[("optimized", k)], cold.records[("optimized", k)]
        assert w.outcome == c.outcome == "ok"
        assert c.warm_start is None and not c.row["solver.warm_start"]
        if k == 0:                                   # one worker walks the chain from its start
            assert w.warm_start is None
            assert w.row["solver.iterations"] == c.row["solver.iterations"]
            assert w.row["solver.objective"] == c.row["solver.objective"]
            continue
        assert w.warm_start == k - 1 and w.row["solver.warm_start"]
        # 2.5° steps; measured 5-8 warm, 12-17 cold iterations
        assert w.row["solver.iterations"] <= 10 and w.row["solver.iterations"] < \
            c.row["solver.iterations"] - 3
        assert w.row["solver.objective"] == pytest.approx(c.row["solver.objective"], rel=1e-6)


def _tilt_chain(count):
    data = sweep_data([{"field": "tilt", "values": {"start": "-1 deg", "stop": "1 deg",
                                                     "num": count}}], variants=["optimized"])
    return sweep_from_data(data, "predictor.yaml")


def _point(folder, k):
    return PlanResult.read(folder / "points" / "optimized" / f"{k:04d}")


def test_the_secant_predictor_cuts_the_iterations_and_keeps_the_optimum(tmp_path, monkeypatch):
    """A point with two finished neighbours on one side starts from their secant: measured 1
    iteration instead of 3 at these 0.5° steps, the objective the same to IPOPT's tolerance."""
    from jumpopt.sweep import runner

    sweep = _tilt_chain(5)
    predicted = run_sweep(sweep, tmp_path / "predicted", executor="serial", figures=False)
    monkeypatch.setattr(runner, "predictor_factor", lambda *args: None)
    run_sweep(sweep, tmp_path / "plain", executor="serial", figures=False)
    for k in range(2, 5):
        moved, taken = _point(tmp_path / "predicted", k), _point(tmp_path / "plain", k)
        assert moved.details["warm_start"]["predictor"] == {
            "problem_hash": sweep.problems[("optimized", k - 2)].digest(),
            "factor": pytest.approx(1.0)}
        assert taken.details["warm_start"]["predictor"] is None
        assert moved.solver["iterations"] < taken.solver["iterations"]
        assert moved.solver["objective"] == pytest.approx(taken.solver["objective"], rel=1e-7)
        assert predicted.records[("optimized", k)].outcome == "ok"


def test_fatrop_points_take_their_neighbours_solution_as_it_is(tmp_path):
    """FATROP takes the primal point only, and the prediction cost it iterations."""
    data = sweep_data([{"field": "tilt", "values": {"start": "-1 deg", "stop": "0 deg",
                                                     "num": 3}}],
                      variants=[{"name": "fatrop", "overrides": {
                          "method": "collocation", "collocation.solver": "fatrop"}}])
    sweep = sweep_from_data(data, "fatrop.yaml")
    result = run_sweep(sweep, tmp_path / "s", executor="serial", figures=False)
    assert result.records[("fatrop", 2)].outcome == "ok"
    started = PlanResult.read(tmp_path / "s" / "points" / "fatrop" / "0002").details["warm_start"]
    assert started == {"problem_hash": sweep.problems[("fatrop", 1)].digest(),
                       "guess": "solution", "predictor": None}


def test_a_point_the_predictor_fails_is_solved_again_from_its_neighbour(tmp_path, monkeypatch):
    from dataclasses import replace

    from jumpopt.sweep import runner

    session = runner.planner_session("collocation")
    solve, predicted = session.solve, []

    def failing_with_a_predictor(problem, warm_start=None):
        result = solve(problem, warm_start=warm_start)
        if warm_start is not None and warm_start.predictor:
            predicted.append(problem.tilt)
            return replace(result, success=False, status="failed")
        return result

    monkeypatch.setattr(session, "solve", failing_with_a_predictor)
    sweep = _tilt_chain(4)
    result = run_sweep(sweep, tmp_path / "s", executor="serial", figures=False)
    assert predicted == [sweep.problems[("optimized", k)].tilt for k in (2, 3)]
    assert _point(tmp_path / "s", 0).details["warm_start"] is None
    for k in range(1, 4):
        assert result.records[("optimized", k)].outcome == "ok"
        assert _point(tmp_path / "s", k).details["warm_start"] == {
            "problem_hash": sweep.problems[("optimized", k - 1)].digest(), "guess": "solution",
            "predictor": None}


def test_a_damaged_farther_point_costs_the_prediction_only(tmp_path):
    from jumpopt.sweep.runner import solve_point

    sweep = _tilt_chain(3)
    run_sweep(sweep, tmp_path / "s", executor="serial", figures=False)
    near = tmp_path / "s" / "points" / "optimized" / "0001"
    files = {name: (near / name).read_text() for name in ("summary.json", "solution.json")}
    for damaged in ("{", None):                                  # not JSON; missing
        answer = solve_point({
            "variant": "optimized", "point": 2,
            "problem": sweep.problems[("optimized", 2)].to_data(),
            "warm_start": {"files": files, "folder": str(near),
                           "previous": {"files": {"summary.json": damaged, "solution.json": None},
                                        "folder": "elsewhere", "factor": 1.0}}})
        assert answer["outcome"] == "ok"
        assert json.loads(answer["files"]["summary.json"])["details"]["warm_start"] == {
            "problem_hash": sweep.problems[("optimized", 1)].digest(), "guess": "solution",
            "predictor": None}


def test_a_killed_sweep_resumes_with_one_result_per_point(tmp_path):
    data = sweep_data([{"field": "tilt", "values": {"start": -0.15, "stop": 0.15, "num": 40}}],
                      variants=["heuristic"])
    data["base"]["evaluation"] = {"mode": "exact", "samples": 2001}     # slow each point down
    path, out = write_sweep(tmp_path, data), tmp_path / "out"
    command = [sys.executable, "-m", "jumpopt", "sweep", str(path), "--out", str(out),
               "--workers", "1", "--quiet"]
    process = subprocess.Popen(command, cwd=REPO, start_new_session=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    records = out / "points" / "heuristic"
    deadline = time.monotonic() + 60
    while len(list(records.glob(f"*/{RECORD_FILE}"))) < 5 and time.monotonic() < deadline:
        assert process.poll() is None, process.stderr.read().decode()
        time.sleep(0.005)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    before = {p.parent.name: p.read_text() for p in records.glob(f"*/{RECORD_FILE}")}
    assert 5 <= len(before) < 40, "the sweep was not interrupted"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    after = sorted(records.iterdir())
    assert [p.name for p in after] == [f"{k:04d}" for k in range(40)]
    for folder in after:
        assert sorted(p.name for p in folder.iterdir()) == [RECORD_FILE, "summary.json",
                                                            "trajectory.csv"], folder
        if folder.name in before:        # done before the kill: kept, not solved again
            assert (folder / RECORD_FILE).read_text() == before[folder.name]
    rows = table(out)
    assert sorted(int(r["point"]) for r in rows) == list(range(40))
    assert {r["outcome"] for r in rows} == {"ok"}
    assert not list(out.rglob(".*")), "temporary files left behind"


def test_a_killed_worker_process_is_replaced_and_its_point_retried(tmp_path):
    data = sweep_data([{"field": "tilt", "values": {"start": -0.15, "stop": 0.15, "num": 30}}],
                      variants=["heuristic"])
    data["base"]["evaluation"] = {"mode": "exact", "samples": 2001}
    sweep = sweep_from_data(data, "killed.yaml")
    records = tmp_path / "out" / "points" / "heuristic"
    killed = []

    def kill_a_worker() -> None:
        deadline = time.monotonic() + 60
        while len(list(records.glob(f"*/{RECORD_FILE}"))) < 3 and time.monotonic() < deadline:
            time.sleep(0.005)
        workers = multiprocessing.active_children()
        if workers:
            os.kill(workers[0].pid, signal.SIGKILL)
            killed.append(workers[0].pid)

    killer = threading.Thread(target=kill_a_worker)
    killer.start()
    result = run_sweep(sweep, tmp_path / "out", workers=2, figures=False)
    killer.join()
    assert killed, "no worker was killed"
    assert result.complete and result.counts() == {"ok": 30}
    pids = {record.worker["pid"] for record in result.records.values()}
    assert len(pids) >= 3                      # the broken pool was replaced by a new one
    assert sorted(p.name for p in records.iterdir()) == [f"{k:04d}" for k in range(30)]


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("local")
    sweep = sweep_from_data(sweep_data(
        [{"field": "tilt", "values": {"start": "-pi/18", "stop": "pi/18", "num": 4}},
         {"field": "takeoff_velocity", "values": [0.5, 1.1]}]), "grid.yaml")
    return sweep, run_sweep(sweep, folder / "out", workers=2, warm_start=False), folder / "out"


def test_dask_cluster_run_equals_the_process_pool_run(tmp_path, local_run):
    distributed = pytest.importorskip("distributed")
    sweep, _, local = local_run
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        result = run_sweep(sweep, tmp_path / "dask", scheduler=cluster.scheduler_address,
                           warm_start=False, figures=False)
    assert os.getpid() not in {record.worker["pid"] for record in result.records.values()}
    timing = {name for name in table(local)[0] if name.startswith("solver.time")}
    strip = [{k: v for k, v in row.items() if k not in timing} for row in comparable(table(local))]
    assert [{k: v for k, v in row.items() if k not in timing}
            for row in comparable(table(tmp_path / "dask"))] == strip
    for key in sweep.tasks():
        dask_result = result.plan_result(*key)
        for name, column in PlanResult.read(
                local / "points" / key[0] / f"{key[1]:04d}").trajectory.columns().items():
            assert np.array_equal(dask_result.trajectory.columns()[name], column), name


def test_every_optimized_point_is_evaluated_the_same_way_whichever_worker_solved_it(local_run):
    # the MX graph and the expanded SX agree to rounding only, so a worker session that switched
    # from one to the other after some points would make a point's digits depend on scheduling
    optimized = [row for row in table(local_run[2]) if row["variant"] == "optimized"]
    assert optimized and {row["solver.evaluation"] for row in optimized} == {"expanded"}


def test_table_report_and_figures(local_run):
    sweep, result, out = local_run
    rows = table(out)
    assert len(rows) == 3 * 8 and list(rows[0])[:4] == ["variant", "point", "tilt",
                                                        "takeoff_velocity"]
    assert {"outcome", "feasible", "solve_time", "limits.torque_ratio", "peak_torque.ankle",
            "landing.ankle_y", "zmp_margin", "momentum_takeoff", "problem_hash"} <= set(rows[0])
    numbers = [k for k in rows[0] if k.startswith(("peak_", "landing.", "zmp_", "limits.", "solver.o"))]
    for row in rows:           # every number reads back as a plain float (or is empty)
        for name in numbers:
            if row[name] not in ("", "True", "False"):
                float(row[name])
    for variant in ("heuristic", "heuristic_adjusted", "optimized"):
        ankle = [abs(float(r["peak_torque.ankle"])) for r in rows
                 if r["variant"] == variant and float(r["takeoff_velocity"]) == 0.5]
        expected = 100 * (max(ankle) - min(ankle)) / min(ankle)
        assert result.variation(variant, "peak_torque.ankle")[(0.5,)] == pytest.approx(expected)
    assert result.variation("heuristic", "peak_torque.ankle")[(0.5,)] > 30   # the paper: 35.82 %
    assert result.variation("heuristic_adjusted", "peak_torque.ankle")[(0.5,)] < 3   # 2.59 %
    report = (out / "report.md").read_text()
    assert "| heuristic | 4 | 4 | 0 | 0 | 0 |" in report
    optimized = [r for r in rows if r["variant"] == "optimized"]
    assert {r["outcome"] for r in optimized} <= {"ok", "violates"}   # it plans every point
    assert max(float(r["limits.torque_ratio"]) for r in optimized) < 1.0 < max(
        float(r["limits.torque_ratio"]) for r in rows if r["variant"] == "heuristic")
    assert sorted(p.name for p in (out / "figures").iterdir()) == [
        "feasibility.png", "margin_momentum.png", "peak_torque.png"]
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["digest"] == sweep.digest() and manifest["points"] == 8


def test_figures_drawn_on_the_workers_equal_those_drawn_here(tmp_path, local_run):
    """The process pool's workers draw the sweep's figures (their PNG bytes come back); drawn in
    this process from the same records they are the same files, byte for byte."""
    from jumpopt.sweep.report import write_figures
    from jumpopt.sweep.store import read_sweep

    sweep, _, out = local_run
    here = write_figures(read_sweep(out, sweep), tmp_path / "here")
    assert [p.name for p in here] == ["peak_torque.png", "margin_momentum.png", "feasibility.png"]
    for path in here:
        assert path.read_bytes() == (out / "figures" / path.name).read_bytes()


def test_a_figure_its_worker_failed_to_draw_is_drawn_here(local_run):
    import concurrent.futures

    from jumpopt.sweep.report import figure_png
    from jumpopt.sweep.run import _drawn
    from jumpopt.sweep.store import read_sweep

    sweep, _, out = local_run
    failed: concurrent.futures.Future = concurrent.futures.Future()
    failed.set_exception(concurrent.futures.process.BrokenProcessPool("a worker died"))
    result = read_sweep(out, sweep)
    assert _drawn(failed, result, "peak_torque") == figure_png(result, "peak_torque") == \
        (out / "figures" / "peak_torque.png").read_bytes()


def test_a_sweep_can_simulate_every_point(tmp_path):
    pytest.importorskip("mujoco")
    sweep = sweep_from_data(sweep_data([{"field": "tilt", "values": [0.0, 0.1]}],
                                       variants=["heuristic"], simulate=True), "simulated.yaml")
    result = run_sweep(sweep, tmp_path / "out", workers=1)
    assert result.counts() == {"ok": 2}
    rows = table(tmp_path / "out")
    assert all(row["sim.check.takeoff_time"] == "True" for row in rows)
    assert all(float(row["sim.takeoff_time"]) > 0 for row in rows)
    assert (tmp_path / "out" / "points" / "heuristic" / "0001" / "simulation.json").is_file()


def test_feasible_is_the_verdict(tmp_path):
    """At the default threshold the paper's heuristic plan is planned, but its ZMP leaves the sole:
    not feasible; the optimizer's plan of the same point is."""
    data = sweep_data([{"field": "tilt", "values": [0.0]}], variants=["heuristic", "optimized"])
    data["base"].pop("metrics")
    result = run_sweep(sweep_from_data(data, "verdict.yaml"), tmp_path / "out",
                       executor="serial", figures=False)
    heuristic, optimized = result.records[("heuristic", 0)], result.records[("optimized", 0)]
    assert heuristic.outcome == "violates" and not heuristic.feasible
    assert heuristic.reason.startswith("the ZMP lies 34.19 mm outside the sole")
    assert optimized.outcome == "ok" and optimized.feasible
    rows = {r["variant"]: r for r in table(tmp_path / "out")}
    assert rows["heuristic"]["feasible"] == "False" and rows["heuristic"]["verdict.ok"] == "False"


def test_a_bare_number_step_between_angle_endpoints_is_refused():
    data = sweep_data([{"field": "tilt", "values": {"start": "-10 deg", "stop": "10 deg",
                                                    "step": 1}}])
    with pytest.raises(ProblemError, match=r"axes\[0\]\.values\.step: 1 is a bare number, so "
                       r"radians, while start '-10 deg' and stop '10 deg' are written as angles: "
                       r"write the step as an angle too, e.g. '1 deg'"):
        sweep_from_data(data, "steps.yaml")
    fine = sweep_from_data(sweep_data([{"field": "tilt", "values": {
        "start": "-10 deg", "stop": "10 deg", "step": "5 deg"}}]), "steps.yaml")
    assert len(fine.axes[0].values) == 5


def test_one_value_axes_draw_their_figures(tmp_path):
    data = sweep_data([{"field": "tilt", "values": [0.1]},
                       {"field": "takeoff_velocity", "values": [0.5]}], variants=["heuristic"])
    result = run_sweep(sweep_from_data(data, "one.yaml"), tmp_path / "out", executor="serial")
    assert result.complete
    assert sorted(p.name for p in (tmp_path / "out" / "figures").iterdir()) == [
        "feasibility.png", "margin_momentum.png", "peak_torque.png"]


def test_progress_bar_only_when_asked(tmp_path, capsys):
    """A sweep shows its bar on stderr with ``progress``; without, tqdm is not even imported (a
    quiet sweep's start pays neither its import nor its monitor thread)."""
    sweep = sweep_from_data(sweep_data([{"field": "tilt", "values": [0.0, 0.01]}],
                                       variants=["heuristic"]), "p.yaml")
    run_sweep(sweep, tmp_path / "shown", executor="serial", figures=False, progress=True)
    assert "2/2" in capsys.readouterr().err
    quiet = sweep_data([{"field": "tilt", "values": [0.0]}], variants=["heuristic"])
    script = ("import sys\nfrom jumpopt.sweep import run_sweep, sweep_from_data\n"
              f"sweep = sweep_from_data({quiet!r}, 'q.yaml')\n"
              f"run_sweep(sweep, {str(tmp_path / 'quiet')!r}, executor='serial', figures=False)\n"
              "print('tqdm' in sys.modules)\n")
    shown = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                           check=True)
    assert shown.stdout.strip() == "False" and shown.stderr == ""


def test_points_of_a_direct_planner_name_no_seed(tmp_path):
    """The heuristics take no warm start: their records and the report say so, while the
    optimizer's chain is seeded point by point."""
    sweep = sweep_from_data(sweep_data([{"field": "tilt", "values": [0.0, 0.01, 0.02]}],
                                       variants=["heuristic", "optimized"]), "seeds.yaml")
    result = run_sweep(sweep, tmp_path / "out", executor="serial", figures=False)
    seeds = {key: record.warm_start for key, record in result.records.items()}
    assert [seeds[("heuristic", k)] for k in range(3)] == [None, None, None]
    assert [seeds[("optimized", k)] for k in range(3)] == [None, 0, 1]
    report = (tmp_path / "out" / "report.md").read_text()
    assert "| heuristic | " in report and report.split("| heuristic | ")[1].split(" | ")[1] == "0"
