"""The panorama: the plenoptic function at one event, as a filtered equirectangular texture.

A :class:`Panorama` holds linear Rec.709 radiance (float32) in an equirectangular mip pyramid
(:mod:`terrell.sampling.mipmap`), made once and sampled by every render. It can be made from an
array, an image file (JPEG/PNG/TIFF are sRGB-decoded, EXR and .hdr are linear), six cube faces or a
camera rig (stitched, :mod:`terrell.stitch`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Literal, Sequence

import numpy as np
from numpy.typing import NDArray

from terrell.colour.transfer import srgb_decode_lut
from terrell.errors import InputError
from terrell.projections.cubemap import CUBE_FACE_ORDER, CubeFaceOrder, cube_faces_to_equirect, reorder_cube_faces
from terrell.sampling.mipmap import MipPyramid

if TYPE_CHECKING:
    from terrell.stitch.rig import Rig

__all__ = ["Panorama", "ArrayEncoding"]

ArrayEncoding = Literal["auto", "linear", "srgb"]

#: File stems of cube faces in a directory, for each supported order.
_CUBE_FACE_STEMS: dict[str, tuple[str, ...]] = {
    "pannellum": tuple(f"face{k}" for k in range(6)),
    "gl": CUBE_FACE_ORDER,
}


class Panorama:
    """An equirectangular panorama in linear light, ready to be sampled.

    Parameters
    ----------
    image : ndarray, shape (H, 2H, 3)
        The panorama. Float arrays are linear radiance (any non-negative scale, HDR allowed);
        uint8/uint16 arrays are sRGB-encoded and are decoded (unless ``encoding="linear"``).
    encoding : {"auto", "linear", "srgb"}
        How to read the values: ``"auto"`` = float → linear, integer → sRGB.
    """

    def __init__(self, image: NDArray, *, encoding: ArrayEncoding = "auto") -> None:
        arr = np.asarray(image)
        if arr.ndim != 3 or arr.shape[2] != 3:
            raise ValueError(f"a panorama must be an (H, W, 3) RGB array, got shape {arr.shape}")
        if arr.shape[1] != 2 * arr.shape[0]:
            raise InputError(
                f"an equirectangular panorama must be 2:1 (width = 2 × height), got {arr.shape[1]}x{arr.shape[0]}"
            )
        if encoding not in ("auto", "linear", "srgb"):
            raise ValueError(f"encoding must be 'auto', 'linear' or 'srgb', got {encoding!r}")
        pyramid = MipPyramid.allocate(arr.shape[0], arr.shape[1], 3)
        level0 = pyramid.level(0)
        is_integer = np.issubdtype(arr.dtype, np.integer)
        srgb_decoded = encoding == "srgb" or (encoding == "auto" and is_integer)
        if srgb_decoded:
            if arr.dtype == np.uint8:
                _decode_rows(srgb_decode_lut(8), arr, level0)
            elif arr.dtype == np.uint16:
                _decode_rows(srgb_decode_lut(16), arr, level0)
            else:
                raise TypeError(f"sRGB-encoded panoramas must be uint8 or uint16, got {arr.dtype}")
        elif np.issubdtype(arr.dtype, np.floating) or is_integer:
            level0[...] = arr
        else:
            raise TypeError(f"a panorama must be a numeric array, got dtype {arr.dtype}")
        if not srgb_decoded:
            _check_radiance(level0)
        pyramid.build()
        self.pyramid = pyramid

    @property
    def height(self) -> int:
        """Height in pixels."""
        return int(self.pyramid.heights[0])

    @property
    def width(self) -> int:
        """Width in pixels (2 × height)."""
        return int(self.pyramid.widths[0])

    @property
    def image(self) -> NDArray[np.float32]:
        """The full-resolution linear image (a view; do not modify)."""
        return self.pyramid.level(0)

    @classmethod
    def from_file(cls, path: str | os.PathLike[str]) -> "Panorama":
        """Read an equirect panorama file, a directory of six cube faces (see :meth:`from_cube_faces`)
        or a camera rig file.

        A directory must hold ``face0…face5`` (front, right, back, left, up, down: the Pannellum
        order of ``shared/data/cube/summit``) or ``posx, negx, posy, negy, posz, negz`` images.
        A ``.toml`` file is a rig (:mod:`terrell.stitch.rig`), stitched with its ``[stitch]``
        settings (:func:`terrell.stitch.stitch_equirect`; a video rig gives its frame 0).
        """
        from terrell.io.images import read_image

        p = Path(path)
        if p.suffix.lower() == ".toml" and not p.is_dir():
            return cls.from_rig(p)
        if p.is_dir():
            order, files = _find_cube_faces(p)
            return cls.from_cube_faces([read_image(f) for f in files], order=order)
        image = read_image(p)
        if image.shape[1] != 2 * image.shape[0]:
            raise InputError(
                f"'{p}' is {image.shape[1]}x{image.shape[0]}: an equirectangular panorama must be 2:1 (width = 2 × height)"
            )
        return cls(image, encoding="linear")

    @classmethod
    def from_rig(cls, rig: "Rig | str | os.PathLike[str]", *, frame: int = 0) -> "Panorama":
        """Stitch a rotation-only camera rig (a :class:`terrell.stitch.Rig` or its TOML file) with its
        ``[stitch]`` settings; ``frame`` picks the instant of a video rig. Uncovered directions hold the
        rig's background colour."""
        from terrell.stitch.blend import read_rig_images, stitch_equirect
        from terrell.stitch.rig import Rig, load_rig

        loaded = rig if isinstance(rig, Rig) else load_rig(rig)
        panorama, _coverage = stitch_equirect(loaded, images=read_rig_images(loaded, frame))
        return cls(panorama, encoding="linear")

    @classmethod
    def from_cube_faces(cls, faces: Sequence[NDArray], *, order: CubeFaceOrder = "gl", height: int | None = None) -> "Panorama":
        """Make a panorama from six linear cube faces given in ``order`` (see :mod:`terrell.projections.cubemap`)."""
        faces_gl = reorder_cube_faces(faces, order)
        try:
            equirect = cube_faces_to_equirect(faces_gl, height=height)
        except ValueError as exc:
            raise InputError(str(exc)) from exc
        return cls(equirect, encoding="linear")


