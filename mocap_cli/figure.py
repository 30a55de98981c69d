"""What a drawing of a take shows, for the preview images and the 3-D page alike: the
joints that frame it (carrier roots left out), each joint's side, and the box around
every drawn joint over the whole take."""

from __future__ import annotations

import numpy as np

from formats import skeletons
from formats.motion import Motion


def carriers(motion: Motion) -> set[int]:
    """Roots that only carry the body (one child, no motion of their own worth drawing):
    the performer's ``Root``, Bandai-Namco's ``joint_Root`` 4 m from the hips, an
    armature node. Their bone is not drawn and they do not frame the figure."""
    sk = motion.skeleton
    out = set()
    for r in np.flatnonzero(sk.parents < 0):
        kids = np.flatnonzero(sk.parents == r)
        if len(kids) == 1 and len(sk) > 2:
            out.add(int(r))
    return out


def side(name: str) -> str:
    """"left", "right" or "centre" of a joint of any rig, from its name."""
    return skeletons.side(name) or "centre"


def bounds(world: np.ndarray, joints) -> tuple[np.ndarray, np.ndarray]:
    """The smallest and largest coordinate (3,) of ``joints`` over every frame of the world
    positions ``world`` (F, J, 3): every drawn joint of every frame inside."""
    pts = world[:, list(joints)].reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if not len(pts):
        return np.zeros(3), np.zeros(3)
    return pts.min(axis=0), pts.max(axis=0)
