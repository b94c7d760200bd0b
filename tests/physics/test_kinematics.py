"""Kinematics of the film camera, :mod:`terrell.physics.kinematics`, against independent references.

Every expected value here comes from somewhere other than the closed forms under test:

* the world line of hyperbolic motion, the hyperbola (x + c²/α)² − (ct)² = (c²/α)² (Rindler §3.8),
  and the textbook forms β = tanh η, t = (c/α) sinh η, x = (c²/α)(cosh η − 1) from :mod:`math`;
* the defining differential equations dt/dτ = γ, dx/dτ = γβc, checked by central finite differences
  of the computed t(τ), x(τ) against the computed γ, β;
* numerical quadrature: τ = ∫ dt/γ and x = ∫ βc dt over coordinate time (numpy trapezoid), and
  t = ∫ cosh η dτ, x = ∫ c sinh η dτ by composite Simpson with η(τ) from :func:`numpy.interp`;
* Taylor series of the non-relativistic limit (x = ½ατ²(1 + η²/12 + …), t = τ(1 + η²/6 + …));
* the collinear velocity-addition law (β₁ + β₂)/(1 + β₁β₂), written out here.

Tolerances
----------
Closed-form comparisons allow a few ulps (``ROUNDING``, 1e-13 relative, i.e. ~500 ε: the formulas
chain a handful of transcendental calls and sums over ≤ 5 pieces). Finite differences use a step
h = 1e-4 of a scale on which η changes by O(1): truncation h²f'''/6 ~ 1e-9 relative, rounding
ε/h ~ 1e-12, allowed 1e-7. Quadrature on 20 001 points: trapezoid error ~ T h² max|f''|/12 ≲ 1e-9
relative here, allowed 1e-8; Simpson on 2 001 points per piece ~1e-13, allowed 1e-11.
"""

from __future__ import annotations

import dataclasses
import math
import re
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tolerances import EPS, FEW_ULPS, FLOAT32_ROUNDOFF, ROUNDOFF

from terrell.constants import SPEED_OF_LIGHT_M_S
from terrell.physics.boost import Velocity
from terrell.physics.kinematics import (
    HyperbolicMotion,
    KeyframedMotion,
    Motion,
    State,
    UniformMotion,
    frame_times,
    proper_acceleration_for,
)

#: float64 rounding of the motions' closed forms (cosh, sinh, sums over segments) at the scale of a few
#: seconds and metres: some hundreds of ulps.
ROUNDING = 1e-13
#: The finite differences' step in proper time, s.
FD_STEP = 1e-4
#: Finite differences with h = 1e-4: truncation ~h² f‴ and rounding ε/h ≈ 2e-12, relative.
FD_RTOL = 1e-7
#: The trapezoid rule over 20 001 points of 5 s: its O(h²) error.
TRAPEZOID_RTOL = 1e-8
#: Composite Simpson's rule per smooth piece: its O(h⁴) error.
SIMPSON_RTOL = 1e-11
#: The exact position after 100 s of 1 g against Newton's ½gτ²: the relativistic term η²/12 ≈ 9e-13
#: and float64 rounding.
NEWTON_LIMIT_RTOL = 1e-11
#: The jump of t and x across the cruise time over ±1e-9 s against the slope's 2e-9 γ: float64
#: rounding of t and x near τ_c (ε·t/2e-9 ≈ 1e-7 relative).
JUMP_RTOL = 1e-6
#: A central difference where γβc is near 0 (m/s): its rounding ε|x|/h ≈ 2e-11 m/s, with a margin.
FD_ATOL_M_S = 1e-9
#: t − t₀ and x − x₀ over a few seconds: the cancellation's rounding, ε times the values (~1e-15).
DIFFERENCE_ATOL = 1e-14

#: "Slower speed of light" for walking-speed footage, m/s.
SLOW_C = 3.0
#: Human walking speed, m/s.
WALKING_SPEED = 1.4
#: Standard gravity, m/s² — a gentle acceleration for the non-relativistic limit.
G0 = 9.80665


def word(name):
    return re.compile(rf"(?<![\w]){re.escape(name)}(?![\w])")


def motions_for_derivatives():
    """Motions at walking-speed c = 3 m/s where η changes by O(1) per second, with their knots."""
    keyed = KeyframedMotion((0.0, 1.0, 2.5, 3.0, 4.0), (0.0, 0.9, 0.9, 0.3, 0.6), speed_of_light=SLOW_C)
    return [
        pytest.param(UniformMotion(0.6, speed_of_light=SLOW_C), (), id="uniform"),
        pytest.param(HyperbolicMotion(3.0, speed_of_light=SLOW_C), (), id="hyperbolic"),
        pytest.param(
            HyperbolicMotion(3.0, cruise_beta=0.95, speed_of_light=SLOW_C),
            (SLOW_C * math.atanh(0.95) / 3.0,),
            id="hyperbolic-cruise",
        ),
        pytest.param(keyed, keyed.tau_s, id="keyframed"),
    ]


def simpson(f, a, b, n=2000):
    """Composite Simpson's rule of f over [a, b] with n (even) intervals."""
    x = np.linspace(a, b, n + 1)
    y = f(x)
    h = (b - a) / n
    return h / 3.0 * (y[0] + y[-1] + 4.0 * y[1:-1:2].sum() + 2.0 * y[2:-1:2].sum())


