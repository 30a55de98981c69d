"""5DT Data Glove Ultra (5 Ultra, 14 Ultra) over USB, through pyusb.

The product id tells model, hand and link (bit 0 left, bit 1 wireless,
bits 1+2 wireless port B, bit 4 the 5-sensor model). The glove streams
64-byte input reports by itself once polled: bytes 0-31 are 16 big-endian
words of 12-bit sensor values. The 14 Ultra's channels are words 0-13 in
the SDK's sensor order; the 5 Ultra's are words 0, 3, 6, 9, 12 (thumb,
index, middle, ring, little). The glove has no clock: a sample's device
time is the number of reports read before it.

Samples are ``(host_time_ns, device_time, payload)`` with the raw 64-byte
report as payload; decoding happens offline (``decode``).
"""

from __future__ import annotations

import errno
import time
from dataclasses import dataclass, field

import numpy as np

from devices.errors import DeviceError, DeviceGone

VENDOR_ID = 0x5D70
REPORT_SIZE = 64
RATE_HZ = 75.0  # nominal (BCI2000); the recorder measures the real rate
SENSORS_14 = tuple(range(14))
SENSORS_5 = (0, 3, 6, 9, 12)
SENSOR_NAMES = ("thumb near", "thumb far", "thumb-index", "index near", "index far", "index-middle",
                "middle near", "middle far", "middle-ring", "ring near", "ring far", "ring-little",
                "little near", "little far")
UDEV_RULE = 'SUBSYSTEM=="usb", ATTR{idVendor}=="5d70", MODE="0666"'
READ_TIMEOUT_MS = 100


@dataclass(frozen=True)
class GloveInfo:
    """What a product id says: model ("5U" or "14U"), hand, link and the SDK's glove type."""

    product_id: int
    model: str
    hand: str
    link: str  # "wired", "wireless-A", "wireless-B"
    sdk_type: int  # 3 DG5U USB, 10 DG14U USB, 2/9 the serial wireless kit

    @property
    def channels(self) -> tuple[int, ...]:
        return SENSORS_5 if self.model == "5U" else SENSORS_14


def describe_product(product_id: int) -> GloveInfo:
    """Model, hand and link from a 5DT Ultra product id (the bit field)."""
    model = "5U" if product_id & 0x10 else "14U"
    hand = "left" if product_id & 0x01 else "right"
    link = "wireless-B" if product_id & 0x06 == 0x06 else "wireless-A" if product_id & 0x02 else "wired"
    if link == "wired":
        sdk = 3 if model == "5U" else 10
    else:
        sdk = 2 if model == "5U" else 9
    return GloveInfo(product_id, model, hand, link, sdk)


def decode(reports: np.ndarray | bytes, model: str) -> np.ndarray:
    """Sensor values (n, 5 or 14), uint16 in 0..4095, from raw 64-byte reports."""
    raw = np.frombuffer(bytes(reports), dtype=np.uint8) if isinstance(reports, (bytes, bytearray)) \
        else np.asarray(reports, dtype=np.uint8)
    words = raw.reshape(-1, REPORT_SIZE)[:, :32].copy().view(">u2").astype(np.uint16) & 0x0FFF
    return words[:, list(SENSORS_5 if model == "5U" else SENSORS_14)]


def usb_backend():
    """A libusb backend for pyusb: the system's libusb-1.0, else the libusb-package wheel's."""
    import usb.backend.libusb1

    backend = usb.backend.libusb1.get_backend()
    if backend is None:
        try:
            import libusb_package

            backend = libusb_package.get_libusb1_backend()
        except ImportError:
            backend = None
    if backend is None:
        raise DeviceError("libusb-1.0 was not found: install it (Debian/Ubuntu: apt install libusb-1.0-0; "
                          "macOS: brew install libusb) or pip install libusb-package")
    return backend


@dataclass
class Counters:
    """What went wrong while reading, counted (never silently dropped)."""

    reports: int = 0
    short_reads: int = 0
    timeouts: int = 0
    stalls: int = 0
    report_id_byte: bool = False
    errors: list = field(default_factory=list)


