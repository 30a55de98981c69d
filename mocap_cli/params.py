"""Parameters of processing steps: default, valid range and help, defined once.

A step (``mocap_cli.steps``) checks its parameters with these before any work;
the CLI builds its options from the same definitions, so a range or a
default is never re-typed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mocap_cli.errors import ParamError


@dataclass(frozen=True)
class Param:
    """One numeric (or choice) parameter.

    ``low``/``high`` bound the value (``*_open`` excludes the bound); ``integer``
    asks for a whole number, ``odd`` for an odd one; ``choices`` for a word;
    ``words`` are extra words a numeric parameter accepts (``auto``).
    """

    name: str
    default: float | int | str
    help: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    integer: bool = False
    odd: bool = False
    choices: tuple[str, ...] = ()
    words: tuple[str, ...] = ()

    @property
    def option(self) -> str:
        return "--" + self.name.replace("_", "-")

    def range_text(self) -> str:
        if self.choices:
            return "one of " + ", ".join(self.choices)
        parts = []
        if self.low is not None:
            parts.append(f"{'>' if self.low_open else '>='} {self.low:g}")
        if self.high is not None:
            parts.append(f"{'<' if self.high_open else '<='} {self.high:g}")
        kind = "an odd whole number" if self.odd else "a whole number" if self.integer else "a number"
        text = f"{kind} {' and '.join(parts)}".strip()
        return text + "".join(f" or '{w}'" for w in self.words)

    def check(self, value):
        """``value`` converted and checked; raises ``ParamError`` naming the parameter."""
        if self.choices:
            if value not in self.choices:
                raise ParamError(self.name, f"expected {self.range_text()}, found {value!r}")
            return value
        if isinstance(value, str):
            if value in self.words:
                return value
            try:
                value = float(value)
            except ValueError:
                raise ParamError(self.name, f"expected {self.range_text()}, found {value!r}") from None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ParamError(self.name, f"expected {self.range_text()}, found {value!r}")
        if self.integer:
            if value != int(value):
                raise ParamError(self.name, f"expected {self.range_text()}, found {value:g}")
            value = int(value)
        low_bad = self.low is not None and (value < self.low or (self.low_open and value == self.low))
        high_bad = self.high is not None and (value > self.high or (self.high_open and value == self.high))
        if low_bad or high_bad or (self.odd and value % 2 == 0):
            raise ParamError(self.name, f"expected {self.range_text()}, found {value:g}")
        return value


def check_all(params: tuple[Param, ...], given: dict, context: str) -> dict:
    """Every parameter of ``params``: the given value checked, or its default.
    A name not among ``params`` is refused, naming ``context``."""
    known = {p.name: p for p in params}
    stray = sorted(set(given) - set(known))
    if stray:
        raise ParamError(stray[0], f"does not apply to {context}")
    return {name: p.check(given[name]) if given.get(name) is not None else p.default for name, p in known.items()}
