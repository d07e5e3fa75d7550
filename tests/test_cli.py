"""The command line: solve and reproduce, and one test per bad-input message (exit code 2)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
import yaml

from conftest import PROBLEMS, REPO
from jumpopt.cli import main
from jumpopt.result import PlanResult

CASE = PROBLEMS / "paper" / "case01.yaml"


def write_problem(tmp_path, **changes) -> str:
    data = yaml.safe_load(CASE.read_text())
    data["robot"] = str(PROBLEMS / "robots" / "miyadaira2018.yaml")
    for key, value in changes.items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    path = tmp_path / "problem.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def run(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_solve_writes_a_result_and_exits_3_on_a_violated_check(tmp_path, capsys):
    """The paper's heuristic plan is planned, but its ZMP leaves the sole before take-off."""
    code, out, err = run(["solve", str(CASE), "--out", str(tmp_path / "r")], capsys)
    assert code == 3 and "heuristic: planned, but violates 1 check" in out
    assert "jumpopt: violates: the ZMP lies 28.16 mm outside the sole" in err
    result = PlanResult.read(tmp_path / "r")
    assert result.problem.name == "case01" and not result.verdict.ok
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert [v["check"] for v in summary["verdict"]["violations"]] == ["zmp"]


def test_solve_prints_ok_only_when_every_check_holds(tmp_path, capsys):
    """Judged while the ground carries 20 % of the weight, the same plan keeps the ZMP on the sole."""
    problem = write_problem(tmp_path, metrics={"zmp_force_threshold": 0.2})
    code, out, err = run(["solve", problem, "--out", str(tmp_path / "r")], capsys)
    assert code == 0 and "heuristic: ok;" in out and err == ""
    assert PlanResult.read(tmp_path / "r").verdict.ok


def test_reproduce_writes_the_tables(tmp_path, capsys):
    code, out, _ = run(["reproduce", "--out", str(tmp_path / "repro")], capsys)
    assert code == 0 and "Tables II-IV reproduced" in out
    assert (tmp_path / "repro" / "report.md").is_file()


@pytest.mark.parametrize("changes, message", [
    ({"takeof_velocity": 0.5}, r"problem\.yaml: takeof_velocity: unknown key"),
    ({"takeoff_velocity": float("nan")}, r"takeoff_velocity: must be a finite number"),
    ({"takeoff_velocity": -0.5}, r"takeoff_velocity: must be > 0"),
    ({"takeoff_velocity": None}, r"takeoff_velocity: required key is missing"),
    ({"final_hip_angle": "100 deg"}, r"final_hip_angle: must lie in \(0, π/2\)"),
    ({"final_hip_angle": "-pi/4"}, r"final_hip_angle: must lie in \(0, π/2\)"),
    ({"com_y": -0.2}, r"com_y = -0.2 m lies outside the foot"),
    ({"com_y": 0.01}, r"com_y = 0.01 m lies outside the foot"),
    ({"tilt": 10}, r"tilt: 10.0 rad is not a tilt .* write e.g. '10 deg'"),
    ({"tilt": "ten"}, r"tilt: angle 'ten' is not understood"),
    ({"method": "magic"}, r"method: unknown planner 'magic'"),
    ({"robot": "nowhere/robot.yaml"}, r"robot: .*robot\.yaml: robot file not found"),
    ({"evaluation": {"mode": "fast"}}, r"evaluation\.mode: Input should be 'exact' or 'paper'"),
])
def test_bad_problem_files_exit_2_with_one_message(tmp_path, capsys, changes, message):
    code, _, err = run(["solve", write_problem(tmp_path, **changes), "--out",
                        str(tmp_path / "r")], capsys)
    assert code == 2
    assert err.startswith("jumpopt: error: ") and err.count("\n") == 1, err
    assert __import__("re").search(message, err), err
    assert not (tmp_path / "r").exists()


