"""What a reader returns: arrays in the file's own units and axes, and the one
function that builds a ``Motion`` from them.

Every reader (``parse`` in each format module) stops at arrays; ``to_motion``
is the only place that turns them into the data model: the file unit to
metres, the joint groups when the file has none, and the file's up axis
(declared, given or detected) to Y up.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from formats import bounds
from formats.axes import y_up
from formats.motion import Motion, Skeleton, depths
from formats.skeletons import guess_groups


@dataclass
class Parsed:
    """A reader's result. Lengths in file units (``scale`` metres per unit), rotations
    (w, x, y, z) local to the parent, times in seconds, ``up`` the axis the file declares
    (None: unknown, detect it)."""

    names: tuple[str, ...]
    parents: np.ndarray  # (J,), a parent before its children, -1 for roots
    offsets: np.ndarray  # (J, 3) rest translations
    rest: np.ndarray  # (J, 4) rest rotations
    times: np.ndarray  # (F,)
    rotations: np.ndarray  # (F, J, 4)
    translations: np.ndarray  # (F, J, 3)
    confidence: np.ndarray | None = None  # (F, J) in [0, 1]; None: all tracked
    groups: dict | None = None  # group name -> joint indices; None: guessed from the names
    meta: dict = field(default_factory=dict)
    scale: float = 1.0
    up: str | None = None


def to_motion(parsed: Parsed, up: str | None = None) -> Motion:
    """The ``Motion`` of ``parsed``: metres, Y up (``up`` overrides the file's axis)."""
    if len(parsed.parents):
        bounds.check_depth(depths(np.asarray(parsed.parents)), parsed.meta.get("source"))
    s = float(parsed.scale)
    translations = np.asarray(parsed.translations, dtype=np.float64)
    if s != 1.0:
        translations = translations * s
    skeleton = Skeleton(tuple(parsed.names), parsed.parents, np.asarray(parsed.offsets, dtype=np.float64) * s,
                        parsed.rest)
    groups = parsed.groups if parsed.groups is not None else guess_groups(skeleton.names)
    motion = Motion(skeleton, parsed.times, parsed.rotations, translations, parsed.confidence, groups, parsed.meta)
    return y_up(motion, up, parsed.up)
