"""``terrell plan``: the source resolution a view or a film needs, where a panorama falls short, a
sphere map of it and a shot list for a robotic panoramic head; and the one-line warning of
``terrell render`` and ``terrell movie`` when their source falls short by more than 2×.

The geometry is :mod:`terrell.plan` (docs/design.md §10); this module reads the command line's view
or a scene file into its views, and writes what it finds: text or one JSON object on stdout, the map
as a picture, the shots as a Papywizard presets file (each written under a temporary name, then
renamed: :mod:`terrell.io.atomic`).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import warnings
from pathlib import Path
from typing import cast

from terrell import options
from terrell.cli.paths import check_output_place
from terrell.errors import InputError, OutputError
from terrell.options import DEFAULT_BETA, DEFAULT_FOV_DEG, DEFAULT_LOOK_DEG, DEFAULT_SIZE, FisheyeModel
from terrell.plan import (
    SENSORS,
    Plan,
    Preset,
    ShotCamera,
    SourceResolutionWarning,
    ViewGeometry,
    dense_directions,
    equirect_density,
    focal_for_density,
    map_picture,
    papywizard_xml,
    pixel_rays,
    plan_views,
    required_along,
    shot_grid,
    shots_seeing,
    sphere_map,
    sweep_order,
    view_geometry,
)

__all__ = ["SHORTFALL_WARNING", "SourceResolutionWarning", "run_plan", "view_of", "warn_if_short", "warn_if_short_film"]

#: ``render`` and ``movie`` warn when the source is this many times too coarse somewhere in view.
SHORTFALL_WARNING = 2.0
#: Output pixel centres sampled along a view's longer side for the warning (the requirement is
#: smooth: a 33-sample grid finds the maximum to a few per cent, in well under a millisecond).
_WARNING_SAMPLES = 33
#: Most shots a preset's grid over the sphere may hold (a lens of ~2 m on a full-frame camera).
_MAX_GRID_SHOTS = 200_000
#: The extensions the map can be written as.
_MAP_EXTENSIONS = (".png", ".jpg", ".jpeg")
#: Radians → degrees of a density: pixels per degree = pixels per radian × π/180.
_PER_DEGREE = math.pi / 180.0


def run_plan(args: argparse.Namespace) -> int:
    """``terrell plan`` (main.py builds its parser): print the plan, write the map and the shots."""
    map_path = None if args.map is None else Path(args.map)
    shots_path = None if args.papywizard is None else Path(args.papywizard)
    if map_path is not None:
        _check_writable(map_path, _MAP_EXTENSIONS)
    if shots_path is not None:
        _check_writable(shots_path, (".xml",))
        if args.focal_mm is None:
            raise InputError("--papywizard needs the lens: give --focal-mm (and --sensor, --sensor-px for the camera)")
    camera = _camera(args) if shots_path is not None else None
    geometries, description, source_hint = _views(args)
    source = _source(args.input if args.input is not None else source_hint)
    source_density = None if source is None else equirect_density(source[1][0])
    plan = plan_views(geometries, source_density=source_density)
    density_map = sphere_map(geometries, args.map_height) if (map_path is not None or shots_path is not None) else None
    report: dict = {
        "required_px_per_deg": plan.required_density * _PER_DEGREE,
        "centre_px_per_deg": max(_centre_density(g) for g in geometries) * _PER_DEGREE,
        "worst": _worst(plan),
        "frames": plan.frames,
        "equirect_needed": list(_equirect_size(plan.required_density)),
        "view": description,
    }
    if source is not None and source_density is not None:  # (the two are None together)
        report |= {
            "source": {"path": str(source[0]), "size": list(source[1])},
            "source_px_per_deg": source_density * _PER_DEGREE,
            "shortfall": plan.shortfall,
            "short_fraction": plan.short_fraction,
            "short_fraction_2x": plan.short_fraction_2x,
        }
    if map_path is not None:
        from terrell.io.images import write_image

        assert density_map is not None  # made above whenever a map is asked for

        write_image(
            map_path,
            map_picture(density_map * _PER_DEGREE, None if source_density is None else source_density * _PER_DEGREE),
        )
        report["map"] = str(map_path)
    if shots_path is not None:
        assert camera is not None and density_map is not None  # made above whenever shots are asked for
        report["papywizard"] = _write_shots(
            shots_path, camera, args.overlap, args.detail_focal_mm, plan, geometries, density_map, description
        )
    if args.json:
        print(json.dumps(report, indent=2, allow_nan=False))
    else:
        print(_text(report))
    return 0


def view_of(args: argparse.Namespace) -> ViewGeometry:
    """The command line's view (``render``'s and ``plan``'s view options) as a :class:`ViewGeometry`;
    checked as the renderer checks it (:class:`terrell.render.View`)."""
    from terrell.render.renderer import View

    view = View(
        beta=args.beta,
        heading_deg=args.heading,
        look_deg=args.look,
        fov_deg=args.fov,
        projection=args.projection,
        fisheye_model=args.fisheye_model,
    )
    return view_geometry(
        view.motion,
        _radians(view.look_deg),
        projection=view.projection,
        size=args.size,
        fov=math.radians(view.fov_deg),
        fisheye_model=view.fisheye_model,
    )


def warn_if_short(geometries: list[ViewGeometry], source_width: int) -> None:
    """Warn (:class:`SourceResolutionWarning`, one line) if a ``source_width``-wide panorama is more
    than :data:`SHORTFALL_WARNING` times too coarse anywhere in the views."""
    density = equirect_density(source_width)
    plan = plan_views(geometries, source_density=density, samples=_WARNING_SAMPLES)
    if plan.shortfall is None or plan.shortfall <= SHORTFALL_WARNING:
        return
    yaw, pitch = (math.degrees(a) for a in plan.worst_yaw_pitch)
    where = f"frame {plan.worst_frame}, " if plan.frames > 1 else ""
    warnings.warn(
        f"the panorama ({source_width} px wide, {density * _PER_DEGREE:.3g} px/deg) is {plan.shortfall:.3g}x "
        f"too coarse for this {'film' if plan.frames > 1 else 'view'} at its worst ({where}yaw {yaw:.1f}°, "
        f"pitch {pitch:.1f}° of the panorama needs {plan.required_density * _PER_DEGREE:.4g} px/deg), "
        "so the render is soft there; see terrell plan",
        SourceResolutionWarning,
        stacklevel=2,
    )


def warn_if_short_film(scene) -> None:
    """:func:`warn_if_short` for a scene whose source is one panorama file (read for its size only;
    recorded sources, cube-face folders and rigs are not checked)."""
    source = scene.source
    if (
        source.kind != "panorama"
        or source.path is None
        or Path(source.path).is_dir()
        or Path(source.path).suffix.lower() == ".toml"
    ):
        return
    from terrell.io.images import read_image_size

    width, _ = read_image_size(source.path)
    warn_if_short(_scene_geometries(scene), width)


# --- private helpers --------------------------------------------------------------------------------


def _views(args: argparse.Namespace) -> tuple[list[ViewGeometry], dict, str | None]:
    """The views to plan, a description of them (for the report), and the scene's panorama (the
    default source) if a scene names one."""
    if args.scene is None:
        geometry = view_of(args)
        description = {
            "beta": args.beta,
            "heading_deg": None if args.heading is None else list(args.heading),
            "look_deg": list(args.look),
            "projection": args.projection,
            "size": list(args.size),
        }
        if args.projection != "equirect":
            description["fov_deg"] = args.fov
        if args.projection == "fisheye":
            description["fisheye_model"] = args.fisheye_model
        return [geometry], description, None
    given = [
        flag for flag, changed in (
            ("--beta", args.beta != DEFAULT_BETA), ("--heading", args.heading is not None),
            ("--look", tuple(args.look) != tuple(DEFAULT_LOOK_DEG)),
            ("--fov", args.fov != DEFAULT_FOV_DEG), ("--size", tuple(args.size) != tuple(DEFAULT_SIZE)),
            ("--projection", args.projection != options.projection.default),
            ("--fisheye-model", args.fisheye_model != options.fisheye_model.default),
        ) if changed
    ]  # fmt: skip
    if given:
        raise InputError(f"--scene plans the scene's own views: drop {', '.join(given)}")
    from terrell.film.scene_file import load_scene

    scene = load_scene(args.scene)
    camera = scene.camera
    description = {"scene": str(args.scene), "projection": camera.projection, "size": list(camera.size)}
    if camera.fov is not None:
        description["fov_deg"] = math.degrees(camera.fov)
    hint = str(scene.source.path) if scene.source.kind == "panorama" and scene.source.path is not None else None
    return _scene_geometries(scene), description, hint


def _scene_geometries(scene) -> list[ViewGeometry]:
    """Every frame's view of a scene (its kinematics: :func:`terrell.film.movie.plan_frames`)."""
    from terrell.film.movie import plan_frames
    from terrell.options import fisheye_model as fisheye_option

    camera = scene.camera
    fov = camera.fov if camera.fov is not None else math.radians(DEFAULT_FOV_DEG)
    # The scene reader checked the model against the choices.
    model = cast(FisheyeModel, camera.fisheye_model or fisheye_option.default)
    return [
        view_geometry(frame.motion, _radians(frame.look_deg), projection=camera.projection,
                      size=camera.size, fov=fov, fisheye_model=model)
        for frame in plan_frames(scene)
    ]  # fmt: skip


