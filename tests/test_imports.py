"""Commands import what they use: ``jumpopt --help`` no numerical library, a solve neither the
simulation, the plotting nor the sweep machinery (``python -X importtime`` names every module)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from conftest import PROBLEMS, REPO

#: Modules no push-off solve needs (numpy's masked arrays and random generators: 60 ms).
NOT_FOR_A_SOLVE = {"matplotlib", "mujoco", "scipy", "pinocchio", "dask", "pandas",
                   "jumpopt.sim", "jumpopt.sweep", "jumpopt.plots", "jumpopt.compare",
                   "numpy.ma", "numpy.random"}


def imported(*arguments: str) -> set[str]:
    """Every module a new ``python -X importtime ARGUMENTS`` process imports."""
    done = subprocess.run([sys.executable, "-X", "importtime", *arguments], cwd=REPO,
                          capture_output=True, text=True, check=True)
    return {line.rsplit("|", 1)[1].strip() for line in done.stderr.splitlines()
            if line.startswith("import time:") and line.count("|") == 2} - {"package"}


def test_help_imports_no_numerical_library():
    modules = imported("-m", "jumpopt", "--help")
    assert "jumpopt.cli" in modules
    assert not modules & {"casadi", "numpy", "pydantic", "yaml"}


@pytest.mark.parametrize("arguments", [
    ("-c", "import jumpopt.optimizer"),
    ("-m", "jumpopt", "solve", str(PROBLEMS / "optimized" / "case03.yaml"), "--out", "{out}"),
])
def test_a_solve_imports_neither_simulation_plots_nor_sweeps(arguments, tmp_path):
    modules = imported(*(part.format(out=tmp_path / "out") for part in arguments))
    assert "jumpopt.optimizer" in modules
    top = {name.split(".")[0] for name in modules} | {".".join(name.split(".")[:2])
                                                        for name in modules}
    assert not top & NOT_FOR_A_SOLVE
