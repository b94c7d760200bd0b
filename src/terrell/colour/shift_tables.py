"""The colour stage's tables: a spectral model's arrays for the compiled loops, over one global ln D grid.

:class:`ColourShift` is what a model (``spectrum=``) becomes in the render loop: its code
(:data:`terrell.options.COLOUR_CODES`, which :mod:`terrell.colour.shift_stage` dispatches on) and the
arrays its stage of :mod:`terrell.colour.kernels` reads. The dominant-wavelength model's tables do not
depend on D; the linear models' (a 3×3 matrix M(D), :mod:`terrell.colour.linear_models`) and the
sigmoid's (the colours of its node spectra over chromaticity, :mod:`terrell.colour.sigmoid`) are
tabulated over ln D, on one global grid (nodes k·step, :func:`log_table_layout`) of which a view takes
only the nodes its range of D needs (:func:`log_grid`), built once and cached. The web viewer's site is
made of the same tables (:func:`log_table`).

References
----------
- D. Weiskopf, U. Kobras, H. Ruder, IEEE Visualization 2000, §5.1 and §5.3.
- docs/design.md §4, "Fast path".
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple, cast

import numpy as np
from numpy.typing import NDArray

from terrell.colour import dominant_wavelength, linear_models
from terrell.colour.blackbody import planck_table
from terrell.colour.sigmoid import TABLE_RESOLUTION, node_shift_table
from terrell.constants import CMF_RANGE_NM
from terrell.options import COLOUR_CODES, DEFAULT_BAND_NM, check_band
from terrell.options import spectrum as spectrum_option

__all__ = [
    "DOPPLER_TABLE_RANGE",
    "MATRIX_LOG_STEP",
    "ColourShift",
    "LogTable",
    "log_table_layout",
    "log_table",
    "log_grid",
    "model_code",
]

#: Doppler factors the tables cover, [1/1024, 1024] (|β| up to 0.999998 along the axis). Beyond it the
#: visible window samples rest wavelengths below 0.8 nm or above 0.85 mm, where no model built from
#: visible colour says anything; the colour is frozen at the end value (the D⁻⁴ factor is not).
DOPPLER_TABLE_RANGE = (1.0 / 1024.0, 1024.0)

#: ln D step of the matrix tables: 1/4096 of ln 1024 (a 1 nm shift at 600 nm, the CMF table's step).
#: With 4× this step line spectra crossing a CMF kink were off by ΔE2000 ≈ 30 (measured).
MATRIX_LOG_STEP = math.log(1024.0) / 4096
#: ln D step of the sigmoid's (chromaticity, ln D) table (a 8 nm shift at 600 nm): its spectra are
#: smooth; twice this step gave ΔE2000 up to 0.8 against the exact path, this one 0.23 (measured), and
#: the table of a β = 0.9 view is 3·32·32·222 colours (15 MiB, built in ~0.9 s on 2 cores).
_CHROMA_LOG_STEP = math.log(1024.0) / 512
_LOG_LIMIT = math.log(DOPPLER_TABLE_RANGE[1])

#: The colour stage of each model with a stage of its own; the linear models are matrices.
_MODEL_STAGES = {"dominant-wavelength": "dominant-wavelength", "sigmoid": "chroma-table"}


class ColourShift:
    """The compiled loop's colour stage for one model and a range of Doppler factors.

    Parameters
    ----------
    spectrum : str or None
        One of :data:`~terrell.options.SPECTRA`, or None for no colour change (``geometry``/``searchlight``).
    band_nm : (float, float)
        Flat band of the dominant-wavelength model (nm).
    doppler_min, doppler_max : float
        The range of D the tables must cover (e.g. :attr:`terrell.physics.boost.Velocity.doppler_range`
        of the view's motion).
    matrices : ndarray (n_D, 3, 3), optional
        A ready matrix table on the global ln D grid starting at ``log_start`` (used for spectral bands).
    cubic : bool
        Interpolate ``matrices`` by cubics over ln D (code ``matrix-cubic``) rather than linearly.
    """

    def __init__(
        self,
        spectrum: str | None,
        band_nm: tuple[float, float] = DEFAULT_BAND_NM,
        doppler_min: float = 1.0,
        doppler_max: float = 1.0,
        *,
        matrices: NDArray | None = None,
        log_start: float = 0.0,
        cubic: bool = False,
    ) -> None:
        self.dominant = _EMPTY_DOMINANT
        self.matrices = _EMPTY_MATRICES
        self.chroma = _EMPTY_CHROMA
        self.table_params = np.array([0.0, 1.0])
        if matrices is not None:
            self.code = COLOUR_CODES["matrix-cubic" if cubic else "matrix"]
            self.matrices = np.ascontiguousarray(matrices, dtype=np.float64)
            self.table_params = np.array([log_start, 1.0 / MATRIX_LOG_STEP])
            return
        if spectrum is None:
            self.code = COLOUR_CODES["none"]
            return
        spectrum_option.check(spectrum)
        self.code = model_code(spectrum)
        if spectrum == "dominant-wavelength":
            self.dominant = _dominant_tables(check_band(band_nm))
            return
        if spectrum == "sigmoid":
            first, last = log_grid(doppler_min, doppler_max, _CHROMA_LOG_STEP)
            self.chroma = _sigmoid_table(first, last)
            self.table_params = np.array([first * _CHROMA_LOG_STEP, 1.0 / _CHROMA_LOG_STEP])
            return
        first, last = log_grid(doppler_min, doppler_max, MATRIX_LOG_STEP)
        self.matrices = _matrix_table(spectrum, first, last)
        self.table_params = np.array([first * MATRIX_LOG_STEP, 1.0 / MATRIX_LOG_STEP])

    @classmethod
    def planck(cls, log_scale: float, *, shift: bool, keep_luminance: bool = False) -> ColourShift:
        """The stage of a temperature panorama (code ``planck``): the colour of the blackbody at each
        sample's temperature T, or at T/D if ``shift`` (exact at any D: no table over D), times
        e^``log_scale``; ``keep_luminance`` keeps each sample's rest luminance (``effects="doppler"``).
        Its ``matrices`` are the Planck table (:meth:`~terrell.colour.blackbody.PlanckTable.kernel_table`)."""
        stage = cls(None)
        table = planck_table()
        stage.code = COLOUR_CODES["planck"]
        stage.matrices = table.kernel_table()
        stage.table_params = table.kernel_params(log_scale, shift=shift, keep_luminance=keep_luminance)
        return stage

    #: Names of the stage's arrays, in the order of :meth:`tables`.
    TABLE_NAMES: tuple[str, ...] = (*dominant_wavelength.DominantTables._fields, "matrices", "chroma", "table_params")

    def tables(self) -> dict[str, NDArray]:
        """Every array of the colour stage by name (:attr:`TABLE_NAMES`): the dominant-wavelength
        tables, the matrix table, the chroma table and the table parameters (``[ln D of the first
        node, 1/step]``). Unused ones are small placeholders."""
        arrays = (*self.dominant, self.matrices, self.chroma, self.table_params)
        return dict(zip(self.TABLE_NAMES, arrays, strict=True))

    def arguments(self) -> tuple:
        """``(code, dominant tables, matrices, chroma, table params)`` for the compiled loop: the
        arrays of :meth:`tables`, but ``chroma`` = (the chroma table flat, its resolution R, its
        number of D nodes N_D).

        Every table is handed over read-only, whether or not it is cached: numba types a read-only
        array apart from a writable one, and one argument signature lets one compiled loop serve every
        model (a second signature would compile the whole loop again).
        """
        dominant = tuple(_readonly(table) for table in self.dominant)
        # The chroma table goes flat, with its sizes R and N_D: the loop computes its corners' offsets
        # itself, from strides that stay in registers.
        chroma = (_readonly(self.chroma.reshape(-1)), self.chroma.shape[1], self.chroma.shape[3])
        return self.code, dominant, _readonly(self.matrices), chroma, _readonly(self.table_params)


class LogTable(NamedTuple):
    """Where a model's table over ln D lives (:func:`log_table_layout`): the name of the array in
    :meth:`ColourShift.tables`, the grid's step in ln D, ``limit`` (the global grid's nodes are k·step
    for |k| ≤ limit, :data:`DOPPLER_TABLE_RANGE`), and the shape of one node's values, node axis
    removed: (3, 3) for a matrix, (3, R, R, 3) for the sigmoid's chroma table."""

    name: str
    step: float
    limit: int
    node_shape: tuple[int, ...]


