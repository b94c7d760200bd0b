"""The renderer at any rapidity: the motion is carried as its direction and rapidity η
(:class:`terrell.physics.boost.Velocity`), so the view stays exact where a float β = tanh η rounds to
1 (η ≳ 19) and long before, where γ and D computed from β lost precision (docs/design.md §3).

Oracles: the Doppler factor ahead and behind is e^{∓η} (docs/design.md §6 oracle 2), and a uniform
grey world seen with the searchlight is the grey times D⁻⁴ — read at the centre of an odd-sized view,
whose ray is the direction of motion itself.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from tolerances import FLOAT32_ATOL, FLOAT32_ROUNDOFF, ROUNDOFF

import terrell
from terrell.options import MAX_RAPIDITY
from terrell.physics.boost import Velocity

GREY = 0.18
#: e^{±4η}·2^EV with EV = ∓4η/ln 2 against 1, for η ≤ 25: the exponents' rounding (~100 ε) made
#: relative, ~2e-14; a wide margin.
EXPOSURE_UNDO_RTOL = 1e-9


@pytest.fixture(scope="module")
def grey() -> terrell.Panorama:
    return terrell.Panorama(np.full((64, 128, 3), GREY, dtype=np.float32))


@pytest.mark.parametrize("eta", [1.0, 7.0, 14.0, 17.0, 18.5, 19.5, 25.0])
@pytest.mark.parametrize("where", ["ahead", "behind"])
def test_the_searchlight_ahead_and_behind_is_e_to_the_4_eta(grey, eta, where):
    # D⁻⁴ = e^{±4η}; the exposure brings it back into float32's range (and is itself exact: 2^EV).
    # With β from tanh η this was 30 % off at η = 18.5, and failed at η ≥ 19.07 where β = 1.
    sign = 1.0 if where == "ahead" else -1.0
    exposure_ev = -sign * 4.0 * eta / math.log(2.0)
    image = terrell.render(
        grey,
        rapidity=eta,
        heading_deg=(0.0, 0.0),
        look_deg=(0.0 if where == "ahead" else 180.0, 0.0, 0.0),
        size=(3, 3),
        effects="searchlight",
        encoding="linear",
        exposure_ev=exposure_ev,
    )
    expected = GREY * math.exp(sign * 4.0 * eta) * 2.0**exposure_ev
    assert expected == pytest.approx(GREY, rel=EXPOSURE_UNDO_RTOL)
    np.testing.assert_allclose(image[1, 1], expected, rtol=FLOAT32_ROUNDOFF)


@pytest.mark.parametrize("eta", [0.5, 3.0, 19.5, 50.0, MAX_RAPIDITY])
def test_the_views_doppler_range_is_e_to_the_minus_and_plus_eta(eta):
    view = terrell.View(rapidity=eta, heading_deg=(30.0, 10.0))
    low, high = view.motion.doppler_range
    assert low == pytest.approx(math.exp(-eta), rel=ROUNDOFF, abs=0.0)
    assert high == pytest.approx(math.exp(eta), rel=ROUNDOFF, abs=0.0)
    # D = γ(1 ∓ β) from the exact parts agrees (what the compiled loop computes along the axis).
    assert view.motion.gamma * view.motion.one_minus_speed == pytest.approx(math.exp(-eta), rel=ROUNDOFF, abs=0.0)


def test_rapidity_beta_and_velocity_give_the_same_view():
    summit = terrell.load_panorama(terrell.bundled_panorama_path())
    kwargs = dict(size=(48, 27), heading_deg=(20.0, 5.0), look_deg=(10.0, -5.0, 0.0), encoding="linear", effects="full")
    eta = 1.5
    by_rapidity = terrell.render(summit, rapidity=eta, **kwargs)
    by_beta = terrell.render(summit, beta=math.tanh(eta), **kwargs)
    heading = terrell.observer_velocity(1.0 - 1e-9, heading_deg=(20.0, 5.0))
    velocity = Velocity.from_rapidity(eta, heading)
    kwargs.pop("heading_deg")
    by_velocity = terrell.render(summit, beta=velocity, **kwargs)
    np.testing.assert_allclose(by_beta, by_rapidity, rtol=FLOAT32_ROUNDOFF, atol=FLOAT32_ATOL)
    np.testing.assert_allclose(by_velocity, by_rapidity, rtol=FLOAT32_ROUNDOFF, atol=FLOAT32_ATOL)


def test_a_rapidity_beyond_the_float_speed_renders_finite(grey):
    # η = 30: β = tanh η is exactly 1.0 as a float, yet the view is well defined (and finite).
    assert math.tanh(30.0) == 1.0
    image = terrell.render(grey, rapidity=30.0, size=(16, 9), effects="geometry", encoding="linear")
    np.testing.assert_allclose(image, GREY, rtol=FLOAT32_ROUNDOFF)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(rapidity=-1.0), r"rapidity must be a rapidity in \[0, 100\]"),
        (dict(rapidity=MAX_RAPIDITY * 1.5), r"rapidity must be a rapidity in \[0, 100\]"),
        (dict(rapidity=math.inf), r"rapidity must be finite"),
        (dict(rapidity=1.0, beta=0.5), r"either beta or rapidity"),
        (dict(beta=Velocity.from_rapidity(1.0), heading_deg=(0.0, 0.0)), r"either a Velocity"),
    ],
)
def test_bad_motions_are_refused_naming_the_parameter(kwargs, message):
    with pytest.raises(ValueError, match=message):
        terrell.View(**kwargs)
