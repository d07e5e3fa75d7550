"""The whole jump: push-off, flight and landing optimized together; the heuristic's true flight."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO
from jumpopt import forking
from jumpopt.cli import main
from jumpopt.errors import ProblemError
from jumpopt.heuristic import plan_heuristic
from jumpopt.ocp.stages import StageInterpolant
from jumpopt.optimizer import CollocationPlanner
from jumpopt.plane import normal_tangential
from jumpopt.problem import with_overrides
from jumpopt.reproduce import case_problem
from jumpopt.result import PlanResult
from jumpopt.robot import leg_model

FLIGHT = ["pushoff", "flight"]
WHOLE = ["pushoff", "flight", "landing"]


@pytest.fixture(scope="module")
def planner():
    return CollocationPlanner()


def jump(case: int, phases, **overrides):
    return with_overrides(case_problem(case, "exact"),
                          {"method": "collocation", "phases": phases, **overrides})


@pytest.fixture(scope="module", params=[1, 5], ids=["tilt+pi/18", "tilt-pi/18"])
def whole_jump(request, planner):
    return planner.solve(jump(request.param, WHOLE))


def test_the_optimized_jump_lands_flat_with_the_cog_over_the_foot(whole_jump):
    assert whole_jump.success, whole_jump.message
    touchdown = whole_jump.phases["flight"]["touchdown"]
    assert abs(touchdown["attitude_error"]) < math.radians(1.0)
    assert touchdown["cog_inside"] and touchdown["cog_margin"] >= 0.01 - 1e-9
    assert abs(touchdown["toe_height"]) < 1e-9 and abs(touchdown["heel_height"]) < 1e-9
    impulse = touchdown["impact_impulse"]
    assert impulse["normal"] > 0 and abs(impulse["tangential"]) <= 0.7 * impulse["normal"] + 1e-9


def test_the_foot_is_placed_not_skidded(whole_jump):
    """With a landing, the sole arrives without speed along the plane (the plastic impact would
    otherwise stop a sliding foot at once, which a compliant sole cannot)."""
    flight = StageInterpolant.from_data(whole_jump.details["stages"]["flight"])
    _, dQ, _, _ = flight(np.array([flight.duration]))
    normal, sliding = normal_tangential(dQ[0, 0], dQ[0, 1], whole_jump.problem.tilt)
    assert abs(sliding) < 1e-7 and normal < -0.1          # arriving, straight onto the plane


def test_the_flight_is_ballistic_and_conserves_momentum(whole_jump):
    """To the collocation's accuracy: the CoM on the parabola and L constant."""
    tr = whole_jump.trajectory.select("flight")
    t = tr.t - tr.t[0]
    start, velocity = tr.com[0], tr.com_velocity[0]
    g = leg_model(whole_jump.problem.robot).gravity
    assert np.abs(tr.com[:, 0] - (start[0] + velocity[0] * t - 0.5 * g * t**2)).max() < 1e-4
    assert np.abs(tr.com[:, 1] - (start[1] + velocity[1] * t)).max() < 1e-4
    assert np.abs(tr.momentum - whole_jump.metrics.momentum_takeoff).max() < 1e-4


def test_the_written_flight_is_the_plan(whole_jump):
    """The written samples are one consistent motion: the flight's energy changes by the joints'
    work computed from the written samples (to 1 % of ½·M·v_to²), and integrating the written
    torques from the written take-off state lands where the written flight lands."""
    model = leg_model(whole_jump.problem.robot)
    flight = whole_jump.trajectory.select("flight")
    Q = np.column_stack([flight.foot, flight.q])
    floating = model.floating
    energy = np.array([sum(float(e) for e in floating.energy(Q[k], dQ)) for k, dQ in
                        enumerate(_flight_rates(model, flight))])
    power = np.sum(flight.tau * flight.qd, axis=1)
    work = np.concatenate([[0.0], np.cumsum((power[1:] + power[:-1]) / 2 * np.diff(flight.t))])
    scale = 0.5 * model.total_mass * whole_jump.problem.takeoff_velocity**2
    assert np.abs(energy - energy[0] - work).max() < 0.01 * scale
    # open loop: RK4 on the free dynamics with the written torques (linear between samples)
    rates = _flight_rates(model, flight)
    state, t = np.concatenate([Q[0], rates[0]]), flight.t - flight.t[0]

    def derivative(time, x):
        tau = np.array([np.interp(time, t, flight.tau[:, j]) for j in range(3)])
        return np.concatenate([x[6:], np.asarray(floating.forward_dynamics(x[:6], x[6:], tau))
                               .ravel()])

    for k in range(len(t) - 1):
        h = t[k + 1] - t[k]
        k1 = derivative(t[k], state)
        k2 = derivative(t[k] + h / 2, state + h / 2 * k1)
        k3 = derivative(t[k] + h / 2, state + h / 2 * k2)
        k4 = derivative(t[k + 1], state + h * k3)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert abs(state[2] - Q[-1, 2]) < math.radians(0.2)          # the sole's attitude
    assert np.abs(state[:2] - Q[-1, :2]).max() < 1e-3             # the toe [m]


