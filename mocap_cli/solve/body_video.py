"""A body from colour video (the ``pose`` extra): MediaPipe's 33 landmarks as the Kinect
v2's 25 joints in camera space, for the same body solver as the SDK's frames
(``kinect.solve_positions``: levelling, swaps, bone lengths, rotations, hinge twist).

Joints: SpineBase between the hips, SpineShoulder between the shoulders, Head between
the ears, Neck 40 % of the way from SpineShoulder to Head, SpineMid half-way up the
spine; hands from the wrist, index and pinky (tips between index and pinky), thumbs,
ankles, feet from the heel and (mostly) the toes. A joint is tracked where every landmark it comes from is visible
(``TRACKED``, MediaPipe's visibility; between ``INFERRED`` and it, or from a webcam anywhere
inside the image: inferred, MediaPipe's guess of a hidden part) and, from a Kinect, has depth;
anything else is untracked (confidence 0), its position held from
the last frame that saw it (or hung from its parent at rest) only so the solver has one.

Kinect colour + depth: each landmark lifted with the registered depth
(``pose.Lifter``); the floor plane fitted (RANSAC) to the depth points seen under the
visible feet. Webcam: MediaPipe's world landmarks scaled so that the visible segments have the
lengths human proportions give the performer's height (``--height``, ``PROPORTIONS``),
placed where the image shows the hips (else the shoulders) at the distance at which
the visible segments' image lengths match their metric lengths (each in that frame's
direction at the clip's median length: MediaPipe's scale wanders), for a camera of the
given horizontal field of view, else the one the person shows (``lens_from_person``),
else ``FOV_DEG``. That depth is approximate; no floor is seen, so the camera is taken
as level.
"""

from __future__ import annotations

import warnings

import numpy as np

from devices import kinect2
from formats import rotations as rot
from formats import skeletons
from mocap_cli.solve import kinect as kinect_solver
from mocap_cli.solve import pose
from mocap_cli.solve.lens import FOV_DEG, lens_from_person
from mocap_cli.solve.pose import INFERRED, TRACKED
from mocap_cli.solve.track import Track

DEFAULT_HEIGHT = 1.75
# segment -> its length in statures (Drillis and Contini's proportions): shoulder width, upper
# arms, forearms, trunk sides (shoulder to hip) and hip width
PROPORTIONS = {(11, 12): 0.259, (11, 13): 0.186, (12, 14): 0.186, (13, 15): 0.146, (14, 16): 0.146,
               (11, 23): 0.288, (12, 24): 0.288, (23, 24): 0.191}
BODY_DEPTH = 0.6  # m: how far a landmark's depth may be from the torso's
FLOOR_MIN_POINTS = 300
FLOOR_TOLERANCE = 0.02  # m

_L = {n: i for i, n in enumerate(pose.LANDMARKS)}
SOURCES = {  # Kinect joint -> (landmark, weight) pairs
    "SpineBase": (("left_hip", 0.5), ("right_hip", 0.5)),
    "SpineMid": (("left_hip", 0.25), ("right_hip", 0.25), ("left_shoulder", 0.25), ("right_shoulder", 0.25)),
    "SpineShoulder": (("left_shoulder", 0.5), ("right_shoulder", 0.5)),
    "Neck": (("left_shoulder", 0.3), ("right_shoulder", 0.3), ("left_ear", 0.2), ("right_ear", 0.2)),
    "Head": (("left_ear", 0.5), ("right_ear", 0.5)),
}
for _side in ("Left", "Right"):
    _s = _side.lower()
    SOURCES.update({
        f"Shoulder{_side}": ((f"{_s}_shoulder", 1.0),), f"Elbow{_side}": ((f"{_s}_elbow", 1.0),),
        f"Wrist{_side}": ((f"{_s}_wrist", 1.0),),
        f"Hand{_side}": ((f"{_s}_wrist", 0.5), (f"{_s}_index", 0.25), (f"{_s}_pinky", 0.25)),
        f"HandTip{_side}": ((f"{_s}_index", 0.5), (f"{_s}_pinky", 0.5)), f"Thumb{_side}": ((f"{_s}_thumb", 1.0),),
        f"Hip{_side}": ((f"{_s}_hip", 1.0),), f"Knee{_side}": ((f"{_s}_knee", 1.0),),
        f"Ankle{_side}": ((f"{_s}_ankle", 1.0),), f"Foot{_side}": ((f"{_s}_heel", 0.25), (f"{_s}_foot_index", 0.75)),
    })


