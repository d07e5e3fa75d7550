"""The flight clearance: one requirement, rising like t³ after lift-off (the foot leaves the plane
at rest) and falling linearly before touchdown, shared by the NLP, refinement and the verdict."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from jumpopt.ocp.stages import StageInterpolant
from jumpopt.optimizer import CollocationPlanner
from jumpopt.problem import CLEARANCE_APPROACH_SPEED, CLEARANCE_LIFT_RATE, required_clearance, with_overrides
from jumpopt.reproduce import case_problem
from jumpopt.robot import leg_model
from jumpopt.verdict import clearance_checks

#: An active clearance for the whole-jump test: above what the effort optimum lifts the foot to
#: by itself (about 7 mm at its apex), so the constraint binds.
ACTIVE_CLEARANCE = 0.008


def test_the_requirement_starts_cubic_saturates_and_ends_linear():
    c, duration = 0.003, 0.1
    t = np.array([0.0, 1e-3, 0.05, duration - 1e-4, duration])
    height = required_clearance(c, t, duration)
    assert height.shape == t.shape and height[0] <= 1e-12 and height[-1] <= 1e-12
    # lift-off: zero height, slope and curvature, a·t³ at first
    assert height[1] == pytest.approx(CLEARANCE_LIFT_RATE * 1e-9, rel=1e-3)
    assert height[2] == pytest.approx(c, rel=0.01)                 # mid-flight: nearly c
    assert np.all(height <= c)
    # touchdown: linear, at the approach speed
    assert height[3] == pytest.approx(CLEARANCE_APPROACH_SPEED * 1e-4, rel=0.01)
    assert np.all(required_clearance(0.0, t, duration) <= 1e-12)    # nothing, and no 0/0
    # more clearance never requires less
    assert np.all(required_clearance(0.01, t, duration) >= height)


def test_the_nlp_and_the_checks_read_the_same_requirement():
    """The CasADi form (clearance a parameter, duration a variable) equals the numeric one."""
    c, T = ca.SX.sym("c"), ca.SX.sym("T")
    t = ca.SX.sym("t", 1, 5)
    symbolic = ca.Function("required", [c, t, T], [required_clearance(c, t, T)])
    instants = np.linspace(0.0, 0.12, 5)
    numeric = required_clearance(0.004, instants, 0.12)
    assert np.allclose(np.asarray(symbolic(0.004, instants[None, :], 0.12)).ravel(), numeric,
                       rtol=1e-12, atol=1e-15)


@pytest.fixture(scope="module")
def cleared():
    problem = with_overrides(case_problem(3, "exact"), {
        "method": "collocation", "phases": ["pushoff", "flight", "landing"],
        "collocation.knots": 20, "flight.knots": 10, "landing.knots": 10,
        "flight.clearance": ACTIVE_CLEARANCE})
    return CollocationPlanner().solve(problem)


def test_a_whole_jump_holds_its_clearance_between_the_knots(cleared):
    assert cleared.success, cleared.message
    problem = cleared.problem
    flight = StageInterpolant.from_data(cleared.details["stages"]["flight"])
    t = np.linspace(0.0, flight.duration, 2001)
    Q = flight(t)[0]
    heights = np.asarray(leg_model(problem.robot).floating.plane_heights.map(len(t))(
        Q.T, problem.tilt)).T
    gap = heights - required_clearance(ACTIVE_CLEARANCE, t, flight.duration)[:, None]
    assert gap.min() > -problem.collocation.refine.distance          # between the knots too
    assert gap.min() < 1e-4                                           # and it binds somewhere
    # lift-off at rest: the foot's velocity and acceleration are zero there
    _, dQ, ddQ, _ = flight(np.array([0.0]))
    assert np.abs(dQ[0, :3]).max() < 1e-9 and np.abs(ddQ[0, :3]).max() < 1e-6


def test_the_verdict_checks_the_optimizers_requirement(cleared):
    """The verdict's clearance check, given the requirement refinement passes it."""
    model = leg_model(cleared.problem.robot)
    flight = cleared.trajectory.select("flight")
    t = flight.t - flight.t[0]
    expected = required_clearance(ACTIVE_CLEARANCE, t, t[-1])
    for series in clearance_checks(model, cleared.problem, flight, expected):
        assert np.array_equal(series.limit, expected) and series.holds
    # above the flight's apex: fails mid-flight, while lift-off and touchdown need nothing
    high = clearance_checks(model, cleared.problem, flight, required_clearance(0.02, t, t[-1]))[0]
    assert not high.holds and high.excess[0] <= 1e-9 and high.excess[-1] <= 1e-9
    assert 0.2 * t[-1] < high.t[high.worst] - flight.t[0] < 0.8 * t[-1]


def test_fatrop_solves_the_whole_jump_with_its_clearance():
    """The clearance reads each knot's own copy of the flight's duration, so the NLP keeps the
    stage-wise structure FATROP detects; both solvers reach the same optimum."""
    settings = {"method": "collocation", "phases": ["pushoff", "flight", "landing"],
                "collocation.knots": 20, "flight.knots": 10, "landing.knots": 10,
                "flight.clearance": ACTIVE_CLEARANCE, "collocation.refine": False}
    planner = CollocationPlanner()
    results = [planner.solve(with_overrides(case_problem(3, "exact"),
                                            {**settings, "collocation.solver": solver}))
               for solver in ("ipopt", "fatrop")]
    assert all(r.success for r in results), [r.message for r in results]
    ipopt, fatrop = (r.solver["objective"] for r in results)
    assert fatrop == pytest.approx(ipopt, rel=1e-5)
