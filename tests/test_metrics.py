"""The shared metric code: the new metrics, and judging a plan between its samples."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import make_problem
from jumpopt.heuristic import HeuristicPlan, plan_heuristic
from jumpopt.judge import judge
from jumpopt.metrics import (
    _force_crossings,
    dense_instants,
    evaluate_dense,
    evaluate_samples,
    interpolate_samples,
    sampled_motion,
    summarize,
)
from jumpopt.result import PlanResult


def cubic(coefficients: np.ndarray, t: np.ndarray, order: int) -> np.ndarray:
    """The ``order``-th derivative of Σ c_i·t^i, per column of ``coefficients`` (4, 3)."""
    poly = [np.polynomial.Polynomial(coefficients[:, j]).deriv(order) for j in range(3)]
    return np.column_stack([p(t) for p in poly])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_interpolation_is_exact_for_cubic_motion(seed):
    rng = np.random.default_rng(seed)
    coefficients = rng.normal(size=(4, 3))
    knots = np.concatenate([[0.0], np.sort(rng.uniform(0.0, 0.3, 6)), [0.3]])
    data = [cubic(coefficients, knots, k) for k in range(3)]
    instants = np.linspace(0.0, 0.3, 97)
    for k, interpolated in enumerate(interpolate_samples(knots, *data, instants)):
        expected = cubic(coefficients, instants, k)
        assert np.max(np.abs(interpolated - expected)) <= 1e-12 * np.max(np.abs(expected)), k


def test_interpolation_returns_the_samples_at_the_samples():
    plan = HeuristicPlan.build(make_problem())
    t = np.linspace(0.0, plan.takeoff_time, 21)
    q, qd, qdd = plan.states(t)
    back = interpolate_samples(t, q, qd, qdd, t[[0, 5, 20]])
    for array, sampled in zip(back, (q, qd, qdd), strict=True):
        assert np.array_equal(array, sampled[[0, 5, 20]])
    with pytest.raises(ValueError, match="within the sampled interval"):
        interpolate_samples(t, q, qd, qdd, np.array([t[-1] + 1e-3]))


def test_interpolation_does_not_amplify_inconsistent_rates():
    """Collocation samples' rates are not exactly the derivatives of their angles; a rate off by ε
    moves the interpolated rate by at most ε and the angle by O(ε·h), never the acceleration."""
    t = np.linspace(0.0, 0.2, 21)
    q, qd, qdd = np.zeros((21, 3)), np.zeros((21, 3)), np.zeros((21, 3))
    qd[10] = 1e-3                                       # an inconsistent rate at one sample
    angles, rates, accelerations = interpolate_samples(t, q, qd, qdd, np.linspace(0.0, 0.2, 801))
    assert np.max(np.abs(accelerations)) == 0.0
    assert np.max(np.abs(rates)) <= 1e-3 and np.max(np.abs(angles)) <= 1e-3 * (t[1] - t[0])


def test_dense_grid_holds_the_samples_and_the_paper_instant():
    t = np.linspace(0.0, 0.2, 11)
    grid = dense_instants(t, samples=101)
    assert set(t) <= set(grid) and np.all(np.diff(grid) > 0)
    assert len(grid) == 102                       # 101 uniform (11 of them the samples) + t_to·28/29
    assert np.any(np.isclose(grid, 0.2 * 28 / 29, rtol=0, atol=1e-15))


@pytest.mark.parametrize("tilt", ["0", "pi/18", "-pi/18"])
def test_sampled_motion_of_a_heuristic_is_close_to_the_plan(model, tilt):
    """The fallback (a plan known only by its samples): 201 exact samples interpolated."""
    result = plan_heuristic(make_problem(tilt=tilt))
    phi, settings = result.problem.tilt, result.problem.metrics
    instants = dense_instants(result.trajectory.t)
    sampled = evaluate_dense(model, phi, sampled_motion(result.trajectory), instants, settings)
    exact = evaluate_dense(model, phi, HeuristicPlan.build(result.problem).states, instants, settings)
    assert len(sampled) == len(exact) > 2000
    assert np.max(np.abs(sampled.tau - exact.tau)) <= 1e-3             # N·m, of peaks ~1.6 N·m
    assert summarize(model, phi, sampled, settings).zmp_margin == pytest.approx(
        summarize(model, phi, exact, settings).zmp_margin, abs=3e-4)


def test_dense_margin_is_read_where_the_force_reaches_the_threshold(model):
    """The margin is a minimum over N ≥ 0.1·M·g; the heuristic's ZMP runs off the toe as N falls, so
    the minimum sits at the instant N = 0.1·M·g, which the dense evaluation finds, whereas a fixed
    grid reads it at whichever sample comes last before it."""
    result = plan_heuristic(make_problem())
    plan = HeuristicPlan.build(result.problem)
    threshold = 0.1 * model.total_mass * model.gravity
    low, high = 0.9 * plan.takeoff_time, plan.takeoff_time
    for _ in range(60):                         # the instant N = threshold, on the exact plan
        middle = 0.5 * (low + high)
        normal = evaluate_samples(model, 0.0, [middle], *plan.states(np.array([middle]))).grf_normal
        low, high = (middle, high) if normal[0] >= threshold else (low, middle)
    at_threshold = evaluate_samples(model, 0.0, [low], *plan.states(np.array([low])))
    dense = evaluate_dense(model, 0.0, plan.states, dense_instants(result.trajectory.t),
                           result.problem.metrics)
    metrics = summarize(model, 0.0, dense, result.problem.metrics)
    assert metrics.zmp_margin == pytest.approx(-at_threshold.zmp_y[0], abs=1e-9)
    assert metrics.zmp_margin == pytest.approx(-0.03419, abs=5e-6)
    samples_only = summarize(model, 0.0, result.trajectory, result.problem.metrics)
    assert samples_only.zmp_margin > -0.004       # the 201-sample grid alone misses the last 2.5 ms
    assert result.metrics.zmp_margin == pytest.approx(metrics.zmp_margin, abs=1e-9)   # the planner


def test_the_dense_motion_holds_the_grid_and_the_force_crossings_in_time_order(model):
    """The dense table is the grid's samples with the threshold crossings inserted, each row the
    motion evaluated at its own instant (the crossings are evaluated on their own, not the
    whole grid again)."""
    result = plan_heuristic(make_problem())
    plan = HeuristicPlan.build(result.problem)
    grid = dense_instants(result.trajectory.t)
    dense = evaluate_dense(model, 0.0, plan.states, grid, result.problem.metrics)
    crossings = np.setdiff1d(dense.t, grid)
    assert crossings.size >= 1 and len(dense) == grid.size + crossings.size
    assert np.all(np.diff(dense.t) > 0.0) and np.isin(grid, dense.t).all()
    alone = evaluate_samples(model, 0.0, crossings, *plan.states(crossings))
    rows = np.searchsorted(dense.t, crossings)
    for name in ("q", "qd", "tau", "zmp_y", "grf_normal"):
        assert np.array_equal(getattr(dense, name)[rows], getattr(alone, name))
    threshold = result.problem.metrics.zmp_force_threshold * model.total_mass * model.gravity
    assert np.all(dense.grf_normal[rows] >= threshold)           # the loaded side of each one


@settings(max_examples=25, deadline=None)
@given(tilt=st.floats(-0.17, 0.17), speed=st.floats(0.3, 1.2), samples=st.sampled_from([30, 201, 2003]))
def test_the_force_crossing_is_found_in_a_few_evaluations_on_its_loaded_side(model, tilt, speed,
                                                                            samples):
    """The root search on N(t) − threshold ends within its tolerance of the root, on the side
    N ≥ threshold, in at most 8 evaluations of the motion (a secant step that rounded onto a
    bracket end used to fall back to bisection: 24 evaluations on an optimized push-off)."""
    problem = make_problem(tilt=tilt, takeoff_velocity=speed)
    plan = HeuristicPlan.build(problem)
    t = np.linspace(0.0, plan.takeoff_time, samples)
    trajectory = evaluate_samples(model, tilt, t, *plan.states(t))
    calls = []

    def motion(instants):
        calls.append(len(instants))
        return plan.states(instants)

    threshold = problem.metrics.zmp_force_threshold * model.total_mass * model.gravity
    found = _force_crossings(model, tilt, motion, trajectory, threshold)
    assert found.size >= 1 and len(calls) <= 8
    loaded = evaluate_samples(model, tilt, found, *plan.states(found)).grf_normal
    assert np.all(loaded >= threshold)
    step = 1e-9 * (t[1] - t[0])          # a billionth of an interval further: unloaded on one side
    around = [evaluate_samples(model, tilt, found + d, *plan.states(found + d)).grf_normal
              for d in (-step, step)]
    assert np.all(np.minimum(*around) < threshold)


def test_a_zmp_excursion_between_knots_is_flagged(model):
    """The heuristic planned on 50 knots: at every knot with N ≥ 0.1·M·g the ZMP is 22 mm inside
    the sole, but between the last loaded knots it leaves the sole by 34 mm, and the judge (the
    plan's continuous motion on the dense grid) reports that whatever the planner's sampling."""
    judged = []
    for samples in (50, 201, 1001):
        result = plan_heuristic(make_problem(evaluation={"samples": samples}))
        judged.append(judge(result).metrics.zmp_margin)
        if samples == 50:                                    # the knots alone see nothing wrong
            knots_only = summarize(model, 0.0, result.trajectory, result.problem.metrics)
            assert knots_only.zmp_margin > 0.02
        assert result.metrics.zmp_margin == pytest.approx(judged[-1], abs=1e-9)   # nor the planner
    assert judged[0] < -0.034
    assert judged == pytest.approx([judged[0]] * 3, abs=1e-9)


def test_effort_metrics_on_a_known_torque(model):
    """RMS torque and work of a prescribed torque τ = sin(2πt/T) along the heuristic's motion."""
    result = plan_heuristic(make_problem(evaluation={"samples": 2001}))
    trajectory = result.trajectory
    t, T = trajectory.t, trajectory.t[-1]
    torque = np.outer(np.sin(2 * math.pi * t / T), [1.0, 2.0, -0.5])
    metrics = summarize(model, 0.0, replace(trajectory, tau=torque), result.problem.metrics)
    assert metrics.rms_torque.to_array() == pytest.approx([1 / math.sqrt(2), 2 / math.sqrt(2),
                                                           0.5 / math.sqrt(2)], rel=1e-6)
    power = torque * trajectory.qd
    work = np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t)[:, None], axis=0)
    assert metrics.work.to_array() == pytest.approx(work, rel=1e-12)
    assert np.all(metrics.positive_work.to_array() >= np.maximum(work, 0.0))


