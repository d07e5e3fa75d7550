"""The solver cache: a loaded solver is the built one, corrupt or foreign entries are rebuilt,
processes filling one entry at once leave one good entry, cold and warm solvers share functions."""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import shutil
import time

import casadi as ca
import pytest

from jumpopt import optimizer, solvercache
from jumpopt.jit import CACHE_VARIABLE
from jumpopt.optimizer import CollocationPlanner
from jumpopt.problem import with_overrides
from jumpopt.reproduce import case_problem

IPOPT = {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes"}}


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    """An empty cache folder of this test, with nothing kept in memory."""
    monkeypatch.setenv(CACHE_VARIABLE, str(tmp_path))
    solvercache.clear_memory()
    yield tmp_path
    solvercache.clear_memory()


@pytest.fixture()
def builds(monkeypatch):
    """The number of derivative builds (the real build, counted)."""
    count = []
    real = solvercache.build_functions

    def counted(nlp, options):
        count.append(1)
        return real(nlp, options)

    monkeypatch.setattr(solvercache, "build_functions", counted)
    return count


@pytest.fixture()
def expanded(monkeypatch):
    """Planner sessions evaluate the expanded SX from their first solve (the cached kind)."""
    monkeypatch.setattr(optimizer, "GRAPH_SOLVES", 0)


def tiny_nlp(shift: float = 1.0) -> dict[str, ca.MX]:
    """Rosenbrock's function on a disc of radius² p (optimum f ≈ 0.0457 for p = 1, shift = 1)."""
    x, p = ca.MX.sym("x", 2), ca.MX.sym("p")
    f = (shift - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2
    return {"x": x, "p": p, "f": f, "g": x[0] ** 2 + x[1] ** 2 - p}


def solve_tiny(solver: ca.Function) -> tuple[float, int]:
    raw = solver(x0=[0.0, 0.0], p=1.0, lbg=-ca.inf, ubg=0.0)
    return float(raw["f"]), int(solver.stats()["iter_count"])


def problem(knots: int = 20):
    """A small push-off on one mesh (refinement would add a second structure)."""
    return with_overrides(case_problem(3, "exact"),
                          {"method": "collocation", "collocation.knots": knots,
                           "collocation.refine": False})


def entry(folder):
    """(header path, header) of the one entry in ``folder``."""
    headers = list(folder.glob("*.json"))
    assert len(headers) == 1
    return headers[0], json.loads(headers[0].read_text())


def test_a_loaded_solver_reaches_the_built_optimum_in_as_many_iterations(cache, builds, expanded):
    built = CollocationPlanner().solve(problem())
    assert len(builds) == 1 and entry(cache)
    solvercache.clear_memory()
    loaded = CollocationPlanner().solve(problem())
    assert len(builds) == 1                              # loaded from disk, not built
    assert loaded.success and built.success
    assert loaded.solver["objective"] == pytest.approx(built.solver["objective"], rel=1e-6)
    assert loaded.solver["iterations"] == built.solver["iterations"]


def test_cold_and_warm_solvers_share_one_set_of_derivatives(cache, builds, expanded):
    planner = CollocationPlanner()
    cold = planner.solve(problem())
    warm = planner.solve(with_overrides(problem(), {"tilt": "1 deg"}), warm_start=cold)
    assert warm.success and warm.solver["warm_start"]
    assert len(builds) == 1
    functions = {hash(planner._solver(problem(), planner.nlp(problem()), start)[0]
                      .get_function("nlp_hess_l"))
                 for start in (False, True)}
    assert len(functions) == 1


def _truncate(header, data):
    payload = header.parent / data["payload"]
    payload.write_bytes(payload.read_bytes()[: data["length"] // 2])


def _other_casadi(header, data):
    header.write_text(json.dumps({**data, "casadi": "0.0.1"}))


def _other_key(header, data):
    header.write_text(json.dumps({**data, "key": "0" * 32}))


def _not_json(header, data):
    header.write_text("{not json")


@pytest.mark.parametrize("damage", [_truncate, _other_casadi, _other_key, _not_json])
def test_a_corrupt_entry_is_rebuilt(cache, builds, expanded, damage):
    reference = CollocationPlanner().solve(problem())
    header, data = entry(cache)
    damage(header, data)
    solvercache.clear_memory()
    again = CollocationPlanner().solve(problem())
    assert len(builds) == 2
    assert again.solver["objective"] == pytest.approx(reference.solver["objective"], rel=1e-9)
    header, rebuilt = entry(cache)
    assert solvercache._entry_payload(cache, rebuilt["key"], ".casadi") is not None


def test_the_robot_model_is_loaded_as_built_and_rebuilt_when_its_entry_is_damaged(
        cache, monkeypatch):
    from jumpopt import robot

    count = []
    real = robot._fixed_base_functions
    monkeypatch.setattr(robot, "_fixed_base_functions",
                        lambda spec: count.append(1) or real(spec))
    spec = problem().robot
    point = ([0.3, -1.1, 0.9], [1.0, -2.0, 0.5], [3.0, 1.0, -4.0], 0.2)
    built = robot.LegModel(spec).evaluate(*point)
    loaded = robot.LegModel(spec).evaluate(*point)
    assert len(count) == 1                               # the second one was loaded
    assert all((built[name] == loaded[name]).all() for name in built)
    header, data = entry(cache / "functions")
    _truncate(header, data)
    rebuilt = robot.LegModel(spec).evaluate(*point)
    assert len(count) == 2
    assert all((built[name] == rebuilt[name]).all() for name in built)


def test_an_entry_of_another_nlp_under_the_same_key_is_rebuilt(cache, builds):
    f_one, _ = solve_tiny(solvercache.solver("tiny", tiny_nlp(1.0), "ipopt", IPOPT))
    solvercache.clear_memory()
    f_two, _ = solve_tiny(solvercache.solver("tiny", tiny_nlp(0.5), "ipopt", IPOPT))
    fresh, _ = solve_tiny(ca.nlpsol("fresh", "ipopt", tiny_nlp(0.5), IPOPT))
    assert len(builds) == 2
    assert f_two == pytest.approx(fresh, rel=1e-9) and f_two != pytest.approx(f_one, rel=1e-3)


def test_fatrop_solvers_are_stored_whole_and_loaded(cache, expanded):
    settings = {"collocation.solver": "fatrop"}
    built = CollocationPlanner().solve(with_overrides(problem(), settings))
    solvercache.clear_memory()
    loaded = CollocationPlanner().solve(with_overrides(problem(), settings))
    assert built.success and loaded.success
    assert loaded.solver["objective"] == pytest.approx(built.solver["objective"], rel=1e-6)
    assert loaded.solver["iterations"] == built.solver["iterations"]


def _fill(folder: str) -> None:
    """Child process: build and store the tiny NLP's entry."""
    import os

    os.environ[CACHE_VARIABLE] = folder
    solvercache.solver("tiny", tiny_nlp(), "ipopt", IPOPT)


def test_two_processes_filling_one_entry_leave_one_good_entry(cache):
    context = multiprocessing.get_context("spawn")
    workers = [context.Process(target=_fill, args=(str(cache),)) for _ in range(2)]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join(120)
        assert worker.exitcode == 0
    header, data = entry(cache)
    assert {path.name for path in cache.iterdir()} == {header.name, data["payload"]}
    assert solvercache._entry_payload(cache, data["key"], ".casadi") is not None
    objective, iterations = solve_tiny(solvercache.solver("tiny", tiny_nlp(), "ipopt", IPOPT))
    reference = solve_tiny(ca.nlpsol("fresh", "ipopt", tiny_nlp(), IPOPT))
    assert objective == pytest.approx(reference[0], rel=1e-9) and iterations == reference[1]


@pytest.mark.skipif(not any(shutil.which(name) for name in ("gcc", "cc", "clang")),
                    reason="no C compiler")
def test_a_compiled_entry_is_loaded_without_generating_code(cache, monkeypatch):
    compiles = []
    real = solvercache.compile_library

    def counted(template, scratch):
        compiles.append(1)
        return real(template, scratch)

    monkeypatch.setattr(solvercache, "compile_library", counted)
    first = solve_tiny(solvercache.solver("tiny", tiny_nlp(), "ipopt", IPOPT,
                                                  evaluation="compiled"))
    solvercache.clear_memory()
    second = solve_tiny(solvercache.solver("tiny", tiny_nlp(), "ipopt", IPOPT,
                                                  evaluation="compiled"))
    assert len(compiles) == 1
    assert second[0] == pytest.approx(first[0], rel=1e-9) and second[1] == first[1]
    header, data = entry(cache)
    (cache / data["payload"]).write_bytes(b"not a library")      # and a header that matches it
    header.write_text(json.dumps({**data, "length": 13,
                                  "sha256": hashlib.sha256(b"not a library").hexdigest()}))
    third = solve_tiny(solvercache.solver("tiny", tiny_nlp(), "ipopt", IPOPT,
                                                  evaluation="compiled"))
    assert len(compiles) == 2 and third[0] == pytest.approx(first[0], rel=1e-9)


def test_the_least_recently_used_entries_and_stale_orphans_are_removed(cache, monkeypatch):
    monkeypatch.setattr(solvercache, "MAX_ENTRIES", 2)
    orphan = cache / "0123-4567.casadi"
    orphan.write_bytes(b"left by a process that stopped")
    os.utime(orphan, (time.time() - 7200, time.time() - 7200))
    for name in ("a", "b"):
        solvercache.solver(name, tiny_nlp(), "ipopt", IPOPT)
    solvercache.clear_memory()
    solvercache.solver("a", tiny_nlp(), "ipopt", IPOPT)          # loaded: now the newest use
    solvercache.solver("c", tiny_nlp(), "ipopt", IPOPT)
    keys = {solvercache.entry_key(name, "ipopt", False): name for name in "abc"}
    kept = {keys[path.stem] for path in cache.glob("*.json")}
    assert kept == {"a", "c"}
    assert len(list(cache.glob("*.casadi"))) == 2 and not orphan.exists()


@pytest.mark.parametrize("evaluation", ["expanded", "compiled"])
def test_an_unwritable_cache_folder_warns_and_solves(tmp_path, monkeypatch, evaluation):
    blocked = tmp_path / "a_file"
    blocked.write_text("not a folder")
    monkeypatch.setenv(CACHE_VARIABLE, str(blocked))
    solvercache.clear_memory()
    with pytest.warns(UserWarning, match=r"solver cache .*a_file is not writable"):
        objective, _ = solve_tiny(solvercache.solver("tiny", tiny_nlp(), "ipopt", IPOPT,
                                                     evaluation=evaluation))
    assert objective == pytest.approx(solve_tiny(ca.nlpsol("f", "ipopt", tiny_nlp(), IPOPT))[0],
                                      rel=1e-9)
    solvercache.clear_memory()


def test_a_session_evaluates_the_graph_first_and_expands_after_graph_solves(
        cache, builds, monkeypatch):
    monkeypatch.setattr(optimizer, "GRAPH_SOLVES", 2)
    planner = CollocationPlanner()
    results = [planner.solve(problem())]
    for degrees in (1, 2):
        tilted = with_overrides(problem(), {"tilt": f"{degrees} deg"})
        results.append(planner.solve(tilted, warm_start=results[-1]))
    assert [r.solver["evaluation"] for r in results] == ["graph", "graph", "expanded"]
    assert len(builds) == 1 and entry(cache)          # only the expanded one is stored
    expanded = CollocationPlanner()
    monkeypatch.setattr(optimizer, "GRAPH_SOLVES", 0)
    reference = expanded.solve(problem())
    assert reference.solver["evaluation"] == "expanded" and results[0].success
    assert results[0].solver["objective"] == pytest.approx(reference.solver["objective"],
                                                           rel=1e-9)
    assert results[0].solver["iterations"] == reference.solver["iterations"]


def test_a_session_with_an_unknown_fixed_evaluation_is_refused():
    with pytest.raises(ValueError, match="evaluation: 'compiled' is not graph, expanded or None"):
        CollocationPlanner("compiled")


def test_graph_solvers_of_one_structure_share_one_set_of_derivatives(cache, builds):
    planner = CollocationPlanner()
    cold = planner.solve(problem())
    warm = planner.solve(with_overrides(problem(), {"tilt": "1 deg"}), warm_start=cold)
    assert cold.solver["evaluation"] == warm.solver["evaluation"] == "graph"
    assert warm.success and warm.solver["warm_start"] and not builds
    assert not list(cache.glob("*.json"))             # nothing stored
    functions = {hash(planner._solver(problem(), planner.nlp(problem()), start)[0]
                      .get_function("nlp_hess_l"))
                 for start in (False, True)}
    assert len(functions) == 1


def test_an_unknown_evaluation_is_refused():
    with pytest.raises(ValueError, match="evaluation 'sx' is not one of"):
        solvercache.solver("tiny", tiny_nlp(), "ipopt", IPOPT, evaluation="sx")
