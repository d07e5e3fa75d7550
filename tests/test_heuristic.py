"""The paper's heuristic planner: closed forms, inverse kinematics, identities, known values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import make_problem
from jumpopt.columns import NUMPY_FROM
from jumpopt.errors import PostureError
from jumpopt.heuristic import ComLaw, HeuristicPlan, plan_heuristic, solve_inverse_kinematics


@settings(max_examples=100, deadline=None)
@given(st.floats(min_value=1e-3, max_value=0.5), st.floats(min_value=0.05, max_value=5.0),
       st.floats(min_value=1.0, max_value=20.0))
def test_com_law_meets_its_three_conditions(rise, velocity, gravity):
    """Eq. 11: ẍ(t_to) = −g, ẋ(t_to) = v_to, x(t_to) − x(0) = Δx; and the law starts at rest."""
    law = ComLaw.solve(rise, velocity, gravity, start_height=0.3)
    T = law.takeoff_time
    # a1·T³ and b1·T² are sums of terms of size 12·v/T that cancel to −g: round-off scales with them
    roundoff = 1e-14 * (12 * velocity / T + 4 * gravity)
    assert law.acceleration(T) == pytest.approx(-gravity, rel=1e-11, abs=roundoff)
    assert law.velocity(T) == pytest.approx(velocity, rel=1e-11)
    assert law.height(T) - law.height(0.0) == pytest.approx(rise, rel=1e-11)
    assert law.acceleration(0.0) == law.velocity(0.0) == 0.0
    # the velocity is the integral of the acceleration (checked numerically, not by the formula)
    t = np.linspace(0.0, T, 4001)
    acc = law.acceleration(t)
    integral = np.concatenate([[0.0], np.cumsum((acc[1:] + acc[:-1]) / 2 * np.diff(t))])
    assert np.max(np.abs(integral - law.velocity(t))) <= 1e-6 * (velocity + gravity * T)


def test_flat_case_postures_and_takeoff_time():
    """Known values, worked out from the paper's equations: θ3 0.6343 → 0.3777 rad,
    x_CoM 0.26297 → 0.32811 m, t_to ≈ 0.213704 s."""
    plan = HeuristicPlan.build(make_problem())
    assert plan.start[0] == pytest.approx(0.6343, abs=5e-5)
    assert plan.end[0] == pytest.approx(0.3777, abs=5e-5)
    assert plan.law.start_height == pytest.approx(0.26297, abs=5e-6)
    assert plan.law.height(plan.takeoff_time) == pytest.approx(0.32811, abs=5e-6)
    assert plan.takeoff_time == pytest.approx(0.213704, abs=1e-6)


@pytest.mark.parametrize("tilt", ["pi/18", "0", "-pi/18"])
@pytest.mark.parametrize("adjust", [False, True])
def test_inverse_kinematics_follows_the_com_path(model, tilt, adjust):
    problem = make_problem(tilt=tilt, adjust_com_y=adjust)
    plan = HeuristicPlan.build(problem)
    t = np.linspace(0.0, plan.takeoff_time, 401)
    q, _, _ = plan.states(t)
    com = model.evaluate(q, np.zeros_like(q), np.zeros_like(q), problem.tilt)["com"]
    assert np.max(np.abs(com[:, 0] - plan.law.height(t))) <= 1e-10
    assert np.max(np.abs(com[:, 1] - problem.target_com_y)) <= 1e-10
    assert np.allclose(q[:, 1], -q[:, 2], atol=0, rtol=0)  # θ4 = −θ5


@settings(max_examples=40, deadline=None)
@given(st.floats(min_value=-math.pi / 18, max_value=math.pi / 18),
       st.lists(st.floats(min_value=0.0, max_value=1.0), min_size=1, max_size=40))
def test_inverse_kinematics_on_floats_and_on_vectors_agree(tilt, fractions):
    """Below NUMPY_FROM instants the Newton iteration runs on floats one instant at a time, from
    NUMPY_FROM on over numpy vectors of all of them: each instant's angles agree to the
    iteration's tolerance and put the CoM on its path."""
    plan = HeuristicPlan.build(make_problem(tilt=tilt))
    t = plan.takeoff_time * np.array(fractions)
    padding = np.linspace(0.0, plan.takeoff_time, NUMPY_FROM)
    alone = plan.joint_angles(t)                                  # floats when len(t) < NUMPY_FROM
    among = plan.joint_angles(np.concatenate([t, padding]))[:len(t)]      # always vectors
    assert np.max(np.abs(alone - among)) <= 1e-11
    for q in (alone, among):
        com = plan.model.evaluate(q, np.zeros_like(q), np.zeros_like(q), plan.phi)["com"]
        assert np.max(np.abs(com[:, 0] - plan.law.height(t))) <= 1e-12
        assert np.max(np.abs(com[:, 1] - plan.com_y)) <= 1e-12


