"""Shot lists for a panoramic head (terrell.plan.shots): the whole sphere covered, the overlap kept,
the detail shots over their region, and Papywizard's preset format.

Coverage is checked against a fine sampling of the sphere (a Fibonacci lattice, spacing about 0.4°)
with each shot's frame written out here: a direction is inside a pinhole photo when it is in front
of it and its tangent-plane point lies within the sensor's half-width and half-height over f.
"""

from __future__ import annotations

import math
from xml.etree import ElementTree

import numpy as np
import pytest
from tolerances import ROUNDOFF

from terrell.plan.shots import (
    SENSORS,
    Preset,
    Shot,
    ShotCamera,
    covered,
    focal_for_density,
    papywizard_xml,
    shot_grid,
    shots_seeing,
    sweep_order,
)
from terrell.projections.camera import forward_vector, orientation_matrix

#: Directions sampling the sphere: neighbours ~0.4° apart, far finer than any frame's overlap.
SPHERE_SAMPLES = 250_000

#: The centre lines are sampled at 801 points (0.125 % of the frame apiece), and a tilted neighbour's
#: edge crosses them obliquely: a share may come out this much below the planned overlap.
OVERLAP_SAMPLING = 0.01

#: Papywizard's angles are written in degrees to two decimals: half a unit in the last.
PAPYWIZARD_DEG_ATOL = 0.005

CAMERAS = {
    "24mm-portrait": ShotCamera(24.0, (24.0, 36.0), (4000, 6000)),
    "50mm-landscape": ShotCamera(50.0, (36.0, 24.0), (6000, 4000)),
    "12mm-m43": ShotCamera(12.0, SENSORS["micro-four-thirds"], (5184, 3888)),
    "85mm-aps-c": ShotCamera(85.0, SENSORS["aps-c"], (6000, 3983)),
}


