"""What the notebook widget is given: the page draws RGB panoramas; the others are refused in one line.

A spectral or temperature panorama is the CPU renderer's alone (its texels are bands or a temperature,
not RGB); :class:`terrell.widget.Viewer` says so rather than failing inside the site it builds.
"""

from __future__ import annotations

import numpy as np
import pytest

import terrell
from terrell.errors import InputError
from terrell.widget import Viewer


@pytest.mark.parametrize(
    "make",
    [
        lambda: terrell.SpectralPanorama(np.ones((16, 32, 3), np.float32), [450.0, 550.0, 650.0]),
        lambda: terrell.TemperaturePanorama(5800.0, height=16),
    ],
    ids=["spectral", "temperature"],
)
def test_a_panorama_the_page_cannot_draw_is_refused_in_one_line(make):
    panorama = make()
    with pytest.raises(InputError) as raised:
        Viewer(panorama)
    message = str(raised.value)
    assert "\n" not in message
    assert "the viewer shows RGB panoramas" in message and type(panorama).__name__ in message


def test_an_rgb_panorama_is_taken():
    viewer = Viewer(terrell.Panorama(np.full((16, 32, 3), 0.5, np.float32)))
    assert viewer.beta == 0.0
