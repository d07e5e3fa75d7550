"""Jump problems: plain, validated data loaded from YAML.

A problem file names the robot (a built-in name or a path relative to the problem file), the
ground's tilt and the jump's targets. Loading embeds the robot's description in the problem, so a
:class:`JumpProblem` is self-contained plain data that can be hashed, saved with a result and sent
to another process. Angles accept radians or strings such as ``"pi/18"`` or ``"10 deg"``.

Example (``problems/paper/case01.yaml``)::

    name: case01
    method: heuristic
    robot: ../robots/miyadaira2018.yaml
    tilt: pi/18
    takeoff_velocity: 0.5
    final_hip_angle: pi/4
    com_y: -0.05
    adjust_com_y: false
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import casadi as ca
import numpy as np
from pydantic import Field, ValidationInfo, field_validator, model_validator

from .angles import parse_angle
from .catalog import is_builtin_name, resolve_problem
from .errors import ProblemError
from .robot import RobotSpec
from .solver_options import check_ipopt_options
from .urdf import load_leg
from .validation import Angle, StrictModel, check_tilt, load_yaml_mapping, validate

#: Paper sampling (docs/model.md): Tables III–IV come from 30 samples with backward differences.
PAPER_SAMPLES = 30
#: Default number of samples of the exact evaluation.
EXACT_SAMPLES = 201
#: Planner names a problem may ask for (the registry is :data:`jumpopt.planners.PLANNERS`).
METHODS = ("heuristic", "collocation")
#: Objective terms of the optimizer, by name (``collocation.objective``).
OBJECTIVE_TERMS = ("torque_squared", "peak_torque", "energy", "time")


class EvaluationSettings(StrictModel):
    """How a plan is sampled for its trajectory table and metrics.

    ``exact``: ``samples`` instants (default 201) with analytic joint rates and accelerations.
    ``paper``: ``samples`` instants (default 30) with backward differences, as the paper's tables.
    """

    mode: Literal["exact", "paper"] = "exact"
    samples: Annotated[int, Field(ge=3, le=100_000)] | None = None

    @property
    def sample_count(self) -> int:
        if self.samples is not None:
            return self.samples
        return PAPER_SAMPLES if self.mode == "paper" else EXACT_SAMPLES


class MetricSettings(StrictModel):
    """Settings of the shared metric code.

    ``zmp_force_threshold``: the ZMP margin and the friction ratio are taken over the samples whose
    normal ground force is at least this fraction of the body weight M·g (the ZMP is singular as the
    force vanishes at take-off).
    """

    zmp_force_threshold: Annotated[float, Field(gt=0, lt=1)] = 0.1


class DurationBounds(StrictModel):
    """Bounds of the optimizer's free push-off duration [s]."""

    min: Annotated[float, Field(gt=0, le=100)] = 0.05
    max: Annotated[float, Field(gt=0, le=100)] = 0.5

    @model_validator(mode="after")
    def _ordered(self) -> DurationBounds:
        if not self.min < self.max:
            raise ValueError(f"min ({self.min} s) must be smaller than max ({self.max} s)")
        return self


class RefineSettings(StrictModel):
    """Adaptive mesh refinement of the optimizer (``collocation.refine``; ``false`` turns it off).

    After each solve every path constraint is measured between the knots
    (``samples_per_interval`` instants inside each interval) and the dynamics residual at the
    quarter points of each interval; intervals where a check fails by more than its tolerance are
    split in half and the NLP re-solved from the previous solution, up to ``max_rounds`` times and
    ``max_knots`` knots per stage. Tolerances: ``distance`` [m] for the ZMP margin and the flight
    clearance; ``relative`` (a fraction) for torque, speed, position and actuator limits and the
    friction ratio; ``residual`` (a fraction of M·g for forces, of each joint's torque limit for
    torques) for the dynamics between the knots.
    """

    enabled: bool = True
    max_rounds: Annotated[int, Field(ge=1, le=20)] = 4
    max_knots: Annotated[int, Field(ge=4, le=2000)] = 400
    samples_per_interval: Annotated[int, Field(ge=1, le=100)] = 8
    distance: Annotated[float, Field(gt=0, le=0.01)] = 5e-4
    relative: Annotated[float, Field(gt=0, le=0.1)] = 1e-3
    residual: Annotated[float, Field(gt=0, le=0.5)] = 0.01

    @model_validator(mode="before")
    @classmethod
    def _switch(cls, value: Any) -> Any:
        return {"enabled": value} if isinstance(value, bool) else value


