"""The local web server of ``terrell view``: routes, the bytes it sends, and its security rules.

Servers run in a thread on a free port of 127.0.0.1 with a static directory made here (the real page
is tested elsewhere). Requests are written by hand on a raw socket, so that the Host header, the
request target and the body are exactly what each test says (http.client would fix some of them).
Panoramas are tiny (64×32), so the module runs in a few seconds.
"""

from __future__ import annotations

import http.client
import json
import math
import re
import signal
import socket
import subprocess
import sys
import threading
import time
import types
from pathlib import Path

import colour
import cv2
import numpy as np
import pytest
from loopback import running
from site_files import assembled_log_table, decoded_file
from tolerances import FEW_ULPS, ROUNDOFF

import terrell
import terrell.constants
import terrell.options
import terrell.sky.celestial
from terrell.cli.main import main
from terrell.colour.blackbody import planck_table
from terrell.colour.models import SPECTRA
from terrell.colour.shift_tables import ColourShift
from terrell.constants import CMB_TEMPERATURE_K
from terrell.physics.boost import Velocity
from terrell.render.stars import STAR_PSF_RADIUS_PX, STAR_PSF_SIGMA_PX
from terrell.sampling.mipmap import VIRTUAL_LEVEL_BYTES
from terrell.sky import StarField
from terrell.sky.photometry import V_EFFECTIVE_NM, V_ZERO_POINT_W_M2_NM
from terrell.viewer import launch as launch_module
from terrell.viewer.payloads import SITE_FORMAT, curve_constants, tile_constants
from terrell.viewer.server import ViewerServer
from terrell.viewer.site import STATIC_DIR

CSP = "default-src 'self'; img-src 'self' blob: data:; style-src 'self' 'unsafe-inline'"
STATIC_FILES = {
    "index.html": b"<!doctype html><title>test viewer</title>",
    "a.js": b"export const a = 1;\n",
    "shaders/x.glsl": b"void main() {}\n",
    "style.css": b"body { margin: 0 }\n",
    "icon.png": b"\x89PNG\r\n\x1a\nnot really",
    "img/logo.svg": b"<svg xmlns='http://www.w3.org/2000/svg'/>",
    "data.json": b'{"a": 1}',
}
CONTENT_TYPES = {
    "index.html": "text/html; charset=utf-8",
    "a.js": "text/javascript; charset=utf-8",
    "shaders/x.glsl": "text/plain; charset=utf-8",
    "style.css": "text/css; charset=utf-8",
    "icon.png": "image/png",
    "img/logo.svg": "image/svg+xml; charset=utf-8",
    "data.json": "application/json; charset=utf-8",
}


#: How long a test waits for an answer: a colour table file takes a fraction of a second to make, but
#: the sigmoid's first, with its compile on a cold cache and two busy cores, more than 10 s.
ANSWER_TIMEOUT_S = 120

#: A level served as half floats against the float32 pyramid: 11 significant bits, relative error at most
#: 2⁻¹¹ = 4.9e-4.
HALF_FLOAT_RTOL = 1e-3
#: Values below half's normal range (6.1e-5) round to its subnormals, spaced 6e-8 apart.
HALF_SUBNORMAL_ATOL = 1e-7


# --- helpers -------------------------------------------------------------------------------------


def request(server, method: str, target: str, *, host: str | None = "", headers=(), body: bytes = b"", send_body=True):
    """(status, headers, body) of one request; ``host=""`` sends the right Host, None sends none."""
    if host == "":
        host = f"127.0.0.1:{server.port}"
    lines = [f"{method} {target} HTTP/1.1"]
    if host is not None:
        lines.append(f"Host: {host}")
    lines += [f"{k}: {v}" for k, v in headers]
    if body and not any(k.lower() == "content-length" for k, _ in headers):
        lines.append(f"Content-Length: {len(body)}")
    lines.append("Connection: close")
    data = ("\r\n".join(lines) + "\r\n\r\n").encode("latin-1") + (body if send_body else b"")
    with socket.create_connection(("127.0.0.1", server.port), timeout=ANSWER_TIMEOUT_S) as sock:
        sock.sendall(data)
        response = http.client.HTTPResponse(sock, method=method)
        response.begin()
        content = response.read()
        return response.status, response.headers, content


def get(server, target: str, **kwargs):
    return request(server, "GET", target, **kwargs)


def get_json(server, target: str) -> dict:
    status, headers, body = get(server, target)
    assert status == 200, body
    assert headers["Content-Type"] == "application/json; charset=utf-8"
    return json.loads(body)


