"""No traceback, ever, from the rig reader: small rigs of still and video cameras with values, types,
keys and tables changed, their TOML text edited and their camera files damaged are each read or
refused in one line, quietly; a rig read has usable cameras and an automatic panorama height
(``tests/fuzzing.py``). Then one regression test for each bug the fuzzing found.
"""

from __future__ import annotations

import pytest
from fuzzing import TARGETS, Case, check, fuzz_settings, seed_images, toml_text
from hypothesis import given

from terrell.errors import InputError
from terrell.stitch.rig import load_rig

# --- fuzzing ----------------------------------------------------------------------------------------


@fuzz_settings(30)
@given(case=TARGETS["rig"].strategy())
def test_fuzzed_rig_documents(case):
    check(case)


@fuzz_settings(20)
@given(case=TARGETS["rig-text"].strategy())
def test_fuzzed_rig_texts(case):
    check(case)


# --- regressions: one per bug the fuzzing found -----------------------------------------------------


def rig_of(image: str) -> str:
    return toml_text({"cameras": [{"image": image, "fov_deg": 90.0}]})


def refused(path) -> str:
    with pytest.raises(InputError) as info:
        load_rig(path)
    message = str(info.value)
    assert message.splitlines() == [message], message
    return message


def test_toml_nested_too_deeply_is_a_syntax_error(tmp_path):
    """Inline tables nested a thousand deep exhausted tomllib's recursion (RecursionError)."""
    (tmp_path / "rig.toml").write_text("deep = " + "{a=" * 1000 + "1" + "}" * 1000 + "\n", encoding="utf-8")
    assert "TOML syntax error: arrays or inline tables nested too deeply" in refused(tmp_path / "rig.toml")


@pytest.mark.parametrize(
    ("image", "phrase"),
    [
        (
            "a\x00b.png",
            '[cameras[0].image] expected an image file name, got "a\\u0000b.png" (a path cannot hold a NUL character)',
        ),
        ("x" * 5000 + ".png", "[cameras[0].image] expected an existing image file, got"),
    ],
)
def test_camera_file_names_the_os_refuses(tmp_path, image, phrase):
    """A NUL character made Path.resolve raise ValueError, a name too long for the file system made
    Path.is_file raise OSError."""
    (tmp_path / "rig.toml").write_text(rig_of(image), encoding="utf-8")
    assert phrase in refused(tmp_path / "rig.toml")


def test_damaged_camera_jpeg_is_refused_quietly():
    """The rig read each camera image's size with cv2.imread, and libjpeg printed "Corrupt JPEG
    data: …" on stderr; the size now comes from terrell's reader, which refuses the damaged file."""
    jpeg = seed_images()["rgb.jpg"]
    damaged = jpeg[: len(jpeg) * 3 // 4] + b"\xff\xd9"
    verdict = check(Case("rig", {"cam.jpg": damaged, "rig.toml": rig_of("cam.jpg").encode()}))
    assert verdict.outcome == "error" and "[cameras[0].image] expected a readable image" in verdict.message