def collinear_addition(b1, b2):
    return (b1 + b2) / (1.0 + b1 * b2)


# --------------------------------------------------------------------------------------------------
# Constants, types, protocol
# --------------------------------------------------------------------------------------------------


def test_speed_of_light_is_the_si_value():
    assert SPEED_OF_LIGHT_M_S == 299_792_458.0
    assert UniformMotion(0.5).speed_of_light == SPEED_OF_LIGHT_M_S


@pytest.mark.parametrize(
    "motion",
    [UniformMotion(0.3), HyperbolicMotion(1.0), HyperbolicMotion(1.0, 0.5), KeyframedMotion((0.0, 1.0), (0.0, 0.5))],
    ids=repr,
)
def test_motions_follow_the_protocol_and_are_frozen(motion):
    assert isinstance(motion, Motion)
    state = motion.evaluate(np.zeros((2, 3)))
    assert isinstance(state, State)
    for field in dataclasses.fields(State):
        value = getattr(state, field.name)
        assert isinstance(value, np.ndarray) and value.dtype == np.float64 and value.shape == (2, 3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        motion.speed_of_light = 1.0
    hash(motion)


def test_scalar_proper_time_gives_zero_dimensional_arrays():
    state = HyperbolicMotion(1.0, 0.5, speed_of_light=SLOW_C).evaluate(0.25)
    for field in dataclasses.fields(State):
        assert np.shape(getattr(state, field.name)) == ()
        assert isinstance(getattr(state, field.name), np.ndarray)


def test_start_is_at_rest_at_the_origin():
    for motion in (HyperbolicMotion(5.0), KeyframedMotion((0.0, 2.0), (0.0, 0.9))):
        s = motion.evaluate(0.0)
        assert s.t_s == 0.0 and s.x_m == 0.0 and s.beta == 0.0 and s.gamma == 1.0 and s.rapidity == 0.0


# --------------------------------------------------------------------------------------------------
# Hyperbolic motion
# --------------------------------------------------------------------------------------------------

HYPERBOLIC_CASES = [
    pytest.param(G0, SPEED_OF_LIGHT_M_S, id="1g-true-c"),
    pytest.param(1.0, SLOW_C, id="walking-c"),
    pytest.param(1e9, SPEED_OF_LIGHT_M_S, id="violent"),
]


@pytest.mark.parametrize(("alpha", "c"), HYPERBOLIC_CASES)
def test_world_line_is_the_hyperbola(alpha, c):
    tau = np.linspace(0.0, 6.0 * c / alpha, 301)  # η from 0 to 6
    s = HyperbolicMotion(alpha, speed_of_light=c).evaluate(tau)
    big_x = s.x_m * alpha / c**2 + 1.0  # (x + c²/α)/(c²/α)
    big_t = s.t_s * alpha / c  # ct/(c²/α)
    # (X)² − (T)² = 1; both terms reach cosh²6 ≈ 4e4, so compare relative to them.
    np.testing.assert_allclose(big_x**2 - big_t**2, 1.0, rtol=0.0, atol=ROUNDING * np.max(big_x**2))
    assert np.all(big_x >= 1.0) and np.all(big_t >= 0.0)


@pytest.mark.parametrize(("alpha", "c"), HYPERBOLIC_CASES)
def test_hyperbolic_matches_textbook_forms(alpha, c):
    eta = np.linspace(0.05, 8.0, 160)  # where cosh η − 1 does not cancel
    s = HyperbolicMotion(alpha, speed_of_light=c).evaluate(eta * c / alpha)
    ref_x = [c * c / alpha * (math.cosh(e) - 1.0) for e in eta]
    ref_t = [c / alpha * math.sinh(e) for e in eta]
    np.testing.assert_allclose(s.x_m, ref_x, rtol=ROUNDING)
    np.testing.assert_allclose(s.t_s, ref_t, rtol=ROUNDING)
    np.testing.assert_allclose(s.beta, [math.tanh(e) for e in eta], rtol=ROUNDING)
    np.testing.assert_allclose(s.gamma, [math.cosh(e) for e in eta], rtol=ROUNDING)
    np.testing.assert_allclose(s.rapidity, eta, rtol=ROUNDING)


def test_non_relativistic_limit_is_newtonian_to_rounding():
    """1 g with the true c: η ≤ 3e-6, where naive cosh η − 1 would lose everything but ~3 digits."""
    tau = np.geomspace(1e-3, 100.0, 200)
    s = HyperbolicMotion(G0).evaluate(tau)
    eta = G0 * tau / SPEED_OF_LIGHT_M_S
    np.testing.assert_allclose(s.x_m, 0.5 * G0 * tau**2 * (1.0 + eta**2 / 12.0), rtol=8 * EPS)
    np.testing.assert_allclose(s.t_s, tau * (1.0 + eta**2 / 6.0), rtol=8 * EPS)
    np.testing.assert_allclose(s.beta, eta * (1.0 - eta**2 / 3.0), rtol=8 * EPS)
    assert s.x_m[-1] == pytest.approx(0.5 * G0 * 100.0**2, rel=NEWTON_LIMIT_RTOL)  # 49 km after 100 s of 1 g


def test_slow_speed_of_light_makes_walking_relativistic():
    """The same 1 m/s² push: Newtonian with the true c, relativistic with c = 3 m/s."""
    tau = 3.0
    fast = HyperbolicMotion(1.0).evaluate(tau)
    slow = HyperbolicMotion(1.0, speed_of_light=SLOW_C).evaluate(tau)
    assert float(fast.beta) * SPEED_OF_LIGHT_M_S == pytest.approx(3.0, rel=ROUNDOFF)  # v = aτ
    assert float(slow.beta) == pytest.approx(math.tanh(1.0), rel=ROUNDING)  # η = 1
    assert float(slow.beta) * SLOW_C < 3.0  # never beyond c


def test_dimensionless_world_line_depends_only_on_rapidity():
    """x α/c² and t α/c are functions of η = ατ/c alone, whatever α and c."""
    eta = np.linspace(0.0, 5.0, 51)
    scaled = []
    for alpha, c in [(1.0, SLOW_C), (G0, SPEED_OF_LIGHT_M_S), (123.0, 0.5)]:
        s = HyperbolicMotion(alpha, speed_of_light=c).evaluate(eta * c / alpha)
        scaled.append((s.x_m * alpha / c**2, s.t_s * alpha / c))
    for x_scaled, t_scaled in scaled[1:]:
        np.testing.assert_allclose(x_scaled, scaled[0][0], rtol=ROUNDING, atol=0.0)
        np.testing.assert_allclose(t_scaled, scaled[0][1], rtol=ROUNDING, atol=0.0)


def test_huge_rapidity_stays_finite_up_to_float64_overflow():
    c = alpha = 1.0
    s = HyperbolicMotion(alpha, speed_of_light=c).evaluate([700.0, 1000.0])
    # η = 700: γ = cosh 700 ≈ 5e303 is still representable, and so are t and x.
    assert s.t_s[0] == pytest.approx(math.sinh(700.0), rel=ROUNDOFF)
    assert s.x_m[0] == pytest.approx(math.cosh(700.0) - 1.0, rel=ROUNDOFF)
    assert s.gamma[0] == pytest.approx(math.cosh(700.0), rel=ROUNDOFF)
    # The rapidity is the exact description of the motion: β = tanh η is a rounded 1.0 here (from
    # η ≈ 19.1 on), which is why the renderer is handed η (terrell.physics.boost.Velocity), and
    # why a scene reaching beyond the renderer's limit is refused when it is read.
    assert s.rapidity[0] == 700.0
    assert s.beta[0] == math.tanh(700.0)
    with pytest.raises(ValueError, match="rapidity must be a rapidity in"):
        Velocity.from_rapidity(float(s.rapidity[0]))
    # η = 1000 overflows float64: inf, without a RuntimeWarning (pytest makes those errors).
    assert s.gamma[1] == np.inf and s.t_s[1] == np.inf and s.x_m[1] == np.inf and s.rapidity[1] == 1000.0


# --------------------------------------------------------------------------------------------------
# Cruise
# --------------------------------------------------------------------------------------------------


def test_cruise_starts_when_the_cruise_speed_is_reached():
    alpha, beta_c = 1.0, 0.8
    motion = HyperbolicMotion(alpha, cruise_beta=beta_c, speed_of_light=SLOW_C)
    tau_c = motion.cruise_proper_time_s
    assert tau_c == pytest.approx(SLOW_C * 0.5 * math.log((1 + beta_c) / (1 - beta_c)) / alpha, rel=ROUNDING)
    assert HyperbolicMotion(alpha).cruise_proper_time_s == math.inf

    before = np.linspace(0.0, tau_c, 50)
    free = HyperbolicMotion(alpha, speed_of_light=SLOW_C).evaluate(before)
    capped = motion.evaluate(before)
    for name in ("t_s", "x_m", "beta", "gamma"):
        np.testing.assert_allclose(getattr(capped, name), getattr(free, name), rtol=ROUNDING)

    after = tau_c + np.linspace(0.0, 10.0, 21)
    s = motion.evaluate(after)
    gamma_c = 1.0 / math.sqrt(1.0 - beta_c**2)
    np.testing.assert_allclose(s.beta, beta_c, rtol=ROUNDING)
    np.testing.assert_allclose(s.gamma, gamma_c, rtol=ROUNDING)
    np.testing.assert_allclose(s.t_s - s.t_s[0], gamma_c * (after - tau_c), rtol=ROUNDING, atol=ROUNDOFF)
    np.testing.assert_allclose(
        s.x_m - s.x_m[0], gamma_c * beta_c * SLOW_C * (after - tau_c), rtol=ROUNDING, atol=ROUNDOFF
    )


def test_cruise_is_continuous_with_continuous_first_derivative():
    alpha, beta_c = 1.0, 0.8
    motion = HyperbolicMotion(alpha, cruise_beta=beta_c, speed_of_light=SLOW_C)
    tau_c = motion.cruise_proper_time_s
    gamma_c = 1.0 / math.sqrt(1.0 - beta_c**2)
    h = FD_STEP

    def at(tau):
        s = motion.evaluate(np.asarray(tau))
        return s.t_s, s.x_m

    # Value: the jump across τ_c over ±1e-9 s is what the slope explains, nothing more.
    (t_lo, x_lo), (t_hi, x_hi) = at(tau_c - 1e-9), at(tau_c + 1e-9)
    assert abs(t_hi - t_lo) <= 2e-9 * gamma_c * (1 + JUMP_RTOL)
    assert abs(x_hi - x_lo) <= 2e-9 * gamma_c * beta_c * SLOW_C * (1 + JUMP_RTOL)
    # First derivative: second-order one-sided differences from each side.
    t_left, x_left = at(tau_c - np.array([0.0, h, 2 * h]))
    t_right, x_right = at(tau_c + np.array([0.0, h, 2 * h]))
    dt_left = (3 * t_left[0] - 4 * t_left[1] + t_left[2]) / (2 * h)
    dt_right = (-3 * t_right[0] + 4 * t_right[1] - t_right[2]) / (2 * h)
    dx_left = (3 * x_left[0] - 4 * x_left[1] + x_left[2]) / (2 * h)
    dx_right = (-3 * x_right[0] + 4 * x_right[1] - x_right[2]) / (2 * h)
    assert dt_left == pytest.approx(gamma_c, rel=FD_RTOL)
    assert dt_right == pytest.approx(gamma_c, rel=FD_RTOL)
    assert dx_left == pytest.approx(gamma_c * beta_c * SLOW_C, rel=FD_RTOL)
    assert dx_right == pytest.approx(gamma_c * beta_c * SLOW_C, rel=FD_RTOL)


# --------------------------------------------------------------------------------------------------
# Differential equations and quadrature (all motions)
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("motion", "knots"), motions_for_derivatives())
def test_central_differences_give_gamma_and_gamma_beta_c(motion, knots):
    h = FD_STEP
    tau = np.linspace(0.01, 5.0, 400)
    if knots:
        tau = tau[np.min(np.abs(tau[:, None] - np.asarray(knots)[None, :]), axis=1) > 3 * h]
    s = motion.evaluate(tau)
    plus, minus = motion.evaluate(tau + h), motion.evaluate(tau - h)
    c = motion.speed_of_light
    np.testing.assert_allclose((plus.t_s - minus.t_s) / (2 * h), s.gamma, rtol=FD_RTOL)
    np.testing.assert_allclose((plus.x_m - minus.x_m) / (2 * h), s.gamma * s.beta * c, rtol=FD_RTOL, atol=FD_ATOL_M_S)
    # γ²(1 − β²) = 1; β near 1 carries ~ε, so γ² (1 − β²) carries ~γ²ε.
    assert np.all(np.abs(s.gamma**2 * (1.0 - s.beta) * (1.0 + s.beta) - 1.0) <= 16 * EPS * s.gamma**2)
    np.testing.assert_allclose(s.rapidity, np.arctanh(s.beta), rtol=ROUNDOFF, atol=FEW_ULPS)


