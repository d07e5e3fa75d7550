"""The comparison harness: judged from files as in memory, gains with known signs, bad input."""

from __future__ import annotations

import csv
import io
import json
import math
import re
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from conftest import PROBLEMS, REPO, make_problem
from jumpopt import forking
from jumpopt.cli import main
from jumpopt.compare import HEADLINE, Comparison, compare, parse_variant, select_variants
from jumpopt.errors import ProblemError, ResultError
from jumpopt.heuristic import plan_heuristic
from jumpopt.judge import judge
from jumpopt.metrics import evaluate_samples, summarize
from jumpopt.result import PlanResult
from jumpopt.variants import STANDARD_VARIANTS, PlanVariant

SAMPLES = 401      # a coarser dense grid than the default keeps the tests fast
HEURISTICS = select_variants(["heuristic", "heuristic_adjusted"])
KNOWN = (PlanVariant(name="heuristic", overrides={}), PlanVariant(name="same", overrides={}),
         PlanVariant(name="slower", overrides={"takeoff_velocity": 0.4}))


@pytest.fixture(scope="module")
def comparison() -> Comparison:
    return compare(make_problem(tilt="pi/18", name="tilted"), HEURISTICS, samples=SAMPLES)


@pytest.fixture(scope="module")
def folder(comparison, tmp_path_factory):
    return comparison.write(tmp_path_factory.mktemp("comparison") / "out", figures=False)


def test_metrics_from_saved_files_equal_those_in_memory(comparison, folder):
    for name, result in comparison.plans.items():
        saved = PlanResult.read(folder / "plans" / name)
        assert saved.metrics == result.metrics, name
        assert judge(saved, SAMPLES).metrics == result.metrics, name   # re-judged from the files
    back = Comparison.read(folder)
    assert back.rows() == comparison.rows()
    assert back.to_csv() == (folder / "comparison.csv").read_text()


def test_a_solved_result_judges_the_same_from_its_folder(tmp_path):
    result = plan_heuristic(make_problem(tilt="-pi/36"))
    saved = PlanResult.read(result.write(tmp_path / "r"))
    assert judge(saved, SAMPLES).metrics == judge(result, SAMPLES).metrics
    assert judge(result, SAMPLES).details["judged"]["dense_samples"] == SAMPLES


def test_judging_reads_the_plan_between_its_samples(comparison, model):
    """The 201 samples alone read the margin 27 mm too kindly; the planner's own metrics (which add
    the force-threshold crossing of its continuous motion) and the judged ones agree."""
    planned = plan_heuristic(comparison.result("heuristic").problem)
    judged = comparison.result("heuristic").metrics
    samples_only = summarize(model, planned.problem.tilt, planned.trajectory,
                             planned.problem.metrics)
    assert judged.zmp_margin < samples_only.zmp_margin - 0.02          # −28 mm against −0.7 mm
    assert judged.zmp_margin == pytest.approx(planned.metrics.zmp_margin, abs=1e-9)
    assert judged.max_abs_torque.ankle == pytest.approx(planned.metrics.max_abs_torque.ankle, rel=1e-5)
    assert judged.momentum_takeoff == planned.metrics.momentum_takeoff


def test_gains_have_the_known_signs():
    """A copy of the baseline gains nothing; a slower take-off (same postures) needs less torque,
    work and speed, and its take-off momentum scales with the speed: q̇(t_to) = J⁻¹·(v_to, 0)."""
    gains = compare(make_problem(tilt="pi/18"), KNOWN, samples=SAMPLES).gains()
    assert all(value == 0.0 for value in gains["same"].values())
    slower = gains["slower"]
    for key in ("max_abs_torque.ankle", "max_abs_torque.knee", "max_abs_torque.hip",
                "rms_torque.knee", "positive_work_total", "max_abs_velocity.ankle"):
        assert slower[key] > 0.0, key
    assert slower["momentum_takeoff"] == pytest.approx(1.0 - 0.4 / 0.5, abs=1e-9)


