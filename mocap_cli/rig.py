"""The capture rig: which devices a command line names, real or simulated, ready to record.

Glove ports: ``usb`` (the glove of that hand, from its product id),
``usbN`` (the N-th 5DT glove found), ``usb:BUS:ADDRESS``, or
``serial:PATH[:PROTOCOL]`` with PROTOCOL ultra (default), dg5, dg5-wireless
or dg16.
"""

from __future__ import annotations

from devices import glove5dt, glove5dt_serial, kinect2
from devices.errors import DeviceError
from devices.webcam import Webcam, list_cameras
from mocap_cli.record import StreamSpec


def glove_device(hand: str, glove, simulated: bool) -> StreamSpec:
    info = {"model": glove.info.model, "hand": glove.info.hand, "link": glove.info.link,
            "product_id": glove.info.product_id, "sdk_type": glove.info.sdk_type, "port": glove.port,
            "simulated": simulated}
    if glove.info.hand != hand:
        info["drives_hand"] = hand  # a left glove can drive a right hand
    layout = {"report": glove5dt.REPORT_SIZE, "model": glove.info.model, "channels": list(glove.info.channels),
              "device_time": "reports read before this one (the glove has no clock)"}
    return StreamSpec(f"glove-{hand}", "glove5dt", glove, layout, info, glove5dt.RATE_HZ)


def pick_usb_glove(hand: str, port: str, gloves: list) -> object:
    """The glove a ``usb``, ``usbN`` or ``usb:BUS:ADDRESS`` port names."""
    if not gloves:
        raise DeviceError("no 5DT glove on USB: is it plugged in (and the wireless kit switched on)? "
                          "'mocap devices' lists what is connected")
    if port == "usb":
        match = [g for g in gloves if g.info.hand == hand]
        if not match:
            have = ", ".join(f"{g.info.hand} ({g.port})" for g in gloves)
            raise DeviceError(f"no {hand} 5DT glove on USB; found {have}: name one with --glove {hand}=usbN")
        return match[0]
    if port.startswith("usb:"):
        match = [g for g in gloves if g.port == port]
        if not match:
            raise DeviceError(f"no 5DT glove at {port}; found {', '.join(g.port for g in gloves)}")
        return match[0]
    try:
        return gloves[int(port[3:])]
    except (ValueError, IndexError):
        raise DeviceError(f"--glove {hand}={port}: expected usb, usbN (N < {len(gloves)}), usb:BUS:ADDRESS or "
                          "serial:PATH[:PROTOCOL]") from None


def default_kinect_mode(simulate: bool) -> str:
    """``body`` where the SDK's body tracking runs (Windows, and the simulated rig), else ``rgbd``."""
    return "body" if simulate or kinect2.available() is None else "rgbd"


def kinect_device(mode: str, simulate: bool, seed: int = 0) -> StreamSpec:
    """The Kinect's stream: SDK body frames (``body``) or colour + depth frames with the
    camera parameters (``rgbd``, libfreenect2), real or simulated."""
    from devices import freenect2

    if mode == "rgbd":
        module, info = None, {"runtime": "libfreenect2"}
        if simulate:
            from devices.sim import freenect2 as sim_freenect2
            from mocap_cli import simulate as sim

            module = sim_freenect2.module(sim.rgbd_twin(seed))
            info = {"simulated": True, "scene": "the shipped portrait as a card under a known motion "
                                                "(devices/sim/freenect2.py)"}
        return StreamSpec("kinect-rgbd", "kinect2-raw", freenect2.Freenect2Kinect(module=module),
                          dict(freenect2.LAYOUT), info, kinect2.RATE_HZ)
    if mode != "body":
        raise DeviceError(f"--kinect-mode {mode}: expected body or rgbd")
    if simulate:
        from devices.sim.kinect_com import simulated_reader
        from mocap_cli import simulate as sim

        driver = simulated_reader(sim.kinect_twin(seed=seed))
        info = {"simulated": True, "reference": sim.REFERENCE, "noise": "see devices/sim/kinect.py"}
    else:
        kinect2.require()
        from devices.kinect2_com import KinectBodyReader

        driver = KinectBodyReader()
        info = {"runtime": "Kinect for Windows SDK 2.0"}
    return StreamSpec("kinect-body", "kinect2", driver, dict(kinect2.LAYOUT), info, kinect2.RATE_HZ)