@pytest.mark.parametrize(("motion", "knots"), motions_for_derivatives())
def test_proper_time_is_the_integral_of_dt_over_gamma(motion, knots):
    """τ = ∫ dt/γ and x = ∫ βc dt, trapezoid over coordinate time on a fine grid."""
    tau = np.linspace(0.0, 5.0, 20_001)
    s = motion.evaluate(tau)
    c = motion.speed_of_light
    assert np.trapezoid(1.0 / s.gamma, s.t_s) == pytest.approx(tau[-1], rel=TRAPEZOID_RTOL)
    assert np.trapezoid(s.beta * c, s.t_s) == pytest.approx(s.x_m[-1], rel=TRAPEZOID_RTOL)


def test_keyframes_match_simpson_quadrature_of_the_interpolated_rapidity():
    knots = np.array([0.0, 0.7, 2.0, 2.4, 5.0])
    betas = np.array([0.0, 0.99, 0.5, 0.5, 0.0])
    c = SLOW_C
    motion = KeyframedMotion(knots, betas, speed_of_light=c)
    eta_k = np.arctanh(betas)

    def eta(t):
        return np.interp(t, knots, eta_k)

    queries = np.array([0.3, 0.7, 1.1, 2.0, 2.2, 3.7, 5.0, 6.5])
    s = motion.evaluate(queries)
    for q, t_got, x_got in zip(queries, s.t_s, s.x_m, strict=True):
        edges = np.append(knots[knots < q], q)  # integrate piece by piece: η is smooth on each
        t_ref = sum(simpson(lambda u: np.cosh(eta(u)), a, b) for a, b in zip(edges[:-1], edges[1:], strict=True))
        x_ref = sum(simpson(lambda u: c * np.sinh(eta(u)), a, b) for a, b in zip(edges[:-1], edges[1:], strict=True))
        assert t_got == pytest.approx(t_ref, rel=SIMPSON_RTOL)
        assert x_got == pytest.approx(x_ref, rel=SIMPSON_RTOL)
    np.testing.assert_allclose(s.beta, np.tanh(eta(queries)), rtol=ROUNDING, atol=FEW_ULPS)


