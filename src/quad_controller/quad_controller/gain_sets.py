"""Named sets of the controller node's gains, beyond the paper (docs/controller.md,
'Flying in gusts'; the scenario's ``controller.gains``, docs/scenarios.md).

``paper`` leaves the node's parameters as they are (their defaults: Table II and the
attitude poles of docs/controller.md). ``gust`` is the setting that holds a path in a
6 m/s wind with moderate Dryden gusts: stiffer position loops, the attitude loop as fast
as the motors' lag allows once it is fed back (``attitude_motor_pole``), more tilt, and a
faster disturbance observer with room for a gust's drag, and the loops on the odometry
predicted over its age (``odometry_prediction``: without it the fast attitude loop has no
margin for odometry later than one 20 ms period); fly it with the ``observer``, on
odometry whose delay plus measurement period is within
``apf_world.flight_settings.GUST_MAX_LAG``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from apf_common.params import ParamSpec
from apf_world.flight_settings import GAIN_SETS as NAMES
from apf_world.flight_settings import GUST_GAINS, GUST_MAX_LAG, PAPER_GAINS
from quad_controller import disturbance as rejections
from quad_controller.control import (
    AttitudeGains,
    NestedPDController,
    PositionGains,
    attitude_gains_from_poles,
)
from quad_controller.late_odometry import LateOdometry
from quad_controller.prediction import HISTORY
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
        'odometry_prediction': 0.1,
    },
}
assert set(GAIN_SETS) == set(NAMES)
# What a node flying the gust set hands over to when its odometry is later than the set
# holds with (quad_controller.late_odometry): the observer with stiffer loops than
# Table II's, the paper's attitude loop (a wider margin) and the odometry predicted.
LATE_ODOMETRY_GAINS: dict[str, float] = {
    'position_kp_xy': 4.0,
    'position_kp_z': 4.0,
    'position_kd_xy': 3.0,
    'position_kd_z': 3.0,
    'attitude_bandwidth': 10.0,
    'attitude_motor_pole': 0.0,
    'max_tilt': 0.6,
    'disturbance_limit': 3.0,
    'disturbance_observer_bandwidth': 8.0,
    'odometry_prediction': 0.1,
}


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
        'odometry_prediction',
        0.0,
        'beyond the paper: > 0 predicts the odometry over its age (now - stamp, at most this '
        'long) with the rotor speeds sent meanwhile, and the loops answer the prediction '
        '(0: the state as measured)',
        min=0.0,
        max=HISTORY,
        unit='s',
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


def nested_controller(
    params: VehicleParams, parameters: Mapping[str, Any], scenario: Any
) -> NestedPDController:
    """The nested loops of a node's parameters (its gain set's values in place already)
    and its scenario's disturbance rejection; ValueError on attitude poles that cannot be
    placed."""
    p = parameters
    return NestedPDController(
        params, position_gains(p), attitude_gains(params, p), max_tilt=p['max_tilt'],
        disturbance=rejections.settings_from_parameters(p, scenario),
        prediction=p['odometry_prediction'],
    )  # fmt: skip


def late_odometry(
    params: VehicleParams, parameters: Mapping[str, Any], scenario: Any
) -> LateOdometry | None:
    """The guard of a node flying the gust set (None: another set): its hand-over to the
    ``LATE_ODOMETRY_GAINS`` beyond ``GUST_MAX_LAG``."""
    if chosen_gain_set(parameters['gains'], scenario) != GUST_GAINS:
        return None
    fallback = nested_controller(params, {**parameters, **LATE_ODOMETRY_GAINS}, scenario)
    return LateOdometry(fallback, GUST_MAX_LAG)
