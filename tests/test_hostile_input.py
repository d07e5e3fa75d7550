"""Hostile and careless input: one test per message family, each refused with exit 2 and one line.

Solver options are an allowlist, the YAML reader is bounded (size, nesting, aliases, duplicate
keys), counts and expressions are capped, physical values are plausible, and nothing reaches a
traceback.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time

import pytest

from conftest import PROBLEMS, REPO, make_problem
from jumpopt.angles import MAX_ANGLE_LENGTH, parse_angle
from jumpopt.cli import main
from jumpopt.compare import MAX_DENSE_SAMPLES, compare
from jumpopt.errors import ProblemError
from jumpopt.problem import load_problem
from jumpopt.solver_options import check_ipopt_options, linear_solver_available
from jumpopt.sweep import sweep_from_data
from jumpopt.sweep.spec import MAX_POINTS
from jumpopt.validation import MAX_DEPTH, MAX_FILE_BYTES, load_yaml_mapping
from jumpopt.variants import PlanVariant

BASE = "robot: miyadaira2018\ntakeoff_velocity: 0.5\n"


def problem_file(tmp_path, text: str, name: str = "p.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def cli(args, capsys):
    code = main([str(a) for a in args])
    _, err = capsys.readouterr()
    return code, err


# -- solver options ------------------------------------------------------------------------------
@pytest.mark.parametrize("options, message", [
    ({"output_file": "/tmp/victim"}, r"output_file: option refused: it names a file"),
    ({"option_file_name": "/etc/passwd"}, r"option_file_name: option refused: it names a file"),
    ({"foo": 1}, r"foo: option refused: it is not one of the numerical options"),
    ({"tol": -1.0}, r"tol: must be > 0, got -1.0"),
    ({"max_iter": 2.5}, r"max_iter: must be a whole number"),
    ({"mu_strategy": "banana"}, r"mu_strategy: must be one of \['monotone', 'adaptive'\]"),
    ({"print_level": 13}, r"print_level: must be ≤ 12"),
    ({"linear_solver": "ma57x"}, r"linear_solver: ma57x is not available in this IPOPT build"),
])
def test_solver_options_outside_the_allowlist_are_refused(options, message):
    with pytest.raises(ProblemError, match=message):
        make_problem(method="collocation", collocation={"ipopt_options": options})


def test_numerical_solver_options_pass_as_ipopt_takes_them():
    checked = check_ipopt_options({"tol": "1e-6", "mu_strategy": "adaptive", "max_iter": 50.0,
                                   "linear_solver": "mumps", "print_level": 0})
    assert checked == {"tol": 1e-6, "mu_strategy": "adaptive", "max_iter": 50,
                       "linear_solver": "mumps", "print_level": 0}
    assert isinstance(checked["max_iter"], int)


def test_a_missing_linear_solver_is_bad_input_and_the_file_is_untouched(tmp_path, capsys):
    assert not linear_solver_available("ma57")     # CasADi's wheel has MUMPS (and SPRAL) only
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    path = problem_file(tmp_path, BASE + "method: collocation\ncollocation: {ipopt_options: "
                        f"{{linear_solver: ma57, output_file: {victim}}}}}\n")
    code, err = cli(["solve", path, "--out", tmp_path / "out"], capsys)
    assert code == 2 and "linear_solver: ma57 is not available" in err
    assert "did not converge" not in err and victim.read_text() == "precious"
    assert not (tmp_path / "out").exists()


def test_a_value_containing_nan_is_not_called_a_non_finite_number():
    with pytest.raises(ProblemError, match=r"method: unknown planner 'banana'") as caught:
        make_problem(method="banana")
    assert "finite" not in str(caught.value)
    with pytest.raises(ProblemError, match=r"takeoff_velocity: must be a finite number, got nan"):
        make_problem(takeoff_velocity=float("nan"))


# -- bounded YAML --------------------------------------------------------------------------------
def test_an_alias_bomb_fails_fast_with_little_memory(tmp_path):
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]" for k in range(1, 10)]
    path = problem_file(tmp_path, "\n".join(lines) + "\nrobot: miyadaira2018\n"
                        "takeoff_velocity: *a9\n")     # 9**10 strings if expanded
    start = time.perf_counter()
    with pytest.raises(ProblemError, match=r"p\.yaml: line \d+: expands to more than 100000 "
                                           r"values .* alias bomb"):
        load_problem(path)
    assert time.perf_counter() - start < 2.0


def test_a_recursive_alias_is_refused(tmp_path):
    path = problem_file(tmp_path, BASE + "name: &x [*x]\n")
    with pytest.raises(ProblemError, match=r"line 3: an alias refers to a value that contains it"):
        load_problem(path)


def test_duplicate_keys_are_refused_with_their_line(tmp_path):
    path = problem_file(tmp_path, BASE + "tilt: 0\ntakeoff_velocity: 0.6\n")
    with pytest.raises(ProblemError, match=r"p\.yaml: line 4: duplicate key 'takeoff_velocity' "
                                           r"\(first on line 2\)"):
        load_problem(path)


def test_deep_nesting_is_refused_without_recursion(tmp_path):
    path = problem_file(tmp_path, BASE + "name: " + "[" * 20_000 + "]" * 20_000 + "\n")
    with pytest.raises(ProblemError, match=rf"line 3: nested deeper than {MAX_DEPTH} levels"):
        load_problem(path)


def test_a_file_over_the_size_cap_is_refused_unread(tmp_path):
    path = problem_file(tmp_path, BASE + "# " + "x" * MAX_FILE_BYTES + "\n")
    with pytest.raises(ProblemError, match=rf"may hold at most {MAX_FILE_BYTES} bytes"):
        load_yaml_mapping(path, "problem")


def test_an_unreadable_input_is_one_line(tmp_path, capsys):
    folder = tmp_path / "dir.yaml"
    folder.mkdir()
    code, err = cli(["solve", folder, "--out", tmp_path / "o"], capsys)
    assert code == 2 and "problem file not found" in err and err.count("\n") == 1


# -- caps on counts and expressions ---------------------------------------------------------------
def test_a_long_angle_expression_is_refused():
    with pytest.raises(ValueError, match=rf"at most {MAX_ANGLE_LENGTH}"):
        parse_angle("(" * 1500 + "1" + ")" * 1500)
    assert parse_angle("(" * 45 + "pi/18" + ")" * 45) == pytest.approx(0.17453292519943295)


@pytest.mark.parametrize("values, message", [
    ({"start": 0, "stop": 0.1, "step": 1e-9}, r"axes\[0\]\.values\.step: .* more than 10000 "
                                              r"values"),
    ({"start": 0, "stop": 0.1, "num": 10**8}, r"axes\[0\]\.values\.num: 100000000 values; an "
                                              r"axis may have at most 10000"),
])
def test_sweep_axes_are_capped(values, message):
    data = {"base": {"robot": "miyadaira2018", "takeoff_velocity": 0.5},
            "axes": [{"field": "com_y", "values": values}], "variants": ["heuristic"]}
    with pytest.raises(ProblemError, match=message):
        sweep_from_data(data, "s.yaml")


def test_a_sweep_grid_is_capped_before_it_is_built():
    axes = [{"field": field, "values": {"start": 0.0, "stop": 0.01, "num": 200}}
            for field in ("collocation.zmp_margin", "flight.clearance")]
    data = {"base": {"robot": "miyadaira2018", "takeoff_velocity": 0.5}, "axes": axes}
    with pytest.raises(ProblemError, match=rf"the grid has 40000 points \(200 × 200\); a sweep "
                                           rf"may have at most {MAX_POINTS}"):
        sweep_from_data(data, "s.yaml")


@pytest.mark.parametrize("name", ["..", ".hidden", "a/b", "x" * 65])
def test_variant_names_are_safe_path_components(name):
    with pytest.raises(ProblemError, match=r"variants\[0\]: name: .* must use only letters"):
        sweep_from_data({"base": {"robot": "miyadaira2018", "takeoff_velocity": 0.5},
                         "axes": [{"field": "tilt", "values": [0]}],
                         "variants": [{"name": name, "overrides": {}}]}, "s.yaml")
    with pytest.raises(ValueError):
        PlanVariant(name=name)


def test_compare_samples_are_capped(capsys):
    with pytest.raises(ProblemError, match=rf"--samples: the dense grid needs 2 to "
                                           rf"{MAX_DENSE_SAMPLES} instants, got 100000000"):
        compare(make_problem(), samples=10**8)
    code, err = cli(["compare", PROBLEMS / "compare_flat.yaml", "--out", "/nonexistent/x",
                     "--samples", "1"], capsys)
    assert code == 2 and "--samples: the dense grid needs 2 to" in err


def test_simulate_timestep_is_capped(tmp_path, capsys):
    code, err = cli(["simulate", tmp_path, "--timestep", "1e-9"], capsys)
    assert code == 2 and "--timestep: must lie in [1e-05, 0.01] s" in err


# -- physical plausibility ------------------------------------------------------------------------
@pytest.mark.parametrize("path, value, message", [
    ("robot.gravity", 1e300, r"robot\.gravity: Input should be less than or equal to 100"),
    ("robot.links[2].mass", 1e300, r"robot\.links\[2\]\.mass: Input should be less than or equal"),
    ("robot.links[0].inertia", 1e9, r"robot\.links\[0\]\.inertia: Input should be less than"),
    ("robot.links[1].length", 1e-300, r"robot\.links\[1\]\.length: Input should be greater"),
    ("robot.links[0].limits.torque", 1e200, r"limits\.torque: Input should be less than"),
    ("collocation.torque_rate_limit", 1e300, r"torque_rate_limit: Input should be less than"),
    ("takeoff_velocity_y", -1e10, r"takeoff_velocity_y: Input should be greater"),
])
def test_implausible_physical_values_are_refused(path, value, message):
    from jumpopt.problem import with_overrides

    with pytest.raises(ProblemError, match=message):
        with_overrides(make_problem(), {path: value})


# -- never a traceback ---------------------------------------------------------------------------
def test_an_internal_error_is_one_line_with_a_log(monkeypatch, tmp_path, capsys):
    import jumpopt.cli as cli_module

    def broken(args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(cli_module, "_reproduce", broken)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    code, err = cli(["reproduce", "--out", tmp_path / "r"], capsys)
    assert code == cli_module.EXIT_INTERNAL and err.count("\n") == 1
    assert "internal error: ZeroDivisionError: a bug (traceback in" in err
    log = next(tmp_path.glob("jumpopt-internal-error-*.log"))
    assert "Traceback" in log.read_text() and "ZeroDivisionError" in log.read_text()
    with pytest.raises(ZeroDivisionError):
        main(["--debug", "reproduce", "--out", str(tmp_path / "r")])


def test_a_scheduler_that_is_not_a_url_is_bad_input(tmp_path, capsys):
    code, err = cli(["sweep", PROBLEMS / "sweeps" / "paper_tilt.yaml", "--out", tmp_path / "s",
                     "--scheduler", "localhost 8786"], capsys)
    assert code == 2 and "not a Dask scheduler address; write tcp://HOST:PORT" in err
    assert not (tmp_path / "s").exists()


def test_a_scheduler_that_never_answers_the_handshake_times_out(tmp_path):
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(1)                          # accepts TCP, never speaks
        port = server.getsockname()[1]
        start = time.perf_counter()
        run = subprocess.run(
            [sys.executable, "-m", "jumpopt", "sweep", str(PROBLEMS / "sweeps" / "paper_tilt.yaml"),
             "--out", str(tmp_path / "s"), "--scheduler", f"tcp://127.0.0.1:{port}",
             "--scheduler-timeout", "0.3"], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2, run.stderr
    assert "no Dask handshake within 0.3 s" in run.stderr and "Traceback" not in run.stderr
    assert time.perf_counter() - start < 30 and not (tmp_path / "s").exists()