def _flight_rates(model, flight) -> np.ndarray:
    """dQ (n, 6) of written flight samples: the foot's rates from the CoM velocity and momentum
    are not written, so they are recovered by differentiating the written foot pose."""
    foot_rates = np.gradient(flight.foot, flight.t, axis=0, edge_order=2)
    return np.column_stack([foot_rates, flight.qd])


def test_the_landing_ends_at_rest_within_the_limits(whole_jump):
    landing = whole_jump.trajectory.select("landing")
    assert np.abs(landing.qd[-1]).max() < 1e-9
    limits = [link.limits.torque for link in whole_jump.problem.robot.links]
    assert np.all(np.abs(landing.tau).max(axis=0) <= np.array(limits) * (1 + 1e-3))
    summary = whole_jump.phases["landing"]
    assert summary["zmp_margin"] > 0 and summary["min_normal_force"] > -1e-6


def test_a_flight_only_jump_lands_at_the_take_off_height(planner):
    result = planner.solve(jump(3, FLIGHT))
    assert result.success
    touchdown = result.phases["flight"]["touchdown"]
    assert touchdown["toe_height"] == pytest.approx(0.0, abs=1e-9)
    assert -1e-9 <= touchdown["heel_height"] <= 0.134 * math.sin(math.radians(0.5)) + 1e-9
    # the body falls back to its take-off height: about twice v_to/g
    assert result.phases["flight"]["duration"] > 1.9 * 0.5 / 9.81


def test_result_files_carry_the_phases(whole_jump, tmp_path):
    folder = whole_jump.write(tmp_path / "jump")
    header = (folder / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[-4:] == ["foot_x", "foot_y", "foot_angle", "phase"]
    back = PlanResult.read(folder)
    assert set(back.trajectory.phase) == {"pushoff", "flight", "landing"}
    assert back.phases == whole_jump.phases
    # the push-off metrics, as before (NaN where the ZMP never leaves the sole)
    np.testing.assert_equal(back.metrics.to_dict(), whole_jump.metrics.to_dict())


def test_the_heuristic_flies_its_take_off_state(tmp_path):
    result = plan_heuristic(with_overrides(case_problem(3), {"phases": FLIGHT}))
    free = result.phases["free_flight"]
    assert set(free) == {"locked", "eq39", "eq39_printed"}
    assert abs(result.phases["flight"]["touchdown"]["attitude_error"]) < math.radians(0.1)
    assert free["locked"]["attitude_error"] > math.radians(3)
    assert result.trajectory.phase[-1] == "flight"


@pytest.mark.parametrize("phases, message", [
    (["flight", "pushoff"], r"phases: phases must come in the order pushoff, flight, landing"),
    (["pushoff", "landing"], r"phases: a landing phase needs a flight phase before it"),
    (["pushoff", "hover"], r"phases: unknown phase\(s\) \['hover'\]"),
])
def test_bad_phases_are_refused(phases, message):
    with pytest.raises(ProblemError, match=message):
        with_overrides(case_problem(3), {"phases": phases})


def test_an_unreachable_landing_plane_is_refused():
    with pytest.raises(ProblemError, match=r"flight\.landing_height: the foot cannot reach a plane"):
        with_overrides(case_problem(3), {"phases": FLIGHT, "flight.landing_height": 2.0})


def test_the_heuristic_has_no_landing_phase(tmp_path, capsys):
    import yaml

    problem = with_overrides(case_problem(3), {"phases": WHOLE})
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(problem.to_data()))
    assert main(["solve", str(path), "--out", str(tmp_path / "r")]) == 2
    assert "phases: the paper's heuristic plans no landing phase" in capsys.readouterr().err


def test_the_whole_jump_is_judged_on_its_interpolants(whole_jump):
    """The verdict reads the flight and the landing densely, from the stage interpolants."""
    from jumpopt.judge import plan_checks, plan_verdict

    _, checked = plan_checks(whole_jump)
    assert "flight on 2001 instants of its interpolant" in checked
    assert "landing on 2001 instants of its interpolant" in checked
    assert plan_verdict(whole_jump).ok


