"""The air a scenario flies in, beyond the paper: the simulator's aerodynamics on or off and
a steady wind (docs/scenarios.md, 'Aerodynamics and wind'; the models: docs/simulator.md).

Keys: ``aerodynamics: true|false`` (default false: the paper's still-air model) and
``wind: {velocity: [vx, vy, vz]}`` (m/s, world frame, at most ``MAX_WIND_SPEED`` in each
component and in norm). The wind acts through the drag, so a wind needs the aerodynamics
on. ``wind.gusts`` adds Dryden turbulence (MIL-F-8785C) of a level, ``light``, ``moderate``
or ``severe`` (``GUST_LEVELS``: the wind at 20 ft that names it), drawn from ``wind.seed``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from apf_common.limits import MAX_SEED, MAX_WIND_SPEED
from apf_common.safe_yaml import excerpt
from apf_world.scenario_values import ScenarioError, finite_float

NO_WIND = (0.0, 0.0, 0.0)
WIND_KEYS = {'velocity', 'gusts', 'seed'}
NO_GUSTS = 'none'
KNOT = 0.514444  # m/s
# MIL-F-8785C's turbulence levels at low altitude: W20, the wind speed at 20 ft, m/s.
GUST_LEVELS = {'light': 15.0 * KNOT, 'moderate': 30.0 * KNOT, 'severe': 45.0 * KNOT}


@dataclass(frozen=True)
class Air:
    """The simulator's air: ``aerodynamics`` (drag, rotor drag, lift; off: the paper's
    model), a steady ``wind`` velocity (world frame, m/s) and Dryden ``gusts`` on it (a key
    of ``GUST_LEVELS`` or ``NO_GUSTS``) drawn from ``seed``."""

    aerodynamics: bool = False
    wind: tuple[float, float, float] = NO_WIND
    gusts: str = NO_GUSTS
    seed: int = 0

    @property
    def gusty(self) -> bool:
        """Whether there are gusts: the goal's hold is then judged on its mean speed
        (``apf_common.contracts.hover.GoalCriteria.in_gusts``)."""
        return self.gusts != NO_GUSTS


def check_gusts(value: Any, key: str) -> str:
    """A gust level (``none`` or a key of ``GUST_LEVELS``), or ScenarioError naming ``key``."""
    if not isinstance(value, str) or (value != NO_GUSTS and value not in GUST_LEVELS):
        levels = ', '.join([NO_GUSTS, *GUST_LEVELS])
        raise ScenarioError(f'{key}: expected one of {levels}, got {excerpt(value)}')
    return value


def check_seed(value: Any, key: str) -> int:
    """A random seed (the gusts', the odometry's), an integer in [0, ``MAX_SEED``], or
    ScenarioError naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(f'{key}: expected an integer in [0, {MAX_SEED}], got {excerpt(value)}')
    if value < 0 or value > MAX_SEED:
        raise ScenarioError(f'{key}: {excerpt(value)} is outside [0, {MAX_SEED}]')
    return value


def check_wind(value: Any, key: str) -> tuple[float, float, float]:
    """A wind velocity ``[vx, vy, vz]`` (m/s) within ``MAX_WIND_SPEED``, or ScenarioError
    naming ``key``."""
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 3:
        raise ScenarioError(f'{key}: expected [vx, vy, vz], got {excerpt(value)}')
    wind = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ScenarioError(f'{key}[{i}]: expected a number, got {excerpt(v)}')
        v = finite_float(v, f'{key}[{i}]')
        if not math.isfinite(v):
            raise ScenarioError(f'{key}[{i}]: must be finite, got {v}')
        if abs(v) > MAX_WIND_SPEED:
            raise ScenarioError(
                f'{key}[{i}]: {v:g} m/s is beyond the limit {MAX_WIND_SPEED:g} m/s'
            )
        wind.append(float(v))
    speed = math.sqrt(sum(v * v for v in wind))
    if speed > MAX_WIND_SPEED:
        raise ScenarioError(f'{key}: {speed:g} m/s is above the limit {MAX_WIND_SPEED:g} m/s')
    return wind[0], wind[1], wind[2]


def parse_air(raw: dict) -> Air:
    """The ``aerodynamics`` and ``wind`` keys of a scenario mapping."""
    aerodynamics = raw.get('aerodynamics', False)
    if not isinstance(aerodynamics, bool):
        raise ScenarioError(f'aerodynamics: expected true or false, got {excerpt(aerodynamics)}')
    wind, gusts, seed = NO_WIND, NO_GUSTS, 0
    if 'wind' in raw:
        value = raw['wind']
        if not isinstance(value, dict):
            raise ScenarioError(f'wind: expected a mapping, got {excerpt(value)}')
        unknown = sorted(set(map(str, value)) - WIND_KEYS)
        if unknown:
            allowed = ', '.join(sorted(WIND_KEYS))
            raise ScenarioError(f'wind.{unknown[0]}: unknown key (allowed: {allowed})')
        gusts = check_gusts(value.get('gusts', NO_GUSTS), 'wind.gusts')
        seed = check_seed(value.get('seed', 0), 'wind.seed')
        wind = check_wind(value.get('velocity', NO_WIND), 'wind.velocity')
    if (wind != NO_WIND or gusts != NO_GUSTS) and not aerodynamics:
        raise ScenarioError(
            'wind: the wind acts through the drag, which is off: set aerodynamics: true'
        )
    return Air(aerodynamics, wind, gusts, seed)
