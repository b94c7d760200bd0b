"""360° video metadata in MP4 files: a small pure-Python ISO-BMFF box rewriter.

:func:`inject_spherical_metadata` tags a finished MP4 so that VR players and video sites show an
equirectangular film as a sphere; :func:`read_spherical_metadata` reads the tags back. Both generations
of Google's open scheme are written:

- Spherical Video V1: a ``uuid`` box (UUID ``ffcc8263-f855-4a93-8814-587a02521fdd``) in the video
  ``trak``, before ``mdia``, holding RDF/XML ``GSpherical`` properties (Spherical, Stitched,
  StitchingSoftware, ProjectionType = equirectangular);
- Spherical Video V2: ``st3d`` (stereo mode 0, monoscopic) and ``sv3d`` (``svhd`` + ``proj`` with
  ``prhd`` and ``equi``, zero pose and zero crop) inside the video sample entry (``avc1``), after the
  codec configuration and before the optional ``pasp``/``colr``/``btrt`` boxes.

Inserting bytes into ``moov`` moves everything after it, so every ``stco``/``co64`` chunk offset that
points past ``moov`` is shifted by the inserted length (with ``+faststart`` that is all of them);
32-bit ``stco`` tables are promoted to ``co64`` if a shifted offset no longer fits.

References
----------
- Google spatial-media, *Spherical Video RFC* (V1) and *Spherical Video V2 RFC*:
  https://github.com/google/spatial-media/tree/master/docs
- ISO/IEC 14496-12, *ISO base media file format* (box header, ``largesize``, ``stsd``,
  VisualSampleEntry, ``stco``/``co64``, ``hdlr``).
- ISO/IEC 14496-15, *Carriage of NAL unit structured video* (``avc1``/``avcC``).
"""

from __future__ import annotations

import os
import shutil
import struct
import uuid
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from terrell.errors import InputError, OutputError
from terrell.io._files import file_problem, os_reason
from terrell.io.atomic import atomic_path

__all__ = ["inject_spherical_metadata", "read_spherical_metadata", "METADATA_SOURCE", "SPHERICAL_V1_UUID"]

#: Name written into the V1 ``StitchingSoftware`` property and the V2 ``svhd`` metadata source.
METADATA_SOURCE = "terrell"

#: UUID of the Spherical Video V1 ``uuid`` box.
SPHERICAL_V1_UUID = uuid.UUID("ffcc8263-f855-4a93-8814-587a02521fdd")

_RDF_NS = "http://www.w3.org/1999/02/22-rdf-syntax-ns#"
_GSPHERICAL_NS = "http://ns.google.com/videos/1.0/spherical/"


# --- ISO base media file format boxes ---------------------------------------------------------------

#: Boxes made only of child boxes, walked on the way to the sample entries and chunk offset tables.
_CONTAINERS = frozenset({b"moov", b"trak", b"mdia", b"minf", b"stbl", b"edts", b"dinf"})

#: Visual sample entries: 78 bytes of fields (ISO/IEC 14496-12 §12.1.3) before their child boxes.
_VISUAL_SAMPLE_ENTRIES = frozenset({b"avc1", b"avc3", b"hvc1", b"hev1", b"av01", b"vp08", b"vp09", b"mp4v", b"encv"})
_VISUAL_SAMPLE_ENTRY_FIELDS = 78

#: Optional boxes at the end of a VisualSampleEntry; st3d and sv3d go before the first of them.
_TRAILING_SAMPLE_ENTRY_BOXES = frozenset(
    {b"clap", b"pasp", b"colr", b"clli", b"mdcv", b"btrt", b"fiel", b"gama", b"cmfy", b"sinf"}
)


@dataclass
class _Box:
    """One ISO-BMFF box: a leaf with ``payload``, or a container with ``prefix`` fields and children."""

    type: bytes
    payload: bytes = b""
    prefix: bytes = b""
    children: list[_Box] | None = None

    def find(self, box_type: bytes) -> _Box | None:
        """First direct child of this type, or None."""
        for child in self.children or ():
            if child.type == box_type:
                return child
        return None

    def walk(self):
        """This box and all its descendants, depth first."""
        yield self
        for child in self.children or ():
            yield from child.walk()

    def serialise(self) -> bytes:
        """The box as bytes, sizes recomputed (64-bit ``largesize`` only where needed)."""
        if self.children is None:
            body = self.payload
        else:
            body = self.prefix + b"".join(child.serialise() for child in self.children)
        size = 8 + len(body)
        if size <= 0xFFFFFFFF:
            return struct.pack(">I4s", size, self.type) + body
        return struct.pack(">I4sQ", 1, self.type, size + 8) + body


