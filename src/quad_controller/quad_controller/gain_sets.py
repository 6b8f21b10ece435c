"""Named sets of the controller node's gains, beyond the paper (docs/controller.md,
'Flying in gusts'; the scenario's ``controller.gains``, docs/scenarios.md).

``paper`` leaves the node's parameters as they are (their defaults: Table II and the
attitude poles of docs/controller.md). ``gust`` is the setting that holds a path in a
6 m/s wind with moderate Dryden gusts: stiffer position loops, the attitude loop as fast
as the motors' lag allows once it is fed back (``attitude_motor_pole``), more tilt, and a
faster disturbance observer with room for a gust's drag; fly it with the ``observer``, on
odometry at most one 20 ms period late (its attitude loop has no margin for more).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from apf_common.params import ParamSpec
from apf_world.flight_settings import GAIN_SETS as NAMES
from apf_world.flight_settings import GUST_GAINS, PAPER_GAINS
from quad_controller import disturbance as rejections
from quad_controller.control import AttitudeGains, PositionGains, attitude_gains_from_poles
from quad_model.vehicle import VehicleParams

FROM_SCENARIO = 'scenario'  # the node's parameter: the scenario's controller key decides

GAIN_SETS: dict[str, dict[str, float]] = {
    PAPER_GAINS: {},
    GUST_GAINS: {
        'position_kp_xy': 12.0,
        'position_kp_z': 12.0,
        'position_kd_xy': 8.0,
        'position_kd_z': 8.0,
        'attitude_bandwidth': 20.0,
        'attitude_motor_pole': 20.0,
        'max_tilt': 0.8,
        'disturbance_limit': 8.0,
        'disturbance_observer_bandwidth': 15.0,
    },
}
assert set(GAIN_SETS) == set(NAMES)


# The controller node's parameters of this module.
PARAMS = (
    ParamSpec(
        'attitude_motor_pole',
        0.0,
        "roll/pitch loop, beyond the paper: > 0 feeds back the motors' modelled lag and puts "
        "the loop's third pole here (0: the paper's loop, at motor_gain - 2 damping bandwidth)",
        min=0.0,
        max=100.0,
        unit='rad/s',
    ),
    ParamSpec(
        'gains',
        FROM_SCENARIO,
        'beyond the paper: paper (the gain parameters as given), gust (the gust set in place '
        "of them); scenario: the scenario_file's controller.gains, else paper",
        choices=(FROM_SCENARIO, *NAMES),
    ),
)


def scenario_decides(parameters: Mapping[str, Any]) -> bool:
    """Whether a node's ``gains`` or ``disturbance_rejection`` parameter leaves it to the
    scenario."""
    return parameters['gains'] == FROM_SCENARIO or rejections.scenario_decides(parameters)


def attitude_gains(params: VehicleParams, parameters: Mapping[str, Any]) -> AttitudeGains:
    """Eq. 10's gains of a node's ``attitude_*`` and ``yaw_bandwidth`` parameters."""
    p = parameters
    return attitude_gains_from_poles(
        params, p['attitude_bandwidth'], p['attitude_damping'], p['yaw_bandwidth'],
        motor_pole=p['attitude_motor_pole'],
    )  # fmt: skip


def position_gains(parameters: Mapping[str, Any]) -> PositionGains:
    """Eq. 11's gains of a node's ``position_k*`` parameters."""
    p = parameters
    return PositionGains(
        kp=(p['position_kp_xy'], p['position_kp_xy'], p['position_kp_z']),
        kd=(p['position_kd_xy'], p['position_kd_xy'], p['position_kd_z']),
    )


def chosen_gain_set(given: str, scenario: Any) -> str:
    """The gain set of the node's ``gains`` parameter ``given``: ``FROM_SCENARIO`` takes
    the scenario's (``apf_world.scenario.Scenario`` or None: ``paper``)."""
    if given != FROM_SCENARIO:
        return given
    return PAPER_GAINS if scenario is None else scenario.controller.gains


def with_gain_set(parameters: Mapping[str, Any], scenario: Any) -> dict[str, Any]:
    """The node's parameters with its gain set's values in place of theirs."""
    chosen = chosen_gain_set(parameters['gains'], scenario)
    return {**parameters, **GAIN_SETS[chosen]}
