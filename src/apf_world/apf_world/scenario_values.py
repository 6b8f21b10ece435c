"""The checks of one value of a scenario file: a number within its limits, a point, a
plain string, a mapping of known keys; each refusal is one :class:`ScenarioError` line
that names the key (docs/scenarios.md)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from apf_common.safe_yaml import excerpt
from apf_common.untrusted import control_character


class ScenarioError(ValueError):
    """A scenario is invalid; the message names the key (for example ``obstacles[1].circle``)."""


def finite_float(value: int | float, key: str) -> float:
    """``value`` as a float, or ScenarioError naming ``key`` for an integer beyond the float
    range (YAML reads any run of digits as one)."""
    try:
        return float(value)
    except OverflowError:
        raise ScenarioError(f'{key}: must be finite, got {excerpt(value)}') from None


def _number(
    value: Any,
    key: str,
    *,
    positive: bool = False,
    non_negative: bool = False,
    low: float | None = None,
    high: float | None = None,
    unit: str = '',
) -> float:
    """A finite number of ``key``; ``low`` and ``high`` (inclusive): the Limits of
    docs/scenarios.md."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f'{key}: expected a number, got {excerpt(value)}')
    value = finite_float(value, key)
    if not math.isfinite(value):
        raise ScenarioError(f'{key}: must be finite, got {value}')
    if positive and value <= 0.0:
        raise ScenarioError(f'{key}: must be positive, got {value}')
    if non_negative and value < 0.0:
        raise ScenarioError(f'{key}: must not be negative, got {value}')
    unit = f' {unit}' if unit else ''
    if low is not None and value < low:
        raise ScenarioError(f'{key}: {value:g}{unit} is below the limit {low:g}{unit}')
    if high is not None and value > high:
        raise ScenarioError(f'{key}: {value:g}{unit} is above the limit {high:g}{unit}')
    return value


def _vector(value: Any, key: str, **limits: Any) -> np.ndarray:
    """[x, y] of ``key``, each checked by :func:`_number` with ``limits``."""
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ScenarioError(f'{key}: expected [x, y], got {excerpt(value)}')
    return np.array([_number(v, f'{key}[{i}]', **limits) for i, v in enumerate(value)])


def _plain_string(value: Any, key: str, what: str = 'a non-empty string') -> str:
    """A non-empty string without control characters (``apf_common.untrusted.CONTROL``:
    NUL, ESC, bidi overrides, ...), or refused."""
    if not isinstance(value, str) or not value:
        raise ScenarioError(f'{key}: expected {what}, got {excerpt(value)}')
    bad = control_character(value)
    if bad:
        raise ScenarioError(f'{key}: has a control character ({bad}): refused')
    return value


def _mapping(value: Any, key: str, allowed: set[str]) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(f'{key or "scenario"}: expected a mapping, got {excerpt(value)}')
    unknown = sorted(set(map(str, value)) - allowed)
    if unknown:
        prefix = f'{key}.' if key else ''
        raise ScenarioError(
            f'{prefix}{unknown[0]}: unknown key (allowed: {", ".join(sorted(allowed))})'
        )
    return value
