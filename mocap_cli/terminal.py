"""Text from files on the terminal: control characters shown escaped.

Joint names, take names and the text a reader quotes come from files someone else
made; an escape sequence in them must not reach the terminal (it can retitle the
window, hide text or move the cursor), nor may bidirectional overrides reorder a
line. Such characters are shown as Python escapes (``\\x1b``, ``\\u202e``).
"""

from __future__ import annotations

import re

_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u200e\u200f\u202a-\u202e\u2066-\u2069]")


def printable(text: str) -> str:
    """``text`` with every control character but newline and tab escaped."""
    return _CONTROL.sub(lambda m: m.group(0).encode("unicode_escape").decode("ascii"), str(text))
