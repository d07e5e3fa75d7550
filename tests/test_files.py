"""What jumpopt guarantees about its files: atomic result folders, verified reads, resumable
sweeps that refuse a changed specification and recompute damaged points (docs/files.md)."""

from __future__ import annotations

import collections
import errno
import json
import math
import os
import shutil
import subprocess
import threading
import uuid

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import PROBLEMS, make_problem
from jumpopt.cli import main
from jumpopt.errors import OutputError, ProblemError, ResultError
from jumpopt.fileio import TEMPORARY_PREFIX, json_text, number_texts
from jumpopt.planners import make_planner
from jumpopt.result import SUMMARY_FILE, TRAJECTORY_FILE, PlanResult, text_digest
from jumpopt.sweep import sweep_from_data
from jumpopt.sweep.store import RECORD_FILE, SweepStore

CASE = PROBLEMS / "paper" / "case01.yaml"


@pytest.fixture(scope="module")
def plans():
    """Two heuristic plans of different problems (flat and tilted), small and fast."""
    session = make_planner("heuristic")
    return (session.solve(make_problem(name="flat", evaluation={"samples": 21})),
            session.solve(make_problem(name="tilted", tilt="5 deg",
                                       evaluation={"samples": 31})))


def leftovers(folder):
    return [p.name for p in folder.rglob("*") if p.name.startswith(TEMPORARY_PREFIX)]


# -- atomic result folders ------------------------------------------------------------------------
def test_a_new_result_replaces_the_old_one_whole(tmp_path, plans):
    out = tmp_path / "r"
    plans[0].write(out)
    (out / "solution.json").write_text("{}")            # a stale file of an earlier plan
    (out / "simulation.json").write_text("{}")
    plans[1].write(out)
    assert sorted(p.name for p in out.iterdir()) == [SUMMARY_FILE, TRAJECTORY_FILE]
    assert PlanResult.read(out).problem.name == "tilted" and not leftovers(tmp_path)


def test_a_folder_of_the_users_is_never_replaced(tmp_path, plans):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    with pytest.raises(OutputError, match=r"mine: exists and holds files that are not a jumpopt "
                                          r"result \(e\.g\. 'notes\.txt'\)"):
        plans[0].write(mine)
    assert (mine / "notes.txt").read_text() == "keep" and not leftovers(tmp_path)


