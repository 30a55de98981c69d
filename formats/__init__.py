"""Every on-disk format of mocap, behind one pair of functions.

>>> motion = formats.read("take.bvh")
>>> formats.write("take.usda", motion)

Readers return a ``formats.Motion`` (the data model, ``formats/motion.py``,
is the bottom layer of this package); anything they cannot read raises
``FormatError`` naming the file, the line and what was expected. Writers
write atomically and never leave a half-written file.

``import formats`` stays cheap: numpy, scipy and pxr load on first use.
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


def __getattr__(name):
    """``formats.Motion`` and ``formats.Skeleton`` without importing numpy up front."""
    if name in ("Motion", "Skeleton"):
        from formats import motion

        return getattr(motion, name)
    raise AttributeError(f"module 'formats' has no attribute {name!r}")


__all__ = ["Motion", "Skeleton", "FORMATS", "Format", "FormatError", "lookup", "read", "register", "write"]
