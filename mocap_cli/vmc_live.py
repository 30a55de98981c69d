"""``mocap live``'s sender: the recorder's samples solved as they come and sent as VMC.

The recorder hands every sample to ``Sender.tap`` (never blocking: a full queue drops the
live copy, never the recorded one); one thread solves them causally
(``solve.causal``) and sends: a whole bundle on the unity rig per Kinect body frame (the
body's rate), a bundle of a hand's finger bones per glove sample (the glove's rate).
Latency is from a sample's arrival on the host clock to its packet leaving.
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


class Sender:
    """Solve and send the samples of the streams ``layouts`` (name -> layout) to host:port."""

    def __init__(self, host: str, port: int, layouts: dict, hands: dict):
        self.address = (host, port)
        self.layouts, self.hands = layouts, hands
        self.queue: queue.Queue = queue.Queue(maxsize=QUEUE)
        self.stop = threading.Event()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.status = Status(state="sending")
        self.latency_ms: list[float] = []
        self.finger_bundles = 0
        self.unity = skeletons.game_rig("unity")
        self.body = causal.Body()
        self.gloves = {name: causal.Glove(hand) for name, hand in hands.items()}
        self.fingers: dict[int, np.ndarray] = {}
        self.plan = None
        self.start_ns = time.monotonic_ns()
        self.thread = threading.Thread(target=self._run, name="vmc-send", daemon=True)

    def tap(self, stream, kind, host_ns, device_time, payload):
        try:
            self.queue.put_nowait((stream, kind, host_ns, payload))
        except queue.Full:
            self.status.drops += 1

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join(timeout=10.0)
        self.sock.close()

    def _run(self):
        while not (self.stop.is_set() and self.queue.empty()):
            try:
                waiting = [self.queue.get(timeout=0.1)]
            except queue.Empty:
                continue
            while True:  # everything that waits: a glove's older samples only widen its range
                try:
                    waiting.append(self.queue.get_nowait())
                except queue.Empty:
                    break
            newest = {item[0]: i for i, item in enumerate(waiting) if item[1] in GLOVE_KINDS}
            for i, (stream, kind, host_ns, payload) in enumerate(waiting):
                try:
                    if kind == "kinect2":
                        self._count(host_ns, self._body(host_ns, payload))
                    elif kind in GLOVE_KINDS:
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
        self.status.note = f"latency {np.median(self.latency_ms[-60:]):.1f} ms, {self.finger_bundles} finger bundles"

    def _send(self, names, positions, rotations):
        self.sock.sendto(vmc.packet(names, positions, rotations, (time.monotonic_ns() - self.start_ns) * 1e-9),
                         self.address)

    def _body(self, host_ns: int, payload: bytes) -> bool:
        solved = causal.body_frame(self.body, payload, host_ns * 1e-9)
        if solved is None:
            return False
        rots, hips = solved
        sk = self.body.skeleton
        if self.plan is None or self.plan.source is not sk:
            self.plan = plan(sk, self.unity)
        rots = rots.copy()
        for j, q in self.fingers.items():
            rots[j] = q
        trans = sk.offsets.copy()
        base = sk.index("SpineBase")
        trans[base] = hips - sk.offsets[sk.parents[base]]
        frame = apply(self.plan, Motion(sk, np.zeros(1), rots[None], trans[None]))
        self._send(self.unity.names, frame.translations[0], frame.rotations[0])
        return True

    def _fingers(self, stream: str, kind: str, payload: bytes, send: bool = True) -> None:
        one = SimpleNamespace(kind=kind, layout=self.layouts.get(stream, {}), payloads=[payload], name=stream)
        state = self.gloves[stream]
        raw, model = causal.glove_range(state, one)
        if not send:
            return
        found = causal.glove_fingers(state, raw, model, self.body.skeleton)
        self.fingers.update(found)
        if self.plan is None:  # no body yet: the fingers wait for the first body frame's plan
            return
        pairs = self.plan.info["pairs"]
        by_source = {self.body.skeleton.index(s): self.unity.index(t) for t, s in pairs.items()}
        joints = [by_source[j] for j in found if j in by_source]
        rots = np.array([found[j] for j in found if j in by_source])
        self._send([self.unity.names[k] for k in joints], self.unity.offsets[joints], rots)
        self.finger_bundles += 1

    def summary(self) -> dict:
        lat = np.array(self.latency_ms)
        rate = self.status.rate
        return {"bundles": self.status.samples, "finger_bundles": self.finger_bundles, "rate": rate,
                "drops": self.status.drops, "errors": self.status.errors,
                "latency_median_ms": float(np.median(lat)) if lat.size else None,
                "latency_p99_ms": float(np.percentile(lat, 99)) if lat.size else None}
