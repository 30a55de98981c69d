"""A causal solve, one sample at a time, for live streaming: each Kinect body frame and each
glove sample becomes the performer's pose the moment it arrives, from what came before it.

The body (SDK body frames): the body tracked longest so far (its tracking id kept while
seen); camera to world from the first frame with a floor plane (else the body's own
floor); the default performer until ``MEASURE_FRAMES`` tracked frames have given its bone
lengths (``kinect.measured_skeleton``), then those; rotations from positions
(``kinect.body_rotations``); the 1-euro filter on every rotation. Gloves: each sensor
scaled by the range it has shown so far (a calibration that settles after a fist and a
flat hand), joint angles as the offline glove solve gives them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from devices import kinect2
from formats import rotations as rot
from formats import skeletons
from mocap_cli.filters import PARAMETERS, one_euro_rotation_step
from mocap_cli.solve import glove, kinect

MEASURE_FRAMES = 30  # tracked body frames whose bone lengths become the performer's
ONE_EURO = {p.name: p.default for p in PARAMETERS["one-euro"]}


@dataclass
class Body:
    """What the live body solve keeps between frames."""

    skeleton: object = field(default_factory=lambda: skeletons.performer(face=False))
    to_world: np.ndarray | None = None
    tracking_id: int | None = None
    early: list = field(default_factory=list)  # (positions, states) of the first tracked frames
    measured: bool = False
    last: np.ndarray | None = None  # filtered rotations (J, 4)
    speed: np.ndarray | None = None
    last_s: float | None = None


def body_frame(state: Body, payload: bytes, host_s: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The performer's local rotations (J, 4) and hips position (3,) after this body frame,
    None when it holds no tracked body. ``state`` is updated."""
    rec = kinect2.decode([payload])[0]
    bodies = rec["bodies"]
    tracked = np.flatnonzero(bodies["tracked"])
    if not len(tracked):
        return None
    same = [s for s in tracked if int(bodies["tracking_id"][s]) == state.tracking_id]
    slot = same[0] if same else max(tracked, key=lambda s: int((bodies["joints"]["state"][s] == kinect2.TRACKED).sum()))
    state.tracking_id = int(bodies["tracking_id"][slot])
    camera = bodies["joints"]["position"][slot].astype(np.float64)
    joint_state = bodies["joints"]["state"][slot].astype(np.int64)
    if state.to_world is None:
        plane = rec["floor_plane"].astype(np.float64)
        planes = plane[None] if np.linalg.norm(plane[:3]) > 0.5 else kinect.body_floor(camera[None], joint_state[None])[None]
        state.to_world = kinect.camera_to_world(planes)
    m = state.to_world
    pos = camera @ m[:3, :3].T + m[:3, 3]
    if not state.measured:
        state.early.append((pos, joint_state))
        if len(state.early) >= MEASURE_FRAMES:
            p, s = (np.stack(x) for x in zip(*state.early))
            state.skeleton, _ = kinect.measured_skeleton(p, s, skeletons.performer(face=False))
            state.measured, state.early = True, []
    sk = state.skeleton
    rots = kinect.body_rotations(sk, pos[None])[0]
    if state.last is None or state.last.shape != rots.shape:
        state.last, state.speed = rots, np.zeros(len(rots))
    else:
        rots = np.where((np.sum(rots * state.last, -1) < 0)[:, None], -rots, rots)  # the nearer of q and -q
        state.last, state.speed = one_euro_rotation_step(state.last, state.speed, rots,
                                                         max(host_s - state.last_s, 1e-3), **ONE_EURO)
    state.last_s = host_s
    hips = pos[list(kinect2.JOINT_TYPES).index("SpineBase")]
    return state.last, hips


@dataclass
class Glove:
    """A glove's running range of each sensor (the calibration so far)."""

    hand: str
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None


def glove_range(state: Glove, stream) -> tuple[np.ndarray, str]:
    """One glove sample's raw values (1, n) and model, the glove's range widened by them."""
    raw, model = glove.sensor_values(stream)
    state.lower = raw[0] if state.lower is None else np.minimum(state.lower, raw[0])
    state.upper = raw[0] if state.upper is None else np.maximum(state.upper, raw[0])
    return raw, model


def glove_fingers(state: Glove, raw: np.ndarray, model: str, skeleton) -> dict[int, np.ndarray]:
    """Local rotations of the fingers (joint index -> (4,)) for the raw values of a sample,
    scaled by the glove's range so far."""
    scaled = glove.Calibration(state.lower, state.upper, model).scale(raw)
    side = state.hand.capitalize()
    hinge, spread = glove.axes(side)
    angles = glove.joint_angles(scaled, model, glove.HandModel())
    flex = np.array([f[0] for f, _ in angles.values()])
    abd = np.array([a[0] for _, a in angles.values()])
    rots = rot.mul(rot.exp(spread * abd[:, None]), rot.exp(hinge * flex[:, None]))
    return {skeleton.index(f"{name}{side}"): q for name, q in zip(angles, rots)}
