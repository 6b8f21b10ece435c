"""argparse types for the numbers the command-line tools take.

``float('nan')``, ``float('inf')`` and negative numbers all pass ``type=float``, and
each would make a tool wait for ever, never flush, or divide by zero. With these types
argparse refuses them itself: its usage and one ``error:`` line, exit status 2.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number, got {text!r}') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'expected a finite number, got {text!r}')
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = _number(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f'must be a positive number, got {text!r}')
    return value


def non_negative_float(text: str) -> float:
    """A finite number >= 0."""
    value = _number(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f'must be a number >= 0, got {text!r}')
    return value


def float_in(low: float, high: float, unit: str = '') -> Callable[[str], float]:
    """A type for a finite number in (``low``, ``high``]."""
    suffix = f' {unit}' if unit else ''

    def parse(text: str) -> float:
        value = _number(text)
        if not low < value <= high:
            raise argparse.ArgumentTypeError(
                f'must be in ({low:g}, {high:g}]{suffix}, got {text!r}'
            )
        return value

    return parse


def positive_int(text: str) -> int:
    """An integer > 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected an integer, got {text!r}') from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f'must be a positive integer, got {text!r}')
    return value