def log_table_layout(spectrum: str) -> LogTable | None:
    """The ln D table of the model ``spectrum`` (one of :data:`~terrell.options.SPECTRA`), or None for a model whose
    tables do not depend on D (dominant-wavelength)."""
    spectrum_option.check(spectrum)
    if spectrum == "dominant-wavelength":
        return None
    if spectrum == "sigmoid":
        resolution = TABLE_RESOLUTION
        return LogTable(
            "chroma", _CHROMA_LOG_STEP, round(_LOG_LIMIT / _CHROMA_LOG_STEP), (3, resolution, resolution, 3)
        )
    return LogTable("matrices", MATRIX_LOG_STEP, round(_LOG_LIMIT / MATRIX_LOG_STEP), (3, 3))


def model_code(spectrum: str) -> int:
    """The colour stage's code of the model ``spectrum`` (:data:`terrell.options.COLOUR_CODES`): the
    one a :class:`ColourShift` of it runs, without building its tables."""
    spectrum_option.check(spectrum)
    return COLOUR_CODES[_MODEL_STAGES.get(spectrum, "matrix")]


def log_table(spectrum: str, first: int, last: int) -> NDArray[np.float64]:
    """The model's table over the nodes ``first … last`` of its global ln D grid
    (:func:`log_table_layout`): the matrices (n, 3, 3) of a linear model or the chroma table
    (3, R, R, n, 3) of the sigmoid, the very values a :class:`ColourShift` whose range needs those
    nodes holds (read-only, cached). The web viewer's site is made of such tables, a few nodes a file."""
    layout = log_table_layout(spectrum)
    if layout is None:
        raise ValueError(f"the {spectrum} model has no table over ln D")
    if not (isinstance(first, int) and isinstance(last, int) and -layout.limit <= first < last <= layout.limit):
        raise ValueError(
            f"nodes must satisfy {-layout.limit} <= first < last <= {layout.limit}, got {first!r}, {last!r}"
        )
    if spectrum == "sigmoid":
        return _sigmoid_table(first, last)
    return _matrix_table(spectrum, first, last)