def _source(path: str | None) -> tuple[str, tuple[int, int]] | None:
    """The source's path and size as terrell's loader makes it (a cube-face folder or a rig becomes
    an equirect: its size is the equirect's)."""
    if path is None:
        return None
    from terrell.sources import load_panorama

    panorama = load_panorama(path)
    return path, (int(panorama.width), int(panorama.height))


def _camera(args: argparse.Namespace) -> ShotCamera:
    """The head's camera from --focal-mm, --sensor, --sensor-px and --portrait."""
    sensor_mm = _sensor(args.sensor)
    sensor_px = args.sensor_px
    if args.portrait:
        sensor_mm, sensor_px = sensor_mm[::-1], sensor_px[::-1]
    try:
        return ShotCamera(args.focal_mm, sensor_mm, sensor_px)
    except ValueError as exc:
        raise InputError(str(exc)) from None


def _sensor(text: str) -> tuple[float, float]:
    """A sensor's size in millimetres: ``WxH`` or a name of :data:`terrell.plan.SENSORS`."""
    name = text.strip().lower()
    if name in SENSORS:
        return SENSORS[name]
    match = re.fullmatch(r"\s*(\d+\.?\d*|\.\d+)\s*[xX×]\s*(\d+\.?\d*|\.\d+)\s*(mm)?\s*", text)
    if not match or not float(match.group(1)) > 0.0 or not float(match.group(2)) > 0.0:
        raise InputError(
            f"--sensor must be WIDTHxHEIGHT in millimetres (e.g. 36x24) or one of {', '.join(SENSORS)}, got {text!r}"
        )
    return float(match.group(1)), float(match.group(2))


