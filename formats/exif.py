"""The few Exif tags of a JPEG photo that say its lens: the focal length in 35 mm film
terms, the focal length, the orientation; and the frame's own size from its SOF marker.

A JPEG is markers (0xFF, a type byte, then a big-endian length that counts itself);
Exif lives in an APP1 segment ("Exif\\0\\0", then a TIFF header: byte order "II" or "MM",
42, the offset of IFD0); an IFD is a count of 12-byte entries (tag, type, count, value or
offset), IFD0's tag 0x8769 points to the Exif IFD. Everything is bounds-checked: a damaged
or hostile file gives fewer tags, never an error or a loop.
"""

from __future__ import annotations

import struct

FOCAL_35MM, FOCAL, ORIENTATION, EXIF_IFD = 0xA405, 0x920A, 0x0112, 0x8769
SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}  # frame headers


def _ifd(tiff: bytes, offset: int, order: str) -> dict[int, float]:
    """The SHORT, LONG and RATIONAL values (the first of each entry) of the IFD at ``offset``."""
    out: dict[int, float] = {}
    if not 0 <= offset <= len(tiff) - 2:
        return out
    (count,) = struct.unpack_from(order + "H", tiff, offset)
    for i in range(count):  # at most 65,535, each checked to lie inside the segment
        at = offset + 2 + 12 * i
        if at + 12 > len(tiff):
            break
        tag, kind, n = struct.unpack_from(order + "HHI", tiff, at)
        if n < 1:
            continue
        if kind == 3:  # SHORT, in the entry itself
            out[tag] = struct.unpack_from(order + "H", tiff, at + 8)[0]
        elif kind == 4:  # LONG, in the entry itself
            out[tag] = struct.unpack_from(order + "I", tiff, at + 8)[0]
        elif kind == 5:  # RATIONAL, at an offset
            (where,) = struct.unpack_from(order + "I", tiff, at + 8)
            if where + 8 <= len(tiff):
                num, den = struct.unpack_from(order + "II", tiff, where)
                if den:
                    out[tag] = num / den
    return out


def _exif(app1: bytes) -> dict[int, float]:
    if not app1.startswith(b"Exif\0\0") or len(app1) < 14:
        return {}
    tiff = app1[6:]
    order = {b"II": "<", b"MM": ">"}.get(tiff[:2])
    if order is None or struct.unpack_from(order + "H", tiff, 2)[0] != 42:
        return {}
    first = _ifd(tiff, struct.unpack_from(order + "I", tiff, 4)[0], order)
    tags = {k: v for k, v in first.items() if k == ORIENTATION}
    if EXIF_IFD in first:
        tags.update(_ifd(tiff, int(first[EXIF_IFD]), order))
    return tags


def lens_tags(data: bytes) -> dict:
    """``focal_35mm`` (mm), ``focal_mm``, ``orientation`` (1-8) where the photo's Exif has
    them, and ``width``, ``height`` (pixels, as stored) from its frame header; {} for what
    is not a JPEG."""
    if data[:2] != b"\xff\xd8":
        return {}
    out: dict = {}
    exif_read = False  # the first Exif APP1 only
    i = 2
    while i + 4 <= len(data):
        if data[i] != 0xFF:
            break  # not a marker where one must be: stop reading
        kind = data[i + 1]
        if kind == 0xFF:  # fill byte
            i += 1
            continue
        if kind in (0xD8, 0x01) or 0xD0 <= kind <= 0xD7:  # markers without a length
            i += 2
            continue
        (length,) = struct.unpack_from(">H", data, i + 2)
        if length < 2 or kind in (0xD9, 0xDA):  # end of image, start of scan: no more headers
            break
        body = data[i + 4:i + 2 + length]
        if kind == 0xE1 and body.startswith(b"Exif\0\0") and not exif_read:  # (other APP1s: XMP)
            tags, exif_read = _exif(body), True
            names = {FOCAL_35MM: "focal_35mm", FOCAL: "focal_mm", ORIENTATION: "orientation"}
            out.update({names[t]: v for t, v in tags.items() if t in names and v})
        elif kind in SOF and len(body) >= 5:
            out["height"], out["width"] = struct.unpack_from(">HH", body, 1)
            break
        i += 2 + length
    return out
