"""How the controller flies a scenario, beyond the paper: the ``controller`` key
(docs/scenarios.md, 'The controller'; the laws: docs/controller.md, 'Disturbance
rejection').

``controller: {disturbance_rejection: none|integral|observer}``: ``none`` (the default) is
the paper's pure PD of eq. 11; ``integral`` adds an integral of the position error with
anti-windup; ``observer`` feeds forward a disturbance acceleration estimated from the
odometry. The controller node's ``disturbance_rejection`` parameter, when given, wins.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from apf_common.safe_yaml import excerpt
from apf_world.scenario_values import ScenarioError

NO_REJECTION = 'none'  # the paper's eq. 11, pure PD
INTEGRAL = 'integral'
OBSERVER = 'observer'
DISTURBANCE_REJECTIONS = (NO_REJECTION, INTEGRAL, OBSERVER)
CONTROLLER_KEYS = {'disturbance_rejection'}


@dataclass(frozen=True)
class FlightSettings:
    """The scenario's ``controller`` key: the disturbance rejection to fly with."""

    disturbance_rejection: str = NO_REJECTION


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
    return FlightSettings(check_rejection(rejection, 'controller.disturbance_rejection'))
