"""Tilt scenarios (``collocation.tilt_scenarios``): one push-off motion whose torques and ground
constraints hold at several tilts (docs/optimizer.md)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from conftest import PROBLEMS
from jumpopt.errors import ProblemError
from jumpopt.heuristic import HeuristicPlan
from jumpopt.judge import plan_verdict, with_verdict
from jumpopt.ocp.stages import StageInterpolant
from jumpopt.ocp.transcription import Structure
from jumpopt.optimizer import CollocationPlanner
from jumpopt.problem import load_problem, with_overrides
from jumpopt.robot import JOINTS, leg_model

SCENARIO = math.radians(9.0)


def tilted(**overrides):
    """The 10° comparison problem, optimized on a small mesh."""
    base = load_problem(PROBLEMS / "compare_tilt_10deg.yaml")
    return with_overrides(base, {"method": "collocation", "collocation.knots": 20, **overrides})


@pytest.fixture(scope="module")
def scenario_plan():
    return with_verdict(CollocationPlanner().solve(tilted(**{
        "collocation.tilt_scenarios": ["9 deg"]})))


def test_scenario_margins_hold_between_the_knots(scenario_plan):
    """The plan's push-off interpolant re-evaluated at 9° by the shared metric code on 2001
    instants (between its knots): the torque the motion needs within the limits, the ZMP on the
    sole with the NLP's 10 mm margin (to the refinement's 0.5 mm) and friction within μ while
    N ≥ 10 % of M·g, N ≥ 0 until the load's last fall below that; the reported margins agree
    (measured: 15.8 mm ZMP margin at 9°, against 1.6 mm for the nominal plan of 50 knots)."""
    result = scenario_plan
    assert result.success and result.verdict.ok, (result.message, result.verdict.lines())
    problem = result.problem
    model = leg_model(problem.robot)
    plan = StageInterpolant.from_data(result.details["stages"]["pushoff"])
    t = np.linspace(0.0, plan.duration, 2001)
    q, qd, qdd, _ = plan(t)
    at = model.evaluate(q, qd, qdd, SCENARIO)
    weight = model.total_mass * model.gravity
    limits = np.array([link.limits.torque for link in problem.robot.links])
    assert np.all(np.abs(at["tau"]) <= limits * (1 + 1e-3))
    loaded = at["grf_normal"] >= problem.metrics.zmp_force_threshold * weight
    heel = -model.foot_length * math.cos(SCENARIO)
    inside = np.minimum(-at["zmp_y"], at["zmp_y"] - heel)[loaded]
    assert inside.min() >= problem.collocation.zmp_margin - 5e-4
    ratio = np.abs(at["grf_tangential"][loaded]) / at["grf_normal"][loaded]
    assert ratio.max() <= problem.friction_coefficient * (1 + 1e-3)
    judged = t <= t[loaded].max()
    assert at["grf_normal"][judged].min() >= -1e-3 * weight
    (report,) = result.details["tilt_scenarios"]
    assert report["tilt"] == pytest.approx(SCENARIO) and report["holds"]
    # the verdict's grid also holds the instant the load crosses the threshold, where the ZMP's
    # extreme lies: its margin is the smaller, and within the refinement's tolerance too
    assert problem.collocation.zmp_margin - 5e-4 <= report["zmp_margin"] <= inside.min() + 1e-9
    assert report["friction_ratio_max"] == pytest.approx(ratio.max(), rel=1e-2)
    for k, joint in enumerate(JOINTS):
        assert report["peak_torque"][joint] == pytest.approx(np.abs(at["tau"][:, k]).max(),
                                                             rel=1e-3)
    # the nominal tilt keeps its own take-off: the plan's written torque is the nominal's
    nominal = model.evaluate(q, qd, qdd, problem.tilt)["tau"]
    assert np.abs(plan(t)[3] - nominal).max() < 0.02 * limits.max()
    assert np.abs(at["tau"] - nominal).max() > 0.02      # gravity's direction changed the torque


def test_the_verdict_judges_every_scenario(scenario_plan):
    """The same plan judged with scenarios it was not planned for (±3°) is not ok, and the
    violation names the scenario's tilt."""
    wider = with_overrides(scenario_plan.problem,
                           {"collocation.tilt_scenarios": ["7 deg", "13 deg"]})
    verdict = plan_verdict(replace(scenario_plan, problem=wider))
    assert not verdict.ok
    assert any("scenario tilt φ = 7°" in line or "scenario tilt φ = 13°" in line
               for line in verdict.lines())


