"""Robustness by Monte-Carlo playback: seeds, the Wilson interval, resumption and bad input."""

from __future__ import annotations

import csv
import pickle
import re
from dataclasses import replace

import pytest

from conftest import PROBLEMS
from jumpopt.cli import main
from jumpopt.compare import compare, select_variants
from jumpopt.errors import ProblemError
from jumpopt.planners import solve
from jumpopt.problem import load_problem
from jumpopt.robust import Perturbation, PerturbationSpec, run_robustness, run_seeds, wilson_interval
from jumpopt.robust.runs import RunTask, play_run
from jumpopt.robust.store import RUNS_FOLDER
from jumpopt.robust.summary import CSV_FILE
from jumpopt.sim import Disturbance, SimulationSettings, simulate_result
from jumpopt.sweep import run_sweep, sweep_from_data

#: Quick settings: a coarser step and a short settle (the checks are the same).
FAST = SimulationSettings(timestep=2e-4, settle_time=0.05)


@pytest.fixture(scope="module")
def plan():
    return solve(PROBLEMS / "paper" / "case03.yaml")


@pytest.fixture(scope="module")
def folder(plan, tmp_path_factory):
    return plan.write(tmp_path_factory.mktemp("robust") / "case03")


@pytest.mark.parametrize("successes, runs, expected", [
    (5, 10, (0.2366, 0.7634)), (0, 10, (0.0, 0.2775)), (10, 10, (0.7225, 1.0)),
    (1, 10, (0.0179, 0.4042)), (50, 100, (0.4038, 0.5962)),
])
def test_the_wilson_interval_matches_known_values(successes, runs, expected):
    assert wilson_interval(successes, runs) == pytest.approx(expected, abs=5e-5)


def test_the_wilson_interval_refuses_impossible_counts():
    with pytest.raises(ValueError, match="need 0 ≤ successes ≤ runs"):
        wilson_interval(3, 2)


def test_run_seeds_do_not_depend_on_the_number_of_runs():
    assert run_seeds(7, 5)[:3] == run_seeds(7, 3)
    assert run_seeds(7, 3) != run_seeds(8, 3)


def test_draws_stay_within_three_sigma_and_the_ranges():
    spec = PerturbationSpec(mass={"sigma": 0.1}, friction={"min": 0.4, "max": 0.6})
    for seed in run_seeds(1, 200):
        p = Perturbation.draw(spec, seed)
        assert max(abs(e) for e in p.mass_error) <= 0.3 and 0.4 <= p.friction <= 0.6
        assert 0.0 <= p.delay <= spec.delay.max


def test_the_same_seed_gives_the_same_run(plan):
    task = RunTask(plan, PerturbationSpec(), FAST, 0, run_seeds(3, 1)[0])
    first, again = play_run(task), play_run(pickle.loads(pickle.dumps(task)))
    assert first == again
    assert Perturbation.draw(task.spec, run_seeds(4, 1)[0]).columns() != first["perturbation"]


