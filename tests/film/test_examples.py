"""The example scenes in examples/ parse, point at data that ships in the repository, and render.

Each example's full film takes minutes; here every scene is validated, its kinematics checked, and
its first, middle and last frames rendered small through the film renderer's own frame plan.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from tolerances import ROUNDOFF

import terrell
from terrell.constants import REC709_LUMA
from terrell.film import load_scene
from terrell.film.movie import plan_frames
from terrell.options import AUTO_EXPOSURE_KEY, LOG_AVERAGE_DELTA

#: Stops by which the float32 preview's log-average and a float64 one may differ (1e-6 relative).
EV_ROUNDOFF = 1e-5
#: The one-g flight's proper time, quoted as 6.69 years: a unit in its last decimal.
QUOTED_YEARS_ATOL = 0.01
#: The first frame's yaw, interpolated from the keyframes, in degrees: float64 rounding of the angle's
#: arithmetic (degrees ↔ radians), far below.
LOOK_DEG_ATOL = 1e-9

EXAMPLES = sorted((Path(__file__).resolve().parents[2] / "examples").glob("*.toml"))


def test_the_five_examples_are_there():
    assert [p.name for p in EXAMPLES] == [
        "milky-way-cruise.toml",
        "one-g-milky-way.toml",
        "one-g-sky-to-gamma-1000.toml",
        "summit-flight-360.toml",
        "summit-flight.toml",
    ]


#: The examples with a photograph (the sky-only one has none).
PHOTO_EXAMPLES = [p for p in EXAMPLES if p.name != "one-g-sky-to-gamma-1000.toml"]


def test_the_one_g_flight_reaches_gamma_500_in_years_shown_in_seconds():
    # 1 g from rest: η = gτ/c, so γ = cosh(gτ/c) ≈ 500 after 6.7 years, shown as 20 s of film.
    scene = load_scene(EXAMPLES[1])
    plans = plan_frames(scene)
    c, g = 299_792_458.0, 9.80665
    assert len(plans) == 600 and len(plans) / scene.film.fps == pytest.approx(20.0)
    assert plans[-1].gamma == pytest.approx(math.cosh(g * plans[-1].tau_s / c), rel=ROUNDOFF)
    assert 490.0 < plans[-1].gamma < 510.0 and plans[-1].tau_s / 3.15576e7 == pytest.approx(6.69, abs=QUOTED_YEARS_ATOL)
    assert scene.sky is not None and scene.sky.stars and scene.sky.cmb and scene.sky.frame == "galactic"


@pytest.mark.parametrize("path", PHOTO_EXAMPLES, ids=lambda p: p.stem)
def test_example_parses_and_its_data_ships(path):
    scene = load_scene(path)
    assert scene.source.path.is_file(), scene.source.path
    # The data is inside the repository, with its attribution beside it.
    repo = path.parents[1]
    assert scene.source.path.resolve().is_relative_to(repo)
    notice = scene.source.path.parent / "NOTICE.md"
    assert notice.is_file() and scene.source.path.name in notice.read_text(encoding="utf-8")
    assert scene.camera.size[1] == 720 and scene.output.format == "mp4"


@pytest.mark.parametrize("path", PHOTO_EXAMPLES, ids=lambda p: p.stem)
def test_example_frames_render(path):
    scene = load_scene(path)
    plans = plan_frames(scene)
    panorama = terrell.load_panorama(scene.source.path)
    # The view at the size automatic exposure measures (long side 256 px), so its rule can be checked
    # on the very pixels it sees: the exposure maps their log-average luminance to the key 0.18
    # (Reinhard et al. 2002, Eq. 1).
    size = (256, 128) if scene.camera.projection == "equirect" else (256, 144)
    for plan in (plans[0], plans[len(plans) // 2], plans[-1]):
        fields = dict(
            beta=plan.velocity, look_deg=plan.look_deg, projection=scene.camera.projection, effects=scene.colour.effects
        )
        linear = terrell.render(panorama, size=size, encoding="linear", **fields).astype(np.float64)
        log_average = math.exp(np.mean(np.log(LOG_AVERAGE_DELTA + linear @ np.array(REC709_LUMA))))
        ev = terrell.auto_exposure_ev(panorama, aspect=size[0] / size[1], **fields)
        assert ev == pytest.approx(math.log2(AUTO_EXPOSURE_KEY / log_average), abs=EV_ROUNDOFF), plan


def test_summit_flight_reaches_beta_0_99_in_ten_seconds():
    scene = load_scene(next(p for p in EXAMPLES if p.stem == "summit-flight"))
    plans = plan_frames(scene)
    alpha = scene.motion.proper_acceleration_m_s2
    assert math.tanh(alpha * 10.0 / scene.speed_of_light_m_s) == pytest.approx(0.99, rel=ROUNDOFF)
    assert plans[-1].beta == pytest.approx(math.tanh(alpha * plans[-1].tau_s / scene.speed_of_light_m_s), rel=ROUNDOFF)


def test_milky_way_cruise_turns():
    plans = plan_frames(load_scene(next(p for p in EXAMPLES if p.stem == "milky-way-cruise")))
    assert plans[0].look_deg[0] == pytest.approx(0.0, abs=LOOK_DEG_ATOL)
    assert plans[-1].look_deg[0] == pytest.approx(120.0) and plans[-1].look_deg[1] == pytest.approx(20.0)
    assert all(p.beta == 0.9 for p in plans)


def test_the_sky_alone_reaches_gamma_1000():
    # No photograph: stars and the CMB, exact at any rapidity, to γ ≈ 1000 after 7.4 years at 1 g.
    scene = load_scene(EXAMPLES[2])
    plans = plan_frames(scene)
    assert scene.source.kind == "sky-only" and scene.sky is not None and scene.sky.stars and scene.sky.cmb
    assert len(plans) == 600 and 990.0 < plans[-1].gamma < 1020.0