@pytest.mark.parametrize("count", [1, 2 * NUMPY_FROM])          # on floats, on vectors
def test_a_com_path_out_of_reach_is_a_posture_error_naming_the_sample(count):
    plan = HeuristicPlan.build(make_problem())
    heights = np.append(np.linspace(0.28, 0.3, count - 1), 2.0)   # 2 m: beyond the leg's reach
    with pytest.raises(PostureError, match=rf"the CoM path cannot be followed: inverse "
                       rf"kinematics fails at sample {count - 1} \(CoM height 2 m"):
        solve_inverse_kinematics(plan.model, plan.phi, heights, plan.com_y, plan.start,
                                 plan.end, plan.heights)


def test_exact_rates_are_derivatives_of_the_angles():
    plan = HeuristicPlan.build(make_problem(tilt="pi/36"))
    t = np.linspace(0.01, plan.takeoff_time - 0.01, 50)
    h = 1e-6
    q_plus, q_minus = plan.joint_angles(t + h), plan.joint_angles(t - h)
    q, qd, qdd = plan.states(t)
    assert np.allclose(qd, (q_plus - q_minus) / (2 * h), atol=1e-6)
    qd_plus, qd_minus = plan.states(t + h)[1], plan.states(t - h)[1]
    assert np.allclose(qdd, (qd_plus - qd_minus) / (2 * h), atol=1e-4)


@pytest.mark.parametrize("tilt, expected", [
    ("pi/18", -0.05237), ("pi/36", -0.05151), ("0", -0.05000), ("-pi/36", -0.04785),
    ("-pi/18", -0.04508)])
def test_adjusted_com_y(model, tilt, expected):
    """Eqs. 21–23; also: the shift equals the ankle's horizontal move between flat and tilted."""
    problem = make_problem(tilt=tilt, adjust_com_y=True)
    assert problem.target_com_y == pytest.approx(expected, abs=5e-6)
    ankle_tilted = np.asarray(model.joint_positions(np.zeros(3), problem.tilt))[1, 2]
    ankle_flat = np.asarray(model.joint_positions(np.zeros(3), 0.0))[1, 2]
    assert problem.com_y_adjustment == pytest.approx(ankle_tilted - ankle_flat, abs=1e-15)


@pytest.mark.parametrize("tilt", ["pi/18", "-pi/18"])
def test_power_balance_along_the_push_off(model, tilt):
    """∫τ·q̇ dt equals the change of kinetic plus potential energy (to the quadrature's error)."""
    problem = make_problem(tilt=tilt, evaluation={"samples": 4001})
    result = plan_heuristic(problem)
    tr = result.trajectory
    power = np.sum(tr.tau * tr.qd, axis=1)
    work = float(np.sum((power[1:] + power[:-1]) / 2 * np.diff(tr.t)))
    kinetic, potential = (model.evaluate(tr.q, tr.qd, tr.qdd, problem.tilt)[k]
                          for k in ("kinetic_energy", "potential_energy"))
    change = (kinetic[-1] + potential[-1]) - (kinetic[0] + potential[0])
    assert work == pytest.approx(change, rel=1e-6)
    # and the whole body's energy gain is what the take-off needs: ½Mv² + MgΔx (+ rotation)
    assert change > 0.5 * model.total_mass * 0.5**2