def test_a_blown_up_simulation_is_a_failed_run_not_a_crash(plan, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    report = simulate_result(plan, FAST, disturbance=Disturbance(mass_scale=(1e-9,) * 4))
    assert report.stopped_by == "diverged" and not report.passed
    assert "diverged at its first step (MuJoCo: Nan, Inf or huge value in QACC" in report.notes[-1]
    assert list(tmp_path.iterdir()) == []           # MuJoCo's MUJOCO_LOG.TXT is not written


def test_a_run_that_raises_is_a_failed_run_with_its_reason(plan):
    problem = plan.problem
    stepped = problem.model_copy(update={
        "phases": ("pushoff", "flight"),
        "flight": problem.flight.model_copy(update={"landing_height": 0.05})})
    trajectory = replace(plan.trajectory, phase=("pushoff",) * (len(plan.trajectory) - 1) + ("flight",))
    task = RunTask(replace(plan, problem=stepped, trajectory=trajectory), PerturbationSpec(), FAST,
                   0, 1)
    record = play_run(task)
    assert record["passed"] is False
    assert record["reason"].startswith("error: ProblemError: flight.landing_height")


def test_a_killed_campaign_resumes_and_gives_the_same_numbers(folder, tmp_path):
    out = tmp_path / "campaign"
    spec = PerturbationSpec(tilt_error={"sigma": "0.5 deg"})
    first = run_robustness(folder, 2, out, spec=spec, seed=11, executor="serial", settings=FAST,
                           figures=False)
    table = (out / CSV_FILE).read_text()
    assert first.played == 2 and first.summary["runs"] == 2
    (out / RUNS_FOLDER / "run_000001.json").unlink()                   # killed before it was saved
    (out / RUNS_FOLDER / ".run_000001.json.tmp").write_text("{half")   # and a write cut short
    again = run_robustness(folder, 2, out, spec=spec, seed=11, executor="serial", settings=FAST,
                           figures=False)
    assert again.played == 1 and (out / CSV_FILE).read_text() == table
    with pytest.raises(ProblemError, match="holds runs of another campaign"):
        run_robustness(folder, 2, out, spec=spec, seed=12, executor="serial", settings=FAST)


# --------------------------------------------------------------------------------------------
# Bad input: exit code 2, one line naming the field
# --------------------------------------------------------------------------------------------
def one_error(args, capsys, pattern):
    code = main([str(a) for a in args])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert re.search(pattern, err), err


def test_cli_refuses_zero_runs(folder, tmp_path, capsys):
    one_error(["robustness", folder, "--runs", 0, "--out", tmp_path / "o"], capsys,
              r"^jumpopt: error: runs: must be an integer ≥ 1")


def test_cli_refuses_a_negative_spread(folder, tmp_path, capsys):
    spec = tmp_path / "spec.yaml"
    spec.write_text("mass: {sigma: -0.05}\n")
    one_error(["robustness", folder, "--runs", 3, "--out", tmp_path / "o", "--perturb", spec],
              capsys, r"spec\.yaml: mass\.sigma: Input should be greater than or equal to 0")


def test_cli_refuses_an_unknown_perturbation(folder, tmp_path, capsys):
    spec = tmp_path / "spec.yaml"
    spec.write_text("wind: {sigma: 1}\n")
    one_error(["robustness", folder, "--runs", 3, "--out", tmp_path / "o", "--perturb", spec],
              capsys, r"spec\.yaml: wind: unknown key")


def test_cli_refuses_a_folder_that_is_not_a_plan(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    one_error(["robustness", tmp_path / "empty", "--runs", 3, "--out", tmp_path / "o"], capsys,
              r"empty/summary\.json: missing from the result folder")


def test_compare_adds_a_robustness_column(tmp_path, capsys):
    comparison = compare(load_problem(PROBLEMS / "paper" / "case03.yaml"),
                         select_variants(["heuristic"]), simulate=False, robustness=1,
                         robustness_executor="serial")
    row = comparison.rows()[0]
    summary = comparison.robustness["heuristic"].summary
    assert row["robustness.runs"] == 1 and row["robustness.success_rate"] == summary["success_rate"]
    folder = comparison.write(tmp_path / "cmp", figures=False)
    assert "## Robustness" in (folder / "comparison.md").read_text()
    assert (folder / "plans" / "heuristic" / "robustness" / CSV_FILE).is_file()


def test_a_sweep_variant_may_ask_for_robustness(tmp_path):
    base = {"name": "t", "robot": "miyadaira2018", "takeoff_velocity": 0.5}
    data = {"name": "t", "base": base, "axes": [{"field": "tilt", "values": [0.0]}],
            "variants": [{"name": "heuristic", "overrides": {"method": "heuristic"},
                          "robustness": 1}, "heuristic_adjusted"]}
    run_sweep(sweep_from_data(data, "s.yaml"), tmp_path / "out", executor="serial", figures=False)
    rows = {row["variant"]: row for row in csv.DictReader((tmp_path / "out" / "sweep.csv").open())}
    assert rows["heuristic"]["robustness.runs"] == "1"
    assert 0.0 <= float(rows["heuristic"]["robustness.success_rate"]) <= 1.0
    assert rows["heuristic_adjusted"]["robustness.runs"] == ""
