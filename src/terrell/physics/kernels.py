"""Scalar, compiled twins of :mod:`terrell.physics.boost` for use inside the fused render loop.

Same formulas and symbols as the vectorised numpy core (DESIGN.md §3); they take one unit view
direction (dx, dy, dz) and the observer velocity (beta_x, beta_y, beta_z) with its precomputed
``gamma``, and do no validation (the public boundary has validated everything already).
Tests check them against the numpy versions.
"""

from __future__ import annotations

import numba

__all__ = ["rest_direction_scalar", "doppler_factor_scalar"]


@numba.njit(cache=True, fastmath=False, inline="always")
def rest_direction_scalar(dx, dy, dz, beta_x, beta_y, beta_z, gamma):
    """Observer-frame view direction d' → object-frame view direction d (DESIGN.md §3)."""
    beta_dot_d = beta_x * dx + beta_y * dy + beta_z * dz
    # (γ−1)/β² = γ²/(γ+1), so β = 0 needs no special case.
    k = gamma * gamma / (gamma + 1.0) * beta_dot_d - gamma
    inv = 1.0 / (gamma * (1.0 - beta_dot_d))
    rx = (dx + k * beta_x) * inv
    ry = (dy + k * beta_y) * inv
    rz = (dz + k * beta_z) * inv
    return rx, ry, rz


@numba.njit(cache=True, fastmath=False, inline="always")
def doppler_factor_scalar(dx, dy, dz, beta_x, beta_y, beta_z, gamma):
    """D = λ_observed/λ_rest = γ (1 − β·d') for an observer-frame view direction d'."""
    return gamma * (1.0 - (beta_x * dx + beta_y * dy + beta_z * dz))
