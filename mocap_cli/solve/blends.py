"""Blend shape weights from the 68 face landmarks of one frame (dlib's numbering).

Eyes: the eye aspect ratio (Soukupová and Čech, 2016: the two lid distances over twice
the corner distance, about 0.3 open and under 0.2 in a blink) mapped from ``EYE_OPEN``
(0) to ``EYE_CLOSED`` (1); points 36-41 are the person's right eye, 42-47 the left.
Mouth: the inner lips' opening over the mouth's width (``A``, jaw open) and the mouth's
width over the outer eye corners' distance against its rest (wide: ``I`` and ``E``,
narrow: ``U`` and ``O``). Weights are 0 to 1; ``vrm0`` gives VRM 0.x's presets (``A I U E
O Blink Blink_L Blink_R``), ``arkit`` Apple's ARKit names for the same measures.
"""

from __future__ import annotations

import numpy as np

EYE_OPEN, EYE_CLOSED = 0.28, 0.12  # eye aspect ratios
MOUTH_OPEN = 0.6  # inner-lip opening / mouth width of a wide-open mouth
MOUTH_REST = 0.55  # mouth width / outer eye corners at rest
MOUTH_RANGE = 0.12  # how much wider (or narrower) counts as fully so
PRESETS = ("vrm0", "arkit")


def _eye(p: np.ndarray, first: int) -> float:
    e = p[first:first + 6]
    ratio = (np.linalg.norm(e[1] - e[5]) + np.linalg.norm(e[2] - e[4])) / (2.0 * np.linalg.norm(e[0] - e[3]) or 1.0)
    return float(np.clip((EYE_OPEN - ratio) / (EYE_OPEN - EYE_CLOSED), 0.0, 1.0))


def measures(points: np.ndarray) -> dict[str, float]:
    """Blink of each eye, the mouth's opening, widening and narrowing, 0 to 1."""
    p = np.asarray(points, dtype=np.float64)
    width = np.linalg.norm(p[54] - p[48])
    opening = float(np.clip(np.linalg.norm(p[66] - p[62]) / (width or 1.0) / MOUTH_OPEN, 0.0, 1.0))
    spread = width / (np.linalg.norm(p[45] - p[36]) or 1.0) - MOUTH_REST
    return {"blink_right": _eye(p, 36), "blink_left": _eye(p, 42), "open": opening,
            "wide": float(np.clip(spread / MOUTH_RANGE, 0.0, 1.0)), "narrow": float(np.clip(-spread / MOUTH_RANGE, 0.0, 1.0))}


def weights(points: np.ndarray, preset: str = "vrm0") -> dict[str, float]:
    """The blend shapes of ``preset`` for one frame's landmarks (68, 2)."""
    m = measures(points)
    closed = 1.0 - m["open"]
    if preset == "arkit":
        return {"eyeBlinkLeft": m["blink_left"], "eyeBlinkRight": m["blink_right"], "jawOpen": m["open"],
                "mouthSmileLeft": m["wide"] * closed, "mouthSmileRight": m["wide"] * closed,
                "mouthPucker": m["narrow"] * closed, "mouthFunnel": m["narrow"] * m["open"]}
    both = min(m["blink_left"], m["blink_right"])
    return {"A": m["open"] * (1.0 - m["narrow"]) * (1.0 - m["wide"]), "I": m["wide"] * closed,
            "U": m["narrow"] * closed, "E": m["wide"] * m["open"], "O": m["narrow"] * m["open"],
            "Blink": both, "Blink_L": m["blink_left"] - both, "Blink_R": m["blink_right"] - both}
