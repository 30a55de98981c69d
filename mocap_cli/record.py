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
import shutil
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from devices.driver import Driver
from devices.errors import DeviceError, DeviceGone
from formats import rawtake
from formats.errors import FormatError

QUEUE_SECONDS = 10.0  # samples buffered between a device and its writer before drops start
WRITE_EVERY = 0.05  # s between a writer's turns, each taking all that waits (not a wake-up per sample)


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
    note: str = ""  # what else the live display shows (a sender's latency)

    @property
    def rate(self) -> float:
        if self.first_ns is None or self.last_ns is None or self.samples < 2 or self.last_ns == self.first_ns:
            return 0.0
        return (self.samples - 1) / ((self.last_ns - self.first_ns) * 1e-9)


OPEN_SECONDS = 30.0  # a device that has not opened by then counts as failed to start
STATUSES = ("complete", "interrupted", "disk-full", "failed")  # written at the end; "recording" until then


def _failure(e: Exception) -> str:
    return str(e) if isinstance(e, DeviceError) else f"{type(e).__name__}: {e}"


def _reader(dev: StreamSpec, status: Status, q: queue.Queue, stop: threading.Event, go: threading.Event,
            opened: threading.Event, events: list, tap=None):
    """Open the device (in this thread, which then reads it), wait for ``go``, read until
    ``stop``; ``tap(stream, kind, host_ns, device_time, payload)`` hears of every sample after
    it is queued for writing (it must not block; its failures are ignored)."""
    try:
        try:
            dev.driver.open()
        except Exception as e:
            status.state, status.message = "failed", _failure(e)
            return
        finally:
            opened.set()
        status.state = "ready"
        go.wait()
        if stop.is_set():
            return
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
            if tap is not None:
                try:
                    tap(dev.name, dev.kind, host_ns, device_time, payload)
                except Exception:  # a live consumer never stops the recording
                    pass
        status.state = "stopped" if stop.is_set() else "ended"
    except DeviceGone as e:
        status.state, status.message = "disconnected", str(e)
        events.append({"time_ns": time.monotonic_ns(), "device": dev.name, "event": "disconnected", "message": str(e)})
    except Exception as e:  # a failing device never stops the others
        status.state, status.message = "failed", _failure(e)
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
            waiting = [q.get()]
            while True:
                try:
                    waiting.append(q.get_nowait())
                except queue.Empty:
                    break
            for item in waiting:
                if item is None:
                    writer.close()
                    return
                writer.append(*item)
                status.written += 1
            time.sleep(WRITE_EVERY)
    except OSError as e:
        take_state["stopped_by"] = "disk-full" if e.errno == errno.ENOSPC else "failed"
        take_state["message"] = f"{writer.path}: {e.strerror or e}"
        stop.set()
        try:
            writer.close()
        except OSError:
            pass


def _start(devices: list[StreamSpec], statuses: dict, queues: dict, stop, go, events, keep_going: bool, tap=None):
    """Start a reader thread per device and wait until each has opened its device.
    Returns (threads, devices that opened); raises ``DeviceError`` naming every device
    that could not start, unless ``keep_going`` and some did."""
    opened = {d.name: threading.Event() for d in devices}
    threads = {d.name: threading.Thread(target=_reader, args=(d, statuses[d.name], queues[d.name], stop, go,
                                                                opened[d.name], events, tap),
                                        name=f"read-{d.name}", daemon=True) for d in devices}
    for t in threads.values():
        t.start()
    deadline = time.monotonic() + OPEN_SECONDS
    for d in devices:
        if not opened[d.name].wait(max(0.0, deadline - time.monotonic())):
            statuses[d.name].state, statuses[d.name].message = "failed", f"did not open within {OPEN_SECONDS:g} s"
    failed = [d for d in devices if statuses[d.name].state == "failed"]
    if failed and (not keep_going or len(failed) == len(devices)):
        stop.set()
        go.set()
        for t in threads.values():
            t.join(timeout=10.0)
        why = "; ".join(f"{d.name}: {statuses[d.name].message}" for d in failed)
        raise DeviceError(f"could not start {why} (no take was made"
                          + ("" if keep_going or len(devices) == 1 else "; --keep-going records the others") + ")")
    return threads, [d for d in devices if d not in failed]


def _unbreakable(report):
    """``report`` (what draws the take's progress), made never to stop the take: once its
    output fails (a closed pipe, a terminal gone) it is silent."""
    if report is None:
        return None
    broken = threading.Event()

    def call(*args):
        if broken.is_set():
            return
        try:
            report(*args)
        except OSError:  # BrokenPipeError, EIO: nobody reads any more; the recording goes on
            broken.set()
    return call


