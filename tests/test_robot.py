"""The symbolic model against Pinocchio (an independent implementation) and against identities."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jumpopt.errors import RobotError
from jumpopt.robot import load_robot


def pinocchio_leg(robot, floating: bool = False) -> pin.Model:
    """The same chain built in Pinocchio: the foot on a revolute joint (held still at θ1 for the
    fixed-base model) or, ``floating``, behind prismatic x and y joints along the world axes."""
    model = pin.Model()
    model.gravity.linear = np.array([-robot.gravity, 0.0, 0.0])

    def inertia(link):
        return pin.Inertia(link.mass, np.array([link.com, 0.0, 0.0]),
                           np.diag([1e-6, 1e-6, link.inertia]))

    parent = 0
    if floating:
        parent = model.addJoint(parent, pin.JointModelPX(), pin.SE3.Identity(), "slide_x")
        parent = model.addJoint(parent, pin.JointModelPY(), pin.SE3.Identity(), "slide_y")
    sole, upright = robot.foot.sole, robot.foot.upright
    foot = model.addJoint(parent, pin.JointModelRZ(), pin.SE3.Identity(), "foot")
    model.appendBodyToJoint(foot, inertia(sole), pin.SE3.Identity())
    upright_frame = pin.SE3(pin.utils.rotate("z", math.pi / 2), np.array([sole.length, 0, 0]))
    model.appendBodyToJoint(foot, inertia(upright), upright_frame)
    placement = upright_frame * pin.SE3(np.eye(3), np.array([upright.length, 0.0, 0.0]))
    parent = foot
    for link in robot.links:
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, link.joint)
        model.appendBodyToJoint(parent, inertia(link), pin.SE3.Identity())
        placement = pin.SE3(np.eye(3), np.array([link.length, 0.0, 0.0]))
    return model


angles = st.floats(min_value=-math.pi, max_value=math.pi)
rates = st.floats(min_value=-20.0, max_value=20.0)
accelerations = st.floats(min_value=-300.0, max_value=300.0)
tilts = st.floats(min_value=-math.pi / 4, max_value=math.pi / 4)
vec3 = st.tuples  # shorthand


@settings(max_examples=60, deadline=None)
@given(vec3(angles, angles, angles), vec3(rates, rates, rates),
       vec3(accelerations, accelerations, accelerations), tilts)
def test_inverse_dynamics_and_momentum_equal_pinocchio(robot, model, q, qd, qdd, phi):
    q, qd, qdd = np.array(q), np.array(qd), np.array(qdd)
    reference = pinocchio_leg(robot)
    data = reference.createData()
    q_full = np.concatenate([[-phi - math.pi / 2], q])
    v_full, a_full = np.concatenate([[0.0], qd]), np.concatenate([[0.0], qdd])
    tau_ref = pin.rnea(reference, data, q_full, v_full, a_full)[1:]
    tau = np.asarray(model.inverse_dynamics(q, qd, qdd, phi)).ravel()
    assert np.max(np.abs(tau - tau_ref)) <= 1e-10

    momentum_ref = pin.computeCentroidalMomentum(reference, data, q_full, v_full).angular[2]
    assert abs(float(model.momentum(q, qd, phi)) - momentum_ref) <= 1e-10

    mass_ref = pin.crba(reference, data, q_full)
    mass_ref = np.triu(mass_ref) + np.triu(mass_ref, 1).T
    assert np.max(np.abs(np.asarray(model.mass_matrix(q, phi)) - mass_ref[1:, 1:])) <= 1e-10
    gravity_ref = pin.computeGeneralizedGravity(reference, data, q_full)[1:]
    assert np.max(np.abs(np.asarray(model.gravity_torque(q, phi)).ravel() - gravity_ref)) <= 1e-10
    com_ref = pin.centerOfMass(reference, data, q_full)[:2]
    assert np.max(np.abs(np.asarray(model.com(q, phi)).ravel() - com_ref)) <= 1e-12


@settings(max_examples=40, deadline=None)
@given(vec3(angles, angles, angles), vec3(rates, rates, rates), tilts)
def test_coriolis_matrix_is_christoffel(model, q, qd, phi):
    """C·q̇ is the bias term, and Ḣ − 2C is skew-symmetric (Christoffel symbols)."""
    q, qd = np.array(q), np.array(qd)
    C = np.asarray(model.coriolis_matrix(q, qd, phi))
    bias = np.asarray(model.coriolis(q, qd, phi)).ravel()
    assert np.allclose(C @ qd, bias, atol=1e-12)
    step = 1e-6
    H_dot = (np.asarray(model.mass_matrix(q + step * qd, phi))
             - np.asarray(model.mass_matrix(q - step * qd, phi))) / (2 * step)
    skew = H_dot - 2 * C
    assert np.max(np.abs(skew + skew.T)) <= 1e-6 * (1 + np.abs(qd).max())


@settings(max_examples=40, deadline=None)
@given(vec3(angles, angles, angles), vec3(rates, rates, rates),
       vec3(accelerations, accelerations, accelerations), tilts)
def test_forward_dynamics_inverts_inverse_dynamics(model, q, qd, qdd, phi):
    q, qd, qdd = np.array(q), np.array(qd), np.array(qdd)
    tau = model.inverse_dynamics(q, qd, qdd, phi)
    back = np.asarray(model.forward_dynamics(q, qd, tau, phi)).ravel()
    assert np.allclose(back, qdd, rtol=1e-9, atol=1e-8)


@settings(max_examples=40, deadline=None)
@given(vec3(angles, angles, angles), vec3(rates, rates, rates),
       vec3(accelerations, accelerations, accelerations), tilts)
def test_power_equals_rate_of_energy(model, q, qd, qdd, phi):
    """τ·q̇ = d/dt (T + V), the time derivative taken by central finite differences."""
    q, qd, qdd = np.array(q), np.array(qd), np.array(qdd)
    tau = np.asarray(model.inverse_dynamics(q, qd, qdd, phi)).ravel()
    h = 1e-6

    def energy(s):
        kinetic, potential = model.energy(q + s * qd + 0.5 * s**2 * qdd, qd + s * qdd, phi)
        return float(kinetic) + float(potential)

    rate = (energy(h) - energy(-h)) / (2 * h)
    assert rate == pytest.approx(float(tau @ qd), rel=1e-6, abs=1e-6)


@settings(max_examples=30, deadline=None)
@given(vec3(angles, angles, angles), vec3(rates, rates, rates),
       vec3(accelerations, accelerations, accelerations), tilts)
def test_ground_wrench_balances_the_body(model, q, qd, qdd, phi):
    """Ground force = M(c̈ + g e_x); ground moment about the toe = dH_O/dt − gravity's moment;
    the ZMP is where that force's line meets the sole; N and F_t are its plane components."""
    q, qd, qdd = np.array(q), np.array(qd), np.array(qdd)
    total, g = model.total_mass, model.gravity
    force, moment = (np.asarray(v).ravel() for v in model.ground_wrench(q, qd, qdd, phi))
    com_acc = np.asarray(model.com_acceleration(q, qd, qdd, phi)).ravel()
    assert np.allclose(force, total * (com_acc + [g, 0.0]), atol=1e-10)
    normal, tangential = (float(v) for v in model.ground_reaction(q, qd, qdd, phi))
    assert normal == pytest.approx(force[0] * math.cos(phi) - force[1] * math.sin(phi))
    assert tangential == pytest.approx(force[0] * math.sin(phi) + force[1] * math.cos(phi))
    # H_O = L_CoM + M·c × ċ (L_CoM checked against Pinocchio above), differentiated along the motion
    h = 1e-4

    def origin_momentum(s):
        qs, vs = q + s * qd + 0.5 * s**2 * qdd, qd + s * qdd
        c = np.asarray(model.com(qs, phi)).ravel()
        v = np.asarray(model.com_velocity(qs, vs, phi)).ravel()
        return float(model.momentum(qs, vs, phi)) + total * (c[0] * v[1] - c[1] * v[0])

    rate = (8 * (origin_momentum(h) - origin_momentum(-h))
            - (origin_momentum(2 * h) - origin_momentum(-2 * h))) / (12 * h)   # O(h⁴) stencil
    com = np.asarray(model.com(q, phi)).ravel()
    assert moment == pytest.approx(rate - total * g * com[1], rel=1e-7, abs=1e-7)
    if abs(normal) > 1.0:
        zmp = float(model.zmp_y(q, qd, qdd, phi))
        sole_point = np.array([-math.sin(phi), -math.cos(phi)]) * (-zmp / math.cos(phi))
        assert sole_point[0] * force[1] - sole_point[1] * force[0] == pytest.approx(moment)