# --------------------------------------------------------------------------------------------------
# Uniform motion
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("beta", [0.0, 0.3, 0.6, 0.99, 1.0 - 1e-12])
def test_uniform_motion(beta):
    tau = np.linspace(0.0, 50.0, 11)
    s = UniformMotion(beta).evaluate(tau)
    gamma = 1.0 / math.sqrt(1.0 - beta) / math.sqrt(1.0 + beta)
    np.testing.assert_allclose(s.t_s, gamma * tau, rtol=ROUNDING)
    np.testing.assert_allclose(np.diff(s.x_m), gamma * beta * SPEED_OF_LIGHT_M_S * np.diff(tau), rtol=ROUNDING)
    assert np.all(s.beta == beta)
    np.testing.assert_allclose(s.gamma, gamma, rtol=ROUNDING)
    np.testing.assert_allclose(s.rapidity, 0.5 * math.log1p(2 * beta / (1 - beta)), rtol=ROUNDOFF)


def test_walking_speed_with_slow_light():
    beta = WALKING_SPEED / SLOW_C
    s = UniformMotion(beta, speed_of_light=SLOW_C).evaluate([0.0, 1.0, 10.0])
    assert np.all(s.beta == WALKING_SPEED / SLOW_C)  # β exactly as given
    assert float(s.gamma[1]) == pytest.approx(SLOW_C / math.sqrt(SLOW_C**2 - WALKING_SPEED**2), rel=ROUNDING)
    assert float(s.gamma[1]) > 1.13  # noticeably relativistic
    np.testing.assert_allclose(s.x_m[1:] / s.t_s[1:], WALKING_SPEED, rtol=ROUNDING)  # dx/dt = 1.4 m/s


