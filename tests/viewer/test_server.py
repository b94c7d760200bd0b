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
import urllib.parse
from pathlib import Path

import colour
import cv2
import numpy as np
import pytest

import terrell
import terrell.constants
import terrell.options
from terrell.cli.main import main
from terrell.colour.blackbody import planck_table
from terrell.colour.models import SPECTRA, ColourShift, doppler_range
from terrell.render.sky import CMB_TEMPERATURE_K
from terrell.render.stars import STAR_PSF_RADIUS_PX, STAR_PSF_SIGMA_PX
from terrell.sky import StarField
from terrell.sky.photometry import V_EFFECTIVE_NM, V_ZERO_POINT_W_M2_NM
import terrell.sky.frames
from terrell.viewer import server as server_module
from terrell.viewer.payloads import TABLE_ARRAY_NAMES
from terrell.viewer.server import ViewerServer
from loopback import running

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


#: How long a test waits for an answer: the colour tables of some spectra take seconds to build (the
#: sigmoid's, with its compile on a cold cache and two busy cores, more than 10 s).
ANSWER_TIMEOUT_S = 120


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
    assert sent == json.loads(json.dumps(terrell.options.viewer_options()))
    # The sky's constants: terrell's own frames, splat and photometry.
    for frame in terrell.options.SKY_FRAMES:
        np.testing.assert_array_equal(sky["frames"][frame], terrell.sky.frames.sky_to_world(frame))
    assert (sky["psf_sigma_px"], sky["psf_radius_px"]) == (STAR_PSF_SIGMA_PX, STAR_PSF_RADIUS_PX)
    assert sky["v_effective_nm"] == V_EFFECTIVE_NM and sky["log_v_zero_point"] == math.log(V_ZERO_POINT_W_M2_NM)
    assert sky["cmb_temperature_k"] == CMB_TEMPERATURE_K
    assert sent["menus"]["effects"]["choices"] == list(terrell.options.EFFECTS)
    assert sent["codes"]["sampling"] == {"bilinear": 0, "trilinear": 1, "anisotropic": 2, "gpu": 3}
    assert sent["rec709_luma"] == list(terrell.constants.REC709_LUMA)
    assert get(server, "/static/options.js?x=1")[0] == 404


def test_the_page_copies_no_option_by_hand():
    # The viewer's own files (not the test folder above) hold no list, code or constant that
    # terrell.options or terrell.constants define: they read them from options.js.
    texts = {f.name: f.read_text(encoding="utf-8") for f in server_module.STATIC_DIR.rglob("*") if f.is_file()}
    assert {"state.js", "renderer.js", "viewer.js", "index.html", "render.frag.glsl"} <= set(texts)
    copied = [repr(f"{w}") for w in terrell.constants.REC709_LUMA]
    copied += [repr(terrell.options.AUTO_EXPOSURE_KEY), repr(terrell.options.VIEWER_MAX_BETA), "<option"]
    for option in (terrell.options.effects, terrell.options.spectrum, terrell.options.tonemap, terrell.options.projection):
        copied.append(", ".join(f'"{c}"' for c in option.choices))  # a JS array literal of the choices
    for name, text in texts.items():
        for fact in copied:
            assert fact not in text, f"{name} copies {fact} (take it from options.js)"
    assert "// TERRELL_CONSTANTS\n" in texts["render.frag.glsl"]


@pytest.mark.parametrize("site", ["cross-site", "same-site"])
def test_other_sites_pages_cannot_use_the_api(server, site):
    # Fetch Metadata: another origin's page (even on another localhost port) gets 403 from the API,
    # before any table is built; the page itself stays reachable by a link from anywhere.
    for target in ("/api/tables?spectrum=sigmoid&beta=0.9", "/api/panorama?max_width=64", "/api/sky", "/api/sky.bin"):
        status, _, body = get(server, target, headers=[("Sec-Fetch-Site", site)])
        assert status == 403 and b"own page" in body, (target, status, body)
    assert get(server, "/?beta=0.9", headers=[("Sec-Fetch-Site", site)])[0] == 200
    for allowed in ("same-origin", "none"):
        assert get(server, "/api/panorama?max_width=64", headers=[("Sec-Fetch-Site", allowed)])[0] == 200


