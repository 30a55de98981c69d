"""The format registry: names, extensions, readers and writers."""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

from formats.errors import FormatError


@dataclass(frozen=True)
class Format:
    """A format: its name, file extensions, and the module that reads/writes it.

    The module is imported on first use, so listing formats stays cheap and
    a heavy dependency (pxr for USD) loads only when that format is used.
    """

    name: str
    extensions: tuple[str, ...]
    module: str
    description: str

    def load(self):
        return importlib.import_module(self.module)


FORMATS: dict[str, Format] = {}


def register(fmt: Format) -> Format:
    FORMATS[fmt.name] = fmt
    return fmt


def lookup(path, format: str | None = None) -> Format:
    """The format named ``format``, or the one whose extension ``path`` has."""
    if format is not None:
        try:
            return FORMATS[format]
        except KeyError:
            known = ", ".join(sorted(FORMATS))
            raise FormatError(path, f"unknown format {format!r}; known: {known}") from None
    p = Path(path)
    ext = p.suffix.lower()
    for fmt in FORMATS.values():
        if ext in fmt.extensions:
            return fmt
    known = ", ".join(e for f in FORMATS.values() for e in f.extensions)
    raise FormatError(path, f"cannot tell the format from the extension {ext or '(none)'!r}; expected one of {known}")
