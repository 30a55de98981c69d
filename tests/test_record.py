import errno
import json
import os
import signal
import subprocess
import sys
import time

import pytest
from click.testing import CliRunner

from devices import glove5dt
from devices.errors import DeviceError
from devices.sim.glove_usb import EmulatedGlove, GloveBackend
from formats import rawtake
from mocap_cli import rig
from mocap_cli.cli import cli
from mocap_cli.record import record
from tests.terminal import interruptible


def glove_devices(faults_left=None):
    backend = GloveBackend([EmulatedGlove(0x0000, address=2), EmulatedGlove(0x0001, address=3, faults=faults_left or {})])
    gloves = glove5dt.find(backend)
    return [rig.glove_device(h, rig.pick_usb_glove(h, "usb", gloves), True) for h in ("right", "left")]


def test_simulated_rig_records_every_stream_at_full_rate(tmp_path):
    devices = rig.build([("right", "usb"), ("left", "usb")], True, "0", True, (320, 240), tmp_path)
    manifest = record(tmp_path / "take", devices, duration=3.0)
    assert manifest["status"] == "complete"
    info = rawtake.describe_take(rawtake.read_take(tmp_path / "take"))
    s = info["streams"]
    for name, rate in (("glove-right", 75.0), ("glove-left", 75.0), ("kinect-body", 30.0), ("webcam", 30.0)):
        # what must hold under load: every sample kept, none dropped, rates within 3 %
        # (gaps under load are a benchmark figure: bench/record.py)
        assert s[name]["drops"] == 0 and s[name]["errors"] == 0, (name, s[name])
        assert manifest["counts"][name]["written"] == manifest["counts"][name]["samples"] == s[name]["samples"]
        assert s[name]["rate"] == pytest.approx(rate, rel=0.03), (name, s[name]["rate"])
        assert s[name]["samples"] >= 0.9 * rate * 3.0
    assert manifest["devices"]["webcam"]["actual"]["width"] == 320
    assert manifest["devices"]["glove-left"]["hand"] == "left"


def test_a_device_failing_mid_take_is_logged_and_the_others_go_on(tmp_path):
    devices = glove_devices(faults_left={30: "unplug"})
    manifest = record(tmp_path / "take", devices, duration=1.5)
    assert manifest["counts"]["glove-left"]["state"] == "disconnected"
    assert manifest["events"][0]["device"] == "glove-left"
    t = rawtake.read_take(tmp_path / "take")
    assert len(t.streams["glove-left"].payloads) == 30
    assert len(t.streams["glove-right"].payloads) > 100


def test_existing_take_is_never_overwritten(tmp_path):
    (tmp_path / "take").mkdir()
    (tmp_path / "take" / "keep").write_text("x")
    with pytest.raises(DeviceError, match="never overwritten"):
        record(tmp_path / "take", glove_devices(), duration=0.2)
    r = CliRunner().invoke(cli, ["record", "-o", str(tmp_path / "take"), "--simulate", "--duration", "1"])
    assert r.exit_code == 2 and "never overwritten" in r.output
    assert (tmp_path / "take" / "keep").read_text() == "x"


def test_a_full_disk_stops_the_take_with_what_was_written_kept(tmp_path, monkeypatch):
    written = {"n": 0}
    real_flush = rawtake.StreamWriter.flush

    def flush(self):
        if self.path.name.startswith("glove-right"):
            written["n"] += 1
            if written["n"] > 3:
                raise OSError(errno.ENOSPC, "No space left on device")
        real_flush(self)

    monkeypatch.setattr(rawtake.StreamWriter, "flush", flush)
    monkeypatch.setattr(rawtake, "FLUSH_SECONDS", 0.1)
    manifest = record(tmp_path / "take", glove_devices(), duration=5.0)
    assert manifest["status"] == "disk-full" and manifest["duration"] < 4.0
    t = rawtake.read_take(tmp_path / "take")
    assert len(t.streams["glove-left"].payloads) > 10


def test_kill_9_loses_at_most_half_a_second(tmp_path):
    take = tmp_path / "take"
    proc = subprocess.Popen([sys.executable, "-m", "mocap_cli.cli", "record", "-o", str(take), "--simulate",
                             "--glove", "right=usb", "--kinect"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while time.time() < deadline and not (take / "kinect-body.stream").exists():
        time.sleep(0.05)
    time.sleep(3.0)
    killed_ns = time.monotonic_ns()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)
    t = rawtake.read_take(take)
    for name in ("glove-right", "kinect-body"):
        s = t.streams[name]
        assert len(s.payloads) > 30
        lost = (killed_ns - int(s.host_ns[-1])) * 1e-9
        assert lost <= 0.5 + 0.1, (name, lost)  # flushed at least every 0.5 s (+ one frame)
    r = CliRunner().invoke(cli, ["info", str(take), "--json"])
    assert r.exit_code == 0 and json.loads(r.output)["format"] == "take"
    assert json.loads((take / "take.json").read_text())["status"] == "recording"  # never finished
    assert json.loads(r.output)["status"] == "killed"
    assert "status:   killed" in CliRunner().invoke(cli, ["info", str(take)]).output


def test_ctrl_c_ends_the_take_cleanly(tmp_path):
    take = tmp_path / "take"
    proc = subprocess.Popen([sys.executable, "-m", "mocap_cli.cli", "record", "-o", str(take), "--simulate",
                             "--glove", "left=usb"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=interruptible)
    deadline = time.time() + 60
    while time.time() < deadline and not (take / "glove-left.stream").exists():
        time.sleep(0.05)
    time.sleep(1.5)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    manifest = json.loads((take / "take.json").read_text())
    assert manifest["status"] == "interrupted" and manifest["counts"]["glove-left"]["samples"] > 50
    assert json.loads(CliRunner().invoke(cli, ["info", str(take), "--json"]).output)["status"] == "interrupted"
    assert "glove-left" in out  # the summary of what was recorded
    t = rawtake.read_take(take)
    assert t.streams["glove-left"].dropped_records == 0  # closed cleanly: no torn record
