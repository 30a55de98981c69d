"""Every on-disk format of mocap, behind one pair of functions.

>>> motion = formats.read("take.bvh")
>>> formats.write("take.usda", motion)

Readers (``parse`` in each format module) return arrays, and
``formats/parsed.py`` builds the ``formats.Motion`` from them in one place (the
data model, ``formats/motion.py``, is the bottom layer of this package);
anything they cannot read raises
``FormatError`` naming the file, the line and what was expected. Writers
write atomically and never leave a half-written file.

``import formats`` stays cheap: numpy, scipy and pxr load on first use.
"""

from __future__ import annotations

from formats.errors import FormatError
from formats.registry import FORMATS, Format, lookup, register

register(Format("anim", (".anim",), "formats.anim", "thesis text format (world rotations, Unity frame)"))
register(Format("bvh", (".bvh",), "formats.bvh", "Biovision hierarchy"))
register(Format("fbx", (".fbx",), "formats.fbx", "FBX skeleton and animation (binary 7.4 written; 7.x binary and ASCII read)"))
register(Format("gltf", (".glb", ".gltf"), "formats.gltf", "glTF 2.0 skin and animation"))
register(Format("usd", (".usda", ".usdc", ".usd", ".usdz"), "formats.usd", "USD skeletal animation (UsdSkel)"))


def read(path, format: str | None = None, up: str | None = None, **options):
    """Read ``path`` into a ``Motion``; the format from ``format``, else from the content
    when it shows one (a file renamed with the wrong extension is read as what it is,
    with a warning), else the extension. ``up`` ("y" or "z") overrides the file's up
    axis; other options go to the reader."""
    from formats.parsed import to_motion

    fmt, warning = identify(path, format)
    motion = to_motion(fmt.load().parse(path, **options), up)
    if warning:
        motion.meta.setdefault("warnings", []).insert(0, warning)
    return motion


def identify(path, format: str | None = None) -> tuple[Format, str | None]:
    """The format to read ``path`` with, and a warning when its name says another."""
    from formats.sniff import sniff

    if format is not None:
        return lookup(path, format), None
    shown = sniff(path)
    try:
        named = lookup(path)
    except FormatError:
        if shown is None:
            raise
        return FORMATS[shown], None
    if shown is None or shown == named.name:
        return named, None
    return FORMATS[shown], (f"{path}: this is {_a(FORMATS[shown])} file, not {_a(named)} one as its name says; "
                            f"read as {shown}")


def _a(fmt: Format) -> str:
    name = {"anim": ".anim", "bvh": "BVH", "fbx": "FBX", "gltf": "glTF", "usd": "USD"}.get(fmt.name, fmt.name)
    return ("an " if name[0] in "AEFHILMNORSX" else "a ") + name


def write(path, motion, format: str | None = None, replace: bool = True, **options) -> None:
    """Write ``motion`` to ``path`` atomically; the format from ``format`` or the extension.

    ``replace=False`` refuses an existing ``path``. Data that is not finite (NaN,
    infinity) is refused with the joint and frame, before anything is written.
    """
    fmt = lookup(path, format)
    where = motion.first_non_finite()
    if where is not None:
        joint, frame, what = where
        raise FormatError(path, f"joint {joint!r}, frame {frame}: the {what} is not a finite number; "
                                "nothing was written")
    fmt.load().write(path, motion, replace=replace, **options)


def __getattr__(name):
    """``formats.Motion`` and ``formats.Skeleton`` without importing numpy up front."""
    if name in ("Motion", "Skeleton"):
        from formats import motion

        return getattr(motion, name)
    raise AttributeError(f"module 'formats' has no attribute {name!r}")


__all__ = ["Motion", "Skeleton", "FORMATS", "Format", "FormatError", "identify", "lookup", "read", "register", "write"]