def test_the_committed_whole_jump_needs_no_refinement_round(whole_jump):
    """problems/full_jump/tilt_{plus,minus}10deg.yaml (the same problems): on the flight's graded
    initial mesh every check holds between the knots, so refinement measures once and re-solves
    nothing, and the whole jump takes tens of iterations (measured 17 and 22)."""
    refinement = whole_jump.details["refinement"]
    assert len(refinement["rounds"]) == 1 and refinement["rounds"][0]["ok"]
    assert refinement["knots"] == {"pushoff": 50, "flight": 30, "landing": 40}
    steps = np.diff(whole_jump.details["stages"]["flight"]["t"])
    assert steps[0] == pytest.approx(steps[5] / 4) and steps[-1] == pytest.approx(steps[5] / 4)
    assert refinement["iterations"] <= 30


@pytest.mark.parametrize("knots, widths", [
    (4, [1, 1, 1]), (6, [0.5, 0.5, 1, 0.5, 0.5]),
    (10, [0.25, 0.25, 0.5, 1, 1, 1, 0.5, 0.25, 0.25])])
def test_the_flight_mesh_is_graded_at_lift_off_and_touchdown(knots, widths):
    from jumpopt.ocp.mesh import initial_mesh

    mesh = initial_mesh("flight", knots)
    assert mesh.knots == knots
    np.testing.assert_allclose(mesh.steps / mesh.steps.max(), widths, rtol=1e-12)
    assert initial_mesh("landing", knots).steps == pytest.approx(np.full(knots - 1, 1 / (knots - 1)))


def test_the_whole_jump_guess_meets_lift_off_and_impact(planner):
    """The guess flies the take-off with the joints moving on (the foot leaves at rest) and lands
    with the rates the impact leaves: the lift-off and impact junctions hold at the guess."""
    from jumpopt.heuristic import HeuristicPlan
    from jumpopt.ocp.junctions import crouch_posture
    from jumpopt.ocp.transcription import parameter_vector

    problem = jump(3, WHOLE, **{"collocation.knots": 12, "flight.knots": 10,
                                "landing.knots": 8})
    nlp = planner.nlp(problem)
    guess = planner._guess(problem, nlp, HeuristicPlan.build(problem),
                           crouch_posture(problem, leg_model(problem.robot)), None)
    violations = nlp.violations(guess, parameter_vector(nlp, problem))
    for group in ("pushoff.junction_qd", "pushoff.junction_qdd", "pushoff.junction_tau",
                  "flight.junction_qd", "flight.junction_tau"):
        assert violations[nlp.constraints.blocks[group].indices].max() < 1e-6, group


FORKED_PUSHOFF = """
import json
from jumpopt import forking
with forking.owned_process():
    import numpy as np
    from jumpopt import optimizer
    from jumpopt.problem import with_overrides
    from jumpopt.reproduce import case_problem
    started, here = [], []
    def recorded(function):
        def counted():                 # appends in whichever process computes the value
            here.append(1)
            return function()
        ahead = forking.computed_ahead(counted)
        started.append(ahead.forked)
        return ahead
    optimizer.computed_ahead = recorded
    problem = with_overrides(case_problem(3, "exact"), {
        "method": "collocation", "phases": ["pushoff", "flight", "landing"],
        "collocation.knots": 16, "flight.knots": 10, "landing.knots": 12})
    runs = []
    for owned in (True, False):
        forking._owned = owned
        planner = optimizer.CollocationPlanner()
        result = planner.solve(problem)
        runs.append({"x": result.solution["x"], "success": result.success,
                     "solves": sorted(planner._solves.values())})
        runs[-1]["computed_here"] = len(here)
print(json.dumps({"started": started, "runs": runs}))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux") or forking.usable_cores() < 2,
                    reason="the push-off is solved ahead on a forked copy on Linux, two cores")
def test_a_whole_jump_solved_with_its_push_off_ahead_is_the_serial_one_bit_for_bit():
    """In a command's process the whole jump's push-off guess is solved on a forked copy while
    the whole jump's NLP is built: the plan and the session's solve counts are those of the
    serial solve, to the last bit."""
    done = subprocess.run([sys.executable, "-c", FORKED_PUSHOFF], capture_output=True, text=True,
                          timeout=300, check=True, cwd=REPO)
    run = json.loads(done.stdout.splitlines()[-1])
    assert run["started"] == [True, False]
    forked, serial = run["runs"]
    # the copy's value was used (push-off and flight guess pickled back), not computed again here
    assert forked.pop("computed_here") == 0 and serial.pop("computed_here") == 1
    assert forked["success"] and forked == serial