def png_bytes(image: np.ndarray) -> bytes:
    ok, encoded = cv2.imencode(".png", image[:, :, ::-1])
    assert ok
    return encoded.tobytes()


# --- fixtures ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def static_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("static")
    for rel, content in STATIC_FILES.items():
        (d / rel).parent.mkdir(parents=True, exist_ok=True)
        (d / rel).write_bytes(content)
    (d / ".hidden.js").write_bytes(b"secret")
    (d / "notes.py").write_bytes(b"print('not served')")
    secret = tmp_path_factory.mktemp("outside") / "secret.js"
    secret.write_bytes(b"outside")
    (d / "link.js").symlink_to(secret)
    return d


@pytest.fixture(scope="module")
def image() -> np.ndarray:
    rng = np.random.default_rng(7)
    img = rng.uniform(0.01, 4.0, (32, 64, 3)).astype(np.float32)
    img[3, 5] = 1e6  # brighter than float16 can hold: clipped to 65504
    return img


@pytest.fixture(scope="module")
def server(static_dir, image):
    with running(ViewerServer(terrell.Panorama(image), static_dir=static_dir, name="test pano")) as s:
        yield s


@pytest.fixture()
def upload_server(static_dir, image):
    with running(ViewerServer(terrell.Panorama(image), static_dir=static_dir)) as s:
        yield s


# --- static files and headers --------------------------------------------------------------------


def test_binds_to_loopback_only(server):
    assert server.server_address[0] == "127.0.0.1"
    assert server.url == f"http://127.0.0.1:{server.port}/"
    assert server.port > 0


def test_index_and_static_files_with_content_types(server):
    status, headers, body = get(server, "/")
    assert (status, body, headers["Content-Type"]) == (200, STATIC_FILES["index.html"], "text/html; charset=utf-8")
    # The page's own query string (the view's settings) is left to the page.
    assert get(server, "/?beta=0.9&spectrum=sigmoid")[2] == STATIC_FILES["index.html"]
    assert get(server, "/?from=http://x")[0] == 200
    for rel, content in STATIC_FILES.items():
        status, headers, body = get(server, f"/static/{rel}")
        assert (status, body) == (200, content), rel
        assert headers["Content-Type"] == CONTENT_TYPES[rel]
        assert int(headers["Content-Length"]) == len(content)


def test_options_script_is_terrells_options(server):
    # /static/options.js is made by the server from terrell.options, not read from the static folder:
    # the page's lists, codes and constants are the renderer's own.
    status, headers, body = get(server, "/static/options.js")
    assert status == 200 and headers["Content-Type"] == "text/javascript; charset=utf-8"
    match = re.fullmatch(rb"(//[^\n]*\n)export const OPTIONS = (.*);\n", body, flags=re.S)
    assert match, body[:200]
    sent = json.loads(match.group(2))
    sky = sent.pop("sky")
    # How the page builds mips as terrell does, and the site format it reads.
    assert sent.pop("mips") == {"virtual_level_bytes": VIRTUAL_LEVEL_BYTES}
    assert sent.pop("site_format") == SITE_FORMAT
    # How the page streams a tiled panorama (static/tiles.js).
    assert sent.pop("tiles") == tile_constants()
    # The tone curves the shader declares (the sRGB curve's constants, the ACES fit's).
    assert sent.pop("curves") == json.loads(json.dumps(curve_constants()))
    assert sent == json.loads(json.dumps(terrell.options.viewer_options()))
    # The sky's constants: terrell's own frames, splat and photometry.
    for frame in terrell.options.SKY_FRAMES:
        np.testing.assert_array_equal(sky["frames"][frame], terrell.sky.celestial.sky_to_world(frame))
    assert (sky["psf_sigma_px"], sky["psf_radius_px"]) == (STAR_PSF_SIGMA_PX, STAR_PSF_RADIUS_PX)
    assert sky["v_effective_nm"] == V_EFFECTIVE_NM and sky["log_v_zero_point"] == math.log(V_ZERO_POINT_W_M2_NM)
    assert sky["cmb_temperature_k"] == CMB_TEMPERATURE_K
    assert sent["menus"]["effects"]["choices"] == list(terrell.options.EFFECTS)
    assert sent["codes"]["sampling"] == {
        "bilinear": 0,
        "trilinear": 1,
        "anisotropic": 2,
        "bicubic": 3,
        "lanczos": 4,
        "gpu": 5,
    }
    assert sent["rec709_luma"] == list(terrell.constants.REC709_LUMA)
    assert get(server, "/static/options.js?x=1")[0] == 404


