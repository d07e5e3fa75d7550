"""Plans played back in MuJoCo: take-off, slip, tip, flight, the report files and bad input."""

from __future__ import annotations

import json
import math
import re
import sys

import numpy as np
import pytest
import yaml

from conftest import PROBLEMS
from jumpopt.cli import main
from jumpopt.errors import RobotError
from jumpopt.planners import make_planner, solve
from jumpopt.problem import load_problem
from jumpopt.robot import load_robot
from jumpopt.sim import PlanReference, SimulationSettings, simulate_result
from jumpopt.sim.measures import FIGURE_FILE, SIMULATION_FILE, TRACE_COLUMNS, TRACE_FILE

FLAT, SLOPE = PROBLEMS / "paper" / "case03.yaml", PROBLEMS / "paper" / "case01.yaml"


@pytest.fixture(scope="module")
def flat_plan():
    return solve(FLAT)


@pytest.fixture(scope="module")
def slope_plan():
    return solve(SLOPE)


@pytest.fixture(scope="module")
def flat(flat_plan):
    return simulate_result(flat_plan)


@pytest.fixture(scope="module")
def flat_held(flat_plan):
    return simulate_result(flat_plan, SimulationSettings(flight="hold"))


@pytest.fixture(scope="module")
def slope(slope_plan):
    return simulate_result(slope_plan)


@pytest.fixture(scope="module")
def slope_slippery(slope_plan):
    mu = 0.15
    assert mu < slope_plan.metrics.friction_ratio_max        # the plan needs tan φ = 0.176
    return simulate_result(slope_plan, SimulationSettings(friction=mu))


@pytest.fixture(scope="module")
def optimized():
    """The optimizer's plans for the flat case and φ = π/18 (one planner session for both)."""
    planner = make_planner("collocation")
    return {name: planner.solve(load_problem(PROBLEMS / "optimized" / f"{name}.yaml"))
            for name in ("case03", "case01")}


@pytest.fixture()
def plan_folder(tmp_path, flat_plan):
    return flat_plan.write(tmp_path / "case03")


def test_flat_pushoff_leaves_the_ground_as_planned(flat):
    m = flat.measures
    assert abs(m.takeoff_time - m.takeoff_time_plan) <= 0.05 * m.takeoff_time_plan
    speed_plan = math.hypot(*m.takeoff_velocity_plan.values())
    assert math.hypot(*m.takeoff_velocity.values()) == pytest.approx(speed_plan, rel=0.05)
    for name in ("takeoff_time", "takeoff_velocity", "no_slip", "no_tip", "tracking", "apex"):
        assert flat.check(name).passed, flat.check(name)
    assert m.slip_max <= 1e-3 and max(m.heel_lift_max, m.toe_lift_max) <= 1e-3


def test_the_heel_unloads_when_the_plans_zmp_reaches_the_toe(flat, slope):
    """The foundation found the ZMP leaving the sole ≈ 3.3 ms before take-off at N ≈ 14 % M·g."""
    for report in (flat, slope):
        m = report.measures
        assert abs(m.heel_unload_time - m.zmp_exit_time_plan) <= 1e-3
        assert m.normal_at_heel_unload == pytest.approx(
            report.plan.metrics.zmp_exit_normal_ratio, abs=0.03)
        assert m.heel_unload_time < m.takeoff_time


def test_the_slope_holds_with_enough_friction(slope):
    assert slope.friction == 0.7 and slope.check("no_slip").passed
    assert slope.check("takeoff_time").passed and slope.check("takeoff_velocity").passed


def test_a_plan_needing_more_friction_than_mu_slips(slope, slope_slippery):
    slip = slope_slippery.check("no_slip")
    assert not slip.passed and slip.value > 10 * slip.tolerance
    assert slope_slippery.measures.slip_max > 20 * slope.measures.slip_max
    assert slope_slippery.measures.friction_ratio_max == pytest.approx(0.15, abs=1e-9)


def test_held_posture_lands_rotated_by_the_bodys_rotation(flat_held):
    m = flat_held.measures
    assert m.touchdown_pitch == pytest.approx(m.flight_rotation, rel=0.1)
    assert m.flight_rotation == pytest.approx(m.flight_rotation_plan, rel=0.2)


