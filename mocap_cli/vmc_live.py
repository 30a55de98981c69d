"""``mocap live``'s sender: the recorder's samples solved as they come and sent as VMC.

The recorder hands every sample to ``Sender.tap`` (never blocking: a full queue drops the
live copy, never the recorded one); a thread for the body and one for the gloves solve
them causally (``solve.causal``) and send: a whole bundle on the unity rig per Kinect body
frame (the body's rate), a bundle of a hand's finger bones per glove sample (the glove's
rate); a third finds the face in the newest webcam frame (tracked from the last,
``face.track_frame``) and its blend shapes (``blends``) go with the next body bundle.
A Kinect's colour + depth frames (no SDK) have their body found by MediaPipe in a process
of its own (``body_worker``), the newest frame whenever it is free: the body's rate is then
what MediaPipe keeps up with. Latency is from a sample's arrival on the host clock to its
packet leaving.
"""

from __future__ import annotations

import queue
import socket
import threading
import time
from types import SimpleNamespace

import numpy as np

from formats import skeletons
from formats.motion import Motion
from mocap_cli import vmc
from mocap_cli.record import Status
from mocap_cli.retarget import apply, plan
from mocap_cli.solve import causal
from mocap_cli.solve.glove import GLOVE_KINDS

QUEUE = 256  # samples waiting for the solver before the live copy drops them
NOTE_EVERY = 10  # body bundles between updates of the status line's note
BODY_KINDS = ("kinect2", "kinect2-raw")  # SDK body frames, colour + depth frames
FACE_HZ = 15.0  # the face is looked for this often at most: blinks and vowels need no more


