"""A recorded VMC performer (``vmc`` stream) to the thesis performer's body and hands."""

from __future__ import annotations

import numpy as np

from mocap_cli.errors import InputError
from mocap_cli.solve.track import Track


def solve(stream, times: np.ndarray, skeleton) -> Track:
    """The track of a ``vmc`` stream: its HumanBodyBones (``vmc.motion_of``) retargeted onto
    ``skeleton`` (the performer), every joint retargeting maps."""
    from mocap_cli.retarget import retarget
    from mocap_cli.vmc import motion_of

    bones = motion_of(stream.payloads, times)
    if bones.frames < 2:
        raise InputError(f"{stream.name}: fewer than two datagrams with a /VMC/Ext/Bone/Pos in them: no motion to solve")
    out = retarget(bones, skeleton)
    mapped = np.array(sorted(out.skeleton.indices(out.meta["retarget"]["pairs"])))
    return Track("vmc-body", bones.times, mapped, out.rotations[:, mapped], out.confidence[:, mapped],
                 out.translations[:, mapped], {"skeleton": skeleton, "frames": int(bones.frames),
                                               "bones_sent": int((bones.confidence.max(axis=0) > 0).sum())})
