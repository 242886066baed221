"""argparse ``type=`` converters shared by every command line of the package.

Each one turns a bad value into a one-line argparse error that names what was expected.
"""

from __future__ import annotations

import argparse
import math
from typing import Any, Callable


def int_in(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse type: an integer in ``[lo, hi]`` (a one-line error naming the range otherwise)."""
    return _bounded(int, f"an integer in [{lo}, {count_text(hi)}]", lambda v: lo <= v <= hi)


def float_in(lo: float, hi: float, lo_open: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite number in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``); never NaN or inf."""
    return _bounded(
        float,
        f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}]",
        lambda v: math.isfinite(v) and (lo < v if lo_open else lo <= v) and v <= hi,
    )


def _bounded(convert: Callable[[str], Any], what: str, ok: Callable[[Any], bool]) -> Callable[[str], Any]:
    """An argparse type: ``convert(text)`` if it converts and ``ok`` holds, else a one-line error saying ``what``."""

    def check(text: str) -> Any:
        try:
            v = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r:.80}") from None
        if not ok(v):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r:.80}")
        return v

    check.__name__ = what
    return check


def count_text(v: int) -> str:
    """An integer bound as the error messages write it: ``4096``, but ``10_000_000_000`` (grouped from a million on)."""
    return f"{v:_}" if abs(v) >= 10**6 else str(v)


def one_line(error: object, limit: int = 2000) -> str:
    """The message of ``error`` on one line (whitespace runs, newlines included, become one space), at most ``limit`` long."""
    text = " ".join(str(error).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line, ``PROG: error: MESSAGE (PROG --help: the options)``, exit 2.

    (argparse's own prints the whole usage block above the error; a long command's usage is 15 lines.)
    """

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {one_line(message)} ({self.prog} --help: the options)\n")