def _find_cube_faces(directory: Path) -> tuple[CubeFaceOrder, list[Path]]:
    entries = {f.stem.lower(): f for f in sorted(directory.iterdir()) if f.is_file()}
    for order, stems in _CUBE_FACE_STEMS.items():
        if all(stem in entries for stem in stems):
            return order, [entries[stem] for stem in stems]  # type: ignore[return-value]
    names = ", ".join(_CUBE_FACE_STEMS["pannellum"]) + " or " + ", ".join(_CUBE_FACE_STEMS["gl"])
    raise InputError(f"'{directory}' is a directory but does not hold six cube faces named {names}")




#: Rows decoded or checked per step: bounds the temporaries (np.take widens indices to int64, and the
#: checks make boolean arrays) to a few MiB instead of several times the panorama.
_ROWS_PER_STEP = 64


def _decode_rows(lut: NDArray[np.float32], codes: NDArray, out: NDArray[np.float32]) -> None:
    """out = lut[codes], a block of rows at a time."""
    for start in range(0, codes.shape[0], _ROWS_PER_STEP):
        rows = slice(start, start + _ROWS_PER_STEP)
        np.take(lut, codes[rows], out=out[rows])


def _check_radiance(image: NDArray[np.float32]) -> None:
    """Linear input must be finite; negative values are clipped to 0 in place.

    Real HDR captures hold slightly negative texels (sensor noise after black subtraction, colours
    outside the file's gamut after conversion: the Poly Haven courtyard has 1818, down to −0.003);
    no light is negative, and the spectral models need non-negative colours.
    """
    for start in range(0, image.shape[0], _ROWS_PER_STEP):
        block = image[start : start + _ROWS_PER_STEP]
        if not np.all(np.isfinite(block)):
            raise InputError("the panorama contains NaN or infinite values")
        np.maximum(block, 0.0, out=block)
