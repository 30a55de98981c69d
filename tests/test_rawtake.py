import json
import struct

import numpy as np
import pytest
from click.testing import CliRunner

from formats import FormatError, rawtake
from mocap_cli.cli import cli


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def make_take(tmp_path, glove_samples=150, body_samples=60, skip=()):
    take = tmp_path / "take01"
    take.mkdir()
    clock = Clock()
    glove = rawtake.StreamWriter(take / "glove-right.stream", "glove-right", "glove5dt",
                                 {"dtype": ">u2", "shape": [16]}, clock=clock)
    body = rawtake.StreamWriter(take / "kinect-body.stream", "kinect-body", "kinect2", clock=clock)
    rng = np.random.default_rng(0)
    words = rng.integers(0, 4096, (glove_samples, 16)).astype(">u2")
    t0 = 10_000_000_000
    for i in range(glove_samples):
        clock.t = i / 75
        if i in skip:
            glove.sequence += 1  # the device's sample i never arrived
            continue
        glove.append(t0 + int(i * 1e9 / 75), i / 75 + 0.003, words[i].tobytes())
    for i in range(body_samples):
        clock.t = i / 30
        body.append(t0 + int(i * 1e9 / 30), float(i), b"x" * (100 + i))
    glove.close()
    body.close()
    rawtake.write_manifest(take, {"format": "mocap-take", "clock": "monotonic_ns",
                                  "streams": {"glove-right": {"file": "glove-right.stream"},
                                              "kinect-body": {"file": "kinect-body.stream"}},
                                  "counts": {"kinect-body": {"errors": 2}}})
    return take, words


def test_streams_read_back_bit_for_bit(tmp_path):
    take, words = make_take(tmp_path)
    t = rawtake.read_take(take)
    g = t.streams["glove-right"]
    np.testing.assert_array_equal(g.array(">u2", (16,)), words)
    assert g.kind == "glove5dt" and g.layout["shape"] == [16]
    np.testing.assert_allclose(np.diff(g.times()), 1 / 75, atol=1e-9)
    b = t.streams["kinect-body"]
    assert [len(p) for p in b.payloads] == [100 + i for i in range(60)]  # variable-length records
    info = rawtake.describe_take(t)
    assert info["streams"]["glove-right"]["rate"] == pytest.approx(75.0, rel=1e-6)
    assert info["streams"]["kinect-body"]["errors"] == 2
    assert info["duration"] == pytest.approx(149 / 75)


def test_gaps_and_drops_are_reported(tmp_path):
    take, _ = make_take(tmp_path, skip=range(40, 50))
    s = rawtake.describe_take(rawtake.read_take(take))["streams"]["glove-right"]
    assert s["samples"] == 140 and s["drops"] == 10 and s["gaps"] == 1


@pytest.mark.parametrize("cut", [1, 5, 20])
def test_a_torn_last_record_is_dropped_and_reported(tmp_path, cut):
    take, words = make_take(tmp_path)
    f = take / "glove-right.stream"
    f.write_bytes(f.read_bytes()[:-cut])
    s = rawtake.read_stream(f)
    assert len(s.payloads) == 149 and s.dropped_records == 1 and "torn" in s.problem
    np.testing.assert_array_equal(s.array(">u2", (16,)), words[:149])
    r = CliRunner().invoke(cli, ["info", str(take), "--json"])
    info = json.loads(r.output)
    assert info["streams"]["glove-right"]["errors"] == 1 and info["streams"]["glove-right"]["samples"] == 149


def test_corrupt_record_and_bad_files(tmp_path):
    take, _ = make_take(tmp_path)
    f = take / "kinect-body.stream"
    data = bytearray(f.read_bytes())
    data[-5] ^= 0xFF
    f.write_bytes(bytes(data))
    s = rawtake.read_stream(f)
    assert len(s.payloads) == 59 and "last record" in s.problem and s.dropped_records == 1
    (tmp_path / "x.stream").write_bytes(b"hello")
    with pytest.raises(FormatError, match="MOCAPRAW"):
        rawtake.read_stream(tmp_path / "x.stream")
    with pytest.raises(FormatError, match="take.json"):
        rawtake.read_take(tmp_path)


def test_flushed_at_least_every_half_second(tmp_path):
    clock = Clock()
    w = rawtake.StreamWriter(tmp_path / "s.stream", "s", "test", clock=clock)
    for i in range(100):
        clock.t = i / 100
        w.append(i, 0.0, b"abc")
        on_disk = len(rawtake.read_stream(tmp_path / "s.stream").payloads)
        assert i + 1 - on_disk <= 51  # at most 0.5 s of samples unflushed
    w.close()
    assert len(rawtake.read_stream(tmp_path / "s.stream").payloads) == 100
    with pytest.raises(FileExistsError):
        rawtake.StreamWriter(tmp_path / "s.stream", "s", "test")


