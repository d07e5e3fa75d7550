"""A whole jump played through its landing in MuJoCo, then held: the landing's checks."""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest

from conftest import REPO
from jumpopt.cli import main
from jumpopt.errors import ProblemError
from jumpopt.sim import PlanReference, SimulationSettings, read_plan, simulate_result
from jumpopt.sim.evaluate import build_report
from jumpopt.sim.run import run_simulation

#: The committed optimized whole jump on the flat plane (push-off, flight, landing).
WHOLE_JUMP = REPO / "results" / "full_jump" / "flat" / "plans" / "optimized"
#: A coarser step than the default keeps these tests quick (docs/simulation.md: converged).
SETTINGS = SimulationSettings(timestep=2e-4)
LANDING_CHECKS = ("landing_slip", "no_liftoff", "final_posture", "final_rest")


@pytest.fixture(scope="module")
def plan():
    return read_plan(WHOLE_JUMP)


@pytest.fixture(scope="module")
def raw(plan):
    return run_simulation(plan, SETTINGS)


@pytest.fixture(scope="module")
def report(plan, raw):
    return build_report(plan, raw, SETTINGS)


def test_the_landing_is_played_then_the_crouch_is_held(plan, raw, report):
    end = float(plan.trajectory.t[-1])
    assert raw.stopped_by == "end_of_hold" and raw.landing
    assert raw.t[-1] == pytest.approx(end + SETTINGS.hold_time, abs=SETTINGS.timestep)
    assert [c.name for c in report.checks][-4:] == list(LANDING_CHECKS)
    m = report.measures
    assert m.landing_played and np.array_equal(m.crouch.to_array(), plan.trajectory.q[-1])
    assert abs(m.touchdown_time - m.touchdown_time_plan) < 5e-3
    assert report.check("final_posture").passed and report.check("final_rest").passed
    assert report.check("no_liftoff").passed
    # the foot is placed (no speed along the plane at touchdown): the sole does not slide
    assert report.check("landing_slip").passed and m.landing_slip_max < 5e-4
    after = raw.t > end                          # the hold: PD on the crouch plus its final torque
    assert np.allclose(raw.values["q_ref"][after], plan.trajectory.q[-1])


def test_after_the_impact_the_reference_is_the_landings(plan):
    trajectory = plan.trajectory
    touchdown = float(trajectory.select("flight").t[-1])
    first = trajectory.select("landing")
    reference = PlanReference.build(plan, np.array([touchdown - 1e-9, touchdown]))
    assert np.allclose(reference.qd[1], first.qd[0], atol=1e-12)          # after the impact
    assert not np.allclose(reference.qd[0], first.qd[0], atol=1e-3)       # before: the flight's
    assert np.array_equal(reference.tau[1], first.tau[0])


def _injected(raw, name, rows, change):
    """``raw`` with ``change`` applied to ``values[name][rows]`` (a fault put into a real run)."""
    values = dict(raw.values)
    values[name] = values[name].copy()
    values[name][rows] = change(values[name][rows])
    return replace(raw, values=values)


def test_a_foot_leaving_the_plane_after_touchdown_fails_no_liftoff(plan, raw, report):
    k_td = int(np.searchsorted(raw.t, report.measures.touchdown_time))
    rows = slice(k_td + 2000, k_td + 2100)                   # 20 ms in the air, 2 mm up
    lifted = _injected(_injected(raw, "contact_count", rows, lambda v: 0 * v),
                       "root", rows, lambda v: v + np.array([0.0, 2e-3, 0.0]))
    check = build_report(plan, lifted, SETTINGS).check("no_liftoff")
    assert not check.passed and check.value == pytest.approx(2e-3, abs=5e-4)


def test_a_crouch_missed_by_a_tenth_of_a_radian_fails_final_posture(plan, raw):
    missed = _injected(raw, "q", slice(-1, None), lambda v: v + np.array([0.0, 0.1, 0.0]))
    check = build_report(plan, missed, SETTINGS).check("final_posture")
    assert not check.passed and check.value == pytest.approx(0.1, abs=0.01)


def test_a_plan_landing_on_another_plane_is_refused(plan):
    problem = plan.problem
    stepped = problem.model_copy(update={"flight": problem.flight.model_copy(
        update={"landing_height": 0.05})})
    with pytest.raises(ProblemError, match=r"flight\.landing_height: the plan lands on a plane "
                                           r"0\.05 m .* the simulated ground is one plane"):
        simulate_result(replace(plan, problem=stepped), SETTINGS)


def test_cli_refuses_to_simulate_a_plan_landing_on_another_plane(tmp_path, capsys, plan):
    problem = plan.problem
    stepped = problem.model_copy(update={"flight": problem.flight.model_copy(
        update={"landing_height": -0.02})})
    folder = replace(plan, problem=stepped).write(tmp_path / "stepped")
    code = main(["simulate", str(folder)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert re.search(r"^jumpopt: error: flight\.landing_height: the plan lands on a plane -0\.02 m", err)