class Sender:
    """Solve and send the samples of the streams ``layouts`` (name -> layout) to host:port."""

    def __init__(self, host: str, port: int, layouts: dict, hands: dict, blend: str = "vrm0", has_body: bool = True,
                 has_face: bool = False, rgbd_camera=None, pose_model: str = "full"):
        self.address = (host, port)
        self.layouts, self.preset = layouts, blend
        self.has_body, self.has_face = has_body, has_face
        self.queues = {"body": queue.Queue(maxsize=QUEUE), "gloves": queue.Queue(maxsize=QUEUE),
                       "face": queue.Queue(maxsize=QUEUE)}
        self.blends: dict[str, float] = {}
        self.face_bundles = 0
        self.face_problem: str | None = None
        self.face_at = 0.0
        self.landmarker = None  # (pipe, process) of the face worker, started on entering
        self.rgbd_camera = rgbd_camera  # the colour + depth Kinect's parameters, a function (once it is open)
        self.poser = None  # (pipe, process) of the colour + depth body's worker, started on entering
        self.pose_model = pose_model  # MediaPipe's landmark model for that body (``pose.MODELS``)
        self.body_problem: str | None = None
        self.body_model: str | None = None
        self.camera_sent = False
        self.stop = threading.Event()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.status = Status(state="sending")
        self.latency_ms: list[float] = []
        self.finger_bundles = 0
        self.unity = skeletons.game_rig("unity")
        self.body = causal.Body()
        self.gloves = {name: causal.Glove(hand) for name, hand in hands.items()}
        self.fingers: dict[str, tuple] = {}  # glove stream -> (performer joints, local rotations), the latest
        self.finger_bones: dict[str, tuple] = {}  # glove stream -> (plan, unity joints, their names, picked)
        self.plan = None
        self.by_source: dict[int, int] = {}
        self.start_ns = time.monotonic_ns()
        # the body and the gloves each on a thread of their own: fingers keep the gloves' rate
        # while a body frame is being solved
        self.threads = [threading.Thread(target=self._run, args=(q,), name=f"vmc-{name}", daemon=True)
                        for name, q in self.queues.items()]

    def tap(self, stream, kind, host_ns, device_time, payload):
        q = self.queues["body"] if kind in BODY_KINDS else self.queues["gloves"] if kind in GLOVE_KINDS else \
            self.queues["face"] if kind == "webcam" else None
        if q is None:
            return
        try:
            q.put_nowait((stream, kind, host_ns, payload))
        except queue.Full:
            self.status.drops += 1

    def __enter__(self):
        if self.has_face:  # the face's process loads its model before the first frame comes
            self.landmarker, self.face_problem, _ = _start(face_worker, "mocap-live-face", self.preset)
        if self.rgbd_camera is not None:
            self.poser, self.body_problem, loaded = _start(body_worker, "mocap-live-body", self.pose_model)
            self.body_model = loaded[0] if loaded else None  # the landmark model the worker itself loaded
            self.status.note = self.body_problem or ""  # no body is ever counted to show it otherwise
        for t in self.threads:
            t.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        for t in self.threads:
            t.join(timeout=10.0)
        self.sock.close()
        for started in (self.landmarker, self.poser):
            if started is not None:
                pipe, worker = started
                pipe.close()
                worker.join(timeout=5.0)
                if worker.is_alive():
                    worker.kill()

    def _run(self, q: queue.Queue):
        while not (self.stop.is_set() and q.empty()):
            try:
                waiting = [q.get(timeout=0.1)]
            except queue.Empty:
                continue
            while True:  # everything that waits: a glove's older samples only widen its range
                try:
                    waiting.append(q.get_nowait())
                except queue.Empty:
                    break
            newest = {item[0]: i for i, item in enumerate(waiting)}
            for i, (stream, kind, host_ns, payload) in enumerate(waiting):
                try:
                    if kind == "kinect2":
                        self._count(host_ns, self._body(host_ns, payload))
                    elif kind == "kinect2-raw":
                        if newest[stream] == i:  # MediaPipe on the newest frame only
                            self._count(host_ns, self._rgbd(host_ns, payload))
                    elif kind == "webcam":
                        if newest[stream] == i:  # the face of the newest frame only
                            self._face(payload)
                    else:
                        self._fingers(stream, kind, payload, send=newest[stream] == i)
                except Exception:  # a sample the live solve cannot take is counted, the stream goes on
                    self.status.errors += 1

    def _count(self, host_ns: int, sent: bool) -> None:
        if not sent:
            return
        now = time.monotonic_ns()
        self.latency_ms.append((now - host_ns) * 1e-6)
        self.status.samples += 1
        self.status.first_ns = self.status.first_ns or now
        self.status.last_ns = now
        if self.status.samples % NOTE_EVERY == 1:  # the status line is redrawn a few times a second
            self.status.note = (f"latency {np.median(self.latency_ms[-60:]):.1f} ms, "
                                f"{self.finger_bundles} finger bundles, "
                                f"{self.face_problem or f'{self.face_bundles} faces'}"
                                + (f", {self.body_problem}" if self.body_problem else ""))

    def _send(self, names, positions, rotations, blends=None):
        self.sock.sendto(vmc.packet(names, positions, rotations, (time.monotonic_ns() - self.start_ns) * 1e-9,
                                    blends), self.address)

    def _face(self, jpeg: bytes) -> None:  # on the face's thread
        """The newest webcam frame's face as blend shapes (found in a process of its own, so
        the body and the gloves keep their core), sent with the next body bundle (or at
        once when no body is streamed)."""
        now = time.monotonic()
        if self.face_problem or now - self.face_at < 1.0 / FACE_HZ:
            return
        self.face_at = now
        if self.landmarker is None:  # no webcam was announced (``has_face``): no face process
            return
        pipe, _ = self.landmarker
        pipe.send_bytes(jpeg)
        answer = pipe.recv()
        if answer is None:
            return
        self.blends = answer
        self.face_bundles += 1
        if not self.has_body:
            self._send([], np.zeros((0, 3)), np.zeros((0, 4)), self.blends)

    def _body(self, host_ns: int, payload: bytes) -> bool:  # on the body's thread
        return self._bundle(causal.body_frame(self.body, payload, host_ns * 1e-9))

    def _rgbd(self, host_ns: int, payload: bytes) -> bool:  # on the body's thread
        """The body of a colour + depth frame, found in the body worker's process."""
        if self.body_problem or self.poser is None:
            return False
        pipe, _ = self.poser
        try:
            if not self.camera_sent:
                pipe.send(self.rgbd_camera())
                self.camera_sent = True
            pipe.send_bytes(payload)
            answer = pipe.recv()
        except (EOFError, OSError):
            self.body_problem = self.status.note = "no body: its process ended"
            return False
        if answer is None:
            return False
        joints, state, plane = answer
        return self._bundle(causal.positions_frame(self.body, joints, state, plane, host_ns * 1e-9))

    def _bundle(self, solved) -> bool:
        """Send the body bundle of a solved frame (local rotations, hips), with the gloves'
        latest fingers and the face's latest blend shapes; False for no frame."""
        if solved is None:
            return False
        rots, hips = solved
        sk = self.body.skeleton
        if self.plan is None or self.plan.source is not sk:
            new = plan(sk, self.unity)
            self.by_source = {j: k for k, j in new.matched.items()}  # before the plan: the gloves' thread reads both
            self.plan = new
        rots = rots.copy()
        for joints, q in list(self.fingers.values()):  # the gloves' thread's latest
            rots[joints] = q
        trans = sk.offsets.copy()
        base = sk.index("SpineBase")
        trans[base] = hips - sk.offsets[sk.parents[base]]
        frame = apply(self.plan, Motion(sk, np.zeros(1), rots[None], trans[None]))
        self._send(self.unity.names, frame.translations[0], frame.rotations[0], dict(self.blends) or None)
        return True

    def _fingers(self, stream: str, kind: str, payload: bytes, send: bool = True) -> None:
        one = SimpleNamespace(kind=kind, layout=self.layouts.get(stream, {}), payloads=[payload], name=stream)
        state = self.gloves[stream]
        raw, model = causal.glove_range(state, one)
        if not send:
            return
        joints, rots = causal.glove_fingers(state, raw, model, self.body.skeleton)
        self.fingers[stream] = joints, rots
        current = self.plan
        if current is None:  # no body yet: the fingers wait for the first body frame's plan
            return
        if self.finger_bones.get(stream, (None,))[0] is not current:  # the plan's pairs, source -> unity joint
            picked = [i for i, j in enumerate(joints.tolist()) if j in self.by_source]
            bones = np.array([self.by_source[j] for j in joints[picked].tolist()], dtype=np.int64)
            self.finger_bones[stream] = current, bones, [self.unity.names[k] for k in bones], picked
        _, bones, names, picked = self.finger_bones[stream]
        self._send(names, self.unity.offsets[bones], rots[picked])
        self.finger_bundles += 1

    def summary(self) -> dict:
        lat = np.array(self.latency_ms)
        rate = self.status.rate
        return {"bundles": self.status.samples, "finger_bundles": self.finger_bundles, "faces": self.face_bundles,
                "face_problem": self.face_problem, "body_problem": self.body_problem, "body_model": self.body_model,
                "rate": rate, "drops": self.status.drops, "errors": self.status.errors,
                "latency_median_ms": float(np.median(lat)) if lat.size else None,
                "latency_p99_ms": float(np.percentile(lat, 99)) if lat.size else None}


