"""5DT gloves over a serial port (pyserial): the Ultra's serial and wireless-kit
packets, and the older Data Glove 5 and Data Glove 16 protocols.

Each protocol has a resynchronising parser: ``feed(bytes)`` returns the
complete packets found so far and counts garbage bytes and bad packets, so a
stream with noise, a dropped byte or a corrupt packet recovers at the next
packet. ``SerialGlove`` drives a port (a device path, a pyserial URL, or an
open pyserial object) with one of them; samples are ``(host_time_ns,
device_time, packet)`` with the raw packet as payload and the packet count
as device time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from devices.errors import DeviceError

ULTRA_START, ULTRA_END, ULTRA_SIZE = 0x3C, 0x3E, 29
DG5_HEADER, DG5_SIZE = 0x80, 9
DG16_SIZE, DG16_INFO_SIZE = 36, 7
BAUD = {"ultra": 115200, "dg5": 19200, "dg5-wireless": 9600, "dg16": 19200}


def unpack_ultra(packet: bytes) -> np.ndarray:
    """The 16 12-bit sensor values of a 29-byte Ultra serial packet (high nibble first)."""
    b = packet
    out = np.empty(16, dtype=np.uint16)
    for k in range(16):
        if k % 2 == 0:
            j = 3 + 3 * k // 2
            out[k] = (b[j] << 4) | (b[j + 1] >> 4)
        else:
            j = 3 + (3 * k - 1) // 2
            out[k] = ((b[j] & 0x0F) << 8) | b[j + 1]
    return out


def pack_ultra(type_byte: int, version: int, values, checksum: int = 0) -> bytes:
    """A 29-byte Ultra serial packet (the inverse of ``unpack_ultra``)."""
    v = [int(x) & 0x0FFF for x in values]
    body = bytearray()
    for k in range(0, 16, 2):
        a, c = v[k], v[k + 1]
        body += bytes([a >> 4, ((a & 0x0F) << 4) | (c >> 8), c & 0xFF])
    return bytes([ULTRA_START, type_byte, version]) + bytes(body) + bytes([checksum & 0xFF, ULTRA_END])


def dg5_checksum(packet: bytes) -> int:
    """XOR of bytes 1..7 of a Data Glove 5 packet."""
    c = 0
    for x in packet[1:8]:
        c ^= x
    return c


@dataclass
class ParserStats:
    packets: int = 0
    garbage_bytes: int = 0
    bad_packets: int = 0


class _Parser:
    def __init__(self):
        self.buffer = bytearray()
        self.stats = ParserStats()

    def _skip_to(self, marker: int, start: int = 0) -> bool:
        """Drop bytes before the next ``marker`` (from ``start``); False if none is buffered."""
        i = self.buffer.find(bytes([marker]), start)
        if i < 0:
            self.stats.garbage_bytes += len(self.buffer)
            self.buffer.clear()
            return False
        self.stats.garbage_bytes += i
        del self.buffer[:i]
        return True


class UltraParser(_Parser):
    """Ultra serial packets ``<`` type version 24 bytes checksum ``>``; the checksum is ignored
    (its algorithm is unpublished), the frame bytes are checked."""

    def feed(self, data: bytes) -> list[bytes]:
        self.buffer += data
        out = []
        while self._skip_to(ULTRA_START):
            if len(self.buffer) < ULTRA_SIZE:
                break
            if self.buffer[ULTRA_SIZE - 1] != ULTRA_END:
                self.stats.bad_packets += 1
                del self.buffer[:1]  # resynchronise on the next '<'
                continue
            out.append(bytes(self.buffer[:ULTRA_SIZE]))
            del self.buffer[:ULTRA_SIZE]
            self.stats.packets += 1
        return out


class DG5Parser(_Parser):
    """Data Glove 5 packets ``0x80`` + 7 values + XOR checksum, optionally followed by a
    capability byte (detected: it is counted, not assumed)."""

    def __init__(self):
        super().__init__()
        self.capability_bytes = 0

    def feed(self, data: bytes) -> list[bytes]:
        self.buffer += data
        out = []
        while self._skip_to(DG5_HEADER):
            if len(self.buffer) < DG5_SIZE + 1:
                break
            packet = bytes(self.buffer[:DG5_SIZE])
            if dg5_checksum(packet) != packet[8]:
                self.stats.bad_packets += 1
                del self.buffer[:1]
                continue
            extra = 0
            if self.buffer[DG5_SIZE] != DG5_HEADER:
                if len(self.buffer) < DG5_SIZE + 2:
                    break
                if self.buffer[DG5_SIZE + 1] == DG5_HEADER:
                    extra = 1
                    self.capability_bytes += 1
            out.append(packet)
            del self.buffer[:DG5_SIZE + extra]
            self.stats.packets += 1
        return out


class DG16Parser(_Parser):
    """Data Glove 16: 36-byte data packets ``<D`` + 16 big-endian words + 2 bytes; the
    interleaved 7-byte ``<I`` info packets are skipped. Having no checksum, a packet is
    taken once the next one is seen to start right after it (one packet of latency)."""

    def feed(self, data: bytes) -> list[bytes]:
        self.buffer += data
        out = []
        while self._skip_to(ord("<")):
            if len(self.buffer) < 2:
                break
            kind = self.buffer[1]
            if kind == ord("I"):
                if len(self.buffer) < DG16_INFO_SIZE:
                    break
                del self.buffer[:DG16_INFO_SIZE]
                continue
            if kind != ord("D"):
                self.stats.bad_packets += 1
                del self.buffer[:1]
                continue
            if len(self.buffer) < DG16_SIZE + 1:
                break  # a packet is whole only when the next one starts right after it
            if self.buffer[DG16_SIZE] != ord("<"):
                self.stats.bad_packets += 1  # a byte was lost or added: this packet is not whole
                del self.buffer[:1]
                continue
            out.append(bytes(self.buffer[:DG16_SIZE]))
            del self.buffer[:DG16_SIZE]
            self.stats.packets += 1
        return out


PARSERS = {"ultra": UltraParser, "dg5": DG5Parser, "dg5-wireless": DG5Parser, "dg16": DG16Parser}


def decode_packet(packet: bytes, protocol: str) -> np.ndarray:
    """Sensor values of one packet: 16 (Ultra, DG16) or 7 (DG5: 5 fingers, pitch, roll)."""
    if protocol == "ultra":
        return unpack_ultra(packet)
    if protocol.startswith("dg5"):
        return np.frombuffer(packet[1:8], dtype=np.uint8).astype(np.uint16)
    return np.frombuffer(packet[2:34], dtype=">u2").astype(np.uint16)


class SerialGlove:
    """A serial 5DT glove on ``port`` (path, pyserial URL or open pyserial port)."""

    def __init__(self, port, protocol: str = "ultra", hand: str | None = None):
        if protocol not in PARSERS:
            raise DeviceError(f"unknown glove protocol {protocol!r}; choose from {', '.join(PARSERS)}")
        self.protocol, self.hand = protocol, hand
        self.parser = PARSERS[protocol]()
        self._port_spec = port
        self.port = None
        self.count = 0

    def open(self) -> None:
        import serial

        if isinstance(self._port_spec, str):
            try:
                self.port = serial.serial_for_url(self._port_spec, baudrate=BAUD[self.protocol], timeout=0.05)
            except serial.SerialException as e:
                raise DeviceError(f"glove on {self._port_spec}: cannot open the serial port ({e}); check the "
                                  "path and that your user is in the 'dialout' group") from None
        else:
            self.port = self._port_spec
        if self.protocol == "dg5":
            self.port.write(b"D")  # continuous mode (the wired DG5 answers commands)

    def samples(self, stop=None):
        pending: list[bytes] = []
        while stop is None or not stop.is_set():
            if not pending:
                data = self.port.read(max(1, getattr(self.port, "in_waiting", 0) or 1))
                if not data:
                    continue
                now = time.monotonic_ns()
                pending = self.parser.feed(data)
            while pending:
                yield now, float(self.count), pending.pop(0)
                self.count += 1

    def errors(self) -> int:
        return int(self.parser.stats.bad_packets)

    def facts(self) -> dict:
        return {"counters": dict(vars(self.parser.stats))}

    def close(self) -> None:
        if self.port is not None and isinstance(self._port_spec, str):
            self.port.close()
