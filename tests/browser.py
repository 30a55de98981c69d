"""A real headless Chromium driven over the DevTools protocol on a pipe (no port, no
third-party client): load a page, press keys as a keyboard does, read the page back."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import time

import pytest

FLAGS = ["--headless", "--no-sandbox", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--disable-quic", "--disable-gpu"]
KEYS = {" ": ("Space", 32), "ArrowLeft": ("ArrowLeft", 37), "ArrowRight": ("ArrowRight", 39),
        "f": ("KeyF", 70), "s": ("KeyS", 83), "r": ("KeyR", 82)}


def executable() -> str:
    """Debian's chromium; its absence fails the browser tests unless MOCAP_SKIP_BROWSER=1
    says to skip them knowingly (``make test`` installs it where it can)."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        if os.environ.get("MOCAP_SKIP_BROWSER") == "1":
            pytest.skip("MOCAP_SKIP_BROWSER=1: the browser tests are skipped")
        pytest.fail("Debian's chromium is needed by the browser tests (apt-get install chromium; make test "
                    "installs it), or set MOCAP_SKIP_BROWSER=1 to skip them")
    return exe


def run(*args, timeout: float = 120.0):
    """Chromium with ``args`` (``--dump-dom``, ``--screenshot``) and the quiet flags."""
    return subprocess.run([executable(), *FLAGS, *args], capture_output=True, text=True, timeout=timeout)


class Page:
    """One page in a headless Chromium spoken to over ``--remote-debugging-pipe``."""

    def __init__(self, url: str, profile, size=(800, 600)):
        to_browser, self._send = os.pipe()  # the browser reads commands on fd 3 ...
        self._recv, from_browser = os.pipe()  # ... and writes answers on fd 4

        def fds():  # in the child: the two ends moved to 3 and 4 (by way of high numbers, never clobbering)
            a, b = os.dup(to_browser) + 100, os.dup(from_browser) + 100
            os.dup2(to_browser, a)
            os.dup2(from_browser, b)
            os.dup2(a, 3)
            os.dup2(b, 4)
            for fd in (self._send, self._recv):
                os.close(fd)

        # close_fds would close 3 and 4 after the hook has put the pipes there
        self.proc = subprocess.Popen([executable(), *FLAGS, "--remote-debugging-pipe", f"--user-data-dir={profile}",
                                      f"--window-size={size[0]},{size[1]}", "about:blank"],
                                     close_fds=False, preexec_fn=fds,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_browser)
        os.close(from_browser)
        self._id, self._buffer = 0, b""
        target = self.call("Target.createTarget", url=url)["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]

    def call(self, method: str, session: str | None = None, **params) -> dict:
        self._id += 1
        message = {"id": self._id, "method": method, "params": params, **({"sessionId": session} if session else {})}
        os.write(self._send, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            while b"\0" in self._buffer:
                raw, self._buffer = self._buffer.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self._id:
                    if "error" in reply:
                        raise RuntimeError(f"{method}: {reply['error']}")
                    return reply.get("result", {})
            self._buffer += os.read(self._recv, 1 << 16)
        raise TimeoutError(f"{method}: no answer from the browser")

    def eval(self, expression: str):
        """The value of a JavaScript expression in the page."""
        r = self.call("Runtime.evaluate", self.session, expression=expression, returnByValue=True)
        return r["result"].get("value")

    def wait(self, expression: str, timeout: float = 30.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = self.eval(expression)
            if value:
                return value
            time.sleep(0.1)
        raise TimeoutError(f"the page never made {expression!r} true")

    def press(self, key: str) -> None:
        """A key pressed and released, as a keyboard sends it."""
        code, vk = KEYS[key]
        for kind in ("keyDown", "keyUp"):
            self.call("Input.dispatchKeyEvent", self.session, type=kind, key=key, code=code,
                      windowsVirtualKeyCode=vk, nativeVirtualKeyCode=vk, text=key if kind == "keyDown" and
                      len(key) == 1 else "")

    def close(self) -> None:
        try:
            self.call("Browser.close")
        except (OSError, RuntimeError, TimeoutError):
            pass
        self.proc.kill()
        self.proc.wait()
        os.close(self._send)
        os.close(self._recv)
