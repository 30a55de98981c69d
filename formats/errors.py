"""Errors and warnings raised by format readers and writers."""

from __future__ import annotations

import os

MAX_MESSAGE = 600  # characters of a message; longer ones are cut


class FormatError(Exception):
    """A file that cannot be read or written: where, and what was expected.

    ``str(error)`` is ``FILE:LINE: message`` (``FILE: message`` without a line).
    """

    def __init__(self, path, message: str, line: int | None = None):
        self.path = os.fspath(path) if path is not None else None
        self.line = line
        # one line, of a length a terminal shows, whatever text of the file it quotes
        message = " ".join(str(message).splitlines())
        self.message = message if len(message) <= MAX_MESSAGE else message[:MAX_MESSAGE - 3] + "..."
        super().__init__(self.__str__())

    def __str__(self) -> str:
        where = self.path or "<input>"
        if self.line is not None:
            where = f"{where}:{self.line}"
        return f"{where}: {self.message}"


def warning(path, message: str, line: int | None = None) -> str:
    """A reader's warning in the same ``FILE:LINE: message`` form, for ``meta['warnings']``."""
    return str(FormatError(path, message, line))
