"""How finely the render loop samples a temperature panorama near the apex, the direction of motion.

A pixel's value is the mean radiance over the pixel. The loop evaluates the Doppler factor D at each
sample's centre; that is exact enough while D hardly changes within a pixel, but at high rapidity the
light of a blackbody sky gathers into a spot ~1/γ across around the apex (docs/design.md §4, "A pixel
is the mean over the pixel"): the cosmic microwave background at γ = 1000 is ~5450 K within a twentieth of a degree
of the direction of motion, smaller than a pixel of most views. One sample a pixel then sees that spot
only as hot as the nearest pixel centre does (at 1280×720 and 100°, ~2000 K and a 160th of the pixel's
mean radiance) or not at all. So the pixels that may look within the spot's reach are sampled more
finely, enough for each pixel's mean: :func:`apex_sampling` gives the scales, and the loop
(terrell.render.loop) renders a 16-pixel tile within reach a pixel at a time, counting each pixel's
samples from its angle (the viewer's shader does the same per pixel); the rest of the image keeps the
view's own supersampling.

The spot's size comes from the radiance seen along the angle θ from the apex,

    f(θ) = B_λ(λ_ref, T/D(θ))   (effects that shift colour: a blackbody at T/D; searchlight: D⁻⁴),

with D(θ) = γ(1 − β cos θ) (docs/design.md §3) and T the panorama's hottest temperature:

- its scale θ_e, where f has fallen by e: the samples are at most θ_e / :data:`SAMPLES_PER_SCALE`
  apart (the pixel's mean is then within ~4e-3 of the spot's peak, under one 8-bit code: measured
  against 16× finer sampling from T = 290 K to 12 000 K at the apex, and tests/render/test_apex.py);
- its reach θ_R, where f has fallen to :data:`APEX_REACH` of its peak: pixels wholly farther from the
  apex keep the view's sampling (what they miss is below a 10⁴th of the peak).

λ_ref is the red end of the visible (:data:`REFERENCE_WAVELENGTH_NM`), where a cold blackbody's
radiance falls most slowly with temperature (the widest scale and reach). Photographs are not refined:
their spectral models stop at γ ≈ 500, and their footprint filter already averages the panorama over
each pixel (only D is taken at the sample's centre).
"""

from __future__ import annotations

import math

from terrell.colour.blackbody import log_planck_scalar
from terrell.physics.boost import Velocity
from terrell.physics.kernels import doppler_factor_scalar

__all__ = [
    "APEX_REACH",
    "BISECTION_STEPS",
    "MAX_APEX_SUPERSAMPLE",
    "REFERENCE_WAVELENGTH_NM",
    "SAMPLES_PER_SCALE",
    "apex_sampling",
]

#: Samples per θ_e (the angle over which the apex's radiance falls by e), at least.
SAMPLES_PER_SCALE = 4.0

#: The fraction of the apex's peak radiance at which its reach ends.
APEX_REACH = 1e-4

#: The red end of the visible, nm (the colour-matching functions are ~1 % of their peak there).
REFERENCE_WAVELENGTH_NM = 700.0

#: Most samples per pixel side near the apex (4096 a pixel, in the few tiles around it; beyond
#: γ × pixel angle ≈ 16 the apex's spot is then sampled more coarsely than SAMPLES_PER_SCALE asks).
MAX_APEX_SUPERSAMPLE = 64

#: Bisection steps for θ_e and θ_R (halving [0, π] 60 times: far below a sample's spacing).
BISECTION_STEPS = 60


def apex_sampling(
    hottest_k: float, motion: Velocity, radiance_power: float, shifts_colour: bool
) -> tuple[float, float]:
    """The scale θ_e and the reach θ_R (radians) of the radiance around the apex (see the module).

    Parameters
    ----------
    hottest_k : float
        The panorama's hottest temperature at rest, K (≥ 0).
    motion : Velocity
        The observer's motion (its rapidity and the exact 1 − β).
    radiance_power : float
        The effects' power of D on radiance (:data:`terrell.options.RADIANCE_POWER`).
    shifts_colour : bool
        Whether the effects shift colour (then each sample is a blackbody at T/D).

    Returns
    -------
    (float, float)
        (θ_e, θ_R); (0.0, 0.0) where nothing changes with D (at rest, a black panorama, or effects
        that neither shift colour nor scale radiance).
    """
    if motion.rapidity <= 0.0 or hottest_k <= 0.0 or not (shifts_colour or radiance_power != 0.0):
        return 0.0, 0.0
    beta, one_minus_beta, gamma = motion.speed, motion.one_minus_speed, motion.gamma

    def log_radiance(theta: float) -> float:
        # D of the direction θ from the apex, by the loop's own formula (exact near the apex).
        log_doppler = math.log(
            doppler_factor_scalar(math.sin(theta), 0.0, math.cos(theta), 0.0, 0.0, 1.0, beta, one_minus_beta, gamma)
        )
        if shifts_colour:
            return float(log_planck_scalar(REFERENCE_WAVELENGTH_NM, hottest_k * math.exp(-log_doppler)))
        return radiance_power * log_doppler

    peak = log_radiance(0.0)
    return _falls_to(log_radiance, peak - 1.0), _falls_to(log_radiance, peak + math.log(APEX_REACH))


def _falls_to(log_radiance, level: float) -> float:
    """The angle θ in [0, π] at which the decreasing ``log_radiance`` reaches ``level`` (π if it never does)."""
    if log_radiance(math.pi) >= level:
        return math.pi
    low, high = 0.0, math.pi
    for _ in range(BISECTION_STEPS):
        middle = 0.5 * (low + high)
        if log_radiance(middle) > level:
            low = middle
        else:
            high = middle
    return high
