"""What a round trip through every format keeps: the performer's groups (its face and
hands, whatever format carried them) and the rig's size (far from human too)."""

from __future__ import annotations

import numpy as np
import pytest

import formats
from formats import skeletons
from formats.motion import Skeleton
from tests.conftest import DATA

WRITTEN = (".bvh", ".usda", ".usdc", ".fbx", ".glb", ".gltf")


@pytest.mark.parametrize("ext", WRITTEN + (".anim",))
def test_the_performers_groups_come_back_from_every_format(ext, tmp_path, take):
    formats.write(tmp_path / f"t{ext}", take)
    back = formats.read(tmp_path / f"t{ext}")
    names = back.skeleton.names
    for group, idx in take.groups.items():
        got = {names[j] for j in back.groups.get(group, [])}
        assert {take.skeleton.names[j] for j in idx} <= got, group
        assert not got - {take.skeleton.names[j] for j in idx} - {n for n in got if n.endswith("_End")}, group


def scaled(motion, factor):
    sk = motion.skeleton
    return motion.replace(skeleton=sk.replace(offsets=sk.offsets * factor), translations=motion.translations * factor,
                          meta={})


def hand_rig(frames: int = 5):
    """A 16-joint rig that is not a human: a palm and five three-joint fingers, 17 cm long."""
    names, parents, offsets = ["palm"], [-1], [[0, 0, 0]]
    for f, x in enumerate((-0.04, -0.02, 0.0, 0.02, 0.04)):
        for k in range(3):
            names.append(f"digit{f}_{k}")
            parents.append(0 if k == 0 else len(names) - 2)
            offsets.append([x if k == 0 else 0.0, 0.08 if k == 0 else 0.03, 0.0])
    sk = Skeleton(tuple(names), np.array(parents), np.array(offsets, float), np.tile([1.0, 0, 0, 0], (16, 1)))
    return skeletons.rest_motion(sk, frames)


@pytest.mark.parametrize("ext", WRITTEN)
@pytest.mark.parametrize("factor", [1.0, 60.0, 0.05])
def test_a_round_trip_keeps_the_size_of_any_rig(ext, factor, tmp_path):
    walk = formats.read(DATA / "bvh" / "bvhtoolbox_walk01.bvh")  # human names: head, hands, feet
    for name, m in (("walk", scaled(walk, factor)), ("hand", scaled(hand_rig(), factor))):
        formats.write(tmp_path / f"{name}{ext}", m)
        back = formats.read(tmp_path / f"{name}{ext}")
        assert back.skeleton.height() == pytest.approx(m.skeleton.height(), rel=1e-5), (name, factor, back.meta["units"])


def test_a_bvh_rig_that_is_not_human_is_taken_as_metres_with_a_warning(tmp_path):
    formats.write(tmp_path / "hand.bvh", hand_rig(), units="m")
    back = formats.read(tmp_path / "hand.bvh")
    size = hand_rig().skeleton.height()
    assert back.meta["units"] == "m" and back.skeleton.height() == pytest.approx(size, rel=1e-6)
    assert any("not a human rig by its joint names" in w for w in back.meta["warnings"])
    assert formats.read(tmp_path / "hand.bvh", units="cm").skeleton.height() == pytest.approx(size / 100, rel=1e-6)
