"""The metadata keys of a QuickTime or MP4 movie: ``mdta`` keys such as Apple's
``com.apple.quicktime.camera.focal_length.35mm_equivalent`` (written by iPhones, and by
FFmpeg with ``-movflags use_metadata_tags``), as name -> text.

A movie is boxes (ISO base media): a big-endian 32-bit size that counts the header (1: a
64-bit size follows; 0: to the end), a four-letter type, the body. The keys live in a
``meta`` box under ``moov`` (itself, a track's, or a ``udta``'s): its ``keys`` box names
them (1-based), its ``ilst`` box holds one box per key index with a ``data`` box inside
(type 1: UTF-8). Every size is checked against its parent: a damaged or hostile file gives
fewer keys, never an error or a loop.
"""

from __future__ import annotations

import struct

CONTAINERS = (b"moov", b"trak", b"udta", b"meta")
MAX_MOOV = 64 << 20  # bytes of a moov box read at most (a phone's is a few hundred kB)
UTF8 = 1


def _boxes(b: bytes, start: int, end: int):
    """(type, body start, body end) of the boxes in ``b[start:end]``, up to a malformed one."""
    at = start
    while at + 8 <= end:
        size, kind = struct.unpack_from(">I4s", b, at)
        head = 8
        if size == 1:
            if at + 16 > end:
                return
            size, head = struct.unpack_from(">Q", b, at + 8)[0], 16
        elif size == 0:
            size = end - at
        if size < head or at + size > end:
            return
        yield kind, at + head, at + size
        at += size


def _moov(f) -> bytes:
    """The body of the file's top-level moov box (b"" without one)."""
    at = 0
    while True:
        f.seek(at)
        head = f.read(16)
        if len(head) < 8:
            return b""
        size, kind = struct.unpack_from(">I4s", head)
        skip = 8
        if size == 1 and len(head) == 16:
            size, skip = struct.unpack_from(">Q", head, 8)[0], 16
        if kind == b"moov":  # (size 0: to the end of the file)
            f.seek(at + skip)
            return f.read(MAX_MOOV if size == 0 else min(max(size - skip, 0), MAX_MOOV))
        if size < skip:  # 0 (the rest is this box) or malformed: no moov after it
            return b""
        at += size


def _meta(b: bytes, start: int, end: int) -> dict[str, str]:
    # a QuickTime meta box starts with its boxes; an ISO one with 4 bytes of version and flags
    if b[start + 4:start + 8] != b"hdlr" and b[start + 8:start + 12] == b"hdlr":
        start += 4
    names, out = [], {}
    for kind, s, e in _boxes(b, start, end):
        if kind == b"keys" and s + 8 <= e:
            for _, ks, ke in _boxes(b, s + 8, e):  # each key: a box whose type is its namespace
                names.append(b[ks:ke].decode("utf-8", "replace"))
        elif kind == b"ilst":
            for index, vs, ve in _boxes(b, s, e):
                (n,) = struct.unpack(">I", index)
                for dk, ds, de in _boxes(b, vs, ve):
                    if dk == b"data" and ds + 8 <= de and struct.unpack_from(">I", b, ds)[0] == UTF8 \
                            and 1 <= n <= len(names):
                        out[names[n - 1]] = b[ds + 8:de].decode("utf-8", "replace")
    return out


def keys(path) -> dict[str, str]:
    """Every ``mdta`` key of the movie at ``path`` and its text ({} for what holds none)."""
    try:
        with open(path, "rb") as f:
            moov = _moov(f)
    except OSError:
        return {}
    out: dict[str, str] = {}

    def walk(start: int, end: int, depth: int) -> None:
        for kind, s, e in _boxes(moov, start, end):
            if kind == b"meta":
                out.update(_meta(moov, s, e))
            elif kind in CONTAINERS and depth < 4:
                walk(s, e, depth + 1)

    walk(0, len(moov), 0)
    return out
