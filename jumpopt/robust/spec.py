"""The perturbation spec: which errors of the world a robustness run draws, and how large.

A YAML mapping (every key optional; the defaults below are the spec when no file is given):

```yaml
tilt_error: {sigma: 1 deg}        # normal: true plane tilt − the plan's [rad]
friction: {min: 0.5, max: 0.9}    # uniform: μ of sole and plane
mass: {sigma: 0.05}               # normal: relative error of each body's mass (and inertia)
com_offset: {sigma: 0.05}         # normal: each body's CoM shift along it, fraction of its length
delay: {max: 0.002}               # uniform on [0, max]: actuator delay [s]
torque_noise: {sigma: 0.02}       # white noise on each joint torque at every step [N·m]
posture_error: {sigma: 1 deg}     # normal: each joint's error at placement [rad]
```

A spread of 0 switches a perturbation off. Normal draws are truncated at ±3σ (a rare draw cannot
make a mass negative or a tilt implausible). Frames and units as everywhere (docs/model.md).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import Field, model_validator

from ..validation import Angle, StrictModel, load_yaml_mapping, validate

NonNegative = Annotated[float, Field(ge=0)]

#: The perturbations a spec names, in the order of the report's figures and columns.
PERTURBATIONS = ("tilt_error", "friction", "mass", "com_offset", "delay", "torque_noise",
                 "posture_error")


class NormalAngle(StrictModel):
    """A normal draw of an angle: ``sigma`` [rad] (or an angle string such as ``"1 deg"``)."""

    sigma: Annotated[Angle, Field(ge=0, le=0.2)]


class NormalFraction(StrictModel):
    """A normal draw of a relative error: ``sigma`` as a fraction (0.05 = 5 %), at most 0.25."""

    sigma: Annotated[float, Field(ge=0, le=0.25)]


class NormalTorque(StrictModel):
    """White Gaussian noise: ``sigma`` [N·m] per joint and time step."""

    sigma: Annotated[float, Field(ge=0, le=10.0)]


class UniformRange(StrictModel):
    """A uniform draw on [``min``, ``max``] (μ, dimensionless); min > 0 and min ≤ max."""

    min: Annotated[float, Field(gt=0)]
    max: Annotated[float, Field(gt=0)]

    @model_validator(mode="after")
    def _ordered(self) -> UniformRange:
        if self.min > self.max:
            raise ValueError(f"min ({self.min}) must not exceed max ({self.max})")
        return self


class UniformDelay(StrictModel):
    """A uniform draw on [0, ``max``] [s], at most 0.05 s."""

    max: Annotated[NonNegative, Field(le=0.05)]


class PerturbationSpec(StrictModel):
    """Every perturbation of a robustness run, with its documented default (module docstring)."""

    tilt_error: NormalAngle = NormalAngle(sigma="1 deg")
    friction: UniformRange = UniformRange(min=0.5, max=0.9)
    mass: NormalFraction = NormalFraction(sigma=0.05)
    com_offset: NormalFraction = NormalFraction(sigma=0.05)
    delay: UniformDelay = UniformDelay(max=0.002)
    torque_noise: NormalTorque = NormalTorque(sigma=0.02)
    posture_error: NormalAngle = NormalAngle(sigma="1 deg")


def load_spec(path: str | Path | None) -> PerturbationSpec:
    """The spec in the YAML file ``path`` (None: the defaults); bad input raises
    :class:`~jumpopt.errors.ProblemError` naming the file and the key."""
    if path is None:
        return PerturbationSpec()
    path = Path(path)
    return validate(PerturbationSpec, load_yaml_mapping(path, "perturbation spec"), str(path))