def test_info_text_of_a_take(tmp_path):
    take, _ = make_take(tmp_path)
    r = CliRunner().invoke(cli, ["info", str(take)])
    assert r.exit_code == 0 and "glove-right" in r.output and "75.00" in r.output


def record_offsets(data: bytes) -> list[int]:
    """Where each record of a stream file starts, from the layout in the module docstring
    (8-byte magic, uint16 version, uint32 header length, header; uint32 length, uint32
    CRC, body), parsed here without the reader."""
    (hlen,) = struct.unpack_from("<I", data, 10)
    pos, out = 14 + hlen, []
    while pos < len(data):
        out.append(pos)
        (length,) = struct.unpack_from("<I", data, pos)
        pos += 8 + length
    return out


@pytest.mark.parametrize("where", ["body", "length"])
def test_a_corrupt_record_mid_stream_is_skipped_and_reading_goes_on(tmp_path, where):
    take, _ = make_take(tmp_path)
    f = take / "kinect-body.stream"
    data = bytearray(f.read_bytes())
    offsets = record_offsets(bytes(data))
    assert len(offsets) == 60
    victim = offsets[20]
    if where == "body":
        data[victim + 8 + 30] ^= 0x5A  # a flipped byte in record 20's body: its length prefix is intact
    else:
        data[victim + 1] ^= 0x7F  # record 20's length prefix itself: find the next record by scanning
    f.write_bytes(bytes(data))
    s = rawtake.read_stream(f)
    assert len(s.payloads) == 59  # only record 20 is lost, not the 39 after it
    assert list(s.sequence) == [i for i in range(60) if i != 20]
    assert s.dropped_records == 1 and "byte" in s.problem
    stats = rawtake.stream_stats(s)
    assert stats["errors"] == 1 and stats["drops"] == 0 and stats["samples"] == 59


def test_two_corrupt_records_in_a_row_count_as_two(tmp_path):
    take, _ = make_take(tmp_path)
    f = take / "kinect-body.stream"
    data = bytearray(f.read_bytes())
    offsets = record_offsets(bytes(data))
    for k in (30, 31):
        data[offsets[k] + 8 + 30] ^= 0x01
    f.write_bytes(bytes(data))
    s = rawtake.read_stream(f)
    assert len(s.payloads) == 58 and s.dropped_records == 2 and 30 not in s.sequence and 31 not in s.sequence


def test_info_says_whether_a_kinect_kept_its_face_stream(tmp_path):
    """The recorder's note of the SDK face stream under the Kinect's stream; a manifest whose
    devices are not a mapping (a file someone else made) is described without it."""
    take, _ = make_take(tmp_path)
    info = rawtake.describe_take(rawtake.read_take(take))
    info["devices"] = {"kinect-body": {"face": "the SDK's face rotation\nof each tracked body", "face_frames": 57}}
    text = rawtake.render_take(info)
    body = text.splitlines().index(next(r for r in text.splitlines() if r.startswith("kinect-body")))
    assert text.splitlines()[body + 1] == "  face: the SDK's face rotation of each tracked body (57 faces)"
    for devices in (["kinect-body"], {"kinect-body": "face"}, {"kinect-body": {"face": 3}}):
        info["devices"] = devices
        assert "face:" not in rawtake.render_take(info)


def test_info_says_a_webcam_s_lens_and_whether_its_frames_are_mirrored(tmp_path):
    """The lens and mirroring the take keeps for a webcam (what ``solve`` will assume), one line
    under its stream; values of other types (a hostile manifest) are left out."""
    take, _ = make_take(tmp_path)
    info = rawtake.describe_take(rawtake.read_take(take))
    name = next(iter(info["streams"]))
    cases = {
        "  camera: 84.1 degrees horizontal (the file's QuickTime lens key); its frames mirrored":
            {"fov_deg": 84.1, "fov_source": "the file's\nQuickTime lens key", "mirrored": True},
        "  camera: 47.0 degrees horizontal": {"fov_deg": 47, "mirrored": "yes"},
        "  camera: its frames mirrored": {"fov_deg": "wide", "mirrored": True},
    }
    for line, device in cases.items():
        info["devices"] = {name: device}
        assert line in rawtake.render_take(info).splitlines()
    for device in ({"fov_deg": True}, {"mirrored": 1}, {}):
        info["devices"] = {name: device}
        assert "camera:" not in rawtake.render_take(info)
