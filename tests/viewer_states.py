"""Shared by the browser tests of the viewer: a viewer state (its URL names and units, the CLI's) as
the View fields of terrell.render and auto_exposure_ev, and the page's render of a state."""

from __future__ import annotations

import numpy as np

__all__ = ["view_fields", "gpu_render"]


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
