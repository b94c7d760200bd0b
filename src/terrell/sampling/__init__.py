"""Sampling the panorama: mip pyramids and footprint-filtered lookups."""

from terrell.sampling.mipmap import MipPyramid
from terrell.sampling.panorama import Panorama

__all__ = ["MipPyramid", "Panorama"]
