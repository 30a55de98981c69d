"""OSC 1.0 packets (the Open Sound Control 1.0 specification): encode and decode.

A message is an address string, a type-tag string (``,sfi…``) and its arguments,
big-endian, every string NUL-terminated and padded to 4 bytes; a bundle is ``#bundle``,
a 64-bit NTP time tag (1: at once) and its elements, each after its int32 size.
"""

from __future__ import annotations

import struct

import numpy as np

IMMEDIATELY = 1  # the NTP time tag "now"


class OscError(ValueError):
    """A packet that is not OSC 1.0: what was expected, at which byte."""


def padded(text: str) -> bytes:
    """An OSC-string: UTF-8, NUL-terminated, padded with NULs to a multiple of 4 bytes."""
    raw = text.encode("utf-8") + b"\0"
    return raw + b"\0" * (-len(raw) % 4)


def message(address: str, *args) -> bytes:
    """One OSC message; str -> ``s``, int -> ``i``, float -> ``f``."""
    tags, data = ",", []
    for a in args:
        if isinstance(a, str):
            tags += "s"
            data.append(padded(a))
        elif isinstance(a, (int, np.integer)) and not isinstance(a, bool):
            tags += "i"
            data.append(struct.pack(">i", int(a)))
        else:
            tags += "f"
            data.append(struct.pack(">f", float(a)))
    return padded(address) + padded(tags) + b"".join(data)


def bundle(elements, time_tag: int = IMMEDIATELY) -> bytes:
    """One OSC bundle of messages (or bundles), each after its size."""
    return b"#bundle\0" + struct.pack(">Q", time_tag) + b"".join(struct.pack(">i", len(e)) + e for e in elements)


def _read_string(data: bytes, at: int) -> tuple[str, int]:
    end = data.find(b"\0", at)
    if end < 0:
        raise OscError(f"byte {at}: a string without its NUL")
    try:
        text = data[at:end].decode("utf-8")
    except UnicodeDecodeError:
        raise OscError(f"byte {at}: a string that is not UTF-8") from None
    return text, end + 1 + (-(end + 1 - at) % 4)


def decode(data: bytes, depth: int = 0) -> list[tuple[str, list]]:
    """The messages of a packet as (address, arguments), bundles flattened in order;
    ``OscError`` for anything malformed (short, unpadded, unknown type tags, bad sizes)."""
    if depth > 8:
        raise OscError("bundles nested more than 8 deep")
    if data.startswith(b"#bundle\0"):
        if len(data) < 16:
            raise OscError("a bundle shorter than its header")
        out, at = [], 16
        while at < len(data):
            if at + 4 > len(data):
                raise OscError(f"byte {at}: a bundle element without its size")
            (size,) = struct.unpack_from(">i", data, at)
            if size <= 0 or size % 4 or at + 4 + size > len(data):
                raise OscError(f"byte {at}: a bundle element of size {size} in {len(data) - at - 4} bytes left")
            out += decode(data[at + 4:at + 4 + size], depth + 1)
            at += 4 + size
        return out
    if not data.startswith(b"/") or len(data) % 4:
        raise OscError("expected an OSC message (an address starting with /, a size a multiple of 4)")
    address, at = _read_string(data, 0)
    if at >= len(data) or data[at:at + 1] != b",":
        raise OscError(f"byte {at}: expected the type tags (a string starting with ,)")
    tags, at = _read_string(data, at)
    args: list = []
    for tag in tags[1:]:
        if tag in "if":
            if at + 4 > len(data):
                raise OscError(f"byte {at}: the message ends before its {tag} argument")
            args.append(struct.unpack_from(">i" if tag == "i" else ">f", data, at)[0])
            at += 4
        elif tag == "s":
            if at >= len(data):
                raise OscError(f"byte {at}: the message ends before its s argument")
            text, at = _read_string(data, at)
            args.append(text)
        elif tag in "TF":
            args.append(tag == "T")
        else:
            raise OscError(f"type tag {tag!r} is not one VMC uses (i, f, s, T, F)")
    if at != len(data):
        raise OscError(f"byte {at}: {len(data) - at} bytes after the last argument")
    return [(address, args)]