#: The most tilt scenarios a plan may hold (each adds the push-off's ground constraints once more).
MAX_TILT_SCENARIOS = 9


class TiltSpread(StrictModel):
    """``count`` scenario tilts spread evenly over ``nominal`` ± ``spread`` [rad] (``nominal``:
    the problem's tilt unless given)."""

    nominal: Angle | None = None
    spread: Angle
    count: int


def _tilt_spread(value: dict) -> TiltSpread:
    """The ``{nominal, spread, count}`` form, each key checked with a message naming it."""
    unknown = sorted(set(value) - {"nominal", "spread", "count"})
    if unknown:
        raise ValueError(f"unknown key(s) {unknown}: the spread form is "
                         "{nominal, spread, count} (nominal optional)")
    if "spread" not in value or "count" not in value:
        raise ValueError("the spread form needs spread (rad) and count: {spread: 2 deg, count: 3}")
    count = value["count"]
    if isinstance(count, bool) or not isinstance(count, int):
        raise ValueError(f"count: must be a whole number, got {count!r}")
    if not 2 <= count <= MAX_TILT_SCENARIOS:
        raise ValueError(f"count: must lie in [2, {MAX_TILT_SCENARIOS}] (the tilts spread over "
                         f"nominal ± spread, both ends included), got {count}")
    angles = {}
    for key in ("nominal", "spread"):
        if value.get(key) is not None:
            try:
                angles[key] = check_tilt(parse_angle(value[key]))
            except ValueError as exc:
                raise ValueError(f"{key}: {exc}") from None
    if not angles["spread"] >= 0:
        raise ValueError(f"spread: must be ≥ 0 rad (the half-width of the tilts), got "
                         f"{angles['spread']:.6g}")
    return TiltSpread(nominal=angles.get("nominal"), spread=angles["spread"], count=count)


