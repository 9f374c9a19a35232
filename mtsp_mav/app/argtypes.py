"""argparse value types shared by the CLI's commands: a bad value is a one-line error naming the flag."""
from __future__ import annotations

import argparse
import math
from typing import Callable


def int_range(lo: int, hi: int | None) -> Callable[[str], int]:
    """An integer from lo to hi inclusive (hi None: no upper bound)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if hi is None and value < lo:
            raise argparse.ArgumentTypeError(f"must be {lo} or more, got {text!r}")
        if hi is not None and not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must be between {lo} and {hi}, got {text!r}")
        return value
    return parse


def positive_float(below: float = math.inf, what: str = "a positive number") -> Callable[[str], float]:
    """A finite number above 0 (and below `below`)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (0 < value < below) or not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return value
    return parse
