"""A VMC performer (another app, a phone) as a device: OSC packets received on a UDP port.

Each datagram is one sample: its arrival on the host clock, the ``/VMC/Ext/T`` time it
carries (the sender's seconds) or None, and the datagram itself. A datagram that is not
OSC 1.0 (``devices.osc.decode``) or holds no ``/VMC/`` message is counted as an error and
dropped, as the protocol asks of a receiver; nothing a sender does stops the recording.
"""

from __future__ import annotations

import socket
import threading
import time

from devices import osc
from devices.errors import DeviceError

DEFAULT_PORT = 39539  # the port VMC performers send to by default
POLL_S = 0.1  # how often a quiet socket looks at the stop flag


class VmcIn:
    """Listen on ``host``:``port`` (UDP) for a VMC performer."""

    def __init__(self, host: str = "0.0.0.0", port: int = DEFAULT_PORT):
        self.host, self.port = host, port
        self.sock: socket.socket | None = None
        self.bad = 0
        self.other = 0
        self.got = 0

    def open(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((self.host, self.port))
        except OSError as e:
            self.sock.close()
            self.sock = None
            raise DeviceError(f"--vmc-in {self.host}:{self.port}: cannot listen ({e.strerror or e}); is another "
                              "receiver using that port? choose another with --vmc-in :PORT") from None
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.settimeout(POLL_S)
        self.port = self.sock.getsockname()[1]

    def samples(self, stop: threading.Event | None = None):
        while not (stop and stop.is_set()):
            try:
                data, _ = self.sock.recvfrom(65536)
            except socket.timeout:
                continue
            now = time.monotonic_ns()
            try:
                messages = osc.decode(data)
            except osc.OscError:
                self.bad += 1
                continue
            if not any(address.startswith("/VMC/") for address, _ in messages):
                self.other += 1
                continue
            sent = next((args[0] for address, args in messages if address == "/VMC/Ext/T" and args
                         and isinstance(args[0], float)), None)
            self.got += 1
            yield now, sent, data

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    def errors(self) -> int:
        return self.bad

    def facts(self) -> dict:
        return {"listen": f"{self.host}:{self.port}", "packets": self.got, "malformed_dropped": self.bad,
                "not_vmc_dropped": self.other}
