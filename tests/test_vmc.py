"""VMC out of mocap, read by an independent OSC decoder (python-osc) on 127.0.0.1: the
addresses and types, Unity's bone names, the Unity-space pose composed back with scipy's
rotations against the file's own world pose, and the send rate."""

import json
import os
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

ROOT = DATA.parents[1]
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


def unity_world(bones: dict, sk) -> np.ndarray:
    """World positions (J, 3) of ``sk``'s joints from the received local poses in Unity's
    space (name -> x, y, z, qx, qy, qz, qw), composed with scipy's rotations, parents first."""
    pos, rot = {}, {}
    for j, name in enumerate(sk.names):
        p, q = bones[name][:3], Rotation.from_quat(bones[name][3:])
        parent = sk.parents[j]
        if parent < 0:
            pos[name], rot[name] = p, q
        else:
            pn = sk.names[parent]
            pos[name], rot[name] = pos[pn] + rot[pn].apply(p), rot[pn] * q
    return np.array([pos[n] for n in sk.names])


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
        ours = world[f] * [-1.0, 1.0, 1.0]  # Unity's x is our -x
        got = unity_world(bones, on_unity.skeleton)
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


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_vmc_performer_is_recorded_and_solves_like_the_file_it_sent(tmp_path):
    """``record --vmc-in`` takes what ``mocap stream`` sends (malformed datagrams among it
    dropped and counted); ``solve`` turns it into the performer, whose limbs point as they do
    when the file is retargeted onto the performer directly."""
    port = free_port()
    take = tmp_path / "take"
    rec = subprocess.Popen([sys.executable, "-m", "mocap_cli.cli", "record", "-o", str(take), "--vmc-in",
                            f"127.0.0.1:{port}", "--duration", "7"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True)
    try:
        time.sleep(2.0)  # the recorder is listening
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for junk in (b"not osc", b"/VMC/Ext/Bone/Pos\0\0\0,sff", b"#bundle\0" + bytes(8) + b"\0\0\0\x08xx",
                         b"/other/app\0\0,i\0\0" + bytes(4)):
                s.sendto(junk, ("127.0.0.1", port))
        r = stream(WALK, "--vmc", f"127.0.0.1:{port}")
        assert r.returncode == 0, r.stderr
        out, err = rec.communicate(timeout=30)
    finally:
        rec.kill()
    assert rec.returncode == 0, err
    manifest = json.loads((take / "take.json").read_text())
    facts = manifest["devices"]["vmc"]
    walk = formats.read(WALK)
    assert facts["packets"] == walk.frames and facts["malformed_dropped"] == 3 and facts["not_vmc_dropped"] == 1
    r = CliRunner().invoke(cli, ["solve", str(take), "--no-feet", "-o", str(tmp_path / "solved.bvh")])
    assert r.exit_code == 0, r.output
    solved = formats.read(tmp_path / "solved.bvh")
    direct = retarget(walk, skeletons.performer())
    _, ps = solved.world()
    _, pd = direct.world()
    n = min(solved.frames, direct.frames) - 2
    worst = 0.0
    for s in ("Left", "Right"):
        for a, b in (("Shoulder", "Elbow"), ("Elbow", "Wrist"), ("Hip", "Knee"), ("Knee", "Ankle")):
            i, j = solved.skeleton.index(a + s), solved.skeleton.index(b + s)
            d0 = pd[1:n, j] - pd[1:n, i]
            d1 = ps[1:n, j] - ps[1:n, i]
            cos = np.sum(d0 * d1, -1) / np.linalg.norm(d0, axis=-1) / np.linalg.norm(d1, axis=-1)
            worst = max(worst, float(np.median(np.degrees(np.arccos(np.clip(cos, -1, 1))))))
    print(f"limbs of the recorded VMC performer against the file retargeted directly: worst median {worst:.2f} deg")
    assert worst < 3.0


def test_live_streams_the_simulated_rig_while_recording_it_whole(receiver, tmp_path):
    """``mocap live --simulate --record``: the body at its rate, each hand's fingers at the
    glove's, the face's VRM blend shapes, Unity's bone names, and the take as ``record``
    writes it (no sample dropped)."""
    take = tmp_path / "take"
    r = subprocess.run([sys.executable, "-m", "mocap_cli.cli", "live", "--simulate", "--vmc",
                        f"127.0.0.1:{receiver.port}", "--record", str(take), "--duration", "6"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    time.sleep(0.3)
    whole, fingers, faces = [], [], []
    for data in receiver.packets:
        messages = [m.message for m in OscPacket(data).messages]
        bones = {m.params[0] for m in messages if m.address == "/VMC/Ext/Bone/Pos"}
        (whole if "Hips" in bones else fingers).append(bones)
        shapes = {m.params[0]: m.params[1] for m in messages if m.address == "/VMC/Ext/Blend/Val"}
        if shapes:
            assert messages[-1].address == "/VMC/Ext/Blend/Apply"  # the values, then apply them
            faces.append(shapes)
    assert faces and all(set(f) == {"A", "I", "U", "E", "O", "Blink", "Blink_L", "Blink_R"} and
                         all(0.0 <= v <= 1.0 for v in f.values()) for f in faces)
    assert whole and all(b == HUMAN_BODY_BONES for b in whole)
    assert fingers and all(b <= HUMAN_BODY_BONES and all("Proximal" in n or "Intermediate" in n or "Distal" in n
                                                         for n in b) for b in fingers)
    manifest = json.loads((take / "take.json").read_text())
    counts = manifest["counts"]
    assert manifest["status"] == "complete" and all(c["drops"] == 0 and c["written"] == c["samples"]
                                                    for c in counts.values())
    body_rate = len(whole) / manifest["duration"]
    assert 25.0 <= body_rate <= 31.0, body_rate  # the body's 30 Hz, less the first frames of no body
    assert len(fingers) > len(whole)  # two gloves at 75 Hz
    assert "latency" in r.stderr and "body bundles" in r.stderr


def test_live_finds_the_body_in_colour_and_depth_and_follows_the_card(receiver, tmp_path):
    """``mocap live --kinect-mode rgbd``: the simulated Kinect's colour + depth frames (a
    portrait card under a known motion), the body found by MediaPipe in its own process as
    fast as it keeps up, each bundle a whole Unity body going with the card (its 0.30 m
    sway and 0.30 m approach, peak to peak), and the take whole."""
    pytest.importorskip("mediapipe")
    from mocap_cli import simulate

    take = tmp_path / "take"
    r = subprocess.run([sys.executable, "-m", "mocap_cli.cli", "live", "--simulate", "--kinect-mode", "rgbd",
                        "--vmc", f"127.0.0.1:{receiver.port}", "--record", str(take), "--duration", "11"],
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr
    time.sleep(0.3)
    unity = skeletons.game_rig("unity")
    shoulders, heads = [], []
    for data in receiver.packets:
        bones = {m.message.params[0]: np.array(m.message.params[1:], dtype=float)
                 for m in OscPacket(data).messages if m.message.address == "/VMC/Ext/Bone/Pos"}
        assert set(bones) == HUMAN_BODY_BONES
        world = unity_world(bones, unity)
        left, right = world[unity.index("LeftUpperArm")], world[unity.index("RightUpperArm")]
        shoulders.append((left + right) / 2)
        y = shoulders[-1][1]
        heads.append((world[unity.index("Head")][1] - y, y - world[unity.index("Hips")][1]))
        assert 0.2 <= np.linalg.norm(left - right) <= 0.55
    manifest = json.loads((take / "take.json").read_text())
    rate = len(shoulders) / manifest["duration"]
    assert rate >= 5.0, rate  # MediaPipe's rate on a shared 2-core machine: ~15 Hz here
    assert manifest["status"] == "complete" and all(c["drops"] == 0 for c in manifest["counts"].values())
    twin = simulate.rgbd_twin()
    travel = np.ptp(np.array(shoulders), axis=0)
    print(f"rgbd live: {rate:.1f} bundles/s, shoulders' travel {travel.round(3)} m (card: {2 * twin.sway:.2f} sway, "
          f"{2 * twin.approach:.2f} approach); {r.stderr.strip().splitlines()[-1]}")
    # the body goes with the card (the hips MediaPipe guesses below the portrait wander, and
    # the spine between them and the shoulders has the performer's length: not the card's
    # travel exactly; the joints themselves are checked against the offline solve's in test_pose)
    assert 0.5 * twin.sway < travel[0] < 4 * twin.sway and 0.5 * twin.approach < travel[2] < 4 * twin.approach
    above = np.median(heads, axis=0)
    assert above[0] > 0.02 and above[1] > 0.1, above  # head over shoulders over hips: the body stands upright
    assert "the body by MediaPipe's full landmark model" in r.stderr.strip().splitlines()[-1]


def test_live_hands_its_pose_model_to_the_body_process(receiver):
    """``mocap live --pose-model lite``: the body's own process says it loaded the lite landmark
    model (the closing line), and the bodies it finds go out as VMC bones."""
    pytest.importorskip("mediapipe")
    from tests import pose_models

    with pose_models.installed("lite"):
        r = subprocess.run([sys.executable, "-m", "mocap_cli.cli", "live", "--simulate", "--kinect-mode", "rgbd",
                            "--pose-model", "lite", "--vmc", f"127.0.0.1:{receiver.port}", "--duration", "4"],
                           capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert "the body by MediaPipe's lite landmark model" in last and "sent 0 body" not in last, last
    time.sleep(0.3)
    assert any("/VMC/Ext/Bone/Pos" in {m.message.address for m in OscPacket(data).messages}
               for data in receiver.packets)


def test_a_pose_model_without_a_colour_and_depth_kinect_is_one_line_and_nothing_recorded(tmp_path):
    """``live --pose-model`` with only the SDK's body (no MediaPipe runs live): one line, exit 2,
    no take."""
    take = tmp_path / "take"
    r = subprocess.run([sys.executable, "-m", "mocap_cli.cli", "live", "--simulate", "--pose-model", "lite",
                        "--vmc", f"127.0.0.1:{free_port()}", "--record", str(take), "--duration", "1"],
                       capture_output=True, text=True, timeout=120)
    lines = [x for x in r.stderr.splitlines() if x.startswith("error:")]
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert "--pose-model" in lines[0] and "--kinect-mode rgbd" in lines[0] and not take.exists()


def test_live_colour_and_depth_without_the_pose_extra_says_which_to_install(receiver, tmp_path):
    """The body's process cannot import MediaPipe (a ``mediapipe`` module that fails to
    import, first on the path): the take is still recorded whole and the summary says which
    extra would find the body."""
    (tmp_path / "mediapipe.py").write_text("raise ImportError('hidden for this test')\n")
    take = tmp_path / "take"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    r = subprocess.run([sys.executable, "-m", "mocap_cli.cli", "live", "--simulate", "--kinect-mode", "rgbd",
                        "--vmc", f"127.0.0.1:{receiver.port}", "--record", str(take), "--duration", "3"],
                       capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr
    assert "no body: a body from colour video needs the pose extra: pip install 'mocap-cli[pose]'" in r.stderr
    assert "sent 0 body bundles" in r.stderr and not receiver.packets
    manifest = json.loads((take / "take.json").read_text())
    assert manifest["status"] == "complete" and manifest["counts"]["kinect-rgbd"]["written"] > 0


def test_the_live_body_solve_turns_every_joint_as_the_offline_one():
    """A real recording (NTU RGB+D) frame by frame through the live path's float solve
    against the offline solve's arrays: the same rotations."""
    from formats import bodies
    from formats import rotations as rot
    from mocap_cli.solve import causal, kinect

    rec = bodies.read(DATA / "kinect" / "ntu_S001C001P001R001A001.skeleton")
    person = rec.order()[0]
    camera = rec.positions[rec.present[:, person], person]
    sk = skeletons.performer(face=False)
    m = kinect.camera_to_world(kinect.body_floor(camera, rec.states[rec.present[:, person], person])[None])
    world = camera @ m[:3, :3].T + m[:3, 3]
    offline = kinect.body_rotations(sk, world)
    plan = kinect.aims(sk)
    live = np.stack([causal.frame_rotations(sk, plan, f) for f in world])
    assert np.degrees(rot.angle_between(offline, live)).max() < 1e-6


def test_the_live_head_turns_as_the_sdk_face_stream_saw_it():
    """The Kinect twin's body frames, with the SDK face stream's rotation in them, through
    the live solve one by one: the head looks where the reference head looked (within a few
    degrees in the world, after the 1-euro filter's lag); the same frames without faces leave
    the head along the neck, off by the head's own turns."""
    from devices import kinect2
    from formats import rotations as rot
    from mocap_cli import simulate
    from mocap_cli.solve import causal

    def live_head_error(keep_faces):
        twin = simulate.kinect_twin(seed=3, p_swap=0.0)
        state, errors = causal.Body(), []
        for n in range(240):
            rec = twin.frame(n)
            seen = bool(rec["bodies"]["face"][2].any())
            if not keep_faces:
                rec["bodies"]["face"] = 0
            rots, _ = causal.body_frame(state, kinect2.encode(rec), n / twin.rate)
            sk = state.skeleton
            j, head = sk.index("Head"), rot.IDENTITY
            for k in reversed(_chain(sk, j)):
                head = rot.mul(head, rots[k])
            i = int(round(n / twin.rate * twin.source_fps)) % len(twin.orientations)
            truth = twin.orientations[i, kinect2.JOINT_TYPES.index("Head")][[3, 0, 1, 2]]
            if n >= causal.MEASURE_FRAMES and seen:
                forward = [rot.apply(q, np.array([0.0, 0.0, 1.0])) for q in (head, truth)]
                errors.append(np.degrees(np.arccos(np.clip(forward[0] @ forward[1], -1, 1))))
        return np.array(errors)

    err, without = live_head_error(True), live_head_error(False)
    print(f"live head error median {np.median(err):.1f} p95 {np.percentile(err, 95):.1f} deg; "
          f"without faces {np.median(without):.1f}")
    assert len(err) > 150 and np.median(err) < 5 and np.percentile(err, 95) < 12
    assert np.median(without) > 2 * np.median(err)


def test_the_live_head_lets_a_lost_face_go_after_half_a_second():
    """A face lost for good: its last rotation turns the head for ``FACE_HOLD_S``, then the
    head faces along the neck again (as a take's solve without faces has it)."""
    from devices import kinect2
    from formats import rotations as rot
    from mocap_cli import simulate
    from mocap_cli.solve import causal

    twin = simulate.kinect_twin(seed=3, p_swap=0.0)
    state = causal.Body()
    head = state.skeleton.index("Head")
    off_rest = []
    for n in range(150):
        rec = twin.frame(n)
        if n >= 90:
            rec["bodies"]["face"] = 0
        rots, _ = causal.body_frame(state, kinect2.encode(rec), n / twin.rate)
        off_rest.append(np.degrees(rot.angle_between(rots[head], state.skeleton.rest[head])))
    lost = 90 + int(causal.FACE_HOLD_S * twin.rate)
    assert np.median(off_rest[60:90]) > 5  # the face turned the head
    assert np.median(off_rest[91:lost - 2]) > 5  # held while it may come back
    assert max(off_rest[lost + 20:]) < 1  # then let go


def _chain(sk, j):
    """``j`` and its ancestors, child first."""
    out = []
    while j >= 0:
        out.append(j)
        j = int(sk.parents[j])
    return out


def test_the_live_body_levels_the_world_by_the_body_once_measured_when_no_floor_is_given():
    """A real recording (NTU RGB+D, which keeps no floor plane) frame by frame through the
    live body solve from positions: until its bones are measured the camera is taken as
    level at the floor's height (the hips at the camera's height, near 0), then the world is
    levelled and lifted by the body's own floor (``kinect.body_floor`` of those frames): the
    ankles stand just above y = 0 from then on; a sensor's floor plane, when one comes,
    places it instead, for good."""
    from formats import bodies
    from mocap_cli.solve import causal, kinect

    rec = bodies.read(DATA / "kinect" / "ntu_S001C001P001R001A001.skeleton")
    person = rec.order()[0]
    present = rec.present[:, person]
    camera, states = rec.positions[present, person], rec.states[present, person]
    state, hips = causal.Body(), []
    for f in range(len(camera)):
        hips.append(causal.positions_frame(state, camera[f], states[f], np.zeros(4), f / 30.0)[1])
        if f == causal.MEASURE_FRAMES - 2:
            assert state.floor is None and np.allclose(state.to_world, kinect.camera_to_world(np.zeros((1, 4))))
    n = causal.MEASURE_FRAMES
    expected = kinect.camera_to_world(kinect.body_floor(camera[:n], states[:n])[None])
    assert state.floor == "body" and np.allclose(state.to_world, expected)
    m = state.to_world
    ankles = (camera[n:, [14, 18]] @ m[:3, :3].T + m[:3, 3])[..., 1]  # AnkleLeft, AnkleRight
    assert 0.0 < np.median(ankles) < 0.15, np.median(ankles)
    assert abs(np.median(np.array(hips)[:n - 1, 1])) < 0.3  # the level camera's y = 0 is about hip height
    assert 0.7 < np.median(np.array(hips)[n:, 1]) < 1.2  # then the hips stand at a person's hip height
    # a sensor's floor plane, once given, places the world for good (its later estimates would shake the root)
    given = causal.Body()
    first = np.array([0.0, 0.97, 0.24, 0.8])
    for f in range(5):
        causal.positions_frame(given, camera[f], states[f], first if f == 0 else first + [0.1, 0.0, 0.0, 0.05 * f], f)
    assert given.floor == "sensor" and np.allclose(given.to_world, kinect.camera_to_world(first[None]))
    # and replaces the body's own floor when it comes after it (a colour + depth Kinect fits the
    # floor under the feet once it has seen enough of it)
    causal.positions_frame(state, camera[-1], states[-1], first, 1000.0)
    assert state.floor == "sensor" and np.allclose(state.to_world, kinect.camera_to_world(first[None]))


def test_received_bones_keep_the_rig_but_the_hips_place_and_drop_what_is_malformed():
    from devices.osc import bundle, message
    from mocap_cli.vmc import motion_of

    unity = skeletons.game_rig("unity")
    good = bundle([message("/VMC/Ext/Bone/Pos", "Hips", -0.1, 0.9, 0.2, 0.0, 0.0, 0.0, 1.0),
                   message("/VMC/Ext/Bone/Pos", "LeftUpperArm", 5.0, 5.0, 5.0, 0.0, 0.0, 0.3826834, 0.9238795),
                   message("/VMC/Ext/Bone/Pos", "RightUpperArm", "x", 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
                   message("/VMC/Ext/Bone/Pos", "NotABone", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)])
    m = motion_of([good, b"garbage"], np.array([0.0, 1.0]))
    assert m.frames == 1
    hips, arm, other = (unity.index(n) for n in ("Hips", "LeftUpperArm", "RightUpperArm"))
    np.testing.assert_allclose(m.translations[0, hips], [0.1, 0.9, 0.2])  # Unity's x is our -x
    np.testing.assert_allclose(m.translations[0, arm], unity.offsets[arm])  # the rig's bone, not the sender's
    np.testing.assert_allclose(m.rotations[0, arm], [0.9238795, 0.0, 0.0, -0.3826834], atol=1e-6)
    assert m.confidence[0, arm] == 1.0 and m.confidence[0, other] == 0.0  # a string where a float goes: dropped
