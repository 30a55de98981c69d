"""Anatomical joint limits: swing-twist cones, hinges, and their enforcement.

The table (``limits.json``, overridable per joint) gives limits in degrees
relative to the rest pose. A joint's rotation relative to rest,
``delta = rest^-1 * q``, is split into swing (moving the bone axis) and
twist (about it). Ball joints bound the swing by an elliptical cone with a
semi-axis per direction (flexion/extension, abduction/adduction) and the
twist by an interval; hinges keep only the swing about their axis
(bone x flexion direction), within a range, plus a twist interval.
Enforcement returns the nearest allowed rotation of that form, leaves
rotations already inside exactly as they were, and is idempotent.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from formats import rotations as rot
from formats.skeletons import per_side
from mocap_cli.errors import InputError

TOLERANCE_DEG = 1e-3  # inside if within this of a bound (absorbs float error, keeps idempotence)


@dataclass(frozen=True)
class Limit:
    """One joint's limit in radians; axes in the joint's rest frame."""

    kind: str  # "ball", "hinge", "fixed", "free"
    bone: np.ndarray | None = None
    flexion_dir: np.ndarray | None = None
    abduction_dir: np.ndarray | None = None
    cone: tuple[float, float, float, float] = (np.pi, np.pi, np.pi, np.pi)  # +flex, -flex, +abd, -abd
    hinge: tuple[float, float] = (-np.pi, np.pi)
    twist: tuple[float, float] = (-np.pi, np.pi)
    source: str = ""


def load_table(path=None) -> dict:
    """The shipped table, with the joints of the JSON file at ``path`` (same form) replacing theirs."""
    table = json.loads(resources.files("mocap_cli").joinpath("limits.json").read_text())
    if path is not None:
        try:
            extra = json.loads(Path(path).read_text())
        except json.JSONDecodeError as e:
            raise InputError(f"{path}:{e.lineno}: expected a JSON limits table ({e.msg})") from None
        joints = extra.get("joints", extra) if isinstance(extra, dict) else None
        if not isinstance(joints, dict):
            raise InputError(f"{path}: expected an object of joints, as in the shipped limits.json")
        for name, entry in joints.items():
            check_entry(name, entry, path)
        table["joints"].update(joints)
    return table


# what each kind of limit needs: key -> number of values (1: a number in degrees, 2: [low, high], 3: a direction)
NEEDS = {"free": {}, "fixed": {},
         "hinge": {"flexion_dir": 3, "range": 2},
         "ball": {"flexion_dir": 3, "abduction_dir": 3, "flexion": 1, "extension": 1, "abduction": 1, "adduction": 1}}
OPTIONAL = {"twist": 2, "bone_axis": 3}


def _numbers(value, n: int) -> bool:
    values = [value] if n == 1 else value
    return (isinstance(values, list) and len(values) == n
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in values))


def check_entry(name: str, entry, path) -> None:
    """Refuse a table entry of the wrong shape, naming the file, the joint and the key."""
    where = f"{path}: limit of {name}"
    if not isinstance(entry, dict):
        raise InputError(f"{where}: expected an object like the shipped ones, found {type(entry).__name__}")
    kind = entry.get("type")
    if kind not in NEEDS:
        raise InputError(f"{where}: expected 'type' one of {', '.join(NEEDS)}, found {kind!r}")
    for key, n in {**NEEDS[kind], **{k: v for k, v in OPTIONAL.items() if k in entry}}.items():
        if key not in entry:
            raise InputError(f"{where}: a {kind} limit needs {key!r}")
        if not _numbers(entry[key], n):
            shape = "a number of degrees" if n == 1 else "[low, high] in degrees" if n == 2 else "a direction [x, y, z]"
            raise InputError(f"{where}: expected {key!r} to be {shape}, found {json.dumps(entry[key])[:40]}")
    if kind in ("hinge", "ball") and not isinstance(entry.get("bone", entry.get("bone_axis")), (str, list)):
        raise InputError(f"{where}: needs 'bone' (a child joint) or 'bone_axis'")


def _mirror(entry: dict) -> dict:
    out = dict(entry)
    for key in ("flexion_dir", "abduction_dir", "bone_axis"):
        if key in out:
            out[key] = [-out[key][0], out[key][1], out[key][2]]
    if "twist" in out:
        out["twist"] = [-out["twist"][1], -out["twist"][0]]
    return out


def _expand(joints: dict) -> dict[str, dict]:
    out = {}
    for name, entry in joints.items():
        for side_name, sign, forms in per_side(name):
            e = entry if sign > 0 else _mirror(entry)
            if forms and isinstance(e.get("bone"), str):
                e = {**e, "bone": e["bone"].format(**forms)}
            out[side_name] = e
    return out


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _perpendicular(v, axis, joint: str = "?"):
    v = np.asarray(v, dtype=np.float64) - np.dot(v, axis) * axis
    n = np.linalg.norm(v)
    if n < 1e-9:
        raise InputError(f"limit of {joint}: a limit direction is parallel to its bone axis in this skeleton's "
                         "rest pose")
    return v / n


def build(skeleton, table: dict) -> dict[int, Limit]:
    """Limits per joint index of ``skeleton`` from ``table`` (joints the table does not name are free)."""
    entries = _expand(table["joints"])
    rest_rot, rest_world = skeleton.rest_world()
    to_locals = np.swapaxes(rot.to_matrix(rest_rot), -1, -2)  # world T-pose directions into each joint's rest frame
    limits = {}
    for j, name in enumerate(skeleton.names):
        e = entries.get(name)
        if e is None or e["type"] == "free":
            continue
        kind = e["type"]
        if kind == "fixed":
            limits[j] = Limit("fixed", source=e.get("source", ""))
            continue
        if "bone_axis" in e:
            bone = _unit(e["bone_axis"])  # in the T-pose world frame
        elif e.get("bone") in skeleton.names:
            bone = _unit(rest_world[skeleton.index(e["bone"])] - rest_world[j])
        else:
            raise InputError(f"limit of {name}: needs 'bone' (a child joint) or 'bone_axis'")
        # directions are written in the T-pose world frame; bring them into the joint's rest frame
        to_local = to_locals[j]
        bone = to_local @ bone
        flex = _perpendicular(to_local @ _unit(e["flexion_dir"]), bone, name)
        twist = tuple(np.radians(e.get("twist", [-180, 180])))
        if kind == "hinge":
            limits[j] = Limit("hinge", bone, flex, hinge=tuple(np.radians(e["range"])), twist=twist,
                              source=e.get("source", ""))
        elif kind == "ball":
            abd = _perpendicular(_perpendicular(to_local @ _unit(e["abduction_dir"]), bone, name), flex, name)
            cone = tuple(np.radians([e["flexion"], e["extension"], e["abduction"], e["adduction"]]))
            limits[j] = Limit("ball", bone, flex, abd, cone=cone, twist=twist, source=e.get("source", ""))
        else:
            raise InputError(f"limit of {name}: unknown type {kind!r} (ball, hinge, fixed, free)")
    return limits


def _signed_twist(twist_q, axis):
    """Signed angle (radians, in [-pi, pi]) of a twist quaternion about ``axis``, the same for
    q and -q (the same rotation)."""
    twist_q = np.where(twist_q[..., :1] < 0, -twist_q, twist_q)
    s = np.sum(twist_q[..., 1:] * axis, axis=-1)
    return 2.0 * np.arctan2(s, twist_q[..., 0])


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def _cone_limit(lim: Limit, phi_cos, phi_sin):
    """Swing bound (radians) in the direction with components (cos, sin) along flexion/abduction."""
    a = np.where(phi_cos >= 0, lim.cone[0], lim.cone[1])
    b = np.where(phi_sin >= 0, lim.cone[2], lim.cone[3])
    a, b = np.maximum(a, 1e-9), np.maximum(b, 1e-9)
    return 1.0 / np.sqrt(np.maximum((phi_cos / a) ** 2 + (phi_sin / b) ** 2, 1e-30))


def measure(delta, lim: Limit):
    """Excess (radians, >= 0) over the limit, and the nearest allowed rotation, for rotations
    ``delta`` relative to rest (F, 4)."""
    if lim.kind == "fixed":
        return rot.angle(delta), np.broadcast_to(rot.IDENTITY, delta.shape).copy()
    swing, twist_q = rot.swing_twist(delta, lim.bone)
    tw = _signed_twist(twist_q, lim.bone)
    tw_new = np.clip(tw, *lim.twist)
    excess = np.abs(tw - tw_new)
    if lim.kind == "hinge":
        axis = np.cross(lim.bone, lim.flexion_dir)
        off, about = rot.swing_twist(swing, axis)
        ang = _wrap(_signed_twist(about, axis))
        ang_new = np.clip(ang, *lim.hinge)
        excess = np.maximum(excess, np.maximum(np.abs(ang - ang_new), rot.angle(off)))
        swing_new = rot.exp(axis * ang_new[..., None])
    else:
        d = rot.apply(swing, lim.bone)
        theta = np.arccos(np.clip(np.sum(d * lim.bone, axis=-1), -1.0, 1.0))
        c, s = np.sum(d * lim.flexion_dir, axis=-1), np.sum(d * lim.abduction_dir, axis=-1)
        n = np.hypot(c, s)
        safe = np.where(n > 1e-12, n, 1.0)
        bound = np.where(n > 1e-12, _cone_limit(lim, c / safe, s / safe), np.pi)
        theta_new = np.minimum(theta, bound)
        excess = np.maximum(excess, theta - theta_new)
        axis = np.cross(lim.bone, d)
        an = np.linalg.norm(axis, axis=-1, keepdims=True)
        axis = np.where(an > 1e-12, axis / np.where(an > 1e-12, an, 1.0), lim.flexion_dir)
        swing_new = np.where((theta > theta_new)[..., None], rot.exp(axis * theta_new[..., None]), swing)
    twist_new = rot.exp(lim.bone * tw_new[..., None])
    return excess, rot.mul(swing_new, twist_new)


def enforce(motion, table=None, groups=None):
    """Return (motion within limits, violations). Rotations already inside stay bit for bit.

    ``violations``: one dict per joint that broke its limit: joint name,
    number of frames, the first frame and the worst excess in degrees.
    """
    table = table or load_table()
    limits = build(motion.skeleton, table)
    if groups is not None:
        allowed = set(np.concatenate([motion.groups[g] for g in groups]).tolist()) if groups else set()
        limits = {j: lim for j, lim in limits.items() if j in allowed}
    rots = motion.rotations.copy()
    violations = []
    tol = np.radians(TOLERANCE_DEG)
    for j, lim in limits.items():
        rest = motion.skeleton.rest[j]
        delta = rot.mul(rot.conjugate(rest), rots[:, j])
        excess, fixed = measure(delta, lim)
        bad = excess > tol
        if not bad.any():
            continue
        rots[bad, j] = rot.mul(rest, fixed[bad])
        frames = np.flatnonzero(bad)
        violations.append({"joint": motion.skeleton.names[j], "frames": int(bad.sum()), "first_frame": int(frames[0]),
                           "worst_frame": int(np.argmax(excess)), "max_degrees": float(np.degrees(excess.max()))})
    return motion.replace(rotations=rots, meta={**motion.meta, "limits": len(violations)}), violations


def render_violations(violations) -> str:
    if not violations:
        return "every joint is within its limits"
    rows = [f"{'joint':16s} {'frames':>7s} {'first':>6s} {'worst':>6s} {'by':>9s}"]
    for v in violations:
        rows.append(f"{v['joint']:16s} {v['frames']:7d} {v['first_frame']:6d} {v['worst_frame']:6d} {v['max_degrees']:8.2f}°")
    return "\n".join(rows)


BENT_DEG = 15.0  # a hinge bent less than this does not show its axis
PARALLEL_DEG = 10.0  # a joint's bone this close to its parent's bone shares the parent's twist axis
ALIGNED_DEG = 0.5  # a twist this small is left alone, so limits then alignment is a fixed point
TIGHT_TWIST_DEG = 10.0  # a joint allowed no more twist than this passes its twist to its parent


def _twist_parent(rots, p, k, upper, tau):
    """Twist joint ``p`` by ``tau`` about ``upper`` (its bone, in its frame) and undo it
    in child ``k``, so no joint's world pose changes."""
    twist = rot.exp(upper * tau[:, None])
    rots[:, p] = rot.mul(rots[:, p], twist)
    rots[:, k] = rot.mul(rot.conjugate(twist), rots[:, k])