def test_total_mass_and_table_one(robot):
    assert robot.total_mass == pytest.approx(1.352)
    assert [link.length for link in robot.links] == [0.2, 0.2, 0.2]
    assert robot.foot.length == 0.134


def test_evaluate_matches_single_functions(model):
    rng = np.random.default_rng(3)
    q, qd, qdd = rng.normal(size=(7, 3)), rng.normal(size=(7, 3)), rng.normal(size=(7, 3))
    values = model.evaluate(q, qd, qdd, 0.1)
    for i in range(7):
        assert np.allclose(values["tau"][i],
                           np.asarray(model.inverse_dynamics(q[i], qd[i], qdd[i], 0.1)).ravel())
        assert values["momentum"][i] == pytest.approx(float(model.momentum(q[i], qd[i], 0.1)))


def test_robot_files_are_validated(tmp_path):
    text = (load_robot("miyadaira2018").model_dump_json())
    import json

    data = json.loads(text)
    data["links"][0]["length"] = 200.0
    path = tmp_path / "mm.yaml"
    import yaml

    path.write_text(yaml.safe_dump(data))
    with pytest.raises(RobotError, match=r"links\[0\]\.length: .*did you give millimetres"):
        load_robot(str(path))
    data["links"][0]["length"] = 0.2
    data["links"][0]["colour"] = "red"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(RobotError, match=r"links\[0\]\.colour: unknown key"):
        load_robot(str(path))
    with pytest.raises(RobotError, match="no built-in robot named 'nosuchleg'"):
        load_robot("nosuchleg")