class _BoxError(ValueError):
    """A malformed box structure (reported as InputError by the public functions)."""


def _box_name(box_type: bytes) -> str:
    """A box type for a message: its printable ASCII as is, other bytes as ``\\xNN`` (a damaged file's
    "type" can hold line breaks and terminal escapes)."""
    return "".join(chr(b) if 0x20 <= b < 0x7F else f"\\x{b:02x}" for b in box_type)


def _box_header(data: bytes | memoryview, offset: int, end: int) -> tuple[bytes, int, int]:
    """Parse the box header at ``offset``: (type, header length, total size)."""
    if end - offset < 8:
        raise _BoxError(f"truncated box header at byte {offset}")
    size, box_type = struct.unpack_from(">I4s", data, offset)
    header = 8
    if size == 1:
        if end - offset < 16:
            raise _BoxError(f"truncated 64-bit box header at byte {offset}")
        (size,) = struct.unpack_from(">Q", data, offset + 8)
        header = 16
    elif size == 0:
        size = end - offset
    if size < header or offset + size > end:
        raise _BoxError(f"box '{_box_name(box_type)}' at byte {offset} has a bad size {size}")
    return box_type, header, size


#: Deepest nesting of boxes followed. A video sample entry's boxes sit 8 deep (moov, trak, mdia, minf,
#: stbl, stsd, avc1, sv3d); 32 leaves room for any real file and keeps a hostile one (containers nested
#: thousands deep in a few kB) far from Python's recursion limit.
_MAX_BOX_DEPTH = 32


def _parse_boxes(data: bytes, start: int, end: int, parent: bytes = b"", depth: int = 0) -> list[_Box]:
    """Parse the sequence of boxes in ``data[start:end]``, descending into known containers."""
    if depth > _MAX_BOX_DEPTH:
        raise _BoxError(f"boxes nested more than {_MAX_BOX_DEPTH} deep at byte {start}")
    boxes = []
    offset = start
    while offset < end:
        box_type, header, size = _box_header(data, offset, end)
        body_start, body_end = offset + header, offset + size
        if box_type in _CONTAINERS:
            box = _Box(box_type, children=_parse_boxes(data, body_start, body_end, box_type, depth + 1))
        elif box_type == b"stsd":
            # FullBox (version, flags) + entry_count, then the sample entries.
            if body_end - body_start < 8:
                raise _BoxError("truncated 'stsd' box")
            box = _Box(
                box_type,
                prefix=data[body_start : body_start + 8],
                children=_parse_boxes(data, body_start + 8, body_end, box_type, depth + 1),
            )
        elif parent == b"stsd" and box_type in _VISUAL_SAMPLE_ENTRIES:
            fields_end = body_start + _VISUAL_SAMPLE_ENTRY_FIELDS
            if fields_end > body_end:
                raise _BoxError(f"truncated '{_box_name(box_type)}' sample entry")
            box = _Box(
                box_type,
                prefix=data[body_start:fields_end],
                children=_parse_boxes(data, fields_end, body_end, box_type, depth + 1),
            )
        else:
            box = _Box(box_type, payload=data[body_start:body_end])
        boxes.append(box)
        offset = body_end
    return boxes


def _top_level_boxes(file) -> list[tuple[bytes, int, int]]:
    """(type, offset, size) of the top-level boxes of an open binary file, without reading mdat."""
    file.seek(0, os.SEEK_END)
    length = file.tell()
    boxes = []
    offset = 0
    while offset < length:
        file.seek(offset)
        header = file.read(16)
        box_type, _, size = _box_header(header + b"\0" * (16 - len(header)), 0, length - offset)
        boxes.append((box_type, offset, size))
        offset += size
    return boxes


def _open_moov(source: Path) -> tuple[_Box, int, int]:
    """The parsed ``moov`` of an MP4 file (:func:`_read_moov`), or an InputError saying why not."""
    problem = file_problem(source)
    if problem is not None:
        raise InputError(f"cannot read '{source}': {problem}")
    try:
        with open(source, "rb") as file:
            return _read_moov(file, source)
    except OSError as error:
        raise InputError(f"cannot read '{source}': {os_reason(error)}") from None


