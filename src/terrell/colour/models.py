"""Spectral models by name: the exact Doppler colour shift, and the tables the render loop reads.

The paper's "completely relativistic rendering" (Weiskopf, Kobras & Ruder 2000, §5.1, §5.3): each
colour is reconstructed as a spectrum, shifted (λ' = Dλ, L'_λ = D⁻⁵ L_λ(λ'/D)) and integrated against
the CMFs again. Models (``spectrum=``):

* ``dominant-wavelength`` (default, the paper's): spike(s) + flat part over a widened band
  (:mod:`terrell.colour.dominant_wavelength`);
* ``primaries``, ``gaussian``, ``fourier``: linear bases, a 3×3 matrix per D
  (:mod:`terrell.colour.linear_models`);
* ``sigmoid``: Jakob & Hanika's sigmoid polynomials from a table fitted offline, blended between
  the table's nodes as spectra (:mod:`terrell.colour.sigmoid`).

Two paths (docs/design.md §4): :func:`doppler_shift_rgb` is the exact one (closed form or direct
integration), for tests and for few colours; :func:`doppler_shift_rgb_fast` runs the very stages the
render loop runs (:mod:`terrell.colour.kernels`) on tables made by :class:`ColourShift`. Tables are
over ln D on one global grid, made only for the range of D a view needs and cached.

Colours outside the sRGB gamut (a shifted spectral colour) are brought in by :func:`gamut_map`, which
the render loop applies to every sample: no negative output.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.colour import dominant_wavelength, kernels, linear_models
from terrell.colour.blackbody import planck_table
from terrell.colour.sigmoid import TABLE_RESOLUTION, node_shift_table, sigmoid_blend_rgb_exact
from terrell.jit import INLINE, LOOP, run_tiles
from terrell.options import COLOUR_CODES, DEFAULT_BAND_NM, SPECTRA, Spectrum, check_band
from terrell.options import spectrum as spectrum_option

__all__ = [
    "MATRIX_LOG_STEP",
    "Spectrum",
    "SPECTRA",
    "DOPPLER_TABLE_RANGE",
    "ColourShift",
    "LogTable",
    "log_table",
    "log_table_layout",
    "model_code",
    "doppler_shift_rgb",
    "doppler_shift_rgb_fast",
    "gamut_map",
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


def doppler_shift_rgb(
    rgb: ArrayLike,
    doppler_factor: ArrayLike,
    *,
    spectrum: Spectrum = spectrum_option.default,
    band_nm: tuple[float, float] = DEFAULT_BAND_NM,
    searchlight: bool = True,
) -> NDArray[np.float64]:
    """Exact Doppler shift of linear sRGB colours through a spectral model.

    Parameters
    ----------
    rgb : array_like, shape (..., 3)
        Linear sRGB in the object frame (relative radiance, ≥ 0; negatives are clipped).
    doppler_factor : array_like, broadcastable to rgb's leading shape
        D = λ_observed/λ_rest, finite and > 0 (docs/design.md §3).
    spectrum : str
        One of :data:`SPECTRA`.
    band_nm : (float, float)
        Flat band of the dominant-wavelength model (nm); ignored by the others.
    searchlight : bool
        Include the brightness factor D⁻⁴ (True: the full transform), or return the colour change
        alone (D⁴·rgb').

    Returns
    -------
    ndarray, shape (..., 3), float64
        Observed linear sRGB, not gamut-mapped (see :func:`gamut_map`).
    """
    values, doppler = _check_colours(spectrum, rgb, doppler_factor)
    if spectrum == "dominant-wavelength":
        out = dominant_wavelength.dominant_wavelength_rgb_exact(values, doppler, band_nm)
    elif spectrum == "sigmoid":
        out = sigmoid_blend_rgb_exact(values, doppler)
    else:
        # One matrix per distinct D (images share few D values per colour batch).
        unique, inverse = np.unique(doppler, return_inverse=True)
        matrices = linear_models.shift_matrix_exact(spectrum, unique)[inverse.reshape(doppler.shape)]
        out = np.einsum("...ij,...j->...i", matrices, values)
    if searchlight:
        out = out * doppler[..., np.newaxis] ** -4
    return out


def doppler_shift_rgb_fast(
    rgb: ArrayLike,
    doppler_factor: ArrayLike,
    *,
    spectrum: Spectrum = spectrum_option.default,
    band_nm: tuple[float, float] = DEFAULT_BAND_NM,
    searchlight: bool = True,
    gamut: bool = False,
) -> NDArray[np.float64]:
    """The same shift through the render loop's compiled stages and tables (the fast path).

    Parameters as :func:`doppler_shift_rgb`; ``gamut=True`` also applies :func:`gamut_map` as the
    renderer does.
    """
    values, doppler = _check_colours(spectrum, rgb, doppler_factor)
    values = np.ascontiguousarray(values)
    flat_doppler = np.ascontiguousarray(doppler).ravel()
    shift = ColourShift(spectrum, band_nm, float(flat_doppler.min(initial=1.0)), float(flat_doppler.max(initial=1.0)))
    out = np.empty((flat_doppler.size, 3))
    run_tiles(
        _shift_many,
        flat_doppler.size,
        values.reshape(-1, 3),
        flat_doppler,
        -4.0 if searchlight else 0.0,
        gamut,
        *shift.arguments(),
        out,
    )
    return out.reshape(values.shape)


def gamut_map(rgb: ArrayLike) -> NDArray[np.float64]:
    """Bring linear colours into the sRGB gamut at constant luminance (as the render loop does).

    A colour with a negative component is mixed with the grey of its own luminance until its
    smallest component is 0; hue and luminance stay. No positive luminance → black.
    """
    values = np.asarray(rgb, dtype=np.float64)
    if values.ndim == 0 or values.shape[-1] != 3:
        raise ValueError(f"rgb must have shape (..., 3), got shape {values.shape}")
    flat = np.ascontiguousarray(values.reshape(-1, 3))
    out = np.empty_like(flat)
    run_tiles(_gamut_many, flat.shape[0], flat, out)
    return out.reshape(values.shape)


class ColourShift:
    """The compiled loop's colour stage for one model and a range of Doppler factors.

    Parameters
    ----------
    spectrum : str or None
        One of :data:`SPECTRA`, or None for no colour change (``geometry``/``searchlight``).
    band_nm : (float, float)
        Flat band of the dominant-wavelength model (nm).
    doppler_min, doppler_max : float
        The range of D the tables must cover (e.g. :attr:`terrell.physics.boost.Velocity.doppler_range` of the view's motion).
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
    """The ln D table of the model ``spectrum`` (one of :data:`SPECTRA`), or None for a model whose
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


#: The colour stage of each model with a stage of its own; the linear models are matrices.
_MODEL_STAGES = {"dominant-wavelength": "dominant-wavelength", "sigmoid": "chroma-table"}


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


def _check_colours(spectrum, rgb, doppler_factor) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Validated colours (..., 3), negatives clipped to 0, and Doppler factors broadcast to them."""
    spectrum_option.check(spectrum)
    values = np.clip(np.asarray(rgb, dtype=np.float64), 0.0, None)
    if values.ndim == 0 or values.shape[-1] != 3:
        raise ValueError(f"rgb must have shape (..., 3), got shape {values.shape}")
    doppler = np.broadcast_to(np.asarray(doppler_factor, dtype=np.float64), values.shape[:-1])
    if not np.all(np.isfinite(doppler) & (doppler > 0.0)):
        raise ValueError("doppler_factor must be finite and > 0")
    return values, doppler


@functools.lru_cache(maxsize=8)
def _dominant_tables(band: tuple[float, float]) -> dominant_wavelength.DominantTables:
    return dominant_wavelength.kernel_tables(band)


#: Matrix tables kept: a view's, and the 17 files of each linear model's whole grid a viewer's site is
#: made of (37 KB each), so that a second export builds none again.
@functools.lru_cache(maxsize=64)
def _matrix_table(model: str, first: int, last: int) -> NDArray[np.float64]:
    doppler = np.exp(np.arange(first, last + 1) * MATRIX_LOG_STEP)
    table = np.ascontiguousarray(linear_models.shift_matrix_exact(model, doppler))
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


_EMPTY_DOMINANT = dominant_wavelength.DominantTables(
    np.zeros(2),
    np.zeros(2, dtype=np.int64),
    np.zeros((1, 3, 3)),
    np.zeros((471, 3)),
    np.zeros((471, 3)),
    np.zeros((471, 3)),
    np.zeros((3, 3)),
    np.zeros((3, 3)),
    np.zeros((3, 3)),
    np.zeros(15),
    np.zeros((3, 3)),
)
_EMPTY_MATRICES = np.zeros((2, 3, 3))
_EMPTY_CHROMA = np.zeros((3, 2, 2, 2, 3))


@numba.njit(**INLINE)
def shift_colour_scalar(r, g, b, doppler, log_doppler, code, dominant, matrices, chroma, table_params):
    """The colour stage for one sample: D⁴·rgb' by the model ``code`` (0: unchanged); ``log_doppler``
    is ln D (:func:`~terrell.colour.kernels.log_scalar`), which the stages over ln D read; the
    arguments after it are :meth:`ColourShift.arguments`. The render loop runs the same stage in two
    parts (:func:`prepare_colour_row`, :func:`shift_prepared_scalar`)."""
    if code == 1:
        return kernels.dominant_wavelength_shift_scalar(r, g, b, doppler, *dominant)
    if code == 3:
        return kernels.chroma_table_shift_scalar(r, g, b, log_doppler, *chroma, table_params)
    return shift_prepared_scalar(
        r, g, b, 0.0, 0.0, 0.0, 0.0, 0.0, doppler, log_doppler, code, dominant, matrices, chroma, table_params
    )


@numba.njit(**INLINE)
def prepare_colour_row(count, r, g, b, log_doppler, code, dominant, chroma, table_params, out0, out1, out2, out3, out4):
    """The first steps of the colour stage of the model ``code``, each over the first ``count``
    samples of the rows (colours r, g, b and ``log_doppler``, ln D) before the next, into the rows
    out0 … out4: for dominant-wavelength the hue (vectorised,
    :func:`~terrell.colour.kernels.dominant_wavelength_hue_row`), then the spikes
    (:func:`~terrell.colour.kernels.dominant_wavelength_spikes_row`); for the chroma table the
    coordinates (vectorised, :func:`~terrell.colour.kernels.chroma_coordinates_row`), then the cell
    (:func:`~terrell.colour.kernels.chroma_cell_row`); nothing for the matrix models. The render
    loop's colour pass then starts from them, a shorter chain of steps per sample."""
    if code == 1:
        kernels.dominant_wavelength_hue_row(count, r, g, b, dominant[6], dominant[9], out0, out1, out2, out3)
        kernels.dominant_wavelength_spikes_row(
            count,
            dominant[0],
            dominant[1],
            dominant[2],
            dominant[8],
            dominant[9],
            dominant[10],
            out0,
            out1,
            out2,
            out3,
            out4,
        )
    elif code == 3:
        kernels.chroma_coordinates_row(count, r, g, b, chroma[1], out0, out1, out2, out3)
        kernels.chroma_cell_row(count, log_doppler, chroma[1], chroma[2], table_params, out0, out1, out2, out3, out4)


@numba.njit(**INLINE)
def shift_prepared_scalar(
    r, g, b, p0, p1, p2, p3, p4, doppler, log_doppler, code, dominant, matrices, chroma, table_params
):
    """The rest of :func:`shift_colour_scalar`: D⁴·rgb' from the colour, the five numbers of
    :func:`prepare_colour_row` (unused by the matrix models), D and ln D."""
    if code == 1:
        return kernels.dominant_wavelength_spectrum_scalar(
            p0, p1, p2, p3, p4, doppler, dominant[3], dominant[4], dominant[5], dominant[7], dominant[9]
        )
    if code == 2:
        return kernels.matrix_shift_scalar(r, g, b, log_doppler, matrices, table_params)
    if code == 3:
        return kernels.chroma_table_from_cell_scalar(p0, p1, p2, p3, p4, *chroma)
    if code == 5:
        return kernels.matrix_cubic_shift_scalar(r, g, b, log_doppler, matrices, table_params)
    return r, g, b


@numba.njit(**INLINE)
def no_preparation(count, r, g, b, log_doppler, code, dominant, chroma, table_params, out0, out1, out2, out3, out4):
    """The :func:`prepare_colour_row` of render loops compiled without the models: nothing to do."""


@numba.njit(**INLINE)
def planck_colour(r, g, b, p0, p1, p2, p3, p4, doppler, log_doppler, code, dominant, matrices, chroma, table_params):
    """The colour stage of temperature panoramas (:meth:`ColourShift.planck`; the arguments of
    :func:`shift_prepared_scalar`): every channel of the sample holds its temperature T (K); D⁴·rgb of
    the blackbody at T/D (:func:`~terrell.colour.kernels.planck_shift_scalar`)."""
    return kernels.planck_shift_scalar(r, doppler, matrices, table_params)


@numba.njit(**INLINE)
def unchanged_colour(r, g, b, p0, p1, p2, p3, p4, doppler, log_doppler, code, dominant, matrices, chroma, table_params):
    """The colour stage of views without a colour shift: rgb as it is (the arguments of
    :func:`shift_prepared_scalar`, whose place it takes in a render loop compiled without the models)."""
    return r, g, b


@numba.njit(**LOOP)
def _shift_many(first, last, rgb, doppler, power, gamut, code, dominant, matrices, chroma, table_params, out):
    for n in range(first, last):
        r, g, b = shift_colour_scalar(
            rgb[n, 0],
            rgb[n, 1],
            rgb[n, 2],
            doppler[n],
            kernels.log_scalar(doppler[n]),
            code,
            dominant,
            matrices,
            chroma,
            table_params,
        )
        factor = doppler[n] ** power
        r *= factor
        g *= factor
        b *= factor
        if gamut:
            r, g, b = kernels.gamut_map_scalar(r, g, b)
        out[n, 0] = r
        out[n, 1] = g
        out[n, 2] = b


@numba.njit(**LOOP)
def _gamut_many(first, last, rgb, out):
    for n in range(first, last):
        out[n, 0], out[n, 1], out[n, 2] = kernels.gamut_map_scalar(rgb[n, 0], rgb[n, 1], rgb[n, 2])
