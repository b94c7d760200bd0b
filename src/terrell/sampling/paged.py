"""Paged panoramas: a mip pyramid too large to hold, sampled a page at a time (virtual texturing).

A :class:`PagedPyramid` is the texture of a gigapixel panorama whose levels stay where they are (a
tiled source, :mod:`terrell.io.tiled`) and are read a page at a time: square pages of
:attr:`~PagedPyramid.page_side` texels (a power of two: the source's tile side, so a page is one tile)
are decoded into slots of an *atlas* (one flat buffer per texel dtype, the compiled samplers' buffers)
and found through a *page table* (level, page column, page row → the slot's first index, −1 where
the page is not resident). The compiled lookups (:mod:`terrell.sampling.kernels`, addressing code
:data:`~terrell.sampling.mipmap.PAGED_ADDRESSING_CODE`) read the same texels with the same weights
in the same order as in a whole level, so a paged render is the in-memory render bit for bit, as long
as the levels are the in-memory pyramid's (terrell's own levels, :func:`terrell.io.tiled.with_levels`,
as ``terrell tile`` writes them; an 8-bit panorama's level 1 is then left unstored, the 2×2 means of
level 0 read through its pages, as :class:`~terrell.sampling.mipmap.MipPyramid` does).

Which pages a view reads depends on its geometry alone (where each sample falls and its footprint),
never on the texels' values. So the renderer first runs its loop over a *marking* texture whose page
table is empty (:meth:`PagedPyramid.marking_texture`): every lookup marks the page it would read and
reads zeros; then :meth:`PagedPyramid.page_in` decodes the pages marked (least recently used pages
out first, within the byte budget) and the loop runs for real. It marks a row of the view's tiles at
a time, and renders the rows in groups whose pages fit the budget (one group unless a view reads
more). A lookup of a page that is still not resident marks it too (:attr:`PagedPyramid.missed`), and
the renderer pages it in and runs again.

The pyramid's pages come from a :class:`PageSource` (the loader adapts a tiled source to it): a
datatype knows nothing of files.

References
----------
- J. M. P. van Waveren, "Software Virtual Textures" (id Software, 2012) and S. Lefebvre, J. Darbon and
  F. Neyret, "Unified texture management for arbitrary meshes" (INRIA RR-5210, 2004): page tables,
  feedback passes and least-recently-used atlases.
"""

from __future__ import annotations

import concurrent.futures
import mmap
import threading
from collections import OrderedDict
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from terrell.sampling.mipmap import (
    PAGED_ADDRESSING_CODE,
    READ_CODES,
    VIRTUAL_READ_CODE,
    _virtual_levels,
    decode_tables,
    texture_tuple,
)

__all__ = ["PageSource", "PagedPyramid", "PageBudgetError"]

#: The advice that gives a slot's memory back (Linux, macOS and the BSDs have it; elsewhere slots keep it).
_DONT_NEED = getattr(mmap, "MADV_DONTNEED", None)

#: Threads that decode pages at once (zlib, JPEG and tifffile's decoders release the GIL).
_DECODE_THREADS = 4

#: Texel dtypes of the atlases, by the texel format of the source's level 0.
_FORMATS = {
    (np.dtype(np.uint8), "srgb"): "srgb8",
    (np.dtype(np.uint16), "srgb"): "srgb16",
    (np.dtype(np.float32), "linear"): "float32",
}


class PageBudgetError(ValueError):
    """A view reads more pages than the page budget holds (the message says how many, and the budget)."""


class PageSource(Protocol):
    """What a :class:`PagedPyramid` reads its pages from.

    Attributes
    ----------
    levels : list of (width, height)
        Every level, finest first, each a 2:1 equirect image (level k + 1 about half of level k).
    dtypes : list of numpy dtypes
        Each level's texels: uint8 or uint16 sRGB codes, or float32 linear values.
    encoding : {"srgb", "linear"}
    page_side : int
        The pages' side in texels, a power of two (pages are cut at each level's right and bottom edges).
    terrell_levels : bool
        Whether the levels past 0 are the in-memory pyramid's (made by its box filter), so that an
        8-bit panorama's level 1 is left unstored as in memory.
    """

    levels: list[tuple[int, int]]
    dtypes: list[np.dtype]
    encoding: str
    page_side: int
    terrell_levels: bool

    def read_page(self, level: int, column: int, row: int) -> NDArray:
        """Page (column, row) of ``level``: (h, w, 3) texels as stored, cut at the level's edges."""
        ...