class CollocationSettings(StrictModel):
    """Settings of the direct-collocation optimizer (``method: collocation``).

    * ``knots`` N; ``scheme`` trapezoidal or Hermite–Simpson; ``dynamics`` inverse (q̈ and τ as
      variables, H·q̈ + C·q̇ + G = τ as constraints) or forward (τ the control, q̈ = H⁻¹(τ − C·q̇ − G));
    * ``objective``: one term name, or a mapping of term names to weights (a weighted sum); terms
      are :data:`OBJECTIVE_TERMS`;
    * ``duration``: bounds of the free push-off time; ``final_hip_angle``: ``fixed`` at the
      problem's value (as the paper) or ``free`` within (0, π/2) and the joint limits;
    * ``zmp_margin`` [m]: the ZMP stays this far inside the sole; ``torque_rate_limit`` [N·m/s]:
      |τ̇| bound; ``takeoff_momentum`` [kg·m²/s]: the angular momentum about the CoM at take-off;
    * ``solver``: ``ipopt`` or ``fatrop``; ``jit``: compile the NLP's functions (cached on disk);
      ``max_iterations``, ``tolerance``, ``ipopt_options`` (numerical IPOPT options only, an
      allowlist: :mod:`jumpopt.solver_options`), ``verbose``;
    * ``refine``: adaptive mesh refinement (:class:`RefineSettings`; ``false``: one solve);
    * ``tilt_scenarios``: tilts [rad] (a list, or the :class:`TiltSpread` form) at which the
      push-off's torques and ground constraints must hold too, with the same joint motion
      (:attr:`JumpProblem.scenario_tilts`; docs/optimizer.md).
    """

    knots: Annotated[int, Field(ge=4, le=2000)] = 50
    scheme: Literal["trapezoidal", "hermite_simpson"] = "trapezoidal"
    dynamics: Literal["inverse", "forward"] = "inverse"
    objective: str | dict[str, Annotated[float, Field(gt=0, le=1e6)]] = "torque_squared"
    duration: DurationBounds = DurationBounds()
    final_hip_angle: Literal["fixed", "free"] = "fixed"
    zmp_margin: Annotated[float, Field(ge=0, le=1)] = 0.01
    torque_rate_limit: Annotated[float, Field(gt=0, le=1e6)] = 30.0
    takeoff_momentum: Annotated[float, Field(ge=-100, le=100)] = 0.0
    solver: Literal["ipopt", "fatrop"] = "ipopt"
    jit: bool = False
    max_iterations: Annotated[int, Field(ge=1, le=100_000)] = 1000
    tolerance: Annotated[float, Field(ge=1e-14, le=1)] = 1e-8
    ipopt_options: dict[str, Any] = {}     # checked by jumpopt.solver_options
    verbose: bool = False
    refine: RefineSettings = RefineSettings()
    tilt_scenarios: list[Angle] | TiltSpread | None = None

    @field_validator("tilt_scenarios", mode="before")
    @classmethod
    def _scenario_form(cls, value: Any) -> Any:
        if value is None:
            return None
        if isinstance(value, dict):
            return _tilt_spread(value)
        if not isinstance(value, list | tuple):
            raise ValueError("must be a list of tilts [rad] or {nominal, spread, count}, got "
                             f"{type(value).__name__}")
        if not value:
            raise ValueError("must list at least one tilt (or leave the key out: no scenarios)")
        if len(value) > MAX_TILT_SCENARIOS:
            raise ValueError(f"at most {MAX_TILT_SCENARIOS} tilts, got {len(value)}")
        tilts = []
        for index, item in enumerate(value):
            try:
                tilts.append(check_tilt(parse_angle(item)))
            except ValueError as exc:
                raise ValueError(f"[{index}]: {exc}") from None
        return tilts

    @field_validator("objective")
    @classmethod
    def _known_terms(cls, value: str | dict[str, float]) -> str | dict[str, float]:
        names = [value] if isinstance(value, str) else list(value)
        unknown = [name for name in names if name not in OBJECTIVE_TERMS]
        if unknown or not names:
            raise ValueError(f"unknown objective term(s) {unknown}; valid terms are "
                             f"{list(OBJECTIVE_TERMS)} (a name, or a mapping of names to weights)")
        return value

    @field_validator("ipopt_options")
    @classmethod
    def _allowed_options(cls, value: dict[str, Any]) -> dict[str, Any]:
        return check_ipopt_options(value)

    @property
    def objective_weights(self) -> dict[str, float]:
        """The objective as a mapping of term names to weights."""
        return {self.objective: 1.0} if isinstance(self.objective, str) else dict(self.objective)


#: The phases a jump may have, in their only possible order.
PHASE_ORDER = ("pushoff", "flight", "landing")
#: How fast the required flight clearance may grow after lift-off: like a·t³ [m/s³] at first
#: (:func:`required_clearance`).
CLEARANCE_LIFT_RATE = 100.0
#: How fast it may fall before touchdown: like v·(T − t) [m/s] at the end.
CLEARANCE_APPROACH_SPEED = 0.3


def required_clearance(clearance, t, duration):
    """The height [m] above the take-off plane that toe and heel need at flight time ``t`` [s]
    (from lift-off) of a flight lasting ``duration`` [s], for ``flight.clearance`` c [m]: the
    smooth minimum of c, a·t³ and v·(duration − t),

        (c⁻⁴ + (a·t³)⁻⁴ + (v·(duration − t))⁻⁴)^(−1/4),

    a = :data:`CLEARANCE_LIFT_RATE`, v = :data:`CLEARANCE_APPROACH_SPEED`. Numbers or arrays (an
    array of ``t``'s shape), or CasADi expressions (the NLP's, whose clearance is a parameter and
    duration a variable).

    The foot leaves the plane at rest: at lift-off the contact force vanishes, the foot's velocity
    and acceleration are zero, and with the torques' rates bounded its height can only grow like
    t³ at first. So the requirement starts as a·t³, with zero height, slope and curvature at
    lift-off (a linear rise would demand a lift-off speed at once, which no clearance makes
    feasible however small); it passes 84 % of c at (c/a)^(1/3) (31 ms for 3 mm). Before
    touchdown the foot arrives with speed, so there it falls like v·(duration − t). It is smooth
    (no corner for a check between samples to miss), never above c, a·t³ or v·(duration − t),
    grows with c, and is stated in time, not as shares of the flight, so that a longer flight does
    not soften it.
    """
    floor = 1e-12                                   # m: a term of 0 requires (about) nothing
    terms = (clearance, CLEARANCE_LIFT_RATE * ca.fmax(t, 0.0) ** 3,
             CLEARANCE_APPROACH_SPEED * ca.fmax(duration - t, 0.0))
    height = sum(ca.fmax(term, floor) ** -4 for term in terms) ** -0.25
    if isinstance(height, (ca.MX, ca.SX)):
        return height
    return np.asarray(height, dtype=float).reshape(np.shape(t))


