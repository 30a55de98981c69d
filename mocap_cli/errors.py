"""Errors the user can fix (bad input), as opposed to bugs.

The CLI prints these as one ``error:`` line with exit 2; any other exception
is a bug and is reported as one, with ``--debug`` for its traceback.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad input: a file, a table, a value the user gave. ``str()`` is the whole message."""


class ParamError(InputError):
    """A parameter outside its valid range; ``name`` is the parameter (``min_cutoff``)."""

    def __init__(self, name: str, message: str):
        self.name = name
        self.message = message
        super().__init__(f"--{name.replace('_', '-')}: {message}")


def message(e: BaseException) -> str:
    """The one-line text of an exception: ``FILE: reason`` for an OSError that names its
    file, else its own message (its type's name when it has none)."""
    if isinstance(e, OSError) and e.filename and e.strerror:
        return f"{e.filename}: {e.strerror}"
    return str(e) or type(e).__name__