def weights() -> np.ndarray:
    """(25, 33): Kinect joints as weighted sums of the landmarks."""
    w = np.zeros((kinect2.JOINTS, len(pose.LANDMARKS)))
    for j, name in enumerate(kinect2.JOINT_TYPES):
        for landmark, weight in SOURCES[name]:
            w[j, _L[landmark]] = weight
    return w


def landmark_states(visibility: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Kinect tracking states (F, 33) of landmarks from MediaPipe's ``visibility`` (F, 33);
    not tracked where ``ok`` (F, 33) is False."""
    return np.where(~ok, kinect2.NOT_TRACKED, np.where(visibility >= TRACKED, kinect2.TRACKED,
                                                       np.where(visibility >= INFERRED, kinect2.INFERRED,
                                                                kinect2.NOT_TRACKED)))


def to_kinect(points: np.ndarray, ok: np.ndarray, visibility: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Kinect joints (F, 25, 3) and states (F, 25) from landmarks (F, 33, 3), which of
    them have a position (F, 33) and their visibility (F, 33)."""
    w = weights()
    joints = np.einsum("jl,fld->fjd", w, points)
    lm_state = landmark_states(visibility, ok)
    used = w > 0
    state = np.stack([lm_state[:, used[j]].min(axis=1) for j in range(kinect2.JOINTS)], axis=1)
    return joints, state


BODY_ACCEL = 3.0  # m/s^2: how a body's centre accelerates (walking, turning; a jump's take-off is more)
LEGS = tuple(f"{j}{side}" for side in ("Left", "Right") for j in ("Knee", "Ankle", "Foot"))


def _rate(times: np.ndarray) -> float:
    """Frames per second of ``times`` (30 for a single frame)."""
    return 1.0 / float(np.median(np.diff(times))) if len(times) > 1 else 30.0


def steady_depth(depth: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Per-frame depths (m; nan where the image gave none) as one trajectory: a person does not
    jump tens of centimetres between frames, so each frame's depth (from the 2-D skeleton's size,
    noisy by its pixels) is one measurement of a point moving with ``BODY_ACCEL``
    (``smoother.smooth``), its noise the spread of the depths' second differences (a body's
    own acceleration is far less at these rates); 2.5 m when no frame gives one."""
    from mocap_cli.solve.smoother import smooth

    good = np.isfinite(depth)
    if good.sum() < 3:
        return np.where(good, depth, depth[good][0] if good.any() else 2.5) if len(depth) else depth
    d2 = np.diff(depth[good], 2)
    var = (1.4826 * np.median(np.abs(d2 - np.median(d2)))) ** 2 / 6.0 + 1e-6
    out = smooth(np.where(good, depth, 0.0)[:, None, None].repeat(3, axis=2),
                 np.where(good, var, np.inf)[:, None], _rate(times), accel=BODY_ACCEL)
    return out[:, 0, 0]


def fit_stature(joints: np.ndarray, state: np.ndarray, skeleton, height: float):
    """(scale, skeleton) that make the skeleton the solver measures of ``joints`` (camera
    space, (F, 25, 3)) ``height`` tall. Legs seen (a knee and its ankle tracked in half the
    frames): every joint scaled about the lens (what the image shows is unchanged). Legs
    unseen (a portrait, where MediaPipe guesses them): the measured body kept and the
    legs, which only the height gives, made as long as the rest of the height. Found by
    secant steps to within a millimetre (the stature is nearly linear in either)."""
    names = list(kinect2.JOINT_TYPES)
    legs_seen = any(np.mean(np.all(state[:, [names.index(f"Knee{side}"), names.index(f"Ankle{side}")]]
                                   == kinect2.TRACKED, axis=1)) >= 0.5 for side in ("Left", "Right"))
    legs = np.array([skeleton.index(n) for n in LEGS if n in skeleton.names])

    def shaped(x):
        if legs_seen:
            return joints * x, skeleton
        offsets = skeleton.offsets.copy()
        offsets[legs] *= x
        return joints, skeleton.replace(offsets=offsets)

    def tall(x):
        j, sk = shaped(x)
        return skeletons.stature(kinect_solver.measured_skeleton(held(j, state), state, sk)[0])

    x0, s0 = 1.0, tall(1.0)
    if not s0:
        return 1.0, skeleton
    x1, s1 = x0 * height / s0, None
    for _ in range(8):
        s1 = tall(x1)
        if not s1 or abs(s1 - height) < 1e-3 or abs(s1 - s0) < 1e-9:
            break
        x0, s0, x1 = x1, s1, x1 + (height - s1) * (x1 - x0) / (s1 - s0)
    if not s1 or x1 <= 0:
        return 1.0, skeleton
    j, sk = shaped(x1)
    return (float(x1) if legs_seen else 1.0), sk


def held(joints: np.ndarray, state: np.ndarray) -> np.ndarray:
    """Positions for every joint: where untracked, the last tracked one (the first, before
    it); never tracked, hung from its parent along the Kinect skeleton's rest pose, in
    camera space (the performer facing the sensor)."""
    out = joints.copy()
    seen = state != kinect2.NOT_TRACKED
    idx = np.arange(len(joints))
    names = list(kinect2.JOINT_TYPES)
    sk = skeletons.kinect_v2()
    _, rest = sk.rest_world()
    parent = skeletons.kinect_v2_parents()
    facing = np.array([-1.0, 1.0, -1.0])  # world (facing +Z) to camera space (facing the sensor)
    for name in (n for n in sk.names if n in names):  # parents first
        j = names.index(name)
        if seen[:, j].any():
            last = np.maximum.accumulate(np.where(seen[:, j], idx, -1))
            out[:, j] = joints[np.where(last >= 0, last, np.flatnonzero(seen[:, j])[0]), j]
        elif parent.get(name) is not None:
            p = parent[name]
            out[:, j] = out[:, names.index(p)] + (rest[sk.index(name)] - rest[sk.index(p)]) * facing
    return out


def live_joints(points: np.ndarray, has_depth: np.ndarray, visibility: np.ndarray, before=None):
    """One colour + depth frame's 25 Kinect joints (camera space, m) and states from its
    lifted landmarks (33, 3), which of them have depth (33,) and their visibility (33,),
    held as ``held`` holds a take's: an untracked joint at its last tracked position (in
    ``before``, what this returned as its third value for the frame before), never seen:
    hung from its parent. Returns (joints (25, 3), states (25,), what the next frame needs)."""
    joints, state = (a[0] for a in to_kinect(points[None], on_body(points[None], has_depth[None]),
                                             visibility[None]))
    if before is None:
        return held(joints[None], state[None])[0], state, (joints, state)
    last, last_state = before
    out = held(np.stack([last, joints]), np.stack([last_state, state]))[1]
    seen = state != kinect2.NOT_TRACKED
    return out, state, (np.where(seen[:, None], joints, last), np.where(seen, state, last_state))


def on_body(points: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Which lifted landmarks (F, 33) lie within ``BODY_DEPTH`` of the torso's depth (the
    median of the shoulders' and hips' in that frame): a landmark whose depth is the
    room behind the performer (a limb out of the picture) has none."""
    torso = [_L[n] for n in ("left_shoulder", "right_shoulder", "left_hip", "right_hip")]
    z = np.where(ok[:, torso], points[:, torso, 2], np.nan)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # frames without a torso: no centre, no depth
        centre = np.nanmedian(z, axis=1)
    return ok & (np.abs(points[..., 2] - centre[:, None]) <= BODY_DEPTH)


