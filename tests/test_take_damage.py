"""Takes that are damaged or cannot be made: the rest is used and the damage is said;
a device that cannot start stops `record` before any take directory exists."""

import json
import subprocess
import sys

from tests.test_edges import refused, tiny_disk
from tests.test_rawtake import make_take

from formats import rawtake


def mocap(*args):
    return subprocess.run([sys.executable, "-m", "mocap_cli.cli", *map(str, args)], capture_output=True, text=True)


def test_empty_garbage_and_missing_streams_are_reported_and_the_rest_read(tmp_path):
    take, _ = make_take(tmp_path)
    manifest = json.loads((take / "take.json").read_text()) if (take / "take.json").exists() else {}
    manifest.setdefault("streams", {})
    manifest["streams"].update({"glove-right": {"file": "glove-right.stream", "kind": "glove5dt"},
                                "kinect-body": {"file": "kinect-body.stream", "kind": "kinect2"},
                                "webcam": {"file": "webcam.stream", "kind": "webcam"},
                                "glove-left": {"file": "glove-left.stream", "kind": "glove5dt"}})
    (take / "take.json").write_text(json.dumps(manifest))
    (take / "glove-left.stream").write_bytes(bytes(range(256)) * 4)  # garbage
    rawtake.StreamWriter(take / "extra.stream", "extra", "test").close()  # a header and no samples
    t = rawtake.read_take(take)
    assert set(t.streams) == {"glove-right", "kinect-body", "extra"}
    assert t.problems["webcam"].startswith("missing") and t.problems["glove-left"].startswith("unreadable")
    assert t.problems["extra"].startswith("empty")
    r = mocap("info", take, "--json")
    info = json.loads(r.stdout)
    assert r.returncode == 0 and set(info["problems"]) == {"webcam", "glove-left", "extra"}
    assert info["streams"]["glove-right"]["samples"] == 150
    text = mocap("info", take).stdout
    assert "warning: stream webcam: missing" in text and "warning: stream glove-left: unreadable" in text


def test_solve_uses_what_it_can_and_warns(tmp_path):
    r = mocap("record", "-o", tmp_path / "take", "--simulate", "--glove", "right=usb", "--kinect", "--duration", "1")
    assert r.returncode == 0, r.stderr
    (tmp_path / "take" / "glove-right.stream").write_bytes(b"")
    r = mocap("solve", tmp_path / "take", "-o", tmp_path / "s.bvh")
    assert r.returncode == 0, r.stderr
    assert "stream glove-right skipped, unreadable" in r.stderr
    assert "the hand_right is untracked in every frame" in r.stderr
    assert (tmp_path / "s.bvh").exists()


def test_a_device_that_cannot_start_makes_no_take(tmp_path):
    take = tmp_path / "take"
    refused(mocap("record", "-o", take, "--webcam", tmp_path / "no-such-video.avi", "--duration", "1"),
            "could not start webcam", "no take was made")
    assert not take.exists()
    refused(mocap("record", "-o", take, "--glove", "right=serial:" + str(tmp_path / "ttyNONE"), "--duration", "1"),
            "glove-right", "ttyNONE", "no take was made")
    assert not take.exists()
    refused(mocap("record", "-o", take, "--glove", "right=serial:/dev/ttyUSB0:dg7", "--simulate", "--duration", "1"),
            "--glove", "unknown protocol 'dg7'")
    assert not take.exists()


def test_keep_going_records_the_others_and_names_the_failed(tmp_path):
    take = tmp_path / "take"
    video = tmp_path / "no-such-video.avi"
    r = mocap("record", "-o", take, "--webcam", video, "--glove", "right=serial:" + str(tmp_path / "ttyNONE"),
              "--duration", "1")
    refused(r, "webcam", "glove-right", "no take was made")
    from mocap_cli import simulate

    video, _ = simulate.face_video(tmp_path, seconds=2.0)  # a real video file the real webcam driver plays
    r = mocap("record", "-o", take, "--webcam", video, "--glove", "right=serial:" + str(tmp_path / "ttyNONE"),
              "--duration", "1", "--keep-going")
    assert r.returncode == 0, r.stderr
    manifest = json.loads((take / "take.json").read_text())
    assert manifest["status"] == "complete" and set(manifest["streams"]) == {"webcam"}
    assert "ttyNONE" in manifest["failed_devices"]["glove-right"]
    assert "warning: device glove-right failed to start" in r.stdout  # the summary names it
    info = mocap("info", take)
    assert "warning: device glove-right failed to start" in info.stdout and "ttyNONE" in info.stdout


def test_a_full_disk_ends_record_with_exit_2_and_keeps_what_was_written(tmp_path):
    with tiny_disk(tmp_path, "200k") as disk:
        take = disk / "take"
        r = mocap("record", "-o", take, "--simulate", "--glove", "right=usb", "--kinect", "--duration", "30")
        errors = [line for line in r.stderr.splitlines() if line.startswith("error:")]
        assert r.returncode == 2 and len(errors) == 1 and "Traceback" not in r.stderr, r.stderr
        assert "disk-full" in errors[0] and "what was written is kept" in errors[0] and str(take) in errors[0]
        assert "glove-right" in r.stdout  # the summary of what was recorded
        t = rawtake.read_take(take)
        assert t.status in ("disk-full", "killed")  # the final manifest may not fit either
        assert len(t.streams["kinect-body"].payloads) > 0


def test_two_gloves_on_one_port_make_no_take(tmp_path):
    take = tmp_path / "take"
    line = refused(mocap("record", "-o", take, "--simulate", "--glove", "right=usb0", "--glove", "left=usb0",
                         "--duration", "1"), "usb0", "already")
    assert "glove-right" in line and not take.exists()


def test_a_reader_that_goes_away_does_not_stop_the_recording(tmp_path):
    """``mocap record ... 2>&1 | head -1``: the pipes close before the recorder's first line;
    it records on and keeps the whole take."""
    take = tmp_path / "take"
    p = subprocess.Popen([sys.executable, "-m", "mocap_cli.cli", "record", "-o", str(take), "--simulate", "--glove",
                          "right=usb", "--kinect", "--duration", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()
    p.stderr.close()
    assert p.wait(timeout=120) in (0, 141)
    t = rawtake.read_take(take)
    assert t.status == "complete"
    assert len(t.streams["glove-right"].payloads) > 100 and len(t.streams["kinect-body"].payloads) > 40
