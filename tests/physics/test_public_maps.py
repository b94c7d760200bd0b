"""The public maps (terrell.rest_direction, observed_direction, doppler_factor) are the render loop's own:
the compiled scalar kernels at any rapidity up to η = 50 (to the rounding of a fused multiply-add that
LLVM may or may not make in a loop), and the closed forms there (docs/design.md §3), where the
β-vector formula has long cancelled (β rounds to 1 from η ≈ 19)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tolerances import FEW_ULPS

import terrell
from terrell.physics.boost import Velocity
from terrell.physics.kernels import doppler_factor_scalar, rest_direction_scalar

#: The same kernel compiled into two loops: LLVM may contract a product and a sum into one fused
#: multiply-add in one and not the other, a rounding apart per operation, a few in all.
SAME_KERNEL_RTOL = 4 * FEW_ULPS

RAPIDITIES = (0.0, 0.5, 3.0, 19.0, 30.0, 50.0)


def _directions(count: int = 64) -> np.ndarray:
    rng = np.random.default_rng(7)
    d = rng.normal(size=(count, 3))
    # Straight ahead, straight behind, across, and a hair off ahead (where 1 − n·d cancels in the
    # plain form).
    d[:4] = [(0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (1e-9, 0.0, 1.0)]
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


@pytest.mark.parametrize("eta", RAPIDITIES)
def test_the_public_maps_are_the_kernels(eta):
    velocity = Velocity.from_rapidity(eta, (0.0, 0.0, 1.0))
    n, beta, omb, gamma = velocity.direction, velocity.speed, velocity.one_minus_speed, velocity.gamma
    d = _directions()
    rest = terrell.rest_direction(d, velocity)
    doppler = terrell.doppler_factor(d, velocity)
    for k in range(len(d)):
        np.testing.assert_allclose(
            rest[k], rest_direction_scalar(*d[k], *n, beta, omb, gamma), rtol=SAME_KERNEL_RTOL, atol=0.0
        )
        np.testing.assert_allclose(
            doppler[k], doppler_factor_scalar(*d[k], *n, beta, omb, gamma), rtol=SAME_KERNEL_RTOL, atol=0.0
        )
    # The inverse map is the same kernel with the motion reversed.
    seen = terrell.observed_direction(d, velocity)
    for k in range(len(d)):
        np.testing.assert_allclose(
            seen[k], rest_direction_scalar(*d[k], *(-c for c in n), beta, omb, gamma), rtol=SAME_KERNEL_RTOL, atol=0.0
        )


@pytest.mark.parametrize("eta", RAPIDITIES)
def test_the_closed_forms_hold_at_any_rapidity(eta):
    velocity = Velocity.from_rapidity(eta, (0.0, 0.0, 1.0))
    ahead, behind, across = np.eye(3)[[2]], -np.eye(3)[[2]], np.eye(3)[[0]]
    # D ahead e^{−η}, behind e^{η}, across γ (docs/design.md §3).
    assert terrell.doppler_factor(ahead, velocity)[0] == pytest.approx(math.exp(-eta), rel=FEW_ULPS)
    assert terrell.doppler_factor(behind, velocity)[0] == pytest.approx(math.exp(eta), rel=FEW_ULPS)
    assert terrell.doppler_factor(across, velocity)[0] == pytest.approx(math.cosh(eta), rel=FEW_ULPS)
    # Light seen across the motion left the object frame at cos θ = −β, sin θ = 1/γ.
    rest = terrell.rest_direction(across, velocity)[0]
    assert rest[2] == pytest.approx(-math.tanh(eta), rel=FEW_ULPS)
    assert rest[0] == pytest.approx(1.0 / math.cosh(eta), rel=4 * FEW_ULPS)
    # Straight ahead and behind stay where they are.
    assert np.allclose(terrell.rest_direction(ahead, velocity), ahead, rtol=0.0, atol=FEW_ULPS)
    assert np.allclose(terrell.rest_direction(behind, velocity), behind, rtol=0.0, atol=FEW_ULPS)


def test_velocity_vectors_broadcast_and_agree_with_velocities():
    d = _directions(16)
    betas = np.array([[0.0, 0.0, 0.0], [0.6, 0.0, 0.0], [0.0, -0.9, 0.3]])
    rest = terrell.rest_direction(d[:, None, :], betas[None, :, :])
    doppler = terrell.doppler_factor(d[:, None, :], betas[None, :, :])
    assert rest.shape == (16, 3, 3) and doppler.shape == (16, 3)
    # At rest: the identity (to the split form's rounding) and D = 1.
    assert np.allclose(rest[:, 0], d, rtol=0.0, atol=FEW_ULPS) and np.all(doppler[:, 0] == 1.0)
    for j, beta in enumerate(betas[1:], start=1):
        velocity = Velocity.from_beta(beta)
        assert np.allclose(rest[:, j], terrell.rest_direction(d, velocity), rtol=0.0, atol=8 * FEW_ULPS)
        assert np.allclose(doppler[:, j], terrell.doppler_factor(d, velocity), rtol=8 * FEW_ULPS, atol=0.0)
        # A round trip through both maps returns the direction.
        assert np.allclose(terrell.observed_direction(rest[:, j], velocity), d, rtol=0.0, atol=8 * FEW_ULPS)
