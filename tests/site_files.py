"""Reading a viewer site's data files in the tests, independently of terrell.viewer.site: the stored
encodings undone with gzip and numpy, and a model's table over ln D put together from its files as the
page does (static/site.js), in the CPU's own layout so that it compares with ColourShift's tables."""

from __future__ import annotations

import gzip
import math
from collections.abc import Callable

import numpy as np

__all__ = ["decoded_file", "assembled_log_table", "log_grid_nodes"]


def decoded_file(data: bytes, entry: dict) -> bytes:
    """A data file's bytes as the page reads them: ``raw`` as stored; ``shuffle-gzip`` inflated, then
    byte k of element i put back at i·n + k (n = the entry's ``element_bytes``)."""
    if entry["encoding"] == "raw":
        return data
    assert entry["encoding"] == "shuffle-gzip", entry
    planes = np.frombuffer(gzip.decompress(data), dtype=np.uint8)
    n = entry["element_bytes"]
    return planes.reshape(n, -1).T.copy().tobytes()


def log_grid_nodes(lo: float, hi: float, table: dict) -> tuple[int, int]:
    """Nodes [first, last] of a table's global ln D grid that cover [lo, hi] (at least two)."""
    step, start, end = table["step"], table["first"], table["last"]
    first = max(start, min(end - 1, math.floor(math.log(lo) / step)))
    last = min(end, max(first + 1, math.ceil(math.log(hi) / step)))
    return first, last


def assembled_log_table(get: Callable[[str], bytes], model: dict, lo: float, hi: float) -> tuple[np.ndarray, int]:
    """A model's table over ln D for Doppler factors [lo, hi] from its files (``get(url)`` gives a
    file's stored bytes), and the first node's index: (n, 3, 3) matrices, or the chroma table in the
    CPU's layout (3, R, R, n, 3) — the files hold it node-major."""
    table = model["log_table"]
    first, last = log_grid_nodes(lo, hi, table)
    nodes = []
    for chunk in table["chunks"]:
        if chunk["first"] + chunk["count"] <= first or chunk["first"] > last:
            continue
        values = np.frombuffer(decoded_file(get(chunk["url"]), chunk), dtype="<f4").reshape(
            chunk["count"], *table["node_shape"]
        )
        for k in range(chunk["count"]):
            if first <= chunk["first"] + k <= last:
                nodes.append(values[k])
    stacked = np.stack(nodes)
    assert len(stacked) == last - first + 1
    return (np.moveaxis(stacked, 0, 3) if stacked.ndim == 5 else stacked), first