def _write_shots(
    path: Path,
    camera: ShotCamera,
    overlap: float,
    detail_mm: float | None,
    plan: Plan,
    geometries: list[ViewGeometry],
    density_map,
    description: dict,
) -> dict:
    """The presets (the whole sphere with the given lens; the region that needs more with a longer
    one), written as a Papywizard file; returns what the report says of them."""
    from terrell.io.atomic import atomic_path

    needed_mm = focal_for_density(camera, plan.required_density)
    base = _grid(camera, overlap)
    lens = _lens_note(camera, overlap)
    what = f"terrell plan: {_describe(description)}; needs up to {plan.required_density * _PER_DEGREE:.4g} px/deg"
    presets = [
        Preset(
            f"terrell: whole sphere, {camera.focal_mm:g} mm",
            f"{what}. {lens} Head at yaw 0, pitch 0 = the panorama's centre column on the horizon.",
            base,
        )
    ]
    lenses = [camera]
    report: dict = {"path": str(path), "focal_mm_needed": needed_mm, "presets": []}
    if plan.required_density > camera.focal_px:
        detail = camera.with_focal(detail_mm if detail_mm is not None else math.ceil(needed_mm))
        region = dense_directions(geometries, camera.focal_px, density_map=density_map)
        shots = sweep_order(shots_seeing(detail, _grid(detail, overlap), region))
        short = (
            ""
            if detail.focal_px >= plan.required_density
            else (
                f" Still {plan.required_density / detail.focal_px:.3g}x short: {needed_mm:.0f} mm would meet the plan."
            )
        )
        presets.append(Preset(
            f"terrell: detail, {detail.focal_mm:g} mm", f"{what}. {_lens_note(detail, overlap)} Only the region where "
            f"{camera.focal_mm:g} mm is not enough; change the lens, same head position.{short}", shots))  # fmt: skip
        lenses.append(detail)
    text = papywizard_xml(presets)
    with atomic_path(path) as temporary:
        temporary.write_text(text, encoding="utf-8")
    for preset, lens_camera in zip(presets, lenses, strict=True):
        report["presets"].append({"name": preset.name, "focal_mm": lens_camera.focal_mm, "shots": len(preset.shots),
                                  "px_per_deg": lens_camera.focal_px * _PER_DEGREE})  # fmt: skip
    return report


def _grid(camera: ShotCamera, overlap: float):
    """The lens's shots over the whole sphere, refused past :data:`_MAX_GRID_SHOTS`."""
    half_x, half_y = camera.half_angles
    estimate = 4.0 * math.pi / (4.0 * math.tan(half_x * (1.0 - overlap)) * math.tan(half_y * (1.0 - overlap)))
    if estimate > _MAX_GRID_SHOTS:
        raise InputError(
            f"a {camera.focal_mm:g} mm lens on this camera would need about {estimate:.3g} shots over the sphere "
            f"(more than {_MAX_GRID_SHOTS}); give a shorter --detail-focal-mm, or plan a smaller output"
        )
    return shot_grid(camera, overlap)