def test_the_levelling_correction_lands_flat_and_eq39_as_printed_does_not(flat, flat_held,
                                                                            flat_plan):
    """θ3 + β (the plan's correction) cancels the body's rotation in the convention of docs/model.md; the
    paper's printed θ3 − β adds to it."""
    assert flat_plan.landing.ankle_correction > 0
    assert abs(flat.measures.touchdown_pitch) <= 0.01
    assert flat.check("touchdown_attitude").passed
    printed = simulate_result(flat_plan, SimulationSettings(flight="eq39_printed"))
    assert printed.measures.touchdown_pitch > 1.5 * flat_held.measures.touchdown_pitch > 0
    assert not printed.check("touchdown_attitude").passed


def test_optimized_plans_pass_every_check(optimized):
    """The optimizer keeps the ZMP 10 mm inside the sole and L(t_to) = 0: it lands flat too."""
    for name, plan in optimized.items():
        assert plan.success, plan.message
        report = simulate_result(plan)
        assert report.passed, (name, [c for c in report.checks if not c.passed])
        assert report.measures.heel_unload_time is None      # the heel stays loaded to take-off


def test_on_the_same_ground_the_plan_needing_more_friction_slips(slope_plan, optimized):
    """At μ = 0.2 on φ = π/18 the heuristic needs tan φ = 0.176 < μ, the optimizer 0.244 > μ."""
    mu, fast = 0.2, optimized["case01"]
    assert slope_plan.metrics.friction_ratio_max < mu < fast.metrics.friction_ratio_max
    held = simulate_result(slope_plan, SimulationSettings(friction=mu))
    slipped = simulate_result(fast, SimulationSettings(friction=mu))
    assert held.check("no_slip").passed and not slipped.check("no_slip").passed


def test_the_reference_is_the_plan_at_its_samples(flat_plan):
    plan = flat_plan.trajectory
    reference = PlanReference.build(flat_plan, np.concatenate([[-0.05], plan.t]))
    assert np.array_equal(reference.q[0], plan.q[0]) and np.all(reference.qd[0] == 0.0)
    assert np.max(np.abs(reference.q[1:] - plan.q)) <= 1e-15
    assert np.max(np.abs(reference.qd[1:] - plan.qd)) <= 1e-12
    assert np.max(np.abs(reference.tau[1:] - plan.tau)) <= 1e-15


def test_gains_accept_one_number_or_three():
    assert SimulationSettings(kp=5).kp == (5.0, 5.0, 5.0)
    assert SimulationSettings(kd=[1, 2, 3]).kd == (1.0, 2.0, 3.0)


def test_the_report_writes_json_trace_and_figure(tmp_path, flat):
    folder = flat.write(tmp_path / "sim")
    summary = json.loads((folder / SIMULATION_FILE).read_text())
    assert summary["passed"] is flat.passed and summary["plan"]["name"] == "case03"
    assert {c["name"] for c in summary["checks"]} >= {"takeoff_time", "no_slip", "no_tip"}
    assert all({"value", "tolerance", "unit", "passed"} <= set(c) for c in summary["checks"])
    assert summary["measures"]["takeoff_time_plan"] == flat.measures.takeoff_time_plan
    header = (folder / TRACE_FILE).read_text().splitlines()[0].split(",")
    assert tuple(header) == TRACE_COLUMNS
    assert (folder / FIGURE_FILE).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in folder.iterdir()) == sorted([SIMULATION_FILE, TRACE_FILE,
                                                               FIGURE_FILE])
    row = flat.flat_row()
    assert row["sim.check.no_slip"] is True and "sim.tracking_error_max.knee" in row


def test_simulating_for_another_robot_is_refused(flat_plan):
    heavier = load_robot("miyadaira2018").model_copy(update={"gravity": 9.8})
    with pytest.raises(RobotError, match=r"gravity: 9\.81 → 9\.8"):
        simulate_result(flat_plan, robot=heavier)


# --------------------------------------------------------------------------------------------
# The command line and its bad-input messages (exit code 2, one line)
# --------------------------------------------------------------------------------------------
def run(args, capsys):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def one_error(code, err, pattern):
    assert code == 2, err
    assert err.startswith("jumpopt: error: ") and err.count("\n") == 1, err
    assert re.search(pattern, err), err


def test_cli_simulate_writes_the_report(tmp_path, capsys, plan_folder):
    code, out, _ = run(["simulate", plan_folder, "--out", tmp_path / "out", "--flight",
                        "plan", "--robot", PROBLEMS / "robots" / "miyadaira2018.yaml"],
                       capsys)
    assert code == 0 and "pass  no_slip" in out
    assert (tmp_path / "out" / SIMULATION_FILE).is_file()


