import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
from click.testing import CliRunner

import formats
from mocap_cli.cli import cli
from tests.conftest import DATA, performer_take

WALK = DATA / "bvh" / "bvhtoolbox_walk01.bvh"


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def test_help_shows_examples():
    for args in ([], ["convert"], ["info"]):
        r = invoke(*args, "--help")
        assert r.exit_code == 0 and "Examples:" in r.output


def test_convert_and_info_json(tmp_path):
    out = tmp_path / "walk.usdc"
    r = invoke("convert", WALK, out)
    assert r.exit_code == 0, r.output
    r = invoke("info", out, "--json")
    facts = json.loads(r.output)
    for key in ("format", "frames", "joints", "end_sites", "duration", "fps", "groups", "skeletons"):
        assert key in facts
    assert facts["format"] == "usd" and facts["frames"] == 101 and facts["fps"] == 24.0
    assert np.isclose(facts["duration"], 100 / 24)
    # the walk's 5 End Sites are joints in USD, and counted apart everywhere: convert, info, view
    assert facts["joints"] == 19 and facts["end_sites"] == 5
    assert facts["groups"]["body"] == {"joints": 19, "tracked": 1.0}
    assert facts["skeletons"] == [{"path": "/Root/Skeleton", "joints": 24}]
    assert "19 joints (+5 End Sites), 101 frames" in r_convert_output(tmp_path)


def r_convert_output(tmp_path):
    return invoke("convert", WALK, "-o", tmp_path / "again.glb").output


def test_info_text_reports_irregular_timing_units_groups_and_warnings(tmp_path):
    take = performer_take()
    formats.write(tmp_path / "t.anim", take)
    r = invoke("info", tmp_path / "t.anim")
    assert r.exit_code == 0
    assert "irregular" in r.output
    assert "hand_left: 14 joints" in r.output and "face: 67 joints" in r.output
    text = WALK.read_text().replace("Frames:\t101", "Frames:\t100")
    (tmp_path / "w.bvh").write_text(text)
    r = invoke("info", tmp_path / "w.bvh")
    assert "warning:" in r.output and "'Frames: 100' but the file holds 101" in r.output
    assert "cm (0.01 m per unit" in r.output


def test_convert_never_writes_over_its_input(tmp_path):
    src = tmp_path / "walk.bvh"
    src.write_bytes(WALK.read_bytes())
    r = invoke("convert", src, src, "--force")
    assert r.exit_code == 2 and "refusing to write over" in r.output
    os.link(src, tmp_path / "alias.bvh")
    r = invoke("convert", src, tmp_path / "alias.bvh", "--force")
    assert r.exit_code == 2
    assert src.read_bytes() == WALK.read_bytes()


def test_existing_output_needs_force(tmp_path):
    out = tmp_path / "o.bvh"
    out.write_text("keep me")
    r = invoke("convert", WALK, out)
    assert r.exit_code == 2 and "--force" in r.output and out.read_text() == "keep me"
    assert invoke("convert", WALK, out, "--force").exit_code == 0
    assert formats.read(out).frames == 101


def test_convert_options(tmp_path):
    r = invoke("convert", WALK, tmp_path / "o.bvh", "--fps", 12, "--rotation-order", "yxz", "--scale", 0.01)
    assert r.exit_code == 0, r.output
    m = formats.read(tmp_path / "o.bvh")
    assert m.fps == 12.0 and set(m.meta["rotation_orders"].values()) == {"YXZ"}
    r = invoke("convert", WALK, tmp_path / "o.anim")  # .anim holds the performer: retargeted on the way
    assert r.exit_code == 0 and "retargeted onto the thesis performer" in r.output


