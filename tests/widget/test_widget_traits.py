"""The notebook widget at the model level: its traits are the view's (terrell.render's names and
checks), they sync both ways through the widget's comm messages, the page's files are the site's,
and screenshot() returns the frame the page sent back for the traits as they are. No browser: the
comm is recorded (what the kernel would send) and fed (what the page would send)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from tolerances import FEW_ULPS

import terrell
from terrell import options
from terrell.viewer.site import SITE_JSON
from terrell.widget import DEFAULT_WIDGET_SIZE, STATE_NAMES, Viewer, ViewerValueError
from terrell.widget.bundle import BundleError, bundle, widget_module


@pytest.fixture(scope="module")
def panorama():
    """A small float panorama (sent as its levels)."""
    rng = np.random.default_rng(3)
    return terrell.Panorama(rng.random((32, 64, 3), dtype=np.float32))


class Comm:
    """A widget's comm: what the kernel sends (recorded) and what the page sends (fed in)."""

    def __init__(self, widget: Viewer) -> None:
        self.widget = widget
        self.sent: list[tuple[dict, list]] = []
        widget._send = lambda msg, buffers=None: self.sent.append((msg, list(buffers or [])))

    def updates(self) -> dict:
        """The state updates sent since the last call, merged."""
        state = {}
        for msg, _ in self.sent:
            if msg.get("method") in ("update", "echo_update"):
                state.update(json.loads(json.dumps(msg["state"])))  # as the comm sends it
        self.sent.clear()
        return state

    def customs(self) -> list[tuple[dict, list]]:
        out = [(msg["content"], buffers) for msg, buffers in self.sent if msg.get("method") == "custom"]
        self.sent.clear()
        return out

    def page_sets(self, **state) -> None:
        """The page changed traits (a drag, the wheel): an update message, as the frontend sends it."""
        self.widget._handle_msg(
            {"content": {"data": {"method": "update", "state": state, "buffer_paths": []}}, "buffers": []}
        )

    def page_says(self, content: dict, buffers: list | None = None) -> None:
        self.widget._handle_msg(
            {"content": {"data": {"method": "custom", "content": content}}, "buffers": buffers or []}
        )


# --- the traits ------------------------------------------------------------------------------------


def test_defaults_are_the_views(panorama):
    w = Viewer(panorama)
    view = terrell.View()
    assert w.beta == view.beta == 0.0 and w.rapidity == 0.0
    assert w.look_deg == view.look_deg and w.heading_deg is view.heading_deg is None and w.fov_deg == view.fov_deg
    assert (w.projection, w.effects, w.spectrum) == (view.projection, view.effects, view.spectrum)
    assert (w.exposure_ev, w.tonemap) == (options.DEFAULT_EXPOSURE_EV, options.tonemap.default)
    assert (w.stars, w.magnitude_limit, w.cmb, w.sky_frame) == (False, None, False, options.SKY_FRAMES[0])
    assert w.size == DEFAULT_WIDGET_SIZE


def test_the_constructor_takes_the_views_names(panorama):
    w = Viewer(panorama, beta=0.9, heading_deg=(30, 10), look_deg=(-20, 5, 0), fov_deg=60, projection="perspective",
               effects="full", spectrum="sigmoid", exposure_ev="auto", tonemap="aces", stars=True, magnitude_limit=6,
               cmb=True, sky_frame="galactic", size=(320, 180))  # fmt: skip
    assert (w.beta, w.heading_deg, w.look_deg, w.fov_deg) == (0.9, (30.0, 10.0), (-20.0, 5.0, 0.0), 60.0)
    assert (w.effects, w.spectrum, w.exposure_ev, w.tonemap) == ("full", "sigmoid", "auto", "aces")
    assert (w.stars, w.magnitude_limit, w.cmb, w.sky_frame, w.size) == (True, 6.0, True, "galactic", (320, 180))
    # A fisheye's wide field, whichever keyword comes first (the checks run once all are set).
    assert Viewer(panorama, fov_deg=200, projection="fisheye").fov_deg == 200.0
    # What the widget shows is terrell.render's call of the same names.
    kwargs = Viewer(panorama, beta=0.5, look_deg=(10, 0, 0)).render_kwargs()
    assert kwargs["beta"] == 0.5 and kwargs["look_deg"] == (10.0, 0.0, 0.0) and kwargs["size"] == DEFAULT_WIDGET_SIZE


