"""The paper's flight estimate sampled (eqs. 28, 35–39), and the sign of the eq. 39 correction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import make_problem
from jumpopt.flight import flight_path, landing_attitude_errors
from jumpopt.heuristic import plan_heuristic


def height_above_ground(points: np.ndarray, phi: float) -> np.ndarray:
    """Height of points (2, k) above the plane x = y·tan φ through the take-off toe, along x [m]."""
    return points[0] - points[1] * math.tan(phi)


def sole_angle_to_ground(points: np.ndarray, phi: float) -> float:
    """Angle of the sole (toe → heel) to the ground's direction (−sin φ, −cos φ), + = toe down."""
    sole = points[:, 6] - points[:, 0]
    return math.atan2(sole[1], sole[0]) - (-phi - math.pi / 2)


@pytest.fixture(scope="module", params=["pi/18", "0", "-pi/18"])
def flight(request, model):
    result = plan_heuristic(make_problem(tilt=request.param))
    phi, landing, trajectory = result.problem.tilt, result.landing, result.trajectory
    t = np.linspace(0.0, landing.flight_time, 7)
    path = flight_path(model, phi, trajectory.q[-1], trajectory.com_velocity[-1], landing, t)
    return result, path


def test_the_held_ankle_follows_equations_37_38(flight):
    result, path = flight
    landing = result.landing
    assert path.held[-1][:, 2] == pytest.approx([landing.ankle_x, landing.ankle_y], abs=1e-12)
    assert path.com[-1, 1] == pytest.approx(landing.cog_y, abs=1e-15)            # eq. 35
    assert np.allclose(path.held[0], path.corrected[0], atol=1e-15)               # no turn at t = 0


def test_joints_held_the_sole_lands_tilted_by_beta_toe_first(flight):
    result, path = flight
    phi, beta = result.problem.tilt, result.landing.rotation
    assert sole_angle_to_ground(path.held[-1], phi) == pytest.approx(beta, abs=1e-12)
    toe, heel = height_above_ground(path.held[-1][:, [0, 6]], phi)
    assert toe < 0.0 < heel                       # the toe has already reached the ground (Fig. 7)


def test_the_corrected_ankle_lands_the_sole_flat_on_the_ground(flight):
    """θ3 + β keeps the body above the ankle as it turns and the sole parallel to the ground; the
    sole lands flat at t_flight, on the ground (eq. 33 puts the ankle back at its height)."""
    result, path = flight
    phi = result.problem.tilt
    assert np.allclose(path.corrected[:, :, 2:6], path.held[:, :, 2:6], atol=1e-14)
    for points in path.corrected:
        assert sole_angle_to_ground(points, phi) == pytest.approx(0.0, abs=1e-12)
    assert height_above_ground(path.corrected[-1][:, [0, 6]], phi) == pytest.approx([0, 0], abs=1e-12)
    assert result.landing.corrected_ankle_angle == result.trajectory.q[-1, 0] + result.landing.rotation


def test_the_printed_sign_of_eq_39_would_double_the_tilt(flight, model):
    """θ3 − β as printed: with the body above the ankle turned by β, the sole is off by 2β."""
    result, path = flight
    phi, beta, q = result.problem.tilt, result.landing.rotation, result.trajectory.q[-1]
    printed = np.asarray(model.joint_positions(q - np.array([beta, 0.0, 0.0]), phi))
    shank = printed[:, 3] - printed[:, 2]                 # in the frame where the sole lies flat
    turned = path.held[-1][:, 3] - path.held[-1][:, 2]
    angle = math.atan2(turned[1], turned[0]) - math.atan2(shank[1], shank[0])
    assert angle == pytest.approx(2 * beta, abs=1e-12)    # the sole would be 2β off the ground


def test_attitude_errors_of_the_estimate(flight, model):
    result, _ = flight
    q, landing = result.trajectory.q[-1], result.landing
    held, corrected = landing_attitude_errors(model, result.problem.tilt, q, landing)
    assert held == landing.rotation > 0.0
    share = float(model.momentum(q, np.array([1.0, 0.0, 0.0]), result.problem.tilt)) \
        / float(model.inertia_com(q, result.problem.tilt))
    assert 0.95 < share < 1.0                     # the foot carries 1–5 % of the inertia about the CoM
    assert corrected == pytest.approx(landing.rotation * (1.0 - share), rel=1e-12)
