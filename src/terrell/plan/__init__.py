"""Capture planning (the paper's future work): the source resolution a relativistic view needs, per
direction of the panorama, and shot lists for a robotic panoramic head that deliver it.

:mod:`terrell.plan.density` holds the geometry (D times the output's pixel density, docs/design.md
§10), :mod:`terrell.plan.shots` the shot lists and their Papywizard presets, :mod:`terrell.plan.figure`
the sphere map's picture. ``terrell plan`` is their command line (:mod:`terrell.cli.plan`).

References: Weiskopf, Kobras & Ruder, *An Image-Based Approach to Special Relativistic Rendering*,
IEEE Visualization 2000; docs/design.md §3 (D and dΩ′/dΩ = D²).
"""

from terrell.plan.density import (
    DEFAULT_MAP_HEIGHT,
    DEFAULT_SAMPLES,
    Plan,
    SourceResolutionWarning,
    ViewGeometry,
    dense_directions,
    equirect_density,
    output_density,
    pixel_rays,
    plan_views,
    required_along,
    required_density,
    sample_view,
    sphere_map,
    view_geometry,
    view_points,
)
from terrell.plan.figure import map_picture
from terrell.plan.shots import (
    DEFAULT_OVERLAP,
    SENSORS,
    Preset,
    Shot,
    ShotCamera,
    covered,
    focal_for_density,
    papywizard_xml,
    shot_grid,
    shots_seeing,
    sweep_order,
)

__all__ = [
    "DEFAULT_MAP_HEIGHT",
    "DEFAULT_OVERLAP",
    "DEFAULT_SAMPLES",
    "SENSORS",
    "Plan",
    "Preset",
    "Shot",
    "ShotCamera",
    "SourceResolutionWarning",
    "ViewGeometry",
    "covered",
    "dense_directions",
    "equirect_density",
    "focal_for_density",
    "map_picture",
    "output_density",
    "papywizard_xml",
    "pixel_rays",
    "plan_views",
    "required_along",
    "required_density",
    "sample_view",
    "shot_grid",
    "shots_seeing",
    "sphere_map",
    "sweep_order",
    "view_geometry",
    "view_points",
]
