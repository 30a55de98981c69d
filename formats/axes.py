"""Up axes: a Z-up motion turned Y-up, and the up axis of a rig found from its pose.

Turning Z up into Y up is a rotation of -90° about X applied to the roots (their
local frame is the world's): +Z becomes +Y, +Y becomes -Z, so a character facing
-Y in a Z-up scene (Blender's front view) faces +Z afterwards, as mocap's
convention wants.
"""

from __future__ import annotations

import numpy as np

from formats import rotations as rot
from formats.units import FOOT, HEAD

Z_TO_Y = np.array([np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0])  # (w, x, y, z): -90° about X
SAMPLES = 64  # frames looked at to find the up axis


def roots_rotated(parents, rest, offsets, rotations, translations, q):
    """Rest, offsets, rotations and translations with the roots turned by ``q`` (w, x, y, z)."""
    roots = np.asarray(parents) < 0
    rest, offsets = rest.copy(), offsets.copy()
    rotations, translations = rotations.copy(), translations.copy()
    rest[roots] = rot.mul(q, rest[roots])
    offsets[roots] = rot.apply(q, offsets[roots])
    rotations[:, roots] = rot.mul(q, rotations[:, roots])
    translations[:, roots] = rot.apply(q, translations[:, roots])
    return rest, offsets, rotations, translations


def detect_up(names, world_positions) -> str | None:
    """"y" or "z" from where the head is above the feet over sampled frames (F, J, 3),
    or None when the names show no head and feet, or the pose shows neither axis."""
    head = [j for j, n in enumerate(names) if HEAD.search(n)]
    feet = [j for j, n in enumerate(names) if FOOT.search(n)]
    if not head or not feet or not len(world_positions):
        return None
    frames = np.unique(np.linspace(0, len(world_positions) - 1, SAMPLES).astype(int))
    p = world_positions[frames]
    up = np.median(p[:, head].mean(axis=1) - p[:, feet].mean(axis=1), axis=0)
    axis = int(np.argmax(np.abs(up)))
    if up[axis] <= 0 or np.abs(up[axis]) < 2 * np.sort(np.abs(up))[-2]:
        return None  # upside down, or lying: no clear answer
    return {1: "y", 2: "z"}.get(axis)


def y_up(motion, up: str | None = None, file_up: str | None = None):
    """``motion`` with Y up: ``up`` when given, else the file's own ``file_up``, else
    the axis ``detect_up`` finds (Y when it finds none). ``meta["up_axis"]`` says which
    and how it was known."""
    how = "given" if up else "from the file" if file_up else "detected"
    axis = (up or file_up or "").lower()
    if not axis:
        n = motion.frames
        frames = np.unique(np.linspace(0, n - 1, SAMPLES).astype(int)) if n else np.zeros(0, dtype=int)
        sample = motion.replace(times=motion.times[frames] if n else motion.times, rotations=motion.rotations[frames],
                                translations=motion.translations[frames], confidence=motion.confidence[frames])
        axis = detect_up(motion.skeleton.names, sample.world()[1]) if n else None
        axis, how = (axis, "detected from the pose") if axis else ("y", "assumed")
    meta = {**motion.meta, "up_axis": axis, "up_source": how}
    if axis == "y":
        return motion.replace(meta=meta)
    sk = motion.skeleton
    rest, offsets, rots, trans = roots_rotated(sk.parents, sk.rest, sk.offsets, motion.rotations,
                                               motion.translations, Z_TO_Y)
    return motion.replace(skeleton=sk.replace(rest=rest, offsets=offsets), rotations=rots, translations=trans,
                          meta=meta)
