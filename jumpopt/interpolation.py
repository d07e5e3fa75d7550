"""The collocation solution between its knots (Kelly 2017, "An Introduction to Trajectory
Optimization", §4: the interpolants that are consistent with each scheme's defects).

Trapezoidal: q̈ linear, q̇ and q quadratic in each interval (each the integral of its rate's linear
interpolant). Hermite–Simpson: q̈ quadratic through knot, midpoint and knot; q̇ and q cubic.
"""

from __future__ import annotations

import numpy as np


def _interval(t: np.ndarray, duration: float, knots: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Interval index k and local time τ = t − t_k for each sample, and the step h."""
    h = duration / (knots - 1)
    k = np.clip(np.floor(t / h).astype(int), 0, knots - 2)
    return k, t - k * h, h


def _trapezoid(x0, f0, f1, tau, h):
    """x(τ) with ẋ linear from f0 to f1 over [0, h]."""
    return x0 + f0 * tau + (f1 - f0) * tau**2 / (2 * h)


def _simpson(x0, f0, fm, f1, tau, h):
    """x(τ) with ẋ quadratic through f0, fm, f1 at 0, h/2, h."""
    return (x0 + f0 * tau + 0.5 * (-3 * f0 + 4 * fm - f1) * tau**2 / h
            + (2 * f0 - 4 * fm + 2 * f1) * tau**3 / (3 * h**2))


def _quadratic(f0, fm, f1, tau, h):
    """The quadratic through f0, fm, f1 at 0, h/2, h, evaluated at τ."""
    return (2 / h**2 * (tau - h / 2) * (tau - h) * f0 - 4 / h**2 * tau * (tau - h) * fm
            + 2 / h**2 * tau * (tau - h / 2) * f1)


def dense_states(nlp, values: dict[str, np.ndarray], knots: dict[str, np.ndarray],
                 t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, q̇, q̈), each (n, 3), of a collocation solution at times ``t`` (n,) in [0, T].

    ``values``: the unpacked decision vector (3×N blocks ``q``, ``qd``, …); ``knots``: q̈ at the
    knots (``qdd``, 3×N) and, for Hermite–Simpson, at the midpoints (``qdd_mid``).
    """
    n = nlp.structure.knots
    duration = float(values["duration"][0, 0])
    k, tau, h = _interval(np.asarray(t, dtype=float), duration, n)
    tau = tau[None, :]
    q, qd, qdd = values["q"], values["qd"], knots["qdd"]
    if nlp.hermite:
        qd_mid, qdd_mid = values["qd_mid"][:, k], knots["qdd_mid"][:, k]
        pos = _simpson(q[:, k], qd[:, k], qd_mid, qd[:, k + 1], tau, h)
        vel = _simpson(qd[:, k], qdd[:, k], qdd_mid, qdd[:, k + 1], tau, h)
        acc = _quadratic(qdd[:, k], qdd_mid, qdd[:, k + 1], tau, h)
    else:
        pos = _trapezoid(q[:, k], qd[:, k], qd[:, k + 1], tau, h)
        vel = _trapezoid(qd[:, k], qdd[:, k], qdd[:, k + 1], tau, h)
        acc = qdd[:, k] + (qdd[:, k + 1] - qdd[:, k]) * tau / h
    return pos.T, vel.T, acc.T