def test_cli_simulate_a_folder_without_trajectory(capsys, plan_folder):
    (plan_folder / "trajectory.csv").unlink()
    code, _, err = run(["simulate", plan_folder], capsys)
    one_error(code, err, r"case03/trajectory\.csv: missing from the result folder")


def test_cli_simulate_against_a_changed_robot_file(tmp_path, capsys, plan_folder):
    robot = yaml.safe_load((PROBLEMS / "robots" / "miyadaira2018.yaml").read_text())
    robot["links"][0]["mass"] = 0.3
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(robot))
    code, _, err = run(["simulate", plan_folder, "--robot", path], capsys)
    one_error(code, err, r"robot\.yaml: this robot .* is not the one the plan was made for .*"
                         r"links\[0\]\.mass: 0\.24 → 0\.3")
    assert not (plan_folder / SIMULATION_FILE).exists()


def test_cli_simulate_an_edited_summary(capsys, plan_folder):
    path = plan_folder / "summary.json"
    summary = json.loads(path.read_text())
    summary["problem"]["robot"]["links"][2]["mass"] = 0.7
    path.write_text(json.dumps(summary))
    code, _, err = run(["simulate", plan_folder], capsys)
    one_error(code, err, r"summary\.json: robot_fingerprint '[0-9a-f]+' does not match the robot "
                         r"embedded in the file")


def test_cli_simulate_without_mujoco(monkeypatch, capsys, plan_folder):
    monkeypatch.setitem(sys.modules, "mujoco", None)     # import mujoco now raises ImportError
    code, _, err = run(["simulate", plan_folder], capsys)
    one_error(code, err, r"simulation needs MuJoCo, which is not installed: "
                         r"pip install 'jumpopt\[sim\]'")


@pytest.mark.parametrize("args, pattern", [
    (["--timestep", "-1"], r"simulate: timestep: Input should be greater than 0"),
    (["--timestep", "0.02"], r"simulate: contact\.time_constant \(0\.02 s\) must be at least twice "
                             r"the timestep"),
    (["--kd", "1,2,-3"], r"simulate: kd\[2\]: Input should be greater than or equal to 0"),
])
def test_cli_simulate_bad_settings(capsys, plan_folder, args, pattern):
    code, _, err = run(["simulate", plan_folder, *args], capsys)
    one_error(code, err, pattern)


def test_cli_export_model_writes_loadable_files(tmp_path, capsys):
    import mujoco

    for fmt in ("mjcf", "urdf"):
        out = tmp_path / f"leg.{fmt}"
        code, text, _ = run(["export-model", "--format", fmt, "--out", out, "--tilt", "pi/18"],
                            capsys)
        assert code == 0 and "1.352 kg" in text
        model = mujoco.MjModel.from_xml_path(str(out))
        expected = 1.352 if fmt == "mjcf" else 1.352 - 0.122   # MuJoCo welds the URDF's foot
        assert mujoco.mj_getTotalmass(model) == pytest.approx(expected)


@pytest.mark.parametrize("args, pattern", [
    (["--robot", "nosuchleg"], r"robot: no built-in robot named 'nosuchleg'"),
    (["--tilt", "ten"], r"export-model: tilt: angle 'ten' is not understood"),
    (["--tilt", "2"], r"export-model: tilt: 2\.0 rad is not a tilt a foot can stand on"),
    (["--friction", "-0.5"], r"export-model: friction: Input should be greater than 0"),
])
def test_cli_export_model_bad_input(tmp_path, capsys, args, pattern):
    code, _, err = run(["export-model", "--format", "mjcf", "--out", tmp_path / "m.xml", *args],
                       capsys)
    one_error(code, err, pattern)
    assert not (tmp_path / "m.xml").exists()



def test_the_sim_package_imports_its_modules_when_a_name_is_used():
    """``jumpopt.sim`` resolves each public name from its module on first use: naming the file
    names imports none of the simulation's machinery (nor MuJoCo, nor matplotlib), and every
    name of ``__all__`` resolves; an unknown name is an AttributeError."""
    import subprocess

    script = ("import sys\nfrom jumpopt.sim import SIMULATION_FILE\n"
              "print(sorted(m for m in sys.modules if m.startswith('jumpopt.sim')),"
              " 'mujoco' in sys.modules, 'matplotlib' in sys.modules)\n")
    shown = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                           check=True)
    assert shown.stdout.split() == ["['jumpopt.sim',", "'jumpopt.sim.measures']", "False",
                                    "False"]
    import jumpopt.sim as sim

    assert all(getattr(sim, name) is not None for name in sim.__all__)
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        sim.nothing  # noqa: B018