def fit_floor(points: np.ndarray, up: np.ndarray, rng=None) -> np.ndarray | None:
    """The floor plane (nx, ny, nz, d), n . p + d = 0, n towards ``up``, fitted by RANSAC to
    ``points`` (N, 3); None without ``FLOOR_MIN_POINTS`` inliers."""
    if len(points) < FLOOR_MIN_POINTS:
        return None
    rng = rng or np.random.default_rng(0)
    best, count = None, 0
    for _ in range(200):
        a, b, c = points[rng.choice(len(points), 3, replace=False)]
        n = np.cross(b - a, c - a)
        if np.linalg.norm(n) < 1e-9:
            continue
        n /= np.linalg.norm(n)
        if abs(n @ up) < 0.7:  # a floor, not a wall
            continue
        inliers = np.abs((points - a) @ n) < FLOOR_TOLERANCE
        if inliers.sum() > count:
            best, count = inliers, int(inliers.sum())
    if best is None or count < FLOOR_MIN_POINTS:
        return None
    inl = points[best]
    centre = inl.mean(axis=0)
    n = np.linalg.svd(inl - centre)[2][-1]
    n = n if n @ up > 0 else -n
    return np.array([*n, -n @ centre])


def landmarker(model: str, every: int = 1, times=None) -> str:
    """What found the landmarks (MediaPipe looking at one frame in ``every`` of ``times``), for a track's meta."""
    looked = "" if every == 1 else (f", one frame in {every} ({_rate(times) / every:.2g} Hz), the frames between "
                                    "interpolated")
    return f"MediaPipe Pose 0.10.14 (BlazePose {model}){looked}"