# --------------------------------------------------------------------------------------------------
# Keyframes
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("c", [SLOW_C, SPEED_OF_LIGHT_M_S])
def test_single_segment_equals_hyperbolic_motion_with_cruise(c):
    beta, duration = 0.99, 10.0
    alpha = proper_acceleration_for(beta, duration, speed_of_light=c)
    assert alpha == pytest.approx(c * 0.5 * math.log((1 + beta) / (1 - beta)) / duration, rel=ROUNDING)
    keyed = KeyframedMotion([0.0, duration], [0.0, beta], speed_of_light=c)
    np.testing.assert_allclose(keyed.proper_accelerations_m_s2, [alpha], rtol=ROUNDING)
    hyper = HyperbolicMotion(alpha, cruise_beta=beta, speed_of_light=c)
    assert hyper.cruise_proper_time_s == pytest.approx(duration, rel=ROUNDING)
    tau = np.linspace(0.0, 2 * duration, 81)
    a, b = keyed.evaluate(tau), hyper.evaluate(tau)
    for name in ("t_s", "x_m", "beta", "gamma", "rapidity"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=ROUNDING, err_msg=name)


def test_segment_with_equal_speeds_is_uniform():
    motion = KeyframedMotion([0.0, 1.0, 3.0, 4.0], [0.0, 0.6, 0.6, 0.2], speed_of_light=SLOW_C)
    np.testing.assert_allclose(motion.proper_accelerations_m_s2[1], 0.0, atol=FEW_ULPS)
    tau = np.linspace(1.0, 3.0, 9)
    s = motion.evaluate(tau)
    np.testing.assert_allclose(s.beta, 0.6, rtol=ROUNDING)
    np.testing.assert_allclose(s.t_s - s.t_s[0], 1.25 * (tau - 1.0), rtol=ROUNDING, atol=DIFFERENCE_ATOL)
    np.testing.assert_allclose(s.x_m - s.x_m[0], 1.25 * 0.6 * SLOW_C * (tau - 1.0), rtol=ROUNDING, atol=DIFFERENCE_ATOL)


def test_braking_back_to_rest():
    duration, beta = 4.0, 0.9
    motion = KeyframedMotion([0.0, duration, 2 * duration], [0.0, beta, 0.0], speed_of_light=SLOW_C)
    alpha = motion.proper_accelerations_m_s2
    assert alpha[0] > 0 and alpha[1] == pytest.approx(-alpha[0], rel=ROUNDING)
    s = motion.evaluate([duration, 2 * duration, 2 * duration + 5.0])
    assert s.beta[1] == 0.0 and s.gamma[1] == 1.0
    # Braking mirrors the speed-up: the second half covers the same distance in the same time.
    assert s.x_m[1] == pytest.approx(2 * s.x_m[0], rel=ROUNDING)
    assert s.t_s[1] == pytest.approx(2 * s.t_s[0], rel=ROUNDING)
    # At rest afterwards: x stays, t runs at the proper-time rate.
    assert s.x_m[2] == s.x_m[1]
    assert s.t_s[2] == pytest.approx(s.t_s[1] + 5.0, rel=ROUNDING)
    # Mid-brake, the speed is the mirror image of mid-speed-up.
    mirror = motion.evaluate([1.0, 2 * duration - 1.0])
    assert mirror.beta[0] == pytest.approx(mirror.beta[1], rel=ROUNDING)