def test_security_headers_on_every_response(server):
    for method, target, host, expected in [
        ("GET", "/", "", 200),
        ("GET", "/static/a.js", "", 200),
        ("GET", "/api/panorama", "", 200),
        ("GET", "/nothing", "", 404),
        ("GET", "/api/tables?spectrum=bogus&beta=0.3", "", 400),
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
    for target in ("/", "/static/shaders/x.glsl", "/api/panorama", "/api/sky"):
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
        assert get(s, "/api/panorama")[0] == 200


def test_quiet_by_default(server, capfd):
    capfd.readouterr()
    for target in ("/", "/nothing", "/api/panorama"):
        get(server, target)
    get(server, "/", host="evil.com")
    assert capfd.readouterr().err == ""


# --- security ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "host",
    [None, "evil.com", "127.0.0.1:1", "localhost.evil.com:{port}", "evil.com:{port}", "127.0.0.1", "localhost",
     "127.0.0.2:{port}", "[::1]:{port}", "0.0.0.0:{port}", "127.0.0.1:{port}.evil.com", ""],
)
def test_wrong_host_is_forbidden(server, host):
    if host == "":
        host = " "  # an empty Host header
    elif host is not None:
        host = host.format(port=server.port)
    for method, target in [("GET", "/"), ("GET", "/static/a.js"), ("GET", "/api/panorama"), ("POST", "/api/upload"), ("PUT", "/")]:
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
        "/api/panorama/",
        "/api/panorama.bin/../panorama",
        "/api%2fpanorama",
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
    assert request(server, "POST", "/api/panorama", body=b"x")[0] == 405
    assert request(server, "POST", "/api/sky", body=b"x")[0] == 405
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


# --- the panorama --------------------------------------------------------------------------------


#: Float rounding on top of half an 8-bit code when the mips are compared in encoded terms.
SRGB8_SLACK = 1e-6


