"""The interface every driver offers the recorder.

A driver knows nothing of skeletons or files: it opens its device, yields
``(host_time_ns, device_time, payload)`` samples until ``stop`` is set (host
time from ``time.monotonic_ns`` at arrival, device time in the device's own
units or None, payload bytes in the layout the driver documents), closes,
and reports what it counted and learnt.
"""

from __future__ import annotations

import threading
from typing import Iterator, Protocol, runtime_checkable

Sample = tuple[int, "float | None", bytes]


@runtime_checkable
class Driver(Protocol):
    def open(self) -> None:
        """Open the device; raises ``DeviceError`` with what to do when it cannot."""

    def samples(self, stop: threading.Event | None = None) -> Iterator[Sample]:
        """Samples as they arrive until ``stop`` is set; ``DeviceGone`` when unplugged."""

    def close(self) -> None:
        """Release the device; safe to call twice."""

    def errors(self) -> int:
        """Transfer or parse errors counted so far (short reads, bad packets, failed reads)."""

    def facts(self) -> dict:
        """What the driver learnt while running, for the take's manifest (actual camera
        settings, transfer counters); empty when nothing."""