def test_rapidities_add_along_a_straight_line():
    """Two pieces of constant proper acceleration compose like collinear boosts."""
    c = SLOW_C
    t1, t2 = 1.5, 2.5
    alpha1, alpha2 = 1.2, 0.7
    eta1, eta2 = alpha1 * t1 / c, alpha2 * t2 / c
    beta1 = math.tanh(eta1)
    beta12 = collinear_addition(beta1, math.tanh(eta2))
    assert beta12 == pytest.approx(math.tanh(eta1 + eta2), rel=ROUNDING)
    motion = KeyframedMotion([0.0, t1, t1 + t2], [0.0, beta1, beta12], speed_of_light=c)
    np.testing.assert_allclose(motion.proper_accelerations_m_s2, [alpha1, alpha2], rtol=ROUNDOFF)
    # Inside the second piece, the speed is β₁ composed with the speed gained since τ = t1.
    tau = t1 + np.linspace(0.0, t2, 11)
    gained = np.tanh(alpha2 * (tau - t1) / c)
    np.testing.assert_allclose(motion.evaluate(tau).beta, collinear_addition(beta1, gained), rtol=ROUNDOFF)


def test_relativistically_composed_keyframes_are_one_hyperbola():
    """β = 0.5 then 0.8 = 0.5 ⊕ 0.5 at equal steps: constant α throughout, no kink."""
    c, step = SLOW_C, 2.0
    motion = KeyframedMotion([0.0, step, 2 * step], [0.0, 0.5, collinear_addition(0.5, 0.5)], speed_of_light=c)
    alpha = proper_acceleration_for(0.5, step, speed_of_light=c)
    np.testing.assert_allclose(motion.proper_accelerations_m_s2, [alpha, alpha], rtol=ROUNDOFF)
    tau = np.linspace(0.0, 2 * step, 41)
    a, b = motion.evaluate(tau), HyperbolicMotion(alpha, speed_of_light=c).evaluate(tau)
    for name in ("t_s", "x_m", "beta", "gamma"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=ROUNDOFF, err_msg=name)


def test_single_keyframe_is_uniform_motion():
    tau = np.linspace(0.0, 9.0, 10)
    a = KeyframedMotion([0.0], [0.75], speed_of_light=SLOW_C).evaluate(tau)
    b = UniformMotion(0.75, speed_of_light=SLOW_C).evaluate(tau)
    for name in ("t_s", "x_m", "beta", "gamma", "rapidity"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=ROUNDING, err_msg=name)


def test_keyframes_accept_arrays_and_are_stored_as_tuples():
    motion = KeyframedMotion(np.array([0, 1, 2]), np.array([0.0, 0.5, 0.25]))
    assert motion.tau_s == (0.0, 1.0, 2.0) and motion.beta == (0.0, 0.5, 0.25)
    assert motion == KeyframedMotion((0.0, 1.0, 2.0), (0.0, 0.5, 0.25))


# --------------------------------------------------------------------------------------------------
# Properties
# --------------------------------------------------------------------------------------------------

speeds = st.floats(0.0, 0.999999)
light = st.floats(0.5, SPEED_OF_LIGHT_M_S)


@st.composite
def keyframed(draw):
    n = draw(st.integers(1, 5))
    steps = draw(st.lists(st.floats(1e-3, 1e3), min_size=n - 1, max_size=n - 1))
    times = np.concatenate(([0.0], np.cumsum(steps)))
    return KeyframedMotion(times, draw(st.lists(speeds, min_size=n, max_size=n)), speed_of_light=draw(light))


@st.composite
def hyperbolic(draw):
    c = draw(light)
    # α such that η stays below ~20 over the sampled span.
    alpha = draw(st.floats(1e-6, 1e3)) * c
    cruise = draw(st.none() | speeds)
    return HyperbolicMotion(alpha, cruise_beta=cruise, speed_of_light=c)


def last_time(motion):
    if isinstance(motion, KeyframedMotion):
        return max(motion.tau_s[-1], 1.0)
    if isinstance(motion, UniformMotion):
        return 100.0
    # 1.5 × 12 = η ≤ 18 keeps tanh η < 1 in float64.
    return 12.0 * motion.speed_of_light / motion.proper_acceleration_m_s2


def check_physical(motion, fractions):
    tau = np.sort(np.asarray(fractions)) * 1.5 * last_time(motion)
    s = motion.evaluate(tau)
    c = motion.speed_of_light
    assert np.all((s.beta >= 0.0) & (s.beta < 1.0))
    assert np.all(s.gamma >= 1.0)
    assert np.all(np.diff(s.t_s) >= -4 * EPS * s.t_s[1:])
    assert np.all(np.diff(s.x_m) >= -4 * EPS * s.x_m[1:])
    assert np.all(s.t_s >= s.tau_s * (1.0 - 8 * EPS))  # time dilation: t ≥ τ
    assert np.all(s.x_m <= c * s.t_s * (1.0 + 8 * EPS))  # causality: x ≤ ct


PROPERTY_SETTINGS = settings(max_examples=150, deadline=None)
fractions_list = st.lists(st.floats(0.0, 1.0, allow_subnormal=False), min_size=2, max_size=30)


@PROPERTY_SETTINGS
@given(keyframed(), fractions_list)
def test_keyframed_motion_is_physical(motion, fractions):
    check_physical(motion, fractions)


@PROPERTY_SETTINGS
@given(hyperbolic(), fractions_list)
def test_hyperbolic_motion_is_physical(motion, fractions):
    check_physical(motion, fractions)


