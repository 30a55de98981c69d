"""Virtual Kinects around a performer of real optical mocap, for the fusion tests and bench.

The truth is a BVH take (CMU, Bandai-Namco) retargeted onto the Kinect v2
skeleton, centred in the room. Each virtual sensor stands at its own place
(angle around the room's centre, distance, height, tilt), starts at its own
moment and runs its own clock (``drift_ppm``), and reports what the SDK would:

* noise that grows with depth and with the view's turn from the front: the
  Kinect twin's per-joint jitter times 0.5 + 0.5 (z / 2 m)^2, times 1.5 side-on
  and 2 from behind (its tracker learnt people facing it), twice that on
  inferred joints, plus a slow bias (1 cm, 0.5 s) per joint;
* joints behind the body inferred and pulled: with the body side-on, the far
  side's arm and leg (more than 0.6 of the hip line towards or away from the
  sensor); with the back to it, hands and elbows in front of the chest; each
  pulled 40 % of the way to the trunk's line, with 3 cm more noise;
* left and right swapped while the performer's back is to the sensor (facing
  more than 100 degrees away from it, that threshold jittered 5 degrees a frame);
* dropouts: a span of 0.5 to 1 s without the body; no body beyond 4.5 m or
  outside the 70.6 degree field of view.

It writes Microsoft KinectReader CSV files (a real recorder's format: 100-ns
ticks of the sensor's clock, ``X,Y,Z,state`` x 25), which ``mocap solve`` reads.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

import formats
from devices import kinect2
from devices.sim.kinect import joint_sigma_m
from formats import skeletons
from mocap_cli.retarget import retarget

NAMES = list(kinect2.JOINT_TYPES)
UP = np.array([0.0, 1.0, 0.0])
FOV_DEG, RANGE_M = 70.6, 4.5
VIEW_NOISE = 0.5  # the noise grows by this for each unit the view turns from the front: 1.5x side-on, 2x behind
FAR_ARM = ("Elbow", "Wrist", "Hand", "HandTip", "Thumb")
FAR_LEG = ("Knee", "Ankle", "Foot")


def truth(path, seconds: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(times (F,) s, world joints (F, 25, 3) SDK order, metres, Y up) of a BVH take on the
    Kinect v2 skeleton, its mean SpineBase over the take at the room's centre, feet on y = 0."""
    motion = formats.read(path)
    kin = retarget(motion, skeletons.kinect_v2())
    _, wp = kin.world()
    pos = wp[:, kin.skeleton.indices(NAMES)]
    times = kin.times - kin.times[0]
    if seconds is not None:
        keep = times <= seconds
        times, pos = times[keep], pos[keep]
    centre = pos[:, NAMES.index("SpineBase")].mean(axis=0)
    pos = pos - np.array([centre[0], pos[..., 1].min(), centre[2]])
    return times, pos