def log_grid(doppler_min: float, doppler_max: float, step: float = MATRIX_LOG_STEP) -> tuple[int, int]:
    """Indices (first, last) of the global ln D grid (nodes k·step) that cover [doppler_min, doppler_max],
    clipped to :data:`DOPPLER_TABLE_RANGE`, with at least two nodes."""
    limit = round(_LOG_LIMIT / step)
    first = max(-limit, min(limit - 1, math.floor(math.log(max(doppler_min, 1e-300)) / step)))
    last = min(limit, max(first + 1, math.ceil(math.log(max(doppler_max, 1e-300)) / step)))
    return first, last


# --- private helpers --------------------------------------------------------------------------------


def _readonly(table: NDArray) -> NDArray:
    """A read-only view of ``table`` (no copy)."""
    view = table.view()
    view.flags.writeable = False
    return view


@functools.lru_cache(maxsize=8)
def _dominant_tables(band: tuple[float, float]) -> dominant_wavelength.DominantTables:
    return dominant_wavelength.kernel_tables(band)


#: Matrix tables kept: a view's, and the 17 files of each linear model's whole grid a viewer's site is
#: made of (37 KB each), so that a second export builds none again.
@functools.lru_cache(maxsize=64)
def _matrix_table(model: str, first: int, last: int) -> NDArray[np.float64]:
    doppler = np.exp(np.arange(first, last + 1) * MATRIX_LOG_STEP)
    # The callers checked the name against SPECTRA and sent the others elsewhere: a linear model's
    # (which shift_matrix_exact checks again).
    linear = cast(linear_models.LinearModel, model)
    table = np.ascontiguousarray(linear_models.shift_matrix_exact(linear, doppler))
    table.flags.writeable = False
    return table


#: The sigmoid table's columns (3, R, R, 3), one per node of the global ln D grid, each computed once:
#: views of one speed share all of theirs, and the frames of a film whose speed changes most of theirs.
#: At most the grid's 1025 nodes (75 MiB); a β = 0.9 view needs 222.
_SIGMOID_COLUMNS: dict[int, NDArray[np.float64]] = {}


@functools.lru_cache(maxsize=2)
def _sigmoid_table(first: int, last: int) -> NDArray[np.float64]:
    """(3, R, R, n_D, 3): D⁴·rgb' of the sigmoid node spectra (largest component 1) on the ln D grid."""
    # Only the nodes no earlier view needed are integrated (each node's column depends on its D alone).
    missing = [k for k in range(first, last + 1) if k not in _SIGMOID_COLUMNS]
    if missing:
        computed = node_shift_table(np.exp(np.array(missing, dtype=np.float64) * _CHROMA_LOG_STEP))
        for column, k in enumerate(missing):
            _SIGMOID_COLUMNS[k] = np.ascontiguousarray(computed[:, :, :, column, :])
    # float64, though float32's 6e-8 relative rounding would be far below the ln D interpolation
    # error: the loop then reads its 24 corner values a sample with no conversion (measured: the
    # sigmoid colour pass ~15 % faster, for 16 MB rather than 8 at β = 0.9; its reads are not what
    # limits it, they stay in cache).
    table = np.stack([_SIGMOID_COLUMNS[k] for k in range(first, last + 1)], axis=3)
    table.flags.writeable = False
    return table


#: Nodes of the 1 nm CMF table (its per-node placeholders below keep that shape).
_CMF_NODES = round(CMF_RANGE_NM[1] - CMF_RANGE_NM[0]) + 1
#: The placeholders of the stage's unused arrays (:meth:`ColourShift.tables`).
_EMPTY_DOMINANT = dominant_wavelength.DominantTables(
    np.zeros(2),
    np.zeros(2, dtype=np.int64),
    np.zeros((1, 3, 3)),
    np.zeros((_CMF_NODES, 3)),
    np.zeros((_CMF_NODES, 3)),
    np.zeros((_CMF_NODES, 3)),
    np.zeros((3, 3)),
    np.zeros((3, 3)),
    np.zeros((3, 3)),
    np.zeros(15),
    np.zeros((3, 3)),
)
_EMPTY_MATRICES = np.zeros((2, 3, 3))
_EMPTY_CHROMA = np.zeros((3, 2, 2, 2, 3))
