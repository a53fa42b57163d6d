"""The command line's argparse value types: numbers read by the rig's one scalar parser.

``assignments.parse_scalar`` reads YAML 1.2 scalars, so 1e9 and .5 are numbers; inf and nan are
refused by the checks here. Every verb module takes its numeric options from this module.
"""

from __future__ import annotations

import argparse
import math
from typing import Any, Callable


def _number(text: str) -> float:
    from suspension_rig.assignments import parse_scalar

    value = parse_scalar(text)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}")
    return float(value)


def positive(text: str) -> float:
    """A finite number > 0."""
    value = _number(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def non_negative(text: str) -> float:
    """A finite number >= 0."""
    value = _number(text)
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


def count(minimum: int, maximum: int | None = None) -> Callable[[str], int]:
    """An integer in minimum..maximum."""

    def parse(text: str) -> int:
        from suspension_rig.assignments import parse_scalar

        value: Any = parse_scalar(text)
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}")
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"must be <= {maximum}, got {value}")
        return value

    return parse
