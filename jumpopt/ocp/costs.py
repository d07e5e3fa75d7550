"""The objective's named terms: each a function of the stages' symbolic blocks.

``collocation.objective`` is a term name or a mapping of names to weights; the objective is
Σ weight·term, each term summed over every stage of the jump:

* ``torque_squared``: ∫ |τ|² dt (exact for the torque polynomial) [N²·m²·s];
* ``energy``: ∫ Σ_j |τ_j·q̇_j| dt, smoothed by :data:`~jumpopt.ocp.stages.ENERGY_SMOOTHING` [J];
* ``time``: the jump's duration Σ T [s];
* ``peak_torque``: Σ_j max_t |τ_j| through slack variables, plus ``PEAK_EFFORT_WEIGHT`` ·∫|τ|² dt
  (the min–max alone leaves the duration loose) [N·m].
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca

from .stages import Stage

#: Weight of the effort term that accompanies ``peak_torque``.
PEAK_EFFORT_WEIGHT = 1e-3
#: Weight [N²·m²·s⁴/rad²] of the smoothness regulariser ∫|q̈|² dt over the flight and the landing
#: (every coordinate, the foot's too): without it the plan may flatten the light foot with a kick
#: of several hundred rad/s² in the last milliseconds before touchdown, which no coarse mesh
#: represents and a real ankle would not follow.
SMOOTHNESS_WEIGHT = 1e-6


def _effort(stages: list[Stage], v: dict) -> ca.MX:
    return sum((stage.effort(v[stage.name]) for stage in stages), ca.MX(0))


def _energy(stages: list[Stage], v: dict) -> ca.MX:
    return sum((stage.energy_term(v[stage.name]) for stage in stages), ca.MX(0))


def _time(stages: list[Stage], v: dict) -> ca.MX:
    return sum((stage.duration(v[stage.name]) for stage in stages), ca.MX(0))


def _peak(stages: list[Stage], v: dict) -> ca.MX:
    first = v[stages[0].name]
    return ca.sum1(first["peak"][:, 0]) + PEAK_EFFORT_WEIGHT * _effort(stages, v)


def smoothness(stages: list[Stage], v: dict) -> ca.MX:
    """The regulariser added to every whole jump's objective (:data:`SMOOTHNESS_WEIGHT`)."""
    return SMOOTHNESS_WEIGHT * sum((stage.jerkiness(v[stage.name]) for stage in stages
                                    if stage.name != "pushoff"), ca.MX(0))


#: The cost terms by name: (stages, symbolic blocks per stage) → scalar expression.
COST_TERMS: dict[str, Callable[[list[Stage], dict], ca.MX]] = {
    "torque_squared": _effort, "peak_torque": _peak, "energy": _energy, "time": _time,
}