def _read_moov(file, source: Path) -> tuple[_Box, int, int]:
    """Parse the ``moov`` box of an open MP4 file: (tree, offset, size)."""
    try:
        boxes = _top_level_boxes(file)
    except _BoxError as error:
        raise InputError(f"cannot read '{source}': not an MP4 file ({error})") from None
    moovs = [(offset, size) for box_type, offset, size in boxes if box_type == b"moov"]
    if len(moovs) != 1:
        raise InputError(f"cannot read '{source}': not an MP4 file (expected one 'moov' box, found {len(moovs)})")
    offset, size = moovs[0]
    file.seek(offset)
    data = file.read(size)
    try:
        (moov,) = _parse_boxes(data, 0, len(data))
    except (_BoxError, struct.error, ValueError) as error:
        raise InputError(f"cannot read '{source}': malformed MP4 'moov' box ({error})") from None
    return moov, offset, size


def _video_track(moov: _Box, source: Path) -> tuple[_Box, _Box]:
    """The first video ``trak`` (handler 'vide') and its visual sample entry."""
    for trak in moov.children or ():
        if trak.type != b"trak":
            continue
        mdia = trak.find(b"mdia")
        hdlr = mdia.find(b"hdlr") if mdia is not None else None
        # hdlr: FullBox header (4), pre_defined (4), handler_type (4).
        if hdlr is None or hdlr.payload[8:12] != b"vide":
            continue
        stbl = _descend(mdia, b"minf", b"stbl")
        stsd = stbl.find(b"stsd") if stbl is not None else None
        for entry in (stsd.children or ()) if stsd is not None else ():
            if entry.type in _VISUAL_SAMPLE_ENTRIES:
                return trak, entry
        raise InputError(f"cannot read '{source}': the video track has no supported sample entry")
    raise InputError(f"cannot read '{source}': no video track")


def _descend(box: _Box | None, *path: bytes) -> _Box | None:
    for box_type in path:
        if box is None:
            return None
        box = box.find(box_type)
    return box


def _full_box(box_type: bytes, body: bytes, version: int = 0, flags: int = 0) -> _Box:
    return _Box(box_type, payload=struct.pack(">I", (version << 24) | flags) + body)


def _spherical_v1_box() -> _Box:
    """The Spherical Video V1 ``uuid`` box: RDF/XML global metadata for equirectangular mono video."""
    xml = (
        '<?xml version="1.0"?>'
        f'<rdf:SphericalVideo xmlns:rdf="{_RDF_NS}" xmlns:GSpherical="{_GSPHERICAL_NS}">'
        "<GSpherical:Spherical>true</GSpherical:Spherical>"
        "<GSpherical:Stitched>true</GSpherical:Stitched>"
        f"<GSpherical:StitchingSoftware>{METADATA_SOURCE}</GSpherical:StitchingSoftware>"
        "<GSpherical:ProjectionType>equirectangular</GSpherical:ProjectionType>"
        "</rdf:SphericalVideo>"
    )
    return _Box(b"uuid", payload=SPHERICAL_V1_UUID.bytes + xml.encode("utf-8"))


def _spherical_v2_boxes() -> list[_Box]:
    """The V2 ``st3d`` (monoscopic) and ``sv3d`` (equirectangular, zero pose, uncropped) boxes."""
    st3d = _full_box(b"st3d", struct.pack(">B", 0))
    svhd = _full_box(b"svhd", METADATA_SOURCE.encode("utf-8") + b"\0")
    prhd = _full_box(b"prhd", struct.pack(">iii", 0, 0, 0))  # yaw, pitch, roll (16.16 degrees)
    equi = _full_box(b"equi", struct.pack(">IIII", 0, 0, 0, 0))  # crop top/bottom/left/right (0.32)
    proj = _Box(b"proj", children=[prhd, equi])
    sv3d = _Box(b"sv3d", children=[svhd, proj])
    return [st3d, sv3d]


def _is_v1_box(box: _Box) -> bool:
    return box.type == b"uuid" and box.payload[:16] == SPHERICAL_V1_UUID.bytes


def _chunk_offset_tables(moov: _Box) -> list[tuple[_Box, list[int]]]:
    """Every ``stco``/``co64`` box of ``moov`` with its decoded chunk offsets."""
    tables = []
    for box in moov.walk():
        if box.type not in (b"stco", b"co64"):
            continue
        if len(box.payload) < 8:
            raise _BoxError(f"truncated '{_box_name(box.type)}' box")
        (count,) = struct.unpack_from(">I", box.payload, 4)
        width = 4 if box.type == b"stco" else 8
        if len(box.payload) < 8 + count * width:
            raise _BoxError(f"truncated '{_box_name(box.type)}' box")
        offsets = list(struct.unpack_from(f">{count}{'I' if width == 4 else 'Q'}", box.payload, 8))
        tables.append((box, offsets))
    return tables


