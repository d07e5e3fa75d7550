"""The OpenBLAS under IPOPT runs one thread unless the user's environment sets a count."""

from __future__ import annotations

import os

import casadi as ca
import pytest

from jumpopt import blas, solvercache


def _unlimited():
    """:func:`blas.limit_solver_threads` as a fresh call (the module caches the first one)."""
    return blas.limit_solver_threads.__wrapped__()


@pytest.fixture()
def no_user_setting(monkeypatch):
    for name in blas.USER_VARIABLES:
        monkeypatch.delenv(name, raising=False)


def test_casadis_openblas_is_set_to_one_thread(no_user_setting):
    openblas = blas.ipopt_openblas()
    if openblas is None:
        pytest.skip("this CasADi build's IPOPT loads no OpenBLAS of its own")
    openblas.openblas_set_num_threads(2)
    assert openblas.openblas_get_num_threads() == 2
    assert _unlimited() == 1
    assert openblas.openblas_get_num_threads() == 1


def test_the_openblas_is_the_copy_ipopt_loaded_not_a_new_one():
    openblas = blas.ipopt_openblas()
    if openblas is None:
        pytest.skip("this CasADi build's IPOPT loads no OpenBLAS of its own")
    if not os.path.exists("/proc/self/maps"):
        pytest.skip("no /proc/self/maps on this platform")
    with open("/proc/self/maps", encoding="utf-8") as maps:
        mapped = {line.split()[-1] for line in maps if "libcasadi-tp-openblas" in line}
    assert len(mapped) == 1                        # one file of the library in the process


@pytest.mark.parametrize("variable", blas.USER_VARIABLES)
def test_a_thread_count_in_the_environment_is_left_to_openblas(no_user_setting, monkeypatch,
                                                                variable):
    monkeypatch.setenv(variable, "2")
    assert _unlimited() is None


def test_a_casadi_without_its_own_openblas_is_left_alone(no_user_setting, monkeypatch):
    monkeypatch.setattr(blas, "LIBRARY_PATTERN", "no-such-library*")
    assert _unlimited() is None


def test_building_a_solver_limits_the_threads_first(monkeypatch):
    calls = []
    monkeypatch.setattr(solvercache, "limit_solver_threads", lambda: calls.append(True))
    x, p = ca.MX.sym("x"), ca.MX.sym("p")
    nlp = {"x": x, "p": p, "f": (x - p) ** 2, "g": x}
    solvercache.clear_memory()
    solver = solvercache.solver("blas-test", nlp, "ipopt",
                                {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes"}},
                                evaluation="graph")
    solvercache.clear_memory()
    assert calls == [True]
    assert float(solver(x0=0.0, p=0.5, lbg=-1.0, ubg=1.0)["x"]) == pytest.approx(0.5)
