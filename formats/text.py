"""Decoding text files for the readers, refusing binary data with a clear message."""

from __future__ import annotations

from formats.errors import FormatError


def check_text(data: bytes, path) -> None:
    """Raise a FormatError for an empty file or binary data."""
    if not data or data.isspace():
        raise FormatError(path, "the file is empty", 1)
    head = data[:65536]
    control = len(head.translate(None, delete=bytes(range(32, 256)) + b"\t\n\r"))
    if b"\0" in head or control > len(head) // 100:
        raise FormatError(path, "this is binary data, not a text file", 1)


def decode_text(data: bytes, path) -> str:
    """UTF-8 (with or without BOM), else Latin-1; empty or binary data is a FormatError."""
    check_text(data, path)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("latin-1")
