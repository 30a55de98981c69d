"""VMC out of mocap, read by an independent OSC decoder (python-osc) on 127.0.0.1: the
addresses and types, Unity's bone names, the Unity-space pose composed back with scipy's
rotations against the file's own world pose, and the send rate."""

import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from click.testing import CliRunner
from pythonosc.osc_packet import OscPacket
from scipy.spatial.transform import Rotation

import formats
from formats import skeletons
from mocap_cli.cli import cli
from mocap_cli.retarget import retarget
from tests.conftest import DATA

WALK = DATA / "bvh" / "bvhtoolbox_walk01.bvh"
HUMAN_BODY_BONES = {"Hips", "Spine", "Chest", "UpperChest", "Neck", "Head", "LeftEye", "RightEye", "Jaw",
                    *(f"{s}{b}" for s in ("Left", "Right") for b in (
                        "Shoulder", "UpperArm", "LowerArm", "Hand", "UpperLeg", "LowerLeg", "Foot", "Toes",
                        *(f"{f}{k}" for f in ("Thumb", "Index", "Middle", "Ring", "Little")
                          for k in ("Proximal", "Intermediate", "Distal"))))}


class Receiver:
    """A UDP socket on 127.0.0.1 keeping every datagram and when it came."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.packets, self.times = [], []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while not self.stop.is_set():
            try:
                data, _ = self.sock.recvfrom(65536)
            except socket.timeout:
                continue
            self.times.append(time.perf_counter())
            self.packets.append(data)

    def close(self):
        self.stop.set()
        self.thread.join()
        self.sock.close()


@pytest.fixture
def receiver():
    r = Receiver()
    yield r
    r.close()


def stream(*args, seconds: float = 2.0):
    """``mocap stream`` in a child process, as a user runs it."""
    return subprocess.run([sys.executable, "-m", "mocap_cli.cli", "stream", *map(str, args)], capture_output=True,
                          text=True, timeout=60 + seconds)


def test_every_frame_is_one_bundle_of_vmc_messages_in_unity_space(receiver):
    r = stream(WALK, "--vmc", f"127.0.0.1:{receiver.port}", "--speed", "4")
    assert r.returncode == 0, r.stderr
    time.sleep(0.3)
    walk = formats.read(WALK)
    assert len(receiver.packets) == walk.frames
    on_unity = retarget(walk, skeletons.game_rig("unity"))
    _, world = on_unity.world()
    for f in (0, walk.frames // 2, walk.frames - 1):
        packet = OscPacket(receiver.packets[f])
        messages = [(m.message.address, m.message.params) for m in packet.messages]
        addresses = [a for a, _ in messages]
        assert addresses[:3] == ["/VMC/Ext/OK", "/VMC/Ext/T", "/VMC/Ext/Root/Pos"]
        assert messages[0][1][0] == 1 and messages[1][1][0] == pytest.approx(walk.times[f] - walk.times[0], abs=1e-6)
        bones = {p[0]: np.array(p[1:], dtype=float) for a, p in messages if a == "/VMC/Ext/Bone/Pos"}
        assert set(bones) == HUMAN_BODY_BONES
        assert all(len(v) == 7 for v in bones.values())
        # compose the received local poses in Unity's space with scipy, parents first
        sk = on_unity.skeleton
        pos, rot = {}, {}
        for j, name in enumerate(sk.names):
            p, q = bones[name][:3], Rotation.from_quat(bones[name][3:])
            parent = sk.parents[j]
            if parent < 0:
                pos[name], rot[name] = p, q
            else:
                pn = sk.names[parent]
                pos[name], rot[name] = pos[pn] + rot[pn].apply(p), rot[pn] * q
        ours = world[f] * [-1.0, 1.0, 1.0]  # Unity's x is our -x
        got = np.array([pos[n] for n in sk.names])
        np.testing.assert_allclose(got, ours, atol=2e-5)  # float32 on the wire


def test_a_60_fps_file_streams_60_bundles_a_second(receiver, tmp_path):
    walk60 = tmp_path / "walk60.bvh"
    formats.write(walk60, formats.read(WALK).resample(60.0).slice(0, 1.0))  # one second: --loop repeats it
    r = stream(walk60, "--vmc", f":{receiver.port}", "--loop", "--duration", "3", seconds=3)
    assert r.returncode == 0, r.stderr
    time.sleep(0.3)
    t = np.array(receiver.times)
    rate = (len(t) - 1) / (t[-1] - t[0])
    print(f"received {len(t)} bundles, {rate:.3f} per second (goal 60 +- 1 %)")
    assert abs(rate - 60.0) <= 0.6 and len(t) >= 170  # three laps of the one-second file
    assert "sent" in r.stderr and "late" in r.stderr


def test_a_bad_address_is_one_line():
    r = CliRunner().invoke(cli, ["stream", str(WALK), "--vmc", "localhost:port"])
    assert r.exit_code == 2 and "expected HOST:PORT" in r.output