def test_missing_problem_file(tmp_path, capsys):
    code, _, err = run(["solve", str(tmp_path / "absent.yaml"), "--out", str(tmp_path)], capsys)
    assert code == 2 and "absent.yaml: problem file not found" in err


def test_not_a_mapping(tmp_path, capsys):
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n")
    code, _, err = run(["solve", str(path), "--out", str(tmp_path / "r")], capsys)
    assert code == 2 and "must be a YAML mapping" in err


def test_unreachable_posture(tmp_path, capsys):
    """A leg too short to put its CoM over the requested point of the foot."""
    robot = yaml.safe_load((PROBLEMS / "robots" / "miyadaira2018.yaml").read_text())
    for link in robot["links"]:
        link["length"], link["com"] = 0.02, 0.01
    robot_path = tmp_path / "short.yaml"
    robot_path.write_text(yaml.safe_dump(robot))
    problem = write_problem(tmp_path, robot=str(robot_path), com_y=-0.01)
    code, _, err = run(["solve", problem, "--out", str(tmp_path / "r")], capsys)
    assert code == 2
    assert "com_y = -0.01 m cannot be reached with the hip at 1.5708 rad" in err


def test_console_script_prints_no_traceback(tmp_path):
    problem = write_problem(tmp_path, takeoff_velocity=float("nan"))
    # this checkout's code (not whichever jumpopt is installed): python -m from the repository
    proc = subprocess.run([sys.executable, "-m", "jumpopt", "solve", problem, "--out",
                           str(tmp_path / "r")], capture_output=True, text=True, check=False,
                          cwd=REPO)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "takeoff_velocity" in proc.stderr


def test_summary_records_the_problem_as_loaded(tmp_path, capsys):
    run(["solve", write_problem(tmp_path, tilt="10 deg"), "--out", str(tmp_path / "r")], capsys)
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["problem"]["tilt"] == pytest.approx(0.17453292519943295)


def test_overrides_by_field_path():
    from jumpopt.errors import ProblemError
    from jumpopt.problem import load_problem, with_overrides

    problem = load_problem(CASE)
    changed = with_overrides(problem, {"tilt": "-5 deg", "robot.links[1].limits.torque": 3.0,
                                       "collocation.objective": {"peak_torque": 1.0, "time": 0.1}})
    assert changed.tilt == pytest.approx(-0.08726646259971647)
    assert changed.robot.links[1].limits.torque == 3.0
    assert changed.collocation.objective_weights == {"peak_torque": 1.0, "time": 0.1}
    assert problem.robot.links[1].limits.torque == 2.5          # the original is untouched
    with pytest.raises(ProblemError, match=r"unknown field path 'tilts': no field 'tilts'"):
        with_overrides(problem, {"tilts": 0.1})
    with pytest.raises(ProblemError, match=r"no item \[5\] at 'robot.links\[5\]'"):
        with_overrides(problem, {"robot.links[5].mass": 1.0})
    with pytest.raises(ProblemError, match=r"takeoff_velocity: must be > 0"):
        with_overrides(problem, {"takeoff_velocity": -1.0})
    with pytest.raises(ProblemError, match=r"collocation\.objective: .*unknown objective term"):
        with_overrides(problem, {"collocation.objective": "comfort"})


def test_heuristic_refuses_a_horizontal_takeoff_speed(tmp_path, capsys):
    code, _, err = run(["solve", write_problem(tmp_path, takeoff_velocity_y=0.1), "--out",
                        str(tmp_path / "r")], capsys)
    assert code == 2 and "takeoff_velocity_y: the heuristic holds y_CoM fixed" in err


FROZEN_EXIT = """
import atexit, gc, sys
atexit.register(lambda: print("frozen at exit:", gc.get_freeze_count() > 0, flush=True))
sys.argv = ["jumpopt", *sys.argv[1:]]
from jumpopt.cli import command
command()
"""