def record(take_dir, devices: list[StreamSpec], duration: float | None = None, stop: threading.Event | None = None,
           on_status=None, status_period: float = 0.5, keep_going: bool = False, on_started=None,
           performer: dict | None = None, tap=None) -> dict:
    """Record ``devices`` into the new directory ``take_dir`` until ``duration`` seconds
    pass, ``stop`` is set or Ctrl-C; returns the final manifest.

    Every device is opened first: one that cannot start raises ``DeviceError``
    before the directory is made, or with ``keep_going`` is left out (and named
    in the manifest's events) while the others record. ``on_started`` is called with
    the names of the streams being recorded once the take directory exists.
    ``performer``: facts about the performer kept in the manifest (``height_m``).
    ``tap(stream, kind, host_ns, device_time, payload)``: every sample, as it is recorded
    (``mocap live`` solves from it; it must not block).
    """
    take = Path(take_dir)
    if take.exists():
        raise DeviceError(f"{take}: exists; a take is never overwritten, choose a new name")
    if not take.parent.is_dir():
        raise DeviceError(f"{take}: the folder {take.parent} does not exist")
    stop = stop or threading.Event()
    go = threading.Event()
    statuses = {d.name: Status() for d in devices}
    queues = {d.name: queue.Queue(maxsize=max(64, int(d.rate_hz * QUEUE_SECONDS))) for d in devices}
    events: list = []
    readers, devices = _start(devices, statuses, queues, stop, go, events, keep_going, tap)
    for name, st in statuses.items():
        if name not in {d.name for d in devices}:
            events.append({"time_ns": time.monotonic_ns(), "device": name, "event": "failed to start",
                           "message": st.message})
    try:
        take.mkdir(parents=False, exist_ok=False)
    except OSError:
        stop.set()
        go.set()
        raise
    start_ns = time.monotonic_ns()
    manifest = {
        "format": "mocap-take", "version": rawtake.VERSION, "clock": "time.monotonic_ns",
        "created": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        "start_host_ns": start_ns, "settings": {"duration": duration},
        "devices": {d.name: {"kind": d.kind, **d.info} for d in devices},
        **({"failed_devices": {e["device"]: e["message"] for e in events}} if events else {}),
        "streams": {d.name: {"file": d.name + rawtake.SUFFIX, "kind": d.kind} for d in devices},
        "status": "recording",
        **({"performer": performer} if performer else {}),
    }
    take_state: dict = {}
    try:
        rawtake.write_manifest(take, manifest)
        writers = [threading.Thread(target=_writer, args=(rawtake.StreamWriter(take / (d.name + rawtake.SUFFIX), d.name,
                                                                                d.kind, d.layout),
                                                          statuses[d.name], queues[d.name], stop, take_state),
                                    name=f"write-{d.name}", daemon=True) for d in devices]
    except (OSError, FormatError) as e:  # nothing recorded yet: leave no half-made take behind
        stop.set()
        go.set()
        shutil.rmtree(take, ignore_errors=True)
        full = getattr(e, "errno", None) == errno.ENOSPC or "disk is full" in str(e)
        raise FormatError(take, "the disk is full; no take was made" if full else
                          f"{getattr(e, 'strerror', None) or e}; no take was made") from None
    threads = [readers[d.name] for d in devices]
    on_started, on_status = _unbreakable(on_started), _unbreakable(on_status)
    if on_started:
        on_started([d.name for d in devices])
    gc.freeze()  # what exists now is long-lived: keep the collector's pauses out of the device threads
    for t in writers:
        t.start()
    go.set()
    interrupted = False
    try:
        next_status = time.monotonic()
        while not stop.is_set():
            if duration is not None and (time.monotonic_ns() - start_ns) * 1e-9 >= duration:
                break
            if all(not t.is_alive() for t in threads):
                break
            if on_status and time.monotonic() >= next_status:
                on_status(statuses)
                next_status += status_period
            time.sleep(0.02)
    except KeyboardInterrupt:
        interrupted = True
    stop.set()
    for t in [*readers.values(), *writers]:
        t.join(timeout=10.0)
    gc.unfreeze()
    if on_status:
        on_status(statuses)
    end_ns = time.monotonic_ns()
    every_failed = all(statuses[d.name].state in ("failed", "disconnected") for d in devices)
    status = take_state.get("stopped_by") or ("interrupted" if interrupted else "failed" if every_failed
                                              else "complete")
    manifest.update({
        "end_host_ns": end_ns,
        "duration": (end_ns - start_ns) * 1e-9,
        "counts": {d.name: {"samples": s.samples, "written": s.written, "drops": s.drops, "errors": s.errors,
                            "state": s.state, **({"message": s.message} if s.message else {})}
                   for d in devices for s in [statuses[d.name]]},
        "events": events,
        "status": status,
        **({"message": take_state["message"]} if "message" in take_state else {}),
    })
    for d in devices:  # what the driver learnt while running (actual camera settings, counters)
        manifest["devices"][d.name].update(d.driver.facts())
    try:
        rawtake.write_manifest(take, manifest)
    except (OSError, FormatError):
        pass  # a full disk: the streams and the first manifest are what remains
    return manifest
