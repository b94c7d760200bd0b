"""terrell.options is the one source of every option (docs/design.md §8): its checks, and that the
renderer, the command line, the scene reader and the viewer all take their choices and defaults
from it."""

from __future__ import annotations

import dataclasses
import inspect
import math

import pytest

import terrell
from terrell import options
from terrell.cli.main import build_parser
from terrell.constants import CMF_RANGE_NM
from terrell.film.scene_file import parse_scene
from terrell.projections.camera import projection_code

CHOICES = [
    options.effects,
    options.spectrum,
    options.tonemap,
    options.projection,
    options.fisheye_model,
    options.sampling,
    options.viewer_sampling,
    options.auto_exposure,
    options.encoding,
]


@pytest.mark.parametrize("option", CHOICES, ids=lambda o: o.name)
def test_each_choice_is_complete(option):
    assert option.default in option.choices
    assert set(option.descriptions) == set(option.choices)
    assert all(text.strip() for text in option.descriptions.values())
    if option.codes is not None:
        # One distinct small integer per choice: the compiled loops and the shader branch on them.
        assert set(option.codes) == set(option.choices)
        assert sorted(option.codes.values()) == list(range(len(option.choices)))
    assert option.check(option.default) == option.default
    with pytest.raises(ValueError, match=rf"^{option.name} must be one of .*, got 'bogus'$"):
        option.check("bogus")


def test_the_viewer_filters_are_the_renderers_and_the_gpus():
    assert options.viewer_sampling.choices == (*options.sampling.choices, "gpu")
    assert {k: v for k, v in options.viewer_sampling.codes.items() if k != "gpu"} == options.sampling.codes


def test_projection_codes_are_the_compiled_loops():
    assert projection_code("perspective") == options.PROJECTION_CODES["perspective"]
    assert projection_code("equirect") == options.PROJECTION_CODES["equirect"]
    for model in options.FISHEYE_MODELS:
        assert projection_code("fisheye", model) == options.PROJECTION_CODES[f"fisheye-{model}"]


@pytest.mark.parametrize(
    "check, args, message",
    [
        (options.check_int, ("supersample", 0, 1, 16), r"supersample must be an integer in 1\.\.16, got 0"),
        (options.check_int, ("supersample", 2.5, 1, 16), r"supersample must be an integer in 1\.\.16, got 2\.5"),
        (options.check_int, ("supersample", True, 1, 16), r"supersample must be an integer in 1\.\.16, got True"),
        (options.check_finite, ("fov_deg", "x"), r"fov_deg must be a number, got 'x'"),
        (options.check_finite, ("fov_deg", math.inf), r"fov_deg must be finite, got inf"),
        (options.check_speed, ("beta", 1.0), r"\|beta\| < 1 .*, got 1\.0"),
        (options.check_speed, ("beta", -1.5), r"\|beta\| < 1 .*, got -1\.5"),
        (options.check_angles, ("look_deg", (0, 0), 3), r"look_deg must be 3 finite angles in degrees, got \(0, 0\)"),
        (options.check_angles, ("look_deg", (0, 91, 0), 3), r"look_deg pitch must be in \[-90, 90\] degrees, got 91"),
        (options.check_size, ((0, 10),), r"each side in 1\.\.32768, got \(0, 10\)"),
        (options.check_size, ((10.5, 10),), r"whole pixels.*, got \(10\.5, 10\)"),
        (options.check_exposure, (1001,), r"within ±1000 stops, got 1001"),
        (options.check_band, ((400, 900),), r"0 < min ≤ 360 nm and max ≥ 830 nm.*, got \(400, 900\)"),
        (options.check_band, ((300, 800),), r"max ≥ 830 nm.*, got \(300, 800\)"),
        (options.check_fov, ("perspective", 180.0), r"perspective fov must be in \(0°, 180°\), got 180°"),
        (options.check_fov, ("fisheye", 361.0), r"fisheye fov must be in \(0°, 360°\], got 361°"),
    ],
)
def test_checks_name_what_was_expected_and_what_came(check, args, message):
    with pytest.raises(ValueError, match=message):
        check(*args)


