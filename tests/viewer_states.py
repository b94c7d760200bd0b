"""Shared by the browser tests of the viewer: a viewer state (its URL names and units, the CLI's) as
the View fields of terrell.render and auto_exposure_ev, the CPU's render and the page's render of a
state, and how far two 8-bit images are apart."""

from __future__ import annotations

import numpy as np

import terrell

__all__ = [
    "view_fields",
    "gpu_render",
    "cpu_render",
    "mae",
    "DEFAULT_STATE",
    "SIZE",
    "FULL_MAE_BOUND",
    "GEOMETRY_MAE_BOUND",
]

#: The drawing buffer of the render comparisons.
SIZE = (256, 144)

#: The viewer's state with nothing set: terrell's defaults, in the page's names.
DEFAULT_STATE = {
    "beta": 0,
    "look": [0, 0, 0],
    "heading": None,
    "fov": 90,
    "effects": "geometry",
    "spectrum": "dominant-wavelength",
    "exposure": 0,
    "tonemap": "clip",
    "projection": "perspective",
    "sampling": "anisotropic",
    "stars": None,
    "cmb": False,
    "sky_frame": "icrs",
    "sky_rotation": None,
    "panorama_radiance": terrell.options.DEFAULT_PANORAMA_RADIANCE,
}

#: Bound on full-colour MAE (×255) of the GPU against the CPU: the largest measured is 0.12 (sigmoid,
#: β = 0.9); 0.5 leaves room for other GPUs' filtering (8-bit bilinear weights on most hardware) —
#: still far below one code.
FULL_MAE_BOUND = 0.5

#: Bound on the MAE (×255) of the GPU against the CPU without the colour shift (geometry, searchlight,
#: the magnification filters, tiles, XR eyes): the GPU's half-float texels, float32 arithmetic and
#: hardware bilinear weights against float32 texels in float64. Measured on SwiftShader ≤ 0.011 for
#: geometry (test_viewer_browser.py), ≤ 0.17 for a tiled base (test_viewer_tiles.py).
GEOMETRY_MAE_BOUND = 2.0


def view_fields(state: dict) -> dict:
    """The View fields of a viewer state: beta, heading, look, fov, projection, effects, spectrum."""
    return dict(
        beta=state["beta"],
        heading_deg=tuple(state["heading"]) if state["heading"] else None,
        look_deg=tuple(state["look"]),
        fov_deg=state["fov"],
        projection=state["projection"],
        effects=state["effects"],
        spectrum=state["spectrum"],
    )


def gpu_render(page, state: dict) -> np.ndarray:
    """The canvas after the page renders ``state`` (a partial state merges onto the page's)."""
    page.set_state(state)
    page.render()
    return page.pixels()


def cpu_render(panorama, state: dict, size: tuple[int, int] = SIZE) -> np.ndarray:
    """terrell.render of the viewer's state (the CLI's names and units), with its filter (the page's
    own "gpu" filter has no CPU twin: rendered with terrell's default)."""
    sampling = state.get("sampling", terrell.options.sampling.default)
    if sampling not in terrell.options.sampling.choices:
        sampling = terrell.options.sampling.default
    return terrell.render(
        panorama,
        size=size,
        exposure_ev=state["exposure"],
        tonemap=state["tonemap"],
        sampling=sampling,
        **view_fields(state),
    )


def mae(a: np.ndarray, b: np.ndarray) -> float:
    """Mean absolute difference of two 8-bit images, in codes."""
    return float(np.abs(a.astype(np.int16) - b.astype(np.int16)).mean())
