"""Running mocap as a user does: on a pseudo-terminal (so progress bars and live lines are
drawn), with Ctrl-C typed at it (the terminal sends SIGINT to its foreground process
group, workers included)."""

from __future__ import annotations

import os
import pty
import select
import signal
import sys
import time


def interruptible() -> None:
    """Ctrl-C reaches the process again: a suite started in the background by a shell
    without job control inherits SIGINT ignored, and Python keeps an ignored SIGINT
    ignored (no KeyboardInterrupt ever)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def run_on_terminal(args, interrupt=None, timeout: float = 120.0, cwd=None, columns: int = 120):
    """Run ``mocap ARGS`` on a new pseudo-terminal; returns (exit code, what it drew).

    ``interrupt(output_so_far) -> bool``: when it first returns True, Ctrl-C is typed
    (``\\x03`` written to the terminal, as a keyboard does). The exit code is the
    process's, or 128 + N when signal N ended it."""
    pid, fd = pty.fork()
    if pid == 0:  # the child: mocap on the terminal's slave side
        interruptible()
        if cwd:
            os.chdir(cwd)
        os.environ.update(COLUMNS=str(columns), LINES="40", TERM="xterm")
        os.execv(sys.executable, [sys.executable, "-m", "mocap_cli.cli", *map(str, args)])
    out, sent, deadline = b"", False, time.monotonic() + timeout
    try:
        while True:
            if time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                raise TimeoutError(f"mocap {' '.join(map(str, args))} ran past {timeout} s:\n{out.decode(errors='replace')}")
            ready, _, _ = select.select([fd], [], [], 0.05)
            if ready:
                try:
                    chunk = os.read(fd, 65536)
                except OSError:  # the child closed the terminal
                    break
                if not chunk:
                    break
                out += chunk
            if interrupt is not None and not sent and interrupt(out.decode(errors="replace")):
                os.write(fd, b"\x03")
                sent = True
    finally:
        _, status = os.waitpid(pid, 0)
        os.close(fd)
    code = os.waitstatus_to_exitcode(status)
    return (128 - code if code < 0 else code), out.decode(errors="replace")
