"""Errors of the world against the model a plan was made for, applied to one MuJoCo run.

A :class:`Disturbance` perturbs the exported MuJoCo model and the actuators, never the plan: the
controller still plays the plan's torques and tracks its joint angles, on a ground, a body and
motors that differ from what the plan assumed. The default is no disturbance (the nominal run).
Drawing disturbances at random is :mod:`jumpopt.robust`'s business; this module only describes one.
"""

from __future__ import annotations

from dataclasses import dataclass

#: The bodies of the exported leg, in the order of ``mass_scale`` and ``com_shift``.
DISTURBED_BODIES = ("foot", "shank", "thigh", "trunk")


@dataclass(frozen=True)
class Disturbance:
    """One run's departures from the nominal model (SI units).

    * ``tilt_error`` [rad]: the true plane is tilted by φ + this (the plan, and the leg's idea of
      the ground, keep φ); the foot is placed flat on the true plane;
    * ``mass_scale`` (4,): each body's mass and rotational inertia are multiplied by this
      (foot, shank, thigh, trunk: :data:`DISTURBED_BODIES`);
    * ``com_shift`` (4,) [m]: each body's CoM moves by this along the body's long axis (the link
      from its proximal joint towards its distal one; the foot's along the sole, heel → toe);
    * ``delay`` [s]: every torque command reaches the joint this late (a whole number of time
      steps, rounded; during the delay the motors hold the first command);
    * ``torque_noise`` [N·m]: σ of white Gaussian noise added to each joint's torque at every
      step (before the torque limits), drawn from ``seed``;
    * ``posture_error`` (3,) [rad]: the leg is placed at the plan's first posture plus this
      (ankle, knee, hip), the sole flat on the plane; the controller then settles and plays the
      plan as usual.
    """

    tilt_error: float = 0.0
    mass_scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    com_shift: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    delay: float = 0.0
    torque_noise: float = 0.0
    posture_error: tuple[float, float, float] = (0.0, 0.0, 0.0)
    seed: int = 0

    @property
    def is_nominal(self) -> bool:
        """True when nothing is disturbed."""
        return self == Disturbance(seed=self.seed)
