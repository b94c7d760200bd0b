"""The night sky: catalogue stars as blackbody point sources (:class:`StarField`), their photometry,
and the celestial frames they are given in (docs/design.md §4, "Stars")."""

from terrell.sky.celestial import SKY_FRAMES, SkyFrame, sky_to_world
from terrell.sky.photometry import ballesteros_temperature, star_solid_angle
from terrell.sky.star_field import StarField

__all__ = ["SKY_FRAMES", "SkyFrame", "StarField", "ballesteros_temperature", "sky_to_world", "star_solid_angle"]
