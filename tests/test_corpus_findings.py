"""What a run over a corpus of other tools' files found: messages that named the wrong
cause, rates and frame counts that changed on the way."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

import formats
from formats import skeletons
from formats.motion import Skeleton
from mocap_cli.cli import cli
from tests.conftest import DATA


def mocap(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def chain_rig(length: float = 0.3):
    """Eight joints in one chain (a tail, a tentacle): no legs, no two ends to measure a stature by."""
    n = 8
    sk = Skeleton(tuple(f"seg{i}" for i in range(n)), np.arange(-1, n - 1), np.tile([0, length / n, 0], (n, 1)),
                  np.tile([1.0, 0, 0, 0], (n, 1)))
    return skeletons.rest_motion(sk, 4)


def test_a_legless_rig_retargets_with_its_root_scaled_by_size_and_a_pointlike_one_says_so(tmp_path):
    formats.write(tmp_path / "tail.bvh", chain_rig(), units="m")
    (tmp_path / "map.json").write_text(json.dumps({"seg0": "SpineBase", "seg3": "SpineMid"}))
    r = mocap("retarget", tmp_path / "tail.bvh", "--to", "performer", "-o", tmp_path / "t.anim", "--map",
              tmp_path / "map.json")
    assert r.exit_code == 0, r.output
    assert "the rigs' sizes (no legs on both to compare)" in r.output
    point = chain_rig(0.0)
    formats.write(tmp_path / "point.bvh", point, units="m")
    r = mocap("retarget", tmp_path / "point.bvh", "--to", "performer", "-o", tmp_path / "p.anim", "--map",
              tmp_path / "map.json")
    assert r.exit_code == 2 and "no size (every joint at one point)" in r.output and "zero-length" not in r.output


def test_convert_to_anim_takes_the_map_its_message_suggests(tmp_path):
    formats.write(tmp_path / "tail.bvh", chain_rig(), units="m")
    r = mocap("convert", tmp_path / "tail.bvh", "-o", tmp_path / "a.anim")
    assert r.exit_code == 2 and "--map" in r.output
    (tmp_path / "map.json").write_text(json.dumps({"seg0": "SpineBase"}))
    r = mocap("convert", tmp_path / "tail.bvh", "-o", tmp_path / "a.anim", "--map", tmp_path / "map.json")
    assert r.exit_code == 0, r.output


def test_a_glb_without_a_skin_as_a_target_says_so_when_nothing_matches(tmp_path):
    doc = {"asset": {"version": "2.0"}, "nodes": [{"name": "box"}], "scenes": [{"nodes": [0]}]}
    (tmp_path / "box.gltf").write_text(json.dumps(doc))
    r = mocap("retarget", DATA / "bvh" / "bvhtoolbox_walk01.bvh", "--to", tmp_path / "box.gltf", "-o",
              tmp_path / "o.bvh")
    assert r.exit_code == 2 and "the target glTF has no skin: its 1 nodes were taken as joints" in r.output


@pytest.mark.parametrize("ext", [".glb", ".bvh", ".usda", ".fbx"])
def test_a_one_frame_take_keeps_its_rate_or_has_none(ext, tmp_path):
    one = formats.read(DATA / "bvh" / "mocapnet_daz_friendly_cmu.bvh")  # one frame, Frame Time 0.04
    assert one.frames == 1 and one.fps == 25.0
    formats.write(tmp_path / f"one{ext}", one)
    back = formats.read(tmp_path / f"one{ext}")
    assert back.frames == 1 and back.fps in (25.0, 0.0), back.fps  # never an invented 30


@pytest.mark.parametrize("rate", [24, 25, 30, 50, 60, 100, 120])
def test_resampling_keeps_the_last_frame_of_float32_times(rate):
    times = (np.arange(1310) / rate).astype(np.float32).astype(np.float64)  # as glTF stores them
    m = skeletons.rest_motion(skeletons.kinect_v2(), 1310).replace(times=times, meta={})
    assert m.resample(rate).frames == 1310