@PROPERTY_SETTINGS
@given(speeds, light, fractions_list)
def test_uniform_motion_is_physical(beta, c, fractions):
    check_physical(UniformMotion(beta, speed_of_light=c), fractions)


# --------------------------------------------------------------------------------------------------
# Frame times
# --------------------------------------------------------------------------------------------------


def test_frame_times_integer_rate():
    times = frame_times(2.0, 24)
    assert times.shape == (48,) and times.dtype == np.float64
    np.testing.assert_array_equal(times, np.arange(48) / 24.0)


@pytest.mark.parametrize("fps", [30000 / 1001, Fraction(30000, 1001), np.float32(30000 / 1001)])
def test_frame_times_ntsc_rate(fps):
    times = frame_times(10.0, fps)
    assert times.shape == (300,)  # 299.7 frames round to 300
    assert times[0] == 0.0
    np.testing.assert_allclose(np.diff(times), 1001 / 30000, rtol=FLOAT32_ROUNDOFF)
    assert times[-1] == pytest.approx(299 * 1001 / 30000, rel=FLOAT32_ROUNDOFF)


def test_frame_times_round_half_up():
    assert frame_times(0.5, 5).shape == (3,)  # 2.5 frames → 3
    assert frame_times(0.1, 5).shape == (1,)  # 0.5 frame → 1
    assert frame_times(1.0 / 3.0, 3).shape == (1,)


def test_film_of_a_motion():
    """A 10 s film at 24 fps of 'accelerate to β = 0.99 in 10 s of proper time'."""
    tau = frame_times(10.0, 24)
    motion = HyperbolicMotion(proper_acceleration_for(0.99, 10.0), cruise_beta=0.99)
    s = motion.evaluate(tau)
    assert s.beta.shape == (240,) and np.all(np.diff(s.beta) > 0)
    assert s.beta[-1] == pytest.approx(math.tanh(math.atanh(0.99) * 239 / 240), rel=ROUNDING)


# --------------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------------

GOOD_KEYS = ((0.0, 1.0, 2.0), (0.0, 0.5, 0.2))

