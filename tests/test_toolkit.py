"""The researcher's toolkit: built-in problems by name, validate, init."""

from __future__ import annotations

import pytest
import yaml

from jumpopt.catalog import builtin_problems
from jumpopt.cli import main
from jumpopt.problem import load_problem


def run(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_list_names_the_ten_paper_cases_and_each_loads(capsys):
    code, out, _ = run(["list"], capsys)
    assert code == 0
    names = builtin_problems()
    assert [f"paper:case{k:02d}" for k in range(1, 11)] == [n for n in names if n.startswith("paper:")]
    assert all(name in out for name in names)
    for name in names:
        assert load_problem(name).robot.name == "miyadaira2018"


def test_solve_takes_a_built_in_name(tmp_path, capsys):
    code, out, _ = run(["solve", "paper:case03", "--out", str(tmp_path / "r")], capsys)
    assert code == 3 and "heuristic: planned, but violates 1 check" in out


def test_an_unknown_built_in_name_exits_2(tmp_path, capsys):
    code, _, err = run(["solve", "paper:case11", "--out", str(tmp_path / "r")], capsys)
    assert code == 2 and err.count("\n") == 1
    assert "paper:case11: no built-in problem of that name; `jumpopt list` shows them" in err


def test_validate_exits_0_for_valid_files_and_2_naming_a_bad_one(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"robot": "miyadaira2018", "takeoff_velocity": -1}))
    code, out, _ = run(["validate", "paper:case01", "optimized:case02"], capsys)
    assert code == 0 and out.count(": ok: problem") == 2
    code, out, err = run(["validate", "paper:case01", str(bad)], capsys)
    assert code == 2 and "paper:case01: ok" in out
    assert f"jumpopt: error: {bad}: takeoff_velocity: must be > 0" in err


@pytest.mark.parametrize("source", [None, "full_jump:tilt_plus10deg"])
def test_init_writes_a_starter_that_validates(tmp_path, capsys, source):
    path = tmp_path / "mine.yaml"
    code, out, _ = run(["init", str(path)] + (["--from", source] if source else []), capsys)
    assert code == 0 and f"starter problem written to {path}" in out
    text = path.read_text()
    assert "attitude_tolerance:" in text and "# [m/s]; vertical CoM speed at take-off" in text
    assert "torque_rate_limit: 30.0  # [N·m/s]; > 0, ≤ 1e+06; bound on |τ̇| between knots" in text
    problem = load_problem(path)
    if source:
        assert problem == load_problem(source)
    else:
        assert problem.takeoff_velocity == 0.5 and problem.flight.duration.min == 0.02
    code, _, err = run(["init", str(path)], capsys)
    assert code == 2 and "mine.yaml: already exists; choose another name or add --force" in err


def test_the_reference_page_is_generated_and_up_to_date(capsys):
    """docs/reference.md is what `python -m jumpopt.reference` writes: regenerate it if this fails."""
    from jumpopt.reference import PAGE, markdown

    text = markdown()
    assert PAGE.read_text(encoding="utf-8") == text, "run `python -m jumpopt.reference`"
    assert "(undocumented)" not in text
    for needle in ("`robot.links[knee].limits.torque`", "| `flight.duration.min` | float | s | 0.02",
                   "| `tau_knee` | N·m |", "| `verdict.ok` |", "| `gain.zmp_margin` | SI (m) |",
                   "| `feasible` |"):
        assert needle in text, needle
    assert main(["reference", "--check"]) == 0


def test_an_unknown_key_points_to_the_reference(tmp_path, capsys):
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump({"robot": "miyadaira2018", "takeoff_velocity": 0.5, "tilte": 0}))
    code, _, err = run(["validate", str(path)], capsys)
    assert code == 2 and "tilte: unknown key (check its spelling; every field is listed in " \
        "docs/reference.md)" in err


def test_every_command_has_an_example_and_help_names_the_exit_codes(capsys):
    import argparse

    from jumpopt.cli import build_parser

    parser = build_parser()
    (commands,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for name, sub in commands.choices.items():
        assert "example" in (sub.epilog or ""), name
    text = parser.format_help()
    assert "3  planned, but a plan violates a check" in text and "0  ok:" in text


def test_the_readme_test_command_prints_the_pytest_summary():
    """pyproject's addopts must not add a -q to the README's -q (two -q hide "N passed")."""
    import tomllib

    from conftest import REPO

    options = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert "-q" not in str(options.get("addopts", ""))
    assert "python -m pytest -q" in (REPO / "README.md").read_text()


def test_the_docs_are_self_contained():
    """No page cites files a reader of the repository does not have, nor the project's issues."""
    import re

    from conftest import REPO

    pages = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
    for page in pages:
        text = page.read_text(encoding="utf-8")
        for pattern in (r"MODEL\.md", r"\.\./shared", r"\b[Ii]ssue \d", r"\bthe foundation\b",
                        r"push-off plans only"):
            assert not re.search(pattern, text), (page.name, pattern)
