"""Cube map → equirect resampling (terrell.stitch.cube) against analytic faces.

Reference: faces made here from a smooth function of direction, each pixel centre's direction written
from the face table of docs/design.md §2 (the direction a face looks along, and its image right and
down vectors), independently of terrell's cameras. The panorama must hold the same function at each
texel's direction (terrell.projections.equirect_to_direction). A checkerboard finer than the panorama
shows that coarse panoramas are filtered, not aliased.
"""

from __future__ import annotations

import numpy as np
import pytest

from terrell.projections import CUBE_FACE_ORDER, equirect_to_direction
from terrell.stitch import cube_faces_to_equirect

#: Per face: the axis it looks along, its image right and its image down (docs/design.md §2's table).
FACES = {
    "posx": ((1, 0, 0), (0, 0, -1), (0, -1, 0)),
    "negx": ((-1, 0, 0), (0, 0, 1), (0, -1, 0)),
    "posy": ((0, 1, 0), (1, 0, 0), (0, 0, 1)),
    "negy": ((0, -1, 0), (1, 0, 0), (0, 0, -1)),
    "posz": ((0, 0, 1), (1, 0, 0), (0, -1, 0)),
    "negz": ((0, 0, -1), (-1, 0, 0), (0, -1, 0)),
}

#: Face size of the smooth test, and the panorama height that keeps its resolution (2N).
SIZE = 64
#: |panorama − function| for the smooth faces: bilinear interpolation of a function whose second
#: derivative across a face is at most ~1 per face-width², over pixels 2/N wide, errs by about
#: (2/N)²/8 ≈ 1.2e-4; trilinear at the face corners (footprints up to 2.4 face pixels) blurs a little
#: more. A face turned the wrong way or swapped errs by ~1.
SMOOTH_TOLERANCE = 2e-3
#: Within half a pixel of a face's edge, clamp addressing repeats the edge pixel rather than reaching
#: into the neighbouring face (as cube maps without seamless filtering do): the error is up to the
#: function's change over half a pixel, |∇f| · 1/N ≈ 0.5/64 ≈ 8e-3.
EDGE_TOLERANCE = 8e-3
#: Largest deviation from a one-pixel checkerboard's mean (0.5) in a panorama four times coarser than
#: the faces. Unfiltered (bilinear in the faces), the squares alias into moiré of up to ±0.5. Filtered,
#: the level is log2(footprint) − LOD_BIAS (terrell.stitch.loops): a texel spans at least ~3.1 face
#: pixels here, so at most 35 % of level 0 (the checkerboard's ±0.5) mixes with level 1 (exactly 0.5),
#: a deviation of at most 0.175 (measured 0.128).
CHECKER_DEVIATION = 0.175


def _face_directions(name: str, size: int) -> np.ndarray:
    forward, right, down = (np.array(v, dtype=np.float64) for v in FACES[name])
    t = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    d = forward + t[None, :, None] * right + t[:, None, None] * down
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _smooth(d: np.ndarray) -> np.ndarray:
    """A smooth RGB function of direction, different on every face and in every channel."""
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    return np.stack([0.5 + 0.4 * x, 0.5 + 0.3 * y + 0.1 * x * z, 0.5 + 0.4 * z * (1 - 0.5 * y)], axis=-1)


def test_faces_land_where_their_directions_point():
    faces = [_smooth(_face_directions(name, SIZE)).astype(np.float32) for name in CUBE_FACE_ORDER]
    panorama = cube_faces_to_equirect(faces)
    height = 2 * SIZE
    assert panorama.shape == (height, 2 * height, 3)
    y, x = np.mgrid[0:height, 0 : 2 * height] + 0.5
    directions = equirect_to_direction(x, y, 2 * height, height)
    expected = _smooth(directions)
    # The texels within half a face pixel of a face's edge: a tangent coordinate beyond ±(1 − 1/N).
    magnitudes = np.sort(np.abs(directions), axis=-1)
    edge = magnitudes[..., 1] / magnitudes[..., 2] > 1.0 - 1.0 / SIZE
    error = np.abs(panorama - expected).max(axis=-1)
    assert error[~edge].max() <= SMOOTH_TOLERANCE
    assert error[edge].max() <= EDGE_TOLERANCE
    # The same faces with up and down swapped must fail clearly.
    swapped = list(faces)
    swapped[2], swapped[3] = faces[3], faces[2]
    assert np.abs(cube_faces_to_equirect(swapped) - expected).max() > 50 * SMOOTH_TOLERANCE


def test_a_coarse_panorama_is_filtered_not_aliased():
    size = 256
    checker = ((np.arange(size)[:, None] + np.arange(size)[None, :]) % 2).astype(np.float32)
    faces = [np.repeat(checker[:, :, None], 3, axis=2)] * 6
    panorama = cube_faces_to_equirect(faces, height=size // 2)
    # Away from the poles (where a ring of texels is far narrower than a face pixel, and the isotropic
    # filter keeps the finer level of the two axes), every texel averages many squares.
    rows = slice(size // 8, size // 2 - size // 8)
    assert np.abs(panorama[rows] - 0.5).max() <= CHECKER_DEVIATION


@pytest.mark.parametrize(
    ("faces", "height", "text"),
    [
        ([np.zeros((4, 4, 3), np.float32)] * 5, None, "6 faces"),
        ([np.zeros((4, 5, 3), np.float32)] * 6, None, "square"),
        ([np.zeros((4, 4, 3), np.float32)] * 5 + [np.zeros((8, 8, 3), np.float32)], None, "same size"),
        ([np.zeros((4, 4, 3), np.float32)] * 6, 0, "positive integer"),
    ],
)
def test_bad_cube_maps_are_refused(faces, height, text):
    with pytest.raises(ValueError, match=text):
        cube_faces_to_equirect(faces, height)