def test_killed_conversion_leaves_the_old_output_intact(tmp_path):
    big = performer_take(frames=3000, missing=False)
    src = tmp_path / "big.usdc"
    formats.write(src, big)
    out = tmp_path / "out.anim"
    out.write_text("old output\n")
    for sig in (signal.SIGKILL, signal.SIGTERM):
        proc = subprocess.Popen([sys.executable, "-m", "mocap_cli.cli", "convert", str(src), str(out), "--force"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.time() + 60
        while time.time() < deadline and not any(p.name.startswith(".out.anim.") for p in tmp_path.iterdir()):
            time.sleep(0.005)
        assert proc.poll() is None, "the conversion finished before it could be interrupted"
        time.sleep(0.05)  # well inside the write
        proc.send_signal(sig)
        proc.wait(30)
        assert out.read_text() == "old output\n"
        leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".out.anim.")]
        if sig == signal.SIGTERM:
            assert leftovers == []  # a polite stop cleans up after itself
        for name in leftovers:
            (tmp_path / name).unlink()


def test_filter_and_limits_commands_with_reports(tmp_path):
    take = performer_take(frames=120, missing=False)
    src = tmp_path / "t.usdc"
    formats.write(src, take)
    r = invoke("filter", src, "-o", tmp_path / "f.usdc", "--method", "butterworth", "--cutoff", "4", "--report")
    assert r.exit_code == 0, r.output
    assert "jitter before" in r.output and "hand_left" in r.output
    r = invoke("filter", src, "-o", tmp_path / "g.usdc", "--method", "one-euro", "--window", "5")
    assert r.exit_code == 2 and "'--window': does not apply to --method one-euro" in r.output
    r = invoke("filter", src, "-o", tmp_path / "h.usdc", "--method", "holt", "--groups", "body,hand_left")
    assert r.exit_code == 0, r.output
    r = invoke("limits", tmp_path / "f.usdc", "-o", tmp_path / "l.anim", "--report")
    assert r.exit_code == 0, r.output
    table = [line.split() for line in r.output.splitlines() if not line.startswith("wrote")]
    assert table[0] == ["joint", "frames", "first", "worst", "by"] and len(table) > 1  # random poses break limits
    assert all(row[0] in take.skeleton.names and float(row[4].rstrip("°")) > 0 for row in table[1:])
    r = invoke("limits", tmp_path / "l.anim", "-o", tmp_path / "l2.anim", "--report")
    assert "every joint is within its limits" in r.output


def test_mistyped_commands_name_the_nearest_and_debug_goes_anywhere(tmp_path):
    r = subprocess.run([sys.executable, "-m", "mocap_cli.cli", "conver", "x"], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.strip() == "error: no command 'conver'; did you mean 'convert'? (see 'mocap --help')"
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n")
    for args in (["--debug", "info", bad], ["info", bad, "--debug"]):
        r = subprocess.run([sys.executable, "-m", "mocap_cli.cli", *map(str, args)], capture_output=True, text=True)
        assert r.returncode == 2 and "Traceback" in r.stderr, r.stderr
        assert r.stderr.strip().splitlines()[-1].startswith(f"error: {bad}:")


def test_a_file_with_the_wrong_extension_or_in_utf16_is_read_as_what_it_is(tmp_path):
    fbx = tmp_path / "punch.bvh"
    fbx.write_bytes((DATA / "fbx" / "mixamo_punching_left.fbx").read_bytes())
    r = invoke("info", fbx, "--json")
    facts = json.loads(r.stdout)
    assert facts["format"] == "fbx" and facts["joints"] == 65
    assert any("this is an FBX file, not a BVH one" in w for w in facts["warnings"])
    text = (DATA / "bvh" / "bvhio_example.bvh").read_text()
    (tmp_path / "u16.bvh").write_bytes(text.encode("utf-16"))
    (tmp_path / "walk.txt").write_text(text)
    for name in ("u16.bvh", "walk.txt"):
        m = formats.read(tmp_path / name)
        assert m.meta["format"] == "bvh" and m.frames == 2
    (tmp_path / "le.bvh").write_bytes(text.encode("utf-16-le"))
    r = invoke("info", tmp_path / "le.bvh")
    assert r.exit_code == 2 and "UTF-16 text without a byte-order mark" in r.output
