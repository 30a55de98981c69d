"""The files a file refers to (glTF buffers, USD layers, take streams), confined to its folder.

A file someone else made can name any path: ``../../secret.txt``, ``/etc/passwd``,
``/proc/self/environ``, ``file:///...``, a symlink beside it pointing anywhere. A
reader never opens such a name itself; it asks ``resolve``, which allows only
relative paths that stay, symlinks resolved, inside the folder of the file the
user gave (``root``), and refuses anything else with one ``FormatError`` naming
the reference. ``allow_outside=True`` (the CLI's ``--allow-outside``) trusts the
file: any local path is then allowed; schemes other than ``data:`` never are
(mocap fetches nothing from a network).
"""

from __future__ import annotations

import os
import re
import urllib.parse
from pathlib import Path

from formats.errors import FormatError

_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")
TRUST = "--allow-outside reads it if you trust this file"


def root_of(path) -> Path:
    """The folder a file's references must stay in: its own folder (a take: the take directory)."""
    path = Path(path)
    return (path if path.is_dir() else path.parent).resolve()


def resolve(referrer, name: str, root=None, base=None, uri: bool = False, allow_outside: bool = False,
            what: str = "refers to") -> Path:
    """The local file ``name`` (as ``referrer`` writes it) refers to, made absolute.

    ``base``: the folder a relative ``name`` is taken from (default the referrer's);
    ``root``: the folder it must stay in (default ``root_of(referrer)``); ``uri``:
    ``name`` is a URI reference (glTF), so it is percent-decoded first, as RFC 3986
    says. Raises ``FormatError(referrer, ...)`` for a scheme, an absolute path, or a
    path that leaves ``root`` (``..``, or a symlink pointing out), unless
    ``allow_outside``. Whether the file exists is the caller's business.
    """
    shown = name if len(name) <= 80 else name[:77] + "..."
    text = urllib.parse.unquote(name) if uri else name
    if "\0" in text:
        raise FormatError(referrer, f"{what} {shown!r}, which is not a file name")
    if _SCHEME.match(text) and not re.match(r"^[A-Za-z]:[\\/]", text):  # a drive letter is an absolute path
        scheme = text.split(":", 1)[0].lower()
        raise FormatError(referrer, f"{what} {shown!r}: mocap reads no {scheme}: references, only files beside it")
    root = Path(root).resolve() if root is not None else root_of(referrer)
    base = Path(base) if base is not None else Path(referrer).parent
    if os.path.isabs(text) or text.startswith(("\\", "/")):
        if not allow_outside:
            raise FormatError(referrer, f"{what} the absolute path {shown!r}; mocap reads only files inside "
                                        f"{root} ({TRUST})")
        return Path(text).resolve()
    return confine(referrer, base / text, root, name, allow_outside, what)


def confine(referrer, target: Path, root: Path, name: str, allow_outside: bool = False,
            what: str = "refers to") -> Path:
    """``target`` (an absolute path ``referrer`` names as ``name``), refused unless it lies
    inside ``root`` once symlinks are resolved (or ``allow_outside``)."""
    try:
        target = Path(target).resolve()
    except (OSError, RuntimeError):  # a symlink loop
        raise FormatError(referrer, f"{what} {name!r}, a path that does not resolve (a loop of symlinks)") from None
    if not allow_outside and not target.is_relative_to(Path(root).resolve()):
        shown = name if len(name) <= 80 else name[:77] + "..."
        raise FormatError(referrer, f"{what} {shown!r}, which is outside {root}; mocap reads only files "
                                    f"inside it ({TRUST})")
    return target
