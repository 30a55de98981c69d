"""5DT glove reports to the performer's finger joints: calibration, the thesis hand model,
and the SDK's gestures.

Calibration per sensor is a raw lower/upper bound (from the take's own range,
or from a calibration take of fists and flat hands, saved as JSON); scaled =
(raw - lower) / (upper - lower), clipped to 0..1. The thesis hand model:
flexure x bend angle (default 90 degrees) curls a joint toward the palm about
its hinge axis; abduction x spread angle (default 45 degrees, 60 for the
thumb) turns the MCP about the palm normal; the DIP takes the PIP's angle;
the 5 Ultra's one sensor per finger drives every joint of that finger. A
left glove can drive a right hand: the same angles, mirrored by the
skeleton's own frames. Angles per joint are configurable.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from devices import glove5dt, glove5dt_serial
from formats import rotations as rot
from formats import skeletons
from mocap_cli.solve.track import Track
from mocap_cli.errors import InputError

FINGERS = ("Index", "Middle", "Ring", "Little")
GESTURE_OPEN, GESTURE_CLOSED = 0.35, 0.65  # the known driver's defaults
# sensor index (SDK order) of each joint's flexure on the 14 Ultra
FLEX_14 = {"ThumbMCP": 0, "ThumbIP": 1, "IndexMCP": 3, "IndexPIP": 4, "MiddleMCP": 6, "MiddlePIP": 7,
           "RingMCP": 9, "RingPIP": 10, "LittleMCP": 12, "LittlePIP": 13}
FINGER_OF_5 = {"Thumb": 0, "Index": 1, "Middle": 2, "Ring": 3, "Little": 4}  # channel of the 5 Ultra


@dataclass
class HandModel:
    """Degrees of bend at full flexure per joint kind, and of spread at full abduction."""

    bend: dict = field(default_factory=lambda: {"MCP": 90.0, "PIP": 100.0, "DIP": 70.0, "ThumbMCP": 60.0,
                                                "ThumbIP": 80.0})
    spread: float = 45.0
    thumb_spread: float = 60.0


@dataclass
class Calibration:
    """Raw lower and upper bounds per sensor channel."""

    lower: np.ndarray
    upper: np.ndarray
    model: str

    @classmethod
    def from_values(cls, raw: np.ndarray, model: str, percentile: float = 0.5) -> "Calibration":
        """Bounds from a take's own range (the percentiles keep a glitch from widening them)."""
        return cls(np.percentile(raw, percentile, axis=0), np.percentile(raw, 100 - percentile, axis=0), model)

    def scale(self, raw: np.ndarray) -> np.ndarray:
        span = np.maximum(self.upper - self.lower, 1.0)
        return np.clip((raw - self.lower) / span, 0.0, 1.0)

    def as_dict(self) -> dict:
        return {"model": self.model, "lower": self.lower.tolist(), "upper": self.upper.tolist()}

    @classmethod
    def load(cls, path) -> dict[str, "Calibration"]:
        """Calibrations by hand (``right``, ``left``) from a file of ``calibration_json``;
        a file of one glove's bounds applies to every glove (key ``*``)."""
        try:
            d = json.loads(Path(path).read_text())
            gloves = d["gloves"] if "gloves" in d else {"*": d}
            return {hand: cls(np.array(g["lower"], dtype=float), np.array(g["upper"], dtype=float), g["model"])
                    for hand, g in gloves.items()}
        except (ValueError, KeyError, TypeError, AttributeError) as e:
            raise InputError(f"{path}: expected a glove calibration (JSON with model, lower, upper per "
                             f"glove): {e}") from None


GLOVE_KINDS = ("glove5dt", "glove5dt-serial")  # the stream kinds of 5DT gloves: USB reports, serial packets


