"""The collocation optimizer: constraints on the dense grid, convergence, agreement between
schemes and dynamics forms, objectives, warm starts, failures as results, bad limits up front."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from conftest import PROBLEMS
from jumpopt.cli import main
from jumpopt.errors import ProblemError, ResultError
from jumpopt.heuristic import plan_heuristic
from jumpopt.optimizer import CollocationPlanner
from jumpopt.problem import load_problem, with_overrides
from jumpopt.reproduce import case_problem
from jumpopt.result import PlanResult, WarmStart


@pytest.fixture(scope="module")
def planner():
    return CollocationPlanner()


def optimized(case: int = 3, **overrides):
    return with_overrides(case_problem(case, "exact"), {"method": "collocation", **overrides})


@pytest.fixture(scope="module")
def flat(planner):
    return planner.solve(optimized(3))


@pytest.mark.parametrize("case", [1, 3, 5])
def test_solution_meets_every_constraint_on_the_dense_grid(planner, model, case):
    problem = optimized(case, **{"evaluation.samples": 1001})
    result = planner.solve(problem)
    assert result.success, result.message
    m, tr, settings = result.metrics, result.trajectory, problem.collocation
    assert abs(m.momentum_takeoff) <= 1e-6
    assert m.takeoff_velocity["x"] == pytest.approx(problem.takeoff_velocity, abs=1e-6)
    assert abs(m.takeoff_velocity["y"]) <= 1e-6
    weight = model.total_mass * model.gravity
    assert abs(tr.grf_normal[-1]) <= 1e-6 * weight and abs(tr.grf_tangential[-1]) <= 1e-6 * weight
    assert m.zmp_margin >= settings.zmp_margin - 5e-4          # between knots, to the grid's error
    assert m.friction_ratio_max <= problem.friction_coefficient + 1e-6
    assert tr.grf_normal[:-1].min() >= -1e-6 * weight
    for k, link in enumerate(problem.robot.links):
        low, high = link.limits.position
        assert low - 1e-9 <= tr.q[:, k].min() and tr.q[:, k].max() <= high + 1e-9
        assert np.abs(tr.qd[:, k]).max() <= link.limits.velocity * (1 + 1e-3)
        assert np.abs(tr.tau[:, k]).max() <= link.limits.torque * (1 + 1e-3)
    knots = result.details["stages"]["pushoff"]
    steps = np.diff(knots["t"])
    rates = np.abs(np.diff(np.asarray(knots["tau"]), axis=0)) / steps[:, None]
    assert rates.max() <= settings.torque_rate_limit * (1 + 1e-6)
    assert tr.q[0] == pytest.approx(plan_heuristic(case_problem(case)).trajectory.q[0], abs=1e-12)
    assert np.abs(tr.qd[0]).max() == 0.0


def test_refining_the_knots_changes_the_peaks_little(planner, flat):
    fine = planner.solve(optimized(3, **{"collocation.knots": 100}))
    assert fine.success
    ratio = fine.metrics.max_abs_torque.to_array() / flat.metrics.max_abs_torque.to_array()
    assert np.abs(ratio - 1).max() < 0.02


def test_trapezoidal_and_hermite_simpson_agree(planner, flat):
    hermite = planner.solve(optimized(3, **{"collocation.scheme": "hermite_simpson"}))
    assert hermite.success
    ratio = hermite.metrics.max_abs_torque.to_array() / flat.metrics.max_abs_torque.to_array()
    assert np.abs(ratio - 1).max() < 0.02
    assert hermite.metrics.takeoff_time == pytest.approx(flat.metrics.takeoff_time, rel=0.01)


def test_forward_and_inverse_dynamics_give_the_same_optimum(planner, flat):
    forward = planner.solve(optimized(3, **{"collocation.dynamics": "forward"}))
    assert forward.success
    assert forward.solver["objective"] == pytest.approx(flat.solver["objective"], rel=1e-6)
    assert np.allclose(forward.trajectory.tau, flat.trajectory.tau, atol=1e-4)


def test_peak_torque_objective_beats_the_heuristic_at_every_joint(planner):
    """With a push-off of up to 1 s every joint's peak is below the heuristic's (with the default
    0.5 s cap the hip is not: docs/optimizer.md)."""
    problem = optimized(3, **{"collocation.objective": "peak_torque",
                              "collocation.duration": {"min": 0.05, "max": 1.0}})
    result = planner.solve(problem)
    assert result.success
    heuristic = plan_heuristic(case_problem(3)).metrics.max_abs_torque.to_array()
    assert np.all(result.metrics.max_abs_torque.to_array() < heuristic)


def test_objectives_order_as_expected(planner, flat):
    fastest = planner.solve(optimized(3, **{"collocation.objective": "time"}))
    mixed = planner.solve(optimized(3, **{"collocation.objective": {"torque_squared": 1.0,
                                                                    "time": 1.0}}))
    assert fastest.success and mixed.success
    assert fastest.metrics.takeoff_time < mixed.metrics.takeoff_time < flat.metrics.takeoff_time
    assert set(mixed.solver["objective_terms"]) == {"torque_squared", "time"}
    assert mixed.solver["objective_terms"]["time"] == pytest.approx(mixed.metrics.takeoff_time)
    # the effort optimum has the least effort of the three
    effort = {name: r.solver.get("objective_terms", {}).get("torque_squared")
              for name, r in (("flat", flat), ("mixed", mixed))}
    assert effort["flat"] < effort["mixed"]


def test_warm_start_at_a_neighbouring_tilt_takes_fewer_iterations(planner, flat):
    neighbour = optimized(3, tilt="1 deg")
    cold = planner.solve(neighbour)
    warm = planner.solve(neighbour, warm_start=flat)
    assert cold.success and warm.success
    assert warm.solver["warm_start"] and not cold.solver["warm_start"]
    assert warm.solver["iterations"] < cold.solver["iterations"]
    assert warm.solver["objective"] == pytest.approx(cold.solver["objective"], rel=1e-5)


def test_warm_start_from_a_saved_result(planner, flat, tmp_path):
    flat.write(tmp_path / "flat")
    back = PlanResult.read(tmp_path / "flat")
    assert back.solution["x"] == flat.solution["x"]
    warm = planner.solve(optimized(3, tilt="-1 deg"), warm_start=back)
    assert warm.success and warm.solver["warm_start"]


def test_a_warm_start_read_without_the_trajectory_starts_the_same_solve(planner, flat, tmp_path):
    """A sweep sends a neighbour's summary.json and solution.json only (WarmStart.parse): the
    solve starts from what a whole result read back gives it, iterate for iterate."""
    flat.write(tmp_path / "flat")
    texts = {name: (tmp_path / "flat" / name).read_text() for name in ("summary.json",
                                                                       "solution.json")}
    parsed = WarmStart.parse(texts["summary.json"], texts["solution.json"], tmp_path / "flat")
    assert parsed == WarmStart.of(PlanResult.read(tmp_path / "flat"))
    assert parsed.phases == ("pushoff",) and parsed.solution["x"] == flat.solution["x"]
    neighbour = optimized(3, tilt="-1 deg")
    from_parsed = planner.solve(neighbour, warm_start=parsed)
    from_result = planner.solve(neighbour, warm_start=PlanResult.read(tmp_path / "flat"))
    assert from_parsed.solver["warm_start"]
    assert from_parsed.solver["iterations"] == from_result.solver["iterations"]
    assert from_parsed.solver["objective"] == from_result.solver["objective"]


@pytest.mark.parametrize("change, message", [
    (lambda s: s["problem"].update(phases="pushoff"),
     r"summary\.json: problem\.phases: must be a list of phase names"),
    (lambda s: s["details"].update(stages=[]), r"summary\.json: details\.stages: must be a mapping"),
])
def test_a_malformed_warm_start_is_refused_naming_the_entry(flat, tmp_path, change, message):
    flat.write(tmp_path / "flat")
    summary = json.loads((tmp_path / "flat" / "summary.json").read_text())
    change(summary)
    with pytest.raises(ResultError, match=message):
        WarmStart.parse(json.dumps(summary), None, tmp_path / "flat")


def test_a_torque_limit_below_what_the_jump_needs_is_a_failed_result(planner, tmp_path, capsys):
    limits = {f"robot.links[{k}].limits.torque": 1.0 for k in range(3)}
    problem = optimized(3, takeoff_velocity=1.0, **limits)
    result = planner.solve(problem)
    assert not result.success and result.status == "failed"
    assert "relaxing torque_limit makes it solvable" in result.message
    assert "torque_limit knee" in result.message
    result.write(tmp_path / "failed")          # the last iterate is kept, as a result
    assert PlanResult.read(tmp_path / "failed").success is False
    # the CLI exits 1 with that message
    path = tmp_path / "infeasible.yaml"
    import yaml

    data = problem.to_data()
    path.write_text(yaml.safe_dump(data))
    assert main(["solve", str(path), "--out", str(tmp_path / "cli")]) == 1
    assert "torque_limit" in capsys.readouterr().err


@pytest.mark.parametrize("overrides, message", [
    ({"robot.links[1].limits.torque": 0.5},
     r"robot\.links\[1\]\.limits\.torque: 0\.5 N·m is below the static torque 0\.84"),
    ({"friction_coefficient": 0.1, "tilt": "pi/18"},
     r"friction_coefficient: μ = 0\.1 is below tan\|φ\| = 0\.176"),
    ({"robot.links[2].limits.position": ["0 deg", "40 deg"]},
     r"robot\.links\[2\]\.limits\.position: the start posture's hip angle"),
    ({"collocation.zmp_margin": 0.06},
     r"collocation\.zmp_margin: 0\.06 m is not met by the start posture"),
])
def test_contradictory_limits_are_caught_before_solving(planner, overrides, message):
    with pytest.raises(ProblemError, match=message):
        planner.solve(optimized(3, **overrides))


def test_actuator_envelope_is_respected(planner):
    envelope = {f"robot.links[{k}].actuator": {"stall_torque": 2.5, "no_load_speed": 15.0}
                for k in range(3)}
    result = planner.solve(optimized(3, **envelope))
    assert result.success
    knots = result.details["stages"]["pushoff"]
    tau, qd = np.abs(np.asarray(knots["tau"])), np.abs(np.asarray(knots["qd"]))
    assert np.all(tau <= 2.5 * (1 - qd / 15.0) + 1e-6)


def test_paper_sampling_of_an_optimized_plan(planner):
    result = planner.solve(optimized(3, **{"evaluation.mode": "paper"}))
    assert result.success and len(result.trajectory) == 30
    assert result.metrics.takeoff_time > 0 and math.isfinite(result.metrics.zmp_margin_paper)


def test_interpreted_fallback_without_a_compiler(planner, flat, monkeypatch, tmp_path):
    import jumpopt.jit as jit

    monkeypatch.setattr(jit.shutil, "which", lambda name: None)
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv(jit.CACHE_VARIABLE, str(tmp_path))
    with pytest.warns(UserWarning, match="no C compiler found"):
        result = CollocationPlanner().solve(optimized(3, **{"collocation.jit": True}))
    assert result.success and result.solver["evaluation"] == "expanded"   # not "compiled"
    assert result.solver["objective"] == pytest.approx(flat.solver["objective"], rel=1e-8)


def test_fatrop_solves_the_same_nlp(planner, flat):
    """FATROP solves the stage-wise form of the trapezoidal, inverse-dynamics NLP."""
    result = planner.solve(optimized(3, **{"collocation.solver": "fatrop"}))
    assert result.success, result.message
    assert result.solver["objective"] == pytest.approx(flat.solver["objective"], rel=1e-5)
    assert np.abs(result.trajectory.tau - flat.trajectory.tau).max() < 1e-3
    assert abs(result.metrics.momentum_takeoff) <= 1e-6
    peak = planner.solve(optimized(3, **{"collocation.solver": "fatrop",
                                         "collocation.objective": "peak_torque"}))
    reference = planner.solve(optimized(3, **{"collocation.objective": "peak_torque"}))
    assert peak.success
    assert peak.solver["objective"] == pytest.approx(reference.solver["objective"], rel=1e-4)


def test_the_transcription_orders_every_phase_list_stage_wise(model):
    """One transcription for every phase list: blocks per stage, each knot's transitions first
    (FATROP's structure), the junctions the phases need."""
    from jumpopt.ocp.transcription import Structure, Transcription

    for phases, junctions in ((["pushoff"], ["start", "takeoff"]),
                              (["pushoff", "flight"], ["start", "takeoff", "liftoff", "touchdown"]),
                              (["pushoff", "flight", "landing"],
                               ["start", "takeoff", "liftoff", "impact", "touchdown", "rest"])):
        problem = optimized(3, phases=phases, **{"collocation.knots": 6, "flight.knots": 5,
                                                 "landing.knots": 5})
        nlp = Transcription(model, Structure.of(problem))
        assert [stage.name for stage in nlp.stages] == phases
        assert sorted(j.label for j in nlp.junctions) == sorted(junctions)
        assert {name.split(".")[0] for name in nlp.variables.blocks} == set(phases)
        rows: dict[int, dict[bool, list[int]]] = {}
        for stage in nlp.stages:
            for name, group in stage.groups.items():
                block = nlp.constraints.blocks[name]
                for column in range(block.columns):
                    knot = rows.setdefault(group.first + column, {True: [], False: []})
                    knot[group.transition] += block.indices[:, column].tolist()
        assert len(rows) == sum(stage.knots for stage in nlp.stages)
        for knot in rows.values():          # each knot's transitions come before its path rows
            if knot[True] and knot[False]:
                assert max(knot[True]) < min(knot[False])


def test_optimized_problem_files_are_the_paper_cases():
    from conftest import PROBLEMS
    from jumpopt.problem import load_problem

    for case in range(1, 11):
        problem = load_problem(PROBLEMS / "optimized" / f"case{case:02d}.yaml")
        paper = case_problem(case, "exact")
        assert problem.method == "collocation"
        for field in ("tilt", "takeoff_velocity", "initial_hip_angle", "final_hip_angle", "com_y",
                      "adjust_com_y", "robot"):
            assert getattr(problem, field) == getattr(paper, field), (case, field)


# -- mesh refinement -------------------------------------------------------------------------------
MOTORS_2NM = {f"robot.links[{k}].limits.torque": 2.0 for k in range(3)}


def test_refinement_splits_where_the_dynamics_fail_between_the_knots(planner):
    """A peak-torque push-off at −7° with 2 N·m motors: on the uniform mesh the written torques
    miss the motion's dynamics by up to 1.7 % of the limit between the knots; one split fixes it,
    and on the refined mesh every check holds between the knots."""
    problem = optimized(3, tilt="-7 deg", **{"collocation.objective": "peak_torque"},
                        **MOTORS_2NM)
    result = planner.solve(problem)
    assert result.success, result.message
    refinement = result.details["refinement"]
    first, last = refinement["rounds"][0], refinement["rounds"][-1]
    assert not first["ok"] and first["split"]["pushoff"] >= 1
    assert first["checks"]["pushoff.dynamics.ankle"]["worst_excess"] > 0.01
    assert last["ok"] and refinement["converged"]
    assert refinement["knots"]["pushoff"] > problem.collocation.knots
    for check in last["checks"].values():
        assert check["worst_excess"] <= check["tolerance"]
    # the result's own knots are the refined mesh, not uniform
    steps = np.diff(result.details["stages"]["pushoff"]["t"])
    assert steps.max() > 1.5 * steps.min()
    single = planner.solve(with_overrides(problem, {"collocation.refine": False}))
    assert single.details["stages"]["pushoff"]["t"] != result.details["stages"]["pushoff"]["t"]
    assert single.details["refinement"]["rounds"] == []
    # a neighbour planned on the same initial mesh starts on the refined one
    neighbour = planner.solve(with_overrides(problem, {"tilt": "-6 deg"}), warm_start=result)
    assert neighbour.details["warm_start"]["guess"] == "solution" and neighbour.solver["warm_start"]
    assert neighbour.details["refinement"]["knots"]["pushoff"] >= refinement["knots"]["pushoff"]


def test_a_tolerance_the_cap_cannot_reach_is_a_failed_result(planner):
    problem = optimized(3, tilt="-7 deg", **{"collocation.objective": "peak_torque",
                                             "collocation.refine": {"max_rounds": 1,
                                                                    "residual": 1e-6}},
                        **MOTORS_2NM)
    result = planner.solve(problem)
    assert not result.success and result.status == "failed"
    assert "mesh refinement stopped after 1 rounds (collocation.refine.max_rounds)" in result.message
    assert "pushoff.dynamics." in result.message
    assert not result.details["refinement"]["converged"]


def test_the_knot_cap_is_reported(planner):
    problem = optimized(3, tilt="-7 deg", **{"collocation.objective": "peak_torque",
                                             "collocation.refine": {"max_knots": 50}},
                        **MOTORS_2NM)
    result = planner.solve(problem)
    assert not result.success
    assert "mesh refinement stopped at the knot cap 50 (collocation.refine.max_knots)" in \
        result.message


@pytest.mark.parametrize("settings, message", [
    ({"max_rounds": 0}, r"collocation\.refine\.max_rounds"),
    ({"max_knots": 3}, r"collocation\.refine\.max_knots"),
    ({"distance": -1.0}, r"collocation\.refine\.distance"),
    ({"sharpness": 1}, r"collocation\.refine\.sharpness"),
])
def test_bad_refinement_settings_are_refused(settings, message):
    with pytest.raises(ProblemError, match=message):
        optimized(3, **{"collocation.refine": settings})


def test_trapezoidal_and_hermite_simpson_agree_after_refinement(planner):
    """Both refined to the same tolerances: the min–max objective within 1 %, the peaks within
    4 % (measured: ankle 3.1 %, knee 1.1 %, hip 0.2 %; the ankle's peak is flat in the min–max)."""
    problem = optimized(3, tilt="-7 deg", **{"collocation.objective": "peak_torque"},
                        **MOTORS_2NM)
    trapezoid = planner.solve(problem)
    hermite = planner.solve(with_overrides(problem, {"collocation.scheme": "hermite_simpson"}))
    assert trapezoid.success and hermite.success, hermite.message
    ratio = hermite.metrics.max_abs_torque.to_array() / trapezoid.metrics.max_abs_torque.to_array()
    assert np.abs(ratio - 1).max() < 0.04
    assert hermite.solver["objective"] == pytest.approx(trapezoid.solver["objective"], rel=0.01)


def test_a_plan_at_its_torque_limit_is_refined_until_the_verdict_holds(planner):
    """A 1 N·m knee at π/18: on the uniform mesh the torque the motion needs exceeds the limit
    by 0.12 % between two knots (the verdict's tolerance is 0.1 %); one split fixes it."""
    from jumpopt.judge import plan_verdict

    problem = optimized(1, **{"robot.links[1].limits.torque": 1.0})
    result = planner.solve(problem)
    assert result.success, result.message
    first = result.details["refinement"]["rounds"][0]
    assert first["checks"]["pushoff.motion_torque_limit.knee"]["worst_excess"] > 1e-3
    assert plan_verdict(result).ok
    single = planner.solve(with_overrides(problem, {"collocation.refine": False}))
    assert not plan_verdict(single).ok


def test_the_amf_ordering_reaches_the_same_optimum(planner, flat):
    """MUMPS' AMF ordering (``ipopt_options: {mumps_pivot_order: 2}``, allowed) changes how the
    KKT systems are factorized, not the iterates: the same optimum in as many iterations."""
    amf = planner.solve(optimized(3, **{"collocation.ipopt_options": {"mumps_pivot_order": 2}}))
    assert amf.success
    assert amf.solver["objective"] == pytest.approx(flat.solver["objective"], rel=1e-6)
    assert amf.solver["iterations"] == flat.solver["iterations"]


def test_iterations_stay_flat_as_the_knots_grow(planner):
    """Case 3 (problems/optimized/case03.yaml) on one mesh of N knots converges in 21 iterations
    at N = 100, 23 at 200 and 14–15 from 400 to 1000 (benchmarks/bench_scaling.py; N = 100 here,
    the larger ones cost seconds): at most 25."""
    problem = with_overrides(load_problem(PROBLEMS / "optimized" / "case03.yaml"),
                             {"collocation.knots": 100, "collocation.refine": False})
    result = planner.solve(problem)
    assert result.success, result.message
    assert result.solver["iterations"] <= 25


def _problem_file(problem, path):
    import yaml

    path.write_text(yaml.safe_dump(problem.to_data()))
    return str(path)


def test_solve_starts_from_the_result_folder_it_is_given(planner, flat, tmp_path, capsys):
    """``jumpopt solve --warm-start``: a neighbour's solution, a few iterations, the cold
    optimum; the result records the problem it started from (a cold one: none)."""
    flat.write(tmp_path / "flat")
    neighbour = optimized(3, tilt="1 deg")
    cold = planner.solve(neighbour)
    code = main(["solve", _problem_file(neighbour, tmp_path / "p.yaml"), "--out",
                 str(tmp_path / "warm"), "--warm-start", str(tmp_path / "flat")])
    assert code == 0, capsys.readouterr().err
    warm = PlanResult.read(tmp_path / "warm")
    assert warm.details["warm_start"] == {"problem_hash": flat.problem.digest(),
                                          "guess": "solution", "predictor": None}
    assert cold.details["warm_start"] is None
    assert warm.solver["iterations"] <= 5 < cold.solver["iterations"]
    assert warm.solver["objective"] == pytest.approx(cold.solver["objective"], rel=1e-8)


def test_a_warm_start_with_other_knots_gives_its_motion_on_the_problems_knots(planner, flat):
    """The knot count the problem asks for wins over the warm start's (a sweep over knots)."""
    result = planner.solve(optimized(3, **{"collocation.knots": 40}), warm_start=flat)
    assert result.success and not result.solver["warm_start"]
    assert result.details["refinement"]["knots"] == {"pushoff": 40}
    assert result.details["warm_start"] == {"problem_hash": flat.problem.digest(),
                                            "guess": "stage motions", "predictor": None}


def _failed(folder):
    summary = json.loads((folder / "summary.json").read_text())
    summary.update(success=False, status="failed")
    (folder / "summary.json").write_text(json.dumps(summary))


@pytest.mark.parametrize("source, message", [
    ("missing", r"--warm-start: \S+missing: result folder not found"),
    ("empty", r"--warm-start: \S+summary\.json: missing from the result folder"),
    ("heuristic", r"--warm-start \S+: it is a heuristic plan, not a collocation one; name the "
                  r"folder of a successful collocation result"),
    ("failed", r"--warm-start \S+: its plan did not succeed; name the folder"),
])
def test_a_warm_start_folder_that_cannot_serve_exits_2(flat, tmp_path, capsys, source, message):
    folder = tmp_path / source
    if source == "empty":
        folder.mkdir()
    elif source == "heuristic":
        plan_heuristic(case_problem(3)).write(folder)
    elif source == "failed":
        flat.write(folder)
        _failed(folder)
    problem = _problem_file(optimized(3, tilt="1 deg"), tmp_path / "p.yaml")
    code = main(["solve", problem, "--out", str(tmp_path / "out"), "--warm-start", str(folder)])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert re.search(message, err), err
    assert not (tmp_path / "out").exists()


def test_a_direct_planner_refuses_a_warm_start(flat, tmp_path, capsys):
    flat.write(tmp_path / "flat")
    problem = _problem_file(case_problem(3), tmp_path / "p.yaml")
    code = main(["solve", problem, "--out", str(tmp_path / "out"), "--warm-start",
                 str(tmp_path / "flat")])
    err = capsys.readouterr().err
    assert code == 2 and "has method: heuristic, which plans directly; only method: " \
        "collocation starts from an earlier result" in err
