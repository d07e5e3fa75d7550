"""The tilted plane's geometry, written once: the sole's angle, the plane's normal and tangent.

Frame S0 (docs/model.md): origin at the toe, x up, y horizontal. The plane is tilted by φ; with
φ > 0 the heel lies below the toe. The foot resting flat on it has the absolute angle
θ1 = −φ − π/2; the plane's unit normal is n = (cos φ, −sin φ) and its unit tangent, pointing up
the slope from heel to toe, is t = (sin φ, cos φ).

Every function works on floats, numpy arrays (vectorized over the last axis of ``force``) and
CasADi expressions alike.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np


def _trig(phi):
    if isinstance(phi, ca.SX | ca.MX | ca.DM):
        return ca.cos(phi), ca.sin(phi)
    return np.cos(phi), np.sin(phi)


def sole_angle(phi):
    """θ1 [rad] of a foot lying flat on the plane tilted by ``phi``."""
    return -phi - math.pi / 2


def normal(phi):
    """The plane's unit normal (x, y) in S0."""
    cos, sin = _trig(phi)
    if isinstance(cos, ca.SX | ca.MX | ca.DM):
        return ca.vertcat(cos, -sin)
    return np.array([cos, -sin])


def normal_tangential(fx, fy, phi):
    """The components (normal N, tangential F_t) of a force (fx, fy) in S0 on the plane; F_t is
    positive up the slope, heel → toe."""
    cos, sin = _trig(phi)
    return fx * cos - fy * sin, fx * sin + fy * cos


def height(x, y, phi):
    """Height of the point (x, y) of S0 above the plane through the origin, along its normal [m]."""
    cos, sin = _trig(phi)
    return x * cos - y * sin
