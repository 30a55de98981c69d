"""Every on-disk format of mocap, behind one pair of functions.

>>> motion = formats.read("take.bvh")
>>> formats.write("take.usda", motion)

Readers return a ``mocap_cli.motion.Motion``; anything they cannot read
raises ``FormatError`` naming the file, the line and what was expected.
Writers write atomically and never leave a half-written file.
"""

from __future__ import annotations

from formats.errors import FormatError
from formats.registry import FORMATS, Format, lookup, register

register(Format("anim", (".anim",), "formats.anim", "thesis text format (world rotations, Unity frame)"))
register(Format("bvh", (".bvh",), "formats.bvh", "Biovision hierarchy"))
register(Format("usd", (".usda", ".usdc", ".usd"), "formats.usd", "USD skeletal animation (UsdSkel)"))


def read(path, format: str | None = None, **options):
    """Read ``path`` into a ``Motion``; the format from ``format`` or the extension."""
    return lookup(path, format).load().read(path, **options)


def write(path, motion, format: str | None = None, **options) -> None:
    """Write ``motion`` to ``path`` atomically; the format from ``format`` or the extension."""
    lookup(path, format).load().write(path, motion, **options)


__all__ = ["FORMATS", "Format", "FormatError", "lookup", "read", "register", "write"]
