"""Shot lists for a robotic panoramic head: rows of photos that cover the sphere, as Papywizard presets.

A photo of a pinhole camera with focal length f (in pixels: the focal length in millimetres times
the sensor's pixels per millimetre) has f/cos θ or more pixels per radian everywhere in its frame
(f/cos²θ radially, f/cos θ across, at θ from its axis), so a panorama stitched from such photos holds
f pixels per radian wherever they cover, and an equirect of width 2πf keeps it (docs/design.md §10).
One lens gives one density: shooting more photos with the same lens adds overlap, not detail. Where a
plan (:mod:`terrell.plan.density`) needs more than f, only a longer lens helps; :func:`focal_for_density`
says which, and a second preset of that lens's shots over just the region that needs it
(:func:`shots_seeing`) is what the photographer adds after changing lenses.

Shots are planned on frames shrunk by the overlap: a frame of half-angles (a, b) is planned as one of
(a(1 − o), b(1 − o)), and the shrunk frames are placed to leave no gap, so neighbouring photos share
at least a fraction o of their width or height. One shot straight up and one straight down cover the
caps within min(a, b)(1 − o) of the poles; rows of equal height cover the rest, each row with as many
shots as its tilted frames need (the corners of a frame tilted up dip towards the horizon, so rows
near the poles need more than the 2π/(2a) of the equator's).

The preset format is Papywizard's ``presets.xml``: ``<papywizard><preset name="…"><tooltip>…</tooltip>
<shoot><pict yaw="…" pitch="…"/>…</shoot></preset></papywizard>``, yaw and pitch in degrees from the
head's starting position (yaw positive to the right, pitch positive up: terrell's own yaw and pitch
when the head starts at the panorama's centre column on the horizon). PTGui and Hugin can take the
same positions as the photos' initial yaw and pitch.

References
----------
- Papywizard (http://www.papywizard.org), ``presets.xml`` and its preset format.
- docs/design.md §1 (yaw and pitch), §10 (the plan).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from xml.etree import ElementTree

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.projections.camera import orientation_matrix

__all__ = [
    "DEFAULT_OVERLAP",
    "SENSORS",
    "Preset",
    "Shot",
    "ShotCamera",
    "covered",
    "focal_for_density",
    "papywizard_xml",
    "shot_grid",
    "shots_seeing",
    "sweep_order",
]

#: Named sensor formats, width × height in millimetres (landscape).
SENSORS: dict[str, tuple[float, float]] = {
    "full-frame": (36.0, 24.0),
    "aps-c": (23.5, 15.6),
    "aps-c-canon": (22.3, 14.9),
    "micro-four-thirds": (17.3, 13.0),
    "one-inch": (13.2, 8.8),
}
#: Share of a frame's width (and height) that neighbouring photos have in common: 25 %, the usual
#: least for control points in PTGui and Hugin.
DEFAULT_OVERLAP = 0.25
#: Pitch samples across a row's band when finding how far its frames reach in yaw.
_BAND_SAMPLES = 65
#: Bisection steps for a row's yaw reach (π/2⁴⁰: far below any frame).
_BISECTION_STEPS = 40
#: Extra rows tried beyond the fewest: more rows of lower height can need fewer shots in all.
_EXTRA_ROWS = 3
#: The yaw reach found is shrunk by this factor, a margin for the sampled band.
_REACH_MARGIN = 1.0 - 1e-6


@dataclass(frozen=True)
class ShotCamera:
    """A camera on the head: lens, sensor and pixels, as mounted (a camera turned to portrait has
    its sensor's width and pixel width swapped with its height).

    Attributes
    ----------
    focal_mm : float
        Focal length, millimetres (a rectilinear lens).
    sensor_mm : (width, height)
        The sensor's size as mounted, millimetres.
    sensor_px : (width, height)
        The photos' size as mounted, pixels.
    """

    focal_mm: float
    sensor_mm: tuple[float, float]
    sensor_px: tuple[int, int]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.focal_mm) and self.focal_mm > 0.0):
            raise ValueError(f"focal length must be a positive number of millimetres, got {self.focal_mm!r}")
        if len(self.sensor_mm) != 2 or not all(math.isfinite(s) and s > 0.0 for s in self.sensor_mm):
            raise ValueError(f"sensor must be two positive sizes in millimetres, got {self.sensor_mm!r}")
        if len(self.sensor_px) != 2 or not all(int(s) == s and s > 0 for s in self.sensor_px):
            raise ValueError(f"sensor pixels must be two positive whole numbers, got {self.sensor_px!r}")
        pitch_x, pitch_y = (mm / px for mm, px in zip(self.sensor_mm, self.sensor_px, strict=True))
        if abs(pitch_x / pitch_y - 1.0) > 0.05:
            raise ValueError(
                f"sensor {self.sensor_mm[0]:g}x{self.sensor_mm[1]:g} mm and "
                f"{self.sensor_px[0]}x{self.sensor_px[1]} pixels do not have square pixels "
                "(is one of them turned to portrait and the other not?)"
            )

    @property
    def focal_px(self) -> float:
        """Focal length in pixels: the photos' pixels per radian at their centre (their least)."""
        return self.focal_mm * self.sensor_px[0] / self.sensor_mm[0]

    @property
    def half_angles(self) -> tuple[float, float]:
        """Half the horizontal and vertical fields of view, radians."""
        return math.atan(0.5 * self.sensor_mm[0] / self.focal_mm), math.atan(0.5 * self.sensor_mm[1] / self.focal_mm)

    def with_focal(self, focal_mm: float) -> ShotCamera:
        """The same camera with another lens."""
        return replace(self, focal_mm=float(focal_mm))


@dataclass(frozen=True)
class Shot:
    """One photo's direction: yaw and pitch in radians (docs/design.md §1), no roll."""

    yaw: float
    pitch: float


@dataclass(frozen=True)
class Preset:
    """A named list of shots for one lens (one ``<preset>`` of a Papywizard file)."""

    name: str
    tooltip: str
    shots: tuple[Shot, ...]


def focal_for_density(camera: ShotCamera, density: float) -> float:
    """The focal length (mm) whose photos have ``density`` pixels per radian (at their centre, their
    least) on this camera's sensor."""
    return float(density) * camera.sensor_mm[0] / camera.sensor_px[0]


def shot_grid(camera: ShotCamera, overlap: float = DEFAULT_OVERLAP) -> tuple[Shot, ...]:
    """Shots that cover the whole sphere with at least ``overlap`` between neighbours (module
    docstring): the zenith, rows from the top down (each row's yaws alternating direction, so the
    head sweeps back and forth), the nadir.

    Parameters
    ----------
    camera : ShotCamera
    overlap : float
        Share of a frame's width and height neighbouring photos have in common, in [0, 0.9].
    """
    if not (math.isfinite(overlap) and 0.0 <= overlap <= 0.9):
        raise ValueError(f"overlap must be in [0, 0.9], got {overlap!r}")
    half_x, half_y = (a * (1.0 - overlap) for a in camera.half_angles)
    cap = min(half_x, half_y)
    # The rows cover the band |pitch| ≤ π/2 − cap between the two polar shots.
    span = math.pi - 2.0 * cap
    fewest = max(1, math.ceil(span / (2.0 * half_y)))
    best: list[list[Shot]] | None = None
    for rows in range(fewest, fewest + _EXTRA_ROWS + 1):
        height = span / rows
        if 0.5 * height >= half_y:
            continue  # the band would touch the frame's top edge, which dips at the frame's sides
        planned = [_row(-(0.5 * math.pi - cap) + (k + 0.5) * height, 0.5 * height, half_x, half_y) for k in range(rows)]
        if best is None or sum(map(len, planned)) < sum(map(len, best)):
            best = planned
    assert best is not None  # rows = fewest + 1 always leaves room
    shots = [Shot(0.0, 0.5 * math.pi)]
    for k, row in enumerate(reversed(best)):
        shots.extend(row if k % 2 == 0 else row[::-1])
    shots.append(Shot(0.0, -0.5 * math.pi))
    return tuple(shots)


def covered(camera: ShotCamera, shots: Sequence[Shot], directions: ArrayLike) -> NDArray[np.bool_]:
    """Whether each unit direction (object frame, shape (..., 3)) falls inside at least one shot's frame."""
    d = np.asarray(directions, dtype=np.float64)
    result = np.zeros(d.shape[:-1], dtype=bool)
    for shot in shots:
        result |= _inside(camera, shot, d)
    return result


def shots_seeing(camera: ShotCamera, shots: Sequence[Shot], directions: ArrayLike) -> tuple[Shot, ...]:
    """The shots whose frames hold at least one of ``directions`` (shape (N, 3)), in their order.

    Taken from a grid that covers the sphere (:func:`shot_grid`), they cover every one of the
    directions: each direction's covering shot is among them.
    """
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    if d.shape[0] == 0:
        return ()
    # A frame holds only directions within its half-diagonal of its axis: test those alone.
    reach = math.atan(math.hypot(*(math.tan(a) for a in camera.half_angles)))
    cos_reach = math.cos(reach)
    kept = []
    for shot in shots:
        axis = orientation_matrix(shot.yaw, shot.pitch, 0.0)[:, 2]
        near = d[d @ axis >= cos_reach - 1e-12]
        if near.shape[0] and np.any(_inside(camera, shot, near)):
            kept.append(shot)
    return tuple(kept)


def sweep_order(shots: Sequence[Shot]) -> tuple[Shot, ...]:
    """Shots ordered for the head: rows from the top down, each row's yaws in turn alternating
    direction, and yaws written within ±π of the shots' circular mean (a region behind the camera's
    start, around yaw π, is swept through π rather than round the back through 0)."""
    if not shots:
        return ()
    mean = math.atan2(sum(math.sin(s.yaw) for s in shots), sum(math.cos(s.yaw) for s in shots))
    rows: dict[float, list[float]] = {}
    for shot in shots:
        rows.setdefault(shot.pitch, []).append(mean + math.remainder(shot.yaw - mean, 2.0 * math.pi))
    ordered: list[Shot] = []
    for k, pitch in enumerate(sorted(rows, reverse=True)):
        yaws = sorted(rows[pitch], reverse=k % 2 == 1)
        ordered.extend(Shot(yaw, pitch) for yaw in yaws)
    return tuple(ordered)


def papywizard_xml(presets: Sequence[Preset]) -> str:
    """A Papywizard presets file holding ``presets``: the text of ``presets.xml``'s format (module
    docstring), yaw and pitch in degrees with one decimal more than Papywizard's own."""
    root = ElementTree.Element("papywizard")
    for preset in presets:
        node = ElementTree.SubElement(root, "preset", name=preset.name)
        ElementTree.SubElement(node, "tooltip").text = preset.tooltip
        shoot = ElementTree.SubElement(node, "shoot")
        for shot in preset.shots:
            ElementTree.SubElement(shoot, "pict", yaw=_degrees(shot.yaw), pitch=_degrees(shot.pitch))
    ElementTree.indent(root, space="    ")
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ElementTree.tostring(root, encoding="unicode") + "\n"


# --- private helpers --------------------------------------------------------------------------------


def _row(pitch: float, half_height: float, half_x: float, half_y: float) -> list[Shot]:
    """The shots of one row at ``pitch`` whose (shrunk) frames cover the band pitch ± half_height:
    as far apart in yaw as the frame reaches over the whole band."""
    band = np.linspace(pitch - half_height, pitch + half_height, _BAND_SAMPLES)
    tan_x, tan_y = math.tan(half_x), math.tan(half_y)
    rotation = orientation_matrix(0.0, pitch, 0.0)

    def holds(yaw: float) -> bool:
        d = np.stack([np.cos(band) * math.sin(yaw), np.sin(band), np.cos(band) * math.cos(yaw)], axis=-1)
        ray = d @ rotation  # in the camera's frame
        return bool(
            np.all(
                (ray[:, 2] > 0.0) & (np.abs(ray[:, 0]) <= tan_x * ray[:, 2]) & (np.abs(ray[:, 1]) <= tan_y * ray[:, 2])
            )
        )

    low, high = 0.0, math.pi
    if holds(high):
        low = high
    else:
        for _ in range(_BISECTION_STEPS):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if holds(middle) else (low, middle)
    reach = low * _REACH_MARGIN
    count = max(1, math.ceil(math.pi / reach)) if reach > 0.0 else 0
    if count == 0:
        raise ValueError(
            f"a frame of {math.degrees(2 * half_y):.3g}° cannot cover a row of {math.degrees(2 * half_height):.3g}°"
        )
    step = 2.0 * math.pi / count
    return [Shot(k * step, pitch) for k in range(count)]


def _inside(camera: ShotCamera, shot: Shot, d: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether unit directions fall inside one shot's (whole, unshrunk) frame."""
    tan_x, tan_y = (math.tan(a) for a in camera.half_angles)
    ray = d @ orientation_matrix(shot.yaw, shot.pitch, 0.0)  # in the shot's camera frame
    lz = ray[..., 2]
    return (lz > 0.0) & (np.abs(ray[..., 0]) <= tan_x * lz) & (np.abs(ray[..., 1]) <= tan_y * lz)


def _degrees(angle: float) -> str:
    """An angle in radians as Papywizard's degrees: two decimals, yaw in [0, 360) or (−180, 180] as given."""
    value = round(math.degrees(angle), 2)
    return f"{value + 0.0:.2f}"