def _decode_levels(description: dict, data: bytes) -> list[np.ndarray]:
    """Linear float32 levels of a payload: float16 as they are, 8-bit sRGB through colour-science's
    IEC 61966-2-1 curve (an independent decoder)."""
    assert sum(level["length"] for level in description["levels"]) == len(data)
    out = []
    for level in description["levels"]:
        shape = (level["height"], level["width"], 3)
        if description["format"] == "srgb8":
            codes = np.frombuffer(data, dtype=np.uint8, count=level["length"], offset=level["offset"])
            out.append(colour.models.eotf_sRGB(codes.reshape(shape) / 255.0).astype(np.float32))
        else:
            chunk = np.frombuffer(data, dtype="<f2", count=level["length"] // 2, offset=level["offset"])
            out.append(chunk.reshape(shape).astype(np.float32))
    return out


def test_panorama_pyramid_round_trips_in_float16(server):
    pyramid = server.panorama()[2].pyramid
    for max_width, first in [(None, 0), (64, 0), (63, 1), (20, 2), (16, 2), (2, 5), (1, 5), (10**9, 0)]:
        target = "/api/panorama" + ("" if max_width is None else f"?max_width={max_width}")
        description = get_json(server, target)
        assert description["name"] == "test pano"
        assert description["format"] == "rgb16f-le"
        assert (description["width"], description["height"]) == (int(pyramid.widths[first]), int(pyramid.heights[first]))
        assert [(lv["width"], lv["height"]) for lv in description["levels"]] == [
            (int(pyramid.widths[k]), int(pyramid.heights[k])) for k in range(first, pyramid.levels)
        ]
        assert description["levels"][-1]["height"] == 1
        assert description["url"] == f"/api/panorama.bin?id={description['id']}&max_width={description['width']}"
        status, headers, data = get(server, description["url"])
        assert status == 200 and headers["Content-Type"] == "application/octet-stream"
        for k, level in zip(range(first, pyramid.levels), _decode_levels(description, data)):
            expected = np.minimum(pyramid.linear_level(k), 65504.0)
            np.testing.assert_allclose(level, expected, rtol=1e-3, atol=0)
        assert np.isfinite(level).all()


def test_panorama_bytes_are_made_once_per_start_level(server):
    ident = server.current_id
    assert server.pyramid_bytes(ident, 20) is server.pyramid_bytes(ident, 16)
    assert server.pyramid_bytes(ident, 20) is not server.pyramid_bytes(ident, 64)


@pytest.mark.parametrize(
    "target, status",
    [
        ("/api/panorama.bin?id=999&max_width=64", 404),
        ("/api/panorama.bin?id=abc", 404),
        ("/api/panorama.bin", 404),
        ("/api/panorama?id=999", 404),
        ("/api/panorama?max_width=0", 400),
        ("/api/panorama?max_width=-3", 400),
        ("/api/panorama?max_width=big", 400),
        ("/api/panorama?max_width=4&max_width=8", 400),
    ],
)
def test_panorama_bad_queries(server, target, status):
    assert get(server, target)[0] == status


# --- colour tables -------------------------------------------------------------------------------


@pytest.mark.parametrize("spectrum", SPECTRA)
def test_tables_are_the_cpu_renderers(server, spectrum):
    beta = 0.3
    description = get_json(server, f"/api/tables?spectrum={spectrum}&beta={beta}")
    lo, hi = doppler_range(beta)
    shift = ColourShift(spectrum, doppler_min=lo, doppler_max=hi)
    code = shift.code
    expected = tuple(shift.tables().values())
    # The compiled loop reads the same arrays (the chroma table flat).
    np.testing.assert_array_equal(shift.arguments()[3][0], shift.tables()["chroma"].reshape(-1))
    assert description["spectrum"] == spectrum and description["code"] == code
    assert [a["name"] for a in description["arrays"]] == list(TABLE_ARRAY_NAMES)
    status, headers, data = get(server, description["url"])
    assert status == 200 and headers["Content-Type"] == "application/octet-stream"
    end = 0
    for entry, array in zip(description["arrays"], expected):
        assert entry["offset"] == end and entry["offset"] % 4 == 0
        end += entry["length"]
        dtype = "<i4" if entry["name"] == "bin_start" else "<f4"
        assert entry["dtype"] == ("i32" if dtype == "<i4" else "f32")
        assert entry["shape"] == list(np.shape(array))
        got = np.frombuffer(data, dtype=dtype, count=entry["length"] // 4, offset=entry["offset"]).reshape(entry["shape"])
        np.testing.assert_array_equal(got, np.asarray(array).astype(dtype), err_msg=entry["name"])
    assert end == len(data)


def test_tables_method_validates(server):
    with pytest.raises(ValueError, match="spectrum"):
        server.tables("bogus", 0.3)
    with pytest.raises(ValueError, match="beta"):
        server.tables("primaries", 1.0)


def test_tables_are_shared_by_speeds_with_the_same_range(server):
    a = server.tables("dominant-wavelength", 0.1)
    assert server.tables("dominant-wavelength", 0.8) is a
    assert server.tables("primaries", 0.3) is not server.tables("primaries", 0.31)
    assert server.tables("primaries", 0.3) is server.tables("primaries", 0.3)


@pytest.mark.parametrize(
    "query",
    ["spectrum=bogus&beta=0.3", "beta=0.3", "spectrum=primaries", "spectrum=primaries&beta=1", "spectrum=primaries&beta=-0.1",
     "spectrum=primaries&beta=nan", "spectrum=primaries&beta=inf", "spectrum=primaries&beta=fast"],
)
def test_tables_bad_queries(server, query):
    for route in ("/api/tables", "/api/tables.bin"):
        status, headers, body = get(server, f"{route}?{query}")
        assert status == 400, query
        assert headers["Content-Type"] == "text/plain; charset=utf-8" and body.count(b"\n") == 1


# --- upload --------------------------------------------------------------------------------------


def test_upload_replaces_the_panorama(upload_server, tmp_path):
    s = upload_server
    before = get_json(s, "/api/panorama")
    srgb = np.random.default_rng(3).integers(0, 256, (8, 16, 3), dtype=np.uint8)
    body = png_bytes(srgb)
    origin = f"http://localhost:{s.port}"
    status, headers, reply = request(s, "POST", "/api/upload", headers=[("X-Filename", "my%20photo.png"), ("Origin", origin)], body=body)
    assert status == 200, reply
    description = json.loads(reply)
    assert description["id"] != before["id"] and description["name"] == "my photo.png"
    assert (description["width"], description["height"]) == (16, 8)
    assert get_json(s, "/api/panorama") == description
    # The decoded file, exactly as terrell reads it from disk.
    path = tmp_path / "same.png"
    path.write_bytes(body)
    reference = terrell.load_panorama(path).pyramid
    data = get(s, description["url"])[2]
    # An 8-bit PNG goes up as an SRGB8 texture: level 0 is the file's codes themselves, and each mip
    # is the 16-bit sRGB mip rounded to the nearest 8-bit code (half a code in encoded terms).
    assert description["format"] == "srgb8" and len(data) == sum(lv["length"] for lv in description["levels"])
    np.testing.assert_array_equal(np.frombuffer(data, np.uint8, count=srgb.size).reshape(srgb.shape), srgb)
    for k, level in enumerate(_decode_levels(description, data)):
        encoded = colour.models.eotf_inverse_sRGB(level.astype(np.float64))
        expected = colour.models.eotf_inverse_sRGB(reference.linear_level(k).astype(np.float64))
        assert np.max(np.abs(encoded - expected)) <= 0.5 / 255 + SRGB8_SLACK
    # The panorama before is still there (a page may have asked for it just before).
    assert get(s, before["url"])[0] == 200
    # No Origin (not a browser) is fine too.
    assert request(s, "POST", "/api/upload", headers=[("X-Filename", "b.png")], body=body)[0] == 200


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
    assert get_json(upload_server, "/api/panorama")["width"] == 64


def test_upload_rules(upload_server):
    s = upload_server
    body = png_bytes(np.zeros((8, 16, 3), dtype=np.uint8))
    for origin in ("http://evil.com", f"http://127.0.0.1:{s.port + 1}", f"https://127.0.0.1:{s.port}", "null", f"http://localhost.evil.com:{s.port}"):
        status, _, _ = request(s, "POST", "/api/upload", headers=[("X-Filename", "a.png"), ("Origin", origin)], body=body)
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
        head = f"POST /api/upload HTTP/1.1\r\nHost: 127.0.0.1:{s.port}\r\n" + "".join(f"{k}: {v}\r\n" for k, v in short) + "\r\n"
        sock.sendall(head.encode() + body)
        sock.shutdown(socket.SHUT_WR)
        response = http.client.HTTPResponse(sock)
        response.begin()
        assert response.status == 400
    assert get_json(s, "/api/panorama")["width"] == 64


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
    s.shutdown()


def test_verbose_logs_requests(image, static_dir, capfd):
    with running(ViewerServer(terrell.Panorama(image), static_dir=static_dir, verbose=True)) as s:
        capfd.readouterr()
        get(s, "/static/a.js")
        time.sleep(0.05)
    assert "/static/a.js" in capfd.readouterr().err


def test_sky_payload_is_the_catalogue_and_the_planck_table(server):
    # /api/sky: every Hipparcos 2 star and the Planck table, as float32 of terrell's own arrays.
    description = get_json(server, "/api/sky")
    stars = StarField.hipparcos()
    table = planck_table()
    assert description["count"] == len(stars) == 117955
    assert description["planck_grid"] == [table.log_start, 1.0 / table.log_step, table.log_step]
    np.testing.assert_array_equal(description["planck_to_rgb"], table.rgb_matrix)
    status, headers, body = get(server, description["url"])
    assert status == 200 and headers["Content-Type"] == "application/octet-stream"
    expected = {
        "direction": stars.directions,
        "temperature": stars.temperature_k,
        "log_solid_angle": np.log(stars.solid_angle_sr),
        "planck": table.kernel_table(),
    }
    assert [a["name"] for a in description["arrays"]] == list(expected)
    for array in description["arrays"]:
        data = np.frombuffer(body, dtype="<f4", count=array["length"] // 4, offset=array["offset"]).reshape(array["shape"])
        np.testing.assert_array_equal(data, expected[array["name"]].astype(np.float32))
    assert sum(a["length"] for a in description["arrays"]) == len(body)
    # It takes no parameters.
    status, _, message = get(server, "/api/sky?limit=3")
    assert status == 400 and b"no parameters" in message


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
        assert get_json(served, "/api/panorama")["name"] == "pano.png"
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

    monkeypatch.setattr(server_module.webbrowser, "open", fake_open)
    monkeypatch.setattr(ViewerServer, "serve_forever", interrupted)
    assert server_module.view(pano_file, query="beta=0.9") == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("terrell viewer: http://127.0.0.1:") and out[0].endswith("/?beta=0.9")
    assert out[1:] == ["press Ctrl-C to stop", "stopped"]
    assert opened == [out[0].removeprefix("terrell viewer: ")]


def test_cli_view_opens_with_the_sky_it_is_given(pano_file, capsys, monkeypatch):
    # terrell view --stars MAG --cmb --sky-frame … opens the page with that sky in its URL state.
    seen = []
    monkeypatch.setattr(server_module, "view", lambda panorama, **kwargs: seen.append(kwargs) or 0)
    argv = ["view", str(pano_file), "--no-browser", "--stars", "4.5", "--cmb", "--sky-frame", "galactic",
            "--sky-rotation", "10,-5,2", "--panorama-radiance", "1e-9"]
    assert main(argv) == 0
    assert seen[0]["query"] == "stars=4.5&cmb=1&sky_frame=galactic&sky_rotation=10.0,-5.0,2.0&panorama_radiance=1e-09"
    # Numbers with an exponent's "+" are escaped (a "+" in a query is a space).
    assert main(["view", str(pano_file), "--no-browser", "--panorama-radiance", "1e20"]) == 0
    assert urllib.parse.parse_qs(seen[-1]["query"]) == {"panorama_radiance": ["1e+20"]}
    assert main(["view", str(pano_file), "--no-browser", "--stars"]) == 0
    assert seen[-1]["query"] == "stars=all"
    assert main(["view", str(pano_file), "--no-browser"]) == 0
    assert seen[-1]["query"] == ""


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
