"""The VMC protocol (protocol.vmc.info): OSC 1.0 over UDP, a performer's humanoid bones each frame.

OSC 1.0 packets (opensoundcontrol.org's 1.0 specification): a message is an address
string, a type-tag string (``,sfi…``) and its arguments, big-endian, every string
NUL-terminated and padded to 4 bytes; a bundle is ``#bundle``, a 64-bit NTP time tag
(1: at once) and its elements, each after its int32 size.

A frame of a take on the built-in ``unity`` rig (HumanBodyBones names, T-pose with
identity rest rotations: the normalised bones VRM avatars share) is one bundle:
``/VMC/Ext/OK`` (1: loaded), ``/VMC/Ext/T`` (seconds), ``/VMC/Ext/Root/Pos`` (the avatar at
the origin), a ``/VMC/Ext/Bone/Pos`` per bone with its local position and rotation, and
``/VMC/Ext/Blend/Val`` per blend shape then ``/VMC/Ext/Blend/Apply`` when there are any.
Unity is left-handed with Y up and +Z forward: a point (x, y, z) of ours is (-x, y, z)
there and a rotation (w, x, y, z) is (x, -y, -z, w) in Unity's (x, y, z, w) order.
"""

from __future__ import annotations

import struct

import numpy as np

from formats.motion import Motion

IMMEDIATELY = 1  # the NTP time tag "now"
BONE = "/VMC/Ext/Bone/Pos"
ROOT = "/VMC/Ext/Root/Pos"
MAX_PACKET = 65507  # the largest UDP payload over IPv4


class OscError(ValueError):
    """A packet that is not OSC 1.0: what was expected, at which byte."""


def _string(text: str) -> bytes:
    raw = text.encode("utf-8") + b"\0"
    return raw + b"\0" * (-len(raw) % 4)


def message(address: str, *args) -> bytes:
    """One OSC message; str -> ``s``, int -> ``i``, float -> ``f``."""
    tags, data = ",", []
    for a in args:
        if isinstance(a, str):
            tags += "s"
            data.append(_string(a))
        elif isinstance(a, (int, np.integer)) and not isinstance(a, bool):
            tags += "i"
            data.append(struct.pack(">i", int(a)))
        else:
            tags += "f"
            data.append(struct.pack(">f", float(a)))
    return _string(address) + _string(tags) + b"".join(data)


def bundle(elements, time_tag: int = IMMEDIATELY) -> bytes:
    """One OSC bundle of messages (or bundles), each after its size."""
    return b"#bundle\0" + struct.pack(">Q", time_tag) + b"".join(struct.pack(">i", len(e)) + e for e in elements)


def _read_string(data: bytes, at: int) -> tuple[str, int]:
    end = data.find(b"\0", at)
    if end < 0:
        raise OscError(f"byte {at}: a string without its NUL")
    try:
        text = data[at:end].decode("utf-8")
    except UnicodeDecodeError:
        raise OscError(f"byte {at}: a string that is not UTF-8") from None
    return text, end + 1 + (-(end + 1 - at) % 4)


def decode(data: bytes, depth: int = 0) -> list[tuple[str, list]]:
    """The messages of a packet as (address, arguments), bundles flattened in order;
    ``OscError`` for anything malformed (short, unpadded, unknown type tags, bad sizes)."""
    if depth > 8:
        raise OscError("bundles nested more than 8 deep")
    if data.startswith(b"#bundle\0"):
        if len(data) < 16:
            raise OscError("a bundle shorter than its header")
        out, at = [], 16
        while at < len(data):
            if at + 4 > len(data):
                raise OscError(f"byte {at}: a bundle element without its size")
            (size,) = struct.unpack_from(">i", data, at)
            if size <= 0 or size % 4 or at + 4 + size > len(data):
                raise OscError(f"byte {at}: a bundle element of size {size} in {len(data) - at - 4} bytes left")
            out += decode(data[at + 4:at + 4 + size], depth + 1)
            at += 4 + size
        return out
    if not data.startswith(b"/") or len(data) % 4:
        raise OscError("expected an OSC message (an address starting with /, a size a multiple of 4)")
    address, at = _read_string(data, 0)
    if at >= len(data) or data[at:at + 1] != b",":
        raise OscError(f"byte {at}: expected the type tags (a string starting with ,)")
    tags, at = _read_string(data, at)
    args: list = []
    for tag in tags[1:]:
        if tag in "if":
            if at + 4 > len(data):
                raise OscError(f"byte {at}: the message ends before its {tag} argument")
            args.append(struct.unpack_from(">i" if tag == "i" else ">f", data, at)[0])
            at += 4
        elif tag == "s":
            if at >= len(data):
                raise OscError(f"byte {at}: the message ends before its s argument")
            text, at = _read_string(data, at)
            args.append(text)
        elif tag in "TF":
            args.append(tag == "T")
        else:
            raise OscError(f"type tag {tag!r} is not one VMC uses (i, f, s, T, F)")
    if at != len(data):
        raise OscError(f"byte {at}: {len(data) - at} bytes after the last argument")
    return [(address, args)]


def to_unity(position: np.ndarray, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Our (..., 3) positions and (..., 4) w,x,y,z rotations in Unity's left-handed space:
    positions (-x, y, z), rotations as (x, -y, -z, w)."""
    p = np.asarray(position, dtype=np.float64) * [-1.0, 1.0, 1.0]
    q = np.asarray(rotation, dtype=np.float64)
    return p, np.stack([q[..., 1], -q[..., 2], -q[..., 3], q[..., 0]], axis=-1)


def frames(motion: Motion, blends: dict[str, np.ndarray] | None = None):
    """One VMC bundle per frame of ``motion`` (a take on the ``unity`` rig): (time, packet)."""
    sk = motion.skeleton
    pos, rot = to_unity(motion.translations, motion.rotations)
    names = [_string(n) for n in sk.names]
    head = message("/VMC/Ext/OK", 1)
    root = message(ROOT, "root", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    prefix = _string(BONE) + _string(",sfffffff")
    values = np.concatenate([pos, rot], axis=-1).astype(">f4")  # (F, J, 7)
    for f in range(motion.frames):
        t = float(motion.times[f] - motion.times[0])
        bones = [prefix + names[j] + values[f, j].tobytes() for j in range(len(sk))]
        extra = []
        if blends:
            extra = [message("/VMC/Ext/Blend/Val", name, float(v[f])) for name, v in blends.items()]
            extra.append(message("/VMC/Ext/Blend/Apply"))
        yield t, bundle([head, message("/VMC/Ext/T", t), root, *bones, *extra])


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
