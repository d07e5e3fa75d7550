"""Meshes: where a stage's knots lie, as fractions of its free duration.

A stage of duration T has knots at t_k = T·s_k with 0 = s_0 < s_1 < … < s_{N−1} = 1. A uniform
mesh has s_k = k/(N−1); mesh refinement splits chosen intervals in half, so meshes become
non-uniform where the motion needs more knots. A stage starts on :func:`initial_mesh`: uniform,
except the flight's, whose first and last intervals are halved twice (:meth:`Mesh.graded`),
because its dynamics change fastest at lift-off and touchdown (docs/full_jump.md).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Mesh:
    """Knot fractions ``fractions`` (N,), increasing from 0 to 1."""

    fractions: tuple[float, ...]

    def __post_init__(self) -> None:
        s = np.asarray(self.fractions, dtype=float)
        if s.size < 2 or s[0] != 0.0 or s[-1] != 1.0 or np.any(np.diff(s) <= 0):
            raise ValueError("a mesh's knot fractions increase from 0 to 1")

    @classmethod
    def uniform(cls, knots: int) -> Mesh:
        return cls(tuple(float(x) for x in np.linspace(0.0, 1.0, knots)))

    @classmethod
    def graded(cls, knots: int, halvings: int) -> Mesh:
        """``knots`` knots: a uniform mesh whose first and last intervals are each halved
        ``halvings`` times (widths h/2^halvings, h/2^halvings, …, h/2, h, …, h, h/2, …), fewer
        halvings when ``knots`` is too small to keep two uniform intervals."""
        halvings = min(halvings, max(0, (knots - 3) // 2))
        mesh = cls.uniform(knots - 2 * halvings)
        for _ in range(halvings):
            mesh = mesh.split([0, mesh.knots - 2])
        return mesh

    @property
    def knots(self) -> int:
        return len(self.fractions)

    @property
    def steps(self) -> np.ndarray:
        """Interval widths as fractions of the duration, (N−1,)."""
        return np.diff(np.asarray(self.fractions))

    def times(self, duration: float) -> np.ndarray:
        """Knot times [s], (N,)."""
        return duration * np.asarray(self.fractions)

    def split(self, intervals: Iterable[int]) -> Mesh:
        """This mesh with each of ``intervals`` cut in half."""
        s = np.asarray(self.fractions)
        chosen = sorted(set(int(k) for k in intervals))
        middles = [(s[k] + s[k + 1]) / 2 for k in chosen]
        return Mesh(tuple(float(x) for x in np.sort(np.concatenate([s, middles]))))


#: How many times the flight's first and last intervals are halved on its initial mesh: with 30
#: knots the dynamics residual there is 0.3–0.7 % (tolerance 1 %), against 1.9 % at touchdown on
#: the uniform mesh (docs/full_jump.md).
FLIGHT_END_HALVINGS = 2


def initial_mesh(stage: str, knots: int) -> Mesh:
    """The mesh ``stage`` (a phase name) starts on, with ``knots`` knots."""
    if stage == "flight":
        return Mesh.graded(knots, FLIGHT_END_HALVINGS)
    return Mesh.uniform(knots)
