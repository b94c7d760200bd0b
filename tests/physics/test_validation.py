"""Input validation at the public boundary of :mod:`terrell.physics.boost` (docs/design.md §1, §3).

Bad input must raise ValueError or TypeError with a message that names the offending argument;
good input of any real dtype and any broadcastable shape must be accepted.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from tolerances import FEW_ULPS

from terrell.physics.boost import (
    compose_velocities,
    doppler_factor,
    lorentz_factor,
    observed_direction,
    rapidity,
    rest_direction,
    speed_from_rapidity,
)

GOOD_DIR = [0.0, 0.0, 1.0]
GOOD_BETA = [0.0, 0.3, 0.4]

#: The norm of a direction seen at 1 − β = 1e-12 (γ ≈ 7e5): the map normalises its result, so this
#: is a loose bound (a few ulps would do); the test is about staying finite.
NEAR_LIGHT_NORM_ATOL = 1e-9

# (function, name of the direction-like first argument, name of the velocity-like second argument)
DIRECTION_FUNCS = [
    pytest.param(rest_direction, "observed", "beta", id="rest_direction"),
    pytest.param(observed_direction, "rest", "beta", id="observed_direction"),
    pytest.param(doppler_factor, "observed", "beta", id="doppler_factor"),
]
# Functions whose *second* argument is a velocity, with its name.
VELOCITY_SECOND = [
    *DIRECTION_FUNCS,
    pytest.param(compose_velocities, "beta_frame", "beta_in_frame", id="compose_velocities"),
]


def word(name):
    return re.compile(rf"(?<![\w]){re.escape(name)}(?![\w])")


def assert_names(exc_info, name, other):
    message = str(exc_info.value)
    assert word(name).search(message), f"message does not name {name!r}: {message!r}"
    assert not word(other).search(message), f"message blames {other!r} instead of {name!r}: {message!r}"


BAD_SPEEDS = [
    pytest.param([0.0, 0.0, 1.0], id="exactly-c"),
    pytest.param([0.0, 0.0, -1.0], id="exactly-c-backwards"),
    pytest.param([0.6, 0.8, 0.0], id="c-split-over-axes"),
    pytest.param([0.6, 0.6, 0.6], id="faster-than-c-components-below-1"),
    pytest.param([0.0, 0.0, 1.5], id="faster-than-c"),
    pytest.param([[0.0, 0.0, 0.5], [0.0, 0.0, 1.0 + 1e-15]], id="one-bad-in-a-batch"),
]


@pytest.mark.parametrize(("func", "first", "second"), VELOCITY_SECOND)
@pytest.mark.parametrize("bad_beta", BAD_SPEEDS)
def test_speed_of_light_or_more_rejected(func, first, second, bad_beta):
    # The velocity-like argument is always the second; for compose_velocities also try the first.
    with pytest.raises(ValueError) as exc:
        func(GOOD_DIR if func is not compose_velocities else GOOD_BETA, bad_beta)
    assert_names(exc, second, first)
    if func is compose_velocities:
        with pytest.raises(ValueError) as exc:
            func(bad_beta, GOOD_BETA)
        assert_names(exc, first, second)


NON_FINITE = [np.nan, np.inf, -np.inf]


@pytest.mark.parametrize(("func", "first", "second"), VELOCITY_SECOND)
@pytest.mark.parametrize("bad", NON_FINITE, ids=["nan", "inf", "-inf"])
def test_non_finite_rejected(func, first, second, bad):
    good_first = GOOD_DIR if func is not compose_velocities else GOOD_BETA
    with pytest.raises(ValueError) as exc:
        func(good_first, [0.0, bad, 0.0])
    assert_names(exc, second, first)
    with pytest.raises(ValueError) as exc:
        func([[0.0, 0.0, 0.5], [bad, 0.0, 0.1]], GOOD_BETA)
    assert_names(exc, first, second)


@pytest.mark.parametrize(("func", "first", "second"), DIRECTION_FUNCS)
@pytest.mark.parametrize(
    "bad_dir",
    [
        pytest.param([0.0, 0.0, 0.0], id="zero"),
        pytest.param([-0.0, 0.0, -0.0], id="negative-zero"),
        pytest.param([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]], id="zero-in-a-batch"),
    ],
)
def test_zero_length_direction_rejected(func, first, second, bad_dir):
    with pytest.raises(ValueError) as exc:
        func(bad_dir, GOOD_BETA)
    assert_names(exc, first, second)


WRONG_SHAPES = [
    pytest.param(1.0, id="scalar"),
    pytest.param([0.0, 1.0], id="2-vector"),
    pytest.param([0.0, 0.0, 0.0, 1.0], id="4-vector"),
    pytest.param(np.zeros((5, 2)) + 0.1, id="(5,2)"),
    pytest.param(np.zeros((3, 0)), id="(3,0)"),
]


@pytest.mark.parametrize(("func", "first", "second"), VELOCITY_SECOND)
@pytest.mark.parametrize("bad", WRONG_SHAPES)
def test_wrong_shapes_rejected(func, first, second, bad):
    good_first = GOOD_DIR if func is not compose_velocities else GOOD_BETA
    with pytest.raises(ValueError) as exc:
        func(bad, GOOD_BETA)
    assert_names(exc, first, second)
    with pytest.raises(ValueError) as exc:
        func(good_first, bad)
    assert_names(exc, second, first)


@pytest.mark.parametrize(("func", "first", "second"), VELOCITY_SECOND)
def test_shapes_that_do_not_broadcast_rejected(func, first, second):
    with pytest.raises(ValueError):
        func(np.tile([0.0, 0.6, 0.0], (4, 1)), np.tile([0.0, 0.0, 0.5], (5, 1)))


NON_NUMERIC = [
    pytest.param("abc", id="string"),
    pytest.param(["a", "b", "c"], id="list-of-strings"),
    pytest.param({"x": 1.0}, id="dict"),
    pytest.param([object(), 1.0, 2.0], id="object"),
    pytest.param([0.0, 0.0, 0.5j], id="complex"),
    pytest.param(None, id="None"),
    pytest.param([[0.0, 0.0, 0.5], [0.0, 0.5]], id="ragged"),
]


@pytest.mark.parametrize(("func", "first", "second"), VELOCITY_SECOND)
@pytest.mark.parametrize("bad", NON_NUMERIC)
def test_non_numeric_rejected(func, first, second, bad):
    good_first = GOOD_DIR if func is not compose_velocities else GOOD_BETA
    with pytest.raises((TypeError, ValueError)) as exc:
        func(bad, GOOD_BETA)
    assert_names(exc, first, second)
    with pytest.raises((TypeError, ValueError)) as exc:
        func(good_first, bad)
    assert_names(exc, second, first)


@pytest.mark.parametrize("func", [lorentz_factor, rapidity])
@pytest.mark.parametrize(
    "bad",
    [1.0, -1.0, 1.5, np.nextafter(1.0, 2.0), np.nan, np.inf, -np.inf, [0.5, 1.0], [[0.1], [np.nan]]],
    ids=["1", "-1", "1.5", "1+ulp", "nan", "inf", "-inf", "batch-with-1", "batch-with-nan"],
)
def test_speed_functions_reject_light_speed_and_non_finite(func, bad):
    with pytest.raises(ValueError) as exc:
        func(bad)
    assert word("speed").search(str(exc.value)), str(exc.value)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, [0.0, np.nan]], ids=["nan", "inf", "-inf", "batch"])
def test_speed_from_rapidity_rejects_non_finite(bad):
    with pytest.raises(ValueError, match="rapidity"):
        speed_from_rapidity(bad)


@pytest.mark.parametrize(
    "func, name", [(lorentz_factor, "speed"), (rapidity, "speed"), (speed_from_rapidity, "rapidity")]
)
def test_speed_functions_name_the_argument_for_non_numeric_input(func, name):
    with pytest.raises((TypeError, ValueError)) as exc:
        func("fast")
    assert word(name).search(str(exc.value)), str(exc.value)


# --------------------------------------------------------------------------------------------------
# Good input is accepted
# --------------------------------------------------------------------------------------------------


def test_accepts_lists_tuples_ints_and_float32():
    ref = rest_direction(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.5]))
    np.testing.assert_array_equal(rest_direction((0, 0, 1), (0, 0, 0.5)), ref)
    np.testing.assert_array_equal(rest_direction([0, 0, 2], [0.0, 0.0, 0.5]), ref)
    out = rest_direction(np.array([0, 0, 1], np.float32), np.array([0, 0, 0.5], np.float32))
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, ref)
    assert doppler_factor(np.array([0, 0, 1], np.float32), [0.0, 0.0, 0.5]).dtype == np.float64


def test_accepts_speeds_just_below_light():
    beta = [0.0, 0.0, 1.0 - 1e-12]
    out = observed_direction([1.0, 0.0, 0.0], beta)
    assert np.all(np.isfinite(out))
    assert np.linalg.norm(out) == pytest.approx(1.0, abs=NEAR_LIGHT_NORM_ATOL)
    assert np.isfinite(lorentz_factor(1.0 - 1e-15))
    assert np.isfinite(rapidity(-(1.0 - 1e-15)))
    # Negative speeds are allowed and give the same γ.
    assert lorentz_factor(-0.6) == pytest.approx(1.25)


def test_accepts_empty_batches():
    assert rest_direction(np.zeros((0, 3)), GOOD_BETA).shape == (0, 3)
    assert doppler_factor(np.zeros((0, 3)), GOOD_BETA).shape == (0,)
    assert compose_velocities(np.zeros((0, 3)), GOOD_BETA).shape == (0, 3)


def test_inputs_are_not_modified():
    d = np.array([[0.0, 3.0, 4.0], [1.0, 1.0, 1.0]])
    b = np.array([0.1, 0.2, 0.3])
    d0, b0 = d.copy(), b.copy()
    rest_direction(d, b)
    observed_direction(d, b)
    doppler_factor(d, b)
    compose_velocities(b, b)
    np.testing.assert_array_equal(d, d0)
    np.testing.assert_array_equal(b, b0)


@pytest.mark.parametrize("scale", [1e-300, 1e-200, 1e-160, 1e-3, 7.0, 1e160, 1e200, 1e300])
def test_any_non_zero_direction_length_is_accepted(scale):
    d = np.array([0.6, 0.0, 0.8])
    beta = [0.5, 0.0, 0.0]
    np.testing.assert_allclose(observed_direction(scale * d, beta), observed_direction(d, beta), rtol=0, atol=FEW_ULPS)