class FlightSettings(StrictModel):
    """The optimizer's flight phase (``phases: [pushoff, flight, …]``).

    * ``knots``, ``duration`` [s]: collocation knots and bounds of the free flight time;
    * ``attitude_tolerance`` [rad]: at touchdown the toe is on the plane and the sole within this
      angle of it, heel up (with a landing phase the touchdown is exactly flat);
    * ``cog_margin`` [m]: the CoG's projection lies this far inside the landed foot (horizontal);
    * ``clearance`` [m]: toe and heel stay this high above the plane between lift-off and
      touchdown, the requirement rising from 0 like a cubic after lift-off and falling linearly
      before touchdown (:func:`required_clearance`): the foot leaves the plane promptly instead
      of grazing it;
    * ``landing_height`` [m]: the landing plane's offset along its normal from the take-off plane
      (0: the same plane; > 0: a step up).
    """

    knots: Annotated[int, Field(ge=4, le=1000)] = 30
    duration: DurationBounds = DurationBounds(min=0.02, max=0.5)
    attitude_tolerance: Annotated[Angle, Field(ge=0, le=0.5)] = math.radians(0.5)
    cog_margin: Annotated[float, Field(ge=0, le=1)] = 0.01
    clearance: Annotated[float, Field(ge=0, le=1)] = 0.003
    landing_height: Annotated[float, Field(ge=-10, le=10)] = 0.0


class LandingSettings(StrictModel):
    """The optimizer's landing phase: after a plastic touchdown, to rest in a crouch.

    The crouch is given like the start posture: the hip angle (θ4 = −θ5) and the CoM's horizontal
    position relative to the landed toe [m].
    """

    knots: Annotated[int, Field(ge=4, le=1000)] = 40
    duration: DurationBounds = DurationBounds(min=0.05, max=1.0)
    hip_angle: Angle = math.pi / 2
    com_y: Annotated[float, Field(ge=-1, le=1)] = -0.05