@pytest.mark.parametrize("tilt", ["pi/18", "-pi/36"])
def test_work_is_the_energy_the_jump_gains(model, tilt):
    """Σ_j ∫τ_j·q̇_j dt = Δ(T + V), and no joint's positive work is below its net work."""
    result = plan_heuristic(make_problem(tilt=tilt))
    dense = evaluate_dense(model, result.problem.tilt, HeuristicPlan.build(result.problem).states,
                           dense_instants(result.trajectory.t), result.problem.metrics)
    metrics = summarize(model, result.problem.tilt, dense, result.problem.metrics)
    values = model.evaluate(dense.q, dense.qd, dense.qdd, result.problem.tilt)
    energy = values["kinetic_energy"] + values["potential_energy"]
    assert sum(metrics.work.to_array()) == pytest.approx(energy[-1] - energy[0], rel=1e-6)
    assert np.all(metrics.positive_work.to_array() >= metrics.work.to_array())
    assert metrics.positive_work_total == pytest.approx(sum(metrics.positive_work.to_array()))
    assert np.all(metrics.rms_torque.to_array() <= metrics.max_abs_torque.to_array())


def test_landing_metrics_come_from_the_flight_estimate(model):
    result = plan_heuristic(make_problem(tilt="pi/18"))
    metrics, landing = result.metrics, result.landing
    assert metrics.flight_rotation == landing.rotation
    assert metrics.landing_attitude_error == landing.rotation
    assert metrics.landing_stable is landing.stable is True
    assert metrics.landing_margin == landing.stability_margin
    # the correction leaves only the foot's reaction: small, same sign (the paper neglects it)
    assert 0.0 < metrics.landing_attitude_error_corrected < 0.05 * landing.rotation


def test_a_plan_without_flight_has_no_landing_metrics(model, tmp_path):
    """A leg that stands still never takes off: landing metrics are NaN and it does not land."""
    problem = make_problem()
    still = np.tile(HeuristicPlan.build(problem).start @ np.array([[1.0, 0.0, 0.0],
                                                                   [0.0, -1.0, 1.0]]), (5, 1))
    trajectory = evaluate_samples(model, 0.0, np.linspace(0.0, 0.1, 5), still, 0 * still, 0 * still)
    metrics = summarize(model, 0.0, trajectory, problem.metrics)
    assert math.isnan(metrics.flight_rotation) and math.isnan(metrics.landing_margin)
    assert metrics.landing_stable is False
    result = PlanResult(method="heuristic", problem=problem, trajectory=trajectory, metrics=metrics)
    back = PlanResult.read(result.write(tmp_path / "still"))
    assert math.isnan(back.metrics.landing_attitude_error) and back.metrics.landing_stable is False
