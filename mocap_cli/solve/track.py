"""A solved stream: some joints of the performer over that stream's own sample times."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Track:
    """Local rotations (F, n, 4) and optionally translations (F, n, 3) of the performer's
    joints ``joints`` (indices), at ``times`` (seconds on the host clock), with confidence
    (F, n). ``meta`` holds what the solver learnt (calibration, bone lengths, ...)."""

    name: str
    times: np.ndarray
    joints: np.ndarray
    rotations: np.ndarray
    confidence: np.ndarray
    translations: np.ndarray | None = None
    meta: dict = field(default_factory=dict)