def test_the_page_copies_no_option_by_hand():
    # The viewer's own files (not the test folder above) hold no list, code or constant that
    # terrell.options or terrell.constants define: they read them from options.js.
    texts = {f.name: f.read_text(encoding="utf-8") for f in STATIC_DIR.rglob("*") if f.is_file()}
    assert {"state.js", "renderer.js", "viewer.js", "index.html", "render.frag.glsl"} <= set(texts)
    copied = [repr(f"{w}") for w in terrell.constants.REC709_LUMA]
    copied += [repr(terrell.options.AUTO_EXPOSURE_KEY), repr(terrell.options.VIEWER_MAX_BETA), "<option"]
    for option in (
        terrell.options.effects,
        terrell.options.spectrum,
        terrell.options.tonemap,
        terrell.options.projection,
    ):
        copied.append(", ".join(f'"{c}"' for c in option.choices))  # a JS array literal of the choices
    for name, text in texts.items():
        for fact in copied:
            assert fact not in text, f"{name} copies {fact} (take it from options.js)"
    assert "// TERRELL_CONSTANTS\n" in texts["render.frag.glsl"]


@pytest.mark.parametrize("site", ["cross-site", "same-site"])
def test_other_sites_pages_cannot_use_the_api(server, site):
    # Fetch Metadata: another origin's page (even on another localhost port) gets 403 from the data
    # files and the upload, before any table is made; the page itself stays reachable by a link.
    for method, target in [
        ("GET", "/data/tables/sigmoid/16.bin"),
        ("GET", "/data/site.json"),
        ("GET", "/data/sky.bin"),
        ("POST", "/api/upload"),
    ]:
        status, _, body = request(server, method, target, headers=[("Sec-Fetch-Site", site)])
        assert status == 403 and b"own page" in body, (target, status, body)
    assert get(server, "/?beta=0.9", headers=[("Sec-Fetch-Site", site)])[0] == 200
    for allowed in ("same-origin", "none"):
        assert get(server, "/data/site.json", headers=[("Sec-Fetch-Site", allowed)])[0] == 200


def test_security_headers_on_every_response(server):
    for method, target, host, expected in [
        ("GET", "/", "", 200),
        ("GET", "/static/a.js", "", 200),
        ("GET", "/data/site.json", "", 200),
        ("GET", "/data/panorama/level-0.bin", "", 200),
        ("GET", "/nothing", "", 404),
        ("GET", "/data/tables/bogus.bin", "", 404),
        ("GET", "/", "evil.com", 403),
        ("PUT", "/", "", 405),
    ]:
        status, headers, _ = request(server, method, target, host=host)
        assert status == expected, (method, target)
        assert headers["Cache-Control"] == "no-store"
        assert headers["X-Content-Type-Options"] == "nosniff"
        assert headers["Content-Security-Policy"] == CSP
        assert headers["Cross-Origin-Resource-Policy"] == "same-origin"


def test_head_is_get_without_body(server):
    for target in ("/", "/static/shaders/x.glsl", "/data/site.json", "/data/tables/primaries/8.bin"):
        _, get_headers, get_body = get(server, target)
        status, headers, body = request(server, "HEAD", target)
        assert (status, body) == (200, b"")
        assert headers["Content-Type"] == get_headers["Content-Type"]
        assert int(headers["Content-Length"]) == len(get_body)


def test_missing_static_dir_serves_a_placeholder(tmp_path, image):
    with running(ViewerServer(terrell.Panorama(image), static_dir=tmp_path / "absent")) as s:
        status, headers, body = get(s, "/")
        assert status == 200 and headers["Content-Type"] == "text/html; charset=utf-8"
        assert b"assets are missing" in body
        assert get(s, "/static/a.js")[0] == 404
        assert get(s, "/data/site.json")[0] == 200


def test_quiet_by_default(server, capfd):
    capfd.readouterr()
    for target in ("/", "/nothing", "/data/site.json"):
        get(server, target)
    get(server, "/", host="evil.com")
    assert capfd.readouterr().err == ""


# --- security ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "host",
    [
        None,
        "evil.com",
        "127.0.0.1:1",
        "localhost.evil.com:{port}",
        "evil.com:{port}",
        "127.0.0.1",
        "localhost",
        "127.0.0.2:{port}",
        "[::1]:{port}",
        "0.0.0.0:{port}",
        "127.0.0.1:{port}.evil.com",
        "",
    ],
)
def test_wrong_host_is_forbidden(server, host):
    if host == "":
        host = " "  # an empty Host header
    elif host is not None:
        host = host.format(port=server.port)
    for method, target in [
        ("GET", "/"),
        ("GET", "/static/a.js"),
        ("GET", "/data/site.json"),
        ("POST", "/api/upload"),
        ("PUT", "/"),
    ]:
        status, headers, body = request(server, method, target, host=host)
        assert status == 403, (host, method, target)
        assert headers["Content-Type"] == "text/plain; charset=utf-8"
        assert body.count(b"\n") == 1 and b"Host" in body


