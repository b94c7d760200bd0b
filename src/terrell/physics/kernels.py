"""Scalar, compiled twins of :mod:`terrell.physics.boost` for use inside the fused render loop.

Same physics as the vectorised numpy core (docs/design.md §3), written so that no step cancels at
any speed: the observer's motion comes as its unit direction n = (nx, ny, nz), the speed β, 1 − β
(given, not recomputed: exact from a rapidity, 1 − tanh η = 2/(e^{2η} + 1), or from a float β ≥ ½ by
Sterbenz's lemma) and γ. With c = n·d' and u = 1 − c = ‖d' − n‖²/2 (no cancellation ahead, where c
is near 1)::

    1 − β·d' = (1 − β) + β u,        D = γ (1 − β·d'),
    d_∥ = (c − β)/(1 − β·d') = ((1 − β) − u)/(1 − β·d'),      d_⊥ = d'_⊥ / (γ (1 − β·d')),

so D ahead is γ(1 − β) = e^{−η} and behind γ(1 + β) = e^{η} to rounding, at any rapidity. They take
one unit view direction (dx, dy, dz) and do no validation (the public boundary has validated
everything already). Tests check them against the numpy versions and the closed forms.
"""

from __future__ import annotations

import numba

from terrell.jit import INLINE, LOOP

__all__ = [
    "rest_direction_scalar",
    "rest_direction_differential_scalar",
    "doppler_factor_scalar",
    "rest_directions",
    "doppler_factors",
]


@numba.njit(fastmath=False, **INLINE)
def _one_minus_cos(dx, dy, dz, nx, ny, nz):
    """1 − n·d for unit n and d, as |d − n|²/2: exact where they nearly coincide."""
    ex = dx - nx
    ey = dy - ny
    ez = dz - nz
    return 0.5 * (ex * ex + ey * ey + ez * ez)


@numba.njit(fastmath=False, **INLINE)
def rest_direction_scalar(dx, dy, dz, nx, ny, nz, beta, one_minus_beta, gamma):
    """Observer-frame view direction d' → object-frame view direction d (docs/design.md §3)."""
    u = _one_minus_cos(dx, dy, dz, nx, ny, nz)
    c = 1.0 - u
    # 1 − β·d', with neither term cancelling.
    q = one_minus_beta + beta * u
    along = (one_minus_beta - u) / q
    across = 1.0 / (gamma * q)
    rx = (dx - c * nx) * across + along * nx
    ry = (dy - c * ny) * across + along * ny
    rz = (dz - c * nz) * across + along * nz
    return rx, ry, rz


@numba.njit(fastmath=False, **INLINE)
def doppler_factor_scalar(dx, dy, dz, nx, ny, nz, beta, one_minus_beta, gamma):
    """D = λ_observed/λ_rest = γ (1 − β·d') for an observer-frame view direction d'."""
    return gamma * (one_minus_beta + beta * _one_minus_cos(dx, dy, dz, nx, ny, nz))


@numba.njit(fastmath=False, **INLINE)
def rest_direction_differential_scalar(dx, dy, dz, rx, ry, rz, ex, ey, ez, nx, ny, nz, beta, one_minus_beta, gamma):
    """Change of the object-frame direction r = rest_direction(d') for a small change e of d'.

    The exact Jacobian of the map in docs/design.md §3 applied to e (the renderer's pixel footprint).
    With q = 1 − β·d', differentiating r = (d' + (γ²/(γ+1) β·d' − γ) β) / (γ q) gives
    ∂r = [e + (γ − 1)(n·e) n + γβ (n·e) r] / (γ q); split into parts across and along n (using
    1 + β r_∥ = 1/(γ² q)) it is a sum of terms that never cancel:

        ∂r = e_⊥/(γ q) + β (n·e) d'_⊥/(γ q²) + (n·e)/(γ² q²) n.

    ``(rx, ry, rz)`` is the already computed r (unused: the split form needs only d'); e is a tangent
    change (e·d' = 0), as the derivative of a unit ray is.
    """
    u = _one_minus_cos(dx, dy, dz, nx, ny, nz)
    c = 1.0 - u
    q = one_minus_beta + beta * u
    ne = nx * ex + ny * ey + nz * ez
    inv = 1.0 / (gamma * q)
    k = beta * ne * inv / q
    m = ne * inv * inv
    px = (ex - ne * nx) * inv + k * (dx - c * nx) + m * nx
    py = (ey - ne * ny) * inv + k * (dy - c * ny) + m * ny
    pz = (ez - ne * nz) * inv + k * (dz - c * nz) + m * nz
    return px, py, pz


# The public maps of terrell.physics.boost, over arrays: these very scalar functions, so that the API
# and the render loop agree value for value at any rapidity.


@numba.njit(**LOOP)
def rest_directions(directions, motions, out):
    """:func:`rest_direction_scalar` of each unit direction row (n, 3) with its motion row (n, 6: n_x,
    n_y, n_z, β, 1 − β, γ), into ``out`` (n, 3)."""
    for k in range(directions.shape[0]):
        m = motions[k]
        rx, ry, rz = rest_direction_scalar(
            directions[k, 0], directions[k, 1], directions[k, 2], m[0], m[1], m[2], m[3], m[4], m[5]
        )
        out[k, 0] = rx
        out[k, 1] = ry
        out[k, 2] = rz


@numba.njit(**LOOP)
def doppler_factors(directions, motions, out):
    """:func:`doppler_factor_scalar` of each unit direction row (n, 3) with its motion row (n, 6), into
    ``out`` (n, 1)."""
    for k in range(directions.shape[0]):
        m = motions[k]
        out[k, 0] = doppler_factor_scalar(
            directions[k, 0], directions[k, 1], directions[k, 2], m[0], m[1], m[2], m[3], m[4], m[5]
        )
