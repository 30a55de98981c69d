"""Curves that turn as the motion turns: Euler channels continuous in BVH and FBX, quaternions
sign-continuous in USD and glTF, joint limits that do not depend on a quaternion's sign."""

from __future__ import annotations

import numpy as np
import pytest

import formats
from formats import fbx_nodes
from formats import rotations as rot
from formats import skeletons
from mocap_cli import limits
from tests.conftest import DATA


def spinning(frames: int = 600):
    """The Kinect rig turning 149 degrees about Y and back, then about X (the middle axes of
    FBX's ZYX and BVH's ZXY angles), a hair off the axis: it passes close by gimbal lock,
    where an Euler solver's angles swing round in a frame or two. 3 degrees at most between
    frames."""
    m = skeletons.rest_motion(skeletons.kinect_v2(), frames)
    t = np.arange(frames) / 30.0
    rv = np.stack([1.9 * np.sin(0.7 * t), 0.6 * t, 2.4 * np.cos(0.5 * t)], axis=-1)
    # past 90 degrees about X (the middle axis of BVH's ZXY) and Y (of FBX's ZYX): where an
    # Euler solver hands back the other triple, (a + 180, 180 - b, c + 180)
    swing = 2.6 * np.sin(np.pi * (t % 10) / 10)  # 0 to 149 degrees and back: about Y, then about X
    axis = np.where((t < 10)[:, None], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0])
    q = rot.mul(rot.exp(axis * swing[:, None]), rot.exp(np.array([0.004, 0.0, 0.003]) + 0.002 * np.sin(rv)))
    q = q[:, None] * np.ones((1, len(m.skeleton), 1))
    q = q * np.where(np.arange(frames) % 3 == 0, -1.0, 1.0)[:, None, None]  # signs as a solver may leave them
    return m.replace(rotations=q)


def test_bvh_channels_never_jump_where_the_motion_turns_little(tmp_path):
    m = spinning()
    assert np.degrees(rot.angle_between(m.rotations[1:], m.rotations[:-1])).max() < 4
    formats.write(tmp_path / "s.bvh", m)
    text = (tmp_path / "s.bvh").read_text().split("Frame Time:")[1].splitlines()[1:]
    values = np.array([[float(x) for x in line.split()] for line in text if line.strip()])
    rotation_columns = values[:, 3:]  # the root's position first
    assert np.abs(np.diff(rotation_columns, axis=0)).max() < 90.0
    back = formats.read(tmp_path / "s.bvh")
    assert np.degrees(rot.angle_between(back.rotations, m.rotations)).max() < 1e-3


def test_fbx_curves_never_jump_where_the_motion_turns_little(tmp_path):
    m = spinning()
    formats.write(tmp_path / "s.fbx", m)
    _, nodes = fbx_nodes.parse((tmp_path / "s.fbx").read_bytes())
    objects = next(n for n in nodes if n.name == "Objects")
    curves = [c.value("KeyValueFloat") for c in objects.children if c.name == "AnimationCurve"]
    jumps = max(float(np.abs(np.diff(c)).max()) for c in curves if len(c) > 1)
    assert jumps < 90.0, jumps
    back = formats.read(tmp_path / "s.fbx")
    assert np.degrees(rot.angle_between(back.rotations, m.rotations)).max() < 1e-3


@pytest.mark.parametrize("ext", [".usda", ".glb"])
def test_quaternions_are_written_sign_continuous(ext, tmp_path):
    m = spinning(90)
    formats.write(tmp_path / f"s{ext}", m)
    back = formats.read(tmp_path / f"s{ext}")
    dots = np.sum(back.rotations[1:] * back.rotations[:-1], axis=-1)
    assert (dots > 0).all()


def test_limits_give_the_same_motion_for_q_and_minus_q():
    """The same take with every quaternion negated: the same rotations, so the same limited
    motion and the same report, and no violation reported beyond 180 degrees."""
    src = formats.read(DATA / "bvh" / "assimp_01_01.bvh").slice(0, 3.0)
    from mocap_cli.retarget import retarget

    take = retarget(src, skeletons.performer())
    flipped = take.replace(rotations=-take.rotations)
    a, va = limits.enforce(take)
    b, vb = limits.enforce(flipped)
    _, pa = a.world()
    _, pb = b.world()
    assert np.abs(pa - pb).max() < 1e-9
    assert [(v["joint"], v["frames"]) for v in va] == [(v["joint"], v["frames"]) for v in vb]
    assert va and all(v["max_degrees"] <= 180.0 for v in va + vb)