def test_a_failed_write_leaves_the_previous_result_and_names_the_file(tmp_path, plans,
                                                                       monkeypatch):
    import jumpopt.result as result_module

    out = tmp_path / "r"
    plans[0].write(out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def full(path, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(result_module, "write_json", full)
    with pytest.raises(OutputError, match=r"r/summary\.json: cannot write: No space left on "
                                          r"device"):
        plans[1].write(out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not leftovers(tmp_path)


def test_two_concurrent_writers_leave_one_complete_result(tmp_path, plans):
    out = tmp_path / "r"
    errors = []

    def writer(plan):
        try:
            for _ in range(15):
                plan.write(out)
        except Exception as exc:   # noqa: BLE001 - any failure of a writer fails the test
            errors.append(exc)

    threads = [threading.Thread(target=writer, args=(plan,)) for plan in plans]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors
    result = PlanResult.read(out)                       # digest and rows verified
    assert result.problem.name in ("flat", "tilted") and not leftovers(tmp_path)


@pytest.fixture
def small_disk(tmp_path):
    """A 128 kB tmpfs (room for one result of case01, not two); skipped where mount fails."""
    mount = tmp_path / "disk"
    mount.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root")
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=128k", "tmpfs", str(mount)],
                          capture_output=True, check=False)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {made.stderr.decode().strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", str(mount)], check=False)


def test_a_full_disk_keeps_the_previous_result_and_names_the_file(small_disk, capsys):
    out = small_disk / "r"
    args = ["solve", str(CASE), "--out", str(out)]
    assert main(args) in (0, 3) and (out / SUMMARY_FILE).is_file()     # 3: case01 violates
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{out}/" in err and "No space left on device" in err, err
    assert TEMPORARY_PREFIX not in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in small_disk.iterdir()) == ["r"]


# -- verified on read ----------------------------------------------------------------------------
def test_a_trajectory_cut_at_a_row_boundary_is_refused(tmp_path, plans, capsys):
    out = plans[0].write(tmp_path / "r")
    lines = (out / TRAJECTORY_FILE).read_text().splitlines(keepends=True)
    (out / TRAJECTORY_FILE).write_text("".join(lines[:-3]))
    with pytest.raises(ResultError, match=r"trajectory\.csv: holds 18 rows, its summary\.json "
                                          r"records 21"):
        PlanResult.read(out)
    assert main(["plot", str(out), "--no-animation"]) == 2
    assert "holds 18 rows" in capsys.readouterr().err


def test_a_changed_trajectory_value_is_refused_by_its_digest(tmp_path, plans):
    out = plans[0].write(tmp_path / "r")
    text = (out / TRAJECTORY_FILE).read_text()
    (out / TRAJECTORY_FILE).write_text(text.replace("0.", "1.", 1))
    with pytest.raises(ResultError, match=r"its SHA-256 digest differs"):
        PlanResult.read(out)


@pytest.mark.parametrize("entry, value, message", [
    ("zmp_margin", "wide", r"zmp_margin: must be a number"),
    ("peak_torque", {"ankle": 1.0}, r"peak_torque: must have the keys ankle, knee and hip"),
    ("success", "yes", r"success: must be bool, got str"),
    ("problem", None, r"problem: must be dict, got NoneType"),
])
def test_summary_entries_of_the_wrong_type_are_refused(tmp_path, plans, entry, value, message):
    out = plans[0].write(tmp_path / "r")
    summary = json.loads((out / SUMMARY_FILE).read_text())
    summary[entry] = value
    (out / SUMMARY_FILE).write_text(json.dumps(summary))
    with pytest.raises(ResultError, match=rf"summary\.json: {message}"):
        PlanResult.read(out)


def test_simulate_refuses_a_damaged_result_and_stamps_a_good_one(tmp_path, plans, capsys):
    pytest.importorskip("mujoco")
    out = plans[0].write(tmp_path / "r")
    code = main(["simulate", str(out), "--timestep", "1e-3"])
    capsys.readouterr()
    assert code in (0, 1)
    simulation = json.loads((out / "simulation.json").read_text())
    assert simulation["plan"]["summary_sha256"] == text_digest((out / SUMMARY_FILE).read_text())
    assert PlanResult.read(out).problem.name == "flat" and not leftovers(tmp_path)
    (out / TRAJECTORY_FILE).write_text((out / TRAJECTORY_FILE).read_text()[:-200])
    assert main(["simulate", str(out), "--timestep", "1e-3"]) == 2
    assert "trajectory.csv" in capsys.readouterr().err


# -- sweeps ---------------------------------------------------------------------------------------
def tiny_sweep(**fields):
    data = {"name": "t", "base": {"robot": "miyadaira2018", "takeoff_velocity": 0.5,
                                  "evaluation": {"samples": 11}},
            "axes": [{"field": "tilt", "values": [0.0, 0.05]}], "variants": ["heuristic"],
            **fields}
    return sweep_from_data(data, "t.yaml")


def test_a_resume_after_a_spec_change_says_what_changed(tmp_path):
    from jumpopt.sweep import run_sweep

    run_sweep(tiny_sweep(), tmp_path / "s", executor="serial", figures=False)
    with pytest.raises(ProblemError, match=r"holds the results of a different sweep \('t'\); "
                                           r"changed: simulate: was false, now true"):
        SweepStore.open(tmp_path / "s", tiny_sweep(simulate=True))
    other = tiny_sweep(variants=[{"name": "heuristic", "overrides": {"adjust_com_y": True}}])
    with pytest.raises(ProblemError, match=r"changed: variants: .*variant 'heuristic' overrides "
                                           r"\{\"adjust_com_y\": true\}"):
        SweepStore.open(tmp_path / "s", other)
    assert len(SweepStore.open(tmp_path / "s", tiny_sweep()).done) == 2


def test_a_resume_recomputes_a_done_point_whose_files_are_damaged(tmp_path):
    from jumpopt.sweep import run_sweep

    run_sweep(tiny_sweep(), tmp_path / "s", executor="serial", figures=False)
    point = tmp_path / "s" / "points" / "heuristic" / "0001"
    trajectory = point / TRAJECTORY_FILE
    rows = trajectory.read_text().splitlines(keepends=True)
    trajectory.write_text("".join(rows[:-2]))              # cut at a row boundary
    assert set(SweepStore.open(tmp_path / "s", tiny_sweep()).done) == {("heuristic", 0)}
    assert not point.exists()                              # removed, so that it runs again
    run_sweep(tiny_sweep(), tmp_path / "s", executor="serial", figures=False)
    assert PlanResult.read(point).trajectory.t.size == 11 and (point / RECORD_FILE).is_file()


def test_leftovers_of_an_interrupted_write_do_not_block_a_folder(tmp_path):
    folder = tmp_path / "s"
    folder.mkdir()
    (folder / f"{TEMPORARY_PREFIX}sweep.json.{uuid.uuid4().hex[:8]}.json").write_text("{")
    (folder / ".sweep.json.abc123.json").write_text("{")   # an older jumpopt's temporary name
    store = SweepStore.open(folder, tiny_sweep())
    assert store.done == {} and sorted(p.name for p in folder.iterdir()) == ["sweep.json"]
    variant = folder / "points" / "heuristic"
    (variant / f"{TEMPORARY_PREFIX}0000.x1").mkdir(parents=True)
    SweepStore.open(folder, tiny_sweep())
    assert list(variant.iterdir()) == []


# -- sweep points: written by threads of the sweep's process, each folder whole ----------------
def test_every_file_of_a_sweep_point_is_on_disk_before_its_folder_appears(tmp_path, monkeypatch):
    import jumpopt.fileio as fileio
    from jumpopt.sweep import run_sweep

    flushed, appeared = set(), []
    fsync, swap_in = os.fsync, fileio._swap_in

    def recording_fsync(fd):
        fsync(fd)
        flushed.add(os.fstat(fd).st_ino)

    def recording_swap_in(temporary, target):
        if target.parent.name == "heuristic":
            appeared.append(sorted(p.name for p in temporary.iterdir()))
            assert {p.stat().st_ino for p in temporary.iterdir()} <= flushed, "not flushed"
        swap_in(temporary, target)

    monkeypatch.setattr(fileio.os, "fsync", recording_fsync)
    monkeypatch.setattr(fileio, "_swap_in", recording_swap_in)
    run_sweep(tiny_sweep(), tmp_path / "s", executor="serial", figures=False)
    assert appeared == [[RECORD_FILE, SUMMARY_FILE, TRAJECTORY_FILE]] * 2
    assert not leftovers(tmp_path)
    mode = os.stat(tmp_path / "s" / "points" / "heuristic" / "0001" / SUMMARY_FILE).st_mode
    assert mode & 0o777 == 0o666 & ~fileio._umask()


def test_a_failed_point_write_stops_the_sweep_naming_the_file_and_leaves_no_part(tmp_path,
                                                                               monkeypatch):
    import jumpopt.sweep.store as store_module
    from jumpopt.sweep import run_sweep

    write_new = store_module.write_new

    def full_at_the_second_point(path, text):
        if path.parent.name.startswith(f"{TEMPORARY_PREFIX}0001.") and path.name == SUMMARY_FILE:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        write_new(path, text)

    monkeypatch.setattr(store_module, "write_new", full_at_the_second_point)
    with pytest.raises(OutputError, match=r"points/heuristic/0001/summary\.json: cannot write: "
                                          r"No space left on device"):
        run_sweep(tiny_sweep(), tmp_path / "s", executor="serial", figures=False)
    points = tmp_path / "s" / "points" / "heuristic"
    assert sorted(p.name for p in points.iterdir()) == ["0000"] and not leftovers(tmp_path)
    monkeypatch.undo()
    assert set(SweepStore.open(tmp_path / "s", tiny_sweep()).done) == {("heuristic", 0)}


def _reference_json(data) -> str:
    """Python's own encoder on the values as :func:`jumpopt.fileio._jsonable` makes them."""
    from jumpopt.fileio import _jsonable

    return json.dumps(_jsonable(data), indent=2, allow_nan=False) + "\n"


_SCALARS = (st.none() | st.booleans() | st.integers(-10**20, 10**20) | st.floats()
            | st.text(max_size=8) | st.floats().map(np.float64) | st.integers(-99, 99).map(np.int64)
            | st.booleans().map(np.bool_))
_VALUES = st.recursive(_SCALARS, lambda inner: (
    st.lists(inner, max_size=5) | st.lists(inner, max_size=5).map(tuple)
    | st.lists(st.floats(), max_size=6) | st.lists(st.integers(-5, 5), max_size=4)
    | st.dictionaries(st.text(max_size=5) | st.integers(-3, 3), inner, max_size=4)), max_leaves=30)


@settings(max_examples=60, deadline=None)
@given(_VALUES)
def test_json_text_is_pythons_indented_json_character_for_character(data):
    assert json_text(data) == _reference_json(data)


def test_number_texts_are_repr_on_doubles_of_every_exponent():
    """orjson writes most of the digits: 100,000 random bit patterns (every exponent, subnormals,
    NaN payloads), the edges of its range and zero's sign give repr's text, as a list and as an
    array; ints beyond 64 bits, which orjson refuses, too."""
    rng = np.random.default_rng(7)
    bits = rng.integers(0, 2**63, size=100_000, dtype=np.uint64) * np.uint64(2) \
        + rng.integers(0, 2, size=100_000, dtype=np.uint64)
    edges = [0.0, -0.0, 1e-4, -1e-4, np.nextafter(1e-4, 0), 1e16, np.nextafter(1e16, 0), -1e16,
             5e-324, 1.7976931348623157e308, math.inf, -math.inf, math.nan, 1.0, 100.0, 0.1]
    values = np.concatenate([bits.view(np.float64), edges,
                             rng.normal(size=20_000) * 10.0 ** rng.uniform(-8, 20, 20_000)])
    expected = [repr(float(v)) for v in values]
    assert number_texts(values) == expected
    assert number_texts(values.tolist()) == expected
    assert number_texts([3, -2**70, 10**17, 0.5]) == ["3", repr(-2**70), repr(10**17), "0.5"]
    assert number_texts([]) == [] and number_texts(np.zeros(0)) == []


def test_number_texts_fall_back_to_repr_when_orjson_formats_otherwise(monkeypatch):
    """An orjson that writes the probe numbers otherwise than repr formats nothing."""
    from jumpopt import fileio

    monkeypatch.setattr(fileio.orjson, "dumps", lambda *args, **kwargs: b"[1,2]")
    fileio._orjson_agrees.cache_clear()
    try:
        values = np.linspace(0.1, 1.0, 30)
        assert number_texts(values) == [repr(float(v)) for v in values]
        assert json_text({"x": values.tolist()}) == _reference_json({"x": values.tolist()})
    finally:
        fileio._orjson_agrees.cache_clear()


def test_json_text_leaves_what_json_refuses_to_pythons_encoder():
    with pytest.raises(TypeError, match="not JSON serializable"):
        json_text({"a": [1.0, {"b": object()}]})
    assert json_text({"a": collections.OrderedDict(x=[1.5, math.nan])}) == \
        _reference_json({"a": {"x": [1.5, None]}})