@pytest.fixture(scope="module")
def with_optimizer() -> Comparison:
    """Flat ground: the standard variants, and the optimizer minimizing Σ_j max|τ_j| under
    constraints the heuristic meets at the knots (its own take-off momentum, the ZMP anywhere on
    the sole, no torque-rate limit), so that its optimum cannot be worse than the heuristic."""
    problem = make_problem(name="flat")
    momentum = plan_heuristic(problem).metrics.momentum_takeoff
    peak = PlanVariant(name="optimized_peak", overrides={
        "method": "collocation", "collocation.objective": "peak_torque",
        "collocation.takeoff_momentum": momentum, "collocation.zmp_margin": 0.0,
        "collocation.torque_rate_limit": 1000.0})
    return compare(problem, (*STANDARD_VARIANTS, peak), samples=SAMPLES)


def test_the_optimizer_gains_where_the_answer_is_known(with_optimizer):
    assert all(r.success for r in with_optimizer.results), [r.message for r in with_optimizer.results]
    gains = with_optimizer.gains()
    heuristic = with_optimizer.result("heuristic").metrics
    # the peak-torque optimum is no worse than the heuristic, which is (nearly) feasible for it
    peak = with_optimizer.result("optimized_peak").metrics
    assert gains["optimized_peak"]["max_abs_torque_sum"] > 0.0
    assert max(peak.max_abs_torque.to_array()) <= max(heuristic.max_abs_torque.to_array())
    # the default optimizer takes off with zero momentum (its constraint) and a ZMP 10 mm inside
    optimized = with_optimizer.result("optimized").metrics
    assert gains["optimized"]["momentum_takeoff"] == pytest.approx(1.0, abs=1e-6)
    assert gains["optimized"]["flight_rotation"] == pytest.approx(1.0, abs=1e-6)
    assert optimized.zmp_margin > 0.0 > heuristic.zmp_margin and gains["optimized"]["zmp_margin"] > 0.05
    # the one verdict: the optimizer's plans keep every check between their knots, the paper's not
    assert with_optimizer.result("optimized").verdict.ok
    assert [v.check for v in with_optimizer.result("heuristic").verdict.violations] == ["zmp"]


def test_the_optimizer_is_judged_between_its_knots(with_optimizer, model, tmp_path):
    """The knots alone under-report the peak-torque plan's torque: between them it needs more."""
    result = with_optimizer.result("optimized_peak")
    stage = result.details["stages"]["pushoff"]
    knots = {k: np.asarray(stage[k]) for k in ("t", "q", "qd", "qdd")}
    at_knots = evaluate_samples(model, 0.0, knots["t"], knots["q"], knots["qd"], knots["qdd"])
    knot_peak = abs(at_knots.tau).max(axis=0)
    judged = result.metrics.max_abs_torque.to_array()
    assert all(judged >= knot_peak - 1e-6)
    assert judged[0] > 1.01 * knot_peak[0]
    assert result.details["judged"]["motion"] == "collocation interpolant"
    saved = PlanResult.read(result.write(tmp_path / "optimized_peak"))
    assert judge(saved, SAMPLES).metrics == result.metrics


def test_gain_directions():
    lower = next(c for c in HEADLINE if c.key == "max_abs_torque.ankle")
    higher = next(c for c in HEADLINE if c.key == "zmp_margin")
    assert lower.gain(0.5, 1.0) == 0.5 and lower.gain(-1.5, -1.0) == -0.5
    # a margin's gain is its difference (a ratio of signed margins near zero means nothing)
    assert higher.gain(0.01, -0.005) == pytest.approx(0.015) and higher.gain(-0.01, -0.005) == \
        pytest.approx(-0.005)
    assert math.isnan(lower.gain(1.0, 0.0)) and lower.gain(0.0, 0.0) == 0.0
    friction = next(c for c in HEADLINE if c.key == "friction_ratio_max")
    assert math.isnan(friction.gain(0.1, 3e-9))             # flat ground: the heuristic needs none