@pytest.mark.parametrize("arguments, code", [(["list"], 0), (["validate", "missing.yaml"], 2)])
def test_the_command_exits_with_its_code_its_atexit_handlers_run_and_no_last_collection(
        tmp_path, arguments, code):
    """The console script's process ends with :func:`main`'s exit code, its output flushed and
    its ``atexit`` handlers run, but with the objects it made frozen (the interpreter's last
    garbage collections skip them: 0.1 s of a solve)."""
    done = subprocess.run([sys.executable, "-c", FROZEN_EXIT, *arguments], capture_output=True,
                          text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == code
    assert done.stdout.rstrip().endswith("frozen at exit: True")
    assert (code == 0) == ("paper:case01" in done.stdout)
    assert (code == 2) == done.stderr.startswith("jumpopt: error: ")


PLUGINS_AT_EXIT = """
import atexit, os, sys
def report():
    import pydantic.plugin._loader as loader
    print("plugins:", repr(os.environ.get("PYDANTIC_DISABLE_PLUGINS")), loader._plugins is None,
          flush=True)
atexit.register(report)
sys.argv = ["jumpopt", *sys.argv[1:]]
from jumpopt.cli import command
command()
"""


@pytest.mark.parametrize("given, kept, searched", [(None, "'__all__'", False), ("", "''", True)])
def test_the_command_loads_no_pydantic_plugins_unless_its_environment_asks(tmp_path, given, kept,
                                                                           searched):
    """The console script's process sets ``PYDANTIC_DISABLE_PLUGINS=__all__`` where it is unset,
    so that validating a problem does not search every installed distribution for plugins (38 ms
    a process); a value the user set is kept (empty: the plugins are searched and loaded)."""
    env = {key: value for key, value in os.environ.items() if key != "PYDANTIC_DISABLE_PLUGINS"}
    if given is not None:
        env["PYDANTIC_DISABLE_PLUGINS"] = given
    done = subprocess.run([sys.executable, "-c", PLUGINS_AT_EXIT, "validate", str(CASE)],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path, env=env)
    assert done.returncode == 0, done.stderr
    assert done.stdout.rstrip().endswith(f"plugins: {kept} {not searched}")


def test_a_reader_that_closes_the_output_ends_the_command_quietly(tmp_path):
    """``jumpopt list | head -1``: the reader leaves before the listing is written; the command
    ends with 141 (128 + SIGPIPE, as a shell reports it) and says nothing on stderr."""
    process = subprocess.Popen([sys.executable, "-m", "jumpopt", "list"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, cwd=tmp_path)
    process.stdout.close()                          # before the command writes its listing
    _, err = process.communicate(timeout=120)
    assert process.returncode == 141 and err == b""


def test_an_interrupted_command_says_so_and_exits_130(tmp_path):
    """Ctrl-C in the middle of a command's work: one line, ``jumpopt: interrupted``, exit 130."""
    import signal
    import time

    sweep = {"name": "slow", "variants": ["heuristic"],
             "base": {"name": "s", "robot": str(PROBLEMS / "robots" / "miyadaira2018.yaml"),
                      "takeoff_velocity": 0.5, "evaluation": {"mode": "exact", "samples": 2001}},
             "axes": [{"field": "tilt", "values": {"start": -0.15, "stop": 0.15, "num": 200}}]}
    path, out = tmp_path / "slow.yaml", tmp_path / "out"
    path.write_text(yaml.safe_dump(sweep))
    # the command as a terminal starts it: SIGINT at its default, whatever this process inherited
    # (a shell that runs the suite in the background ignores SIGINT, and so would the command)
    process = subprocess.Popen([sys.executable, "-m", "jumpopt", "sweep", str(path), "--out",
                                str(out), "--executor", "serial", "--quiet"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=tmp_path,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while not list(out.glob("points/heuristic/*/point.json")) and time.monotonic() < deadline:
        assert process.poll() is None, process.stderr.read().decode()
        time.sleep(0.01)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130 and err.decode() == "jumpopt: interrupted\n"