def build(gloves: list[tuple[str, str]], kinect: bool, webcam: str | None, simulate: bool,
          webcam_size=(640, 480), workdir=None, seed: int = 0, kinect_mode: str | None = None,
          note=None) -> list[StreamSpec]:
    """Devices for ``record``; with ``simulate`` every device is its simulated twin.
    ``kinect_mode``: ``body`` or ``rgbd`` (default: ``default_kinect_mode``); ``note(text)``
    hears of slow preparations (the simulated webcam's video)."""
    devices: list[StreamSpec] = []
    usb_gloves = None
    backend = None
    if simulate:
        from mocap_cli import simulate as sim

        backend = sim.glove_backend([h for h, _ in gloves] or ["right", "left"])
    for hand, port in gloves:
        if hand not in ("left", "right"):
            raise DeviceError(f"--glove {hand}={port}: the hand must be left or right")
        if port.startswith("serial:"):
            parts = port.split(":")
            protocol = parts[2] if len(parts) > 2 else "ultra"
            if protocol not in glove5dt_serial.PARSERS:
                raise DeviceError(f"--glove {hand}={port}: unknown protocol {protocol!r}; choose from "
                                  f"{', '.join(glove5dt_serial.PARSERS)}")
            if any(d.info.get("port") == parts[1] for d in devices):
                raise DeviceError(f"--glove {hand}={port}: {parts[1]} is already another glove's port")
            info = {"port": parts[1], "protocol": protocol, "hand": hand}
            transport = parts[1]
            if simulate:  # the real serial driver reads the twin's packets from a loopback port
                from devices.sim.glove_serial import SerialGloveTwin

                transport = SerialGloveTwin(protocol, hand).port
                info.update(simulated=True, port=f"simulated {parts[1]}")
            driver = glove5dt_serial.SerialGlove(transport, protocol, hand)
            devices.append(StreamSpec(f"glove-{hand}", "glove5dt-serial", driver,
                                  {"protocol": protocol, "device_time": "packets read before this one"}, info, 100.0))
            continue
        if usb_gloves is None:
            usb_gloves = glove5dt.find(backend)
        glove = pick_usb_glove(hand, port, usb_gloves)
        taken = next((d for d in devices if d.info.get("port") == glove.port), None)
        if taken is not None:
            raise DeviceError(f"--glove {hand}={port} names the glove at {glove.port}, which {taken.name} already "
                              "records: give each hand its own glove")
        devices.append(glove_device(hand, glove, simulate))
    if kinect:
        devices.append(kinect_device(kinect_mode or default_kinect_mode(simulate), simulate, seed))
    if webcam is not None:
        if simulate:
            from mocap_cli import simulate as sim

            path, _ = sim.face_video(workdir, size=webcam_size, cached=True, note=note)
            driver = Webcam(str(path), *webcam_size, loop=True)
            info = {"simulated": True, "source": "shipped face image under a known head motion"}
        else:
            driver = Webcam(webcam, *webcam_size)
            info = {"source": str(webcam)}
        layout = {"encoding": "jpeg", "device_time": "CAP_PROP_POS_MSEC/1000"}
        if driver.is_file and not simulate:  # a video's frame times are its own: the recorder's lag is no drift
            layout = {"encoding": "jpeg", "device_time": "frame index / the file's rate", "clock": "file"}
        devices.append(StreamSpec("webcam", "webcam", driver, layout,
                                  {**info, "requested": {"width": webcam_size[0], "height": webcam_size[1]}}, 30.0))
    if not devices:
        raise DeviceError("no device to record: name some (--glove, --kinect, --webcam) or use --simulate")
    return devices


def list_devices(simulate: bool) -> list[dict]:
    """What is connected: kind, model, hand, ids and the port to pass to ``record``."""
    rows = []
    backend = None
    if simulate:
        from mocap_cli import simulate as sim

        backend = sim.glove_backend()
    try:
        gloves = glove5dt.find(backend)
    except DeviceError as e:
        rows.append({"kind": "glove5dt", "problem": str(e)})
        gloves = []
    if not gloves and not any(r["kind"] == "glove5dt" for r in rows):
        rows.append({"kind": "5DT glove (USB)", "problem": "none connected (vendor id 5d70)"})
    for i, g in enumerate(gloves):
        rows.append({"kind": "5DT glove (USB)", "model": f"Data Glove {g.info.model[:-1]} Ultra", "hand": g.info.hand,
                     "link": g.info.link, "ids": f"{glove5dt.VENDOR_ID:04x}:{g.info.product_id:04x}",
                     "port": f"--glove {g.info.hand}=usb{i}", "where": g.port})
    reason = None if simulate else kinect2.available()
    rows.append({"kind": "Kinect v2", "model": "simulated" if simulate else "-",
                 "port": "--kinect" if reason is None else "--kinect --kinect-mode rgbd (colour + depth, libfreenect2)",
                 **({"problem": reason} if reason else {})})
    cams = [{"index": 0, "width": 640, "height": 480}] if simulate else list_cameras()
    for c in cams:
        rows.append({"kind": "webcam", "model": f"{c['width']}x{c['height']}", "port": f"--webcam {c['index']}"})
    rows.append({"kind": "5DT glove (serial)", "port": "--glove HAND=serial:/dev/ttyUSB0[:ultra|dg5|dg16]",
                 "problem": "serial gloves cannot be detected; name the port"})
    return rows


def vmc_stream(host: str, port: int) -> StreamSpec:
    """The stream of a VMC performer heard on ``host``:``port`` (``devices.vmc_in``)."""
    from devices.vmc_in import VmcIn

    return StreamSpec("vmc", "vmc", VmcIn(host, port),
                      {"payload": "one OSC 1.0 datagram of a VMC performer",
                       "device_time": "the /VMC/Ext/T seconds it carries, when it does"},
                      {"listen": f"{host}:{port}"}, 120.0)