def _serialise_moov(moov: _Box, old_offset: int, old_size: int) -> bytes:
    """Serialise an edited ``moov``, shifting chunk offsets that point past the original ``moov``.

    The shift is the change in the size of ``moov``; a ``stco`` whose shifted offsets no longer fit in
    32 bits becomes a ``co64``, which grows ``moov`` again, so the size is iterated to a fixed point.
    """
    old_end = old_offset + old_size
    tables = _chunk_offset_tables(moov)
    delta = len(moov.serialise()) - old_size
    for _ in range(len(tables) + 2):
        for box, offsets in tables:
            shifted = [value + delta if value >= old_end else value for value in offsets]
            if min(shifted, default=0) < 0:
                raise _BoxError("chunk offset out of range")
            if box.type == b"stco" and max(shifted, default=0) > 0xFFFFFFFF:
                box.type = b"co64"
            code = "I" if box.type == b"stco" else "Q"
            box.payload = box.payload[:8] + struct.pack(f">{len(shifted)}{code}", *shifted)
        data = moov.serialise()
        new_delta = len(data) - old_size
        if new_delta == delta:
            return data
        delta = new_delta
    raise _BoxError("chunk offsets did not converge")  # pragma: no cover - at most one promotion each


def inject_spherical_metadata(path: str | os.PathLike[str]) -> None:
    """Tag an MP4 file in place as monoscopic 360° equirectangular video (Spherical Video V1 + V2).

    Any earlier V1 ``uuid`` box and V2 ``st3d``/``sv3d`` boxes of the video track are replaced, so
    injecting twice gives the same file as injecting once. The file is rewritten through a temporary
    file and renamed into place: on failure it is left untouched.

    Parameters
    ----------
    path : str or os.PathLike
        An MP4 (ISO-BMFF) file with a video track whose sample entry is a known visual one (``avc1``,
        ``hvc1``, ``av01``, ...).

    Raises
    ------
    InputError
        If the file is missing, is not an MP4 file, or has no video track (one-line message).
    OutputError
        If the rewritten file cannot be written.
    """
    source = Path(path)
    moov, moov_offset, moov_size = _open_moov(source)
    trak, entry = _video_track(moov, source)
    assert trak.children is not None and entry.children is not None
    # V1: a uuid box in the trak, before mdia.
    trak.children = [child for child in trak.children if not _is_v1_box(child)]
    position = next(
        (index for index, child in enumerate(trak.children) if child.type == b"mdia"),
        len(trak.children),
    )
    trak.children.insert(position, _spherical_v1_box())
    # V2: st3d then sv3d in the sample entry, after the codec configuration, before pasp/colr/btrt.
    entry.children = [child for child in entry.children if child.type not in (b"st3d", b"sv3d")]
    position = next(
        (index for index, child in enumerate(entry.children) if child.type in _TRAILING_SAMPLE_ENTRY_BOXES),
        len(entry.children),
    )
    entry.children[position:position] = _spherical_v2_boxes()
    try:
        new_moov = _serialise_moov(moov, moov_offset, moov_size)
    except (_BoxError, struct.error) as error:
        raise InputError(f"cannot read '{source}': malformed MP4 'moov' box ({error})") from None

    # Both files are closed before atomic_path renames the temporary onto the source.
    with atomic_path(source) as temporary:
        try:
            with open(source, "rb") as file, open(temporary, "wb") as out:
                _copy_bytes(file, out, moov_offset)
                out.write(new_moov)
                file.seek(moov_offset + moov_size)
                shutil.copyfileobj(file, out, 1 << 20)
        except OSError as error:
            raise OutputError(f"cannot write '{source}': {error.strerror or error}") from error


def _copy_bytes(source, destination, count: int) -> None:
    """Copy exactly ``count`` bytes between open binary files."""
    while count > 0:
        chunk = source.read(min(count, 1 << 20))
        if not chunk:
            raise OutputError("unexpected end of file while copying")
        destination.write(chunk)
        count -= len(chunk)