def stride(times: np.ndarray, rate: float | None) -> int:
    """How many frames of ``times`` apart MediaPipe looks for landmarks at most ``rate`` times a
    second (None: at every frame)."""
    return max(1, int(round(_rate(times) / rate))) if rate else 1


def rgbd_track(stream, times, camera: dict, skeleton=None, workers=None, progress=None, model: str = "full",
               rate: float | None = None):
    """The body track of a Kinect colour + depth stream (``camera``: its parameters; ``model``:
    MediaPipe's landmark model, ``pose.MODELS``; ``rate``: the landmarks looked for at most that
    many times a second, ``stride``)."""
    from devices import freenect2

    every = stride(times, rate)
    poses = pose.estimate(stream.payloads, freenect2.split, camera, workers, progress, model, every)
    joints, state = to_kinect(poses.points, on_body(poses.points, poses.has_depth & poses.found[:, None]),
                              poses.visibility)
    floor = fit_floor(poses.floor, np.array([0.0, 1.0, 0.0]))  # a roughly level sensor: the floor faces up
    planes = np.broadcast_to(floor if floor is not None else np.zeros(4), (len(joints), 4))
    meta = {"landmarker": landmarker(model, every, times), "depth": "Kinect registered depth",
            "floor": f"fitted to {len(poses.floor)} depth points under the feet" if floor is not None
            else "not seen: the camera taken as level", "found_fraction": float(poses.found.mean()),
            "camera_positions": joints, "states": state}
    return kinect_solver.solve_positions(held(joints, state), state, planes, times, skeleton, "kinect-rgbd-body",
                                         meta)


def seen_length(world: np.ndarray, visible: np.ndarray, a: int, b: int) -> np.ndarray:
    """(F,) The image-plane length (m) of the segment from landmark ``a`` to ``b`` of ``world``
    (F, 33, 3), where both are ``visible`` (else 0): its direction in each frame, its length the
    clip's median (a bone keeps its length; MediaPipe's metric scale wanders between frames)."""
    both = visible[:, a] & visible[:, b]
    d = world[:, a] - world[:, b]
    full = np.linalg.norm(d, axis=-1)
    if not both.any():
        return np.zeros(len(world))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(both & (full > 0), np.median(full[both]) * np.linalg.norm(d[:, :2], axis=-1) / full, 0.0)


