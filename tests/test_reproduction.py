"""The paper's Tables II–IV, reproduced (docs/reproduction.md says what each mode must match)."""

from __future__ import annotations

import pytest

from conftest import PROBLEMS
from jumpopt.problem import load_problem
from jumpopt.reproduce import CASES, case_problem, reproduce, write_reproduction

LATER_CASES = tuple(range(2, 11))


@pytest.fixture(scope="module")
def reproduction():
    return reproduce()


def test_paper_sampling_reproduces_tables_three_and_four(reproduction):
    for table in ("table3", "table4"):
        for cell in reproduction.cells[table]:
            assert abs(cell.rel_err_paper_sampling) <= 0.005, cell


def test_exact_mode_reproduces_momentum_and_landing(reproduction):
    for cell in reproduction.cells["table2"]:
        if cell.case not in LATER_CASES:
            continue
        if cell.column == "momentum":
            assert abs(cell.rel_err_exact) <= 0.025, cell
        if cell.column == "ankle_y_mm":
            assert abs(cell.rel_err_exact) <= 0.01, cell


def test_adjusted_com_y_column_matches_to_the_printed_digits(reproduction):
    for cell in reproduction.cells["table2"]:
        if cell.column == "com_y":
            assert cell.exact == pytest.approx(cell.paper, abs=5e-5)


def test_paper_style_margin_matches_nine_of_ten_cases(reproduction):
    """The printed margin is the ZMP's distance from the toe at t_to·28/29 (docs/reproduction.md)."""
    close = [cell.case for cell in reproduction.cells["table2"]
             if cell.column == "margin" and abs(cell.rel_err_exact) <= 0.005]
    assert len(close) == 9 and 10 not in close


def test_exact_evaluation_reports_larger_peak_torques(reproduction):
    """The coarse sampling under-reports |τ|: exact peaks are 1–7 % larger, the ankle's most."""
    for cell in reproduction.cells["table3"]:
        growth = abs(cell.exact) / abs(cell.paper_sampling) - 1
        assert 0.01 < growth < 0.07, cell


def test_problem_files_are_the_reproduced_cases():
    for case in CASES:
        from_file = load_problem(PROBLEMS / "paper" / f"case{case:02d}.yaml")
        assert from_file == case_problem(case, "exact")


def test_written_tables(tmp_path, reproduction):
    folder = write_reproduction(reproduction, tmp_path / "out")
    for name in ("table2.csv", "table3.csv", "table4.csv", "report.md"):
        assert (folder / name).stat().st_size > 0
    header = (folder / "table3.csv").read_text().splitlines()[0]
    assert header == "case,column,paper,exact,paper_sampling,rel_err_exact,rel_err_paper_sampling"
    assert len((folder / "table3.csv").read_text().splitlines()) == 1 + 10 * 3
    assert len((folder / "table4.csv").read_text().splitlines()) == 1 + 10 * 6
    import csv

    for row in csv.DictReader((folder / "table2.csv").open()):
        for key in ("paper", "exact", "paper_sampling", "rel_err_exact", "rel_err_paper_sampling"):
            float(row[key])   # plain numbers, readable by any CSV reader
