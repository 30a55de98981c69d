"""A photo's lens from its own Exif: a real phone photo against another reader's listing of
its tags, 35 mm film geometry, and damaged or hostile files that must give fewer tags,
never an error or a hang."""

import json
import struct
import subprocess
import sys

import numpy as np
from click.testing import CliRunner

from formats import exif
from mocap_cli.cli import cli
from mocap_cli.solve import lens
from tests.conftest import DATA

PHONE = DATA / "images" / "iphone6_exif.jpg"


def test_a_phone_photo_s_lens_tags_are_the_ones_another_reader_lists():
    # exif-py's listing in the sample repository (`dump`): FocalLengthIn35mmFilm 57,
    # FocalLength 83/20, ExifImageWidth 3264, ExifImageLength 2448; orientation 1 (Pillow's)
    assert exif.lens_tags(PHONE.read_bytes()) == {"focal_35mm": 57, "focal_mm": 4.15, "orientation": 1,
                                                  "width": 3264, "height": 2448}
    assert exif.lens_tags((DATA / "images" / "xmp_no_exif.jpg").read_bytes()) == {"width": 636, "height": 227}
    assert exif.lens_tags((DATA / "images" / "astronaut.jpg").read_bytes()).keys() == {"width", "height"}


def test_35mm_equivalents_follow_the_film_s_geometry():
    # a 3:2 frame is 35 mm film's own shape: its width is the film's 36 mm
    for f in (18.0, 28.0, 50.0):
        assert abs(lens.from_35mm(f, 6000, 4000) - np.degrees(2 * np.arctan(18.0 / f))) < 1e-9
    # on a 4:3 frame the same diagonal angle spreads over a narrower width
    assert lens.from_35mm(28.0, 4000, 3000) < lens.from_35mm(28.0, 6000, 4000)
    got = lens.from_metadata(PHONE)
    diagonal = 2 * np.arctan(np.hypot(36, 24) / 2 / 57)
    assert got[0] == round(np.degrees(2 * np.arctan(np.tan(diagonal / 2) * 0.8)), 1) == 33.8
    assert "FocalLengthIn35mmFilm 57" in got[1]
    for other in ("astronaut.jpg", "xmp_no_exif.jpg", "missing.jpg"):  # no Exif lens, no Exif, no file
        assert lens.from_metadata(DATA / "images" / other) is None


def test_a_turned_photo_gives_the_lens_across_the_frame_as_shown(tmp_path):
    data = PHONE.read_bytes()
    app1 = data.index(b"Exif\0\0")
    tiff = app1 + 6
    order = "<" if data[tiff:tiff + 2] == b"II" else ">"
    ifd0 = tiff + struct.unpack_from(order + "I", data, tiff + 4)[0]
    (count,) = struct.unpack_from(order + "H", data, ifd0)
    for i in range(count):  # set the orientation entry to 6 (turned a quarter: shown portrait)
        at = ifd0 + 2 + 12 * i
        if struct.unpack_from(order + "H", data, at)[0] == 0x0112:
            data = data[:at + 8] + struct.pack(order + "H", 6) + data[at + 10:]
    turned = tmp_path / "turned.jpg"
    turned.write_bytes(data)
    assert exif.lens_tags(data)["orientation"] == 6
    assert lens.from_metadata(turned)[0] == round(lens.from_35mm(57, 2448, 3264), 1)


