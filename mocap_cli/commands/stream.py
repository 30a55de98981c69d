"""``mocap stream``: a file replayed as VMC in real time (Unity, Unreal, Blender, VTuber apps)."""

from __future__ import annotations

import socket
import sys
import time

import click

from mocap_cli.commands.common import UserError, input_options, parsed_by, read, source_argument
from mocap_cli.terminal import printable

STATUS_S = 0.5  # the status line's refresh


def _address(value):
    from mocap_cli.vmc import parse_address

    return parse_address(value)


vmc_address = parsed_by(_address)


def send_frames(frames, times, host: str, port: int, speed: float = 1.0, loop: bool = False,
                duration: float | None = None, status=None) -> dict:
    """Send each (time, packet) of ``frames()`` (an iterator made anew for each lap, each
    packet built as it is sent) at its time / ``speed`` after the first, on one clock
    (``time.perf_counter``: sleep to a millisecond before, then wait the rest); ``times``:
    the frames' times (s), ``loop`` starts over one frame after the last. Returns what was
    sent: bundles, seconds, the rate, how many left more than a frame late and the worst
    lateness (s)."""
    if not len(times):
        raise UserError("nothing to stream: the take has no frames")
    span = float(times[-1] - times[0])
    step = span / (len(times) - 1) if len(times) > 1 else 1 / 30
    sent = late = 0
    worst = 0.0
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    start = time.perf_counter()
    shown = start
    lap = 0
    try:
        while True:
            for t, packet in frames():
                due = start + (lap * (span + step) + t) / speed
                if duration is not None and due - start > duration:
                    return _summary(sent, time.perf_counter() - start, late, worst)
                wait = due - time.perf_counter()
                if wait > 0.002:
                    time.sleep(wait - 0.001)
                while time.perf_counter() < due:
                    pass
                sock.sendto(packet, (host, port))
                behind = time.perf_counter() - due
                worst = max(worst, behind)
                late += behind > step / speed
                sent += 1
                now = time.perf_counter()
                if status and now - shown >= STATUS_S:
                    status(_summary(sent, now - start, late, worst))
                    shown = now
            if not loop:
                return _summary(sent, time.perf_counter() - start, late, worst)
            lap += 1
    finally:
        sock.close()


def _summary(sent: int, seconds: float, late: int, worst: float) -> dict:
    return {"bundles": sent, "seconds": seconds, "rate": (sent - 1) / seconds if seconds > 0 and sent > 1 else 0.0,
            "late": late, "worst_late_s": worst}


def status_line(s: dict) -> str:
    return (f"{s['bundles']} bundles in {s['seconds']:.1f} s, {s['rate']:.1f}/s, {s['late']} more than a frame "
            f"late (worst {1000 * s['worst_late_s']:.1f} ms)")


@click.command(short_help="Replay a file as VMC (OSC over UDP) in real time.")
@source_argument
@click.option("--vmc", "address", required=True, metavar="HOST:PORT", callback=vmc_address,
              help="Where the VMC receiver listens (EVMC4U, VMC4UE, VMC4B, VSeeFace, Warudo: port 39539 by default).")
@click.option("--loop", is_flag=True, help="Start over after the last frame, until Ctrl-C or --duration.")
@click.option("--speed", type=click.FloatRange(min=0.01, max=100.0), default=1.0, show_default=True,
              help="Playback speed (2: twice as fast).")
@click.option("--duration", type=click.FloatRange(min=0, min_open=True), help="Stop after this many seconds.")
@input_options
def command(source, address, loop, speed, duration, reading):
    """Send SOURCE (any file mocap reads, any humanoid rig: retargeted onto Unity's
    HumanBodyBones) to a VMC receiver, one OSC bundle per frame at the file's own
    times: /VMC/Ext/OK, /VMC/Ext/T, /VMC/Ext/Root/Pos and a /VMC/Ext/Bone/Pos per bone
    (local positions and rotations in Unity's left-handed space, the T-pose of
    normalised VRM bones). A status line shows the send rate and late frames.

    \b
    Examples:
      mocap stream walk.bvh --vmc 127.0.0.1:39539
      mocap stream take.anim --vmc 192.168.1.20:39539 --loop
      mocap stream dance.fbx --vmc :39540 --speed 0.5 --duration 30
    """
    from formats import skeletons
    from mocap_cli import vmc
    from mocap_cli.steps import Retarget

    motion = read(source, **reading)
    unity = skeletons.game_rig("unity")
    if motion.skeleton.names != unity.names:
        motion = Retarget(unity)(motion)
    host, port = address
    tty = sys.stderr.isatty()

    def show(s):
        sys.stderr.write("\r\x1b[2K" + status_line(s))
        sys.stderr.flush()

    click.echo(printable(f"streaming {source} ({motion.frames} frames, {motion.fps:g} fps) to {host}:{port}"
                         + ("; Ctrl-C ends" if loop else "")), err=True)
    try:
        done = send_frames(lambda: vmc.frames(motion), motion.times, host, port, speed, loop, duration,
                           show if tty else None)
    except KeyboardInterrupt:
        if tty:
            sys.stderr.write("\n")
        click.echo("stopped (Ctrl-C)", err=True)
        return
    except OSError as e:
        raise UserError(f"{host}:{port}: cannot send ({e.strerror or e})") from None
    if tty:
        sys.stderr.write("\r\x1b[2K")
    click.echo(f"sent {status_line(done)}", err=True)
