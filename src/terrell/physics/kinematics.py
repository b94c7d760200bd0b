"""Kinematics of a relativistic camera moving along a straight path, for films.

Conventions (``docs/design.md`` §1, §5): the object frame S is the frame of the photographed world;
the camera moves along a fixed direction of S with speed β = v/c ≥ 0. A motion is a function of the
camera's *proper time* τ (what its clock, and so the film, records); for each τ it gives the coordinate
time t in S, the distance x travelled along the path in S since τ = 0, the speed β, the Lorentz factor
γ and the rapidity η = artanh β. A film is sampled at equal steps of proper time (:func:`frame_times`).

All motions here have piecewise-constant proper acceleration α, i.e. a rapidity that is piecewise
linear in τ, dη/dτ = α/c, and

    dt/dτ = γ = cosh η,    dx/dτ = γβc = c sinh η.

Over a piece from τ₀ to τ₁ = τ₀ + Δτ with rapidities η₀ → η₁ these integrate in closed form; with the
mean m = (η₀ + η₁)/2 and half-difference h = (η₁ − η₀)/2,

    Δt = (c/α)(sinh η₁ − sinh η₀) = Δτ · cosh m · sinh h / h,
    Δx = (c²/α)(cosh η₁ − cosh η₀) = c Δτ · sinh m · sinh h / h,

the product forms used here: they neither divide by α (α = 0 is uniform motion, sinh h / h → 1) nor
cancel when η₀ ≈ η₁, and from rest (η₀ = 0) they are x = (c²/α) · 2 sinh²(η/2) rather than the
cancelling (c²/α)(cosh η − 1), accurate to rounding also at ατ/c ~ 1e-8 (walking-speed footage with the
true speed of light). Hyperbolic motion from rest (Rindler §3.8) is the special case

    η = ατ/c,  β = tanh η,  γ = cosh η,  x = (c²/α)(cosh η − 1),  t = (c/α) sinh η,

whose world line is the hyperbola (x + c²/α)² − (ct)² = (c²/α)².

The speed of light is a parameter of every motion (``speed_of_light``, m/s, default
:data:`terrell.constants.SPEED_OF_LIGHT_M_S`): a small value, say 3 m/s, makes walking-speed footage relativistic, the
"slower speed of light" idea of docs/design.md §5.

Range: rapidities beyond ~710 overflow float64 (γ = cosh η > 1.8e308) and give γ, t, x = inf; β then
rounds to exactly 1.0 long before (η ≳ 19), so use ``gamma``/``rapidity`` rather than recomputing γ
from ``beta`` at extreme speeds.

References: Rindler, *Relativity: Special, General, and Cosmological* (2nd ed., 2006) §3.8
(hyperbolic motion); Rau, Weiskopf & Ruder, *Special Relativity in
Virtual Reality*, in Mathematical Visualization (Springer, 1998) — films of an accelerated observer;
``docs/design.md`` §5.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.constants import SPEED_OF_LIGHT_M_S

__all__ = [
    "HyperbolicMotion",
    "KeyframedMotion",
    "Motion",
    "State",
    "UniformMotion",
    "frame_times",
    "proper_acceleration_for",
]


@dataclass(frozen=True, eq=False)
class State:
    """The camera's kinematic state at a set of proper times; all arrays have the shape of ``tau_s``.

    Attributes
    ----------
    tau_s : ndarray
        Proper time τ of the camera since the start of the motion, s, ≥ 0.
    t_s : ndarray
        Coordinate time t in the object frame S since the start, s, t ≥ τ.
    x_m : ndarray
        Distance travelled along the path in the object frame S since the start, m, 0 ≤ x ≤ ct.
    beta : ndarray
        Speed β = v/c in [0, 1] (exactly 1.0 only where float64 rounds tanh η to 1, η ≳ 19).
    gamma : ndarray
        Lorentz factor γ = cosh η ≥ 1 (inf beyond η ≈ 710).
    rapidity : ndarray
        Rapidity η = artanh β ≥ 0, dimensionless.

    Notes
    -----
    Compared by identity (``eq=False``): the fields are arrays.
    """

    tau_s: NDArray[np.float64]
    t_s: NDArray[np.float64]
    x_m: NDArray[np.float64]
    beta: NDArray[np.float64]
    gamma: NDArray[np.float64]
    rapidity: NDArray[np.float64]

    def __post_init__(self) -> None:
        # numpy returns scalars from 0-d arithmetic; keep every field an ndarray of float64.
        for name in ("tau_s", "t_s", "x_m", "beta", "gamma", "rapidity"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=np.float64))


@runtime_checkable
class Motion(Protocol):
    """What a film needs of a camera motion: its speed of light and its state at proper times."""

    @property
    def speed_of_light(self) -> float:
        """Speed of light c used by this motion, m/s."""
        ...

    def evaluate(self, tau_s: ArrayLike) -> State:
        """The camera's state at proper times ``tau_s`` (s, ≥ 0, finite, any shape)."""
        ...