def sensor_values(stream) -> tuple[np.ndarray, str]:
    """The raw sensor values (samples, 14 or 5) of a glove stream and its model (``14U`` or
    ``5U``): USB reports, or serial packets of any protocol ``record`` accepts (the
    Ultra's and the DG16's 16 values, the DG5's five 8-bit fingers). Raw units differ by
    protocol; calibration scales each glove by its own range."""
    if stream.kind == "glove5dt":
        model = stream.layout.get("model", "14U")
        return glove5dt.decode(b"".join(stream.payloads), model).astype(np.float64), model
    protocol = stream.layout.get("protocol", "ultra")
    if not stream.payloads:
        return np.zeros((0, 14)), "14U"
    values = np.stack([glove5dt_serial.decode_packet(p, protocol) for p in stream.payloads]).astype(np.float64)
    if protocol.startswith("dg5"):  # thumb, index, middle, ring, little (then pitch and roll)
        return values[:, :5], "5U"
    if protocol == "ultra" and stream.payloads[0][1] & 0x10:  # the type byte says a 5 Ultra: its near sensors
        return values[:, list(glove5dt.SENSORS_5)], "5U"
    return values[:, list(glove5dt.SENSORS_14)], "14U"


def hand_of(stream, drives: str | None = None) -> str:
    """The hand a glove stream animates: ``drives`` (from the manifest) or its name."""
    return (drives or stream.name.split("-")[-1]).lower()


def take_calibrations(take) -> dict[str, Calibration]:
    """Each glove's calibration by hand from a take of fists and flat hands."""
    out = {}
    for name, s in take.streams.items():
        if s.kind in GLOVE_KINDS and s.payloads:
            raw, model = sensor_values(s)
            drives = take.manifest.get("devices", {}).get(name, {}).get("drives_hand")
            out[hand_of(s, drives)] = Calibration.from_values(raw, model)
    if not out:
        raise InputError(f"{take.path}: no glove stream to calibrate from")
    return out


def calibration_json(calibrations: dict[str, Calibration]) -> str:
    return json.dumps({"format": "mocap-glove-calibration",
                       "gloves": {hand: c.as_dict() for hand, c in sorted(calibrations.items())}}, indent=1)


def gestures(scaled: np.ndarray, model: str) -> np.ndarray:
    """The SDK's gesture number per sample: bits of the open fingers (index 1, middle 2,
    ring 4, little 8), 0 a fist, 15 a flat hand, -1 when a finger is in between.
    Two-sensor fingers: the larger value decides closed, the smaller open."""
    if model == "5U":
        near = far = scaled[:, 1:5]
    else:
        near = scaled[:, [3, 6, 9, 12]]
        far = scaled[:, [4, 7, 10, 13]]
    closed = np.maximum(near, far) > GESTURE_CLOSED
    opened = np.minimum(near, far) < GESTURE_OPEN
    number = (opened * np.array([1, 2, 4, 8])).sum(axis=1)
    return np.where((closed | opened).all(axis=1), number, -1)


FINGER_JOINTS = ("ThumbMCP", "ThumbIP") + tuple(f"{f}{j}" for f in FINGERS for j in ("MCP", "PIP", "DIP"))


