"""The recorder: one reader thread per device, one writer thread per stream, one clock.

Every sample is stamped by its driver with ``time.monotonic_ns`` and the
device's own time, queued, and appended to the device's stream in the take
directory (flushed at least every 0.5 s). A device that fails mid-take is
logged in the manifest and the others keep recording; a full disk stops the
take cleanly with what was written kept; a full queue drops (and counts)
samples instead of stalling the device. The manifest is written at the
start and rewritten with the final counts at the end.
"""

from __future__ import annotations

import datetime as dt
import errno
import gc
import queue
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from devices.driver import Driver
from devices.errors import DeviceError, DeviceGone
from formats import rawtake
from formats.errors import FormatError

QUEUE_SECONDS = 10.0  # samples buffered between a device and its writer before drops start


@dataclass
class StreamSpec:
    """One stream of a take and the driver that fills it: stream name, kind, payload
    layout, facts for the manifest, nominal rate."""

    name: str
    kind: str
    driver: Driver
    layout: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    rate_hz: float = 100.0  # nominal, sizes the queue


@dataclass
class Status:
    """What a device's threads have done so far (read by the live display)."""

    state: str = "starting"  # starting, recording, stopped, disconnected, failed
    samples: int = 0
    written: int = 0
    drops: int = 0
    errors: int = 0
    first_ns: int | None = None
    last_ns: int | None = None
    message: str | None = None

    @property
    def rate(self) -> float:
        if self.first_ns is None or self.last_ns is None or self.samples < 2 or self.last_ns == self.first_ns:
            return 0.0
        return (self.samples - 1) / ((self.last_ns - self.first_ns) * 1e-9)


def _reader(dev: StreamSpec, status: Status, q: queue.Queue, stop: threading.Event, events: list):
    try:
        dev.driver.open()
        status.state = "recording"
        for host_ns, device_time, payload in dev.driver.samples(stop):
            if status.first_ns is None:
                status.first_ns = host_ns
            status.last_ns = host_ns
            status.samples += 1
            try:
                q.put_nowait((host_ns, device_time, payload))
            except queue.Full:
                status.drops += 1
            status.errors = dev.driver.errors()
        status.state = "stopped" if stop.is_set() else "ended"
    except DeviceGone as e:
        status.state, status.message = "disconnected", str(e)
        events.append({"time_ns": time.monotonic_ns(), "device": dev.name, "event": "disconnected", "message": str(e)})
    except Exception as e:  # a failing device never stops the others
        status.state, status.message = "failed", str(e) if isinstance(e, DeviceError) else f"{type(e).__name__}: {e}"
        events.append({"time_ns": time.monotonic_ns(), "device": dev.name, "event": "failed",
                       "message": status.message})
    finally:
        status.errors = dev.driver.errors()
        try:
            dev.driver.close()
        except Exception:
            pass
        q.put(None)


def _writer(writer: rawtake.StreamWriter, status: Status, q: queue.Queue, stop: threading.Event, take_state: dict):
    try:
        while True:
            item = q.get()
            if item is None:
                break
            writer.append(*item)
            status.written += 1
        writer.close()
    except OSError as e:
        take_state["stopped_by"] = "disk full" if e.errno == errno.ENOSPC else f"write error: {e}"
        stop.set()
        try:
            writer.close()
        except OSError:
            pass


def record(take_dir, devices: list[StreamSpec], duration: float | None = None, stop: threading.Event | None = None,
           on_status=None, status_period: float = 0.5) -> dict:
    """Record ``devices`` into the new directory ``take_dir`` until ``duration`` seconds
    pass, ``stop`` is set or Ctrl-C; returns the final manifest."""
    take = Path(take_dir)
    try:
        take.mkdir(parents=False, exist_ok=False)
    except FileExistsError:
        raise DeviceError(f"{take}: exists; a take is never overwritten, choose a new name") from None
    except FileNotFoundError:
        raise DeviceError(f"{take}: the folder {take.parent} does not exist") from None
    stop = stop or threading.Event()
    start_ns = time.monotonic_ns()
    manifest = {
        "format": "mocap-take", "version": rawtake.VERSION, "clock": "time.monotonic_ns",
        "created": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        "start_host_ns": start_ns, "settings": {"duration": duration},
        "devices": {d.name: {"kind": d.kind, **d.info} for d in devices},
        "streams": {d.name: {"file": d.name + rawtake.SUFFIX, "kind": d.kind} for d in devices},
        "status": "recording",
    }
    rawtake.write_manifest(take, manifest)
    statuses = {d.name: Status() for d in devices}
    events: list = []
    take_state: dict = {}
    threads = []
    for d in devices:
        q: queue.Queue = queue.Queue(maxsize=max(64, int(d.rate_hz * QUEUE_SECONDS)))
        writer = rawtake.StreamWriter(take / (d.name + rawtake.SUFFIX), d.name, d.kind, d.layout)
        threads.append(threading.Thread(target=_reader, args=(d, statuses[d.name], q, stop, events),
                                        name=f"read-{d.name}", daemon=True))
        threads.append(threading.Thread(target=_writer, args=(writer, statuses[d.name], q, stop, take_state),
                                        name=f"write-{d.name}", daemon=True))
    gc.freeze()  # what exists now is long-lived: keep the collector's pauses out of the device threads
    for t in threads:
        t.start()
    interrupted = False
    try:
        next_status = time.monotonic()
        while not stop.is_set():
            if duration is not None and (time.monotonic_ns() - start_ns) * 1e-9 >= duration:
                break
            if all(not t.is_alive() for t in threads[::2]):
                break
            if on_status and time.monotonic() >= next_status:
                on_status(statuses)
                next_status += status_period
            time.sleep(0.02)
    except KeyboardInterrupt:
        interrupted = True
    stop.set()
    for t in threads:
        t.join(timeout=10.0)
    gc.unfreeze()
    if on_status:
        on_status(statuses)
    end_ns = time.monotonic_ns()
    manifest.update({
        "end_host_ns": end_ns,
        "duration": (end_ns - start_ns) * 1e-9,
        "counts": {n: {"samples": s.samples, "written": s.written, "drops": s.drops, "errors": s.errors,
                       "state": s.state, **({"message": s.message} if s.message else {})}
                   for n, s in statuses.items()},
        "events": events,
        "status": take_state.get("stopped_by") or ("interrupted" if interrupted else "complete"),
    })
    for d in devices:  # what the driver learnt while running (actual camera settings, counters)
        manifest["devices"][d.name].update(d.driver.facts())
    try:
        rawtake.write_manifest(take, manifest)
    except (OSError, FormatError):
        pass  # a full disk: the streams and the first manifest are what remains
    return manifest