class JumpProblem(StrictModel):
    """A squat-jump problem (Miyadaira et al. 2018, Table II and §III).

    Frames and conventions follow docs/model.md: S0 at the toe, x up, y horizontal.

    * ``tilt`` φ [rad]: the plane's tilt; θ1 = −φ − π/2, so for φ > 0 the heel is below the toe.
    * ``takeoff_velocity`` [m/s]: vertical CoM speed at take-off, v_CoM(t_to) > 0.
    * ``initial_hip_angle`` θ5(t0) and ``final_hip_angle`` θ5(t_to) [rad], in (0, π/2) for the
      final one; the knee follows θ4 = −θ5 (eqs. 8–9).
    * ``com_y`` [m]: the horizontal CoM position held through the push-off, inside the foot
      (−l_foot·|cos φ| ≤ y ≤ 0, eq. 25); with ``adjust_com_y`` it is shifted for the tilt (eq. 23).
      The optimizer starts from the same initial posture (at rest) as the heuristic.
    * ``takeoff_velocity_y`` [m/s]: horizontal CoM speed at take-off (the heuristic needs 0).
    * ``friction_coefficient`` μ: the ground's friction; the optimizer keeps |F_t| ≤ μ·N (the
      heuristic only reports the ratio it needs).
    """

    name: str = ""
    method: str = "heuristic"
    robot: RobotSpec
    tilt: Angle = 0.0
    takeoff_velocity: float
    initial_hip_angle: Angle = math.pi / 2
    final_hip_angle: Angle = math.pi / 4
    com_y: float = -0.05
    adjust_com_y: bool = False
    takeoff_velocity_y: Annotated[float, Field(ge=-20, le=20)] = 0.0
    friction_coefficient: Annotated[float, Field(gt=0, le=10)] = 0.7
    evaluation: EvaluationSettings = EvaluationSettings()
    metrics: MetricSettings = MetricSettings()
    collocation: CollocationSettings = CollocationSettings()
    phases: tuple[str, ...] = ("pushoff",)
    flight: FlightSettings = FlightSettings()
    landing: LandingSettings = LandingSettings()

    @field_validator("phases", mode="before")
    @classmethod
    def _phase_order(cls, value: Any) -> Any:
        if not isinstance(value, list | tuple):
            return value
        unknown = [name for name in value if name not in PHASE_ORDER]
        if unknown:
            raise ValueError(f"unknown phase(s) {unknown}; phases are {list(PHASE_ORDER)}")
        if "landing" in value and "flight" not in value:
            raise ValueError("a landing phase needs a flight phase before it: "
                             "write [pushoff, flight, landing]")
        if tuple(value) != PHASE_ORDER[:len(value)]:
            raise ValueError(f"phases must come in the order pushoff, flight, landing, starting "
                             f"with pushoff; got {list(value)}")
        return value

    @field_validator("robot", mode="before")
    @classmethod
    def _load_robot(cls, value: Any, info: ValidationInfo) -> Any:
        if isinstance(value, str | Path):
            base = (info.context or {}).get("base_dir")
            return load_leg(value, base)
        return value

    @field_validator("method")
    @classmethod
    def _known_method(cls, value: str) -> str:
        if value not in METHODS:
            raise ValueError(f"unknown planner {value!r}; valid methods are {list(METHODS)}")
        return value

    @field_validator("tilt")
    @classmethod
    def _plausible_tilt(cls, value: float) -> float:
        return check_tilt(value)

    @field_validator("takeoff_velocity")
    @classmethod
    def _positive_speed(cls, value: float) -> float:
        if not value > 0:
            raise ValueError(f"must be > 0 (the vertical CoM speed at take-off, m/s), got {value}")
        if value > 20:
            raise ValueError(f"{value} m/s is implausible for this leg: speeds are in m/s")
        return value

    @field_validator("final_hip_angle")
    @classmethod
    def _final_hip_range(cls, value: float) -> float:
        if not 0 < value < math.pi / 2:
            raise ValueError(f"must lie in (0, π/2) rad (eq. 9), got {value:.6g} rad")
        return value

    @field_validator("initial_hip_angle")
    @classmethod
    def _initial_hip_range(cls, value: float) -> float:
        if not 0 < value < math.pi:
            raise ValueError(f"must lie in (0, π) rad, got {value:.6g} rad")
        return value

    @model_validator(mode="after")
    def _crouch_deeper_than_takeoff(self) -> JumpProblem:
        if not self.initial_hip_angle > self.final_hip_angle:
            raise ValueError(
                f"initial_hip_angle ({self.initial_hip_angle:.6g} rad) must be larger than "
                f"final_hip_angle ({self.final_hip_angle:.6g} rad): the leg extends to jump")
        return self

    @model_validator(mode="after")
    def _scenarios_on_the_plane(self) -> JumpProblem:
        spread = self.collocation.tilt_scenarios
        if isinstance(spread, TiltSpread):
            center = self.tilt if spread.nominal is None else spread.nominal
            for end in (center - spread.spread, center + spread.spread):
                try:
                    check_tilt(end)
                except ValueError as exc:
                    raise ValueError(f"collocation.tilt_scenarios: nominal ± spread reaches "
                                     f"{end:.6g} rad: {exc}") from None
        return self

    @property
    def scenario_tilts(self) -> tuple[float, ...]:
        """The tilt scenarios [rad] other than the problem's own tilt, in the order given (the
        spread form: increasing); empty without ``collocation.tilt_scenarios``."""
        spread = self.collocation.tilt_scenarios
        if spread is None:
            return ()
        if isinstance(spread, TiltSpread):
            center = self.tilt if spread.nominal is None else spread.nominal
            tilts = [center - spread.spread + 2 * spread.spread * k / (spread.count - 1)
                     for k in range(spread.count)]
        else:
            tilts = list(spread)
        out: list[float] = []
        for tilt in tilts:
            if abs(tilt - self.tilt) > 1e-12 and all(abs(tilt - t) > 1e-12 for t in out):
                out.append(float(tilt))
        return tuple(out)

    @model_validator(mode="after")
    def _touchdown_reachable(self) -> JumpProblem:
        """A landing plane above anything the toe can reach is refused before any solve.

        Every point of the chain, the CoM included, lies within its total length ``reach`` of the
        toe; so at take-off the CoM is at most ``reach`` above the plane, it rises v_to²/(2g) in
        flight, and the toe then stays within ``reach`` of it.
        """
        if "flight" not in self.phases:
            return self
        rise = self.takeoff_velocity**2 / (2 * self.robot.gravity)
        foot = self.robot.foot
        reach = foot.sole.length + foot.upright.length + sum(k.length for k in self.robot.links)
        if self.flight.landing_height > 2 * reach + rise:
            raise ValueError(
                f"flight.landing_height: the foot cannot reach a plane {self.flight.landing_height}"
                f" m up: the CoM rises {rise:.4g} m at v_to = {self.takeoff_velocity} m/s, starts "
                f"at most {reach:.4g} m above the plane, and the toe stays within {reach:.4g} m "
                "of it")
        return self

    @model_validator(mode="after")
    def _com_over_foot(self) -> JumpProblem:
        heel = -self.robot.foot.length * abs(math.cos(self.tilt))
        for label, value in (("com_y", self.com_y), ("com_y (after the tilt adjustment, eq. 23)",
                                                     self.target_com_y)):
            if not heel <= value <= 0.0:
                raise ValueError(f"{label} = {value:.6g} m lies outside the foot: it must satisfy "
                                 f"{heel:.6g} ≤ y ≤ 0 m (eq. 25; y is measured from the toe, in m)")
        return self

    # -- derived quantities -------------------------------------------------------------------
    @property
    def com_y_adjustment(self) -> float:
        """dy_Tob_CoM of eq. 22 [m]: the ankle's horizontal shift between the flat and the tilted foot.

        ψ = atan(l2/l1) (eq. 21), dy = l1 − √(l1² + l2²)·cos(ψ − φ) (eq. 22).
        """
        sole, upright = self.robot.foot.sole.length, self.robot.foot.upright.length
        psi = math.atan2(upright, sole)
        return sole - math.hypot(sole, upright) * math.cos(psi - self.tilt)

    @property
    def target_com_y(self) -> float:
        """The horizontal CoM position the heuristic holds: y' = y + dy when adjusted (eq. 23)."""
        return self.com_y + (self.com_y_adjustment if self.adjust_com_y else 0.0)

    def to_data(self) -> dict[str, Any]:
        """The problem as plain JSON-ready data (the robot embedded, angles in radians)."""
        return self.model_dump(mode="json")

    def digest(self) -> str:
        """A short hash of the problem's content."""
        payload = json.dumps(self.to_data(), sort_keys=True)
        return hashlib.sha256(payload.encode()).hexdigest()[:16]


