"""Shared fixtures: the real test files, an independent BVH forward kinematics, a performer take."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from formats import rotations as rot
from formats import skeletons
from formats.motion import Motion

DATA = Path(__file__).parent / "data"
BVH_FILES = sorted((DATA / "bvh").glob("*.bvh"))


def reference_bvh_positions(path) -> tuple[list[str], np.ndarray, float]:
    """World positions (F, J, 3) in file units of every ROOT/JOINT, by a minimal
    parser and scipy's Euler rotations, independent of ``formats.bvh``.

    Returns joint names (End Sites excluded), positions and the size of the
    rest pose (largest extent, End Sites included) in file units.
    """
    text = Path(path).read_text()
    head, motion = re.split(r"^\s*MOTION\s*$", text, maxsplit=1, flags=re.M)
    tokens = head.split()
    joints = []  # name, parent, offset, channels, is_end
    stack = []
    i = 0
    while i < len(tokens):
        t = tokens[i]
        if t in ("ROOT", "JOINT"):
            joints.append([tokens[i + 1], stack[-1] if stack else -1, None, [], False])
            i += 2
        elif t.lower() == "end":
            joints.append([None, stack[-1], None, [], True])
            i += 2
        elif t == "{":
            stack.append(len(joints) - 1)
            i += 1
        elif t == "}":
            stack.pop()
            i += 1
        elif t == "OFFSET":
            joints[stack[-1]][2] = np.array([float(x) for x in tokens[i + 1:i + 4]])
            i += 4
        elif t == "CHANNELS":
            n = int(tokens[i + 1])
            joints[stack[-1]][3] = tokens[i + 2:i + 2 + n]
            i += 2 + n
        else:
            i += 1
    lines = [ln for ln in motion.splitlines() if ln.strip()]
    values = np.array([[float(x) for x in ln.split()] for ln in lines[2:]])
    F = len(values)
    J = len(joints)
    world_r = [None] * J
    world_p = np.zeros((F, J, 3))
    col = 0
    for j, (name, parent, offset, channels, is_end) in enumerate(joints):
        local_t = np.tile(offset, (F, 1))
        order, angles = "", []
        for c in channels:
            if c.endswith("position"):
                local_t[:, "XYZ".index(c[0])] = values[:, col]
            else:
                order += c[0]
                angles.append(values[:, col])
            col += 1
        local_r = Rotation.from_euler(order, np.stack(angles, 1), degrees=True) if order \
            else Rotation.identity(F)
        if parent < 0:
            world_r[j] = local_r
            world_p[:, j] = local_t
        else:
            world_r[j] = world_r[parent] * local_r
            world_p[:, j] = world_p[:, parent] + world_r[parent].apply(local_t)
    rest = np.zeros((J, 3))
    for j, (_, parent, offset, _, _) in enumerate(joints):
        rest[j] = offset + (rest[parent] if parent >= 0 else 0)
    size = float(np.max(np.ptp(rest, axis=0)))
    keep = [j for j, jt in enumerate(joints) if not jt[4]]
    return [joints[j][0] for j in keep], world_p[:, keep], size


def performer_take(frames: int = 40, seed: int = 0, missing: bool = True) -> Motion:
    """A thesis-performer take with every group animated, irregular times and
    (optionally) missing samples; rotations are smooth random curves."""
    rng = np.random.default_rng(seed)
    sk = skeletons.performer()
    J = len(sk)
    dt = rng.uniform(0.025, 0.045, frames)
    times = 3.0 + np.cumsum(dt)
    phase = rng.uniform(0, 2 * np.pi, (J, 3))
    amp = rng.uniform(0.05, 0.6, (J, 3))
    t = times[:, None, None]
    rv = amp * np.sin(2.0 * t + phase)
    rots = rot.exp(rv)
    face = sk.indices(skeletons.face_names())
    rots[:, face] = rot.IDENTITY
    rots[:, sk.index("FaceRoot")] = rot.IDENTITY
    trans = np.broadcast_to(sk.offsets, (frames, J, 3)).copy()
    trans[:, sk.index("SpineBase")] += np.stack([0.3 * np.sin(times), 0.02 * np.cos(3 * times), 0.5 * times], 1)
    trans[:, face, :2] += 0.003 * np.sin(5 * times)[:, None, None]
    conf = np.ones((frames, J), dtype=np.float32)
    if missing:
        conf[5, sk.indices(skeletons.anim_hand_order("Left")[1:])] = 0  # a glove dropout
        conf[7, sk.index("KneeRight")] = 0  # one body joint lost
        conf[9, face] = 0  # face not found
    return Motion(sk, times, rots, trans, conf, skeletons.performer_groups(sk), {"format": "test"})


@pytest.fixture
def take():
    return performer_take()


def take_samples(driver, n: int) -> list:
    """The first ``n`` samples ``(host_ns, device_time, payload)`` of a started driver,
    then its ``samples`` loop is asked to stop."""
    import threading

    stop = threading.Event()
    got = []
    samples = driver.samples(stop)
    for sample in samples:  # a driver may yield a batch parsed from one read: take exactly n
        got.append(sample)
        if len(got) == n:
            stop.set()
            break
    samples.close()
    return got