def test_both_loopback_names_are_accepted(server):
    assert get(server, "/", host=f"localhost:{server.port}")[0] == 200
    assert get(server, "/", host=f"LocalHost:{server.port}")[0] == 200
    assert get(server, "/", host=f"127.0.0.1:{server.port}")[0] == 200


def test_duplicate_host_header_is_forbidden(server):
    assert get(server, "/", headers=[("Host", "evil.com")])[0] == 403


@pytest.mark.parametrize(
    "target",
    [
        "/static/../server.py",
        "/static/%2e%2e/server.py",
        "/static/%2E%2E/%2E%2E/pyproject.toml",
        "/static/..%2fserver.py",
        "/static/shaders/../a.js",
        "/static/./a.js",
        "/static//etc/passwd",
        "//static/a.js",
        "/static/shaders",
        "/static/shaders/",
        "/static/a.js/",
        "/static/",
        "/static",
        "/static/shaders%2fx.glsl",
        "/static/a.js%00.png",
        "/static/a.js\x00",
        "/static/..\\server.py",
        "/static\\a.js",
        "/static/a.js?x=/../../server.py",
        "/static/a.js#frag",
        "/static/%61.js",
        "/static/A.JS",
        "/static/.hidden.js",
        "/static/notes.py",
        "/static/link.js",
        "/%2e%2e/",
        "/../",
        "/..",
        "/index.html",
        "/server.py",
        "/api/",
        "/api/upload/",
        "/api%2fupload",
        "/data/",
        "/data",
        "/data/site.json/",
        "/data/site.json?x=1",
        "/data/../static/a.js",
        "/data/panorama/level-99.bin",
        "/data/panorama/../site.json",
        "/data/tables/bogus.bin",
        "/data/tables/sigmoid/999.bin",
        "/data/uploads/1/level-0.bin",
        "/data/.site.json",
        "/data/panorama.jpg",
        "http://127.0.0.1/static/a.js",
        "*",
        "/favicon.ico",
    ],
)
def test_anything_else_is_not_found(server, target):
    status, headers, body = get(server, target)
    assert status == 404, target
    assert headers["Content-Type"] == "text/plain; charset=utf-8"
    assert body == b"not found\n"


@pytest.mark.parametrize("method", ["PUT", "DELETE", "PATCH", "OPTIONS", "TRACE", "CONNECT", "FOO"])
def test_other_methods_are_not_allowed(server, method):
    for target in ("/", "/static/a.js", "/api/upload", "/nothing"):
        status, headers, _ = request(server, method, target)
        assert status == 405, (method, target)
        assert headers["Allow"] == "GET, HEAD, POST"


def test_method_route_mismatch_is_not_allowed(server):
    assert request(server, "POST", "/data/site.json", body=b"x")[0] == 405
    assert request(server, "POST", "/data/sky.bin", body=b"x")[0] == 405
    assert request(server, "POST", "/", body=b"x")[0] == 405
    assert request(server, "POST", "/static/a.js", body=b"x")[0] == 405
    assert get(server, "/api/upload")[0] == 405


def test_malformed_request_is_a_one_line_error(server):
    with socket.create_connection(("127.0.0.1", server.port), timeout=10) as sock:
        sock.sendall(b"GET /static/a.js <script> HTTP/1.1\r\n\r\n")
        response = http.client.HTTPResponse(sock)
        response.begin()
        assert response.status == 400
        assert response.headers["Content-Security-Policy"] == CSP
        assert response.read() == b"bad request\n"


# --- the site's data files ------------------------------------------------------------------------


#: Float rounding on top of half an 8-bit code when the mips are compared in encoded terms.
SRGB8_SLACK = 1e-6


def site_json(server) -> dict:
    return get_json(server, "/data/site.json")


def data(server, url: str) -> bytes:
    status, headers, body = get(server, "/" + url)
    assert status == 200, (url, body)
    assert headers["Content-Type"] == "application/octet-stream"
    return body


