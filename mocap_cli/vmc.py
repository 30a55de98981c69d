"""The VMC protocol (protocol.vmc.info): OSC 1.0 over UDP, a performer's humanoid bones each frame.

OSC 1.0 packets are ``devices.osc``'s.

A frame of a take on the built-in ``unity`` rig (HumanBodyBones names, T-pose with
identity rest rotations: the normalised bones VRM avatars share) is one bundle:
``/VMC/Ext/OK`` (1: loaded), ``/VMC/Ext/T`` (seconds), ``/VMC/Ext/Root/Pos`` (the avatar at
the origin), a ``/VMC/Ext/Bone/Pos`` per bone with its local position and rotation, and
``/VMC/Ext/Blend/Val`` per blend shape then ``/VMC/Ext/Blend/Apply`` when there are any.
Unity is left-handed with Y up and +Z forward: a point (x, y, z) of ours is (-x, y, z)
there and a rotation (w, x, y, z) is (x, -y, -z, w) in Unity's (x, y, z, w) order.
"""

from __future__ import annotations

import functools

import numpy as np

from devices.osc import padded, bundle, message
from formats.motion import Motion

BONE = "/VMC/Ext/Bone/Pos"
ROOT = "/VMC/Ext/Root/Pos"
BONE_VALUES = 28  # bytes of a bone's seven big-endian float32: position, then rotation
_OK = message("/VMC/Ext/OK", 1)  # the avatar loaded
_ROOT_AT_ORIGIN = message(ROOT, "root", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


def to_unity(position: np.ndarray, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Our (..., 3) positions and (..., 4) w,x,y,z rotations in Unity's left-handed space:
    positions (-x, y, z), rotations as (x, -y, -z, w)."""
    p = np.asarray(position, dtype=np.float64) * [-1.0, 1.0, 1.0]
    q = np.asarray(rotation, dtype=np.float64)
    return p, np.stack([q[..., 1], -q[..., 2], -q[..., 3], q[..., 0]], axis=-1)


def packet(names, positions: np.ndarray, rotations: np.ndarray, t: float, blends: dict | None = None) -> bytes:
    """One VMC bundle: the bones ``names`` at their local ``positions`` (J, 3) and
    ``rotations`` (J, 4, w first) of ours, ``t`` the sender's seconds, ``blends`` name -> value."""
    pos, rot = to_unity(positions, rotations)
    values = np.concatenate([pos, rot], axis=-1).astype(">f4").tobytes()
    bones = [_bone_head(n) + values[BONE_VALUES * j:BONE_VALUES * (j + 1)] for j, n in enumerate(names)]
    extra = []
    if blends:
        extra = [message("/VMC/Ext/Blend/Val", name, float(v)) for name, v in blends.items()]
        extra.append(message("/VMC/Ext/Blend/Apply"))
    return bundle([_OK, message("/VMC/Ext/T", float(t)), _ROOT_AT_ORIGIN, *bones, *extra])


@functools.lru_cache(maxsize=512)
def _bone_head(name: str) -> bytes:
    """A bone message up to its seven floats: address, type tags, the bone's name."""
    return padded(BONE) + padded(",sfffffff") + padded(name)


def frames(motion: Motion):
    """One VMC bundle per frame of ``motion`` (a take on the ``unity`` rig): (time, packet)."""
    names = motion.skeleton.names
    for f in range(motion.frames):
        t = float(motion.times[f] - motion.times[0])
        yield t, packet(names, motion.translations[f], motion.rotations[f], t)


def parse_address(text: str, default_host: str = "127.0.0.1") -> tuple[str, int]:
    """``HOST:PORT``, ``:PORT`` or ``PORT`` -> (host, port); ValueError with what was expected."""
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = "", text
    try:
        number = int(port)
    except ValueError:
        raise ValueError(f"{text!r}: expected HOST:PORT, :PORT or PORT (like 127.0.0.1:39539)") from None
    if not 0 < number < 65536:
        raise ValueError(f"{text!r}: a port is 1 to 65535")
    return host or default_host, number


def from_unity(position: np.ndarray, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``to_unity`` undone: Unity positions and (x, y, z, w) rotations in our space, w first."""
    p = np.asarray(position, dtype=np.float64) * [-1.0, 1.0, 1.0]
    q = np.asarray(rotation, dtype=np.float64)
    return p, np.stack([q[..., 3], q[..., 0], -q[..., 1], -q[..., 2]], axis=-1)


def _bone(args) -> tuple[str, np.ndarray, np.ndarray] | None:
    """A ``/VMC/Ext/Bone/Pos`` message's (name, position, rotation), None when malformed."""
    if len(args) < 8 or not isinstance(args[0], str) or not all(isinstance(a, float) for a in args[1:8]):
        return None
    v = np.array(args[1:8], dtype=np.float64)
    if not np.all(np.isfinite(v)) or not np.linalg.norm(v[3:]) > 1e-6:
        return None
    return args[0], v[:3], v[3:] / np.linalg.norm(v[3:])


def motion_of(packets, times: np.ndarray) -> Motion:
    """The bones VMC datagrams carry as a take on the ``unity`` rig: a frame per datagram
    with a bone in it (at its ``times``, seconds), each bone at its latest pose (a sender
    may spread a frame over datagrams), the hips where they were sent, the bones never
    sent at rest with no confidence, names that are no HumanBodyBones ignored."""
    from devices.osc import OscError, decode
    from formats import skeletons

    sk = skeletons.game_rig("unity")
    index = {n: j for j, n in enumerate(sk.names)}
    hips = index["Hips"]
    rot, pos, seen = sk.rest.copy(), sk.offsets.copy(), np.zeros(len(sk), dtype=bool)
    rows, kept = [], []
    for k, data in enumerate(packets):
        try:
            messages = decode(bytes(data))
        except OscError:
            continue
        got = False
        for address, args in messages:
            bone = _bone(args) if address == BONE else None
            if bone is None or bone[0] not in index:
                continue
            j = index[bone[0]]
            p, q = from_unity(bone[1], bone[2])
            rot[j] = q
            if j == hips:
                pos[j] = p
            seen[j] = got = True
        if got:
            rows.append((rot.copy(), pos.copy(), seen.astype(np.float32)))
            kept.append(k)
    if not rows:
        return Motion(sk, np.zeros(0), np.zeros((0, len(sk), 4)), np.zeros((0, len(sk), 3)))
    rots, trans, conf = (np.stack(x) for x in zip(*rows))
    return Motion(sk, np.asarray(times, dtype=np.float64)[kept], rots, trans, conf)