def test_files_hold_one_row_per_plan(comparison, folder):
    rows = list(csv.DictReader(io.StringIO((folder / "comparison.csv").read_text())))
    assert [row["plan"] for row in rows] == ["heuristic", "heuristic_adjusted"]
    assert float(rows[1]["max_abs_torque.ankle"]) == comparison.result(
        "heuristic_adjusted").metrics.max_abs_torque.ankle
    assert {"gain.zmp_margin", "landing_attitude_error", "positive_work_total", "method"} <= set(rows[0])
    data = json.loads((folder / "comparison.json").read_text())
    assert data["baseline"] == "heuristic" and set(data["plans"]) == {"heuristic", "heuristic_adjusted"}
    report = (folder / "comparison.md").read_text()
    assert "| peak \\|τ\\| ankle | N·m | 0.5942 | 0.5376 | +9.5 % |" in report


def test_bad_variants_are_named():
    problem = make_problem()
    with pytest.raises(ProblemError, match=r"variants: names must be unique, repeated: \['heuristic'\]"):
        compare(problem, (KNOWN[0], KNOWN[0]))
    with pytest.raises(ProblemError, match=r"variants: unknown variant\(s\) \['optimised'\]"):
        select_variants(["heuristic", "optimised"])
    with pytest.raises(ProblemError, match=r"baseline: 'best' is not one of the variants"):
        compare(problem, KNOWN, baseline="best")
    with pytest.raises(ProblemError, match=r"variant 'fast': unknown field path 'takeoff_speed'"):
        compare(problem, (PlanVariant(name="fast", overrides={"takeoff_speed": 1.0}),))
    assert parse_variant("slow:takeoff_velocity=0.4,adjust_com_y=true") == PlanVariant(
        name="slow", overrides={"takeoff_velocity": 0.4, "adjust_com_y": True})
    with pytest.raises(ProblemError, match=r"variant 'slow:takeoff_velocity': 'takeoff_velocity' is not"):
        parse_variant("slow:takeoff_velocity")


def test_paper_sampling_is_judged_by_the_plan_itself():
    """A heuristic sampled the paper's way is judged from its continuous plan, like any other."""
    paper = judge(plan_heuristic(make_problem(evaluation={"mode": "paper"})), SAMPLES).metrics
    exact = judge(plan_heuristic(make_problem()), SAMPLES).metrics
    assert paper.max_abs_torque.to_array() == pytest.approx(exact.max_abs_torque.to_array(), rel=1e-6)
    assert paper.zmp_margin == pytest.approx(exact.zmp_margin, abs=1e-9)


def test_a_plan_known_only_by_paper_samples_cannot_be_judged():
    result = replace(plan_heuristic(make_problem(evaluation={"mode": "paper"})), method="other")
    with pytest.raises(ProblemError, match=r"evaluation\.mode: 'paper' samples joint rates by backward"):
        judge(result, SAMPLES)


def test_a_broken_comparison_folder_is_named(comparison, tmp_path):
    folder = comparison.write(tmp_path / "c", figures=False)
    (folder / "comparison.json").write_text("{broken")
    with pytest.raises(ResultError, match=r"comparison\.json: not valid JSON"):
        Comparison.read(folder)
    folder = comparison.write(tmp_path / "d", figures=False)
    (folder / "plans" / "heuristic_adjusted" / "trajectory.csv").unlink()
    with pytest.raises(ResultError, match=r"heuristic_adjusted/trajectory\.csv: missing"):
        Comparison.read(folder)
    with pytest.raises(ResultError, match=r"comparison\.json: missing \(not a comparison folder\)"):
        Comparison.read(tmp_path)