def _decode_levels(server, entry: dict) -> list[np.ndarray]:
    """Linear float32 levels of a panorama entry: float16 as they are, 8-bit sRGB through
    colour-science's IEC 61966-2-1 curve (an independent decoder)."""
    out = []
    for level in entry["levels"]:
        body = decoded_file(data(server, level["url"]), level)
        assert len(body) == level["length"]
        shape = (level["height"], level["width"], 3)
        if level["format"] == "srgb8":
            codes = np.frombuffer(body, dtype=np.uint8).reshape(shape)
            out.append(colour.models.eotf_sRGB(codes / 255.0).astype(np.float32))
        else:
            out.append(np.frombuffer(body, dtype="<f2").reshape(shape).astype(np.float32))
    return out


def test_site_description(server):
    description = site_json(server)
    assert description["format"] == SITE_FORMAT
    assert description["upload"] == "api/upload" and description["defaults"] == {}
    assert set(description["tables"]) == set(SPECTRA)
    assert description["sky"] == {
        "description": "data/sky.json",
        "file": {"url": "data/sky.bin", "encoding": "raw", "element_bytes": 4},
    }


def test_panorama_levels_round_trip_in_float16(server):
    # A float panorama goes to the page as its levels, a file each, linear float16 (clipped to 65504).
    entry = site_json(server)["panorama"]
    pyramid = server.panorama.pyramid
    assert (entry["name"], entry["width"], entry["height"]) == ("test pano", 64, 32)
    assert [(lv["width"], lv["height"], lv["format"]) for lv in entry["levels"]] == [
        (int(pyramid.widths[k]), int(pyramid.heights[k]), "rgb16f-le") for k in range(pyramid.levels)
    ]
    assert [lv["url"] for lv in entry["levels"]] == [f"data/panorama/level-{k}.bin" for k in range(pyramid.levels)]
    for k, level in enumerate(_decode_levels(server, entry)):
        expected = np.minimum(pyramid.linear_level(k), 65504.0)
        np.testing.assert_allclose(level, expected, rtol=HALF_FLOAT_RTOL, atol=0)
        assert np.isfinite(level).all()


def test_a_jpeg_goes_to_the_page_as_it_is(tmp_path):
    # An 8-bit JPEG or PNG is the user's own file, byte for byte: the browser decodes it.
    path = tmp_path / "small.jpg"
    assert cv2.imwrite(str(path), np.random.default_rng(2).integers(0, 256, (16, 32, 3), dtype=np.uint8))
    with running(ViewerServer(path, static_dir=STATIC_DIR)) as s:
        entry = site_json(s)["panorama"]
        assert entry["name"] == "small.jpg" and "levels" not in entry
        assert entry["image"] == {
            "url": "data/panorama.jpg",
            "encoding": "raw",
            "element_bytes": 1,
            "length": path.stat().st_size,
        }
        status, headers, body = get(s, "/data/panorama.jpg")
        assert (status, headers["Content-Type"], body) == (200, "image/jpeg", path.read_bytes())


# --- colour tables -------------------------------------------------------------------------------


@pytest.mark.parametrize("spectrum", SPECTRA)
def test_tables_are_the_cpu_renderers(server, spectrum):
    # Whatever speed a page shows, the nodes it puts together from the site's files are the very
    # nodes of the CPU renderer's table for that speed (as float32).
    model = site_json(server)["tables"][spectrum]
    for beta in (0.0, 0.3, 0.97):
        lo, hi = Velocity.from_beta((0.0, 0.0, beta)).doppler_range
        shift = ColourShift(spectrum, doppler_min=lo, doppler_max=hi)
        assert model["code"] == shift.code
        tables = shift.tables()
        if model["arrays"]:
            body = decoded_file(data(server, model["file"]["url"]), model["file"])
            end = 0
            for entry in model["arrays"]:
                assert entry["offset"] == end
                end += entry["length"]
                dtype = "<i4" if entry["dtype"] == "i32" else "<f4"
                got = np.frombuffer(body, dtype=dtype, count=entry["length"] // 4, offset=entry["offset"]).reshape(
                    entry["shape"]
                )
                np.testing.assert_array_equal(
                    got, np.asarray(tables[entry["name"]]).astype(dtype), err_msg=entry["name"]
                )
            assert end == len(body)
        if model["log_table"] is None:
            assert spectrum == "dominant-wavelength"
            continue
        name = model["log_table"]["name"]
        table, first = assembled_log_table(lambda url: data(server, url), model, lo, hi)
        np.testing.assert_array_equal(table, tables[name].astype(np.float32), err_msg=f"{spectrum} at β = {beta}")
        # The same first node, so the page's table_params are the CPU's.
        assert first * model["log_table"]["step"] == pytest.approx(tables["table_params"][0], abs=ROUNDOFF)
        assert 1.0 / model["log_table"]["step"] == pytest.approx(tables["table_params"][1], rel=FEW_ULPS)


