"""Every setting of a simulation and the tolerances of its checks, with their defaults (SI units).

Plain pydantic models (no MuJoCo): :class:`SimulationSettings` is validated from YAML or CLI
options like every other input (``validate(SimulationSettings, data, source)``).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator

from ..export import ContactSettings
from ..validation import StrictModel

NonNegative = Annotated[float, Field(ge=0)]
PositiveFloat = Annotated[float, Field(gt=0)]
Gains = tuple[NonNegative, NonNegative, NonNegative]


class SimulationTolerances(StrictModel):
    """Tolerances of the simulation's checks (fractions are of the planned value).

    * ``takeoff_time``: |t_sim − t_plan| ≤ this fraction of t_plan;
    * ``takeoff_velocity``: |v_sim − v_plan| (the CoM velocity vector) ≤ this fraction of |v_plan|;
    * ``slip`` [m]: the sole's largest displacement along the plane before take-off;
    * ``tip`` [m]: the largest gap that opens between the heel or the toe and the plane from t = 0
      to take-off (the foot rolling about its other end);
    * ``tracking`` [rad]: the largest |q − q_ref| of any joint over the planned push-off;
    * ``apex``: |apex_sim − apex_plan| ≤ this fraction of the planned rise v_to²/(2g);
    * ``touchdown_attitude`` [rad]: |foot pitch at touchdown − the expected pitch| (0 with the
      eq. 39 correction, the predicted rotation β when the posture is held).

    For a whole jump with its landing (played, then held):

    * ``landing_slip`` [m]: the sole's largest displacement along the plane from touchdown to the
      end of the hold;
    * ``liftoff`` [m]: after touchdown, the largest height of the sole's lowest point above the
      plane (the foot leaving it) and, once both halves of the sole carry load, the largest gap
      at either end (the foot rolling off one end);
    * ``final_posture`` [rad]: the largest |q − q_crouch| of any joint at the end of the hold;
    * ``final_rate`` [rad/s]: the largest |q̇| of any joint over the hold's last ``rest_window``
      [s] (at rest).
    """

    takeoff_time: PositiveFloat = 0.05
    takeoff_velocity: PositiveFloat = 0.05
    slip: PositiveFloat = 1e-3
    tip: PositiveFloat = 1e-3
    tracking: PositiveFloat = 0.05
    apex: PositiveFloat = 0.10
    touchdown_attitude: PositiveFloat = 0.05
    landing_slip: PositiveFloat = 1e-3
    liftoff: PositiveFloat = 1e-3
    final_posture: PositiveFloat = 0.05
    final_rate: PositiveFloat = 0.05
    rest_window: PositiveFloat = 0.1


class SimulationSettings(StrictModel):
    """Every setting of a simulation, with its default (SI units).

    * ``kp`` [N·m/rad], ``kd`` [N·m·s/rad]: joint PD gains (ankle, knee, hip; a single number
      applies to all three);
    * ``timestep`` [s] of MuJoCo's integrator (the controller runs at every step);
    * ``settle_time`` [s]: the leg rests at the initial posture this long before the plan starts;
    * ``flight``: the joint reference after the plan's end (its planned take-off):
      ``plan`` (the plan's landing correction of the ankle, eq. 39 with the sign that levels the
      foot, ``landing.ankle_correction`` = +β), ``hold`` (the plan's last posture) or
      ``eq39_printed`` (the ankle moves by −β, as eq. 39 is printed, which turns the foot further
      instead of back); see :class:`jumpopt.sim.reference.FlightReference`;
    * ``friction``: μ of the sole on the plane; ``None`` takes the problem's ``friction_coefficient``;
    * ``contact``: MuJoCo's soft-contact parameters (:class:`jumpopt.export.ContactSettings`);
    * ``max_flight_time`` [s]: the run stops this long after the plan's end if the leg has not
      landed (or not left the ground);
    * ``hold_time`` [s]: after a whole jump's landing the leg holds the plan's final crouch this
      long (the run then ends; no touchdown stops it);
    * ``flight_confirmation`` [s]: take-off is the start of the first contact-free interval at least
      this long (shorter gaps are contact chatter);
    * ``record_interval`` [s]: spacing of the samples kept in the trace (events and the measures are
      taken at every step);
    * ``tolerances``: the checks' tolerances (:class:`SimulationTolerances`).
    """

    kp: Gains = (20.0, 20.0, 20.0)
    kd: Gains = (1.0, 1.0, 1.0)
    timestep: PositiveFloat = 1e-4
    settle_time: NonNegative = 0.1
    flight: Literal["plan", "hold", "eq39_printed"] = "plan"
    friction: PositiveFloat | None = None
    contact: ContactSettings = ContactSettings()
    max_flight_time: PositiveFloat = 1.0
    hold_time: PositiveFloat = 0.5
    flight_confirmation: PositiveFloat = 0.005
    record_interval: PositiveFloat = 1e-3
    tolerances: SimulationTolerances = SimulationTolerances()

    @model_validator(mode="after")
    def _resolved_contact(self) -> SimulationSettings:
        if self.contact.time_constant < 2.0 * self.timestep:
            raise ValueError(f"contact.time_constant ({self.contact.time_constant} s) must be at least "
                             f"twice the timestep ({self.timestep} s): MuJoCo would stiffen it "
                             "silently; lower the timestep")
        if self.tolerances.rest_window > self.hold_time:
            raise ValueError(f"tolerances.rest_window ({self.tolerances.rest_window} s) must not "
                             f"exceed hold_time ({self.hold_time} s): the rest is judged within the hold")
        return self

    @field_validator("kp", "kd", mode="before")
    @classmethod
    def _scalar_gain(cls, value: Any) -> Any:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return (value, value, value)
        return value
