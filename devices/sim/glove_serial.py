"""The serial glove twin: packets of a scripted hand on a pyserial ``loop://`` port, with faults.

The real ``SerialGlove`` driver reads the port; the twin's thread writes one
packet per 1/75 s in the chosen protocol. Faults by packet index:
``"garbage"`` (random bytes before the packet), ``"drop-byte"`` (one byte of
the packet lost) and ``"bad"`` (a corrupt packet: wrong end byte or
checksum).
"""

from __future__ import annotations

import threading
import time

import numpy as np

from devices import glove5dt_serial as gs
from devices.sim.glove_usb import scripted_values

ULTRA_TYPE = {"right": 0x02, "left": 0x03}  # 14 Ultra, wireless port A


def packet(index: int, protocol: str, hand: str = "right") -> bytes:
    """Packet number ``index`` of the scripted hand in ``protocol``."""
    pid = 0x0000 if hand == "right" else 0x0001
    words = scripted_values(index, pid)[0]
    if protocol == "ultra":
        return gs.pack_ultra(ULTRA_TYPE[hand], 1, words)
    if protocol.startswith("dg5"):
        body = bytes([gs.DG5_HEADER, *(int(w) >> 4 for w in words[[0, 3, 6, 9, 12]]), 128, 128])
        return body + bytes([gs.dg5_checksum(body + b"\0")])
    return b"<D" + words.astype(">u2").tobytes() + b"\0\0"


def corrupt(data: bytes, protocol: str) -> bytes:
    if protocol == "ultra":
        return data[:-1] + b"\x00"
    if protocol.startswith("dg5"):
        return data[:-1] + bytes([data[-1] ^ 0xFF])
    return data[:1] + b"X" + data[2:]


class _PortThatStartsTheGlove:
    """The twin's ``loop://`` port as the driver sees it: the glove starts sending when the
    port is first read, as a real glove's packets are there once its port is opened."""

    def __init__(self, port, start):
        self._port, self._start = port, start

    def read(self, size: int = 1) -> bytes:
        self._start()
        return self._port.read(size)

    @property
    def in_waiting(self) -> int:
        self._start()
        return self._port.in_waiting

    def __getattr__(self, name):
        return getattr(self._port, name)


class SerialGloveTwin:
    """Owns a ``loop://`` port (``self.port``) and writes packets into it at ``rate`` Hz,
    from ``start()`` or the port's first read."""

    def __init__(self, protocol: str = "ultra", hand: str = "right", rate: float = 75.0, faults=None, seed: int = 0):
        import serial

        self.protocol, self.hand, self.rate = protocol, hand, rate
        self.faults = dict(faults or {})
        self.port = _PortThatStartsTheGlove(serial.serial_for_url("loop://", timeout=0.05), self.start)
        self.rng = np.random.default_rng(seed)
        self.sent: list[int] = []  # indices of the packets written whole
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sim-serial-glove", daemon=True)
        self._started = threading.Lock()

    def start(self) -> "SerialGloveTwin":
        with self._started:
            if not self._thread.is_alive() and not self._stop.is_set():
                self._thread.start()
        return self

    def _run(self) -> None:
        start = time.monotonic()
        i = 0
        while not self._stop.is_set():
            wait = start + i / self.rate - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            data = packet(i, self.protocol, self.hand)
            fault = self.faults.get(i)
            if fault == "garbage":
                data = self.rng.integers(0, 256, 7, dtype=np.uint8).tobytes().replace(b"<", b"?") + data
                self.sent.append(i)
            elif fault == "drop-byte":
                data = data[:5] + data[6:]
            elif fault == "bad":
                data = corrupt(data, self.protocol)
            else:
                self.sent.append(i)
            self.port.write(data)
            i += 1

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
