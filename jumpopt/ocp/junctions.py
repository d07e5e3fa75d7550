"""Junctions: the conditions at a stage's ends and the transitions that join two stages.

* :class:`Start` (first knot of the push-off): at rest in the start posture (bounds), holding it:
  τ_0 = G(q_0);
* :class:`TakeOff` (last knot of the push-off): zero ground force and moment, the CoM velocity
  (v_to, v_y), the angular momentum about the CoM equal to its target;
* :class:`LiftOff` (push-off → flight): the chain leaves the plane with the foot flat at the origin
  and at rest; joint angles, rates, accelerations and torques continue (with zero ground wrench
  the fixed-base and the free dynamics agree at that instant); the flight carries the take-off
  CoM height;
* :class:`Touchdown` (last knot of the flight): the toe on the landing plane, the sole flat and
  arriving without speed along the plane (with a landing: placed, not skidded) or within
  ``attitude_tolerance`` of flat, heel up; the CoM back down to at least its take-off height; the
  CoG's projection inside the landed foot by ``cog_margin``;
* :class:`Impact` (flight → landing): a plastic, flat touchdown: the foot stops, the joints'
  generalized momentum is continuous; the impulse is compressive, inside the friction cone, with
  its centre of pressure on the sole by the ZMP margin;
* :class:`Rest` (last knot of the landing): at rest in the crouch (bounds), holding it.

A junction between stages A and B owns the transition from A's last knot to B's first, with
*junction controls* (B's duration, B's first acceleration where it is free) placed at A's last
knot, so the NLP keeps its stage-wise structure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ProblemError
from ..heuristic import ankle_angle_for_com_y
from ..plane import height, normal_tangential, sole_angle
from ..problem import JumpProblem
from ..robot import JOINTS, LegModel
from .stages import Block, FlightStage, Stage, StanceStage, impact, takeoff_height


@dataclass
class Junction:
    """Base: a condition at ``before``'s last knot and/or a transition into ``after``."""

    before: Stage | None = None
    after: Stage | None = None

    @property
    def label(self) -> str:
        """The junction's name: its junction controls are blocks ``<before>.<label>_<block>``."""
        return type(self).__name__.lower()

    def control_blocks(self) -> list[Block]:
        """Junction controls, one column at ``before``'s last knot."""
        return []

    def build(self, v: dict, raw: dict, par: dict) -> None:
        """Register the junction's constraints (``v``, ``raw``: per-stage symbolic blocks)."""

    def transitions(self, following: dict, v_after: dict, raw_after: dict) -> None:
        """Register ``after``'s first state = ``following`` (physical units) as transitions."""
        stage = self.before
        for name, value in following.items():
            scale = self.after.scales[name]
            stage.add(f"junction_{name}", raw_after[name][:, 0] - value / scale, 0.0, 0.0,
                      stage.last, 1.0, transition=True)


@dataclass
class Start(Junction):
    def build(self, v, raw, par) -> None:
        stage, values = self.after, v[self.after.name]
        residual = values["tau"][:, 0] - stage.model.gravity_torque(values["q"][:, 0], par["tilt"])
        stage.add("start_equilibrium", residual, 0.0, 0.0, stage.offset, 1.0)


@dataclass
class TakeOff(Junction):
    def build(self, v, raw, par) -> None:
        stage, values = self.before, v[self.before.name]
        model, phi = stage.model, par["tilt"]
        q, qd, qdd = (values[name][:, -1] for name in ("q", "qd", "qdd"))
        force, moment = model.ground_wrench(q, qd, qdd, phi)
        weight = model.total_mass * model.gravity
        velocity = model.com_velocity(q, qd, phi) - ca.vertcat(par["takeoff_velocity"],
                                                               par["takeoff_velocity_y"])
        for name, expr, scale in (
                ("takeoff_force", force, weight), ("takeoff_moment", moment,
                                                   weight * model.foot_length),
                ("takeoff_velocity", velocity, 1.0),
                ("takeoff_momentum", model.momentum(q, qd, phi) - par["takeoff_momentum"], 0.01)):
            stage.add(name, expr, 0.0, 0.0, stage.last, scale)


@dataclass
class LiftOff(Junction):
    def control_blocks(self) -> list[Block]:
        return [Block("next_duration", 1, self.after.scales["duration"])]

    def build(self, v, raw, par) -> None:
        stage, values = self.before, v[self.before.name]
        phi = par["tilt"]
        q, qd, qdd, tau = (values[name][:, -1] for name in ("q", "qd", "qdd", "tau"))
        zeros = ca.MX.zeros(3)
        following = {
            "q": ca.vertcat(0, 0, sole_angle(phi), q), "qd": ca.vertcat(zeros, qd),
            "qdd": ca.vertcat(zeros, qdd), "tau": tau,
            "duration": values["liftoff_next_duration"],
            "takeoff_height": takeoff_height(stage.model, q, phi),
        }
        if stage.peak:
            following["peak"] = values["peak"][:, -1]
        self.transitions(following, v[self.after.name], raw[self.after.name])