def align_anatomy(motion, table=None):
    """Move twist to where the anatomy has it; no joint's world pose changes.

    A retargeted or solved take copies bone directions exactly but not the
    twist convention of its source. Two fixes, each a twist of a parent about
    its own bone undone in the child:

    * hinges (elbow, knee, PIP, thumb IP) under a ball joint: where the hinge
      is bent by at least ``BENT_DEG``, the parent's twist that turns the
      observed bend axis onto the hinge axis is measured, and interpolated in
      between, so the hinge bends about its anatomical axis;
    * joints allowed (almost) no twist (the mid-palm, the wrist: within
      ``TIGHT_TWIST_DEG``) whose bone continues the parent's: their twist goes
      to the parent, children first, so a hand's roll reaches the forearm's
      pronation through the wrist.
    """
    if motion.frames == 0:
        return motion
    table = table or load_table()
    sk = motion.skeleton
    limits = build(sk, table)
    rots = motion.rotations.copy()
    frames = np.arange(motion.frames)
    tight = np.radians(TIGHT_TWIST_DEG)
    for k in sorted(limits, reverse=True):  # children first: a twist passed up is passed on from there
        if np.all(rots[:, k] == sk.rest[k]):  # at rest throughout (a hand no glove drives): nothing to move
            continue
        lim, p = limits[k], sk.parents[k]
        parent = limits.get(p, Limit("free")) if p >= 0 else Limit("free")
        if lim.kind != "ball" or parent.kind not in ("ball", "hinge") or max(map(abs, lim.twist)) > tight:
            continue
        upper = sk.offsets[k] / np.linalg.norm(sk.offsets[k])  # the parent's bone, in the parent's frame
        bone = rot.apply(sk.rest[k], lim.bone)
        if np.degrees(np.arccos(np.clip(bone @ upper, -1.0, 1.0))) > PARALLEL_DEG:
            continue
        _, tw = rot.swing_twist(rot.mul(rot.conjugate(sk.rest[k]), rots[:, k]), lim.bone)
        tau = _signed_twist(tw, lim.bone)
        if np.abs(tau).max() >= np.radians(ALIGNED_DEG):
            _twist_parent(rots, p, k, upper, tau)
    for k, lim in limits.items():
        p = sk.parents[k]
        parent = limits.get(p, Limit("free")) if p >= 0 else Limit("free")
        if lim.kind != "hinge" or parent.kind != "ball" or np.all(rots[:, k] == sk.rest[k]):
            continue
        upper = sk.offsets[k] / np.linalg.norm(sk.offsets[k])
        hinge = rot.apply(sk.rest[k], np.cross(lim.bone, lim.flexion_dir))
        d = rot.apply(rots[:, k], lim.bone)
        bent = np.arccos(np.clip(d @ upper, -1.0, 1.0)) > np.radians(BENT_DEG)
        if not bent.any():
            continue
        n = np.cross(upper, d)
        n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
        tau = np.arctan2(np.cross(hinge, n) @ upper, n @ hinge)
        if np.abs(tau[bent]).max() >= np.radians(ALIGNED_DEG):
            _twist_parent(rots, p, k, upper, np.interp(frames, frames[bent], np.unwrap(tau[bent])))
    return motion.replace(rotations=rots)