class Glove:
    """One USB glove: open, read reports, close. ``device`` is a pyusb Device."""

    def __init__(self, device):
        self.device = device
        self.info = describe_product(int(device.idProduct))
        self.counters = Counters()
        self._endpoint = None
        self._interface = None
        self._detached = False

    @property
    def port(self) -> str:
        return f"usb:{self.device.bus}:{self.device.address}"

    def open(self) -> None:
        """Detach the kernel's HID driver, claim the interface, find the interrupt IN endpoint."""
        import usb.core
        import usb.util

        dev = self.device
        try:
            cfg = dev.get_active_configuration() if _configured(dev) else None
            if cfg is None:
                dev.set_configuration()
                cfg = dev.get_active_configuration()
            intf = cfg[(0, 0)]
            self._interface = intf.bInterfaceNumber
            if _kernel_driver_active(dev, self._interface):
                dev.detach_kernel_driver(self._interface)
                self._detached = True
            usb.util.claim_interface(dev, self._interface)
        except usb.core.USBError as e:
            raise _explain(e, self.info) from None
        self._endpoint = usb.util.find_descriptor(
            intf, custom_match=lambda ep: usb.util.endpoint_direction(ep.bEndpointAddress) == usb.util.ENDPOINT_IN
            and usb.util.endpoint_type(ep.bmAttributes) == usb.util.ENDPOINT_TYPE_INTR)
        if self._endpoint is None:
            raise DeviceError(f"5DT glove {self.info.model} {self.info.hand}: no interrupt IN endpoint "
                              "in its descriptors; is this really a 5DT Ultra?")

    def read(self) -> bytes | None:
        """One 64-byte report, or None after a short read, timeout or stall (counted)."""
        import usb.core

        try:
            data = self._endpoint.read(REPORT_SIZE + 1, timeout=READ_TIMEOUT_MS)
        except usb.core.USBTimeoutError:
            self.counters.timeouts += 1
            return None
        except usb.core.USBError as e:
            if e.errno == errno.EPIPE:  # a stalled endpoint: clear it and go on
                self.counters.stalls += 1
                try:
                    self.device.clear_halt(self._endpoint.bEndpointAddress)
                except usb.core.USBError:
                    pass
                return None
            if e.errno in (errno.ENODEV, errno.EIO, errno.ENOENT) or "No such device" in str(e):
                raise DeviceGone(f"5DT glove {self.info.hand} ({self.port}) was disconnected") from None
            raise DeviceError(f"5DT glove {self.info.hand}: USB error {e}") from None
        data = bytes(data)
        if len(data) == REPORT_SIZE + 1:  # a report-id byte precedes the data
            self.counters.report_id_byte = True
            data = data[1:]
        if len(data) != REPORT_SIZE:
            self.counters.short_reads += 1
            return None
        self.counters.reports += 1
        return data

    def samples(self, stop=None):
        """``(host_time_ns, device_time, report)`` until ``stop`` (a threading.Event) is set."""
        while stop is None or not stop.is_set():
            report = self.read()
            if report is not None:
                yield time.monotonic_ns(), float(self.counters.reports - 1), report

    def errors(self) -> int:
        c = self.counters
        return int(c.short_reads + c.stalls + c.timeouts)

    def facts(self) -> dict:
        return {"counters": {k: v for k, v in vars(self.counters).items() if k != "errors"}}

    def close(self) -> None:
        import usb.core
        import usb.util

        try:
            if self._interface is not None:
                usb.util.release_interface(self.device, self._interface)
            if self._detached:
                self.device.attach_kernel_driver(self._interface)
        except usb.core.USBError:
            pass  # unplugged: nothing to give back
        usb.util.dispose_resources(self.device)


def _configured(dev) -> bool:
    import usb.core

    try:
        dev.get_active_configuration()
        return True
    except usb.core.USBError:
        return False


def _kernel_driver_active(dev, interface) -> bool:
    try:
        return bool(dev.is_kernel_driver_active(interface))
    except NotImplementedError:  # Windows and macOS backends
        return False


def _explain(e, info: GloveInfo) -> DeviceError:
    name = f"5DT glove {info.model} {info.hand}"
    if e.errno == errno.EACCES:
        return DeviceError(f"{name}: permission denied. Allow access with a udev rule: echo '{UDEV_RULE}' | "
                           "sudo tee /etc/udev/rules.d/99-5dt-glove.rules && sudo udevadm control --reload && "
                           "sudo udevadm trigger, then replug the glove")
    if e.errno == errno.EBUSY:
        return DeviceError(f"{name}: busy, another program holds it (close the 5DT software or other recorders)")
    return DeviceError(f"{name}: cannot open ({e})")


def find(backend=None) -> list[Glove]:
    """Every 5DT Ultra glove on USB (the system's libusb unless ``backend`` is given)."""
    import usb.core

    backend = backend or usb_backend()
    return [Glove(d) for d in usb.core.find(find_all=True, idVendor=VENDOR_ID, backend=backend)]
