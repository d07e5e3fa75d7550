"""FATROP on the stage design: the torque by its slopes (the rate limit a bound), convergence at
larger N and on Hermite–Simpson with the rate limit, the same optimum as IPOPT, warm starts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jumpopt.ocp.scheme import Scheme
from jumpopt.optimizer import CollocationPlanner
from jumpopt.problem import with_overrides
from jumpopt.reproduce import case_problem


@pytest.fixture(scope="module")
def planner():
    return CollocationPlanner()


def pushoff(solver: str, **overrides):
    """Case 3 on one mesh (no refinement), solved by ``solver``."""
    return with_overrides(case_problem(3, "exact"), {
        "method": "collocation", "collocation.solver": solver, "collocation.refine": False,
        **overrides})


@pytest.mark.parametrize("scheme", ["trapezoidal", "hermite_simpson"])
def test_the_slopes_give_back_the_polynomial_through_its_values(scheme):
    rng = np.random.default_rng(3)
    shape = Scheme(scheme)
    values = tuple(rng.normal(size=(3, 4)) for _ in range(shape.slope_count + 1))
    h = rng.uniform(1e-4, 0.1, size=(1, 4))
    slopes = shape.end_slopes(values, h)
    assert len(slopes) == shape.slope_count
    for rebuilt, value in zip(shape.from_slopes(values[0], slopes, h), values, strict=True):
        np.testing.assert_allclose(rebuilt, value, rtol=1e-12, atol=1e-12)
    coefficients = shape.coefficients(values, h)
    np.testing.assert_allclose(slopes[-1], shape.slope(coefficients, h), rtol=1e-10)


def test_fatrop_takes_the_rate_limit_as_bounds_on_the_slopes(planner):
    """With FATROP the controls are the torque's slopes, bounded by the rate limit; IPOPT keeps
    the torque values and the rate inequalities. Every written torque keeps the limit."""
    fatrop = planner.nlp(pushoff("fatrop", **{"collocation.knots": 8}))
    ipopt = planner.nlp(pushoff("ipopt", **{"collocation.knots": 8}))
    assert "pushoff.tau_rate" in fatrop.variables and "pushoff.tau_end" not in fatrop.variables
    assert "pushoff.tau_end" in ipopt.variables and "pushoff.tau_rate" not in ipopt.variables
    assert not any("torque_rate" in name for name in fatrop.constraints.blocks)
    assert "pushoff.torque_rate_start_up" in ipopt.constraints.blocks


def test_fatrop_converges_at_100_knots_to_the_ipopt_optimum(planner):
    """Written on the torque values, the rate limit made FATROP need 37 iterations at N = 100, 72
    at N = 200 and fail from N = 400; on the slopes it needs about 20 at every N up to 1000."""
    fatrop = planner.solve(pushoff("fatrop", **{"collocation.knots": 100}))
    ipopt = planner.solve(pushoff("ipopt", **{"collocation.knots": 100}))
    assert fatrop.success and ipopt.success, fatrop.message
    assert fatrop.solver["iterations"] <= 30
    assert fatrop.solver["objective"] == pytest.approx(ipopt.solver["objective"], rel=1e-6)
    assert np.abs(fatrop.trajectory.tau - ipopt.trajectory.tau).max() < 1e-3


def test_fatrop_converges_on_hermite_simpson_with_the_rate_limit(planner):
    """With the rate limit on the values it stalled there (124 iterations and return flag 1 at
    N = 30, 168 at N = 50)."""
    settings = {"collocation.knots": 30, "collocation.scheme": "hermite_simpson"}
    fatrop = planner.solve(pushoff("fatrop", **settings))
    ipopt = planner.solve(pushoff("ipopt", **settings))
    assert fatrop.success and ipopt.success, fatrop.message
    assert fatrop.solver["iterations"] <= 40
    assert fatrop.solver["objective"] == pytest.approx(ipopt.solver["objective"], rel=1e-6)
    rates = np.abs(np.diff(fatrop.trajectory.tau, axis=0) / np.diff(fatrop.trajectory.t)[:, None])
    assert rates.max() <= pushoff("fatrop").collocation.torque_rate_limit * (1 + 1e-6)


def test_a_fatrop_warm_start_takes_few_iterations(planner):
    """FATROP takes the primal point only; a small barrier parameter and bound push keep it near
    the neighbouring solution (at N = 50: 8 iterations 1° away, 18 cold; it took 20 before)."""
    settings = {"collocation.knots": 30}
    first = planner.solve(pushoff("fatrop", **settings))
    near = pushoff("fatrop", **settings, tilt=math.radians(1))
    warm = planner.solve(near, warm_start=first)
    cold = planner.solve(near)
    assert warm.success and cold.success
    assert warm.solver["warm_start"] and warm.solver["iterations"] <= 10
    assert warm.solver["iterations"] < cold.solver["iterations"]
    assert warm.solver["objective"] == pytest.approx(cold.solver["objective"], rel=1e-7)
