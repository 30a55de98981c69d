"""``mocap view``: the page embeds the take's own world positions, and a real headless
browser (Debian's chromium) loads it, draws it and reports the take's counts."""

import base64
import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from click.testing import CliRunner

import formats
from mocap_cli.cli import cli
from tests.conftest import DATA

CMU = DATA / "bvh" / "assimp_01_01.bvh"


def embedded(path):
    text = path.read_text()
    data = json.loads(re.search(r'<script id="take" type="application/json">(.*?)</script>', text, re.S).group(1))
    pos = np.frombuffer(base64.b64decode(data["positions"]), dtype=np.float32)
    return data, pos.reshape(len(data["times"]), len(data["parents"]), 3)


def test_the_page_holds_the_take_s_world_positions(take, tmp_path):
    r = CliRunner().invoke(cli, ["view", str(CMU), "-o", str(tmp_path / "v.html")])
    assert r.exit_code == 0, r.output
    m = formats.read(CMU)
    data, pos = embedded(tmp_path / "v.html")
    np.testing.assert_allclose(pos, m.world()[1], atol=1e-5)
    assert data["parents"] == m.skeleton.parents.tolist()
    assert data["sides"][m.skeleton.index("LeftArm")] == "l" and data["sides"][m.skeleton.index("RightArm")] == "r"
    formats.write(tmp_path / "t.usda", take)  # a performer take: face points, untracked samples
    assert CliRunner().invoke(cli, ["view", str(tmp_path / "t.usda"), "-o", str(tmp_path / "t.html")]).exit_code == 0
    data, _ = embedded(tmp_path / "t.html")
    tracked = np.frombuffer(base64.b64decode(data["tracked"]), dtype=np.uint8).reshape(take.frames, -1) == ord("1")
    np.testing.assert_array_equal(tracked, take.confidence >= 0.5)
    assert sum(data["point"]) == 66  # the face landmarks
    bad = CliRunner().invoke(cli, ["view", str(CMU), "-o", str(tmp_path / "v.txt")])
    assert bad.exit_code == 2 and "expected an .html output" in bad.output


def chromium(*args):
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("Debian's chromium is not installed here (apt-get install chromium)")
    flags = ["--headless", "--no-sandbox", "--no-first-run", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--disable-quic"]
    return subprocess.run([exe, *flags, *args], capture_output=True, text=True, timeout=120)


def test_a_real_browser_loads_the_page_and_draws_the_take(tmp_path):
    out = tmp_path / "v.html"
    assert CliRunner().invoke(cli, ["view", str(CMU), "-o", str(out)]).exit_code == 0
    dom = chromium(f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=15000", "--dump-dom",
                   out.as_uri()).stdout
    body = re.search(r"<body[^>]*>", dom).group(0)
    info = json.loads(CliRunner().invoke(cli, ["info", str(CMU), "--json"]).output)
    assert 'data-state="ready"' in body, body
    assert f'data-joints="{info["joints"] + info["end_sites"]}"' in body and f'data-frames="{info["frames"]}"' in body
    shot = tmp_path / "shot.png"
    chromium(f"--user-data-dir={tmp_path / 'profile2'}", "--window-size=640,480", "--virtual-time-budget=3000",
             f"--screenshot={shot}", out.as_uri())
    import cv2

    pixels = cv2.imread(str(shot))[..., ::-1].astype(int)  # RGB
    left = np.all(np.abs(pixels - [74, 163, 255]) < 40, axis=-1).sum()
    right = np.all(np.abs(pixels - [255, 107, 91]) < 40, axis=-1).sum()
    assert left > 50 and right > 50  # both sides of the figure are drawn


def test_a_broken_page_says_so(tmp_path):
    out = tmp_path / "v.html"
    assert CliRunner().invoke(cli, ["view", str(CMU), "-o", str(out)]).exit_code == 0
    out.write_text(re.sub(r'"positions":"[^"]*"', '"positions":"AAAAAAAAAAAA"', out.read_text()))  # 9 bytes
    body = re.search(r"<body[^>]*>", chromium(f"--user-data-dir={tmp_path / 'p'}", "--virtual-time-budget=5000",
                                              "--dump-dom", out.as_uri()).stdout).group(0)
    assert 'data-state="error"' in body and re.search(r'data-error="[^"]+"', body), body
