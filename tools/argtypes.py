"""Value types for the command line: each checks one option's value where it is parsed.

argparse calls a type with the text the user wrote; a type that raises
``argparse.ArgumentTypeError`` gives the one-line ``pshal CMD: error: argument --opt: …``
that names the option and the value, with exit status 2. Each type also says which values it
refuses (``bad_examples``), so one test can try every numeric option of every command.

    >>> positive_float("0.5")
    0.5
    >>> positive_float("0")
    Traceback (most recent call last):
    argparse.ArgumentTypeError: must be a number > 0, got '0'
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Number:
    """A finite int or float within [low, high] (either end open, or absent)."""

    kind: type
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    what: str = ""

    def __call__(self, text: str) -> float | int:
        try:
            value = self.kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {self.describe()}, got {text!r}") from None
        if isinstance(value, float) and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be {self.describe()}, got {text!r}")
        too_low = self.low is not None and (value <= self.low if self.low_open
                                            else value < self.low)
        too_high = self.high is not None and value > self.high
        if too_low or too_high:
            raise argparse.ArgumentTypeError(f"must be {self.describe()}, got {text!r}")
        return value

    def _fmt(self, bound: float) -> str:
        return str(int(bound)) if self.kind is int else f"{bound:g}"

    def describe(self) -> str:
        noun = self.what or ("an integer" if self.kind is int else "a number")
        if self.low is not None and self.high is not None:
            return f"{noun} from {self._fmt(self.low)} to {self._fmt(self.high)}"
        if self.low is not None:
            return f"{noun} {'>' if self.low_open else '≥'} {self._fmt(self.low)}"
        return noun

    @property
    def __name__(self) -> str:  # argparse names a type in its messages
        return self.describe()

    def bad_examples(self) -> list[str]:
        """Values this type refuses, for tests: below, above, not a number, not finite."""
        bad = ["x"]
        if self.kind is float:
            bad += ["nan", "inf"]
        else:
            bad.append("1.5")
        if self.low is not None:
            bad.append(self._fmt(self.low) if self.low_open else self._fmt(self.low - 1))
        if self.high is not None:
            bad.append(self._fmt(self.high + 1))
        return bad


positive_float = Number(float, low=0.0, low_open=True)
nonnegative_float = Number(float, low=0.0)
positive_int = Number(int, low=1)
nonnegative_int = Number(int, low=0)
#: Seeds of numpy's generators: an integer from 0 to 2**63 - 1 (numpy's SeedSequence takes any
#: non-negative integer; the bound keeps a seed an int64 in logs and results).
seed = Number(int, low=0, high=2**63 - 1, what="a seed (an integer)")
#: A TCP port to listen on or connect to (0: the system picks one, where a command allows it).
tcp_port = Number(int, low=0, high=65535, what="a TCP port")


def bad_examples(kind: Callable[[str], object]) -> list[str]:
    """The values a type refuses ([] for types that refuse nothing in particular)."""
    return kind.bad_examples() if isinstance(kind, Number) else []