@dataclass(frozen=True)
class UniformMotion:
    """Motion at constant speed from the start: t = γτ, x = γβcτ (docs/design.md §5).

    Parameters
    ----------
    beta : float
        Speed β = v/c in [0, 1). The state reports this β exactly.
    speed_of_light : float, optional
        c in m/s, positive and finite; default :data:`terrell.constants.SPEED_OF_LIGHT_M_S`.
    """

    beta: float
    speed_of_light: float = SPEED_OF_LIGHT_M_S

    def __post_init__(self) -> None:
        object.__setattr__(self, "beta", _as_speed_scalar(self.beta, "beta"))
        object.__setattr__(self, "speed_of_light", _as_speed_of_light(self.speed_of_light))

    def evaluate(self, tau_s: ArrayLike) -> State:
        """The state at proper times ``tau_s``.

        Parameters
        ----------
        tau_s : array_like
            Proper times τ, s, finite and ≥ 0, any shape.

        Returns
        -------
        State
            Arrays of the shape of ``tau_s``.
        """
        tau = _as_proper_times(tau_s)
        beta = self.beta
        # 1/sqrt((1−β)(1+β)) keeps precision near β = 1, where 1 − β² cancels.
        gamma = 1.0 / math.sqrt((1.0 - beta) * (1.0 + beta))
        return State(
            tau_s=tau,
            t_s=gamma * tau,
            x_m=(gamma * beta * self.speed_of_light) * tau,
            beta=np.full_like(tau, beta),
            gamma=np.full_like(tau, gamma),
            rapidity=np.full_like(tau, math.atanh(beta)),
        )