def test_table_files_cover_the_whole_slider(server):
    # Every node of the global ln D grid, once, in order: the slider's top speed (D up to 1414) is
    # clamped to the tables' 1024, as the CPU clamps it.
    for spectrum, model in site_json(server)["tables"].items():
        table = model["log_table"]
        if table is None:
            continue
        covered = [chunk["first"] + k for chunk in table["chunks"] for k in range(chunk["count"])]
        assert covered == list(range(table["first"], table["last"] + 1)), spectrum
        assert math.exp(table["last"] * table["step"]) == pytest.approx(1024.0)
        assert math.exp(table["first"] * table["step"]) == pytest.approx(1 / 1024.0)


# --- upload --------------------------------------------------------------------------------------


def test_upload_adds_a_panorama(upload_server, tmp_path):
    s = upload_server
    srgb = (np.random.default_rng(3).integers(0, 256, (8, 16, 3), dtype=np.uint16) * 257).astype(np.uint16)
    path = tmp_path / "deep.png"
    assert cv2.imwrite(str(path), srgb[:, :, ::-1])
    body = path.read_bytes()
    origin = f"http://localhost:{s.port}"
    status, headers, reply = request(
        s, "POST", "/api/upload", headers=[("X-Filename", "my%20photo.png"), ("Origin", origin)], body=body
    )
    assert status == 200, reply
    entry = json.loads(reply)
    assert entry["name"] == "my photo.png" and (entry["width"], entry["height"]) == (16, 8)
    assert [lv["url"] for lv in entry["levels"]][:2] == ["data/uploads/1/level-0.bin", "data/uploads/1/level-1.bin"]
    # The decoded file, exactly as terrell reads it from disk: a 16-bit PNG goes up in half floats.
    reference = terrell.load_panorama(path).pyramid
    for k, level in enumerate(_decode_levels(s, entry)):
        np.testing.assert_allclose(level, reference.linear_level(k), rtol=HALF_FLOAT_RTOL, atol=HALF_SUBNORMAL_ATOL)
    # The site's own panorama is still there, and the two uploads before the latest are kept.
    assert get(s, "/data/panorama/level-0.bin")[0] == 200
    urls = [entry["levels"][0]["url"]]
    for name in ("b.png", "c.png"):
        status, _, reply = request(
            s, "POST", "/api/upload", headers=[("X-Filename", name)], body=body
        )  # no Origin: not a browser
        assert status == 200
        urls.append(json.loads(reply)["levels"][0]["url"])
    assert [get(s, "/" + url)[0] for url in urls] == [404, 200, 200]


@pytest.mark.parametrize(
    "filename, body, words",
    [
        ("bad.png", b"this is not a png", b"bad.png"),
        ("square.png", None, b"2:1"),
        ("empty.png", b"", b"empty.png"),
    ],
)
def test_upload_of_a_bad_file_is_400(upload_server, filename, body, words):
    if body is None:
        body = png_bytes(np.zeros((8, 8, 3), dtype=np.uint8))
    headers = [("X-Filename", filename), ("Content-Length", str(len(body)))]
    status, _, reply = request(upload_server, "POST", "/api/upload", headers=headers, body=body)
    assert status == 400
    assert reply.count(b"\n") == 1 and words in reply and b"terrell-upload" not in reply
    assert not [p for p in upload_server.site.data_paths() if p.startswith("data/uploads/")]


def test_upload_rules(upload_server):
    s = upload_server
    body = png_bytes(np.zeros((8, 16, 3), dtype=np.uint8))
    for origin in (
        "http://evil.com",
        f"http://127.0.0.1:{s.port + 1}",
        f"https://127.0.0.1:{s.port}",
        "null",
        f"http://localhost.evil.com:{s.port}",
    ):
        status, _, _ = request(
            s, "POST", "/api/upload", headers=[("X-Filename", "a.png"), ("Origin", origin)], body=body
        )
        assert status == 403, origin
    assert request(s, "POST", "/api/upload", headers=[("X-Filename", "a.exe")], body=body)[0] == 400
    # A rig file names other local files: the server shows only what it was given, so no rigs by upload.
    rig = b'[[cameras]]\nimage = "/etc/hostname"\nfov_deg = 90.0\n'
    assert request(s, "POST", "/api/upload", headers=[("X-Filename", "rig.toml")], body=rig)[0] == 400
    assert request(s, "POST", "/api/upload", body=body)[0] == 400  # no X-Filename
    assert request(s, "POST", "/api/upload", headers=[("X-Filename", "a.png")])[0] == 411  # no Content-Length
    bad_length = [("X-Filename", "a.png"), ("Content-Length", "-5")]
    assert request(s, "POST", "/api/upload", headers=bad_length, body=b"x", send_body=False)[0] == 400
    # Ends early: the connection closes before all the promised bytes.
    short = [("X-Filename", "a.png"), ("Content-Length", str(len(body) + 10))]
    with socket.create_connection(("127.0.0.1", s.port), timeout=10) as sock:
        head = (
            f"POST /api/upload HTTP/1.1\r\nHost: 127.0.0.1:{s.port}\r\n"
            + "".join(f"{k}: {v}\r\n" for k, v in short)
            + "\r\n"
        )
        sock.sendall(head.encode() + body)
        sock.shutdown(socket.SHUT_WR)
        response = http.client.HTTPResponse(sock)
        response.begin()
        assert response.status == 400
    assert not [p for p in s.site.data_paths() if p.startswith("data/uploads/")]


