"""Files written by other tools read as their source: Blender 5's BVH, USD, glTF and FBX
exports of a Y-up BVH it imported (BVH and USD Z up, the USD's Skeleton under Xforms;
the GLB Y up, its armature a node above the skin's joints; the FBX Y up in centimetres,
its armature a Null model scaled 100), compared with an independent forward
kinematics of the original file."""

import numpy as np
import pytest

import formats
from tests.conftest import DATA, reference_bvh_positions

SOURCE = DATA / "bvh" / "bvhtoolbox_walk01.bvh"  # in centimetres, Y up


@pytest.fixture(scope="module")
def truth():
    names, positions, _ = reference_bvh_positions(SOURCE)
    return names, positions * 0.01


@pytest.mark.parametrize("name", ["blender_walk01_export.bvh", "blender_walk01_export.usda",
                                  "blender_walk01_export.glb", "blender_walk01_export.fbx"])
def test_blender_exports_read_upright_and_where_the_source_was(truth, name):
    names, expect = truth
    m = formats.read(DATA / "blender" / name)
    assert m.meta["up_axis"] == ("y" if name.endswith((".glb", ".fbx")) else "z")  # glTF, FBX Y up; others turned
    assert m.meta["units"] == ("cm" if name.endswith(".fbx") else "m")
    _, world = m.world()
    ours = [j for j, n in enumerate(m.skeleton.names) if n in names]
    theirs = [names.index(m.skeleton.names[j]) for j in ours]
    assert len(ours) >= 19
    frames = min(len(world), len(expect))
    assert frames >= 100
    err = np.linalg.norm(world[:frames, ours] - expect[:frames, theirs], axis=-1)
    assert err.max() < 1e-4  # metres
    head, foot = m.skeleton.index("Head"), m.skeleton.index("LeftFoot")
    assert np.all(world[:, head, 1] - world[:, foot, 1] > 1.2)  # upright, head above the feet


def test_blender_bvh_rate_and_frames():
    m = formats.read(DATA / "blender" / "blender_walk01_export.bvh")
    assert m.fps == 24.0 and m.frames == 250  # Blender's scene range: the last pose held to frame 250
