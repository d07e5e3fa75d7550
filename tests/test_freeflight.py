"""The heuristic's true free flight (floating-base dynamics) against the paper's estimate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jumpopt.freeflight import fly
from jumpopt.heuristic import plan_heuristic
from jumpopt.reproduce import case_problem
from jumpopt.robot import leg_model


@pytest.fixture(scope="module", params=[1, 3, 5])
def case(request):
    result = plan_heuristic(case_problem(request.param, "exact"))
    tr = result.trajectory
    model = leg_model(result.problem.robot)
    flights = {mode: fly(model, result.problem.tilt, tr.q[-1], tr.qd[-1], mode, result.landing)
               for mode in ("locked", "eq39", "eq39_printed")}
    return result, model, flights


def test_locked_flight_is_ballistic_and_conserves_momentum_and_energy(case):
    result, model, flights = case
    flight = flights["locked"]
    floating = model.floating
    com = np.array([np.asarray(floating.com(Q)).ravel() for Q in flight.Q])
    t, v0 = flight.t, result.metrics.takeoff_velocity
    start = result.trajectory.com[-1]
    assert np.allclose(com[:, 0], start[0] + v0["x"] * t - 0.5 * model.gravity * t**2, atol=1e-9)
    assert np.allclose(com[:, 1], start[1] + v0["y"] * t, atol=1e-9)
    momentum = [float(floating.momentum(Q, dQ)) for Q, dQ in zip(flight.Q, flight.dQ, strict=True)]
    assert np.allclose(momentum, result.metrics.momentum_takeoff, atol=1e-12)
    assert abs(flight.touchdown.energy_drift) <= 1e-9
    # locked joints: the body turns rigidly at ω = L/I' (the paper's assumption, eq. 29)
    omega = result.landing.angular_velocity
    assert flight.touchdown.rotation == pytest.approx(omega * flight.touchdown.time, rel=1e-9)


def test_without_correction_the_toe_lands_first(case):
    _, _, flights = case
    touchdown = flights["locked"].touchdown
    assert touchdown.first_contact == "toe" and touchdown.attitude_error > math.radians(3)


def test_the_levelling_correction_lands_the_foot_flat_and_the_printed_sign_does_not(case):
    """Δθ3 = +β levels the foot within 0.1°; eq. 39 as printed (−β) nearly doubles the error."""
    _, _, flights = case
    locked = flights["locked"].touchdown.attitude_error
    assert abs(flights["eq39"].touchdown.attitude_error) < math.radians(0.1)
    assert flights["eq39_printed"].touchdown.attitude_error == pytest.approx(2 * locked, rel=0.1)
    assert flights["eq39"].touchdown.cog_inside


def test_true_flight_against_the_paper_estimate(case):
    """docs/full_jump.md: with the levelling correction the true flight and eqs. 26–39 agree to
    0.4 ms and 0.5 mm; with the joints locked the toe lands 9–10 ms earlier, 1.7–1.9 mm ahead."""
    result, _, flights = case
    paper = result.landing
    levelled, locked = flights["eq39"].touchdown, flights["locked"].touchdown
    assert abs(levelled.time - paper.flight_time) < 4e-4
    assert abs(levelled.ankle_y - paper.ankle_y) < 5e-4
    assert 0.009 < paper.flight_time - locked.time < 0.011
    assert 0.0017 < locked.ankle_y - paper.ankle_y < 0.0020


def test_the_vectorized_flight_equals_a_stepwise_rk4():
    """``fly`` steps 64 RK4 steps per CasADi call; a plain loop of single RK4 steps, with the
    base's accelerations solved in numpy and the ankle's quintic written out, flies the same
    eq. 39 flight (case 1, φ = +π/18) and lands at the same instant, to 1e-12."""
    result = plan_heuristic(case_problem(1, "exact"))
    model = leg_model(result.problem.robot)
    floating, phi, paper = model.floating, result.problem.tilt, result.landing
    q0, beta, duration = result.trajectory.q[-1], paper.ankle_correction, paper.flight_time

    def joints(t):
        s = min(max(t / duration, 0.0), 1.0)
        turn = np.array([1.0, 0.0, 0.0])
        return (q0 + turn * beta * (10 * s**3 - 15 * s**4 + 6 * s**5),
                turn * beta * 30 * s**2 * (1 - s) ** 2 / duration,
                turn * beta * 60 * s * (1 - s) * (1 - 2 * s) / duration**2)

    def derivative(t, y):
        q, qd, qdd = joints(t)
        Q, dQ = np.concatenate([y[:3], q]), np.concatenate([y[3:], qd])
        H = np.asarray(floating.mass_matrix(Q))
        bias = np.asarray(floating.inverse_dynamics(Q, dQ, np.concatenate([np.zeros(3), qdd])))
        return np.concatenate([y[3:], -np.linalg.solve(H[:3, :3], bias[:3].ravel())])

    def rk4(t, y, h):
        k1 = derivative(t, y)
        k2 = derivative(t + h / 2, y + h / 2 * k1)
        k3 = derivative(t + h / 2, y + h / 2 * k2)
        return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + derivative(t + h, y + h * k3))

    def lowest(t, y):
        heights = floating.plane_heights(np.concatenate([y[:3], joints(t)[0]]), phi)
        return float(np.asarray(heights).min())

    flown = fly(model, phi, result.trajectory.q[-1], result.trajectory.qd[-1], "eq39", paper)
    step = 5e-4
    y, t, k = np.concatenate([flown.Q[0, :3], flown.dQ[0, :3]]), 0.0, 0
    while True:
        following = rk4(t, y, step)
        if t > 10 * step and lowest(t + step, following) <= 0.0:
            break
        t, y, k = t + step, following, k + 1
        assert np.abs(y - np.concatenate([flown.Q[k, :3], flown.dQ[k, :3]])).max() < 1e-12
    low, high = 0.0, step
    for _ in range(60):
        low, high = ((low + high) / 2, high) if lowest(t + (low + high) / 2,
                                                       rk4(t, y, (low + high) / 2)) > 0 \
            else (low, (low + high) / 2)
    assert len(flown.t) == k + 2 and abs(flown.t[-1] - (t + high)) < 1e-12
    assert np.abs(rk4(t, y, high) - np.concatenate([flown.Q[-1, :3], flown.dQ[-1, :3]])).max() \
        < 1e-12
    assert np.abs(flown.Q[:, 3:] - np.array([joints(s)[0] for s in flown.t])).max() < 1e-12
