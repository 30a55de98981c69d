"""A lens from the file's own metadata: a real phone photo's Exif against another reader's
listing of its tags, movies FFmpeg wrote with Apple's QuickTime lens key, 35 mm film
geometry, and damaged or hostile files that must give fewer tags, never an error or a hang."""

import json
import struct
import subprocess
import sys

import numpy as np
from click.testing import CliRunner

from formats import exif, qtmeta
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


MOVIES = {"ffmpeg_lens_26mm.mov": ("26", 160, 120), "ffmpeg_lens_13mm.mp4": ("13.00mm", 192, 108)}


def test_movies_ffmpeg_wrote_give_the_lens_key_it_was_given():
    for name, (text, w, h) in MOVIES.items():
        found = qtmeta.keys(DATA / "video" / name)
        assert found[lens.MOVIE_LENS_KEY] == text and found["encoder"].startswith("Lavf")  # FFmpeg's own key
        deg, source = lens.from_metadata(DATA / "video" / name)
        assert deg == round(lens.from_35mm(float(text.rstrip("m")), w, h), 1) and "QuickTime" in source
    avi = DATA / "video" / "ntu_sample.avi"  # RIFF, not boxes: no keys
    assert qtmeta.keys(avi) == {} and lens.from_metadata(avi) is None


def box(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", 8 + len(body)) + kind + body


def test_apple_s_layout_a_meta_box_without_version_under_moov_or_a_track(tmp_path):
    key = lens.MOVIE_LENS_KEY.encode()
    meta = box(b"hdlr", b"\0" * 8 + b"mdta" + b"\0" * 13) + \
        box(b"keys", b"\0\0\0\0" + struct.pack(">I", 1) + box(b"mdta", key)) + \
        box(b"ilst", box(struct.pack(">I", 1), box(b"data", struct.pack(">II", 1, 0) + b"24.00mm")))
    path = tmp_path / "apple.mov"
    large = struct.pack(">I4sQ", 1, b"meta", 16 + len(meta)) + meta  # a 64-bit size, as a writer may use
    for moov in (box(b"moov", box(b"meta", meta)), box(b"moov", box(b"trak", box(b"meta", meta))), box(b"moov", large)):
        path.write_bytes(box(b"ftyp", b"qt  \0\0\0\0") + box(b"mdat", b"\0" * 64) + moov)
        assert qtmeta.keys(path) == {lens.MOVIE_LENS_KEY: "24.00mm"}


def test_damaged_movies_give_fewer_keys_never_an_error(tmp_path):
    data = (DATA / "video" / "ffmpeg_lens_26mm.mov").read_bytes()
    moov = data.index(b"moov") - 4
    rng = np.random.default_rng(11)
    path = tmp_path / "damaged.mov"
    for cut in [*range(0, 24), *range(moov, len(data), 37)]:
        path.write_bytes(data[:cut])
        assert set(qtmeta.keys(path)) <= {lens.MOVIE_LENS_KEY, "encoder"}
    for _ in range(300):
        b = bytearray(data)
        for at in rng.integers(moov, len(data), 3):
            b[at] = rng.integers(0, 256)
        path.write_bytes(bytes(b))
        qtmeta.keys(path)
        lens.from_metadata(path)
    # empty, zeros, a 64-bit size past the end, a box to the end of the file, a child larger than its parent
    for body in (b"", b"\0" * 64, struct.pack(">I4sQ", 1, b"moov", 2 ** 62), struct.pack(">I4s", 0, b"free") + b"x" * 9,
                 struct.pack(">I4s", 9, b"moov") + box(b"meta", b"")):
        path.write_bytes(body)
        assert qtmeta.keys(path) == {}


def test_record_keeps_the_lens_of_a_movie_s_metadata(tmp_path):
    take = tmp_path / "take"
    r = CliRunner().invoke(cli, ["record", "-o", str(take), "--webcam", str(DATA / "video" / "ffmpeg_lens_26mm.mov")])
    assert r.exit_code == 0, r.output
    device = json.loads((take / "take.json").read_text())["devices"]["webcam"]
    assert device["fov_deg"] == round(lens.from_35mm(26, 160, 120), 1) and "QuickTime" in device["fov_source"]