@functools.lru_cache(maxsize=16)
def _angle_maps(model: str, bend: tuple, spread_deg: float, thumb_spread_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """The hand model as two linear maps from scaled sensors (columns of the model's
    channels) to ``FINGER_JOINTS``' flexion and abduction, radians: (channels, joints) each."""
    channels = 5 if model == "5U" else 14
    flex, abd = np.zeros((channels, len(FINGER_JOINTS))), np.zeros((channels, len(FINGER_JOINTS)))
    b = {k: np.radians(v) for k, v in bend}
    for j, name in enumerate(FINGER_JOINTS):
        finger = "Thumb" if name.startswith("Thumb") else name[:-3]
        kind = name if finger == "Thumb" else name[-3:]
        sensor = FINGER_OF_5[finger] if model == "5U" else FLEX_14[name if kind != "DIP" else f"{finger}PIP"]
        flex[sensor, j] = b[kind]  # no DIP sensor: the DIP bends as its PIP
    if model != "5U":  # abduction sensors sit between fingers: thumb-index, index-middle, middle-ring, ring-little
        s, column = np.radians(spread_deg), FINGER_JOINTS.index
        abd[2, column("ThumbMCP")] = np.radians(thumb_spread_deg)
        abd[5, column("IndexMCP")] = 0.5 * s
        abd[8, column("RingMCP")] = -0.5 * s
        abd[8, column("LittleMCP")], abd[11, column("LittleMCP")] = -0.5 * s, -s
    return flex, abd


def finger_angles(scaled: np.ndarray, model: str, hand: HandModel) -> tuple[np.ndarray, np.ndarray]:
    """Flexion and abduction (samples, ``FINGER_JOINTS``) in radians of scaled sensor values."""
    flex, abd = _angle_maps(model, tuple(sorted(hand.bend.items())), float(hand.spread), float(hand.thumb_spread))
    return scaled @ flex, scaled @ abd


def joint_angles(scaled: np.ndarray, model: str, hand: HandModel) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per finger joint (side-less name): (flexion, abduction) in radians per sample."""
    flex, abd = finger_angles(scaled, model, hand)
    return {name: (flex[:, j], abd[:, j]) for j, name in enumerate(FINGER_JOINTS)}


def axes(hand_side: str):
    """The hinge (curl toward the palm) and spread axes of a hand in its T-pose frames."""
    sign = 1.0 if hand_side == "Left" else -1.0  # the bones point along +x on the left, -x on the right
    return np.array([0.0, 0.0, -sign]), np.array([0.0, sign, 0.0])  # hinge: bone x palm (palm -y)


def finger_rotations(flex: np.ndarray, abd: np.ndarray, side: str) -> tuple[list[str], np.ndarray]:
    """The ``FINGER_JOINTS`` of the ``side`` hand (``Left``, ``Right``) and their local
    rotations (samples, joints, 4) for ``finger_angles``: flexion about the hinge, then
    abduction about the spread axis."""
    hinge, spread = axes(side)
    return [f"{k}{side}" for k in FINGER_JOINTS], rot.mul(rot.about(spread, abd), rot.about(hinge, flex))


def solve(stream, times: np.ndarray, drives: str | None = None, calibration: Calibration | None = None,
          hand: HandModel | None = None, skeleton=None) -> Track:
    """The finger track of a glove stream (``GLOVE_KINDS``: USB or serial); ``drives`` the
    hand it animates (default: the glove's own hand, from its stream's name)."""
    raw, model = sensor_values(stream)
    side = hand_of(stream, drives).capitalize()
    if isinstance(calibration, dict):
        calibration = calibration.get(side.lower(), calibration.get("*"))
    calibration = calibration or Calibration.from_values(raw, model)
    if calibration.model != model:
        raise InputError(f"the calibration of the {side.lower()} glove is for a {calibration.model} glove, "
                         f"this one is a {model}")
    scaled = calibration.scale(raw)
    sk = skeleton or skeletons.performer()
    names, rots = finger_rotations(*finger_angles(scaled, model, hand or HandModel()), side)
    joints = sk.indices(names)
    conf = np.ones((len(raw), len(names)), dtype=np.float32)
    return Track(stream.name, times, np.asarray(joints), rots, conf, None,
                 {"calibration": {"lower": calibration.lower.tolist(), "upper": calibration.upper.tolist()},
                  "model": model, "drives": side.lower(), "gestures": gestures(scaled, model)})


def stream_gestures(stream, calibration: Calibration | None = None) -> dict[int, int]:
    """How many samples of a glove stream show each SDK gesture number (-1: none)."""
    raw, model = sensor_values(stream)
    cal = calibration or Calibration.from_values(raw, model)
    values, counts = np.unique(gestures(cal.scale(raw), model), return_counts=True)
    return {int(v): int(c) for v, c in zip(values, counts, strict=True)}