def test_unknown_names_are_refused(panorama):
    with pytest.raises(TypeError, match="unexpected keyword argument.*look\\b"):
        Viewer(panorama, look=(0, 0, 0))
    with pytest.raises(TypeError, match="beta or rapidity"):
        Viewer(panorama, beta=0.5, rapidity=1.0)


def test_rapidity_and_beta_follow_each_other(panorama):
    w = Viewer(panorama, rapidity=2.0)
    assert w.beta == math.tanh(2.0)
    w.beta = 0.6
    assert w.rapidity == pytest.approx(math.atanh(0.6), rel=FEW_ULPS)
    w.rapidity = 0.0
    assert w.beta == 0.0


BAD_VALUES = [
    ("beta", 1.5, "beta must satisfy |beta| < 1"),
    ("beta", -0.1, "beta must be in [0, 0.999999]"),
    ("beta", 0.9999999, "the viewer's top speed"),
    ("rapidity", 8.0, "rapidity must be in [0, 7.25"),
    ("look_deg", (0, 100, 0), "look_deg pitch must be in [-90, 90] degrees, got 100"),
    ("look_deg", (0, math.nan, 0), "look_deg must be 3 finite angles"),
    ("heading_deg", (0, -91), "heading_deg pitch must be in [-90, 90]"),
    ("fov_deg", 180, "perspective fov must be in (0°, 180°), got 180°"),
    ("effects", "relativity", "effects must be one of geometry, searchlight, doppler, full, got 'relativity'"),
    ("spectrum", "rgb", "spectrum must be one of dominant-wavelength, primaries, gaussian, fourier, sigmoid"),
    ("tonemap", "filmic", "tonemap must be one of clip, reinhard, aces"),
    ("projection", "mercator", "projection must be one of perspective, equirect, fisheye"),
    ("exposure_ev", "bright", "exposure_ev must be a number of stops or 'auto', got 'bright'"),
    ("exposure_ev", 2000.0, "exposure_ev must be within ±1000 stops"),
    ("magnitude_limit", math.inf, "magnitude_limit must be finite"),
    ("sky_frame", "ecliptic", "sky_frame must be one of icrs, galactic, got 'ecliptic'"),
    ("size", (0, 10), "size must be whole pixels, each side in 1..32768"),
]


@pytest.mark.parametrize(("name", "value", "message"), BAD_VALUES, ids=[f"{n}={v}" for n, v, _ in BAD_VALUES])
def test_bad_values_are_refused_in_one_line(panorama, name, value, message):
    w = Viewer(panorama, beta=0.5)
    before = getattr(w, name)
    with pytest.raises(ViewerValueError) as caught:
        setattr(w, name, value)
    text = str(caught.value)
    assert message in text and "\n" not in text, text
    assert isinstance(caught.value, ValueError)  # as every check of terrell raises
    assert getattr(w, name) == before or (isinstance(before, float) and math.isnan(before))
    # The constructor refuses it the same way.
    with pytest.raises(ViewerValueError, match=None):
        Viewer(panorama, **{name: value})


# --- sync, both ways ---------------------------------------------------------------------------------


def test_python_changes_reach_the_page(panorama):
    w = Viewer(panorama)
    comm = Comm(w)
    w.beta = 0.9
    w.look_deg = (90, 0, 0)
    w.heading_deg = (0, 0)
    w.effects = "full"
    w.exposure_ev = "auto"
    w.stars = True
    assert comm.updates() == {"beta": 0.9, "look_deg": [90.0, 0.0, 0.0], "heading_deg": [0.0, 0.0], "effects": "full",
                              "exposure_ev": "auto", "stars": True}  # fmt: skip
    # Rapidity is beta's twin in Python: the page hears beta.
    w.rapidity = 1.0
    assert comm.updates() == {"beta": math.tanh(1.0)}
    # The page's names of every synced view trait are sent with the widget's state.
    state = w.get_state()
    assert state["_state_names"] == STATE_NAMES and set(STATE_NAMES) <= set(state)
    assert all(name in state for name in ("stars", "magnitude_limit", "size", "_esm"))


def test_page_changes_reach_python(panorama):
    w = Viewer(panorama, beta=0.5)
    comm = Comm(w)
    seen = []
    w.observe(lambda change: seen.append((change["name"], change["new"])), names=["look_deg", "fov_deg", "rapidity"])
    comm.page_sets(look_deg=[20.5, -5.0, 0.0])  # a drag
    comm.page_sets(fov_deg=75.0)  # the wheel
    comm.page_sets(beta=0.9)
    assert (w.look_deg, w.fov_deg, w.beta) == ((20.5, -5.0, 0.0), 75.0, 0.9)
    assert w.rapidity == pytest.approx(math.atanh(0.9), rel=FEW_ULPS)
    assert ("look_deg", (20.5, -5.0, 0.0)) in seen and ("fov_deg", 75.0) in seen


