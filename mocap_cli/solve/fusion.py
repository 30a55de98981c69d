"""Several Kinect v2 recordings of one performance fused into one body.

Each recording (a take of ``mocap record`` or another recorder's file) gives one
person's 25 joints on its own clock, in its own camera space. Then:

1. **time**: every other recording aligned to the first by its motion
   (``sync.align``: offset and drift);
2. **place**: each sensor's pose in the first one's camera space from the
   performer (``calibrate.calibrate``), with its residual;
3. **sides**: the SDK labels a body as if it faced the sensor, so a sensor the
   performer turns their back on swaps left and right. Where the performer
   faces is read from what no label changes (where the feet point from the
   ankles, where the knees bend), smoothed over time; a sensor whose labels
   claim the opposite has its sides swapped back;
4. **fusion**: each joint the weighted mean of the sensors that have it
   (tracking state, depth, and the view: a sensor in front of the performer
   beats one behind), the outliers against the others down-weighted, one
   sensor's gaps filled by the others, then estimated over time as well
   (``smoother.smooth``);
5. the single-sensor solve (``kinect.solve_positions``: bone lengths, floor,
   rotations) on the fused joints, in the first sensor's camera space; where takes
   kept the SDK's face stream, the head turned by the face of the sensor whose
   head weighs most among those that saw it.

Times are seconds; positions metres; camera space as the SDK's (X to the
sensor's left, Y up, Z away from it).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from devices import kinect2
from formats.errors import FormatError
from mocap_cli.solve import calibrate as calibration
from mocap_cli.solve import sync
from mocap_cli.solve.kinect import body_floor
from mocap_cli.solve.smoother import noise_per_weight, smooth

NAMES = list(kinect2.JOINT_TYPES)
STATE_WEIGHT = {kinect2.NOT_TRACKED: 0.0, kinect2.INFERRED: 0.05, kinect2.TRACKED: 1.0}
DEPTH_REF_M = 2.5  # a joint's noise grows with the square of its depth past this
TURN_DEG = 60.0  # a body's hip line turns less than this between two frames (a stretch ends where it seems to)
SIDE_HYSTERESIS = 0.15  # a sensor's sides flip when its labels' facing crosses this agreement
OUTLIER_M = 0.12  # a sensor's joint this far from the fused one keeps half its weight, twice as far 6 %
ROBUST_STEPS = 5


@dataclass
class Sensor:
    """One person of one Kinect recording: times on its clock (s, from its first frame), joints
    (F, 25, 3) in its camera space, states (F, 25), floor planes (F, 4; zeros where none), the
    SDK face stream's rotations (F, 4; x y z w, zeros where none; None: not kept)."""

    name: str
    times: np.ndarray
    positions: np.ndarray
    states: np.ndarray
    floor: np.ndarray
    meta: dict = field(default_factory=dict)
    faces: np.ndarray | None = None

    @property
    def body(self) -> tuple:
        return self.times, self.positions, self.states


def load(path, person: int = 0, allow_outside: bool = False) -> Sensor:
    """Person ``person`` of a Kinect body recording or of a take's Kinect body frames."""
    path = Path(path)
    if path.is_dir():
        from formats import rawtake
        from mocap_cli.solve.kinect import pick_bodies
        from mocap_cli.solve.timeline import stream_times

        take = rawtake.read_take(path, allow_outside)
        names = [n for n, s in take.streams.items() if s.kind == "kinect2" and len(s.payloads)]
        if not names:
            raise FormatError(path, "the take has no Kinect body frames (several sources fuse Kinect bodies only)")
        stream = take.streams[names[0]]
        recs = kinect2.decode(stream.payloads)
        times, _ = stream_times(stream)
        slot = pick_bodies(recs)
        have = slot >= 0
        recs, times, slot = recs[have], times[have], slot[have]
        body = recs["bodies"][np.arange(len(recs)), slot]
        pos, states, floor, what = body["joints"]["position"].astype(np.float64), body["joints"]["state"], \
            recs["floor_plane"], "take"
        faces = body["face"].astype(np.float64)
    else:
        from formats import bodies

        rec = bodies.read(path)
        times, pos, states, _, floor = rec.person(person)
        what, faces = rec.meta["recorder"], None
    if len(times) < 2:
        raise FormatError(path, f"the performer is in {len(times)} frame; fusing needs more")
    times = np.asarray(times, dtype=np.float64)
    return Sensor(str(path), times - times[0], np.asarray(pos, dtype=np.float64), np.asarray(states).astype(np.int64),
                  np.asarray(floor, dtype=np.float64).reshape(-1, 4), {"recorder": what}, faces)


