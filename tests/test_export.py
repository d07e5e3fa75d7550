"""The exported MJCF and URDF against the symbolic model: frames, mass, CoM, dynamics, statics."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jumpopt.export import (
    BODIES,
    MjcfOptions,
    body_inertias,
    mjcf_text,
    plane_from_world,
    urdf_text,
    world_from_plane,
)
from jumpopt.robot import JOINTS

angles = st.floats(min_value=-math.pi, max_value=math.pi)
rates = st.floats(min_value=-20.0, max_value=20.0)
tilts = st.floats(min_value=-math.pi / 4, max_value=math.pi / 4)
postures = st.tuples(angles, angles, angles)
#: Joint drift allowed over 0.5 s: fixed base under G alone (an unstable equilibrium: any error in the
#: exported masses or CoMs grows); on the ground under G plus the simulator's PD.
FIXED_BASE_DRIFT = 1e-9      # rad
GROUNDED_DRIFT = 1e-3        # rad
GROUNDED_SLIDE = 1e-4        # m, the sole along the flat plane


def compiled(robot, **options) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(mjcf_text(robot, MjcfOptions(**options)))
    return model, mujoco.MjData(model)


def joint_address(model, name: str) -> tuple[int, int]:
    joint = model.joint(name)
    return int(joint.qposadr[0]), int(joint.dofadr[0])


def set_posture(model, data, q, qd=(0.0, 0.0, 0.0)) -> None:
    for name, angle, rate in zip(JOINTS, q, qd, strict=True):
        qpos, dof = joint_address(model, name)
        data.qpos[qpos], data.qvel[dof] = angle, rate
    mujoco.mj_forward(model, data)


def test_frame_mapping_round_trips():
    points = np.array([[0.3, -0.1], [1.0, 2.0]])
    assert np.array_equal(plane_from_world(world_from_plane(points)), points)
    assert np.array_equal(world_from_plane(points)[0], [-0.1, 0.0, 0.3])


@settings(max_examples=40, deadline=None)
@given(postures, tilts)
def test_mjcf_mass_com_and_joints_equal_the_model(robot, model, q, phi):
    sim, data = compiled(robot, tilt=phi)
    set_posture(sim, data, q)
    assert mujoco.mj_getTotalmass(sim) == pytest.approx(robot.total_mass, rel=1e-14)
    foot = sim.body("foot").id
    com = plane_from_world(data.subtree_com[foot])
    assert np.max(np.abs(com - np.asarray(model.com(np.array(q), phi)).ravel())) <= 1e-14
    expected = np.asarray(model.joint_positions(np.array(q), phi))      # toe, sole end, ankle, ...
    for column, site in ((0, "toe"), (2, "ankle"), (3, "knee"), (4, "hip"), (5, "trunk_tip")):
        assert np.max(np.abs(plane_from_world(data.site(site).xpos) - expected[:, column])) <= 1e-14


@settings(max_examples=20, deadline=None)
@given(postures, tilts)
def test_a_positive_jumpopt_angle_is_a_positive_rotation_about_world_y(robot, model, q, phi):
    """Each body's orientation is R_y(a) with a its link's absolute angle (docs/model.md)."""
    sim, data = compiled(robot, tilt=phi)
    set_posture(sim, data, q)
    absolute = np.asarray(model.link_angles(np.array(q), phi)).ravel()   # links 1..5
    for name, angle in zip(BODIES, absolute[1:], strict=True):          # foot frame = link 2
        c, s = math.cos(angle), math.sin(angle)
        rotation_y = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        assert np.max(np.abs(data.body(name).xmat.reshape(3, 3) - rotation_y)) <= 1e-14


def test_the_ground_plane_and_sole_lie_on_the_tilted_plane(robot):
    phi = math.pi / 18
    sim, data = compiled(robot, tilt=phi)
    mujoco.mj_forward(sim, data)
    normal = data.geom("ground").xmat.reshape(3, 3)[:, 2]
    assert normal == pytest.approx([-math.sin(phi), 0.0, math.cos(phi)], abs=1e-15)
    heel = plane_from_world(data.site("heel").xpos)
    sole = robot.foot.length * np.array([math.cos(-phi - math.pi / 2), math.sin(-phi - math.pi / 2)])
    assert heel == pytest.approx(sole, abs=1e-15)
    assert sim.geom("sole").size[0] * 2 == pytest.approx(robot.foot.length)


@settings(max_examples=30, deadline=None)
@given(postures, st.tuples(rates, rates, rates), tilts)
def test_mjcf_dynamics_equal_the_model(robot, model, q, qd, phi):
    """With the foot at rest, the joint block of MuJoCo's mass matrix is H and its bias is C·q̇ + G."""
    sim, data = compiled(robot, tilt=phi)
    set_posture(sim, data, q, qd)
    dofs = [joint_address(sim, name)[1] for name in JOINTS]
    full, column = np.zeros((sim.nv, sim.nv)), np.zeros(sim.nv)
    for k, unit in enumerate(np.eye(sim.nv)):   # M·e_k column by column (mj_mulM: stable API)
        mujoco.mj_mulM(sim, data, column, unit)
        full[:, k] = column
    q, qd = np.array(q), np.array(qd)
    assert np.max(np.abs(full[np.ix_(dofs, dofs)] - np.asarray(model.mass_matrix(q, phi)))) <= 1e-14
    bias = np.asarray(model.coriolis(q, qd, phi) + model.gravity_torque(q, phi)).ravel()
    assert np.max(np.abs(data.qfrc_bias[dofs] - bias)) <= 1e-12


