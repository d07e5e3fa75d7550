"""Meshes: where a stage's knots lie, as fractions of its free duration.

A stage of duration T has knots at t_k = T·s_k with 0 = s_0 < s_1 < … < s_{N−1} = 1. A uniform
mesh has s_k = k/(N−1); mesh refinement splits chosen intervals in half, so meshes become
non-uniform where the motion needs more knots.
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