def up_axis(sensor: Sensor) -> np.ndarray:
    """The floor's normal in the sensor's camera space (its floor planes, else from the body)."""
    planes = sensor.floor[np.linalg.norm(sensor.floor[:, :3], axis=1) > 0.5]
    n = np.median(planes[:, :3], axis=0) if len(planes) else body_floor(sensor.positions, sensor.states)[:3]
    if np.linalg.norm(n) < 0.5:
        n = np.array([0.0, 1.0, 0.0])
    return n / np.linalg.norm(n)


def resample(sensor: Sensor, timing: sync.Timing, pose: calibration.Pose, grid: np.ndarray):
    """The sensor's joints at the reference's times ``grid``, in the reference's camera space,
    and their states (0 where the sensor has no frame near)."""
    pos, ok = calibration.at_times(sensor.times, sensor.positions, np.ones(sensor.states.shape, dtype=bool),
                                   timing.from_reference(grid))
    near = np.clip(np.searchsorted(sensor.times, timing.from_reference(grid)), 0, len(sensor.times) - 1)
    prev = np.clip(near - 1, 0, None)
    # a state is the worse of the two frames it lies between
    states = np.where(ok, np.minimum(sensor.states[near], sensor.states[prev]), kinect2.NOT_TRACKED)
    return pose.apply(pos), states


def fused_faces(sensors: list[Sensor], timings: list, poses: list, grid: np.ndarray, w: np.ndarray,
                rate: float) -> np.ndarray | None:
    """The SDK face stream's rotation at each grid time (G, 4; x y z w in the reference's camera
    space, zeros where none): that of the sensor whose Head weighs most in ``w`` (S, G, 25)
    among those that saw the face at their frame nearest in time (within half a frame);
    None when no sensor kept faces."""
    from formats import rotations as rot

    if all(s.faces is None for s in sensors):
        return None
    head = NAMES.index("Head")
    out, best = np.zeros((len(grid), 4)), np.zeros(len(grid))
    for k, (s, t, p) in enumerate(zip(sensors, timings, poses)):
        if s.faces is None:
            continue
        at = t.from_reference(grid)
        near = np.clip(np.searchsorted(s.times, at), 1, len(s.times) - 1)
        near = np.where(np.abs(s.times[near - 1] - at) < np.abs(s.times[near] - at), near - 1, near)
        face = s.faces[near]
        ok = (np.abs(s.times[near] - at) < 0.5 / rate) & (np.linalg.norm(face, axis=-1) > 0.5) & (w[k, :, head] > best)
        q = rot.normalize(np.where(ok[:, None], face, [0.0, 0.0, 0.0, 1.0])[:, [3, 0, 1, 2]])
        turned = rot.mul(rot.from_matrix(p.rotation), q)[:, [1, 2, 3, 0]]  # into the reference's camera space
        out[ok], best[ok] = turned[ok], w[k, ok, head]
    return out


def _horizontal(v: np.ndarray, up: np.ndarray) -> np.ndarray:
    return v - (v @ up)[..., None] * up


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 1e-9, v / np.maximum(n, 1e-9), 0.0)