def test_checks_accept_the_edges_of_their_ranges():
    assert options.check_int("max_aniso", 64, *options.MAX_ANISO_RANGE) == 64
    assert options.check_speed("beta", -0.999999) == -0.999999
    assert options.check_angles("heading_deg", (720.0, -90.0), 2) == (720.0, -90.0)
    assert options.check_size((options.MAX_OUTPUT_SIDE, 1)) == (options.MAX_OUTPUT_SIDE, 1)
    assert options.check_exposure(-options.MAX_EXPOSURE_EV) == -1000.0
    # The band must cover the CMFs' range exactly: its ends are allowed.
    assert options.check_band(CMF_RANGE_NM) == CMF_RANGE_NM
    assert options.check_fov("fisheye", 360.0) == 360.0
    assert options.check_fov("equirect", 1e6) == 1e6  # ignored: equirect shows the whole sphere


def test_render_and_view_defaults_are_the_options():
    view = terrell.View()
    assert (view.projection, view.fisheye_model, view.effects, view.spectrum, view.sampling) == (
        options.projection.default,
        options.fisheye_model.default,
        options.effects.default,
        options.spectrum.default,
        options.sampling.default,
    )
    assert (view.fov_deg, view.look_deg, view.band_nm) == (
        options.DEFAULT_FOV_DEG,
        options.DEFAULT_LOOK_DEG,
        options.DEFAULT_BAND_NM,
    )
    assert (view.supersample, view.max_aniso) == (options.DEFAULT_SUPERSAMPLE, options.DEFAULT_MAX_ANISO)
    # render() has the view's fields as parameters, with the same defaults.
    parameters = inspect.signature(terrell.render).parameters
    for f in dataclasses.fields(terrell.View):
        if f.init and f.name != "beta":
            assert parameters[f.name].default == f.default, f.name
    assert parameters["size"].default == options.DEFAULT_SIZE
    assert parameters["tonemap"].default == options.tonemap.default
    assert parameters["auto_exposure"].default == options.auto_exposure.default
    assert parameters["encoding"].default == options.encoding.default


def test_command_line_choices_and_defaults_are_the_options():
    parser = build_parser()
    args = parser.parse_args(["render", "in.jpg", "-o", "out.png"])
    for option in (
        options.effects,
        options.spectrum,
        options.tonemap,
        options.projection,
        options.fisheye_model,
        options.sampling,
        options.auto_exposure,
    ):
        assert getattr(args, option.name) == option.default, option.name
    assert (args.beta, args.fov, args.size, args.look) == (
        options.DEFAULT_BETA,
        options.DEFAULT_FOV_DEG,
        options.DEFAULT_SIZE,
        options.DEFAULT_LOOK_DEG,
    )
    assert (args.band, args.exposure, args.supersample) == (options.DEFAULT_BAND_NM, options.DEFAULT_EXPOSURE_EV, 1)
    # Every choice of the options is accepted, and nothing else.
    for choice in options.spectrum.choices:
        assert parser.parse_args(["render", "in.jpg", "-o", "out.png", "--spectrum", choice]).spectrum == choice


def test_scene_defaults_are_the_options():
    scene = parse_scene(
        {
            "source": {"panorama": "p.jpg"},
            "motion": {"kind": "uniform", "beta": 0.5},
            "film": {"duration_s": 1.0},
            "output": {"path": "out.mp4"},
            "colour": {"effects": "full"},
        },
        "/scenes",
    )
    assert (scene.camera.projection, scene.camera.sampling, scene.camera.size) == (
        options.projection.default,
        options.sampling.default,
        options.DEFAULT_SIZE,
    )
    assert scene.camera.fov == pytest.approx(math.radians(options.DEFAULT_FOV_DEG))
    assert scene.camera.supersample == options.DEFAULT_SUPERSAMPLE
    assert (scene.colour.spectrum, scene.colour.band_nm, scene.colour.tonemap) == (
        options.spectrum.default,
        options.DEFAULT_BAND_NM,
        options.tonemap.default,
    )
    assert scene.colour.exposure_ev == options.DEFAULT_EXPOSURE_EV


def test_the_viewers_copy_is_json_and_complete():
    sent = options.viewer_options()
    assert set(sent["menus"]) == {"effects", "spectrum", "tonemap", "projection", "sampling"}
    assert sent["menus"]["sampling"]["choices"] == list(options.viewer_sampling.choices)
    assert sent["radiance_power"] == options.RADIANCE_POWER
    assert sent["codes"]["colour"] == options.COLOUR_CODES
    lo, hi = sent["fov_range_deg"]["perspective"]
    assert 0.0 < lo and hi < options.MAX_FOV_DEG["perspective"]
    assert sent["fov_range_deg"]["fisheye"][1] == options.MAX_FOV_DEG["fisheye"]
