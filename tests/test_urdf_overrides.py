"""Own robots and limits: ``overrides:`` in problem files, and robots read from URDF."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from jumpopt.cli import main
from jumpopt.errors import ProblemError, RobotError
from jumpopt.export import urdf_text
from jumpopt.problem import load_problem, problem_from_data
from jumpopt.robot import LegModel
from jumpopt.urdf import load_urdf, robot_from_urdf_text


def write(tmp_path, name, data):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


KNEE = {"name": "knee", "robot": "miyadaira2018", "takeoff_velocity": 0.5,
        "overrides": {"robot.links[knee].limits.torque": 1.0, "tilt": "5 deg"}}


def test_overrides_set_a_link_by_its_joint_name(tmp_path):
    problem = load_problem(write(tmp_path, "p.yaml", KNEE))
    assert problem.robot.links[1].limits.torque == 1.0 and problem.robot.links[0].limits.torque == 2.5
    assert problem.tilt == pytest.approx(np.radians(5))
    by_name = problem_from_data({**KNEE, "overrides": {"robot.links[thigh].limits.torque": 1.0}})
    assert by_name.robot == problem.robot


def test_the_heuristic_over_a_1_nm_knee_exits_3(tmp_path, capsys):
    path = write(tmp_path, "p.yaml", KNEE)
    assert main(["solve", str(path), "--out", str(tmp_path / "r")]) == 3
    err = capsys.readouterr().err
    assert "knee torque |1.575| N·m exceeds its limit 1 N·m" in err


@pytest.mark.parametrize("overrides, message", [
    ({"robot.links[elbow].limits.torque": 1}, r"p\.yaml: overrides: unknown field path .*no item "
     r"named 'elbow' at 'robot\.links' \(items: \['ankle', 'knee', 'hip'\]\)"),
    ({"robot.links[knee].limits.torq": 1}, r"p\.yaml: overrides: unknown field path .*no field "
     r"'torq'"),
    ({"robot.links[knee].limits.torque": -1}, r"p\.yaml: overrides: robot\.links\.1\.limits\."
     r"torque|greater than 0"),
    ([1, 2], r"p\.yaml: overrides: must be a mapping of field paths to values"),
])
def test_bad_overrides_exit_2_naming_the_file_and_path(tmp_path, capsys, overrides, message):
    path = write(tmp_path, "p.yaml", {**KNEE, "overrides": overrides})
    assert main(["solve", str(path), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and __import__("re").search(message, err), err


def test_urdf_round_trip_gives_the_same_model(robot, model):
    """export-model --format urdf, read back: the same dynamics to 1e-12."""
    back = robot_from_urdf_text(urdf_text(robot, 0.1), "leg.urdf")
    other = LegModel(back)
    assert back.total_mass == pytest.approx(robot.total_mass, abs=1e-15)
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, qd, qdd = rng.normal(size=(3, 3))
        phi = rng.uniform(-0.3, 0.3)
        Q, dQ = rng.normal(size=(2, 6))
        pairs = [(f(q, qd, qdd, phi), g(q, qd, qdd, phi)) for f, g in
                 ((model.inverse_dynamics, other.inverse_dynamics), (model.zmp_y, other.zmp_y))]
        pairs += [(model.com(q, phi), other.com(q, phi)),
                  (model.mass_matrix(q, phi), other.mass_matrix(q, phi)),
                  (model.momentum(q, qd, phi), other.momentum(q, qd, phi)),
                  (model.floating.mass_matrix(Q), other.floating.mass_matrix(Q)),
                  (model.floating.bias(Q, dQ), other.floating.bias(Q, dQ))]
        for a, b in pairs:
            assert np.max(np.abs(np.asarray(a) - np.asarray(b))) < 1e-12
    assert [link.limits for link in back.links] == [link.limits for link in robot.links]


def test_a_problem_names_a_urdf(tmp_path, robot):
    assert main(["export-model", "--format", "urdf", "--out", str(tmp_path / "leg.urdf")]) == 0
    problem = load_problem(write(tmp_path, "p.yaml", {**KNEE, "robot": "leg.urdf"}))
    assert problem.robot.links[1].limits.torque == 1.0
    assert problem.robot.foot.length == robot.foot.length


def _urdf(robot, change):
    text = urdf_text(robot)
    return change(text)


@pytest.mark.parametrize("change, message", [
    (lambda t: t.replace('<axis xyz="0 1 0" />', '<axis xyz="1 0 0" />', 1),
     r"joint 'ankle': axis \[1\.0, 0\.0, 0\.0\]; jumpopt reads planar legs"),
    (lambda t: t.replace('type="revolute"', 'type="prismatic"', 1),
     r"found 2 revolute joints \(4 joints of types \['fixed', 'prismatic', 'revolute'\]\)"),
    (lambda t: "<!DOCTYPE r [<!ENTITY a 'b'>]>" + t.split("?>", 1)[1],
     r"a document type declaration is not accepted"),
    (lambda t: t.replace("<robot", "<sdf").replace("</robot>", "</sdf>"),
     r"not a URDF: the root element is <sdf>"),
    (lambda t: t.replace('<origin xyz="0.0 0.0 0.092" rpy="0 0 0" />',
                         '<origin xyz="0.01 0.0 0.092" rpy="0 0 0" />'),
     r"link 'shank': its CoM at \[0\.01, 0\.0, 0\.092\] is off the link's \+Z axis"),
    (lambda t: t.replace("<robot", "<robot").replace("</robot", "<x></robot"),
     r"not valid XML"),
])
def test_a_urdf_that_is_not_a_planar_leg_is_refused(tmp_path, robot, change, message):
    path = write(tmp_path, "bad.urdf", _urdf(robot, change))
    with pytest.raises(RobotError, match=message):
        load_urdf(path)
    problem = write(tmp_path, "p.yaml", {**KNEE, "robot": "bad.urdf"})
    with pytest.raises(ProblemError, match=r"p\.yaml: robot: .*bad\.urdf: "):
        load_problem(problem)
