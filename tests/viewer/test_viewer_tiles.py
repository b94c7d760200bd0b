"""A tiled panorama in the page (static/tiles.js): the level each region of the screen needs, from the
aberration's local scale, against its closed form; the tiles the page asks for; the base drawn before
they arrive; and the picture once they have, against the CPU render of the whole source in memory.

The source is the bundled summit (4096×2048) as ``terrell tile`` writes it with tiles of 256: levels 0
(16×8 tiles) and 1 (8×4) stream, level 2 (1024×512) is the base. The view looks sideways at β = 0.9
(yaw 60° from the motion): D runs from about 0.7 at its left edge to 3.6 at its right, so a 256×144,
90° canvas needs the base on the left, level 1 in the middle and level 0 on the right.

Measured on SwiftShader: the base before the tiles against the CPU's render of level 2, MAE 0.17;
streamed (4 tiles of level 0, 4 of level 1) against the CPU's of the whole source, 0.09, and 0.015 in
the cells that need level 0, where the base alone is 4.1 away.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from playwright.sync_api import Error as PlaywrightError
from viewer_actions import ViewerPage, poll, running_server
from viewer_states import DEFAULT_STATE, GEOMETRY_MAE_BOUND, SIZE, cpu_render, mae

import terrell
from terrell.io.tiled import open_tiled
from terrell.plan.density import pixel_rays, required_along, view_geometry
from terrell.projections.equirect import direction_to_equirect
from terrell.render.renderer import View
from terrell.sources import panorama_from_tiled, tile_panorama
from terrell.viewer.payloads import TILE_CELL_SAMPLES, TILE_CELLS

#: The view: sideways at β = 0.9.
STATE = {**DEFAULT_STATE, "beta": 0.9, "look": [60, 0, 0], "heading": [0, 0]}
QUERY = "beta=0.9&look=60,0,0&heading=0,0"
#: Cells whose required density is this close (in octaves) to a level's are left out of the exact
#: comparison: the page's float64 and numpy's may fall either side there.
LEVEL_MARGIN = 1e-9
#: How much closer to the CPU's render the streamed picture is than the base, where level 0 is needed.
SHARPENED = 2.0


@pytest.fixture(scope="module")
def summit_tiles(tmp_path_factory):
    """The bundled summit as a pyramidal tiled TIFF (tiles of 256), opened."""
    path = tmp_path_factory.mktemp("tiles") / "summit.tif"
    tile_panorama(terrell.bundled_panorama_path(), path, tile=256)
    source = open_tiled(path)
    yield source
    source.close()


@pytest.fixture(scope="module")
def tiled_server(summit_tiles):
    """A server of the summit streamed out of core: the loader's paged panorama of the tiled TIFF (what
    it makes of a source too large for the texture budget), its tiled source as ``panorama.tiled``."""
    panorama = panorama_from_tiled(summit_tiles.path, paged=True)
    assert panorama.paged and panorama.tiled is not None
    with running_server(panorama, name="summit-tiled") as server:
        yield server


def required_levels(state: dict, size: tuple[int, int], tiles: dict, base_width: int, width0: int, height0: int):
    """The closed form of the page's plan (docs/design.md §10, terrell.plan.density): per screen cell
    the coarsest level whose W/2π texels per radian are at least the most D·ρ′ over the cell's points,
    each cell's distance (octaves) from a level boundary, and the tiles under the points of each cell
    at its level and the next coarser (tile → the cells that want it)."""
    view = View(
        beta=state["beta"], heading_deg=tuple(state["heading"]), look_deg=tuple(state["look"]), fov_deg=state["fov"]
    )
    geometry = view_geometry(
        view.motion, tuple(math.radians(a) for a in view.look_deg), size=size, fov=math.radians(view.fov_deg)
    )
    columns, rows = TILE_CELLS
    t = np.arange(TILE_CELL_SAMPLES) / (TILE_CELL_SAMPLES - 1)
    densities = [level["width"] / (2 * math.pi) for level in tiles["levels"]] + [base_width / (2 * math.pi)]
    base = len(tiles["levels"])
    levels = np.empty((rows, columns), dtype=int)
    margin = np.empty((rows, columns))
    wanted: dict[tuple[int, int, int], set] = {}
    for cy in range(rows):
        for cx in range(columns):
            rays, _ = pixel_rays(geometry, (cx + t[None, :]) * size[0] / columns, (cy + t[:, None]) * size[1] / rows)
            density, directions = required_along(geometry, rays)
            need = float(density.max())
            level = 0
            while level < base and densities[level + 1] >= need:
                level += 1
            levels[cy, cx] = level
            margin[cy, cx] = min(abs(math.log2(d / need)) for d in densities)
            u, v = direction_to_equirect(directions.reshape(-1, 3), width0, height0)
            for k in (level, level + 1):
                if k >= base:
                    continue
                info = tiles["levels"][k]
                tx = np.clip(np.floor(u * info["width"] / width0 / info["tile_width"]), 0, info["columns"] - 1).astype(
                    int
                )
                ty = np.clip(np.floor(v * info["height"] / height0 / info["tile_height"]), 0, info["rows"] - 1).astype(
                    int
                )
                for x, y in zip(tx.tolist(), ty.tolist(), strict=True):
                    wanted.setdefault((k, x, y), set()).add((cy, cx))
    return levels, margin, wanted


def test_tiles_stream_where_the_aberration_needs_them(browser, tiled_server, summit_tiles):
    page = ViewerPage(browser, tiled_server.url)
    held, holding = [], [True]

    def hold(route):
        if holding[0]:
            held.append(route)
        else:
            route.continue_()

    # Tiles wait until the test lets them through: first the base alone is drawn.
    page.page.route("**/data/panorama/tiles/**", hold)
    try:
        page.open(QUERY)
        page.page.evaluate(f"terrell.setCanvasSize({SIZE[0]}, {SIZE[1]})")
        page.page.evaluate("terrell.resetTiles()")  # the window-sized first frames' tiles forgotten
        page.render()
        fallback = page.pixels()
        report = page.page.evaluate("terrell.tiles()")
        site = page.page.evaluate("terrell.info().site.panorama")
        tiles = site["tiles"]
        assert [(level["width"], level["columns"], level["rows"]) for level in tiles["levels"]] == [
            (4096, 16, 8),
            (2048, 8, 4),
        ]

        # The level each cell needs: the closed form's, but where a cell sits on a boundary.
        levels, margin, wanted = required_levels(STATE, SIZE, tiles, site["levels"][0]["width"], 4096, 2048)
        columns, rows = TILE_CELLS
        page_levels = np.array(report["plan"]["levels"]).reshape(rows, columns)
        sure = margin > LEVEL_MARGIN
        assert sure.mean() > 0.9 and np.array_equal(page_levels[sure], levels[sure])
        assert set(np.unique(levels)) == {0, 1, 2}, levels  # the view needs level 0, level 1 and the base

        # Before any tile arrives the picture is the base (level 2 rendered by the CPU), not black.
        base = terrell.Panorama(summit_tiles.read_level(2))
        assert mae(fallback, cpu_render(base, STATE)) <= GEOMETRY_MAE_BOUND
        assert fallback.mean() > 40 and (fallback.max(axis=2) == 0).mean() < 0.01

        # Let the tiles through, and draw until every wanted tile is in the atlas.
        holding[0] = False
        for route in held:
            try:
                route.continue_()
            except PlaywrightError:
                pass  # a fetch the reset abandoned

        def streamed(report):
            resident = {tuple(t) for t in report["resident"]}
            return not report["inFlight"] and all(tuple(t[:3]) in resident for t in report["plan"]["wanted"])

        report = poll(page.page, "terrell.renderNow().then(() => terrell.tiles())", streamed, timeout_ms=30_000)
        requested = [tuple(t) for t in report["requested"]]
        # Each tile asked for once, and exactly those the closed form wants: level-0 tiles only under
        # the cells that need level 0.
        assert len(requested) == len(set(requested)) and set(requested) == set(wanted)
        assert all(all(levels[cell] == 0 for cell in wanted[t]) for t in requested if t[0] == 0)
        assert 0 < sum(1 for t in requested if t[0] == 0) < 16 * 8

        # Streamed: the CPU's render of the whole source held in memory.
        page.render()
        final = page.pixels()
        cpu = cpu_render(terrell.Panorama(summit_tiles.read_level(0)), STATE)
        assert mae(final, cpu) <= GEOMETRY_MAE_BOUND, mae(final, cpu)
        # Sharper than the base where level 0 is needed.
        cells = np.kron(levels == 0, np.ones((SIZE[1] // rows, SIZE[0] // columns), dtype=bool))
        assert mae(final[cells], cpu[cells]) * SHARPENED < mae(fallback[cells], cpu[cells])
        assert not page.errors, page.errors
    finally:
        page.close()