def _start(target, name: str, *args) -> tuple[tuple, str | None, object]:
    """A worker process ``target(pipe, *args)`` started by spawn (a fresh interpreter: no
    fork of our threads) and its first word: ((pipe, process), None once it is ready or the
    sentence it said instead, what it said it is ready with)."""
    import multiprocessing

    spawn = multiprocessing.get_context("spawn")
    ours, theirs = spawn.Pipe()
    worker = spawn.Process(target=target, args=(theirs, *args), name=name, daemon=True)
    worker.start()
    ready = ours.recv()  # True (or what it loaded), or a sentence: why the worker can do nothing
    problem = ready if isinstance(ready, str) else None
    return (ours, worker), problem, None if problem else ready


def face_worker(pipe, preset: str) -> None:
    """The face's process: True once its model is loaded (or a sentence why no face can be
    found, and it ends), then for each JPEG frame it is sent the blend shapes of the face in
    it (a dict), None when no face is found. Ctrl-C is the parent's to handle: it closes the
    pipe, and the worker ends."""
    import signal

    import cv2

    signal.signal(signal.SIGINT, signal.SIG_IGN)

    from mocap_cli.solve import blends, face

    try:
        landmarker, tracking = face.DlibLandmarker(), face.Tracking()
    except ImportError as e:
        pipe.send(f"no face: {e}")
        return
    pipe.send(True)
    while True:
        try:
            jpeg = pipe.recv_bytes()
        except (EOFError, OSError):
            return
        gray = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_GRAYSCALE)
        points = face.track_frame(gray, landmarker, tracking)[0] if gray is not None else None
        pipe.send(None if points is None else blends.weights(points, preset))


def body_worker(pipe, model: str = "full") -> None:
    """The colour + depth body's process, MediaPipe's landmark model ``model`` (``pose.MODELS``,
    installed: ``pose.ensure_model``): ``(model,)`` once MediaPipe has loaded it (or a sentence
    why no body can be found, and it ends), then the camera's parameters (a dict), then for each
    Kinect colour + depth record (``devices.freenect2``) it is sent the body's 25 Kinect
    joints in camera space (25, 3), their states (25,) and the floor plane (4,; zeros until
    ``FLOOR_MIN_POINTS`` depth points under the feet fit one), None when no person is found."""
    import os
    import signal

    from devices import freenect2
    from mocap_cli.solve import body_video, pose

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.dup2(os.open(os.devnull, os.O_WRONLY), 2)  # MediaPipe's native log lines stay off the status line
    try:
        graph = pose.tracker(model)
    except ImportError as e:
        pipe.send(f"no body: {e}")
        return
    pipe.send((model,))
    try:
        lift = pose.Lifter(pipe.recv())
    except (EOFError, OSError):
        return
    before, under, plane, frame = None, [], np.zeros(4), 0
    while True:
        try:
            jpeg, depth = freenect2.split(pipe.recv_bytes())
        except (EOFError, OSError):
            return
        found = pose.landmarks_of(graph, jpeg)
        if found is None:
            pipe.send(None)
            continue
        image, visibility, _ = found
        look = not plane.any() and frame % 5 == 0  # the floor from every fifth frame until it is found
        feet = pose.seen_feet(visibility) if look else []
        points, ok, floor = lift(image, depth, feet)
        if len(floor):
            under.append(floor)
            fitted = body_video.fit_floor(np.concatenate(under), np.array([0.0, 1.0, 0.0]))
            plane = fitted if fitted is not None else plane
        frame += 1
        joints, state, before = body_video.live_joints(points, ok, visibility, before)
        pipe.send((joints, state, plane))