def webcam_track(stream, times, skeleton=None, height: float | None = None, workers=None, progress=None,
                 fov: float | None = None, fov_source: str = "given", mirrored: bool = False, model: str = "full",
                 rate: float | None = None):
    """The body track of a webcam stream, from MediaPipe's metric world landmarks placed by
    the image (monocular: the depth is approximate); ``fov``: the camera's horizontal field
    of view in degrees (default: estimated from the person, else ``FOV_DEG``; the track's meta
    says which: ``fov_source`` for a given one); ``mirrored``: the frames are the camera's
    mirror image (``pose.unmirrored``); ``model``: MediaPipe's landmark model (``pose.MODELS``);
    ``rate``: the landmarks looked for at most that many times a second (``stride``)."""
    import cv2

    every = stride(times, rate)
    poses = pose.estimate(stream.payloads, workers=workers, progress=progress, model=model, every=every)
    if mirrored:
        poses = pose.unmirrored(poses)
    first = next((cv2.imdecode(np.frombuffer(p, np.uint8), cv2.IMREAD_COLOR) for p in stream.payloads[:1]), None)
    h, w = first.shape[:2] if first is not None else (480, 640)
    lens = None if fov else lens_from_person(poses, (w, h), _rate(times))
    if fov:
        source = fov_source
    elif lens:
        fov, source = lens[0], f"estimated from the person ({lens[1]:.0f}-{lens[2]:.0f} degrees)"
    else:
        fov, source = FOV_DEG, "assumed (no --fov, none in the take, and the person did not show it)"
    f = (w / 2.0) / np.tan(np.radians(fov) / 2.0)
    pixels = poses.image * np.array([w, h])
    visible = poses.visibility >= TRACKED
    segments = list(PROPORTIONS)
    measured = sum(np.linalg.norm(poses.world[:, a] - poses.world[:, b], axis=-1) * (visible[:, a] & visible[:, b])
                   for a, b in segments)
    expected = sum(PROPORTIONS[(a, b)] * (visible[:, a] & visible[:, b]) for a, b in segments)
    ratio = (height or DEFAULT_HEIGHT) * expected[measured > 0] / measured[measured > 0]
    scale = float(np.median(ratio)) if len(ratio) else 1.0
    world = poses.world * scale * np.array([-1.0, -1.0, 1.0])  # to camera axes: X to the left, Y up, Z away
    metric = sum(seen_length(world, visible, a, b) for a, b in segments)
    image = sum(np.linalg.norm(pixels[:, a] - pixels[:, b], axis=-1) * (visible[:, a] & visible[:, b])
                for a, b in segments)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where((image > 1) & poses.measured, f * metric / image, np.nan)  # (interpolated frames: none)
    depth = steady_depth(depth, times)
    inside = np.all((poses.image >= 0.0) & (poses.image <= 1.0), axis=-1)  # MediaPipe guesses landmarks off the image too
    hips = visible[:, 23] & visible[:, 24] & inside[:, 23] & inside[:, 24]
    anchor_world = np.where(hips[:, None], (world[:, 23] + world[:, 24]) / 2, (world[:, 11] + world[:, 12]) / 2)
    # every landmark on its own pixel's ray, at the anchor's depth plus its depth relative to the
    # anchor in MediaPipe's metric landmarks: the body projects onto what the video shows
    z = depth[:, None] + world[..., 2] - anchor_world[:, None, 2]
    z = np.maximum(z, 0.2)  # never behind the lens, whatever the relative depths say
    points = np.stack([-(pixels[..., 0] - w / 2) * z / f, -(pixels[..., 1] - h / 2) * z / f, z], axis=-1)
    # a landmark MediaPipe places inside the image without seeing it is its guess of a hidden part
    # (a sitting person's far leg), as a Kinect's inferred joint is: kept at half confidence, not
    # eased to the neutral pose
    guessed = np.where(inside, np.maximum(poses.visibility, INFERRED), poses.visibility)
    joints, state = to_kinect(points, np.repeat(poses.found[:, None], 33, axis=1), guessed)
    tall = float(height or DEFAULT_HEIGHT)
    skeleton = skeleton or skeletons.performer(tall)
    fit, skeleton = fit_stature(joints, state, skeleton, tall)
    joints = joints * fit
    seen = landmark_states(poses.visibility, inside & poses.found[:, None])
    meta = {"landmarker": landmarker(model, every, times), "depth": "monocular (approximate)",
            "height_m": tall, "scale": scale * fit, "fov_deg": float(fov), "mirrored": bool(mirrored),
            "fov_source": source, "floor": "not seen: the camera taken as level",
            "found_fraction": float(poses.found.mean()), "camera_positions": joints, "states": state,
            "image_positions": points * fit, "image_states": seen, "image_size": [int(w), int(h)]}
    return kinect_solver.solve_positions(held(joints, state), state, np.zeros((len(joints), 4)), times, skeleton,
                                         "webcam-body", meta)


def image_track(body, skeleton) -> Track:
    """The camera's 2-D landmarks of the webcam body track ``body`` as the joints of
    ``skeletons.with_image`` in ``skeleton``: each landmark on its own pixel's ray at the depth
    the body was placed at (projected through the lens, exactly where the image showed it),
    relative to the pelvis in world axes (the ``Image`` carrier undoes SpineBase's turn);
    confidence from MediaPipe's visibility (off the image: untracked)."""
    from mocap_cli.solve.timeline import merge

    m = np.asarray(body.meta["camera_to_world"], dtype=np.float64)
    world = body.meta["image_positions"] @ m[:3, :3].T + m[:3, 3]
    wr, wp = merge([body], body.times, skeleton).world(["SpineBase"])
    carrier = skeleton.index(skeletons.IMAGE_ROOT)
    points = skeleton.indices(skeletons.image_names())
    F = len(body.times)
    rots = np.concatenate([rot.conjugate(wr[:, :1]), np.broadcast_to(rot.IDENTITY, (F, len(points), 4))], axis=1)
    trans = np.concatenate([np.zeros((F, 1, 3)), world - wp[:, :1]], axis=1)
    conf = np.concatenate([np.ones((F, 1), dtype=np.float32), kinect_solver.confidence_of(body.meta["image_states"])],
                          axis=1)
    return Track("webcam-image", body.times, np.array([carrier, *points]), rots, conf, trans,
                 {"image_size": body.meta["image_size"]})