@dataclass(frozen=True)
class HyperbolicMotion:
    """Constant proper acceleration from rest (hyperbolic motion), optionally up to a cruise speed.

    For τ ≤ τ_c: η = ατ/c, β = tanh η, γ = cosh η, x = (c²/α)(cosh η − 1), t = (c/α) sinh η
    (Rindler §3.8). With ``cruise_beta`` = β_c the acceleration stops when β reaches β_c, at
    τ_c = c·artanh(β_c)/α, and the camera moves uniformly at β_c afterwards; t, x and β are continuous
    there (and so are dt/dτ = γ and dx/dτ = γβc). Without it, τ_c = ∞.

    Parameters
    ----------
    proper_acceleration_m_s2 : float
        Proper acceleration α (felt by the camera), m/s², positive and finite.
        See :func:`proper_acceleration_for` to reach a given speed in a given proper time.
    cruise_beta : float or None, optional
        Final cruise speed β_c in [0, 1), or None (default) to accelerate for ever.
    speed_of_light : float, optional
        c in m/s, positive and finite; default :data:`terrell.constants.SPEED_OF_LIGHT_M_S`.
    """

    proper_acceleration_m_s2: float
    cruise_beta: float | None = None
    speed_of_light: float = SPEED_OF_LIGHT_M_S

    def __post_init__(self) -> None:
        alpha = _as_real_scalar(self.proper_acceleration_m_s2, "proper_acceleration_m_s2")
        if not alpha > 0.0:
            raise ValueError(
                "proper_acceleration_m_s2 must be positive (motion starts from rest; use "
                f"KeyframedMotion to brake), got {alpha!r}"
            )
        object.__setattr__(self, "proper_acceleration_m_s2", alpha)
        if self.cruise_beta is not None:
            object.__setattr__(self, "cruise_beta", _as_speed_scalar(self.cruise_beta, "cruise_beta"))
        object.__setattr__(self, "speed_of_light", _as_speed_of_light(self.speed_of_light))

    @property
    def cruise_proper_time_s(self) -> float:
        """Proper time τ_c = c·artanh(β_c)/α at which cruising starts, s (inf without a cruise speed)."""
        if self.cruise_beta is None:
            return math.inf
        return self.speed_of_light * math.atanh(self.cruise_beta) / self.proper_acceleration_m_s2

    def evaluate(self, tau_s: ArrayLike) -> State:
        """The state at proper times ``tau_s``.

        Parameters
        ----------
        tau_s : array_like
            Proper times τ, s, finite and ≥ 0, any shape.

        Returns
        -------
        State
            Arrays of the shape of ``tau_s``.
        """
        tau = _as_proper_times(tau_s)
        slope = self.proper_acceleration_m_s2 / self.speed_of_light
        if self.cruise_beta is None:
            knots_tau = np.zeros(1)
            knots_eta = np.zeros(1)
            slopes = np.array([slope])
        else:
            knots_tau = np.array([0.0, self.cruise_proper_time_s])
            knots_eta = np.array([0.0, math.atanh(self.cruise_beta)])
            slopes = np.array([slope, 0.0])
        return _evaluate_piecewise(tau, knots_tau, knots_eta, slopes, self.speed_of_light)


@dataclass(frozen=True)
class KeyframedMotion:
    """Speed given at keyframes of proper time, with constant proper acceleration in between.

    Between consecutive keyframes (τ_k, β_k) and (τ_{k+1}, β_{k+1}) the rapidity is linear in τ, i.e.
    the proper acceleration is constant, α_k = c (η_{k+1} − η_k)/(τ_{k+1} − τ_k): positive to speed up,
    negative to brake, zero for a uniform piece. t and x follow in closed form per piece (module
    docstring), summed over the pieces before. After the last keyframe the motion is uniform at the last
    β. Rapidities add along a straight line, so two pieces of accelerations α₁, α₂ and durations Δτ₁,
    Δτ₂ from rest end at β = tanh(α₁Δτ₁/c + α₂Δτ₂/c), the collinear velocity-addition law.

    Parameters
    ----------
    tau_s : sequence of float
        Keyframe proper times, s: finite, strictly increasing, the first exactly 0. One keyframe gives
        uniform motion.
    beta : sequence of float
        Speeds β at the keyframes, each in [0, 1), as many as ``tau_s``.
    speed_of_light : float, optional
        c in m/s, positive and finite; default :data:`terrell.constants.SPEED_OF_LIGHT_M_S`.

    Notes
    -----
    The keyframes are stored as tuples of floats, so the object is immutable and hashable.
    """

    tau_s: tuple[float, ...]
    beta: tuple[float, ...]
    speed_of_light: float = SPEED_OF_LIGHT_M_S

    def __post_init__(self) -> None:
        times = _as_real_vector(self.tau_s, "tau_s")
        speeds = _as_real_vector(self.beta, "beta")
        if times.size == 0:
            raise ValueError("tau_s must hold at least one keyframe time, got none")
        if speeds.shape != times.shape:
            raise ValueError(
                f"beta must have one speed per keyframe time: tau_s has {times.size}, beta has {speeds.size}"
            )
        if times[0] != 0.0:
            raise ValueError(f"tau_s must start at proper time 0 (the start of the motion), got {float(times[0])!r}")
        steps = np.diff(times)
        if np.any(steps <= 0.0):
            k = int(np.argmax(steps <= 0.0))
            raise ValueError(
                f"tau_s must be strictly increasing, got tau_s[{k}] = {float(times[k])!r} "
                f"followed by tau_s[{k + 1}] = {float(times[k + 1])!r}"
            )
        if np.any((speeds < 0.0) | (speeds >= 1.0)):
            k = int(np.argmax((speeds < 0.0) | (speeds >= 1.0)))
            raise ValueError(f"beta must be in [0, 1) (a speed in units of c), got beta[{k}] = {float(speeds[k])!r}")
        object.__setattr__(self, "tau_s", tuple(float(v) for v in times))
        object.__setattr__(self, "beta", tuple(float(v) for v in speeds))
        object.__setattr__(self, "speed_of_light", _as_speed_of_light(self.speed_of_light))

    @property
    def proper_accelerations_m_s2(self) -> NDArray[np.float64]:
        """Proper acceleration of each piece between keyframes, m/s² (length: keyframes − 1)."""
        eta = np.arctanh(np.asarray(self.beta))
        return self.speed_of_light * np.diff(eta) / np.diff(np.asarray(self.tau_s))

    def evaluate(self, tau_s: ArrayLike) -> State:
        """The state at proper times ``tau_s``.

        Parameters
        ----------
        tau_s : array_like
            Proper times τ, s, finite and ≥ 0, any shape; after the last keyframe the motion is uniform.

        Returns
        -------
        State
            Arrays of the shape of ``tau_s``.
        """
        tau = _as_proper_times(tau_s)
        knots_tau = np.asarray(self.tau_s, dtype=np.float64)
        knots_eta = np.arctanh(np.asarray(self.beta, dtype=np.float64))
        slopes = np.append(np.diff(knots_eta) / np.diff(knots_tau), 0.0)
        return _evaluate_piecewise(tau, knots_tau, knots_eta, slopes, self.speed_of_light)


