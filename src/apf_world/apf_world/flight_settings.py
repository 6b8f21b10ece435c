"""How the controller flies a scenario, beyond the paper: the ``controller`` key
(docs/scenarios.md, 'The controller'; the laws: docs/controller.md, 'Disturbance
rejection').

``controller: {disturbance_rejection: none|integral|observer, gains: paper|gust}``:
``none`` (the default) is the paper's pure PD of eq. 11; ``integral`` adds an integral of
the position error with anti-windup; ``observer`` feeds forward a disturbance acceleration
estimated from the odometry. ``gains``: ``paper`` (the default) flies the node's gains,
``gust`` the set that holds a path in gusts (``quad_controller.gain_sets``). The
controller node's ``disturbance_rejection`` and ``gains`` parameters, when given, win.

The ``gust`` set's attitude loop needs prompt odometry: a scenario asking for it with an
``odometry.delay`` plus measurement period beyond ``GUST_MAX_LAG`` is refused
(:func:`check_gust_lag`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from apf_common.safe_yaml import excerpt
from apf_world.odometry import EVERY_PERIOD, OdometrySettings
from apf_world.scenario_values import ScenarioError

NO_REJECTION = 'none'  # the paper's eq. 11, pure PD
INTEGRAL = 'integral'
OBSERVER = 'observer'
DISTURBANCE_REJECTIONS = (NO_REJECTION, INTEGRAL, OBSERVER)
PAPER_GAINS = 'paper'  # the node's gains as given (Table II by default)
GUST_GAINS = 'gust'
GAIN_SETS = (PAPER_GAINS, GUST_GAINS)
CONTROLLER_KEYS = {'disturbance_rejection', 'gains'}
# The gust set (its attitude loop on the odometry predicted over its age) holds while the
# odometry's delay plus its measurement period is at most this (s): the controller's
# odometry timeout; beyond it the loop has no phase margin left.
GUST_MAX_LAG = 0.1
# Hz: apf_mission's odometry rate, the measurement rate an odometry.rate of 0 stands for.
MISSION_ODOMETRY_RATE = 50.0
STAMP_RESOLUTION = 1e-9  # s: a ROS stamp's resolution (ages within it of a bound are on it)


@dataclass(frozen=True)
class FlightSettings:
    """The scenario's ``controller`` key: the disturbance rejection and the gains to fly
    with."""

    disturbance_rejection: str = NO_REJECTION
    gains: str = PAPER_GAINS


def check_rejection(value: Any, key: str) -> str:
    """A disturbance rejection (one of ``DISTURBANCE_REJECTIONS``), or ScenarioError naming
    ``key``."""
    if not isinstance(value, str) or value not in DISTURBANCE_REJECTIONS:
        names = ', '.join(DISTURBANCE_REJECTIONS)
        raise ScenarioError(f'{key}: expected one of {names}, got {excerpt(value)}')
    return value


def parse_flight_settings(raw: dict) -> FlightSettings:
    """The ``controller`` key of a scenario mapping (absent: the paper's PD)."""
    if 'controller' not in raw:
        return FlightSettings()
    value = raw['controller']
    if not isinstance(value, dict):
        raise ScenarioError(f'controller: expected a mapping, got {excerpt(value)}')
    unknown = sorted(set(map(str, value)) - CONTROLLER_KEYS)
    if unknown:
        allowed = ', '.join(sorted(CONTROLLER_KEYS))
        raise ScenarioError(f'controller.{unknown[0]}: unknown key (allowed: {allowed})')
    rejection = value.get('disturbance_rejection', NO_REJECTION)
    gains = value.get('gains', PAPER_GAINS)
    if not isinstance(gains, str) or gains not in GAIN_SETS:
        raise ScenarioError(
            f'controller.gains: expected one of {", ".join(GAIN_SETS)}, got {excerpt(gains)}'
        )
    return FlightSettings(check_rejection(rejection, 'controller.disturbance_rejection'), gains)


def odometry_lag(odometry: OdometrySettings) -> tuple[float, float]:
    """The odometry's delay and its measurement period (s): ``1 / rate``, or apf_mission's
    odometry period when the rate is ``EVERY_PERIOD``."""
    rate = odometry.rate if odometry.rate != EVERY_PERIOD else MISSION_ODOMETRY_RATE
    return odometry.delay, 1.0 / rate


def check_gust_lag(controller: FlightSettings, odometry: OdometrySettings) -> None:
    """ScenarioError when ``controller.gains`` is ``gust`` and the odometry is later than
    the set's attitude loop holds with (``GUST_MAX_LAG``)."""
    if controller.gains != GUST_GAINS:
        return
    delay, period = odometry_lag(odometry)
    if delay + period > GUST_MAX_LAG + STAMP_RESOLUTION:
        rate = 'odometry.rate' if odometry.rate != EVERY_PERIOD else "apf_mission's rate"
        raise ScenarioError(
            f'controller.gains: gust needs odometry.delay plus the measurement period at most '
            f'{GUST_MAX_LAG:g} s, got {delay:g} s + {period:g} s ({rate} '
            f'{1.0 / period:g} Hz): its attitude loop diverges; fly paper gains or a '
            'prompter sensor'
        )