def facing_cue(pos: np.ndarray, states: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Per sensor and frame, where the body faces by what no label changes (S, G, 3; not unit):
    where the feet point from the ankles and where the knees bend from the hip-to-ankle
    line, summed over both legs (horizontal), from tracked joints."""
    cue = np.zeros(pos.shape[:2] + (3,))
    seen = states == kinect2.TRACKED
    for side in ("Left", "Right"):
        hip, knee, ankle, foot = (NAMES.index(f"{j}{side}") for j in ("Hip", "Knee", "Ankle", "Foot"))
        toes = pos[:, :, foot] - pos[:, :, ankle]
        ok = seen[:, :, foot] & seen[:, :, ankle]
        cue += np.where(ok[..., None], _horizontal(toes, up), 0.0)
        line = _unit(pos[:, :, ankle] - pos[:, :, hip])
        off = pos[:, :, knee] - pos[:, :, hip]
        bend = off - np.sum(off * line, axis=-1, keepdims=True) * line
        ok_k = seen[:, :, hip] & seen[:, :, knee] & seen[:, :, ankle]
        cue += np.where(ok_k[..., None], _horizontal(bend, up), 0.0)
    return cue


def _left(pos: np.ndarray) -> np.ndarray:
    """The labels' left side of each body (S, G, 3): right hip to left hip plus right shoulder
    to left shoulder."""
    return sum(pos[:, :, NAMES.index(f"{j}Left")] - pos[:, :, NAMES.index(f"{j}Right")] for j in ("Hip", "Shoulder"))


def claimed_forward(pos: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Where each sensor's labels say the body faces (S, G, 3; unit, horizontal): the left
    hip and shoulder's side crossed with up (the performer's left is +X facing +Z)."""
    return _unit(np.cross(_horizontal(_left(pos), up), up))


def facing(pos: np.ndarray, states: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Where the performer faces (G, 3; unit, horizontal) from every sensor's joints on one grid
    (positions (S, G, 25, 3), states (S, G, 25) in one camera space).

    The hip and shoulder line is sure as a line, not as a direction (a sensor may have the
    sides swapped): the sensors' lines are averaged as lines, oriented frame to frame by
    continuity (a body turns less than ``TURN_DEG`` in a frame), and each stretch so joined
    faces the way most of its ``facing_cue`` (feet, knees) says, summed over the stretch."""
    seen = np.all(states[:, :, [NAMES.index(f"{j}{s}") for j in ("Hip", "Shoulder") for s in ("Left", "Right")]] > 0,
                  axis=-1)
    lines = _unit(_horizontal(_left(pos), up)) * seen[..., None]
    # as lines: each sensor's turned to agree with the first sensor that has one in that frame
    first = lines[np.argmax(seen, axis=0), np.arange(lines.shape[1])]
    sign = np.where(np.sum(lines * first[None], axis=-1) < 0, -1.0, 1.0)
    axis = _unit(np.sum(lines * sign[..., None], axis=0))
    have = np.linalg.norm(axis, axis=-1) > 0.5
    cue = facing_cue(pos, states, up).sum(axis=0)
    out = np.zeros_like(axis)
    frames = np.flatnonzero(have)
    if not len(frames):
        return out
    stretch = [frames[0]]
    for f in frames[1:]:
        prev = stretch[-1]
        dot = float(axis[f] @ axis[prev])
        joined = f - prev <= 3 and abs(dot) >= np.cos(np.radians(TURN_DEG))
        if not joined:
            out[stretch] = _oriented(axis[stretch], cue[stretch], up)
            stretch = [f]
            continue
        axis[f] = axis[f] if dot >= 0 else -axis[f]
        stretch.append(f)
    out[stretch] = _oriented(axis[stretch], cue[stretch], up)
    # frames without a line take the nearest frame's facing
    near = frames[np.clip(np.searchsorted(frames, np.arange(len(axis))), 0, len(frames) - 1)]
    return _unit(np.where(have[:, None], out, out[near]))


def _oriented(lines: np.ndarray, cue: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Facing over one stretch of continuously oriented left-side lines (N, 3): ``cross(line,
    up)``, turned the way the stretch's summed cue (N, 3) points."""
    forward = np.cross(lines, up)
    return forward if np.sum(forward * cue) >= 0 else -forward


def unswap(sensor: Sensor, ahead: np.ndarray, up: np.ndarray) -> tuple[Sensor, np.ndarray]:
    """The sensor with the frames whose labels claim the performer faces away from ``ahead``
    (F, 3: where it faces at each of the sensor's frames, in its camera space) mirrored back,
    and which frames those were (F,). Within ``SIDE_HYSTERESIS`` of side-on a frame keeps
    the decision before it."""
    from formats.rotations import two_state

    agree = np.sum(claimed_forward(sensor.positions[None], up)[0] * ahead, axis=-1)
    first = bool(agree[0] < 0)
    swapped = two_state(np.concatenate([[first], agree[1:] < -SIDE_HYSTERESIS]),
                        np.concatenate([[first], agree[1:] <= SIDE_HYSTERESIS]))
    pos = np.where(swapped[:, None, None], sensor.positions[:, kinect2.MIRROR], sensor.positions)
    states = np.where(swapped[:, None], sensor.states[:, kinect2.MIRROR], sensor.states)
    return replace(sensor, positions=pos, states=states), swapped


def weights(pos: np.ndarray, states: np.ndarray, centres: np.ndarray, facing: np.ndarray,
            up: np.ndarray) -> np.ndarray:
    """Each sensor's weight for each joint (S, G, 25): its tracking state, its depth (noise
    grows with its square past ``DEPTH_REF_M``) and its view about ``up`` (a sensor in front of
    the performer 1, one behind 0.1); ``centres`` (S, 3): each sensor's place in the common
    camera space; ``facing`` (G, 3) where the performer faces."""
    table = np.array([STATE_WEIGHT[k] for k in (kinect2.NOT_TRACKED, kinect2.INFERRED, kinect2.TRACKED)])
    state = table[np.clip(states, 0, 2)]
    depth = np.linalg.norm(pos - centres[:, None, None], axis=-1)
    noise = np.maximum(1.0, (depth / DEPTH_REF_M) ** 2)
    to_sensor = _unit(_horizontal(centres[:, None] - pos[:, :, NAMES.index("SpineMid")], up))
    view = 0.1 + 0.9 * (0.5 * (1.0 + np.sum(to_sensor * facing[None], axis=-1))) ** 2
    return state / noise ** 2 * view[..., None]


def fuse_positions(pos: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(fused joints (G, 25, 3), each sensor's final weights (S, G, 25)): the weighted mean of
    the sensors' joints (S, G, 25, 3), reweighted ``ROBUST_STEPS`` times: a joint ``d`` from the
    mean keeps 1 / (1 + (d / ``OUTLIER_M``)^4) of its weight (a Kinect's gross errors come
    marked tracked)."""
    def mean(wt):
        return np.einsum("sgj,sgjc->gjc", wt, pos) / np.maximum(wt.sum(axis=0), 1e-12)[..., None]

    eff = w
    for _ in range(ROBUST_STEPS if len(pos) > 1 else 0):
        d = np.linalg.norm(pos - mean(eff)[None], axis=-1)
        eff = w / (1.0 + (d / OUTLIER_M) ** 4)
    return mean(eff), eff


@dataclass
class Fused:
    """The fused performer's joints in the first sensor's camera space on its clock."""

    times: np.ndarray  # (G,) s from the first fused frame
    positions: np.ndarray  # (G, 25, 3)
    states: np.ndarray  # (G, 25): tracked where a sensor tracked it, inferred where only guessed
    floor: np.ndarray  # (1, 4) the first sensor's floor plane (zeros: none kept)
    report: dict
    faces: np.ndarray | None = None  # (G, 4) the SDK face stream's rotations (``fused_faces``)


def _world_place(pose: calibration.Pose, to_world: np.ndarray) -> tuple[list, float]:
    """A sensor's place (m) and heading (degrees about up, 0 the first sensor's) in the world."""
    centre = to_world[:3, :3] @ pose.translation + to_world[:3, 3]
    look = to_world[:3, :3] @ pose.rotation @ np.array([0.0, 0.0, 1.0])
    ref = to_world[:3, :3] @ np.array([0.0, 0.0, 1.0])
    yaw = np.degrees(np.arctan2(look[0], look[2]) - np.arctan2(ref[0], ref[2]))
    return [round(float(c), 4) for c in centre], float((yaw + 180.0) % 360.0 - 180.0)


def fuse(sensors: list[Sensor], rate: float | None = None) -> Fused:
    """Fuse the sensors (the first is the reference) into one body at ``rate`` Hz (default
    the first's nominal rate)."""
    from mocap_cli.solve.kinect import camera_to_world
    from mocap_cli.solve.take import nominal_rate
    from formats.bodies import frame_rate

    ref = sensors[0]
    rate = float(rate or nominal_rate(frame_rate(ref.times)[0]) or kinect2.RATE_HZ)
    timings, poses = [sync.Timing(0.0, 0.0, 1.0)], [calibration.Pose(np.eye(3), np.zeros(3), 0.0, 0)]
    for s in sensors[1:]:
        try:
            timing = sync.align(ref.body, s.body)
            pose, timing = calibration.calibrate(ref.body, s.body, timing)
        except ValueError as e:
            raise FormatError(s.name, f"cannot be fused with {ref.name}: {e}") from None
        timings.append(timing)
        poses.append(pose)
    start = min(t.to_reference(s.times[0]) for s, t in zip(sensors, timings))
    end = max(t.to_reference(s.times[-1]) for s, t in zip(sensors, timings))
    start = np.floor(start * rate + 1e-6) / rate  # on the first sensor's own frames (its times are k / rate)
    grid = start + np.arange(int(np.floor((end - start) * rate + 1e-6)) + 1) / rate

    def on_grid(group):
        both = [resample(s, t, p, grid) for s, t, p in zip(group, timings, poses)]
        return np.stack([b[0] for b in both]), np.stack([b[1] for b in both])

    pos, states = on_grid(sensors)
    up = up_axis(ref)
    ahead = facing(pos, states, up)
    repaired, swapped = [], []
    for s, t, p in zip(sensors, timings, poses):  # each sensor's sides at its own frames, before any blend
        own = np.stack([np.interp(t.to_reference(s.times), grid, ahead[:, c]) for c in range(3)], axis=1)
        fixed, flags = unswap(s, own @ p.rotation, p.rotation.T @ up)
        repaired.append(fixed)
        swapped.append(flags)
    pos, states = on_grid(repaired)
    centres = np.stack([p.translation for p in poses])
    w0 = weights(pos, states, centres, ahead, up)
    mean, w = fuse_positions(pos, w0)
    total = w.sum(axis=0)
    var = np.where(total > 1e-9, noise_per_weight(pos, w, mean)[None] / np.maximum(total, 1e-9), np.inf)
    fused = smooth(mean, var, rate)  # over time too, bridging a frame no sensor has
    strong = (w > 0.5 * w0) & (w0 > 0)
    fused_states = np.where(strong, states, np.minimum(states, kinect2.INFERRED)).max(axis=0)
    faces = fused_faces(sensors, timings, poses, grid, w, rate)
    seen = (states > 0).any(axis=(0, 2))  # frames no sensor saw are left out (held by the solve)
    grid, fused, fused_states, w = grid[seen], fused[seen], fused_states[seen], w[:, seen]
    floor = ref.floor[np.linalg.norm(ref.floor[:, :3], axis=1) > 0.5]
    floor = np.median(floor, axis=0)[None] if len(floor) else np.zeros((1, 4))
    to_world = camera_to_world(floor if len(floor) and np.any(floor) else body_floor(fused, fused_states)[None])
    report = _report(sensors, timings, poses, swapped, w, to_world, rate, grid)
    return Fused(grid - grid[0], fused, fused_states.astype(np.int64), floor, report,
                 None if faces is None else faces[seen])


def _report(sensors, timings, poses, swapped, w, to_world, rate: float, grid) -> dict:
    """What ``render_report`` prints (and the solve's metadata keeps) of a fusion."""
    share = w / np.maximum(w.sum(axis=0, keepdims=True), 1e-12)
    report = {"reference": sensors[0].name, "rate": rate, "frames": int(len(grid)), "start_s": float(grid[0]),
              "sensors": []}
    for k, (s, t, p) in enumerate(zip(sensors, timings, poses)):
        place, yaw = _world_place(p, to_world)
        report["sensors"].append({
            "name": s.name, "recorder": s.meta.get("recorder"), "frames": int(len(s.times)),
            "offset_s": t.offset, "offset_frames": t.offset * rate, "drift_ppm": 1e6 * t.drift,
            "drift_bound_ppm": 1e6 * t.drift_bound, "drift_windows": t.windows, "correlation": t.score, "position_m": place, "yaw_deg": yaw,
            "residual_mm": 1000 * p.residual, "fit_points": p.points, "swapped_frames": int(swapped[k].sum()),
            "share": {n: float(share[k, :, j].mean()) for j, n in enumerate(NAMES)}})
    return report


def render_report(report: dict) -> str:
    """``solve --report`` of a fusion: each sensor's timing, place and residual, then each
    sensor's share of each joint (%)."""
    lines = [f"fused {len(report['sensors'])} recordings into {report['frames']} frames at {report['rate']:g} fps, "
             f"the first frame at {report['start_s']:+.4f} s; times and places are the first's ({report['reference']})"]
    for k, s in enumerate(report["sensors"]):
        if not k:
            drift = "reference clock"
        elif s["drift_windows"] < 4:
            drift = "drift not measured (too short for four windows)"
        elif s["drift_ppm"]:
            drift = f"drift {s['drift_ppm']:+.0f} ppm ({s['drift_windows']} windows tell {s['drift_bound_ppm']:.0f} from none)"
        else:
            drift = f"no drift beyond +/- {s['drift_bound_ppm']:.0f} ppm ({s['drift_windows']} windows)"
        x, y, z = s["position_m"]
        lines.append(f"sensor {k}: {s['name']}: {s['frames']} frames; offset {s['offset_s']:+.4f} s "
                     f"({s['offset_frames']:+.2f} frames), {drift}, correlation {s['correlation']:.2f}; "
                     f"at ({x:.2f}, {y:.2f}, {z:.2f}) m, heading {s['yaw_deg']:+.1f} deg, residual "
                     f"{s['residual_mm']:.1f} mm over {s['fit_points']} points; left/right repaired in "
                     f"{s['swapped_frames']} frames")
    width = max(len(n) for n in NAMES)
    lines.append(f"{'share %':<{width}} " + " ".join(f"{'s' + str(k):>5}" for k in range(len(report["sensors"]))))
    for n in NAMES:
        lines.append(f"{n:<{width}} " + " ".join(f"{100 * s['share'][n]:5.1f}" for s in report["sensors"]))
    return "\n".join(lines)


def solve_fused(paths, person: int = 0, fps: float | None = None, allow_outside: bool = False):
    """The recordings or takes at ``paths`` fused (``fuse``) and solved into the performer at
    ``fps`` (default the first's rate), times from the first fused frame, as
    ``recording.solve_recording`` gives one recording."""
    from formats import skeletons
    from mocap_cli.solve.kinect import solve_positions
    from mocap_cli.solve.recording import as_motion

    sensors = [load(p, person, allow_outside) for p in paths]
    fused = fuse(sensors, fps)
    track = solve_positions(fused.positions, fused.states, fused.floor, fused.times, skeletons.performer(face=False),
                            meta={"recorder": "fused", "person": person}, repair=False, faces=fused.faces)
    return as_motion(track, fused.times, fused.report["rate"], ", ".join(str(p) for p in paths), [],
                     f"{len(paths)} Kinects fused", {"fusion": fused.report})