def test_oversize_upload_is_413_unread(upload_server):
    start = time.monotonic()
    headers = [("X-Filename", "huge.png"), ("Content-Length", str(2**30 + 1))]
    status, _, body = request(upload_server, "POST", "/api/upload", headers=headers, body=b"x", send_body=False)
    assert status == 413 and b"too large" in body
    assert time.monotonic() - start < 5


# --- lifecycle, view() and the command line ------------------------------------------------------


def test_port_in_use_is_a_one_line_oserror(server, image):
    with pytest.raises(OSError, match=rf"^cannot listen on 127.0.0.1:{server.port}: address already in use$") as info:
        ViewerServer(terrell.Panorama(image), port=server.port)
    assert info.value.errno is not None


def test_bad_port_value(image):
    with pytest.raises(ValueError, match="port"):
        ViewerServer(terrell.Panorama(image), port=70000)


def test_shutdown_without_serving_and_twice(image, static_dir):
    with ViewerServer(terrell.Panorama(image), static_dir=static_dir) as s:
        pass
    s.shutdown()  # a second shutdown, of a server that never served: returns at once, raises nothing
    # Its socket is closed: the port is free to listen on again.
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as again:
        again.bind(("127.0.0.1", s.port))


def test_verbose_logs_requests(image, static_dir, capfd):
    with running(ViewerServer(terrell.Panorama(image), static_dir=static_dir, verbose=True)) as s:
        capfd.readouterr()
        get(s, "/static/a.js")
        time.sleep(0.05)
    assert "/static/a.js" in capfd.readouterr().err


def test_sky_files_are_the_catalogue_and_the_planck_table(server):
    # data/sky.json and data/sky.bin: every Hipparcos 2 star and the Planck table, as float32 of
    # terrell's own arrays.
    description = get_json(server, "/data/sky.json")
    stars = StarField.hipparcos()
    table = planck_table()
    assert description["count"] == len(stars) == 117955
    assert description["planck_grid"] == [table.log_start, 1.0 / table.log_step, table.log_step]
    np.testing.assert_array_equal(description["planck_to_rgb"], table.rgb_matrix)
    body = data(server, "data/sky.bin")
    expected = {
        "direction": stars.directions,
        "temperature": stars.temperature_k,
        "log_solid_angle": np.log(stars.solid_angle_sr),
        "planck": table.kernel_table(),
    }
    assert [a["name"] for a in description["arrays"]] == list(expected)
    for array in description["arrays"]:
        values = np.frombuffer(body, dtype="<f4", count=array["length"] // 4, offset=array["offset"]).reshape(
            array["shape"]
        )
        np.testing.assert_array_equal(values, expected[array["name"]].astype(np.float32))
    assert sum(a["length"] for a in description["arrays"]) == len(body)


@pytest.fixture(scope="module")
def pano_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("view") / "pano.png"
    assert cv2.imwrite(str(path), np.random.default_rng(1).integers(0, 256, (16, 32, 3), dtype=np.uint8))
    return path