def test_the_page_reads_the_sites_files(panorama):
    w = Viewer(panorama)
    comm = Comm(w)
    comm.page_says({"kind": "fetch", "key": "view-1", "id": 7, "path": SITE_JSON})
    [(reply, buffers)] = comm.customs()
    assert reply == {"kind": "file", "key": "view-1", "id": 7, "status": 200}
    description = json.loads(bytes(buffers[0]))
    assert description["panorama"]["width"] == 64 and description["format"] == terrell.viewer.site.SITE_FORMAT
    level = description["panorama"]["levels"][0]
    comm.page_says({"kind": "fetch", "key": "view-1", "id": 8, "path": level["url"]})
    [(reply, buffers)] = comm.customs()
    assert reply["status"] == 200 and len(bytes(buffers[0])) == level["length"]
    comm.page_says({"kind": "fetch", "key": "view-1", "id": 9, "path": "../../etc/passwd"})
    [(reply, buffers)] = comm.customs()
    assert reply["status"] == 404 and buffers == []


def test_screenshot_is_the_frame_of_the_traits_as_they_are(panorama):
    w = Viewer(panorama, size=(4, 2))
    comm = Comm(w)
    with pytest.raises(RuntimeError, match="drawn no frame yet"):
        w.screenshot()
    rgba = np.arange(2 * 4 * 4, dtype=np.uint8).reshape(2, 4, 4)
    traits = json.loads(json.dumps(w._drawn_traits()))
    comm.page_says({"kind": "frame", "width": 4, "height": 2, "traits": traits}, [memoryview(rgba.tobytes())])
    shot = w.screenshot()
    assert shot.dtype == np.uint8 and shot.shape == (2, 4, 3)
    np.testing.assert_array_equal(shot, rgba[:, :, :3])
    w.beta = 0.5  # not drawn yet
    with pytest.raises(RuntimeError, match="has not drawn the view as it is now"):
        w.screenshot()


# --- the bundle --------------------------------------------------------------------------------------


def test_the_bundle_holds_the_viewers_own_modules():
    module = widget_module()
    static = terrell.viewer.site.STATIC_DIR
    for name in ("state.js", "renderer.js", "site.js", "tiles.js", "mips.js"):
        body = (static / name).read_text(encoding="utf-8").splitlines()
        # Their lines, as they are (but the import and export keywords).
        kept = [line for line in body if not line.startswith(("import", "export", "  ", "}")) and line.strip()]
        assert all(line in module for line in kept[:20]), name
    for shader in (static / "shaders").glob("*.glsl"):
        assert json.dumps(shader.name) in module
    assert module.count("export default") == 1


def test_the_bundler_inlines_imports_and_exports():
    files = {
        "a.js": (
            'import { b as bee, c } from "./b.js";\nexport const A = bee + c;\n'
            "export function f() { return A; }\nexport { bee };\n"
        ),
        "b.js": "export const b = 1;\nexport const c = 2;\n",
    }
    text = bundle('import { A, f, bee } from "./a.js";\nexport default { A, f, bee };\n', files.__getitem__)
    assert text.index("__terrell_b_js = ") < text.index("__terrell_a_js = ")
    assert "const { b: bee, c } = __terrell_b_js;" in text and "return { A, f, bee };" in text


@pytest.mark.parametrize("source", [
    "export let x = 1;\n",
    'import x from "./b.js";\n',
    'const m = import("./b.js");\n',
    "export default 3;\n",
])  # fmt: skip
def test_the_bundler_refuses_what_it_does_not_know(source):
    files = {"a.js": source, "b.js": "export const b = 1;\n"}
    with pytest.raises(BundleError, match="a.js:1: the widget's bundler cannot inline"):
        bundle('import { a } from "./a.js";\n', files.__getitem__)


def test_the_bundler_refuses_cycles_and_missing_modules():
    files = {
        "a.js": 'import { b } from "./b.js";\nexport const a = 1;\n',
        "b.js": 'import { a } from "./a.js";\nexport const b = 1;\n',
    }
    with pytest.raises(BundleError, match="import cycle: entry.js → a.js → b.js → a.js"):
        bundle('import { a } from "./a.js";\n', files.__getitem__)
    with pytest.raises(BundleError, match="imports ./c.js, which cannot be read"):
        bundle('import { c } from "./c.js";\n', {}.__getitem__)