class ItemName(str):
    """A list item named in a field path by its ``joint`` or ``name`` (``links[knee]``)."""


def field_path_steps(path: str) -> list[str | int]:
    """The steps of a field path: ``"robot.links[0].limits.torque"`` -> ``["robot", "links", 0,
    "limits", "torque"]``; a bracket may name an item instead of indexing it (``links[knee]``, by
    its ``joint`` or ``name``: an :class:`ItemName` step). ``KeyError`` names a malformed path."""
    steps: list[str | int] = []
    for part in path.split("."):
        name, _, rest = part.partition("[")
        if name:
            steps.append(name)
        while rest:
            index, _, rest = rest.partition("]")
            if index.isdigit():
                steps.append(int(index))
            elif index.isidentifier():
                steps.append(ItemName(index))
            else:
                raise KeyError(f"{path!r}: {index!r} is neither a list index nor a joint name")
            rest = rest.lstrip("[")
    if not steps:
        raise KeyError(f"{path!r}: empty field path")
    return steps


def _named_item(node: Any, step: ItemName, path: str, where: str) -> int:
    """The index of the item of list ``node`` whose ``joint`` or ``name`` is ``step``."""
    if not isinstance(node, list):
        raise KeyError(f"{path!r}: {where!r} is not a list")
    names = [item.get("joint", item.get("name")) if isinstance(item, dict) else None
             for item in node]
    for k, item in enumerate(node):
        if isinstance(item, dict) and step in (item.get("joint"), item.get("name")):
            return k
    raise KeyError(f"{path!r}: no item named {str(step)!r} at {where!r} (items: {names})")