def test_cli_view_serves_until_ctrl_c(pano_file):
    """``terrell view`` as a user runs it: it prints its loopback URL, serves the page and the
    panorama, and Ctrl-C (SIGINT) stops it cleanly with status 0."""
    command = [sys.executable, "-m", "terrell", "view", str(pano_file), "--no-browser", "--port", "0"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = process.stdout.readline().strip()
        match = re.fullmatch(r"terrell viewer: http://127\.0\.0\.1:(\d+)/", first)
        assert match, first
        assert process.stdout.readline().strip() == "press Ctrl-C to stop"
        served = types.SimpleNamespace(port=int(match.group(1)))
        assert get_json(served, "/data/site.json")["panorama"]["name"] == "pano.png"
        assert get(served, "/")[0] == 200
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 0, err
    assert out.strip().splitlines() == ["stopped"]


def test_view_ctrl_c_and_browser(pano_file, capsys, monkeypatch):
    opened = []
    event = threading.Event()

    def fake_open(url):
        opened.append(url)
        event.set()
        return True

    def interrupted(self, poll_interval=0.5):
        event.wait(5)
        raise KeyboardInterrupt

    monkeypatch.setattr(launch_module.webbrowser, "open", fake_open)
    monkeypatch.setattr(ViewerServer, "serve_forever", interrupted)
    assert launch_module.view(pano_file, defaults={"beta": "0.9"}) == 0
    out = capsys.readouterr().out.splitlines()
    assert re.fullmatch(r"terrell viewer: http://127\.0\.0\.1:\d+/", out[0]), out[0]
    assert out[1:] == ["press Ctrl-C to stop", "stopped"]
    assert opened == [out[0].removeprefix("terrell viewer: ")]


def test_cli_view_opens_with_the_view_and_sky_it_is_given(pano_file, capsys, monkeypatch):
    # terrell view --beta … --stars MAG --cmb --sky-frame … opens the page in that state: the site's
    # defaults, in the names and forms of the page's URL query.
    seen = []
    monkeypatch.setattr(launch_module, "view", lambda panorama, **kwargs: seen.append(kwargs) or 0)
    argv = [
        "view",
        str(pano_file),
        "--no-browser",
        "--stars",
        "4.5",
        "--cmb",
        "--sky-frame",
        "galactic",
        "--sky-rotation",
        "10,-5,2",
        "--panorama-radiance",
        "1e-9",
    ]
    assert main(argv) == 0
    assert seen[0]["defaults"] == {
        "stars": "4.5",
        "cmb": "1",
        "sky_frame": "galactic",
        "sky_rotation": "10.0,-5.0,2.0",
        "panorama_radiance": "1e-09",
    }
    argv = [
        "view",
        "--no-browser",
        "--beta",
        "0.99",
        "--look=-30,5,0",
        "--heading",
        "10,0",
        "--fov",
        "70",
        "--effects",
        "full",
        "--spectrum",
        "sigmoid",
        "--tonemap",
        "aces",
        "--projection",
        "fisheye",
        "--exposure",
        "auto",
    ]
    assert main(argv) == 0
    assert seen[-1]["defaults"] == {
        "beta": "0.99",
        "look": "-30.0,5.0,0.0",
        "heading": "10.0,0.0",
        "fov": "70.0",
        "effects": "full",
        "spectrum": "sigmoid",
        "tonemap": "aces",
        "projection": "fisheye",
        "exposure": "auto",
    }
    assert main(["view", str(pano_file), "--no-browser", "--stars"]) == 0
    assert seen[-1]["defaults"] == {"stars": "all"}
    assert main(["view", str(pano_file), "--no-browser"]) == 0
    assert seen[-1]["defaults"] == {}
    # The viewer's speeds stop at its slider's top.
    assert main(["view", "--no-browser", "--beta", "0.9999999"]) == 2
    assert "0.999999" in capsys.readouterr().err


def test_cli_view_errors(tmp_path, capsys, server):
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not an image")
    for argv, status in [
        (["view", str(bad), "--no-browser"], 2),
        (["view", str(tmp_path / "missing.jpg"), "--no-browser"], 2),
        (["view", "--port", "70000"], 2),
        (["view", "--port", "-1"], 2),
        (["view", "--port", "http"], 2),
        (["view", str(bad), "--port", str(server.port), "--no-browser"], 2),  # the file fails first
    ]:
        assert main(argv) == status, argv
        captured = capsys.readouterr()
        assert captured.out == ""
        lines = captured.err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("terrell: error: "), argv
    main(["view", "--port", "70000"])
    assert "port must be an integer in 0..65535" in capsys.readouterr().err
    # A panorama after --stars (which takes an optional magnitude) is told where it goes.
    assert main(["view", "--cmb", "--stars", str(bad), "--no-browser"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "a panorama goes before --stars" in err, err


def test_cli_view_port_in_use(pano_file, capsys, server):
    assert main(["view", str(pano_file), "--no-browser", "--port", str(server.port)]) == 1
    captured = capsys.readouterr()
    assert captured.err == f"terrell: error: cannot listen on 127.0.0.1:{server.port}: address already in use\n"
