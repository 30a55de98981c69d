"""Bounds on what a file may make a reader walk or allocate, checked before the work.

A file's counts (a glTF accessor's ``count``, an FBX array's length, a BVH's
nesting) are claims; each reader checks them against what the file really
holds before it allocates or loops, so a hostile file costs memory and time in
proportion to its size and is refused with one line.
"""

from __future__ import annotations

from formats.errors import FormatError

MAX_DEPTH = 1000  # joints nested in one chain; real rigs nest tens (a long tail or rope: a few hundred)
MAX_NESTING = 256  # levels of a container format's own tree (FBX nodes, JSON); real files nest under 10
MAX_LINE = 1 << 24  # bytes of one text line (16 MiB); a frame line of .anim or BVH is a few kB
ZLIB_RATIO = 1032  # zlib's largest possible expansion: no stream of n bytes inflates beyond this times n
INFLATE_FLOOR = 32 << 20  # bytes any file may inflate (zlib) to, whatever its size
INFLATE_RATIO = 32  # beyond that floor, bytes per byte of the file (real FBX animation inflates under 10x)
DECODE_FLOOR = 16 << 20  # bytes of buffer a glTF's accessors may read beyond its buffers' own bytes
SAMPLE_FLOOR = 10_000_000  # frame x joint samples any file may fill in (about 0.6 GB of arrays)
SAMPLE_RATIO = 64  # beyond that floor, samples per value the file holds


def check_depth(depths, path, line: int | None = None) -> None:
    """Refuse a hierarchy nested deeper than ``MAX_DEPTH`` (``depths``: the deepest level, or levels)."""
    deepest = int(max(depths)) if hasattr(depths, "__len__") else int(depths)
    if deepest > MAX_DEPTH:
        raise FormatError(path, f"the hierarchy nests joints {deepest} deep; mocap reads rigs up to {MAX_DEPTH} "
                                "levels (real rigs nest tens)", line)


def inflate_budget(file_size: int) -> int:
    """Bytes a file of ``file_size`` bytes may inflate (zlib) into, in all."""
    return INFLATE_FLOOR + INFLATE_RATIO * file_size


def check_samples(frames: int, joints: int, held: int, path) -> None:
    """Refuse to fill in ``frames`` x ``joints`` samples from only ``held`` values (sparse
    keys spread over a huge union of times) beyond the bounds above."""
    if frames * joints > max(SAMPLE_FLOOR, SAMPLE_RATIO * held):
        raise FormatError(path, f"its keys spread over {frames:,} distinct times for {joints:,} joints: "
                                f"{frames * joints:,} samples from {held:,} keyed values; mocap fills in at most "
                                f"{max(SAMPLE_FLOOR, SAMPLE_RATIO * held):,}")