vec6 = st.tuples(*[st.floats(min_value=-1.0, max_value=1.0)] * 2, *[angles] * 4)
rates6 = st.tuples(*[rates] * 6)
accelerations6 = st.tuples(*[accelerations] * 6)


@settings(max_examples=50, deadline=None)
@given(vec6, rates6, accelerations6)
def test_floating_base_equals_pinocchio(robot, model, Q, dQ, ddQ):
    Q, dQ, ddQ = np.array(Q), np.array(dQ), np.array(ddQ)
    reference = pinocchio_leg(robot, floating=True)
    data = reference.createData()
    floating = model.floating
    forces = np.asarray(floating.inverse_dynamics(Q, dQ, ddQ)).ravel()
    assert np.max(np.abs(forces - pin.rnea(reference, data, Q, dQ, ddQ))) <= 1e-10
    mass_ref = pin.crba(reference, data, Q)
    mass_ref = np.triu(mass_ref) + np.triu(mass_ref, 1).T
    assert np.max(np.abs(np.asarray(floating.mass_matrix(Q)) - mass_ref)) <= 1e-10
    momentum_ref = pin.computeCentroidalMomentum(reference, data, Q, dQ).angular[2]
    assert abs(float(floating.momentum(Q, dQ)) - momentum_ref) <= 1e-10
    com_ref = pin.centerOfMass(reference, data, Q, dQ)[:2]
    assert np.allclose(np.asarray(floating.com(Q)).ravel(), com_ref, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(vec6, rates6, st.tuples(*[st.floats(min_value=-3.0, max_value=3.0)] * 3))
def test_free_flight_is_ballistic_and_conserves_momentum(model, Q, dQ, tau):
    """With only joint torques acting, c̈ = −g·e_x and L̇ = 0 about the CoM, whatever τ is."""
    Q, dQ, tau = np.array(Q), np.array(dQ), np.array(tau)
    floating = model.floating
    ddQ = np.asarray(floating.forward_dynamics(Q, dQ, tau)).ravel()
    forces = np.asarray(floating.inverse_dynamics(Q, dQ, ddQ)).ravel()
    assert np.allclose(forces[:3], 0.0, atol=1e-9) and np.allclose(forces[3:], tau, atol=1e-9)
    h = 1e-3 / math.sqrt(1.0 + np.abs(ddQ).max())   # the light foot can spin at 1e4 rad/s²

    def along(s):
        return Q + s * dQ + 0.5 * s * s * ddQ, dQ + s * ddQ

    def rate(function):
        return (8 * (function(*along(h)) - function(*along(-h)))
                - (function(*along(2 * h)) - function(*along(-2 * h)))) / (12 * h)

    com_acc = rate(lambda q, v: np.asarray(floating.com_velocity(q, v)).ravel())
    assert np.allclose(com_acc, [-model.gravity, 0.0], atol=1e-6)
    assert abs(rate(lambda q, v: float(floating.momentum(q, v)))) <= 1e-6


def test_fixed_base_is_the_floating_base_held_still(model):
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, qd, qdd, phi = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3), 0.2
        Q = np.concatenate([[0.0, 0.0, -phi - math.pi / 2], q])
        dQ, ddQ = np.concatenate([[0, 0, 0], qd]), np.concatenate([[0, 0, 0], qdd])
        forces = np.asarray(model.floating.inverse_dynamics(Q, dQ, ddQ)).ravel()
        force, moment = (np.asarray(v).ravel() for v in model.ground_wrench(q, qd, qdd, phi))
        assert np.allclose(forces[3:], np.asarray(model.inverse_dynamics(q, qd, qdd, phi)).ravel())
        assert np.allclose(forces[:2], force) and forces[2] == pytest.approx(float(moment[0]))
        heights = np.asarray(model.floating.plane_heights(Q, phi)).ravel()
        assert np.allclose(heights, 0.0, atol=1e-15)     # toe and heel on the plane


def test_folded_functions_compute_the_unfolded_values_bit_for_bit(robot, model, monkeypatch):
    """The model's functions evaluate each common subexpression once (``SX_OPTIONS``): fewer
    instructions, the same numbers as the functions built without folding."""
    import jumpopt.robot as robot_module

    monkeypatch.setattr(robot_module, "SX_OPTIONS", {})
    unfolded = robot_module._fixed_base_functions(robot)
    rng = np.random.default_rng(7)
    for name in ("inverse_dynamics", "ground_reaction", "zmp_y", "_evaluate"):
        folded, plain = getattr(model, name), unfolded[name]
        assert folded.n_instructions() < plain.n_instructions(), name
        for _ in range(20):
            args = [rng.uniform(-3.0, 3.0, plain.size_in(k)) * 10.0 ** rng.integers(-2, 3)
                    for k in range(plain.n_in())]
            for ours, theirs in zip(folded.call(args), plain.call(args), strict=True):
                assert np.array_equal(np.asarray(ours), np.asarray(theirs), equal_nan=True), name
