"""The viewer in a notebook: :class:`Viewer`, an `anywidget <https://anywidget.dev>`_ that draws the
relativistic view with the web viewer's own renderer (``pip install 'terrell[notebook]'``).

The widget is the viewer's page without its controls: the same ES modules and shaders
(:mod:`terrell.widget.bundle` inlines them into the widget's one module), reading the same site
(:class:`terrell.viewer.site.Site`), whose files the kernel sends over the widget's comm as
``terrell view``'s server sends them over HTTP. Nothing is loaded from the internet, so it works
offline wherever anywidget does (JupyterLab, Notebook 7, VS Code).

Its traits are the view's, under :func:`terrell.render`'s names, and they sync both ways: set
``viewer.beta = 0.9`` in Python and the view follows; drag in the view and ``viewer.look_deg``
follows. Every value is checked as :func:`terrell.render` checks it (:mod:`terrell.options`), and a
bad one is refused with a one-line :class:`ViewerValueError`.

This module sits on floor 8 with the CLI (docs/design.md §8): it imports the viewer and the loader
below it, and nothing imports it but a user.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np
import traitlets

from terrell import options
from terrell.errors import InputError
from terrell.options import SKY_FRAMES, VIEWER_MAX_BETA
from terrell.sampling.panorama import Panorama
from terrell.sky.star_field import StarField
from terrell.sources import bundled_panorama_path, load_panorama
from terrell.viewer.site import Site
from terrell.widget.bundle import widget_module

try:
    import anywidget
except ImportError as exc:  # pragma: no cover - the extra is part of the test install
    raise ImportError("terrell.widget needs the notebook extra: pip install 'terrell[notebook]'") from exc

__all__ = ["Viewer", "ViewerValueError", "STATE_NAMES", "DEFAULT_WIDGET_SIZE"]

#: The widget's traits that are the viewer page's state (``static/state.js``), by the page's names.
#: ``stars`` and ``magnitude_limit`` together are the page's ``stars`` (none, "all" or a magnitude).
STATE_NAMES = {
    "beta": "beta",
    "heading_deg": "heading",
    "look_deg": "look",
    "fov_deg": "fov",
    "projection": "projection",
    "effects": "effects",
    "spectrum": "spectrum",
    "exposure_ev": "exposure",
    "tonemap": "tonemap",
    "cmb": "cmb",
    "sky_frame": "sky_frame",
}

#: The canvas's drawing buffer (width, height) in pixels, unless ``size`` is given.
DEFAULT_WIDGET_SIZE = (640, 360)

#: The fastest the viewer goes, as a rapidity (η = artanh β).
_MAX_RAPIDITY = math.atanh(VIEWER_MAX_BETA)

#: The widget's look: the canvas fills its output up to its own size.
_CSS = """
.terrell-widget { position: relative; }
.terrell-widget canvas { display: block; width: 100%; height: auto; touch-action: none; cursor: grab; }
.terrell-widget .terrell-message { font: 12px sans-serif; color: #b00; padding: 4px 0; }
"""


class ViewerValueError(traitlets.TraitError, ValueError):
    """A trait value the view cannot take: terrell's one-line message (:mod:`terrell.options`). A
    ``TraitError`` for traitlets, and a ``ValueError`` as every other check of terrell raises."""


def _checked(check, *args):
    """``check(*args)``, its ``ValueError`` as a :class:`ViewerValueError` (the same one line)."""
    try:
        return check(*args)
    except ValueError as exc:
        raise ViewerValueError(str(exc)) from None


def _beta(value: Any) -> float:
    beta = options.check_speed("beta", value)
    if not 0.0 <= beta <= VIEWER_MAX_BETA:
        raise ValueError(f"beta must be in [0, {VIEWER_MAX_BETA:g}] (the viewer's top speed), got {value!r}")
    return beta


def _rapidity(value: Any) -> float:
    eta = options.check_rapidity("rapidity", value)
    if eta > _MAX_RAPIDITY:
        raise ValueError(
            f"rapidity must be in [0, {_MAX_RAPIDITY:.6g}] (the viewer's top speed, β = {VIEWER_MAX_BETA:g}), "
            f"got {value!r}"
        )
    return eta


def _exposure(value: Any) -> float | str:
    if isinstance(value, str) and value != "auto":
        raise ValueError(f"exposure_ev must be a number of stops or 'auto', got {value!r}")
    return "auto" if value == "auto" else options.check_exposure(value)


def _json(value: Any) -> Any:
    """A value as it travels to the page and back (tuples become lists)."""
    return json.loads(json.dumps(value))


class Viewer(anywidget.AnyWidget):
    """The relativistic view of a panorama in a notebook, drawn by the web viewer's renderer.

    Parameters
    ----------
    panorama : Panorama, ndarray or path-like, optional
        What to show, as :func:`terrell.load_panorama` takes it (default: the bundled summit,
        :func:`terrell.bundled_panorama_path`). An 8-bit JPEG or PNG file is sent as it is and decoded
        by the browser, as ``terrell view`` does; anything else as its mip levels.
    **view
        The view's traits, by :func:`terrell.render`'s names: ``beta`` (or ``rapidity``),
        ``heading_deg``, ``look_deg``, ``fov_deg``, ``projection``, ``effects``, ``spectrum``,
        ``exposure_ev`` (a number, or "auto"), ``tonemap``, ``stars`` (True: the Hipparcos 2 stars),
        ``magnitude_limit``, ``cmb``, ``sky_frame``, and ``size`` (the canvas's drawing buffer,
        (width, height) in pixels).

    Raises
    ------
    ViewerValueError
        For a value out of its range (one line, as :func:`terrell.render` says it).
    TypeError
        For a name that is none of the view's.
    terrell.errors.InputError
        If the panorama cannot be read.

    Examples
    --------
    >>> from terrell.widget import Viewer
    >>> viewer = Viewer(beta=0.9, effects="full")
    >>> viewer                      # doctest: +SKIP
    >>> viewer.look_deg = (90, 0, 0)
    >>> image = viewer.screenshot()  # doctest: +SKIP  (a later cell: the frame it has drawn)
    """

    _esm = traitlets.Unicode(widget_module()).tag(sync=True)
    _css = traitlets.Unicode(_CSS).tag(sync=True)
    #: The page's name of each trait (the module's STATE_NAMES), for widget.js.
    _state_names = traitlets.Dict(STATE_NAMES).tag(sync=True)

    beta = traitlets.Float(0.0).tag(sync=True)
    #: β's rapidity η = artanh β (Python only; it and beta follow each other).
    rapidity = traitlets.Float(0.0)
    heading_deg = traitlets.Tuple(traitlets.Float(), traitlets.Float(), default_value=None, allow_none=True).tag(
        sync=True
    )
    look_deg = traitlets.Tuple(
        traitlets.Float(), traitlets.Float(), traitlets.Float(), default_value=options.DEFAULT_LOOK_DEG
    ).tag(sync=True)
    fov_deg = traitlets.Float(options.DEFAULT_FOV_DEG).tag(sync=True)
    projection = traitlets.Unicode(options.projection.default).tag(sync=True)
    effects = traitlets.Unicode(options.effects.default).tag(sync=True)
    spectrum = traitlets.Unicode(options.spectrum.default).tag(sync=True)
    exposure_ev = traitlets.Union(
        [traitlets.Float(), traitlets.Unicode()], default_value=options.DEFAULT_EXPOSURE_EV
    ).tag(sync=True)
    tonemap = traitlets.Unicode(options.tonemap.default).tag(sync=True)
    stars = traitlets.Bool(False).tag(sync=True)
    magnitude_limit = traitlets.Float(None, allow_none=True).tag(sync=True)
    cmb = traitlets.Bool(False).tag(sync=True)
    sky_frame = traitlets.Unicode(SKY_FRAMES[0]).tag(sync=True)
    size = traitlets.Tuple(traitlets.Int(), traitlets.Int(), default_value=DEFAULT_WIDGET_SIZE).tag(sync=True)
    #: What went wrong in the page (empty while it draws): set by the view, read only.
    error = traitlets.Unicode("").tag(sync=True)

    #: The traits a user sets (the constructor's keywords).
    VIEW_TRAITS = (*STATE_NAMES, "rapidity", "stars", "magnitude_limit", "size")

    def __init__(self, panorama: Any = None, **view: Any) -> None:
        unknown = sorted(set(view) - set(self.VIEW_TRAITS))
        if unknown:
            raise TypeError(
                f"Viewer() got unexpected keyword argument(s) {', '.join(unknown)} "
                f"(the view's are: {', '.join(self.VIEW_TRAITS)})"
            )
        if "beta" in view and "rapidity" in view:
            raise TypeError("Viewer() takes beta or rapidity, not both")
        source = bundled_panorama_path() if panorama is None else panorama
        path = source if isinstance(source, (str, os.PathLike)) else None
        name = os.path.basename(os.fspath(path)) if path is not None else "panorama"
        loaded = load_panorama(source)
        if not isinstance(loaded, Panorama):
            # The page draws RGB texels: spectral and temperature maps are the CPU renderer's alone.
            what = f"'{path}'" if path is not None else "the panorama"
            raise InputError(
                f"{what}: the viewer shows RGB panoramas, got a {type(loaded).__name__} (terrell.render renders it)"
            )
        self._site = Site(loaded, name=name, source=path)
        #: The last frame a view sent: (the traits it shows, its pixels), or None.
        self._frame: tuple[dict, np.ndarray] | None = None
        self._linking = False
        super().__init__(**view)
        self.on_msg(self._on_message)

    # --- the checks --------------------------------------------------------------------------------

    @traitlets.validate("beta")
    def _check_beta(self, proposal):
        return _checked(_beta, proposal["value"])

    @traitlets.validate("rapidity")
    def _check_rapidity(self, proposal):
        return _checked(_rapidity, proposal["value"])

    @traitlets.validate("heading_deg")
    def _check_heading(self, proposal):
        value = proposal["value"]
        return None if value is None else _checked(options.check_angles, "heading_deg", value, 2)

    @traitlets.validate("look_deg")
    def _check_look(self, proposal):
        return _checked(options.check_angles, "look_deg", proposal["value"], 3)

    @traitlets.validate("fov_deg")
    def _check_fov(self, proposal):
        return _checked(options.check_fov, self.projection, proposal["value"])

    @traitlets.validate("projection", "effects", "spectrum", "tonemap")
    def _check_choice(self, proposal):
        return _checked(getattr(options, proposal["trait"].name).check, proposal["value"])

    @traitlets.validate("exposure_ev")
    def _check_exposure(self, proposal):
        return _checked(_exposure, proposal["value"])

    @traitlets.validate("magnitude_limit")
    def _check_magnitude(self, proposal):
        value = proposal["value"]
        return None if value is None else _checked(options.check_finite, "magnitude_limit", value)

    @traitlets.validate("sky_frame")
    def _check_sky_frame(self, proposal):
        return _checked(options.check_choice, "sky_frame", proposal["value"], SKY_FRAMES)

    @traitlets.validate("size")
    def _check_size(self, proposal):
        return _checked(options.check_size, proposal["value"])

    @traitlets.observe("beta")
    def _beta_changed(self, change):
        if not self._linking:
            self._linking = True
            try:
                self.rapidity = math.atanh(change["new"])
            finally:
                self._linking = False

    @traitlets.observe("rapidity")
    def _rapidity_changed(self, change):
        if not self._linking:
            self._linking = True
            try:
                self.beta = math.tanh(change["new"])
            finally:
                self._linking = False

    # --- the page's messages -----------------------------------------------------------------------

    def _on_message(self, _widget, content: dict, buffers: list) -> None:
        """A file the page asks for (its site's, :meth:`terrell.viewer.site.Site.data_file`), or a
        frame it drew (kept for :meth:`screenshot`)."""
        kind = content.get("kind") if isinstance(content, dict) else None
        if kind == "fetch":
            path = str(content.get("path", ""))
            reply = {"kind": "file", "key": content.get("key"), "id": content.get("id")}
            try:
                data = self._site.data_file(path)
            except Exception as exc:  # noqa: BLE001 - the page shows it; the kernel goes on
                self.send({**reply, "status": 500, "message": f"{path}: {exc}"})
                return
            if data is None:
                self.send({**reply, "status": 404, "message": f"{path}: no such file"})
            else:
                self.send({**reply, "status": 200}, buffers=[data])
        elif kind == "frame" and buffers:
            width, height = int(content["width"]), int(content["height"])
            pixels = np.frombuffer(bytes(buffers[0]), dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()
            self._frame = (content.get("traits", {}), pixels)

    def _drawn_traits(self) -> dict:
        """The traits as the page sends them back with a frame."""
        return _json({name: getattr(self, name) for name in (*STATE_NAMES, "stars", "magnitude_limit", "size")})

    # --- public ------------------------------------------------------------------------------------

    def screenshot(self) -> np.ndarray:
        """The canvas as the view last drew it: (height, width, 3) uint8 sRGB, top row first.

        The page draws once the cell that changed a trait has run, and sends the frame back when the
        kernel is free to hear it, so call this in a later cell than the change.

        Raises
        ------
        RuntimeError
            If no view has drawn a frame yet (display the widget first), or not yet the traits as they
            are now.
        """
        if self._frame is None:
            reason = f" (the page says: {self.error})" if self.error else ""
            raise RuntimeError(
                f"the widget has drawn no frame yet{reason}: display it, then call screenshot() in a later cell"
            )
        traits, pixels = self._frame
        if traits != self._drawn_traits():
            raise RuntimeError(
                "the widget has not drawn the view as it is now (it draws once the cell that changed it has run): "
                "call screenshot() in a later cell"
            )
        return pixels.copy()

    def render_kwargs(self) -> dict[str, Any]:
        """The traits as :func:`terrell.render`'s keywords (with ``stars`` as the Hipparcos 2
        catalogue's :class:`terrell.StarField`): the CPU's render of what the widget shows."""
        from_traits = {name: getattr(self, name) for name in STATE_NAMES if name != "cmb"}
        kwargs: dict[str, Any] = {**from_traits, "cmb": self.cmb, "size": self.size}
        if self.stars:
            kwargs["stars"] = StarField.hipparcos()
            kwargs["magnitude_limit"] = self.magnitude_limit
        return kwargs