def test_zmp_equals_equation_24_and_the_momentum_identity(model):
    """Eq. 24 written out link by link; and y_zmp = y_CoM − L̇/(M(ẍ_CoM + g)) (docs/reproduction.md)."""
    problem = make_problem(tilt="pi/18")
    plan = HeuristicPlan.build(problem)
    phi = problem.tilt
    t = np.linspace(0.0, plan.takeoff_time * 0.95, 60)
    q, qd, qdd = plan.states(t)
    values = model.evaluate(q, qd, qdd, phi)
    links = [model.spec.foot.sole, model.spec.foot.upright, *model.spec.links]
    g = model.gravity
    for i in range(len(t)):
        coms = np.asarray(model.link_coms(q[i], phi))
        step = 1e-5

        def link_coms_at(s, i=i):
            return np.asarray(model.link_coms(q[i] + s * qd[i] + 0.5 * s * s * qdd[i], phi))

        acc = (link_coms_at(step) - 2 * coms + link_coms_at(-step)) / step**2
        alpha = np.concatenate([[0.0, 0.0], np.cumsum(qdd[i])])
        num = sum(m.mass * (acc[0, j] + g) * coms[1, j] for j, m in enumerate(links)) \
            - sum(m.mass * acc[1, j] * coms[0, j] for j, m in enumerate(links)) \
            - sum(m.inertia * alpha[j] for j, m in enumerate(links))
        den = sum(m.mass * (acc[0, j] + g) for j, m in enumerate(links))
        assert values["zmp_y"][i] == pytest.approx(num / den, abs=1e-6)
    # the identity, with L̇ from finite differences of the momentum along the plan
    h = 1e-6
    L_dot = (model.evaluate(*plan.states(t + h), phi)["momentum"]
             - model.evaluate(*plan.states(np.maximum(t - h, 0.0)), phi)["momentum"]) \
        / (t + h - np.maximum(t - h, 0.0))
    weight_term = model.total_mass * (values["com_acceleration"][:, 0] + g)
    assert np.allclose(values["zmp_y"], problem.com_y - L_dot / weight_term, atol=1e-6)


def test_ground_reaction_of_the_heuristic_is_vertical(model):
    """With ÿ_CoM = 0 the ground force is vertical: F_t/N = tan φ, the paper's μ = tan φ (eq. 16)."""
    result = plan_heuristic(make_problem(tilt="pi/18"))
    assert result.metrics.friction_ratio_max == pytest.approx(math.tan(math.pi / 18), rel=1e-9)
    tr = result.trajectory
    weight = model.total_mass * model.gravity
    assert tr.grf_normal[0] == pytest.approx(weight * math.cos(math.pi / 18))
    assert abs(tr.grf_normal[-1]) <= 1e-9                # zero ground force at take-off


def test_flat_case_flight_estimate():
    """Known values, worked out from the paper's equations: l ≈ 0.3090 m, γ ≈ 0.1103 rad,
    t_rise ≈ 0.0510 s, t_fall ≈ 0.0561 s, β ≈ 0.0618 rad, landing ankle y ≈ −102.9 mm; the landing
    is stable."""
    landing = plan_heuristic(make_problem()).landing
    assert landing.com_ankle_distance == pytest.approx(0.3090, abs=5e-5)
    assert landing.gamma_takeoff == pytest.approx(0.1103, abs=5e-5)
    assert landing.rise_time == pytest.approx(0.0510, abs=5e-5)
    assert landing.fall_time == pytest.approx(0.0561, abs=5e-5)
    assert landing.rotation == pytest.approx(0.0618, abs=5e-5)
    assert landing.ankle_y == pytest.approx(-0.1029, abs=5e-5)
    assert landing.ankle_correction == landing.rotation      # +β levels the foot (eq. 39's sign)
    assert landing.stable and landing.heel_y < landing.cog_y < landing.toe_y


def test_flat_flight_lands_at_take_off_height():
    """On flat ground the ankle returns to its take-off height (eq. 33 with φ = 0)."""
    landing = plan_heuristic(make_problem()).landing
    assert landing.ankle_x == pytest.approx(0.021, abs=1e-12)


def test_modes_agree_on_positions_and_differ_on_peaks():
    exact = plan_heuristic(make_problem(evaluation={"mode": "exact"}))
    paper = plan_heuristic(make_problem(evaluation={"mode": "paper"}))
    assert len(paper.trajectory) == 30 and len(exact.trajectory) == 201
    assert exact.metrics.takeoff_time == paper.metrics.takeoff_time
    # the coarse backward differences under-report the ankle's peak torque (docs/reproduction.md)
    ratio = exact.metrics.peak_torque.ankle / paper.metrics.peak_torque.ankle
    assert 1.03 < ratio < 1.09


def test_a_problems_plan_is_built_once_and_read_only():
    """The judge of a heuristic result rebuilds the plan of its problem: it gets the planner's
    own (built once per problem), whose postures no caller can change."""
    problem = make_problem(tilt=math.radians(5))
    plan = HeuristicPlan.build(problem)
    assert HeuristicPlan.build(problem.model_copy()) is plan
    assert HeuristicPlan.build(make_problem(tilt=math.radians(6))) is not plan
    with pytest.raises(ValueError, match="read-only"):
        plan.start[0] = 0.0