@dataclass
class Touchdown(Junction):
    """Conditions at the flight's last knot; ``flat``: a landing follows (exactly flat)."""

    flat: bool = False

    def build(self, v, raw, par) -> None:
        stage: FlightStage = self.before
        values = v[stage.name]
        floating, phi = stage.model.floating, par["tilt"]
        Q = values["q"][:, -1]
        heights = floating.plane_heights(Q, phi) - par["landing_height"]
        at = stage.last
        stage.add("touchdown_toe", heights[0], 0.0, 0.0, at, 0.01)
        if self.flat:
            stage.add("touchdown_heel", heights[1], 0.0, 0.0, at, 0.01)
            # placed, not skidded: the sole arrives without speed along the plane. The plastic
            # impact would stop a skidding sole at once; a compliant sole slides while its
            # friction builds up (in MuJoCo about 7 ms × the arrival speed)
            _, sliding = normal_tangential(values["qd"][0, -1], values["qd"][1, -1], phi)
            stage.add("touchdown_slide", sliding, 0.0, 0.0, at, 0.1)
        else:
            stage.add("touchdown_heel", heights[1], 0.0, math.inf, at, 0.01)
            stage.add("touchdown_heel_lift", heights[1] - par["heel_lift"], -math.inf, 0.0, at,
                      0.01)
        # the body comes back down at least to its take-off height above the plane (the paper's
        # flight, eqs. 30–34): without it the cheapest "flight" reaches the toe straight back down
        com = floating.com(Q)
        above = height(com[0], com[1], phi) - par["landing_height"]
        stage.add("touchdown_com_height", above - values["takeoff_height"][:, -1], -math.inf, 0.0,
                  at, 0.01)
        sole = floating.sole(Q)
        margin = par["cog_margin"]
        stage.add("touchdown_cog_heel", com[1] - sole[1, 1] - margin, 0.0, math.inf, at, 0.01)
        stage.add("touchdown_cog_toe", sole[1, 0] - margin - com[1], 0.0, math.inf, at, 0.01)


@dataclass
class Impact(Junction):
    def control_blocks(self) -> list[Block]:
        scales = self.after.scales
        return [Block("next_qdd", 3, scales["qdd"]), Block("next_duration", 1, scales["duration"])]

    def build(self, v, raw, par) -> None:
        stage: FlightStage = self.before
        values = v[stage.name]
        phi = par["tilt"]
        Q, dQ = values["q"][:, -1], values["qd"][:, -1]
        joints, impulse = impact(stage.model, Q, dQ, phi)
        normal, tangential, moment = impulse[0], impulse[1], impulse[2]
        mu, margin = par["friction"], par["zmp_margin"]
        foot = stage.model.foot_length
        toe_offset, heel_offset = margin / ca.cos(phi), foot - margin / ca.cos(phi)
        at = stage.last
        for name, expr, low, high, scale in (
                ("impact_normal", normal, 0.0, math.inf, 0.1),
                ("impact_friction_up", tangential - mu * normal, -math.inf, 0.0, 0.1),
                ("impact_friction_down", -tangential - mu * normal, -math.inf, 0.0, 0.1),
                ("impact_cop_toe", moment - toe_offset * normal, 0.0, math.inf, 0.1 * foot),
                ("impact_cop_heel", heel_offset * normal - moment, 0.0, math.inf, 0.1 * foot)):
            stage.add(name, expr, low, high, at, scale)
        following = {"q": Q[3:], "qd": joints, "qdd": values["impact_next_qdd"],
                     "tau": values["tau"][:, -1], "duration": values["impact_next_duration"]}
        if stage.peak:
            following["peak"] = values["peak"][:, -1]
        self.transitions(following, v[self.after.name], raw[self.after.name])


@dataclass
class Rest(Junction):
    def build(self, v, raw, par) -> None:
        stage: StanceStage = self.before
        values = v[stage.name]
        residual = values["tau"][:, -1] - stage.model.gravity_torque(values["q"][:, -1],
                                                                     par["tilt"])
        stage.add("rest", residual, 0.0, 0.0, stage.last, 1.0)


def crouch_posture(problem: JumpProblem, model: LegModel) -> np.ndarray:
    """The landing's final crouch (θ3, θ4 = −θ5, θ5), checked against the joint limits and the ZMP
    margin; :class:`ProblemError` names the field when it cannot be held."""
    landing = problem.landing
    try:
        ankle = ankle_angle_for_com_y(model, problem.tilt, landing.hip_angle, landing.com_y)
    except ProblemError as exc:
        raise ProblemError(f"landing.com_y: {exc}") from None
    posture = np.array([ankle, -landing.hip_angle, landing.hip_angle])
    for k, (link, joint) in enumerate(zip(problem.robot.links, JOINTS, strict=True)):
        low, high = link.limits.position
        if not low <= posture[k] <= high:
            raise ProblemError(f"landing.hip_angle: the crouch puts the {joint} at "
                               f"{posture[k]:.6g} rad, outside its limits [{low:.6g}, {high:.6g}]")
    heel, _ = model.support_interval(problem.tilt)
    margin = problem.collocation.zmp_margin
    if not heel + margin <= landing.com_y <= -margin:
        raise ProblemError(f"landing.com_y: {landing.com_y} m is not {margin} m inside the sole "
                           f"[{heel:.6g}, 0] m")
    return posture


#: The junctions between consecutive phases, and at the ends of the jump.
BETWEEN = {("pushoff", "flight"): LiftOff, ("flight", "landing"): Impact}


def junctions_of(stages: list[Stage]) -> list[Junction]:
    """Every junction of a chain of stages named pushoff[, flight[, landing]]."""
    names = [stage.name for stage in stages]
    found: list[Junction] = [Start(after=stages[0]), TakeOff(before=stages[0])]
    for before, after in zip(stages, stages[1:], strict=False):
        found.append(BETWEEN[(before.name, after.name)](before=before, after=after))
    if "flight" in names:
        flight = stages[names.index("flight")]
        found.append(Touchdown(before=flight, flat="landing" in names))
    if "landing" in names:
        found.append(Rest(before=stages[names.index("landing")]))
    return found