def proper_acceleration_for(beta_final: float, tau_s: float, speed_of_light: float = SPEED_OF_LIGHT_M_S) -> float:
    """Proper acceleration that takes a camera from rest to ``beta_final`` in proper time ``tau_s``.

    α = c·artanh(β)/τ, e.g. β = 0.99 in 10 s: α ≈ 7.9e7 m/s² (with the true c).

    Parameters
    ----------
    beta_final : float
        Speed to reach, in (0, 1).
    tau_s : float
        Proper time to reach it, s, positive and finite.
    speed_of_light : float, optional
        c in m/s, positive and finite; default :data:`terrell.constants.SPEED_OF_LIGHT_M_S`.

    Returns
    -------
    float
        α in m/s², positive.
    """
    beta = _as_speed_scalar(beta_final, "beta_final")
    if beta == 0.0:
        raise ValueError("beta_final must be in (0, 1): reaching beta_final = 0 from rest needs no acceleration")
    duration = _as_positive_scalar(tau_s, "tau_s")
    c = _as_speed_of_light(speed_of_light)
    return c * math.atanh(beta) / duration


def frame_times(duration_s: float, fps: float) -> NDArray[np.float64]:
    """Proper times of the frames of a film: k/fps for k = 0 … N − 1, N = round(duration·fps).

    Parameters
    ----------
    duration_s : float
        Length of the film in the camera's proper time, s, positive and finite.
    fps : float
        Frames per second of proper time, positive and finite; may be fractional (30000/1001).

    Returns
    -------
    ndarray, shape (N,)
        Proper times, s, starting at 0. N rounds half up.

    Raises
    ------
    ValueError
        If an argument is not positive and finite, or duration·fps rounds to no frame.
    """
    duration = _as_positive_scalar(duration_s, "duration_s")
    rate = _as_positive_scalar(fps, "fps")
    count = math.floor(duration * rate + 0.5)
    if count < 1:
        raise ValueError(
            f"duration_s * fps must be at least 0.5 frame, got duration_s = {duration!r} and fps = {rate!r}"
        )
    return np.arange(count, dtype=np.float64) / rate


# --------------------------------------------------------------------------------------------------
# Closed-form pieces
# --------------------------------------------------------------------------------------------------