def _fibonacci(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    polar = np.arccos(1.0 - 2.0 * i / n)
    azimuth = math.pi * (1.0 + 5.0**0.5) * i
    return np.stack([np.cos(azimuth) * np.sin(polar), np.cos(polar), np.sin(azimuth) * np.sin(polar)], axis=-1)


def _in_frame(camera: ShotCamera, shot: Shot, d: np.ndarray) -> np.ndarray:
    """Inside one photo, written out: camera space by R(yaw, pitch)ᵀ, then the sensor's bounds."""
    local = d @ orientation_matrix(shot.yaw, shot.pitch, 0.0)
    half_w, half_h = 0.5 * camera.sensor_mm[0] / camera.focal_mm, 0.5 * camera.sensor_mm[1] / camera.focal_mm
    return (
        (local[:, 2] > 0)
        & (np.abs(local[:, 0] / np.where(local[:, 2] > 0, local[:, 2], 1)) <= half_w)
        & (np.abs(local[:, 1] / np.where(local[:, 2] > 0, local[:, 2], 1)) <= half_h)
    )


@pytest.mark.parametrize(
    "name, overlap",
    [("24mm-portrait", 0.25), ("50mm-landscape", 0.25), ("12mm-m43", 0.25), ("24mm-portrait", 0.0), ("12mm-m43", 0.5)],
)
def test_grid_covers_the_whole_sphere(name, overlap):
    camera = CAMERAS[name]
    shots = shot_grid(camera, overlap)
    sphere = _fibonacci(SPHERE_SAMPLES)
    seen = np.zeros(len(sphere), dtype=bool)
    for shot in shots:
        seen |= _in_frame(camera, shot, sphere)
    assert seen.all(), f"{(~seen).sum()} directions in no photo"
    # Zenith first, nadir last; rows from the top down.
    assert shots[0].pitch == pytest.approx(math.pi / 2) and shots[-1].pitch == pytest.approx(-math.pi / 2)
    pitches = [s.pitch for s in shots]
    assert pitches == sorted(pitches, reverse=True)


def test_covered_is_the_frames_union():
    camera = CAMERAS["50mm-landscape"]
    shots = shot_grid(camera)[:7]
    sphere = _fibonacci(20_000)
    expected = np.zeros(len(sphere), dtype=bool)
    for shot in shots:
        expected |= _in_frame(camera, shot, sphere)
    np.testing.assert_array_equal(covered(camera, shots, sphere), expected)


def _centre_line(camera: ShotCamera, shot: Shot, axis: int) -> np.ndarray:
    """Directions along a photo's horizontal (axis 0) or vertical (axis 1) centre line, evenly in angle."""
    half = camera.half_angles[axis]
    t = np.tan(np.linspace(-half, half, 801))
    local = np.zeros((t.size, 3))
    local[:, axis], local[:, 2] = t, 1.0
    local /= np.linalg.norm(local, axis=1, keepdims=True)
    return local @ orientation_matrix(shot.yaw, shot.pitch, 0.0).T


@pytest.mark.parametrize("name", ["24mm-portrait", "50mm-landscape", "12mm-m43"])
def test_neighbours_overlap(name):
    """Each photo shares at least the overlap (25 %) of its width with its neighbour in the row, and
    of its height with the row below: the share a stitcher finds control points in."""
    camera, overlap = CAMERAS[name], 0.25
    shots = shot_grid(camera, overlap)
    rows: dict[float, list[Shot]] = {}
    for shot in shots[1:-1]:
        rows.setdefault(shot.pitch, []).append(shot)
    pitches = sorted(rows, reverse=True)
    for upper, lower in zip(pitches, pitches[1:] + [None], strict=True):
        row = sorted(rows[upper], key=lambda s: s.yaw)
        for shot, neighbour in zip(row, row[1:] + row[:1], strict=True):
            if neighbour is not shot:
                share = covered(camera, [neighbour], _centre_line(camera, shot, 0)).mean()
                assert share >= overlap - OVERLAP_SAMPLING, (upper, shot, share)
        if lower is not None:
            for shot in row:
                share = covered(camera, rows[lower], _centre_line(camera, shot, 1)).mean()
                assert share >= overlap - OVERLAP_SAMPLING, (upper, shot, share)


def test_longer_lens_needs_more_shots():
    counts = [len(shot_grid(CAMERAS["50mm-landscape"].with_focal(f))) for f in (16.0, 35.0, 85.0)]
    assert counts == sorted(counts) and counts[0] < counts[-1]


def test_detail_shots_cover_their_region():
    """The shots of a long lens that see a region (here a cap around yaw 180°) are few, and every
    direction of the region is in one of them."""
    camera = CAMERAS["50mm-landscape"].with_focal(200.0)
    grid = shot_grid(camera)
    sphere = _fibonacci(SPHERE_SAMPLES)
    region = sphere[sphere @ forward_vector(math.pi, 0.05) > math.cos(math.radians(6.0))]
    kept = shots_seeing(camera, grid, region)
    assert 0 < len(kept) < 0.05 * len(grid)
    assert covered(camera, kept, region).all()
    ordered = sweep_order(kept)
    assert sorted((s.pitch, round(math.remainder(s.yaw, 2 * math.pi), 9)) for s in ordered) == sorted(
        (s.pitch, round(math.remainder(s.yaw, 2 * math.pi), 9)) for s in kept
    )
    # Swept through yaw 180° (not round the back through 0°): each row's yaws are within a frame of it.
    assert all(abs(s.yaw - math.pi) < math.radians(20.0) for s in ordered)


def test_focal_for_density_is_the_inverse_of_focal_px():
    camera = CAMERAS["24mm-portrait"]
    density = 13_440.0  # px/rad: 1920 px over 90°, times D = 14 (β = 0.99, behind)
    focal = focal_for_density(camera, density)
    assert camera.with_focal(focal).focal_px == pytest.approx(density, rel=ROUNDOFF)
    assert focal == pytest.approx(density * 0.006, rel=ROUNDOFF)  # 6 µm pixels


@pytest.mark.parametrize(
    "arguments",
    [
        (0.0, (36.0, 24.0), (6000, 4000)),
        (24.0, (36.0, -24.0), (6000, 4000)),
        (24.0, (36.0, 24.0), (4000, 6000)),
        (24.0, (36.0, 24.0), (6000, 0)),
    ],
)
def test_bad_cameras_are_refused(arguments):
    with pytest.raises(ValueError):
        ShotCamera(*arguments)


def test_papywizard_file_has_the_presets_structure():
    camera = CAMERAS["24mm-portrait"]
    base = shot_grid(camera)
    detail = (Shot(math.pi, 0.0), Shot(math.pi + 0.1, 0.05))
    text = papywizard_xml(
        [Preset("terrell: whole sphere", "all of it", base), Preset("terrell: detail", "the back", detail)]
    )
    assert text.startswith('<?xml version="1.0" encoding="utf-8"?>\n<papywizard>')
    root = ElementTree.fromstring(text.encode("utf-8"))
    assert root.tag == "papywizard"
    presets = root.findall("preset")
    assert [p.get("name") for p in presets] == ["terrell: whole sphere", "terrell: detail"]
    for preset, shots in zip(presets, (base, detail), strict=True):
        assert [child.tag for child in preset] == ["tooltip", "shoot"]
        picts = preset.find("shoot").findall("pict")
        assert len(picts) == len(shots)
        for pict, shot in zip(picts, shots, strict=True):
            assert set(pict.attrib) == {"yaw", "pitch"}
            assert float(pict.get("yaw")) == pytest.approx(math.degrees(shot.yaw), abs=PAPYWIZARD_DEG_ATOL)
            assert float(pict.get("pitch")) == pytest.approx(math.degrees(shot.pitch), abs=PAPYWIZARD_DEG_ATOL)
    assert presets[0].find("tooltip").text == "all of it"