def test_the_scenario_count_not_the_tilts_is_the_structure():
    """Scenario tilts are NLP parameters: the built NLP (and the cached solver) is shared by
    scenarios of equal count; the nominal tilt itself adds none."""
    one = Structure.of(tilted(**{"collocation.tilt_scenarios": ["9 deg"]}))
    other = Structure.of(tilted(**{"collocation.tilt_scenarios": ["11 deg", "10 deg"]}))
    spread = Structure.of(tilted(**{"collocation.tilt_scenarios": {"spread": "1 deg",
                                                                    "count": 3}}))
    assert one == other and one.scenarios == 1
    assert spread.scenarios == 2 and spread != one
    assert Structure.of(tilted()).scenarios == 0


def test_the_spread_form_spreads_around_the_tilt():
    problem = tilted(**{"collocation.tilt_scenarios": {"spread": "2 deg", "count": 5}})
    assert np.degrees(problem.scenario_tilts) == pytest.approx([8, 9, 11, 12])
    centred = tilted(**{"collocation.tilt_scenarios": {"nominal": "0 deg", "spread": "1 deg",
                                                       "count": 2}})
    assert np.degrees(centred.scenario_tilts) == pytest.approx([-1, 1])


@pytest.mark.parametrize("value, message", [
    ([], r"collocation\.tilt_scenarios: must list at least one tilt"),
    (["5 deg", 2.0], r"collocation\.tilt_scenarios: \[1\]: 2\.0 rad is not a tilt a foot can "
                     r"stand on"),
    (list(range(10)), r"collocation\.tilt_scenarios: at most 9 tilts"),
    ("10 deg", r"collocation\.tilt_scenarios: must be a list of tilts"),
    ({"spread": "1 deg", "count": 1}, r"collocation\.tilt_scenarios: count: must lie in \[2, 9\]"),
    ({"spread": "1 deg", "count": 2.5}, r"collocation\.tilt_scenarios: count: must be a whole"),
    ({"spread": "-1 deg", "count": 3}, r"collocation\.tilt_scenarios: spread: must be ≥ 0"),
    ({"spread": "1 deg"}, r"collocation\.tilt_scenarios: the spread form needs spread"),
    ({"spread": 0.1, "count": 3, "step": 1}, r"collocation\.tilt_scenarios: unknown key"),
    ({"nominal": "100 deg", "spread": 0.1, "count": 3},
     r"collocation\.tilt_scenarios: nominal: .* is not a tilt a foot can stand on"),
    ({"spread": "85 deg", "count": 3},
     r"collocation\.tilt_scenarios: nominal ± spread reaches 1\.65806 rad"),
])
def test_bad_tilt_scenarios_are_refused(value, message):
    with pytest.raises(ProblemError, match=message):
        tilted(**{"collocation.tilt_scenarios": value})


def test_a_scenario_the_foot_slips_on_at_rest_is_refused():
    problem = tilted(**{"collocation.tilt_scenarios": ["40 deg"]})
    with pytest.raises(ProblemError, match=r"collocation\.tilt_scenarios: at the scenario tilt "
                                           r"0\.698132 rad the foot slips even at rest"):
        CollocationPlanner().solve(problem)


def test_a_scenario_the_start_posture_cannot_hold_is_refused():
    """An ankle limit between the static torque of the start posture at 10° and at 30°."""
    problem = tilted()
    model = leg_model(problem.robot)
    ankle, hip = HeuristicPlan.build(problem).start
    start = np.array([ankle, -hip, hip])
    nominal, steep = (abs(float(np.asarray(model.gravity_torque(start, phi)).ravel()[0]))
                      for phi in (problem.tilt, math.radians(30)))
    assert steep > nominal
    limited = tilted(**{"collocation.tilt_scenarios": ["30 deg"], "friction_coefficient": 1.0,
                        "robot.links[0].limits.torque": (nominal + steep) / 2})
    with pytest.raises(ProblemError, match=r"collocation\.tilt_scenarios: at the scenario tilt "
                                           r"0\.523599 rad the start posture needs .* at the "
                                           r"ankle"):
        CollocationPlanner().solve(limited)