def _walk(data: Any, path: str) -> tuple[Any, str | int]:
    """The container holding the last step of ``path`` in plain data, and that step."""
    steps = field_path_steps(path)

    def spelled(upto: int) -> str:
        text = ""
        for step in steps[:upto]:
            bracket = isinstance(step, int | ItemName)
            text += f"[{step}]" if bracket else (f".{step}" if text else step)
        return text

    node = data
    for depth, step in enumerate(steps):
        where = spelled(depth + 1)
        if isinstance(step, ItemName):
            step = _named_item(node, step, path, spelled(depth))
        if isinstance(step, int):
            if not isinstance(node, list) or not 0 <= step < len(node):
                raise KeyError(f"{path!r}: no item [{step}] at {where!r}")
        elif not isinstance(node, dict) or step not in node:
            raise KeyError(f"{path!r}: no field {step!r} (at {where!r})")
        if depth == len(steps) - 1:
            return node, step
        node = node[step]
    raise AssertionError("unreachable: a field path has at least one step")


def _set_path(data: Any, path: str, value: Any) -> None:
    """Set ``value`` at a field path such as ``tilt``, ``collocation.knots`` or
    ``robot.links[0].limits.torque`` in plain (JSON-like) data; ``KeyError`` names a bad step."""
    node, step = _walk(data, path)
    node[step] = value


def field_value(problem: JumpProblem, path: str, source: str = "field path") -> Any:
    """The value at a field path of ``problem``, as plain data (angles in radians).

    Raises :class:`ProblemError` naming ``source`` when the path does not exist.
    """
    try:
        node, step = _walk(problem.to_data(), path)
    except KeyError as exc:
        raise ProblemError(f"{source}: unknown field path {exc.args[0]}") from None
    return node[step]


def with_overrides(problem: JumpProblem, overrides: dict[str, Any],
                   source: str = "overrides") -> JumpProblem:
    """A copy of ``problem`` with values set at field paths, validated again.

    ``overrides`` maps field paths (``"tilt"``, ``"collocation.objective"``,
    ``"robot.links[0].limits.torque"``) to values (angles may be strings). Raises
    :class:`ProblemError` naming the path when it does not exist or the value is invalid.
    """
    data = problem.to_data()
    for path, value in overrides.items():
        try:
            _set_path(data, path, value)
        except KeyError as exc:
            raise ProblemError(f"{source}: unknown field path {exc.args[0]}") from None
    return problem_from_data(data, source)


def problem_from_data(data: Any, source: str = "problem",
                      base_dir: Path | None = None) -> JumpProblem:
    """Validate a mapping as a :class:`JumpProblem`; ``source`` names it in error messages.

    ``base_dir`` is the folder that a relative ``robot:`` path is resolved against. An
    ``overrides:`` mapping of field paths to values (``robot.links[knee].limits.torque: 1.0``) is
    applied to the problem loaded from the other keys, and the result validated again.
    """
    if not isinstance(data, dict):
        raise ProblemError(f"{source}: a problem must be a mapping of keys to values")
    overrides = data.get("overrides")
    if overrides is None:
        return validate(JumpProblem, data, source, context={"base_dir": base_dir})
    if not isinstance(overrides, dict) or not all(isinstance(k, str) for k in overrides):
        raise ProblemError(f"{source}: overrides: must be a mapping of field paths to values, e.g."
                           " {robot.links[knee].limits.torque: 1.0}")
    rest = {key: value for key, value in data.items() if key != "overrides"}
    problem = validate(JumpProblem, rest, source, context={"base_dir": base_dir})
    return with_overrides(problem, overrides, f"{source}: overrides")


def load_problem(path: str | Path) -> JumpProblem:
    """Load and validate a problem file, or a built-in problem by name (``paper:case01``,
    :mod:`jumpopt.catalog`); the robot path is resolved relative to the file."""
    source = str(path)
    path = resolve_problem(path)
    data = load_yaml_mapping(path, "problem")
    return problem_from_data(data, source if is_builtin_name(source) else str(path),
                             base_dir=path.parent)
