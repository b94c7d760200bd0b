"""Cube map ↔ equirect on the real summit faces (docs/design.md §2).

The six faces and the equirect panorama in tests/data are the same scene published by Pannellum as
two separately encoded JPEG sets, so they agree only up to JPEG and resampling error; the tests
compare against the size of a real convention error (a flipped or swapped face) to show they bite.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import terrell
from terrell.projections import CUBE_FACE_VIEWS_DEG, reorder_cube_faces
from terrell.sources import panorama_from_cube_faces

#: Mean |difference| (8-bit codes) of a face rendered from the equirect vs the published face, both
#: at 512²: JPEG noise of two encodings plus resampling, measured 0.5–4.8 codes per face.
FACE_MEAN_CODES = 6.0
#: A face with the wrong orientation differs by ~30 codes.
WRONG_FACE_MEAN_CODES = 20.0
#: Mean |difference| (linear) of the cube → equirect panorama vs the published equirect, at 1024×512,
#: per band of latitude: measured 0.001 (top), 0.004 (middle), 0.018 (bottom, where the two
#: masters' nadir patches differ); a swapped up/down face gives > 0.1 at the caps.
BAND_MEAN_LINEAR = {"top": 0.005, "middle": 0.01, "bottom": 0.03}


@pytest.fixture(scope="module")
def faces_srgb8(cube_dir):
    return [np.ascontiguousarray(cv2.imread(str(cube_dir / f"face{k}.jpg"))[:, :, ::-1]) for k in range(6)]


def _small(image, size):
    return cv2.resize(image, size, interpolation=cv2.INTER_AREA)


def test_equirect_to_cube_faces_match_the_published_faces(summit, faces_srgb8):
    faces = reorder_cube_faces(faces_srgb8, "pannellum")
    for face, (yaw, pitch) in zip(faces, CUBE_FACE_VIEWS_DEG, strict=True):
        rendered = terrell.render(summit, beta=0.0, size=(512, 512), fov_deg=90.0, look_deg=(yaw, pitch, 0.0))
        reference = _small(face, (512, 512))
        assert np.abs(rendered.astype(int) - reference.astype(int)).mean() <= FACE_MEAN_CODES
        # The same comparison against the face turned upside down must fail clearly.
        assert np.abs(rendered.astype(int) - reference[::-1].astype(int)).mean() >= WRONG_FACE_MEAN_CODES


def _bands(panorama: terrell.Panorama, reference: terrell.Panorama) -> dict[str, float]:
    a = _small(panorama.image, (1024, 512))
    b = _small(reference.image, (1024, 512))
    difference = np.abs(a - b).mean(axis=2)
    return {"top": difference[:85].mean(), "middle": difference[85:427].mean(), "bottom": difference[427:].mean()}


def test_cube_directory_loads_as_the_same_equirect_panorama(summit, cube_dir):
    from_cube = terrell.load_panorama(cube_dir)
    assert (from_cube.width, from_cube.height) == (4 * 1584, 2 * 1584)
    for band, error in _bands(from_cube, summit).items():
        assert error <= BAND_MEAN_LINEAR[band], band


def test_swapped_up_and_down_faces_are_detected(summit, faces_srgb8):
    order = [0, 1, 2, 3, 5, 4]  # up and down exchanged
    wrong = panorama_from_cube_faces([_decode(faces_srgb8[k]) for k in order], order="pannellum", height=512)
    errors = _bands(wrong, summit)
    assert errors["top"] > 5 * BAND_MEAN_LINEAR["top"] and errors["bottom"] > 2 * BAND_MEAN_LINEAR["bottom"]


def test_faces_of_unequal_size_are_rejected(faces_srgb8):
    faces = [_decode(f) for f in faces_srgb8]
    faces[3] = faces[3][:100, :100]
    with pytest.raises(ValueError, match="same size"):
        panorama_from_cube_faces(faces, order="pannellum")


def _decode(srgb8):
    from terrell.colour.transfer import srgb_decode_lut

    return srgb_decode_lut(8)[srgb8]