def hold(robot, model, phi, base, gains=(0.0, 0.0), seconds=0.5):
    """Hold the heuristic's initial posture with τ = G(q0) (+ PD); return joint drift, root qpos."""
    q0 = np.array([0.63429864, -1.57079633, 1.57079633])
    sim, data = compiled(robot, tilt=phi, base=base)
    set_posture(sim, data, q0)
    qpos = [joint_address(sim, name)[0] for name in JOINTS]
    dofs = [joint_address(sim, name)[1] for name in JOINTS]
    gravity = np.asarray(model.gravity_torque(q0, phi)).ravel()
    kp, kd = gains
    for _ in range(int(round(seconds / sim.opt.timestep))):
        mujoco.mj_step1(sim, data)
        data.ctrl[:] = gravity + kp * (q0 - data.qpos[qpos]) - kd * data.qvel[dofs]
        mujoco.mj_step2(sim, data)
    root = data.qpos[:3].copy() if base == "planar" else None
    return float(np.max(np.abs(data.qpos[qpos] - q0))), root


@pytest.mark.parametrize("phi", [0.0, math.pi / 18])
def test_gravity_torques_hold_a_posture_still_on_a_fixed_base(robot, model, phi):
    drift, _ = hold(robot, model, phi, "fixed")
    assert drift <= FIXED_BASE_DRIFT


def test_a_wrong_gravity_torque_does_not_hold_still(robot, model):
    """The fixed-base bound above can fail: 1 % less torque lets the posture fall."""
    q0 = np.array([0.63429864, -1.57079633, 1.57079633])
    sim, data = compiled(robot, base="fixed")
    set_posture(sim, data, q0)
    for _ in range(5000):
        data.ctrl[:] = 0.99 * np.asarray(model.gravity_torque(q0, 0.0)).ravel()
        mujoco.mj_step(sim, data)
    assert np.max(np.abs(data.qpos - q0)) > 1e3 * FIXED_BASE_DRIFT


def test_gravity_torques_and_pd_hold_the_leg_still_on_the_ground(robot, model):
    drift, root = hold(robot, model, 0.0, "planar", gains=(20.0, 1.0))
    assert drift <= GROUNDED_DRIFT
    assert abs(root[0]) <= GROUNDED_SLIDE          # no creep along the flat plane
    assert 0.0 < -root[1] < 1e-3                   # the soft contact gives less than 1 mm


def test_urdf_matches_the_model_in_pinocchio(robot, model):
    phi = math.pi / 18
    reference = pin.buildModelFromXML(urdf_text(robot, phi))
    data = reference.createData()
    assert [reference.names[i] for i in range(1, reference.njoints)] == list(JOINTS)
    foot = reference.inertias[0]       # the foot is fixed to the universe: Pinocchio merges it there
    assert foot.mass + pin.computeTotalMass(reference) == pytest.approx(robot.total_mass, rel=1e-14)
    rng = np.random.default_rng(7)
    for _ in range(10):
        q, qd, qdd = rng.uniform(-2, 2, 3), rng.uniform(-10, 10, 3), rng.uniform(-100, 100, 3)
        moving = pin.centerOfMass(reference, data, q) * data.mass[0]
        com = plane_from_world((moving + foot.mass * foot.lever) / (data.mass[0] + foot.mass))
        assert np.max(np.abs(com - np.asarray(model.com(q, phi)).ravel())) <= 1e-14
        tau = pin.rnea(reference, data, q, qd, qdd)
        assert np.max(np.abs(tau - np.asarray(model.inverse_dynamics(q, qd, qdd, phi)).ravel())) \
            <= 1e-12


def test_urdf_limits_come_from_the_robot_file(robot):
    reference = pin.buildModelFromXML(urdf_text(robot))
    for k, link in enumerate(robot.links):
        assert reference.lowerPositionLimit[k] == pytest.approx(link.limits.position[0])
        assert reference.upperPositionLimit[k] == pytest.approx(link.limits.position[1])
        assert reference.effortLimit[k] == pytest.approx(link.limits.torque)
        assert reference.velocityLimit[k] == pytest.approx(link.limits.velocity)


def test_the_foot_body_combines_the_two_foot_links(robot):
    foot = body_inertias(robot)[0]
    sole, upright = robot.foot.sole, robot.foot.upright
    assert foot.mass == pytest.approx(sole.mass + upright.mass)
    assert foot.inertia > sole.inertia + upright.inertia      # parallel-axis terms add