class PagedPyramid:
    """The mip pyramid of an equirect panorama held in pages (module docstring).

    Parameters
    ----------
    source : PageSource
        Where the pages come from.
    budget_bytes : int
        Most bytes of decoded pages held at once (the loader's: :func:`terrell.io.budget.page_budget`);
        the atlases' memory is reserved, not used, until pages fill it.

    Attributes
    ----------
    widths, heights : ndarray, int64
        Each level's size, finest first (as :class:`~terrell.sampling.mipmap.MipPyramid` has them).
    texel_format : str
        ``srgb8``, ``srgb16`` or ``float32``, by the source's level 0.
    pages_decoded : int
        Pages decoded so far (each a miss of the atlas).
    """

    channels = 3
    addressing = "paged"

    def __init__(self, source: PageSource, *, budget_bytes: int) -> None:
        side = int(source.page_side)
        if side < 2 or side & (side - 1):
            raise ValueError(f"pages must have a power-of-two side ≥ 2, got {side}")
        key = (np.dtype(source.dtypes[0]), source.encoding)
        if key not in _FORMATS:
            raise ValueError(
                f"a paged panorama holds 8- or 16-bit sRGB codes or float32 linear values, got {key[0]} {key[1]}"
            )
        for width, height in source.levels:
            if width != 2 * height:
                raise ValueError(
                    f"an equirectangular panorama's levels must be 2:1 (width = 2 × height), got {width}x{height}"
                )
        self.source = source
        self.texel_format = _FORMATS[key]
        self.page_side = side
        self.shift = side.bit_length() - 1
        self.widths = np.array([w for w, _ in source.levels], dtype=np.int64)
        self.heights = np.array([h for _, h in source.levels], dtype=np.int64)
        self.scales = self.widths / float(self.widths[0])
        self.scales_v = self.heights / float(self.heights[0])
        self.virtual_levels = (
            _virtual_levels(int(self.heights[0]), 3, self.texel_format, None) if source.terrell_levels else ()
        )
        if self.virtual_levels and not (len(self.widths) > 2 and self.heights[0] == 2 * self.heights[1]):
            self.virtual_levels = ()
        dtypes = [np.dtype(d) for d in source.dtypes]
        self._dtypes = dtypes
        self._reads = np.array(
            [VIRTUAL_READ_CODE if k in self.virtual_levels else READ_CODES[dtypes[k]] for k in range(self.levels)],
            dtype=np.int64,
        )
        # The page table: each level's pages row by row, the levels one after the other.
        self.page_columns = np.array([-(-w // side) for w in self.widths.tolist()], dtype=np.int64)
        page_rows = np.array([-(-h // side) for h in self.heights.tolist()], dtype=np.int64)
        counts = self.page_columns * page_rows
        self.page_first = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        self._page_rows = page_rows
        self.page_table = np.full(int(counts.sum()), -1, dtype=np.int64)
        self._empty_table = np.full(int(counts.sum()), -1, dtype=np.int64)
        self.misses = np.zeros(int(counts.sum()), dtype=np.uint8)
        # One atlas per dtype the levels use, each as large as the budget: anonymous memory, reserved
        # and not used until pages fill it, and given back when a page leaves (the pages held, not the
        # atlases' sizes, are what the process holds). Slot 0 stays zeros: what a lookup of a page
        # not resident reads.
        self.budget_bytes = int(budget_bytes)
        self._atlases: dict[np.dtype, NDArray] = {}
        self._maps: dict[np.dtype, mmap.mmap] = {}
        self._free: dict[np.dtype, list[int]] = {}
        for dtype in sorted(set(dtypes[k] for k in range(self.levels) if k not in self.virtual_levels), key=str):
            slot = side * side * 3
            slots = max(2, self.budget_bytes // (slot * dtype.itemsize) + 1)
            self._maps[dtype] = mmap.mmap(-1, slots * slot * dtype.itemsize)
            self._atlases[dtype] = np.frombuffer(self._maps[dtype], dtype=dtype)
            self._free[dtype] = list(range(slots - 1, 0, -1))
        self._resident: OrderedDict[int, tuple[np.dtype, int]] = OrderedDict()
        self._held_bytes = 0
        self.pages_decoded = 0
        self.decode8, self.decode16 = decode_tables(self.texel_format)
        #: Held by a render from its marking pass to its last: pages change only between renders.
        self.lock = threading.RLock()

    # --- what the samplers read ---------------------------------------------------------------------

    @property
    def levels(self) -> int:
        """Number of levels."""
        return len(self.widths)

    @property
    def texture(self) -> tuple:
        """The compiled samplers' view (:func:`~terrell.sampling.mipmap.texture_tuple`), through the
        page table as it is now."""
        return self._texture(self.page_table)

    @property
    def marking_texture(self) -> tuple:
        """The same view with no page resident: a loop over it marks in :attr:`misses` every page it
        would read (and reads zeros)."""
        return self._texture(self._empty_table)

    @property
    def missed(self) -> bool:
        """Whether a lookup has marked a page since :meth:`clear_misses`."""
        return bool(self.misses.any())

    def clear_misses(self) -> None:
        self.misses[...] = 0

    @property
    def resident_pages(self) -> int:
        """Pages held now."""
        return len(self._resident)

    @property
    def nbytes(self) -> int:
        """Bytes of the pages held now."""
        return self._held_bytes

    def pages_bytes(self, pages) -> int:
        """Bytes the pages numbered ``pages`` take in the atlases."""
        return sum(self._page_bytes(int(page)) for page in pages)

    def page_in(self, pages=None) -> int:
        """Make the pages numbered ``pages`` (default: every page marked in :attr:`misses`) resident,
        decoding those that are not (least recently used pages not wanted are dropped first to stay
        within the budget); clears the marks. Returns the pages decoded.

        Raises
        ------
        PageBudgetError
            If the pages wanted take more than the budget.
        """
        wanted = (np.flatnonzero(self.misses) if pages is None else np.asarray(pages, dtype=np.int64)).tolist()
        self.clear_misses()
        needed_bytes = self.pages_bytes(wanted)
        if needed_bytes > self.budget_bytes:
            raise PageBudgetError(
                f"the view reads {len(wanted)} pages ({needed_bytes / 2**20:.1f} MiB), more than the page budget of "
                f"{self.budget_bytes / 2**20:.1f} MiB"
            )
        keep = set(wanted)
        missing = [page for page in wanted if page not in self._resident]
        for page in wanted:
            if page in self._resident:
                self._resident.move_to_end(page)
        # Room first: drop the least recently used pages this view does not read.
        slots = []
        for page in missing:
            dtype = self._page_dtype(page)
            while not self._free[dtype] or self._held_bytes + self._page_bytes(page) > self.budget_bytes:
                self._evict(keep, dtype)
            slot = self._free[dtype].pop()
            self._held_bytes += self._page_bytes(page)
            slots.append((page, dtype, slot))
        if not slots:
            return 0
        with concurrent.futures.ThreadPoolExecutor(max_workers=min(_DECODE_THREADS, len(slots))) as pool:
            decoded = pool.map(lambda item: self._read(item[0]), slots)
            for (page, dtype, slot), texels in zip(slots, decoded, strict=True):
                self._store(page, dtype, slot, texels)
        self.pages_decoded += len(slots)
        return len(slots)

    # --- private ------------------------------------------------------------------------------------

    def _texture(self, table: NDArray[np.int64]) -> tuple:
        buffers = {np.dtype(t): np.zeros(1, dtype=t) for t in (np.uint8, np.uint16, np.float32)}
        buffers.update(self._atlases)
        offsets = np.zeros(self.levels, dtype=np.int64)
        pages = (self.page_first, self.page_columns, table, self.misses, self.shift)
        return texture_tuple(
            self._reads, buffers, self.decode8, self.decode16, offsets, self.widths, self.heights, self.scales,
            np.zeros(1, dtype=np.int64), np.array([self.levels], dtype=np.int64), self.scales_v,
            PAGED_ADDRESSING_CODE, pages,
        )  # fmt: skip

    def _locate(self, page: int) -> tuple[int, int, int]:
        """(level, column, row) of a page's number."""
        level = int(np.searchsorted(self.page_first, page, side="right")) - 1
        local = page - int(self.page_first[level])
        columns = int(self.page_columns[level])
        return level, local % columns, local // columns

    def _page_dtype(self, page: int) -> np.dtype:
        return self._dtypes[self._locate(page)[0]]

    def _page_bytes(self, page: int) -> int:
        return self.page_side * self.page_side * 3 * self._page_dtype(page).itemsize

    def _evict(self, keep: set[int], dtype: np.dtype) -> None:
        """Drop the least recently used page not in ``keep`` (of ``dtype`` if a slot of it is wanted)."""
        need_slot = not self._free[dtype]
        for page in self._resident:
            held_dtype, _ = self._resident[page]
            if page not in keep and (not need_slot or held_dtype == dtype):
                held_dtype, slot = self._resident.pop(page)
                self.page_table[page] = -1
                self._release(held_dtype, slot)
                self._free[held_dtype].append(slot)
                self._held_bytes -= self._page_bytes(page)
                return
        raise PageBudgetError(
            f"the view reads more pages than the page budget of {self.budget_bytes / 2**20:.1f} MiB holds"
        )

    def _release(self, dtype: np.dtype, slot: int) -> None:
        """Give a slot's memory back to the system (it reads as zeros until a page fills it again)."""
        size = self.page_side * self.page_side * 3 * dtype.itemsize
        if _DONT_NEED is not None and size % mmap.PAGESIZE == 0:
            self._maps[dtype].madvise(_DONT_NEED, slot * size, size)

    def _read(self, page: int) -> NDArray:
        level, column, row = self._locate(page)
        texels = np.asarray(self.source.read_page(level, column, row))
        side = self.page_side
        width, height = int(self.widths[level]), int(self.heights[level])
        expected = (min(side, height - row * side), min(side, width - column * side), 3)
        if texels.shape != expected or texels.dtype != self._dtypes[level]:
            raise ValueError(
                f"page ({column}, {row}) of level {level} should be {expected} {self._dtypes[level]}, "
                f"got {texels.shape} {texels.dtype}"
            )
        return texels

    def _store(self, page: int, dtype: np.dtype, slot: int, texels: NDArray) -> None:
        side = self.page_side
        start = slot * side * side * 3
        view = self._atlases[dtype][start : start + side * side * 3].reshape(side, side, 3)
        view[: texels.shape[0], : texels.shape[1]] = texels
        self._resident[page] = (dtype, slot)
        self.page_table[page] = start
