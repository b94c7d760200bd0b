"""Aberration and Doppler factor of light for an observer moving with velocity beta.

Conventions (``docs/design.md`` §1, §3): the object frame S is the frame of the photographed world;
the observer frame S' moves with velocity **β** = v/c (a 3-vector in S, |β| < 1) with axes parallel to
S. Directions are *view directions* (from the camera towards what is seen); light propagates along
the opposite direction. With γ = 1/√(1−β²) and d' a view direction in S':

* aberration, observer → object frame (what a renderer needs per output pixel)::

      d = [ d' + ((γ−1)(β̂·d') − γβ) β̂ ] / ( γ (1 − β·d') )

  written here without β̂ as ``d = [d' + (γ²/(γ+1) (β·d') − γ) β] / (γ (1 − β·d'))`` so that
  β = 0 needs no special case; the inverse map is the same formula with β → −β;
* Doppler factor, the ratio of observed to rest wavelength λ'/λ::

      D = γ (1 − β·d') = 1 / (γ (1 + β·d)).

References: Weiskopf, Kobras & Ruder (IEEE Visualization 2000), Eq. 1–4; Rindler, *Relativity:
Special, General, and Cosmological* (2006) §4.3–4.4 for the velocity-addition law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.options import check_rapidity
from terrell.physics.kernels import doppler_factors, rest_directions

__all__ = [
    "Velocity",
    "as_velocity",
    "compose_velocities",
    "doppler_factor",
    "lorentz_factor",
    "observed_direction",
    "rapidity",
    "rest_direction",
    "speed_from_rapidity",
]


@dataclass(frozen=True)
class Velocity:
    """An observer's velocity kept exact at any speed: its unit direction n and its rapidity η ≥ 0.

    A float β rounds to exactly 1 from η ≈ 19 on, and γ = 1/√(1 − β²) and D = γ(1 ∓ β) computed from
    it lose precision long before (relative error ~ε e^{2η}). From η the quantities a render needs are
    exact to rounding: β = tanh η, γ = cosh η, 1 − β = 2/(e^{2η} + 1) and the Doppler factors ahead and
    behind, e^{∓η} (docs/design.md §3). Make one with :meth:`from_rapidity` or :meth:`from_beta`.
    """

    #: Unit direction of motion in the object frame (any unit vector at rest).
    direction: tuple[float, float, float]
    #: Rapidity η = artanh |β|, in [0, terrell.options.MAX_RAPIDITY].
    rapidity: float

    def __post_init__(self) -> None:
        n = _as_directions(self.direction, "direction").reshape(-1)
        if n.shape != (3,):
            raise ValueError(f"direction must be one 3-vector, got {self.direction!r}")
        object.__setattr__(self, "direction", tuple(float(c) for c in n))
        object.__setattr__(self, "rapidity", check_rapidity("rapidity", self.rapidity))

    @classmethod
    def from_rapidity(cls, rapidity: float, direction: ArrayLike = (0.0, 0.0, 1.0)) -> Velocity:
        """Rapidity η ≥ 0 along ``direction`` (normalised here)."""
        # Any length here: __post_init__ checks that it is one 3-vector, and says so if not.
        components = cast(tuple[float, float, float], tuple(np.asarray(direction, dtype=np.float64).reshape(-1)))
        return cls(components, rapidity)

    @classmethod
    def from_beta(cls, beta: ArrayLike) -> Velocity:
        """A velocity 3-vector β (units of c, |β| < 1): its direction and η = artanh |β|."""
        vector = as_velocity(beta, "beta").reshape(-1)
        if vector.shape != (3,):
            raise ValueError(f"beta must be one velocity 3-vector, got shape {np.shape(beta)}")
        speed = float(np.sqrt(vector @ vector))
        if speed == 0.0:
            return cls((0.0, 0.0, 1.0), 0.0)
        return cls(tuple(vector / speed), math.atanh(speed))

    @property
    def speed(self) -> float:
        """β = tanh η (rounds to 1.0 from η ≈ 19: use the other properties there)."""
        return math.tanh(self.rapidity)

    @property
    def one_minus_speed(self) -> float:
        """1 − β = 2/(e^{2η} + 1) = 2 e^{−2η}/(1 + e^{−2η}), without cancellation."""
        small = math.exp(-2.0 * self.rapidity)
        return 2.0 * small / (1.0 + small)

    @property
    def gamma(self) -> float:
        """γ = cosh η."""
        return math.cosh(self.rapidity)

    @property
    def vector(self) -> NDArray[np.float64]:
        """β as a 3-vector, tanh η · n (its length may round to 1 at extreme rapidity)."""
        return self.speed * np.array(self.direction)

    @property
    def doppler_range(self) -> tuple[float, float]:
        """The Doppler factors D = γ(1 − β cos θ) ahead and behind: (e^{−η}, e^{η})."""
        return math.exp(-self.rapidity), math.exp(self.rapidity)

    @property
    def kernel_motion(self) -> NDArray[np.float64]:
        """The motion as the compiled loops read it: (n_x, n_y, n_z, β, 1 − β), both exact from η."""
        return np.array([*self.direction, self.speed, self.one_minus_speed], dtype=np.float64)


def lorentz_factor(speed: ArrayLike) -> NDArray[np.float64]:
    """Lorentz factor γ = 1/√(1−β²) of a speed.

    Parameters
    ----------
    speed : array_like
        Speed β = |v|/c, dimensionless, in [0, 1) (negative values are allowed and give the same γ).

    Returns
    -------
    ndarray
        γ ≥ 1, same shape as ``speed``.
    """
    beta = _as_speed(speed, "speed")
    # 1/sqrt((1-β)(1+β)) keeps precision for β close to 1, where 1 - β² cancels.
    return 1.0 / np.sqrt((1.0 - beta) * (1.0 + beta))


def rapidity(speed: ArrayLike) -> NDArray[np.float64]:
    """Rapidity η = artanh β, which adds linearly for collinear boosts.

    Parameters
    ----------
    speed : array_like
        Signed speed β in (−1, 1).

    Returns
    -------
    ndarray
        η, same shape as ``speed``.
    """
    return np.arctanh(_as_speed(speed, "speed"))


def speed_from_rapidity(eta: ArrayLike) -> NDArray[np.float64]:
    """Speed β = tanh η of a rapidity η (any finite real)."""
    try:
        eta_arr = np.asarray(eta, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"rapidity must be a real number or array of numbers, got {type(eta).__name__}") from exc
    if not np.all(np.isfinite(eta_arr)):
        raise ValueError("rapidity must be finite")
    return np.tanh(eta_arr)


def compose_velocities(beta_frame: ArrayLike, beta_in_frame: ArrayLike) -> NDArray[np.float64]:
    """Relativistic velocity addition.

    The velocity, in S, of a body that moves with ``beta_in_frame`` relative to a frame S' which
    itself moves with ``beta_frame`` relative to S (axes of S' parallel to S)::

        u = [ v + u'/γ_v + γ_v/(1+γ_v) (v·u') v ] / (1 + v·u')

    For collinear velocities this is (β₁ + β₂)/(1 + β₁β₂).

    Parameters
    ----------
    beta_frame, beta_in_frame : array_like, shape (..., 3)
        Velocities in units of c, each of magnitude < 1; they broadcast against each other.

    Returns
    -------
    ndarray, shape (..., 3)
        The composed velocity, of magnitude < 1.
    """
    v = as_velocity(beta_frame, "beta_frame")
    u = as_velocity(beta_in_frame, "beta_in_frame")
    gamma_v = _gamma_of_vector(v)[..., None]
    v_dot_u = np.sum(v * u, axis=-1, keepdims=True)
    return (v + u / gamma_v + gamma_v / (1.0 + gamma_v) * v_dot_u * v) / (1.0 + v_dot_u)


def rest_direction(observed: ArrayLike, beta: Velocity | ArrayLike) -> NDArray[np.float64]:
    """Object-frame view directions of light seen along ``observed`` by an observer moving with ``beta``.

    This is the aberration map observer → object frame, the map a renderer evaluates for each
    output pixel (docs/design.md §3).

    Parameters
    ----------
    observed : array_like, shape (..., 3)
        View directions d' in the observer frame S' (towards what is seen). Any non-zero length;
        they are normalised.
    beta : Velocity or array_like, shape (..., 3)
        The observer's velocity in S: a :class:`Velocity` (exact at any rapidity), or velocity
        3-vectors in units of c, |β| < 1, broadcasting against ``observed``.

    Returns
    -------
    ndarray, shape (..., 3)
        Unit view directions d in the object frame S: the render loop's own map
        (:func:`terrell.physics.kernels.rest_direction_scalar`, the split form of docs/design.md §3
        that cancels at no speed), value for value.

    Raises
    ------
    ValueError
        For a wrong shape, NaN/inf, a zero-length direction or |β| ≥ 1.
    """
    d_obs = _as_directions(observed, "observed")
    return _map(rest_directions, d_obs, _motions(beta, "beta"), 3)


def observed_direction(rest: ArrayLike, beta: Velocity | ArrayLike) -> NDArray[np.float64]:
    """Observer-frame view directions of light arriving from object-frame view directions ``rest``.

    The inverse of :func:`rest_direction` (object → observer frame); the same map as ERFA's ``ab``
    (stellar aberration) without its gravitational term.

    Parameters
    ----------
    rest : array_like, shape (..., 3)
        View directions d in the object frame S (any non-zero length; normalised).
    beta : Velocity or array_like, shape (..., 3)
        The observer's velocity in S, as for :func:`rest_direction`.

    Returns
    -------
    ndarray, shape (..., 3)
        Unit view directions d' in the observer frame S'.
    """
    d_rest = _as_directions(rest, "rest")
    # The inverse boost is the boost with −β (docs/design.md §3): the motion's direction reversed.
    motions = _motions(beta, "beta").copy()
    motions[..., :3] *= -1.0
    return _map(rest_directions, d_rest, motions, 3)


def doppler_factor(observed: ArrayLike, beta: Velocity | ArrayLike) -> NDArray[np.float64]:
    """Doppler factor D = λ_observed / λ_rest = γ (1 − β·d') of light seen along ``observed``.

    D < 1 ahead of the motion (blueshift), D > 1 behind (redshift); D = γ looking perpendicular to
    the motion in S'. Many texts use δ = 1/D instead.

    Parameters
    ----------
    observed : array_like, shape (..., 3)
        View directions d' in the observer frame (any non-zero length; normalised).
    beta : array_like, shape (..., 3)
        Observer velocity in S in units of c, |β| < 1.

    Returns
    -------
    ndarray, shape (...)
        D > 0, dimensionless.
    """
    d_obs = _as_directions(observed, "observed")
    return _map(doppler_factors, d_obs, _motions(beta, "beta"), 0)


#: Norms between these bounds are computed by plain squaring without overflow or loss of precision.
_SAFE_NORM_MIN = 1e-150
_SAFE_NORM_MAX = 1e150


def _motions(beta: Velocity | ArrayLike, name: str) -> NDArray[np.float64]:
    """The motion rows the compiled maps read, (..., 6): n_x, n_y, n_z, β, 1 − β, γ. A
    :class:`Velocity` gives them exact from its rapidity; velocity 3-vectors as exact as a float β
    allows (1 − β exact for β ≥ ½ by Sterbenz's lemma, γ = 1/√((1 − β)(1 + β)))."""
    if isinstance(beta, Velocity):
        return np.array([*beta.direction, beta.speed, beta.one_minus_speed, beta.gamma], dtype=np.float64)
    vectors = as_velocity(beta, name)
    speed = np.sqrt(np.sum(vectors * vectors, axis=-1))
    moving = speed > 0.0
    # At rest any direction will do: the map is the identity and D = 1.
    direction = np.where(
        moving[..., None], vectors / np.where(moving, speed, 1.0)[..., None], np.array([0.0, 0.0, 1.0])
    )
    one_minus = 1.0 - speed
    gamma = 1.0 / np.sqrt(one_minus * (1.0 + speed))
    return np.concatenate([direction, speed[..., None], one_minus[..., None], gamma[..., None]], axis=-1)


def _map(loop, directions: NDArray[np.float64], motions: NDArray[np.float64], components: int) -> NDArray[np.float64]:
    """``loop`` (a compiled map of :mod:`terrell.physics.kernels`) over unit directions (..., 3) and
    motions (..., 6), broadcast against each other; (...) or (..., components) values."""
    shape = np.broadcast_shapes(directions.shape[:-1], motions.shape[:-1])
    d = np.ascontiguousarray(np.broadcast_to(directions, shape + (3,))).reshape(-1, 3)
    m = np.ascontiguousarray(np.broadcast_to(motions, shape + (6,))).reshape(-1, 6)
    out = np.empty((d.shape[0], max(components, 1)), dtype=np.float64)
    loop(d, m, out)
    return out.reshape(shape + ((components,) if components else ()))


def _gamma_of_vector(beta: NDArray[np.float64]) -> NDArray[np.float64]:
    beta_sq = np.sum(beta * beta, axis=-1)
    return 1.0 / np.sqrt(1.0 - beta_sq)


def _as_speed(speed: ArrayLike, name: str) -> NDArray[np.float64]:
    try:
        arr = np.asarray(speed, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a real number or array of numbers, got {type(speed).__name__}") from exc
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {speed!r}")
    if np.any(np.abs(arr) >= 1.0):
        raise ValueError(f"{name} must satisfy |beta| < 1 (a speed in units of c), got max {np.max(np.abs(arr))!r}")
    return arr


def as_velocity(beta: ArrayLike, name: str) -> NDArray[np.float64]:
    """``beta`` as float64 velocity 3-vector(s) (..., 3) in units of c, checked |β| < 1 (errors name ``name``)."""
    arr = _as_vectors(beta, name)
    speed_sq = np.sum(arr * arr, axis=-1)
    if np.any(speed_sq >= 1.0):
        raise ValueError(
            f"{name} must have magnitude |beta| < 1 (velocity in units of c), "
            f"got |beta| = {float(np.sqrt(np.max(speed_sq))):.6g}"
        )
    return arr


def _as_directions(direction: ArrayLike, name: str) -> NDArray[np.float64]:
    arr = _as_vectors(direction, name)
    largest = np.max(np.abs(arr), axis=-1, keepdims=True)
    if np.any(largest == 0.0):
        raise ValueError(f"{name} contains a zero-length direction; view directions must be non-zero 3-vectors")
    with np.errstate(over="ignore", under="ignore"):
        norm = np.sqrt(np.sum(arr * arr, axis=-1, keepdims=True))
    # Where squaring overflowed or lost precision, scale by the largest component first.
    extreme = ~((norm > _SAFE_NORM_MIN) & (norm < _SAFE_NORM_MAX))
    if np.any(extreme):
        scaled = arr / largest
        norm = np.where(extreme, largest * np.sqrt(np.sum(scaled * scaled, axis=-1, keepdims=True)), norm)
    return arr / norm


def _as_vectors(value: ArrayLike, name: str) -> NDArray[np.float64]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an array of real 3-vectors, got {type(value).__name__}") from exc
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr
