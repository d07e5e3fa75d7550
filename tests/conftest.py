"""Shared fixtures: the paper's robot and its model, built once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from jumpopt.problem import JumpProblem, problem_from_data
from jumpopt.robot import LegModel, RobotSpec, leg_model, load_robot

REPO = Path(__file__).resolve().parents[1]
PROBLEMS = REPO / "problems"


@pytest.fixture(scope="session", autouse=True)
def solver_cache(tmp_path_factory):
    """Every test (and every process it starts) keeps built solvers in a folder of this session,
    never in the user's cache."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("JUMPOPT_CACHE_DIR", str(tmp_path_factory.mktemp("solver_cache")))
        yield


@pytest.fixture(scope="session")
def robot() -> RobotSpec:
    return load_robot("miyadaira2018")


@pytest.fixture(scope="session")
def model(robot: RobotSpec) -> LegModel:
    return leg_model(robot)


def make_problem(**fields) -> JumpProblem:
    """A paper-like problem (flat, v_to = 0.5 m/s) with ``fields`` overriding its entries."""
    data = {"robot": "miyadaira2018", "takeoff_velocity": 0.5, **fields}
    return problem_from_data(data, "test problem")


#: Python code (for a subprocess that has imported ``os``) defining ``refusing_the_second``: an
#: ``os.fork`` that forks once and then fails as a system out of processes or memory does.
SECOND_FORK_REFUSED = """
real, calls = os.fork, [0]
def refusing_the_second():
    calls[0] += 1
    if calls[0] >= 2:
        raise OSError(11, "Resource temporarily unavailable")
    return real()
"""