BAD_INPUTS = [
    # (callable, exception, parameter that must be named)
    pytest.param(lambda: UniformMotion(1.0), ValueError, "beta", id="uniform-beta-c"),
    pytest.param(lambda: UniformMotion(1.5), ValueError, "beta", id="uniform-beta-ftl"),
    pytest.param(lambda: UniformMotion(-0.1), ValueError, "beta", id="uniform-beta-negative"),
    pytest.param(lambda: UniformMotion(math.nan), ValueError, "beta", id="uniform-beta-nan"),
    pytest.param(lambda: UniformMotion("0.5"), TypeError, "beta", id="uniform-beta-str"),
    pytest.param(lambda: UniformMotion(True), TypeError, "beta", id="uniform-beta-bool"),
    pytest.param(lambda: UniformMotion([0.5]), TypeError, "beta", id="uniform-beta-list"),
    pytest.param(lambda: UniformMotion(0.5, 0.0), ValueError, "speed_of_light", id="uniform-c-zero"),
    pytest.param(lambda: UniformMotion(0.5, -3.0), ValueError, "speed_of_light", id="uniform-c-negative"),
    pytest.param(lambda: UniformMotion(0.5, math.inf), ValueError, "speed_of_light", id="uniform-c-inf"),
    pytest.param(lambda: UniformMotion(0.5, math.nan), ValueError, "speed_of_light", id="uniform-c-nan"),
    pytest.param(lambda: UniformMotion(0.5, "c"), TypeError, "speed_of_light", id="uniform-c-str"),
    pytest.param(lambda: HyperbolicMotion(-1.0), ValueError, "proper_acceleration_m_s2", id="hyper-alpha-negative"),
    pytest.param(lambda: HyperbolicMotion(0.0), ValueError, "proper_acceleration_m_s2", id="hyper-alpha-zero"),
    pytest.param(lambda: HyperbolicMotion(math.nan), ValueError, "proper_acceleration_m_s2", id="hyper-alpha-nan"),
    pytest.param(lambda: HyperbolicMotion(math.inf), ValueError, "proper_acceleration_m_s2", id="hyper-alpha-inf"),
    pytest.param(lambda: HyperbolicMotion("9.81"), TypeError, "proper_acceleration_m_s2", id="hyper-alpha-str"),
    pytest.param(lambda: HyperbolicMotion(1.0, 1.0), ValueError, "cruise_beta", id="hyper-cruise-c"),
    pytest.param(lambda: HyperbolicMotion(1.0, -0.5), ValueError, "cruise_beta", id="hyper-cruise-negative"),
    pytest.param(lambda: HyperbolicMotion(1.0, math.nan), ValueError, "cruise_beta", id="hyper-cruise-nan"),
    pytest.param(lambda: HyperbolicMotion(1.0, "fast"), TypeError, "cruise_beta", id="hyper-cruise-str"),
    pytest.param(lambda: HyperbolicMotion(1.0, 0.5, 0.0), ValueError, "speed_of_light", id="hyper-c-zero"),
    pytest.param(lambda: KeyframedMotion((0.0, 1.0, 1.0), (0, 0.5, 0.6)), ValueError, "tau_s", id="keys-repeated"),
    pytest.param(lambda: KeyframedMotion((0.0, 2.0, 1.0), (0, 0.5, 0.6)), ValueError, "tau_s", id="keys-decreasing"),
    pytest.param(lambda: KeyframedMotion((1.0, 2.0), (0, 0.5)), ValueError, "tau_s", id="keys-not-from-zero"),
    pytest.param(lambda: KeyframedMotion((0.0, math.nan), (0, 0.5)), ValueError, "tau_s", id="keys-tau-nan"),
    pytest.param(lambda: KeyframedMotion((0.0, math.inf), (0, 0.5)), ValueError, "tau_s", id="keys-tau-inf"),
    pytest.param(lambda: KeyframedMotion((), ()), ValueError, "tau_s", id="keys-empty"),
    pytest.param(lambda: KeyframedMotion(((0.0, 1.0),), ((0, 0.5),)), ValueError, "tau_s", id="keys-2d"),
    pytest.param(lambda: KeyframedMotion(("0", "1"), (0, 0.5)), TypeError, "tau_s", id="keys-tau-str"),
    pytest.param(lambda: KeyframedMotion(None, (0, 0.5)), TypeError, "tau_s", id="keys-tau-none"),
    pytest.param(lambda: KeyframedMotion((0.0, 1.0), (0.0,)), ValueError, "beta", id="keys-length-mismatch"),
    pytest.param(lambda: KeyframedMotion((0.0, 1.0), (0.0, 1.0)), ValueError, "beta", id="keys-beta-c"),
    pytest.param(lambda: KeyframedMotion((0.0, 1.0), (0.0, -0.2)), ValueError, "beta", id="keys-beta-negative"),
    pytest.param(lambda: KeyframedMotion((0.0, 1.0), (0.0, math.nan)), ValueError, "beta", id="keys-beta-nan"),
    pytest.param(lambda: KeyframedMotion((0.0, 1.0), (False, True)), TypeError, "beta", id="keys-beta-bool"),
    pytest.param(lambda: KeyframedMotion(*GOOD_KEYS, -1.0), ValueError, "speed_of_light", id="keys-c-negative"),
    pytest.param(lambda: UniformMotion(0.5).evaluate(-1.0), ValueError, "tau_s", id="evaluate-negative"),
    pytest.param(lambda: HyperbolicMotion(1.0).evaluate([0.0, math.nan]), ValueError, "tau_s", id="evaluate-nan"),
    pytest.param(lambda: KeyframedMotion(*GOOD_KEYS).evaluate("1"), TypeError, "tau_s", id="evaluate-str"),
    pytest.param(lambda: HyperbolicMotion(1.0).evaluate(None), TypeError, "tau_s", id="evaluate-none"),
    pytest.param(lambda: HyperbolicMotion(1.0).evaluate([[0], [1, 2]]), TypeError, "tau_s", id="evaluate-ragged"),
    pytest.param(lambda: proper_acceleration_for(0.0, 1.0), ValueError, "beta_final", id="accel-beta-zero"),
    pytest.param(lambda: proper_acceleration_for(1.0, 1.0), ValueError, "beta_final", id="accel-beta-c"),
    pytest.param(lambda: proper_acceleration_for(0.5, 0.0), ValueError, "tau_s", id="accel-tau-zero"),
    pytest.param(lambda: proper_acceleration_for(0.5, math.nan), ValueError, "tau_s", id="accel-tau-nan"),
    pytest.param(lambda: proper_acceleration_for(0.5, 1.0, 0.0), ValueError, "speed_of_light", id="accel-c-zero"),
    pytest.param(lambda: frame_times(0.0, 24), ValueError, "duration_s", id="frames-duration-zero"),
    pytest.param(lambda: frame_times(-1.0, 24), ValueError, "duration_s", id="frames-duration-negative"),
    pytest.param(lambda: frame_times(math.inf, 24), ValueError, "duration_s", id="frames-duration-inf"),
    pytest.param(lambda: frame_times("10", 24), TypeError, "duration_s", id="frames-duration-str"),
    pytest.param(lambda: frame_times(10.0, 0), ValueError, "fps", id="frames-fps-zero"),
    pytest.param(lambda: frame_times(10.0, math.nan), ValueError, "fps", id="frames-fps-nan"),
    pytest.param(lambda: frame_times(10.0, None), TypeError, "fps", id="frames-fps-none"),
    pytest.param(lambda: frame_times(0.01, 24), ValueError, "fps", id="frames-too-short"),
]


@pytest.mark.parametrize(("call", "error", "name"), BAD_INPUTS)
def test_bad_input_names_the_parameter(call, error, name):
    with pytest.raises(error) as info:
        call()
    assert word(name).search(str(info.value)), f"message does not name {name!r}: {info.value}"


def test_good_scalars_of_any_real_type_are_accepted():
    UniformMotion(np.float32(0.5), speed_of_light=np.int64(3))
    HyperbolicMotion(np.array(2.0), cruise_beta=Fraction(1, 2), speed_of_light=3)
    assert proper_acceleration_for(np.float64(0.5), 2) == pytest.approx(SPEED_OF_LIGHT_M_S * math.atanh(0.5) / 2)
