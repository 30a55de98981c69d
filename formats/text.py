"""Decoding text files for the readers, refusing binary data with a clear message."""

from __future__ import annotations

import numpy as np

from formats import bounds
from formats.errors import FormatError

_LINE_CHUNK = 1 << 22  # bytes examined at once for line ends


def as_utf8(data: bytes, path) -> bytes:
    """Text in UTF-16 (with its byte-order mark, as Windows tools save it) as UTF-8 bytes;
    anything else as it is."""
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        try:
            return data.decode("utf-16").encode("utf-8")
        except UnicodeDecodeError:
            raise FormatError(path, "expected UTF-16 text after its byte-order mark, found bytes that are not", 1) \
                from None
    return data


def check_text(data: bytes, path) -> None:
    """Raise a FormatError for an empty file or binary data."""
    if not data or data.isspace():
        raise FormatError(path, "the file is empty", 1)
    head = data[:65536]
    control = len(head.translate(None, delete=bytes(range(32, 256)) + b"\t\n\r"))
    if b"\0" in head or control > len(head) // 100:
        pairs = head[: len(head) // 2 * 2]
        if pairs[1::2].count(0) > 0.9 * len(pairs) // 2 or pairs[0::2].count(0) > 0.9 * len(pairs) // 2:
            raise FormatError(path, "this is UTF-16 text without a byte-order mark: save it as UTF-8", 1)
        raise FormatError(path, "this is binary data, not a text file", 1)


def decode_text(data: bytes, path) -> str:
    """UTF-8 (with or without BOM), else Latin-1; empty or binary data is a FormatError."""
    check_text(data, path)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def check_lines(data: bytes, path, what: str, limit: int = bounds.MAX_LINE) -> None:
    """Refuse a file with a line longer than ``limit`` bytes, naming that line, before any
    parsing copies it (a hostile file's one 2 GiB line). ``what`` says how long real
    lines are. Line ends are LF, CR or CRLF; a chunk of the file is examined at a time."""
    a = np.frombuffer(data, np.uint8)
    start = 0  # where the current line starts
    for lo in range(0, len(a), _LINE_CHUNK):
        chunk = a[lo:lo + _LINE_CHUNK]
        ends = np.flatnonzero((chunk == 10) | (chunk == 13)) + lo
        starts = np.concatenate([[start], ends[:-1] + 1])
        long = np.flatnonzero(ends - starts > limit)
        if len(long):
            _too_long(data, path, int(starts[long[0]]), what, limit)
        if len(ends):
            start = int(ends[-1]) + 1
    if len(a) - start > limit:
        _too_long(data, path, start, what, limit)


def _too_long(data: bytes, path, at: int, what: str, limit: int):
    line = data.count(b"\n", 0, at) + 1
    raise FormatError(path, f"a line of more than {limit >> 20} MiB: not a {what}", line)
