"""Scalar, compiled twins of :mod:`terrell.physics.boost` for use inside the fused render loop.

Same formulas and symbols as the vectorised numpy core (docs/design.md §3); they take one unit view
direction (dx, dy, dz) and the observer velocity (beta_x, beta_y, beta_z) with its precomputed
``gamma``, and do no validation (the public boundary has validated everything already).
Tests check them against the numpy versions.
"""

from __future__ import annotations

import numba

from terrell.jit import INLINE

__all__ = ["rest_direction_scalar", "rest_direction_differential_scalar", "doppler_factor_scalar"]


@numba.njit(fastmath=False, **INLINE)
def rest_direction_scalar(dx, dy, dz, beta_x, beta_y, beta_z, gamma):
    """Observer-frame view direction d' → object-frame view direction d (docs/design.md §3)."""
    beta_dot_d = beta_x * dx + beta_y * dy + beta_z * dz
    # (γ−1)/β² = γ²/(γ+1), so β = 0 needs no special case.
    k = gamma * gamma / (gamma + 1.0) * beta_dot_d - gamma
    inv = 1.0 / (gamma * (1.0 - beta_dot_d))
    rx = (dx + k * beta_x) * inv
    ry = (dy + k * beta_y) * inv
    rz = (dz + k * beta_z) * inv
    return rx, ry, rz


@numba.njit(fastmath=False, **INLINE)
def doppler_factor_scalar(dx, dy, dz, beta_x, beta_y, beta_z, gamma):
    """D = λ_observed/λ_rest = γ (1 − β·d') for an observer-frame view direction d'."""
    return gamma * (1.0 - (beta_x * dx + beta_y * dy + beta_z * dz))


@numba.njit(fastmath=False, **INLINE)
def rest_direction_differential_scalar(dx, dy, dz, rx, ry, rz, ex, ey, ez, beta_x, beta_y, beta_z, gamma):
    """Change of the object-frame direction r = rest_direction(d') for a small change e of d'.

    The exact Jacobian of the map in docs/design.md §3 applied to e (the renderer's pixel footprint):
    with b = β·d' and δ = β·e,

        ∂r = [e + γ²/(γ+1) δ β + γ δ r] / (γ (1 − b)),

    from differentiating r = (d' + (γ²/(γ+1) b − γ) β) / (γ (1 − b)). ``(rx, ry, rz)`` is the already
    computed r; e is a tangent change (e·d' = 0), as the derivative of a unit ray is.
    """
    beta_dot_d = beta_x * dx + beta_y * dy + beta_z * dz
    delta = beta_x * ex + beta_y * ey + beta_z * ez
    inv = 1.0 / (gamma * (1.0 - beta_dot_d))
    k = gamma * gamma / (gamma + 1.0) * delta
    m = gamma * delta
    return (ex + k * beta_x + m * rx) * inv, (ey + k * beta_y + m * ry) * inv, (ez + k * beta_z + m * rz) * inv
