"""Collocation schemes whose states, rates and accelerations are one consistent polynomial.

In every interval [t_k, t_k + h] the acceleration is a polynomial through its values at the
scheme's collocation points; the rate and the position are its exact first and second integrals
from the knot's (q_k, q̇_k). So the interpolant between the knots *is* the motion: q̇ is the
derivative of q and q̈ that of q̇ everywhere, not only at the knots (second-order consistent
collocation, as in Moreno-Martín et al.'s trapezoidal and Hermite–Simpson variants).

* ``trapezoidal``: collocation points s ∈ {0, h}; q̈ linear, q̇ quadratic, q cubic:
  q̇_{k+1} = q̇_k + h/2·(a_0 + a_1), q_{k+1} = q_k + h·q̇_k + h²/6·(2a_0 + a_1);
* ``hermite_simpson``: s ∈ {0, h/2, h}; q̈ quadratic, q̇ cubic, q quartic:
  q̇_{k+1} = q̇_k + h/6·(a_0 + 4a_m + a_1), q_{k+1} = q_k + h·q̇_k + h²/6·(a_0 + 2a_m).

Joint torques follow the same Lagrange polynomial through their values at the collocation points:
linear (trapezoidal) or quadratic (Hermite–Simpson). The NLP gives an interval's torque polynomial
by its start value and its end slopes (:meth:`Scheme.from_slopes`), so that a torque-rate limit is
a bound on variables.

The functions are written once and evaluate CasADi expressions (the NLP's transitions) and numpy
arrays (the interpolant of a solution) alike; polynomial coefficients are (rows, …) arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Collocation points of each scheme, as fractions of the interval.
SCHEMES = {"trapezoidal": (0.0, 1.0), "hermite_simpson": (0.0, 0.5, 1.0)}


@dataclass(frozen=True)
class Scheme:
    """A collocation scheme by name (:data:`SCHEMES`)."""

    name: str

    def __post_init__(self) -> None:
        if self.name not in SCHEMES:
            raise ValueError(f"unknown scheme {self.name!r}; valid schemes are {list(SCHEMES)}")

    @property
    def has_midpoint(self) -> bool:
        return len(SCHEMES[self.name]) == 3

    def coefficients(self, values: tuple, h):
        """Monomial coefficients (c0, c1[, c2]) of the polynomial through ``values`` at the
        collocation points of an interval of length ``h``: p(s) = c0 + c1·s + c2·s²."""
        if self.has_midpoint:
            start, middle, end = values
            return (start, (-3 * start + 4 * middle - end) / h,
                    (2 * start - 4 * middle + 2 * end) / h**2)
        start, end = values
        return start, (end - start) / h

    @staticmethod
    def polynomial(coefficients: tuple, s):
        """p(s) from monomial coefficients."""
        total, power = 0, 1
        for c in coefficients:
            total = total + c * power
            power = power * s
        return total

    @staticmethod
    def slope(coefficients: tuple, s):
        """p'(s) from monomial coefficients."""
        total, power = 0, 1
        for order, c in enumerate(coefficients[1:], start=1):
            total = total + order * c * power
            power = power * s
        return total

    @property
    def slope_count(self) -> int:
        """How many end slopes give an interval's polynomial with its start value: 1 (the linear
        one's slope) or 2 (a quadratic's slopes at the interval's start and end)."""
        return len(SCHEMES[self.name]) - 1

    def from_slopes(self, start, slopes: tuple, h) -> tuple:
        """Values at the collocation points of the polynomial that starts at ``start`` with the
        end slopes ``slopes`` (:attr:`slope_count` of them) over an interval of length ``h``:
        (a, a + h·s) or (a, a + h·(3s₀ + s₁)/8, a + h·(s₀ + s₁)/2)."""
        if self.has_midpoint:
            first, last = slopes
            return start, start + h * (3 * first + last) / 8, start + h * (first + last) / 2
        (slope,) = slopes
        return start, start + h * slope

    def end_slopes(self, values: tuple, h) -> tuple:
        """The end slopes of the polynomial through ``values`` (inverse of :meth:`from_slopes`);
        the extremes of its slope, which is at most linear."""
        coefficients = self.coefficients(values, h)
        if self.has_midpoint:
            return self.slope(coefficients, 0), self.slope(coefficients, h)
        return (self.slope(coefficients, 0),)

    @staticmethod
    def integrate(q0, qd0, acceleration: tuple, s):
        """(q, q̇, q̈) at local time ``s`` of the motion that starts at (q0, q̇0) with the
        acceleration polynomial of monomial coefficients ``acceleration``."""
        qdd, qd, q = 0, qd0, q0 + qd0 * s
        power = 1
        for order, c in enumerate(acceleration):
            qdd = qdd + c * power
            qd = qd + c * power * s / (order + 1)
            q = q + c * power * s**2 / ((order + 1) * (order + 2))
            power = power * s
        return q, qd, qdd

    def quadrature(self, values: tuple, h):
        """∫ over the interval of a quantity given at the collocation points (trapezoid or
        Simpson, exact for the scheme's polynomials of degree ≤ 1 or ≤ 3)."""
        if self.has_midpoint:
            start, middle, end = values
            return h / 6 * (start + 4 * middle + end)
        start, end = values
        return h / 2 * (start + end)

    def square_integral(self, values: tuple, h):
        """∫ p(s)² ds over the interval for the scheme's polynomial p through ``values``
        (elementwise; exact for both schemes)."""
        if self.has_midpoint:
            a, m, b = values
            return h / 30 * (4 * a**2 + 16 * m**2 + 4 * b**2 + 4 * a * m + 4 * m * b - 2 * a * b)
        a, b = values
        return h / 3 * (a**2 + a * b + b**2)