def test_damaged_photos_give_fewer_tags_never_an_error():
    data = PHONE.read_bytes()
    start = data.index(b"Exif\0\0")
    rng = np.random.default_rng(7)
    for cut in [*range(0, 40), *rng.integers(40, start + 20000, 200)]:  # every early cut, then some
        exif.lens_tags(data[:cut])
    for _ in range(300):  # bytes of the Exif segment and the markers before it changed at random
        b = bytearray(data[:start + 30000])
        for at in rng.integers(2, start + 3000, 4):
            b[at] = rng.integers(0, 256)
        tags = exif.lens_tags(bytes(b))
        assert set(tags) <= {"focal_35mm", "focal_mm", "orientation", "width", "height"}
    loop = bytearray(data[:start + 30000])  # IFD0's Exif pointer aimed back at IFD0 itself
    tiff = start + 6
    order = "<" if loop[tiff:tiff + 2] == b"II" else ">"
    ifd0 = struct.unpack_from(order + "I", loop, tiff + 4)[0]
    (count,) = struct.unpack_from(order + "H", loop, tiff + ifd0)
    for i in range(count):
        at = tiff + ifd0 + 2 + 12 * i
        if struct.unpack_from(order + "H", loop, at)[0] == 0x8769:
            struct.pack_into(order + "I", loop, at + 8, ifd0)
    assert "focal_35mm" not in exif.lens_tags(bytes(loop))


def test_record_keeps_the_lens_of_a_photo_s_exif(tmp_path):
    take = tmp_path / "take"
    r = CliRunner().invoke(cli, ["record", "-o", str(take), "--webcam", str(PHONE)])
    assert r.exit_code == 0, r.output
    device = json.loads((take / "take.json").read_text())["devices"]["webcam"]
    assert device["fov_deg"] == 33.8 and device["fov_source"].startswith("the file's Exif")
    r = CliRunner().invoke(cli, ["record", "-o", str(tmp_path / "given"), "--webcam", str(PHONE), "--fov", "60"])
    device = json.loads((tmp_path / "given" / "take.json").read_text())["devices"]["webcam"]
    assert device["fov_deg"] == 60.0 and device["fov_source"] == "given (record --fov)"


def with_exif(jpeg: bytes, focal_35mm: int) -> bytes:
    """``jpeg`` with an Exif APP1 segment (big-endian TIFF) holding only IFD0's pointer to an
    Exif IFD whose one entry is FocalLengthIn35mmFilm, right after the SOI marker."""
    exif_ifd = 8 + 2 + 12 + 4  # the TIFF header, IFD0's count, its one entry, its next-IFD offset
    tiff = (b"MM" + struct.pack(">HI", 42, 8) + struct.pack(">H", 1) + struct.pack(">HHII", 0x8769, 4, 1, exif_ifd)
            + struct.pack(">I", 0) + struct.pack(">H", 1) + struct.pack(">HHIHH", 0xA405, 3, 1, focal_35mm, 0)
            + struct.pack(">I", 0))
    body = b"Exif\0\0" + tiff
    return jpeg[:2] + b"\xff\xe1" + struct.pack(">H", len(body) + 2) + body + jpeg[2:]


def test_solve_says_the_lens_came_from_the_photo_s_exif(tmp_path):
    import pytest

    pytest.importorskip("mediapipe")
    from tests import h36m

    photo, _, _ = h36m.frames()[0]
    tagged = tmp_path / "tagged.jpg"
    tagged.write_bytes(with_exif(photo.read_bytes(), 45))
    assert exif.lens_tags(tagged.read_bytes())["focal_35mm"] == 45
    take = tmp_path / "take"
    mocap = [sys.executable, "-m", "mocap_cli.cli"]  # a child process: this one stays without a MediaPipe graph
    recorded = subprocess.run([*mocap, "record", "-o", str(take), "--webcam", str(tagged)], capture_output=True)
    assert recorded.returncode == 0
    r = subprocess.run([*mocap, "solve", str(take), "-o", str(tmp_path / "body.bvh"), "--body", "webcam", "--face",
                        "none", "--no-feet"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    expected = round(lens.from_35mm(45, 1000, 1002), 1)  # the Human3.6M photos are 1000 x 1002
    assert f"the lens taken as {expected:.0f} degrees horizontal, the file's Exif (FocalLengthIn35mmFilm 45 mm)" \
        in r.stderr
