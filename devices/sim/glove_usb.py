"""An emulated 5DT Ultra glove on a pyusb backend, so the real driver runs against it.

``GloveBackend`` implements pyusb's ``IBackend`` for any number of
``EmulatedGlove`` devices: device, configuration, interface and endpoint
descriptors, string descriptors, the kernel-driver calls, and an interrupt
IN endpoint that delivers a 64-byte report every 1/75 s of its own clock
(offset and drift configurable) from a scripted hand motion. Faults can be
scheduled by report index: ``"short"`` (a 32-byte read), ``"stall"`` (EPIPE
until the halt is cleared), ``"timeout"`` (a report never sent) and
``"unplug"`` (ENODEV from then on, and gone from enumeration); a glove can
also prefix a report-id byte or refuse access.
"""

from __future__ import annotations

import array
import errno
import functools
import threading
import time
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import usb.backend
import usb.core

from devices.glove5dt import REPORT_SIZE, SENSORS_5, SENSORS_14, VENDOR_ID, describe_product

ENDPOINT_ADDRESS = 0x81
INTERRUPT = 0x03


def scripted_values(index: np.ndarray | int, product_id: int, rate: float = 75.0) -> np.ndarray:
    """The emulated glove's 16 report words (uint16, 12-bit) at report ``index``:
    each sensor sweeps its own glove-specific part of 0..4095 (fists and flat hands)."""
    i = np.atleast_1d(np.asarray(index, dtype=np.float64))
    t = i[:, None] / rate
    k = np.arange(16)
    lo = 900 + 37 * k + 11 * (product_id & 0x1F)
    span = 1500 + 23 * k
    words = lo + span * (0.5 - 0.5 * np.cos(2 * np.pi * (0.3 + 0.05 * k) * t + 0.4 * k))
    words = np.round(words).astype(np.uint16) & 0x0FFF
    used = SENSORS_5 if describe_product(product_id).model == "5U" else SENSORS_14
    mask = np.zeros(16, dtype=bool)
    mask[list(used)] = True
    return np.where(mask, words, 0).astype(np.uint16)


REPORT_BLOCK = 75  # reports scripted at once (a second of them): the emulator's own cost stays small


@functools.lru_cache(maxsize=8)
def _report_block(block: int, product_id: int) -> tuple[bytes, ...]:
    """Reports ``block * REPORT_BLOCK`` onwards, ``REPORT_BLOCK`` of them."""
    words = scripted_values(np.arange(block * REPORT_BLOCK, (block + 1) * REPORT_BLOCK), product_id)
    return tuple(w.astype(">u2").tobytes() + bytes(32) for w in words)


