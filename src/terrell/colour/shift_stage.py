"""The colour stage of the compiled loops: one sample's Doppler colour shift, dispatched on the stage's code.

A :class:`~terrell.colour.shift_tables.ColourShift` holds a model's code
(:data:`terrell.options.COLOUR_CODES`) and its tables; the functions here pick, by that code, the
compiled stage of :mod:`terrell.colour.kernels` that reads them, and return D⁴·rgb' (the colour change
alone; the caller applies the searchlight factor). :func:`shift_colour_scalar` is the whole stage for
one sample (:func:`terrell.colour.doppler_shift_rgb_fast` runs it); the render loop runs it in two
parts, :func:`prepare_colour_row` over a row of samples and then :func:`shift_prepared_scalar` per
sample. :func:`no_preparation`, :func:`unchanged_colour` and :func:`planck_colour` take those parts'
places in the loops compiled without the spectral models (``terrell.render.loop``).

References
----------
- D. Weiskopf, U. Kobras, H. Ruder, IEEE Visualization 2000, §5.1 and §5.3.
- docs/design.md §4, "Fast path".
"""

from __future__ import annotations

import numba

from terrell.colour import kernels
from terrell.jit import INLINE
from terrell.options import COLOUR_CODES

__all__ = [
    "shift_colour_scalar",
    "prepare_colour_row",
    "shift_prepared_scalar",
    "no_preparation",
    "planck_colour",
    "unchanged_colour",
]

#: The codes the dispatch compares against (:data:`terrell.options.COLOUR_CODES`), as module globals:
#: numba compiles a global int as a constant, as it did the bare numbers.
_DOMINANT_WAVELENGTH, _MATRIX, _CHROMA_TABLE, _MATRIX_CUBIC = (
    COLOUR_CODES[name] for name in ("dominant-wavelength", "matrix", "chroma-table", "matrix-cubic")
)


@numba.njit(**INLINE)
def shift_colour_scalar(r, g, b, doppler, log_doppler, code, dominant, matrices, chroma, table_params):
    """The colour stage for one sample: D⁴·rgb' by the model ``code`` (``none``: unchanged); ``log_doppler``
    is ln D (:func:`~terrell.colour.kernels.log_scalar`), which the stages over ln D read; the
    arguments after it are :meth:`~terrell.colour.shift_tables.ColourShift.arguments`. The render loop
    runs the same stage in two parts (:func:`prepare_colour_row`, :func:`shift_prepared_scalar`)."""
    if code == _DOMINANT_WAVELENGTH:
        return kernels.dominant_wavelength_shift_scalar(r, g, b, doppler, *dominant)
    if code == _CHROMA_TABLE:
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
    if code == _DOMINANT_WAVELENGTH:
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
    elif code == _CHROMA_TABLE:
        kernels.chroma_coordinates_row(count, r, g, b, chroma[1], out0, out1, out2, out3)
        kernels.chroma_cell_row(count, log_doppler, chroma[1], chroma[2], table_params, out0, out1, out2, out3, out4)


@numba.njit(**INLINE)
def shift_prepared_scalar(
    r, g, b, p0, p1, p2, p3, p4, doppler, log_doppler, code, dominant, matrices, chroma, table_params
):
    """The rest of :func:`shift_colour_scalar`: D⁴·rgb' from the colour, the five numbers of
    :func:`prepare_colour_row` (unused by the matrix models), D and ln D."""
    if code == _DOMINANT_WAVELENGTH:
        return kernels.dominant_wavelength_spectrum_scalar(
            p0, p1, p2, p3, p4, doppler, dominant[3], dominant[4], dominant[5], dominant[7], dominant[9]
        )
    if code == _MATRIX:
        return kernels.matrix_shift_scalar(r, g, b, log_doppler, matrices, table_params)
    if code == _CHROMA_TABLE:
        return kernels.chroma_table_from_cell_scalar(p0, p1, p2, p3, p4, *chroma)
    if code == _MATRIX_CUBIC:
        return kernels.matrix_cubic_shift_scalar(r, g, b, log_doppler, matrices, table_params)
    return r, g, b


@numba.njit(**INLINE)
def no_preparation(count, r, g, b, log_doppler, code, dominant, chroma, table_params, out0, out1, out2, out3, out4):
    """The :func:`prepare_colour_row` of render loops compiled without the models: nothing to do."""


@numba.njit(**INLINE)
def planck_colour(r, g, b, p0, p1, p2, p3, p4, doppler, log_doppler, code, dominant, matrices, chroma, table_params):
    """The colour stage of temperature panoramas (:meth:`~terrell.colour.shift_tables.ColourShift.planck`;
    the arguments of :func:`shift_prepared_scalar`): every channel of the sample holds its temperature
    T (K); D⁴·rgb of the blackbody at T/D (:func:`~terrell.colour.kernels.planck_shift_scalar`)."""
    return kernels.planck_shift_scalar(r, doppler, matrices, table_params)


@numba.njit(**INLINE)
def unchanged_colour(r, g, b, p0, p1, p2, p3, p4, doppler, log_doppler, code, dominant, matrices, chroma, table_params):
    """The colour stage of views without a colour shift: rgb as it is (the arguments of
    :func:`shift_prepared_scalar`, whose place it takes in a render loop compiled without the models)."""
    return r, g, b
