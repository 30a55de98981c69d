"""What a file is, from its first bytes: so a file renamed with the wrong extension (or
none) is read as what it is, and the message names it."""

from __future__ import annotations

import zipfile

HEAD = 1 << 16  # bytes looked at


def sniff(path) -> str | None:
    """The registered format name the content of ``path`` shows (``fbx``, ``gltf``,
    ``usd``, ``bvh``, ``anim``), or None when it shows none of them."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(HEAD)
    except OSError:
        return None
    if head.startswith(b"Kaydara FBX Binary"):
        return "fbx"
    if head.startswith(b"glTF"):
        return "gltf"
    if head.startswith((b"PXR-USDC", b"#usda")):
        return "usd"
    if head.startswith(b"PK\x03\x04"):
        return _zip(path)
    text = _text(head)
    if text is None:
        return None
    start = text.lstrip()
    if start.startswith("{") and '"asset"' in text:
        return "gltf"
    if start.startswith("HIERARCHY"):
        return "bvh"
    if start.startswith("time:"):
        return "anim"
    if (start.startswith(";") and "FBX" in start[:200]) or "FBXHeaderExtension" in text[:4096]:
        return "fbx"
    return None


def _zip(path) -> str | None:
    try:
        with zipfile.ZipFile(path) as z:
            first = z.namelist()[:1]
    except (zipfile.BadZipFile, OSError):
        return None
    return "usd" if first and first[0].lower().endswith((".usd", ".usda", ".usdc")) else None


def _text(head: bytes) -> str | None:
    """The start of a text file (UTF-8, UTF-16 with its byte-order mark, Latin-1), or None."""
    if head.startswith((b"\xff\xfe", b"\xfe\xff")):
        return head[: len(head) // 2 * 2].decode("utf-16", "replace")
    if b"\0" in head:
        return None
    return head.decode("utf-8-sig", "replace")
