"""Shared by the sampler tests: the compiled samplers run over many points, and a float64 bilinear
reference with the panorama's wrap addressing (independent of terrell.sampling.kernels)."""

from __future__ import annotations

import numba
import numpy as np

from terrell.sampling.kernels import sample_bilinear, sample_image_bilinear, sample_image_trilinear, sample_trilinear
from terrell.sampling.mipmap import MipPyramid

__all__ = ["lookups", "run_samplers", "bilinear_reference", "wrapped_texel"]


@numba.njit(cache=True)
def lookups(texture, image, mode, points, out):
    """Run one sampler at every (u, v, lod) row of ``points``: mode 0 panorama bilinear, 1 panorama
    trilinear, 2 image bilinear, 3 image trilinear."""
    for n in range(points.shape[0]):
        u, v, lod = points[n, 0], points[n, 1], points[n, 2]
        if mode == 0:
            r, g, b = sample_bilinear(texture, u, v)
        elif mode == 1:
            r, g, b = sample_trilinear(texture, u, v, lod)
        elif mode == 2:
            r, g, b = sample_image_bilinear(texture, image, u, v)
        else:
            r, g, b = sample_image_trilinear(texture, image, u, v, lod)
        out[n, 0] = r
        out[n, 1] = g
        out[n, 2] = b


def run_samplers(pyramid: MipPyramid, mode: int, points: np.ndarray, image: int = 0) -> np.ndarray:
    out = np.empty((len(points), 3))
    lookups(pyramid.texture, image, mode, np.ascontiguousarray(points, dtype=np.float64), out)
    return out


def bilinear_reference(level: np.ndarray, u: float, v: float, texel) -> np.ndarray:
    """Bilinear at (u, v) (centres at +0.5), each texel fetched by ``texel(level, i, j)``."""
    x, y = u - 0.5, v - 0.5
    i, j = int(np.floor(x)), int(np.floor(y))
    fx, fy = x - i, y - j
    top = (1 - fx) * texel(level, i, j) + fx * texel(level, i + 1, j)
    bottom = (1 - fx) * texel(level, i, j + 1) + fx * texel(level, i + 1, j + 1)
    return (1 - fy) * top + fy * bottom


def wrapped_texel(level: np.ndarray, i: int, j: int) -> np.ndarray:
    height, width = level.shape[:2]
    if j < 0:  # over the north pole: half a turn round
        j, i = -1 - j, i + width // 2
    elif j >= height:
        j, i = 2 * height - 1 - j, i + width // 2
    return level[j, i % width].astype(np.float64)