def test_cli_compare_and_plot(tmp_path, capsys):
    problem = str(PROBLEMS / "paper" / "case03.yaml")
    code = main(["compare", problem, "--out", str(tmp_path / "c"), "--variants",
                 "heuristic,heuristic_adjusted", "--samples", str(SAMPLES), "--no-figures"])
    out, err = capsys.readouterr()
    assert code == 3 and "heuristic: heuristic planned, but violates 1 check; peak |τ| [N·m] " \
        "ankle 0.5440" in out
    assert "jumpopt: heuristic_adjusted: violates: the ZMP lies" in err
    assert (tmp_path / "c" / "comparison.md").is_file()
    code = main(["plot", str(tmp_path / "c"), "--no-animation"])        # a comparison folder
    out, _ = capsys.readouterr()
    assert code == 0 and "figure files of 2 plans written to" in out
    assert (tmp_path / "c" / "overview.png").is_file()
    code = main(["compare", problem, "--out", str(tmp_path / "x"), "--variants", "nope"])
    _, err = capsys.readouterr()
    assert code == 2 and "variants: unknown variant(s) ['nope']" in err
    code = main(["compare", problem, "--out", str(tmp_path / "x"), "--samples", "1"])
    _, err = capsys.readouterr()
    assert code == 2 and "--samples: the dense grid needs 2 to 100000 instants, got 1" in err
    code = main(["compare", problem, "--out", str(tmp_path / "x"), "--variant", ":tilt=0.1"])
    _, err = capsys.readouterr()
    assert code == 2 and "variant ':tilt=0.1': needs a name before ':'" in err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("damage, message", [
    (lambda f: (f / "summary.json").unlink(), r"summary\.json: missing from the result folder"),
    (lambda f: (f / "trajectory.csv").write_text("t,q\n"), r"trajectory\.csv: unexpected columns"),
    (lambda f: (f / "summary.json").write_text("[1, 2"), r"summary\.json: not valid JSON"),
])
def test_cli_plot_names_a_bad_result_file(tmp_path, capsys, damage, message):
    folder = plan_heuristic(make_problem()).write(tmp_path / "r")
    damage(folder)
    code = main(["plot", str(folder), "--out", str(tmp_path / "figures")])
    _, err = capsys.readouterr()
    assert code == 2 and err.startswith("jumpopt: error: ") and err.count("\n") == 1
    assert re.search(message, err), err
    assert not (tmp_path / "figures").exists()


def test_compare_simulates_every_plan_when_mujoco_is_installed(tmp_path):
    pytest.importorskip("mujoco")
    comparison = compare(make_problem(), select_variants(["heuristic"]), samples=201,
                         simulate=True)
    report = comparison.simulations["heuristic"]
    assert report.check("takeoff_time").passed and report.check("no_slip").passed
    folder = comparison.write(tmp_path / "cmp", figures=True)
    assert (folder / "plans" / "heuristic" / "simulation" / "simulation.json").is_file()
    assert (folder / "plans" / "heuristic" / "simulation" / "simulation.png").stat().st_size > 0
    assert "## In MuJoCo" in (folder / "comparison.md").read_text()
    skipped = compare(make_problem(), select_variants(["heuristic"]), samples=201, simulate=False)
    assert skipped.simulations == {}


def test_a_variant_may_set_a_list_field():
    variant = parse_variant("whole:method=collocation,phases=[pushoff,flight,landing],tilt=0.1")
    assert variant.overrides == {"method": "collocation", "phases": ["pushoff", "flight", "landing"],
                                 "tilt": 0.1}


PLAYED_ON_COPIES = """
import json
from jumpopt import forking
with forking.owned_process():
    import jumpopt.compare as compare_module
    from jumpopt.compare import compare, select_variants
    from jumpopt.reproduce import case_problem
    forked = []
    def recorded(jobs, workers=None):
        forked.append(forking.process_is_owned() and forking.fork_is_safe())
        return forking.run_jobs(jobs, workers)
    compare_module.run_jobs = recorded
    runs = []
    for owned in (True, False):
        forking._owned = owned
        comparison = compare(case_problem(5), select_variants(["heuristic", "heuristic_adjusted"]),
                             samples=201, simulate=True)
        runs.append({name: [report.to_dict(), report.plan is comparison.plans[name],
                            report.trace.q.tolist(), report.trace.tau.tolist()]
                     for name, report in comparison.simulations.items()})
print(json.dumps({"forked": forked, "runs": runs}))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux") or forking.usable_cores() < 2,
                    reason="the playbacks run on forked copies on Linux with two cores")
def test_a_command_plays_its_plans_back_on_forked_copies_with_the_serial_reports():
    pytest.importorskip("mujoco")
    done = subprocess.run([sys.executable, "-c", PLAYED_ON_COPIES], capture_output=True,
                          text=True, timeout=300, check=True, cwd=REPO)
    run = json.loads(done.stdout.splitlines()[-1])
    assert run["forked"] == [True, False]
    forked, serial = run["runs"]
    assert set(forked) == {"heuristic", "heuristic_adjusted"} and forked == serial
    assert all(plan_is_own for _, plan_is_own, _, _ in forked.values())
