"""Drawing one run's perturbation from its seed, and turning it into a simulated world.

Run i of a campaign with seed S draws from ``numpy.random.default_rng(seed_i)``, where seed_i is
the 64-bit integer of ``SeedSequence(S).spawn(...)[i]`` (:func:`run_seeds`): a run is reproducible
from seed_i alone, and run i is the same whatever the number of runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..result import PlanResult
from ..robot import JOINTS
from ..sim.disturbance import DISTURBED_BODIES, Disturbance
from .spec import PerturbationSpec

TRUNCATION = 3.0   # normal draws are truncated at ±3σ


def run_seeds(seed: int, runs: int) -> list[int]:
    """The seeds of runs 0 … ``runs`` − 1 of a campaign seeded with ``seed`` (64-bit integers)."""
    children = np.random.SeedSequence(seed).spawn(runs)
    return [int(child.generate_state(1, np.uint64)[0]) for child in children]


def _normal(rng: np.random.Generator, sigma: float, size: int) -> np.ndarray:
    """``size`` draws of N(0, σ²) truncated at ±3σ (by redrawing)."""
    out = rng.normal(0.0, 1.0, size)
    while np.any(bad := np.abs(out) > TRUNCATION):
        out[bad] = rng.normal(0.0, 1.0, int(bad.sum()))
    return sigma * out


@dataclass(frozen=True)
class Perturbation:
    """One run's drawn errors (SI): the plane's ``tilt_error`` [rad], ``friction`` μ, each body's
    relative ``mass_error`` and ``com_offset`` [fraction of its length], the ``delay`` [s], the
    ``torque_noise`` σ [N·m], each joint's ``posture_error`` [rad] and the ``noise_seed`` of the
    torque noise."""

    tilt_error: float
    friction: float
    mass_error: tuple[float, ...]
    com_offset: tuple[float, ...]
    delay: float
    torque_noise: float
    posture_error: tuple[float, ...]
    noise_seed: int

    @classmethod
    def draw(cls, spec: PerturbationSpec, seed: int) -> Perturbation:
        """The perturbation of the run seeded with ``seed`` (always the same draws in this order)."""
        rng = np.random.default_rng(seed)
        bodies = len(DISTURBED_BODIES)
        return cls(
            tilt_error=float(_normal(rng, spec.tilt_error.sigma, 1)[0]),
            friction=float(rng.uniform(spec.friction.min, spec.friction.max)),
            mass_error=tuple(float(v) for v in _normal(rng, spec.mass.sigma, bodies)),
            com_offset=tuple(float(v) for v in _normal(rng, spec.com_offset.sigma, bodies)),
            delay=float(rng.uniform(0.0, spec.delay.max)),
            torque_noise=spec.torque_noise.sigma,
            posture_error=tuple(float(v) for v in _normal(rng, spec.posture_error.sigma, 3)),
            noise_seed=int(rng.integers(0, 2**63 - 1)),
        )

    def disturbance(self, plan: PlanResult) -> Disturbance:
        """The simulated world of this perturbation for ``plan``'s robot."""
        robot = plan.problem.robot
        lengths = (robot.foot.length, *(link.length for link in robot.links))
        return Disturbance(
            tilt_error=self.tilt_error,
            mass_scale=tuple(1.0 + e for e in self.mass_error),
            com_shift=tuple(c * length for c, length in zip(self.com_offset, lengths, strict=True)),
            delay=self.delay, torque_noise=self.torque_noise, posture_error=self.posture_error,
            seed=self.noise_seed)

    def columns(self) -> dict[str, float]:
        """Flat named values: ``tilt_error``, ``friction``, ``mass.foot`` …, ``com_offset.foot`` …,
        ``delay``, ``torque_noise``, ``posture_error.ankle`` …"""
        out = {"tilt_error": self.tilt_error, "friction": self.friction}
        out.update({f"mass.{b}": v for b, v in zip(DISTURBED_BODIES, self.mass_error, strict=True)})
        out.update({f"com_offset.{b}": v
                    for b, v in zip(DISTURBED_BODIES, self.com_offset, strict=True)})
        out.update({"delay": self.delay, "torque_noise": self.torque_noise})
        out.update({f"posture_error.{j}": v for j, v in zip(JOINTS, self.posture_error, strict=True)})
        return out


#: The per-body and per-joint perturbations, by the prefix of their columns.
VECTORS = {"mass": "mass.", "com_offset": "com_offset.", "posture_error": "posture_error."}


def perturbation_size(columns: dict[str, float], name: str) -> float:
    """How large perturbation ``name`` (of :data:`~jumpopt.robust.spec.PERTURBATIONS`) is in a
    run whose :meth:`Perturbation.columns` are ``columns``: the signed value of a scalar, the
    largest |component| of a per-body or per-joint one."""
    if name in VECTORS:
        return max(abs(v) for k, v in columns.items() if k.startswith(VECTORS[name]))
    return float(columns[name])
