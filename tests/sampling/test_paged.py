"""Paged panoramas (terrell.sampling.paged): renders through the page table are the in-memory renders bit
for bit, a view reads the pages its geometry needs and no others, and the page budget holds."""

from __future__ import annotations

import math

import numpy as np
import pytest

import terrell
from terrell.errors import InputError
from terrell.io.tiled import array_source, write_pyramid_tiff
from terrell.sampling.paged import PagedPyramid
from terrell.sources import BoxFilter, bundled_panorama_path, panorama_from_file, panorama_from_tiled

#: Views that take every path of the paged lookups: the seam and both poles (pages cut there and
#: texels addressed round them), magnified and minified footprints (level 0 alone, mip pairs,
#: anisotropic taps), the magnification filters, the spectral colour stage and other projections.
VIEWS = [
    dict(beta=0.0),
    dict(beta=0.99, look_deg=(180.0, 0.0, 0.0)),
    dict(beta=0.99, heading_deg=(0.0, 0.0), look_deg=(180.0, 0.0, 0.0), sampling="lanczos"),
    dict(beta=0.9, look_deg=(30.0, 60.0, 0.0), effects="full"),
    dict(beta=0.5, look_deg=(180.0, -85.0, 0.0), fov_deg=30.0, sampling="lanczos"),
    dict(beta=0.7, look_deg=(90.0, 88.0, 0.0), sampling="bicubic"),
    dict(beta=0.9, sampling="trilinear", fov_deg=120.0),
    dict(beta=0.3, sampling="bilinear", look_deg=(-179.0, 5.0, 0.0)),
    dict(beta=0.999, fov_deg=150.0, projection="fisheye"),
    dict(beta=0.6, projection="equirect", size=(128, 64)),
]


@pytest.fixture(scope="module")
def summit_tiles(tmp_path_factory):
    """The bundled photo as ``terrell tile`` writes it (tiles of 256, terrell's levels)."""
    path = tmp_path_factory.mktemp("paged") / "summit.tif"
    whole = panorama_from_file(bundled_panorama_path())
    image = np.ascontiguousarray(whole.pyramid.level(0))
    write_pyramid_tiff(path, array_source(path, image, "srgb"), BoxFilter(np.uint8, image.shape[0]), tile=256)
    return path, whole


@pytest.mark.parametrize("view", VIEWS, ids=lambda view: ",".join(f"{k}={v}" for k, v in view.items()))
def test_a_paged_render_is_the_in_memory_render(summit_tiles, view):
    path, whole = summit_tiles
    paged = panorama_from_tiled(path, paged=True)
    assert paged.paged and isinstance(paged.pyramid, PagedPyramid)
    size = view.pop("size", (96, 54))
    assert np.array_equal(terrell.render(paged, size=size, **view), terrell.render(whole, size=size, **view))
    assert not paged.pyramid.missed  # the marking pass found every page the render read


def test_an_unstored_level_1_is_read_through_level_0s_pages(tmp_path, monkeypatch):
    # An 8-bit panorama taller than 4728 rows leaves its level 1 unstored (terrell.sampling.mipmap);
    # the threshold is lowered here so that a small one does, in the pyramid and in the levels alike.
    monkeypatch.setattr("terrell.sampling.mipmap.VIRTUAL_LEVEL_BYTES", 1 << 10)
    monkeypatch.setattr("terrell.sources.VIRTUAL_LEVEL_BYTES", 1 << 10)
    rng = np.random.default_rng(5)
    image = rng.integers(0, 256, size=(256, 512, 3), dtype=np.uint8)
    path = tmp_path / "noise.tif"
    write_pyramid_tiff(path, array_source(path, image, "srgb"), BoxFilter(np.uint8, 256), tile=256)
    whole = terrell.Panorama(image)
    paged = panorama_from_tiled(path, paged=True)
    assert whole.pyramid.virtual_levels == (1,) and paged.pyramid.virtual_levels == (1,)
    # Minified views: the footprints fall between levels 0, 1 and 2, so level 1's means are read.
    for view in (
        dict(fov_deg=150.0, size=(64, 36)),
        dict(beta=0.9, fov_deg=120.0, size=(48, 27), sampling="trilinear"),
    ):
        assert np.array_equal(terrell.render(paged, **view), terrell.render(whole, **view))


def test_a_view_reads_the_pages_its_aberration_needs_and_no_others(summit_tiles):
    """Looking back (moving ahead) at β = 0.99 a 90° view sees the panorama magnified ~14×: closed form, the light of
    its corner (θ' from the axis) left the panorama at θ with tan(θ/2) = tan(θ'/2)·√((1−β)/(1+β))
    (docs/design.md §3), 3.7°, all of it inside the four level-0 pages around straight behind (the
    seam at the equator: 256-texel pages of a 4096-wide panorama are 22.5° each)."""
    path, _ = summit_tiles
    paged = panorama_from_tiled(path, paged=True)
    beta, width, height = 0.99, 160, 90
    corner = math.atan(math.hypot(1.0, height / width))  # half the diagonal of a 90° view
    reach = 2.0 * math.atan(math.tan(corner / 2.0) * math.sqrt((1.0 - beta) / (1.0 + beta)))
    assert math.degrees(reach) < 3.7  # well inside a page of 22.5°
    terrell.render(paged, beta=beta, heading_deg=(0.0, 0.0), look_deg=(180.0, 0.0, 0.0), size=(width, height))
    pyramid = paged.pyramid
    resident = {pyramid._locate(page) for page in np.flatnonzero(pyramid.page_table >= 0).tolist()}
    columns = int(pyramid.page_columns[0])
    assert resident == {(0, 0, 3), (0, 0, 4), (0, columns - 1, 3), (0, columns - 1, 4)}
    assert pyramid.pages_decoded == 4


def test_the_page_budget_evicts_groups_and_refuses(summit_tiles, monkeypatch):
    path, whole = summit_tiles
    page = 256 * 256 * 3 * 2  # a 16-bit mip page, the larger kind
    everything = panorama_from_tiled(path, paged=True)  # under the default budget
    monkeypatch.setenv("TERRELL_PAGE_BUDGET", str(12 * page))
    paged = panorama_from_tiled(path, paged=True)
    views = [dict(beta=0.99, look_deg=(yaw, 0.0, 0.0), fov_deg=40.0) for yaw in (180.0, 90.0, 0.0, -90.0, 180.0)]
    for view in views:
        assert np.array_equal(
            terrell.render(paged, size=(64, 36), **view), terrell.render(whole, size=(64, 36), **view)
        )
        assert paged.pyramid.nbytes <= 12 * page
    assert paged.pyramid.pages_decoded > paged.pyramid.resident_pages  # pages were dropped and read again
    # A whole-sphere view reads more pages than the budget holds: it is rendered a group of rows of
    # tiles at a time, each group's pages within the budget, and is still the in-memory render.
    sphere = dict(projection="equirect", size=(256, 128), beta=0.5)
    terrell.render(everything, **sphere)
    needed = everything.pyramid.nbytes
    assert needed > 12 * page  # with the default budget it holds them all at once
    grouped = panorama_from_tiled(path, paged=True)
    assert np.array_equal(terrell.render(grouped, **sphere), terrell.render(whole, **sphere))
    assert grouped.pyramid.nbytes <= 12 * page
    monkeypatch.setenv("TERRELL_PAGE_BUDGET", str(page))
    tight = panorama_from_tiled(path, paged=True)
    with pytest.raises(InputError, match=r"more than the page budget of 0.4 MiB \(TERRELL_PAGE_BUDGET"):
        terrell.render(tight, size=(64, 36), fov_deg=120.0)
