"""The live status of a recording: one line per device, redrawn in place on a terminal."""

from __future__ import annotations

import sys


class LiveStatus:
    """Called with ``{name: record.Status}``; draws on a terminal, silent otherwise."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.lines = 0

    def __call__(self, statuses):
        if not self.tty:
            return
        if self.lines:
            self.stream.write(f"\x1b[{self.lines}F")
        for name, s in statuses.items():
            self.stream.write(f"\x1b[2K{name:14s} {s.state:12s} {s.rate:7.2f} Hz {s.samples:8d} samples "
                              f"{s.drops:5d} drops {s.errors:5d} errors{'  ' + s.note if s.note else ''}\n")
        self.lines = len(statuses)
        self.stream.flush()
