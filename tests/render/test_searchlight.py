"""Searchlight effect: L' = D⁻⁴ L for wavelength-integrated radiance (docs/design.md §3, §6 oracle 4)."""

from __future__ import annotations

import math

import numpy as np
import OpenEXR
import pytest

import terrell
from terrell.cli.main import main
from terrell.projections.equirect import equirect_to_direction

#: float32 output of a float64 computation: relative rounding of ~1e-7 per operation.
FLOAT32_RELATIVE = 1e-5
#: Midpoint quadrature of ∮ D⁻⁴ dΩ' on a 1024×512 grid (D⁻⁴ peaks over ~1/γ rad, ~30 pixels).
QUADRATURE_RELATIVE = 1e-3

GREY = 0.25


def _write_grey_exr(path, height=64):
    pixels = np.full((height, 2 * height, 3), GREY, dtype=np.float32)
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, {"RGB": pixels}).write(
        str(path)
    )


def _read_exr(path):
    with OpenEXR.File(str(path)) as f:
        return np.asarray(f.channels()["RGB"].pixels, dtype=np.float64)


@pytest.mark.parametrize("beta, heading", [(0.5, (0.0, 0.0)), (0.9, (30.0, 10.0)), (0.99, (-100.0, -40.0))])
def test_uniform_grey_gives_d_to_the_minus_4_in_linear_exr(tmp_path, beta, heading):
    source = tmp_path / "grey.exr"
    output = tmp_path / "out.exr"
    _write_grey_exr(source)
    width, height = 256, 128
    status = main(
        [
            "render",
            str(source),
            "-o",
            str(output),
            "--beta",
            str(beta),
            f"--heading={heading[0]},{heading[1]}",
            "--projection",
            "equirect",
            "--size",
            f"{width}x{height}",
            "--effects",
            "searchlight",
        ]
    )
    assert status == 0
    rendered = _read_exr(output)
    u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    observed = equirect_to_direction(u, v, width, height)
    doppler = terrell.doppler_factor(observed, terrell.observer_velocity(beta, heading_deg=heading))
    expected = GREY * doppler**-4
    np.testing.assert_allclose(rendered, np.repeat(expected[..., None], 3, axis=2), rtol=FLOAT32_RELATIVE)
    # Unclamped: ahead the brightness is ((1+β)/(1−β))² times the rest value.
    assert rendered.max() > GREY * ((1 + beta) / (1 - beta)) ** 2 * 0.9


@pytest.mark.parametrize("beta", [0.3, 0.8, 0.95])
def test_isotropic_radiance_integrates_to_gamma_squared(beta):
    """(1/4π)∮ D⁻⁴ dΩ' = γ²(1 + β²/3), through the whole renderer on a full-sphere output."""
    width, height = 1024, 512
    grey = np.ones((64, 128, 3), dtype=np.float32)
    image = terrell.render(
        grey,
        beta=beta,
        heading_deg=(20.0, 35.0),
        projection="equirect",
        size=(width, height),
        effects="searchlight",
        encoding="linear",
    )
    latitude = math.pi / 2 - math.pi * (np.arange(height) + 0.5) / height
    weights = np.cos(latitude)[:, None] * (2 * math.pi / width) * (math.pi / height)
    mean = float(np.sum(image[..., 1] * weights) / (4 * math.pi))
    gamma = 1 / math.sqrt(1 - beta * beta)
    assert mean == pytest.approx(gamma**2 * (1 + beta**2 / 3), rel=QUADRATURE_RELATIVE)


def test_geometry_leaves_uniform_radiance_unchanged():
    grey = np.full((32, 64, 3), GREY, dtype=np.float32)
    image = terrell.render(grey, beta=0.9, size=(64, 36), encoding="linear")
    np.testing.assert_allclose(image, GREY, rtol=FLOAT32_RELATIVE)