def read_spherical_metadata(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The spherical video metadata of an MP4 file's video track, or None if it has none.

    Parameters
    ----------
    path : str or os.PathLike
        An MP4 (ISO-BMFF) file.

    Returns
    -------
    dict or None
        None when the video track carries neither V1 nor V2 metadata; otherwise a dict with keys

        - ``"v1"``: None, or the V1 ``GSpherical`` properties by name (``Spherical`` and ``Stitched``
          as bool, the others as str; integer-valued properties as int), plus ``"in_trak_before_mdia"``;
        - ``"v2"``: None, or ``stereo_mode`` (int, None without ``st3d``), ``metadata_source`` (str),
          ``projection`` (``"equirectangular"``, ``"cubemap"``, ``"mesh"`` or the box type),
          ``pose_degrees`` (yaw, pitch, roll floats) and, for ``equi``, ``bounds`` (top, bottom,
          left, right as fractions in [0, 1)).

    Raises
    ------
    InputError
        If the file is missing, is not an MP4 file, or has no video track (one-line message).
    """
    source = Path(path)
    moov, _, _ = _open_moov(source)
    trak, entry = _video_track(moov, source)
    try:
        v1 = _parse_v1(trak)
        v2 = _parse_v2(entry)
    except (struct.error, ValueError, ElementTree.ParseError) as error:
        raise InputError(f"cannot read '{source}': malformed spherical metadata ({error})") from None
    if v1 is None and v2 is None:
        return None
    return {"v1": v1, "v2": v2}


def _parse_v1(trak: _Box) -> dict[str, Any] | None:
    children = trak.children or []
    for index, box in enumerate(children):
        if not _is_v1_box(box):
            continue
        text = box.payload[16:].decode("utf-8")
        if "<!DOCTYPE" in text or "<!ENTITY" in text:
            raise ValueError("XML with a document type declaration")
        root = ElementTree.fromstring(text)
        if root.tag != f"{{{_RDF_NS}}}SphericalVideo":
            raise ValueError(f"unexpected XML root element {root.tag}")
        properties: dict[str, Any] = {}
        for element in root:
            if not element.tag.startswith(f"{{{_GSPHERICAL_NS}}}"):
                continue
            name = element.tag[len(_GSPHERICAL_NS) + 2 :]
            value = (element.text or "").strip()
            if name in ("Spherical", "Stitched"):
                properties[name] = value.lower() == "true"
            elif value.lstrip("-").isdigit():
                properties[name] = int(value)
            else:
                properties[name] = value
        mdia_index = next((i for i, child in enumerate(children) if child.type == b"mdia"), None)
        properties["in_trak_before_mdia"] = mdia_index is not None and index < mdia_index
        return properties
    return None


def _parse_v2(entry: _Box) -> dict[str, Any] | None:
    st3d = entry.find(b"st3d")
    sv3d_box = entry.find(b"sv3d")
    if st3d is None and sv3d_box is None:
        return None
    if st3d is not None and len(st3d.payload) < 5:  # FullBox header (4) and stereo_mode (1)
        raise ValueError(f"truncated 'st3d' box ({len(st3d.payload)} bytes)")
    result: dict[str, Any] = {
        "stereo_mode": st3d.payload[4] if st3d is not None else None,
        "metadata_source": None,
        "projection": None,
        "pose_degrees": None,
    }
    if sv3d_box is None:
        return result
    sv3d = _Box(b"sv3d", children=_parse_boxes(sv3d_box.payload, 0, len(sv3d_box.payload)))
    svhd = sv3d.find(b"svhd")
    if svhd is not None:
        result["metadata_source"] = svhd.payload[4:].split(b"\0", 1)[0].decode("utf-8")
    proj_box = sv3d.find(b"proj")
    if proj_box is not None:
        proj = _parse_boxes(proj_box.payload, 0, len(proj_box.payload))
        names = {b"equi": "equirectangular", b"cbmp": "cubemap", b"mshp": "mesh"}
        for box in proj:
            if box.type == b"prhd":
                yaw, pitch, roll = struct.unpack_from(">iii", box.payload, 4)
                result["pose_degrees"] = (yaw / 65536, pitch / 65536, roll / 65536)
            elif box.type in names:
                result["projection"] = names[box.type]
                if box.type == b"equi":
                    bounds = struct.unpack_from(">IIII", box.payload, 4)
                    result["bounds"] = tuple(value / 2**32 for value in bounds)
            elif result["projection"] is None:
                result["projection"] = box.type.decode("latin-1")  # an unknown projection
    return result
