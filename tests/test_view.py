"""``mocap view``: the page embeds the take's own world positions, and a real headless
browser (Debian's chromium) loads it, draws it and reports the take's counts."""

import base64
import json
import re

import numpy as np
from click.testing import CliRunner

import formats
from mocap_cli.cli import cli
from tests import browser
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
    return browser.run(*args)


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


def test_keys_step_play_and_turn_the_view_and_the_counter_runs_from_one(tmp_path):
    out = tmp_path / "v.html"
    assert CliRunner().invoke(cli, ["view", str(CMU), "-o", str(out)]).exit_code == 0
    page = browser.Page(out.as_uri(), tmp_path / "profile")
    try:
        page.wait("document.body.dataset.state === 'ready'")
        clock = "document.getElementById('clock').textContent"
        page.press(" ")  # pause
        assert page.eval("document.getElementById('play').textContent") == "play"
        page.press("ArrowLeft")
        for _ in range(200):  # back to the first frame, whatever frame playing reached
            page.press("ArrowLeft")
            if page.eval(clock).startswith("frame 1 /"):
                break
        assert page.eval(clock).startswith("frame 1 / 2752 "), page.eval(clock)
        page.press("ArrowRight")
        page.press("ArrowRight")
        assert page.eval(clock).startswith("frame 3 / 2752 ")
        assert page.eval("Number(document.getElementById('scrub').value)") == 2
        before = page.eval("document.getElementById('view').toDataURL()")
        page.press("s")  # the side view draws another picture of the same frame
        side = page.eval("document.getElementById('view').toDataURL()")
        page.press("f")
        front = page.eval("document.getElementById('view').toDataURL()")
        page.press("r")
        assert page.eval("document.getElementById('view').toDataURL()") == before
        assert len({before, side, front}) == 3
        page.press(" ")
        assert page.eval("document.getElementById('play').textContent") == "pause"
    finally:
        page.close()


def test_every_joint_is_drawn_inside_the_canvas_above_the_controls(tmp_path):
    """CMU's T-pose arms, Bandai's hips 4.5 m from its carrier root: at frames over the take
    (set with the page's own slider), the picture the browser renders has figure pixels, none
    on the canvas' edge (clipped) and none behind the controls."""
    import cv2

    for src in (CMU, DATA / "bvh" / "bandai_dataset-2_wave-left-hand_active_011.bvh"):
        out = tmp_path / f"{src.stem}.html"
        assert CliRunner().invoke(cli, ["view", str(src), "-o", str(out)]).exit_code == 0
        frames = len(embedded(out)[0]["times"])
        page = browser.Page(out.as_uri(), tmp_path / f"profile-{src.stem}", size=(640, 480))
        try:
            page.wait("document.body.dataset.state === 'ready'")
            page.press(" ")  # paused: the frame stays where the slider puts it
            bar = page.eval("document.getElementById('bar').getBoundingClientRect().top")
            for f in (0, frames // 3, 2 * frames // 3, frames - 1):
                page.eval(f"(() => {{ const s = document.getElementById('scrub'); s.value = '{f}'; "
                          "s.dispatchEvent(new Event('input')); return true; }})()")
                url = page.eval("document.getElementById('view').toDataURL('image/png')")
                png = np.frombuffer(base64.b64decode(url.split(",", 1)[1]), np.uint8)
                rgb = cv2.imdecode(png, cv2.IMREAD_COLOR)[..., ::-1].astype(int)
                figure = np.zeros(rgb.shape[:2], dtype=bool)
                for colour in ([74, 163, 255], [255, 107, 91], [230, 230, 230]):
                    figure |= np.all(np.abs(rgb - colour) < 30, axis=-1)
                rows, cols = np.nonzero(figure)
                assert len(rows) > 100, (src.name, f)
                assert rows.min() > 2 and cols.min() > 2 and cols.max() < rgb.shape[1] - 3, (src.name, f)
                assert rows.max() < bar - 2, (src.name, f, rows.max(), bar)  # above the controls
        finally:
            page.close()
