"""What the commands tell: the cutoff Winter's analysis chose, which joints a retarget
mapped, takes named after the take, the simulated webcam's preparation."""

from __future__ import annotations

import re

from click.testing import CliRunner

import formats
from formats import fbx, gltf
from mocap_cli.cli import cli
from tests.conftest import DATA

WALK = DATA / "bvh" / "bvhtoolbox_walk01.bvh"


def mocap(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_filter_auto_reports_the_cutoffs_it_chose(tmp_path):
    r = mocap("filter", WALK, "-o", tmp_path / "f.bvh", "--method", "butterworth", "--cutoff", "auto", "--report")
    assert r.exit_code == 0, r.output
    m = re.search(r"cutoff chosen by Winter's residual analysis: ([\d.]+) Hz for rotations, ([\d.]+) Hz for "
                  r"translations", r.output)
    assert m and all(0.5 <= float(x) <= 0.45 * 24 for x in m.groups())
    fixed = mocap("filter", WALK, "-o", tmp_path / "g.bvh", "--method", "butterworth", "--cutoff", "6", "--report")
    assert "Winter" not in fixed.output


def test_retarget_names_the_joints_it_mapped_and_those_it_did_not(tmp_path):
    r = mocap("retarget", DATA / "bvh" / "assimp_01_01.bvh", "--to", DATA / "fbx" / "mixamo_punching_left.fbx", "-o",
              tmp_path / "m.fbx")
    assert r.exit_code == 0, r.output
    assert "mixamorig:LeftForeArm <- LeftForeArm" in r.output and "and 9 more" in r.output
    assert "not mapped (kept at rest): mixamorig:Spine1" in r.output


def test_fbx_stacks_and_gltf_animations_are_named_after_the_take(tmp_path):
    for ext in ("fbx", "glb"):
        assert mocap("convert", WALK, "-o", tmp_path / f"w.{ext}").exit_code == 0
        assert formats.read(tmp_path / f"w.{ext}").meta["take"] == "bvhtoolbox_walk01"
        assert mocap("convert", WALK, "-o", tmp_path / f"n.{ext}", "--name", "Walk Cycle").exit_code == 0
        assert formats.read(tmp_path / f"n.{ext}").meta["take"] == "Walk Cycle"
    stacks = [o[1] for o in fbx.load(tmp_path / "n.fbx").objects.values() if o[0] == "AnimationStack"]
    assert stacks == ["Walk Cycle"]
    assert gltf.load(tmp_path / "n.glb")[0]["animations"][0]["name"] == "Walk Cycle"


def test_the_simulated_webcams_video_is_made_once_and_says_so(tmp_path, monkeypatch):
    from mocap_cli import simulate

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    heard = []
    first, m1 = simulate.face_video(tmp_path, seconds=1.0, cached=True, note=heard.append)
    second, m2 = simulate.face_video(tmp_path, seconds=1.0, cached=True, note=heard.append)
    assert first == second and first.parent == tmp_path / "cache" / "mocap" and first.stat().st_size > 10_000
    assert len(heard) == 1 and "preparing the simulated webcam's video (30 frames" in heard[0]
    assert (m1 == m2).all()
