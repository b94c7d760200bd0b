"""The viewer's magnification filters (``sampling=bicubic`` and ``lanczos``) against the CPU render.

The shader reads level 0 texel by texel (texelFetch) with the CPU's weights and its wrap addressing
(round the seam and over the poles), where the footprint is at most a texel, and filters as
``anisotropic`` elsewhere (render.frag.glsl sample_separable, sampling/kernels.py). The small summit
(512×256) at 256×144 and 90° is magnified ~2× at rest, ~28× looking back at β = 0.99.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from viewer_states import DEFAULT_STATE, GEOMETRY_MAE_BOUND, cpu_render, gpu_render, mae

import terrell
from terrell.sampling import kernels

SHADER = Path(terrell.__file__).parent / "viewer" / "static" / "shaders" / "render.frag.glsl"

#: How much closer the GPU's filter is to the CPU's same filter than to the CPU's anisotropic one, in
#: the magnified views: it really is that filter (the filters differ by ~1 code there, the GPU from
#: the CPU by ~0.01).
DISTINCT = 10.0

# Measured MAE (×255) on SwiftShader, bicubic / lanczos, against the CPU's same filter, and (in
# brackets) between the CPU's filter and its anisotropic one, in the comment of each case.
CASES = [
    {"beta": 0.0},  # magnified ~2×: 0.008 / 0.009 (1.7 / 2.6)
    {"beta": 0.99, "look": [180, 0, 0], "heading": [0, 0]},  # magnified ~28×: 0.003 / 0.004 (0.39 / 0.62)
    {"beta": 0.7, "projection": "equirect"},  # seam and poles, ahead minified: 0.031 / 0.031 (0.21 / 0.33)
    {"beta": 0.9, "effects": "searchlight", "exposure": -3},  # ahead minified: 0.007 / 0.007 (0.46 / 0.72)
    {"beta": 0.5, "projection": "fisheye", "fov": 200, "look": [40, -10, 15]},  # 0.049 / 0.051 (0.29 / 0.47)
]
MAGNIFIED = {0, 1}


@pytest.mark.parametrize("sampling", ["bicubic", "lanczos"])
@pytest.mark.parametrize("index", range(len(CASES)), ids=lambda i: ",".join(f"{k}={v}" for k, v in CASES[i].items()))
def test_magnification_filters_match_cpu(render_page, small_panorama, sampling, index):
    state = {**DEFAULT_STATE, **CASES[index], "sampling": sampling}
    gpu = gpu_render(render_page, state)
    cpu = cpu_render(small_panorama, state)
    assert gpu.shape == cpu.shape
    assert mae(gpu, cpu) <= GEOMETRY_MAE_BOUND, mae(gpu, cpu)
    if index in MAGNIFIED:
        anisotropic = cpu_render(small_panorama, {**state, "sampling": "anisotropic"})
        assert mae(gpu, anisotropic) > DISTINCT * max(mae(gpu, cpu), 0.01), (mae(gpu, anisotropic), mae(gpu, cpu))


def test_the_shaders_kernel_constants_are_the_cpus():
    source = SHADER.read_text()
    assert float(re.search(r"const float CUBIC_A = ([-0-9.e]+);", source).group(1)) == kernels.CUBIC_A
    assert float(re.search(r"const float LANCZOS_LOBES = ([-0-9.e]+);", source).group(1)) == kernels.LANCZOS_LOBES
