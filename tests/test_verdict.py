"""The one verdict: every check, sample by sample, on the plan's own motion between its samples."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from conftest import make_problem
from jumpopt.heuristic import plan_heuristic
from jumpopt.judge import dense_motion, judge, plan_checks, plan_verdict, with_verdict
from jumpopt.metrics import on_landed_foot
from jumpopt.problem import with_overrides
from jumpopt.result import PlanResult
from jumpopt.verdict import (
    TOLERANCES,
    Verdict,
    Violation,
    sample_checks,
    touchdown_checks,
    verdict_of,
)


@pytest.fixture(scope="module")
def plan():
    return plan_heuristic(make_problem())


@pytest.fixture(scope="module")
def motion(plan):
    return dense_motion(plan)


def series(checks, check, joint=None):
    (found,) = [c for c in checks if c.check == check and c.joint == joint]
    return found


def test_the_paper_plan_fails_the_zmp_check_and_nothing_else(plan, motion):
    verdict = plan_verdict(plan, motion=motion)
    assert not verdict.ok and [v.check for v in verdict.violations] == ["zmp"]
    zmp = verdict.violations[0]
    # the same number as the judged metric: one formula, one grid
    assert zmp.value == pytest.approx(judge(plan, motion=motion).metrics.zmp_margin, abs=1e-15)
    assert zmp.value == pytest.approx(-0.03419, abs=1e-5) and zmp.unit == "m"
    assert "34.19 mm outside the sole" in zmp.message and "push-off" in zmp.where


def test_friction_and_zmp_apply_only_while_the_ground_carries_the_threshold(plan, model, motion):
    checks = sample_checks(model, plan.problem, motion)
    loaded = motion.grf_normal >= 0.1 * model.total_mass * model.gravity
    for name in ("zmp", "friction"):
        check = series(checks, name)
        assert np.array_equal(check.applies, loaded) and np.all(check.excess[~loaded] == -math.inf)
    assert series(checks, "normal_force").applies.all()


def test_a_torque_limit_is_checked_between_the_samples(model):
    """Five samples miss the knee's peak; the dense motion does not."""
    coarse = plan_heuristic(make_problem(evaluation={"samples": 5}))
    dense_peak = float(np.abs(dense_motion(coarse).tau[:, 1]).max())
    sampled_peak = float(np.abs(coarse.trajectory.tau[:, 1]).max())
    assert sampled_peak < dense_peak * (1 - 4 * TOLERANCES.limit_fraction)
    limit = 0.5 * (sampled_peak + dense_peak)
    tight = with_overrides(coarse.problem, {"robot.links[1].limits.torque": limit})
    verdict = plan_verdict(replace(coarse, problem=tight))
    (torque,) = [v for v in verdict.violations if v.check == "torque_limit"]
    assert torque.value == pytest.approx(dense_peak, rel=1e-9) and torque.limit == limit
    assert "knee torque |1.5" in torque.message and torque.where.startswith("push-off, knee, t =")


@pytest.mark.parametrize("fraction, holds", [(1 - 0.5 * TOLERANCES.limit_fraction, True),
                                             (1 - 2 * TOLERANCES.limit_fraction, False)])
def test_the_stated_tolerance_of_a_limit(plan, motion, model, fraction, holds):
    peak = float(np.abs(motion.qd[:, 2]).max())
    tight = with_overrides(plan.problem, {"robot.links[2].limits.velocity": peak * fraction})
    check = series(sample_checks(model, tight, motion), "velocity_limit", "hip")
    assert check.holds is holds


def test_the_actuator_envelope(plan, motion, model):
    robot = plan.problem.robot.model_dump(mode="json")
    robot["links"][1]["actuator"] = {"stall_torque": 2.0, "no_load_speed": 10.0}
    problem = with_overrides(plan.problem, {"robot": robot})
    check = series(sample_checks(model, problem, motion), "actuator_envelope", "knee")
    available = 2.0 * (1 - np.abs(motion.qd[:, 1]) / 10.0)
    assert np.allclose(check.excess, np.abs(motion.tau[:, 1]) - available)
    assert not check.holds and check.violation().unit == "N·m"


def test_a_landing_is_judged_on_the_landed_foot(plan, motion, model):
    """The same stance motion, moved to a foot landed elsewhere, gets the same ZMP check."""
    here = series(sample_checks(model, plan.problem, motion), "zmp")
    moved = on_landed_foot(motion, np.array([0.02, 0.31]), plan.problem.tilt)
    there = series(sample_checks(model, plan.problem, moved, phase="landing"), "zmp")
    assert np.allclose(here.value, there.value, atol=1e-12) and there.phase == "landing"


@pytest.fixture(scope="module")
def flying():
    return plan_heuristic(make_problem(phases=["pushoff", "flight"]))


def test_a_flight_below_the_plane_fails_its_clearance(model, flying):
    checks, checked = plan_checks(flying)
    assert "flight on its 201 samples" in checked and "touchdown" in checked
    assert all(c.holds for c in checks if c.check.startswith(("flight", "touchdown")))
    flight = flying.trajectory.select("flight")
    sunk = replace(flight, foot=flight.foot - [0.01, 0.0, 0.0])
    toe = series(sample_checks(model, flying.problem, sunk, phase="flight"), "flight_clearance",
                 "toe")
    assert not toe.holds and toe.value[0] == pytest.approx(-0.01, abs=1e-12)


def test_the_touchdown_attitude_and_cog_are_checked(model, flying):
    touchdown = flying.phases["flight"]["touchdown"]
    assert math.degrees(touchdown["attitude_error"]) == pytest.approx(0.06, abs=0.01)
    allowed = flying.problem.flight.attitude_tolerance + TOLERANCES.length / model.foot_length
    tilted = {**touchdown, "attitude_error": -1.01 * allowed, "cog_margin": -0.001}
    verdict = verdict_of(touchdown_checks(model, flying.problem, tilted, 0.3))
    assert [v.check for v in verdict.violations] == ["touchdown_attitude", "touchdown_cog"]
    assert "lands -0.7" in verdict.violations[0].message


def test_the_verdict_travels_with_the_result(plan, tmp_path):
    judged = with_verdict(plan)
    back = PlanResult.read(judged.write(tmp_path / "r"))
    assert back.verdict == judged.verdict and back.flat_row()["verdict.ok"] is False
    assert Verdict.from_data(judged.verdict.to_data()) == judged.verdict


def test_nan_counts_against_a_plan_and_empty_checks_hold(plan, motion, model):
    broken = replace(motion, tau=np.where(np.arange(len(motion))[:, None] == 3, np.nan,
                                          motion.tau))
    assert not series(sample_checks(model, plan.problem, broken), "torque_limit", "ankle").holds
    assert verdict_of([]) == Verdict(ok=True)
    assert Violation.from_data(Violation("zmp", "x", math.nan, 0.0, "m", "m").to_data()).limit == 0


def test_an_unknown_phase_is_refused(plan, motion, model):
    with pytest.raises(ValueError, match="phase: unknown phase 'swing'"):
        sample_checks(model, plan.problem, motion, phase="swing")