def _lens_note(camera: ShotCamera, overlap: float) -> str:
    fov_x, fov_y = (2.0 * math.degrees(a) for a in camera.half_angles)
    return (f"{camera.focal_mm:g} mm on {camera.sensor_mm[0]:g}x{camera.sensor_mm[1]:g} mm, "
            f"{camera.sensor_px[0]}x{camera.sensor_px[1]} px ({fov_x:.1f}x{fov_y:.1f} deg): "
            f"{camera.focal_px * _PER_DEGREE:.4g} px/deg, {overlap:.0%} overlap.")  # fmt: skip


def _radians(angles_deg: tuple[float, float, float]) -> tuple[float, float, float]:
    """(yaw, pitch, roll) in radians of the same in degrees."""
    yaw, pitch, roll = angles_deg
    return math.radians(yaw), math.radians(pitch), math.radians(roll)


def _centre_density(geometry: ViewGeometry) -> float:
    """The requirement at the view's centre: its principal point (equirect: the look direction)."""
    if geometry.projection == "equirect":
        ray = (0.0, 0.0, 1.0)
    else:
        rays, _ = pixel_rays(geometry, geometry.intrinsics[2], geometry.intrinsics[3])
        ray = tuple(rays)
    density, _ = required_along(geometry, ray)
    return float(density)


def _worst(plan: Plan) -> dict:
    yaw, pitch = (math.degrees(a) for a in plan.worst_yaw_pitch)
    return {"yaw_deg": yaw, "pitch_deg": pitch, "frame": plan.worst_frame}


def _equirect_size(density: float) -> tuple[int, int]:
    """The smallest equirect (even height, width twice it) with ``density`` pixels per radian."""
    height = 2 * math.ceil(0.5 * math.pi * density) if math.isfinite(density) else 0
    return 2 * height, height


def _describe(description: dict) -> str:
    if "scene" in description:
        return f"scene {description['scene']}"
    heading = (
        ""
        if description["heading_deg"] is None
        else f", heading {','.join(f'{a:g}' for a in description['heading_deg'])}"
    )
    fov = f" {description['fov_deg']:g}°" if "fov_deg" in description else ""
    size = "x".join(map(str, description["size"]))
    look = ",".join(f"{a:g}" for a in description["look_deg"])
    return f"beta {description['beta']:g}, look {look}{heading}, {description['projection']}{fov} {size}"


def _text(report: dict) -> str:
    """The report as the lines ``terrell plan`` prints."""
    frames = report["frames"]
    worst = report["worst"]
    width, height = report["equirect_needed"]
    where = f" (frame {worst['frame']})" if frames > 1 else ""
    lines = [
        f"view:      {_describe(report['view'])}" + (f", {frames} frames" if frames > 1 else ""),
        f"required:  {report['required_px_per_deg']:.4g} px/deg at yaw {worst['yaw_deg']:.1f}°, "
        f"pitch {worst['pitch_deg']:.1f}° of the panorama{where}; "
        f"{report['centre_px_per_deg']:.4g} px/deg at the centre of the view",
        f"           an equirect of {width}x{height} holds that everywhere",
    ]
    if "source" in report:
        whose = "frames'" if frames > 1 else "view's"
        sw, sh = report["source"]["size"]
        lines += [
            f"source:    {report['source']['path']}: {sw}x{sh}, {report['source_px_per_deg']:.4g} px/deg",
            f"shortfall: {report['shortfall']:.3g}x at the worst direction; "
            f"short on {report['short_fraction']:.1%} of the {whose} pixels, "
            f"by more than 2x on {report['short_fraction_2x']:.1%}",
        ]
    if "map" in report:
        lines.append(f"wrote {report['map']}")
    if "papywizard" in report:
        shots = report["papywizard"]
        for preset in shots["presets"]:
            lines.append(f"shots:     {preset['name']}: {preset['shots']} shots, {preset['px_per_deg']:.4g} px/deg")
        lines.append(
            f"           the plan needs a {shots['focal_mm_needed']:.0f} mm lens on this camera (or longer) "
            "where it needs most"
        )
        lines.append(f"wrote {shots['path']}")
    return "\n".join(lines)


def _check_writable(path: Path, extensions: tuple[str, ...]) -> None:
    """An OutputError now, before any work, if ``path`` cannot be written or has the wrong extension."""
    if path.suffix.lower() not in extensions:
        raise OutputError(f"cannot write '{path}': use one of {', '.join(extensions)}")
    check_output_place(path)