def _sinhc(h: NDArray[np.float64]) -> NDArray[np.float64]:
    """sinh(h)/h with the limit 1 at h = 0 (accurate for tiny h: sinh keeps relative precision)."""
    zero = h == 0.0
    safe = np.where(zero, 1.0, h)
    return np.where(zero, 1.0, np.sinh(safe) / safe)


def _piece(
    eta0: NDArray[np.float64], eta1: NDArray[np.float64], dtau: NDArray[np.float64], c: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Δt, Δx over a piece of linear rapidity η₀ → η₁ lasting Δτ (module docstring)."""
    mean = 0.5 * (eta0 + eta1)
    factor = dtau * _sinhc(0.5 * (eta1 - eta0))
    return factor * np.cosh(mean), c * factor * np.sinh(mean)


def _evaluate_piecewise(
    tau: NDArray[np.float64],
    knots_tau: NDArray[np.float64],
    knots_eta: NDArray[np.float64],
    slopes: NDArray[np.float64],
    c: float,
) -> State:
    """State of a motion whose rapidity is η_k + s_k (τ − τ_k) on [τ_k, τ_{k+1}) (last piece open).

    ``knots_tau[0]`` is 0 and ``slopes[k]`` = α_k/c, 1/s; the rapidity is continuous at the knots.
    """
    with np.errstate(over="ignore"):
        # t and x at the knots: running sums of the closed-form pieces.
        dt_knots, dx_knots = _piece(knots_eta[:-1], knots_eta[1:], np.diff(knots_tau), c)
        t_knots = np.concatenate(([0.0], np.cumsum(dt_knots)))
        x_knots = np.concatenate(([0.0], np.cumsum(dx_knots)))

        k = np.clip(np.searchsorted(knots_tau, tau, side="right") - 1, 0, knots_tau.size - 1)
        dtau = tau - knots_tau[k]
        eta0 = knots_eta[k]
        eta = eta0 + slopes[k] * dtau
        dt, dx = _piece(eta0, eta, dtau, c)
        return State(
            tau_s=tau,
            t_s=t_knots[k] + dt,
            x_m=x_knots[k] + dx,
            beta=np.tanh(eta),
            gamma=np.cosh(eta),
            rapidity=eta,
        )


# --------------------------------------------------------------------------------------------------
# Validation at the public boundary
# --------------------------------------------------------------------------------------------------


def _as_real_scalar(value: object, name: str) -> float:
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        value = value.item()
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    result = float(value)
    if not math.isfinite(result):
        raise ValueError(f"{name} must be finite, got {result!r}")
    return result


def _as_positive_scalar(value: object, name: str) -> float:
    result = _as_real_scalar(value, name)
    if not result > 0.0:
        raise ValueError(f"{name} must be positive, got {result!r}")
    return result


def _as_speed_of_light(value: object) -> float:
    return _as_positive_scalar(value, "speed_of_light")


def _as_speed_scalar(value: object, name: str) -> float:
    result = _as_real_scalar(value, name)
    if not 0.0 <= result < 1.0:
        raise ValueError(f"{name} must be in [0, 1) (a speed in units of c), got {result!r}")
    return result


def _as_real_array(value: object, name: str) -> NDArray[np.float64]:
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nesting, unconvertible objects
        raise TypeError(f"{name} must be a real number or array of real numbers, got {type(value).__name__}") from exc
    if arr.dtype.kind not in "iuf":
        raise TypeError(
            f"{name} must be a real number or array of real numbers, got {type(value).__name__} of dtype {arr.dtype}"
        )
    arr = arr.astype(np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr


def _as_real_vector(value: object, name: str) -> NDArray[np.float64]:
    arr = _as_real_array(value, name)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D sequence of keyframe values, got shape {arr.shape}")
    return arr


def _as_proper_times(value: object) -> NDArray[np.float64]:
    arr = _as_real_array(value, "tau_s")
    if np.any(arr < 0.0):
        raise ValueError(f"tau_s must be >= 0 (proper time since the start), got min {float(arr.min())!r}")
    return arr
