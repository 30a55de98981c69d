"""Previews of any rig: both sides coloured, nothing clipped, the codec said."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from mocap_cli.cli import cli
from mocap_cli.preview import BACKGROUND, CAPTION, COLOURS, TILE
from tests.conftest import DATA

RIGS = [DATA / "bvh" / "assimp_01_01.bvh",  # CMU: T-pose arms in the first frame
        DATA / "bvh" / "bandai_dataset-2_wave-left-hand_active_011.bvh",  # hips 4.5 m from its carrier root
        DATA / "fbx" / "mixamo_punching_left.fbx",  # mixamorig: names
        DATA / "bvh" / "mocapnet_daz_cmu_49_04.bvh"]  # lShldr / rForeArm names


@pytest.mark.parametrize("src", RIGS, ids=lambda p: p.stem)
def test_every_rig_is_drawn_with_both_sides_and_nothing_clipped(src, tmp_path):
    out = tmp_path / "p.png"
    r = CliRunner().invoke(cli, ["preview", str(src), "-o", str(out), "--frames", "4"])
    assert r.exit_code == 0, r.output
    sheet = cv2.imread(str(out))
    assert sheet.shape == (TILE[1], 4 * TILE[0], 3)
    for k in range(4):
        tile = sheet[:, k * TILE[0]:(k + 1) * TILE[0]]
        for side in ("left", "right"):
            assert np.all(np.abs(tile.astype(int) - COLOURS[side]) < 20, axis=-1).sum() > 30, (k, side)
        figure = ~np.all(np.abs(tile.astype(int) - BACKGROUND) < 12, axis=-1)
        figure[TILE[1] - CAPTION:, :120] = False  # the time caption
        rows, cols = np.nonzero(figure)
        assert rows.min() > 1 and cols.min() > 1 and cols.max() < TILE[0] - 2, (k, "touches an edge: clipped")
        assert rows.max() < TILE[1] - CAPTION + 4, (k, "into the caption")


def test_an_mp4_says_its_codec_and_when_it_fell_back(tmp_path):
    r = CliRunner().invoke(cli, ["preview", str(RIGS[0]), "-o", str(tmp_path / "p.mp4"), "--fps", "10"])
    assert r.exit_code == 0, r.output
    said = r.output.strip().splitlines()[-1]
    assert said.endswith(": H.264") or said.endswith(": MPEG-4 Part 2 (this OpenCV build has no H.264 encoder)"), said
    cap = cv2.VideoCapture(str(tmp_path / "p.mp4"))
    fourcc = int(cap.get(cv2.CAP_PROP_FOURCC)).to_bytes(4, "little").decode(errors="replace")
    cap.release()
    assert fourcc.lower() in (("avc1", "h264") if said.endswith("H.264") else ("mp4v", "fmp4")), fourcc  # FFmpeg names MPEG-4 Part 2 FMP4
