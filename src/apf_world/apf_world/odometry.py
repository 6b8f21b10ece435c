"""The odometry a scenario's controller sees, beyond the paper: the scenario's
``odometry`` key (docs/scenarios.md, 'Odometry'; the model: docs/simulator.md, 'Odometry
as a sensor').

``odometry: {position_noise, velocity_noise, attitude_noise, rate_noise, delay, rate,
drop, seed}``: Gaussian noise of one sigma per axis on position (m), velocity (m/s),
attitude (a small rotation, rad) and body rates (rad/s); the delay (s) from measurement
to publication, a whole number of odometry periods; the sensor's rate (Hz, 0: every
odometry period), which divides the odometry rate; the probability that a measurement is
lost; the seed of the draws. Every key is optional; the defaults are a perfect sensor,
the paper's exact state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from apf_common import topics
from apf_common.limits import (
    MAX_ATTITUDE_NOISE,
    MAX_ODOMETRY_DELAY,
    MAX_ODOMETRY_RATE,
    MAX_POSITION_NOISE,
    MAX_RATE_NOISE,
    MAX_VELOCITY_NOISE,
)
from apf_common.safe_yaml import excerpt
from apf_world.air import check_seed
from apf_world.scenario_values import ScenarioError, finite_float

EVERY_PERIOD = 0.0  # OdometrySettings.rate: a measurement every odometry period


@dataclass(frozen=True)
class OdometrySettings:
    """The odometry sensor: noise sigmas per axis (position m, velocity m/s, attitude rad,
    body rate rad/s), ``delay`` (s) from measurement to publication, ``rate`` (Hz;
    ``EVERY_PERIOD``: the odometry rate), ``drop`` (the probability a measurement is
    lost) and ``seed``. The defaults are a perfect sensor."""

    position_noise: float = 0.0
    velocity_noise: float = 0.0
    attitude_noise: float = 0.0
    rate_noise: float = 0.0
    delay: float = 0.0
    rate: float = EVERY_PERIOD
    drop: float = 0.0
    seed: int = 0

    @property
    def perfect(self) -> bool:
        """No noise, no delay, every period, nothing lost: the true state as it is."""
        return self == OdometrySettings(seed=self.seed)

    @property
    def noisy(self) -> bool:
        """Any noise on the state."""
        return any(
            (self.position_noise, self.velocity_noise, self.attitude_noise, self.rate_noise)
        )


# key -> (upper limit, unit); each in [0, limit]
LIMITS = {
    'position_noise': (MAX_POSITION_NOISE, 'm'),
    'velocity_noise': (MAX_VELOCITY_NOISE, 'm/s'),
    'attitude_noise': (MAX_ATTITUDE_NOISE, 'rad'),
    'rate_noise': (MAX_RATE_NOISE, 'rad/s'),
    'delay': (MAX_ODOMETRY_DELAY, 's'),
    'rate': (MAX_ODOMETRY_RATE, 'Hz'),
}
ODOMETRY_KEYS = {f.name for f in fields(OdometrySettings)}


def check_odometry_value(name: str, value: Any, key: str) -> float:
    """One of the numeric settings ``name`` (a key of ``LIMITS`` or ``drop``), or
    ScenarioError naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f'{key}: expected a number, got {excerpt(value)}')
    value = finite_float(value, key)
    if not math.isfinite(value):
        raise ScenarioError(f'{key}: must be finite, got {value}')
    if name == 'drop':
        if not 0.0 <= value < 1.0:
            raise ScenarioError(f'{key}: {value:g} is not a probability in [0, 1)')
        return float(value)
    high, unit = LIMITS[name]
    if not 0.0 <= value <= high:
        raise ScenarioError(f'{key}: {value:g} {unit} is outside [0, {high:g}] {unit}')
    return float(value)


def parse_odometry(raw: dict) -> OdometrySettings:
    """The ``odometry`` key of a scenario mapping (absent: a perfect sensor)."""
    if 'odometry' not in raw:
        return OdometrySettings()
    value = raw['odometry']
    if not isinstance(value, dict):
        raise ScenarioError(f'odometry: expected a mapping, got {excerpt(value)}')
    unknown = sorted(set(map(str, value)) - ODOMETRY_KEYS)
    if unknown:
        allowed = ', '.join(sorted(ODOMETRY_KEYS))
        raise ScenarioError(f'odometry.{unknown[0]}: unknown key (allowed: {allowed})')
    settings: dict[str, Any] = {}
    for name, v in value.items():
        key = f'odometry.{name}'
        if name == 'seed':
            settings[name] = check_seed(v, key)
        else:
            settings[name] = check_odometry_value(name, v, key)
    return OdometrySettings(**settings)


def true_state_topic(settings: OdometrySettings) -> str:
    """The odometry topic that carries the true state: ``quad/odom`` itself with a perfect
    sensor, else ``quad/odom_truth`` beside it (what the mission's judges follow)."""
    return topics.ODOM if settings.perfect else topics.ODOM_TRUTH