def report(index: int, product_id: int) -> bytes:
    """The 64-byte input report number ``index``: 16 big-endian words, then 32 zero bytes."""
    return _report_block(index // REPORT_BLOCK, product_id)[index % REPORT_BLOCK]


@dataclass
class EmulatedGlove:
    """One glove: product id, bus position, its clock and a fault schedule {report index: fault}."""

    product_id: int
    address: int = 1
    bus: int = 1
    rate: float = 75.0
    clock_offset: float = 0.0  # seconds the glove's clock is ahead of the host's
    drift_ppm: float = 0.0  # how much faster the glove's clock runs
    faults: dict = field(default_factory=dict)
    kernel_driver: bool = True
    report_id: bool = False  # prefix every report with a report-id byte (65-byte reads)
    access_denied: bool = False  # the host user lacks permission (no udev rule)
    start: float | None = None  # host monotonic seconds of report 0; set when first read
    sent: int = 0
    stalled: bool = False
    unplugged: bool = False
    claimed: bool = False
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def due(self, index: int) -> float:
        """Host time (monotonic s) at which report ``index`` is ready."""
        return self.start + index / (self.rate * (1.0 + self.drift_ppm * 1e-6)) - self.clock_offset


def _device_descriptor(g: EmulatedGlove):
    return SimpleNamespace(
        bLength=18, bDescriptorType=1, bcdUSB=0x0110, bDeviceClass=0, bDeviceSubClass=0, bDeviceProtocol=0,
        bMaxPacketSize0=8, idVendor=VENDOR_ID, idProduct=g.product_id, bcdDevice=0x0100, iManufacturer=1,
        iProduct=2, iSerialNumber=3, bNumConfigurations=1, address=g.address, bus=g.bus, port_number=g.address,
        port_numbers=(g.address,), speed=2)


_CONFIG = SimpleNamespace(bLength=9, bDescriptorType=2, wTotalLength=34, bNumInterfaces=1, bConfigurationValue=1,
                          iConfiguration=0, bmAttributes=0x80, bMaxPower=50, extra_descriptors=[])
_INTERFACE = SimpleNamespace(bLength=9, bDescriptorType=4, bInterfaceNumber=0, bAlternateSetting=0, bNumEndpoints=1,
                             bInterfaceClass=3, bInterfaceSubClass=0, bInterfaceProtocol=0, iInterface=0,
                             extra_descriptors=[])
_ENDPOINT = SimpleNamespace(bLength=7, bDescriptorType=5, bEndpointAddress=ENDPOINT_ADDRESS, bmAttributes=INTERRUPT,
                            wMaxPacketSize=REPORT_SIZE, bInterval=10, bRefresh=0, bSynchAddress=0,
                            extra_descriptors=[])


class GloveBackend(usb.backend.IBackend):
    """pyusb backend serving ``EmulatedGlove`` devices."""

    def __init__(self, gloves):
        super().__init__()
        self.gloves = list(gloves)
        self.configuration = {}

    # enumeration and descriptors
    def enumerate_devices(self):
        return [g for g in self.gloves if not g.unplugged]

    def get_device_descriptor(self, dev):
        return _device_descriptor(dev)

    def get_configuration_descriptor(self, dev, config):
        if config != 0:
            raise IndexError(config)
        return _CONFIG

    def get_interface_descriptor(self, dev, intf, alt, config):
        if (intf, alt, config) != (0, 0, 0):
            raise IndexError(intf)
        return _INTERFACE

    def get_endpoint_descriptor(self, dev, ep, intf, alt, config):
        if ep != 0:
            raise IndexError(ep)
        return _ENDPOINT

    # handles
    def open_device(self, dev):
        self._check(dev)
        if dev.access_denied:
            raise usb.core.USBError("Access denied (insufficient permissions)", errno=errno.EACCES)
        return dev

    def close_device(self, dev_handle):
        pass

    def set_configuration(self, dev_handle, config_value):
        self._check(dev_handle)
        self.configuration[id(dev_handle)] = config_value

    def get_configuration(self, dev_handle):
        self._check(dev_handle)
        if id(dev_handle) not in self.configuration:
            raise usb.core.USBError("not configured", errno=errno.EIO)
        return self.configuration[id(dev_handle)]

    def claim_interface(self, dev_handle, intf):
        self._check(dev_handle)
        if dev_handle.kernel_driver:
            raise usb.core.USBError("Resource busy", errno=errno.EBUSY)
        dev_handle.claimed = True

    def release_interface(self, dev_handle, intf):
        dev_handle.claimed = False

    def is_kernel_driver_active(self, dev_handle, intf):
        return dev_handle.kernel_driver

    def detach_kernel_driver(self, dev_handle, intf):
        dev_handle.kernel_driver = False

    def attach_kernel_driver(self, dev_handle, intf):
        self._check(dev_handle)
        dev_handle.kernel_driver = True

    def clear_halt(self, dev_handle, ep):
        self._check(dev_handle)
        dev_handle.stalled = False

    def ctrl_transfer(self, dev_handle, bmRequestType, bRequest, wValue, wIndex, data, timeout):
        self._check(dev_handle)
        if bRequest == 0x06 and wValue >> 8 == 3:  # GET_DESCRIPTOR (string)
            index = wValue & 0xFF
            if index == 0:
                payload = bytes([4, 3, 0x09, 0x04])
            else:
                info = describe_product(dev_handle.product_id)
                text = {1: "5DT", 2: f"5DT Data Glove {info.model[:-1]} Ultra",
                        3: f"SIM{dev_handle.product_id:04X}{dev_handle.address:02d}"}.get(index, "")
                raw = text.encode("utf-16-le")
                payload = bytes([2 + len(raw), 3]) + raw
            n = min(len(payload), len(data))
            data[:n] = array.array("B", payload[:n])
            return n
        raise usb.core.USBError("Pipe error", errno=errno.EPIPE)

    # the interrupt endpoint
    def intr_read(self, dev_handle, ep, intf, buff, timeout):
        g = dev_handle
        self._check(g)
        if not g.claimed:
            raise usb.core.USBError("interface not claimed", errno=errno.EACCES)
        with g.lock:
            if g.start is None:
                g.start = time.monotonic()
            index = g.sent
            fault = g.faults.get(index)
            if fault == "unplug":
                g.unplugged = True
                raise usb.core.USBError("No such device (it may have been disconnected)", errno=errno.ENODEV)
            if g.stalled or fault == "stall":
                g.stalled = True
                g.faults.pop(index, None)
                raise usb.core.USBError("Pipe error", errno=errno.EPIPE)
            wait = g.due(index) - time.monotonic()
            if wait > timeout / 1000.0:
                time.sleep(timeout / 1000.0)
                raise usb.core.USBTimeoutError("Operation timed out", errno=errno.ETIMEDOUT)
            if wait > 0:
                time.sleep(wait)
            g.sent += 1
            if fault == "timeout":  # this report was lost on the wire
                time.sleep(min(timeout / 1000.0, 1.0 / g.rate))
                raise usb.core.USBTimeoutError("Operation timed out", errno=errno.ETIMEDOUT)
            data = (b"\x01" if g.report_id else b"") + report(index, g.product_id)
            if fault == "short":
                data = data[:32]
        n = min(len(data), len(buff))
        buff[:n] = array.array("B", data[:n])
        return n

    def _check(self, g):
        if g.unplugged:
            raise usb.core.USBError("No such device (it may have been disconnected)", errno=errno.ENODEV)