def at(times: np.ndarray, pos: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The truth linearly interpolated at times ``t`` (clipped to the take)."""
    t = np.clip(t, times[0], times[-1])
    k = np.clip(np.searchsorted(times, t, side="right"), 1, len(times) - 1)
    u = ((t - times[k - 1]) / (times[k] - times[k - 1]))[:, None, None]
    return pos[k - 1] * (1 - u) + pos[k] * u


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


@dataclass
class VirtualKinect:
    angle_deg: float  # the sensor's place around the room's centre (0: on +Z, the take's front)
    distance: float = 3.0
    height: float = 1.0
    tilt_deg: float = 5.0
    start: float = 0.0  # s of the take when it records its first frame
    drift_ppm: float = 0.0
    seed: int = 0
    clock_base: float = 100.0  # its clock's reading at its first frame (s)
    dropout: bool = True

    def camera(self) -> tuple[np.ndarray, np.ndarray]:
        """(rotation world -> camera (3, 3), the sensor's place (3,))."""
        a = np.radians(self.angle_deg)
        place = np.array([self.distance * np.sin(a), self.height, self.distance * np.cos(a)])
        t = np.radians(self.tilt_deg)
        look = np.array([-np.sin(a) * np.cos(t), -np.sin(t), -np.cos(a) * np.cos(t)])
        y = _unit(UP - (UP @ look) * look)
        x = np.cross(y, look)  # the sensor's left: X = Y x Z
        return np.stack([x, y, look]), place

    def frame_times(self, duration: float) -> np.ndarray:
        """Take times of its frames: 30 Hz of its own clock from ``start``."""
        n = np.arange(int((duration - self.start) * kinect2.RATE_HZ * (1 + self.drift_ppm * 1e-6)))
        return self.start + n / (kinect2.RATE_HZ * (1 + self.drift_ppm * 1e-6))

    def record(self, times: np.ndarray, pos: np.ndarray) -> dict:
        """What the sensor reports of the truth: its clock's times (s), camera-space joints
        (F, 25, 3), states (F, 25), the take time of each frame and which it swapped."""
        rng = np.random.default_rng(self.seed)
        T = self.frame_times(times[-1])
        world = at(times, pos, T)
        rot, place = self.camera()
        F = len(T)
        hips = world[:, NAMES.index("HipLeft")] - world[:, NAMES.index("HipRight")]
        shoulders = world[:, NAMES.index("ShoulderLeft")] - world[:, NAMES.index("ShoulderRight")]
        left = _unit((hips + shoulders) * [1, 0, 1])
        forward = np.cross(left, UP)
        mid = world[:, NAMES.index("SpineMid")]
        to_sensor = _unit((place - mid) * [1, 0, 1])
        facing = np.sum(forward * to_sensor, axis=-1)
        side = np.sum(left * to_sensor, axis=-1)  # > 0: the left side is the near one
        states = np.full((F, 25), kinect2.TRACKED)
        pulled = world.copy()
        trunk_line = lambda j: mid + (((world[:, j] - mid) @ UP)[:, None] * UP)  # noqa: E731
        for s_name, sign in (("Left", -1.0), ("Right", 1.0)):
            hidden_side = sign * side > 0.6  # that side is the far one
            for part in FAR_ARM + FAR_LEG:
                j = NAMES.index(f"{part}{s_name}")
                hide = hidden_side.copy()
                if part in ("Elbow", "Wrist", "Hand", "HandTip", "Thumb"):
                    ahead = np.sum((world[:, j] - mid) * forward, axis=-1) > 0.15
                    hide |= (facing < -0.3) & ahead
                states[hide, j] = kinect2.INFERRED
                pulled[hide, j] += 0.4 * (trunk_line(j)[hide] - world[hide, j])
        cam = (pulled - place) @ rot.T
        from scipy.ndimage import gaussian_filter1d

        depth = cam[..., 2]
        scale = (0.5 + 0.5 * (depth / 2.0) ** 2) * np.where(states == kinect2.INFERRED, 2.0, 1.0) \
            * (1.0 + VIEW_NOISE * (1.0 - facing))[:, None]
        cam = cam + rng.normal(0.0, 1.0, cam.shape) * (joint_sigma_m()[None, :] * scale)[..., None]
        cam = cam + np.where((states == kinect2.INFERRED)[..., None], rng.normal(0.0, 0.03, cam.shape), 0.0)
        bias = gaussian_filter1d(rng.normal(0.0, 1.0, cam.shape), 15.0, axis=0)
        cam = cam + bias / np.maximum(bias.std(), 1e-9) * 0.01 / np.sqrt(3.0)
        back = facing < np.cos(np.radians(100.0)) + rng.normal(0.0, np.radians(5.0), F)
        mirror = np.array([NAMES.index(n.replace("Left", "#").replace("Right", "Left").replace("#", "Right"))
                           for n in NAMES])
        cam = np.where(back[:, None, None], cam[:, mirror], cam)
        states = np.where(back[:, None], states[:, mirror], states)
        keep = np.ones(F, dtype=bool)
        spine = cam[:, NAMES.index("SpineBase")]
        keep &= (spine[:, 2] < RANGE_M) & (np.abs(np.degrees(np.arctan2(spine[:, 0], spine[:, 2]))) < FOV_DEG / 2)
        if self.dropout and F > 150:
            first = int(rng.integers(60, F - 60))
            keep[first:first + int(rng.integers(15, 31))] = False
        keep[0] = True  # a recording starts at the sensor's first frame, whatever it saw
        clock = self.clock_base + np.arange(F) / kinect2.RATE_HZ
        return {"times": clock[keep], "positions": cam[keep], "states": states[keep], "take_times": T[keep],
                "swapped": back[keep], "floor": np.array([*(rot @ UP), self.height])}

    def offset_to(self, ref: "VirtualKinect") -> tuple[float, float]:
        """(offset s, drift) of this sensor's first frame and clock on ``ref``'s clock (each from
        its first frame), as ``sync.Timing`` states them."""
        dr, do = 1 + ref.drift_ppm * 1e-6, 1 + self.drift_ppm * 1e-6
        return (self.start - ref.start) * dr, dr / do - 1.0


def seen(recs: list[dict], take_times: np.ndarray) -> np.ndarray:
    """Which take times some sensor recorded a frame within one frame of (F,): frames that no
    sensor saw cannot be fused, only held."""
    near = np.zeros(len(take_times), dtype=bool)
    for rec in recs:
        t = rec["take_times"]
        k = np.clip(np.searchsorted(t, take_times), 1, len(t) - 1)
        near |= np.minimum(np.abs(t[k] - take_times), np.abs(t[k - 1] - take_times)) <= 1.0 / kinect2.RATE_HZ
    return near


def write_kinectreader(path: Path, rec: dict) -> Path:
    """A KinectReader CSV of a recording: ticks of its clock, then X,Y,Z,state per joint."""
    lines = []
    for t, p, s in zip(rec["times"], rec["positions"], rec["states"]):
        cells = [str(int(round(t * 1e7)))] + [f"{v:.6f}" for joint in zip(p, s) for v in (*joint[0], joint[1])]
        lines.append(",".join(cells) + ",")
    path.write_bytes(("\r\n".join(lines) + "\r\n").encode())
    return path


ROOM = (  # three sensors around the performer: ahead, and 120 degrees either side
    VirtualKinect(0.0, distance=3.0, height=1.0, start=0.0, drift_ppm=0.0, seed=1),
    VirtualKinect(120.0, distance=2.8, height=1.2, tilt_deg=10.0, start=0.9, drift_ppm=80.0, seed=2, clock_base=5e3),
    VirtualKinect(-120.0, distance=3.2, height=0.8, tilt_deg=0.0, start=0.37, drift_ppm=-45.0, seed=3, clock_base=7.5),
)


def room_recordings(folder: Path, bvh, seconds: float | None = None, sensors=ROOM):
    """Each sensor's KinectReader CSV of the take in ``folder``; returns the paths, what each
    recorded, and the truth (times, positions)."""
    times, pos = truth(bvh, seconds)
    paths, recs = [], []
    for k, s in enumerate(sensors):
        rec = s.record(times, pos)
        recs.append(rec)
        paths.append(write_kinectreader(Path(folder) / f"kinect{k}.csv", rec))
    return paths, recs, (times, pos)
