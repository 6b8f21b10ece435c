"""The simulator node's parameters (docs/simulator.md, 'Parameters'): one declaration
each, with its default, range and unit; the air and the odometry sensor they give with the
scenario's keys."""

from __future__ import annotations

import math

from apf_common.limits import (
    MAX_ATTITUDE_NOISE,
    MAX_FIELD_SIDE,
    MAX_LIDAR_BEAMS,
    MAX_LIDAR_DROPOUT,
    MAX_LIDAR_NOISE,
    MAX_LIDAR_RANGE,
    MAX_LIDAR_RATE,
    MAX_ODOMETRY_DELAY,
    MAX_ODOMETRY_RATE,
    MAX_POSITION_NOISE,
    MAX_RATE_NOISE,
    MAX_SEED,
    MAX_VEHICLE_RADIUS,
    MAX_VELOCITY_NOISE,
    MAX_WIND_SPEED,
)
from apf_common.params import FROM_FILE, ParameterError, ParamSpec
from apf_world.air import GUST_LEVELS, NO_GUSTS, NO_WIND, Air, check_wind
from apf_world.odometry import OdometrySettings
from apf_world.scenario import Scenario, ScenarioError
from quad_model.vehicle import PROPELLER_RADIUS

FROM_SCENARIO_SEED = int(FROM_FILE)  # wind_seed: the scenario's wind.seed
# The odometry sensor's parameters (negative: the scenario's odometry key): name, the
# scenario's key, what, upper limit, unit.
ODOMETRY_PARAMS = (
    ('odom_position_noise', 'position_noise', 'position noise, one sigma per axis (world)',
     MAX_POSITION_NOISE, 'm'),
    ('odom_velocity_noise', 'velocity_noise', 'velocity noise, one sigma per axis',
     MAX_VELOCITY_NOISE, 'm/s'),
    ('odom_attitude_noise', 'attitude_noise',
     'attitude noise, one sigma per axis of a small body-frame rotation', MAX_ATTITUDE_NOISE,
     'rad'),
    ('odom_rate_noise', 'rate_noise', 'body-rate noise, one sigma per axis', MAX_RATE_NOISE,
     'rad/s'),
    ('odom_delay', 'delay', 'measurement to publication, a whole number of odometry periods',
     MAX_ODOMETRY_DELAY, 's'),
    ('odom_sensor_rate', 'rate', 'the sensor rate, dividing odom_rate (0: every period)',
     MAX_ODOMETRY_RATE, 'Hz'),
    ('odom_drop', 'drop', 'probability that a measurement is lost, below 1', 1.0, ''),
)  # fmt: skip

PARAMS = (
    ParamSpec('physics_step', 0.001, 'fixed RK4 step', min=1e-5, max=0.01, unit='s'),
    ParamSpec(
        'odom_rate',
        100.0,
        'odometry (and lockstep control) rate; the period is a whole number of physics steps',
        min=1.0,
        max=1000.0,
        unit='Hz',
    ),
    ParamSpec(
        'rotor_speeds_rate',
        1000.0,
        'quad/rotor_speeds at most this often, in sim time (the odometry period of each '
        '1 / rotor_speeds_rate has them)',
        min=0.1,
        max=1000.0,
        unit='Hz',
    ),
    ParamSpec(
        'real_time_factor',
        1.0,
        'sim seconds per wall second; 0: as fast as possible',
        min=0.0,
        max=1000.0,
    ),
    ParamSpec(
        'lockstep',
        False,
        'advance an odometry period only when its command arrived (or lockstep_timeout)',
    ),
    ParamSpec(
        'lockstep_timeout',
        1.0,
        'wall time to wait for the command of a period before holding the last one',
        min=0.001,
        max=3600.0,
        unit='s',
    ),
    ParamSpec(
        'replan_sync',
        False,
        "lockstep: publish no odometry past a replan check's effective time before the "
        "planner's answer to that check (planner/sync; docs/interfaces.md)",
    ),
    ParamSpec(
        'replan_sync_timeout',
        30.0,
        'wall time to wait for an answer of the planner; then it logs it and stops waiting '
        'for the planner (0: wait for ever)',
        min=0.0,
        max=3600.0,
        unit='s',
    ),
    *(
        ParamSpec(
            f'initial_{axis}',
            FROM_FILE,
            f'initial {axis}; negative: the scenario {what}',
            min=-MAX_FIELD_SIDE,
            max=MAX_FIELD_SIDE,
            unit='m',
        )
        for axis, what in (('x', 'start'), ('y', 'start'), ('z', 'altitude'))
    ),
    ParamSpec(
        'initial_yaw', 0.0, 'initial heading (Z-X-Y yaw)', min=-math.pi, max=math.pi, unit='rad'
    ),
    ParamSpec('vehicle_file', '', 'vehicle parameter YAML (SI); empty: Table II'),
    ParamSpec('scenario_file', '', 'scenario YAML (world); empty: the paper scenario'),
    ParamSpec(
        'start_gate',
        '',
        'hold sim time at 0 until these subscribers are matched: "node:topic" entries, '
        "blank- or comma-separated (relative names in this node's namespace; in a fleet, "
        '"*/" stands for every vehicle: "*/quad_controller:*/quad/odom"); empty: no gate',
    ),
    ParamSpec(
        'start_gate_timeout',
        60.0,
        'wall time the start gate waits; then it logs what is missing and starts anyway '
        '(0: wait for ever)',
        min=0.0,
        max=3600.0,
        unit='s',
    ),
    ParamSpec(
        'vehicle_radius',
        FROM_FILE,
        f'collision sphere radius; negative: arm_length + propeller radius ({PROPELLER_RADIUS} m)',
        min=FROM_FILE,
        max=MAX_VEHICLE_RADIUS,
        unit='m',
    ),
    ParamSpec(
        'publish_tf',
        True,
        'publish map -> odom on /tf_static and odom -> base_link on /tf (needs tf2_msgs); a '
        "fleet's: every vehicle's, its frames under its name (uav1/odom), one message each",
    ),
    ParamSpec(
        'aerodynamics',
        False,
        'beyond the paper: parasitic drag, rotor drag, translational lift and flapping '
        "(RotorPy's Hummingbird coefficients); false: the scenario's aerodynamics key",
    ),
    ParamSpec(
        'wind_velocity',
        (0.0, 0.0, 0.0),
        'steady wind [vx, vy, vz] in the world frame, at most 30 m/s (acts through the '
        "aerodynamics, which it needs); all zero: the scenario's wind.velocity",
        min=-MAX_WIND_SPEED,
        max=MAX_WIND_SPEED,
        unit='m/s',
    ),
    ParamSpec(
        'wind_gusts',
        NO_GUSTS,
        'Dryden gusts (MIL-F-8785C) on the steady wind, a level (needs the aerodynamics); '
        "none: the scenario's wind.gusts",
        choices=(NO_GUSTS, *GUST_LEVELS),
    ),
    ParamSpec(
        'wind_seed',
        FROM_SCENARIO_SEED,
        "the gusts' random seed; negative: the scenario's wind.seed",
        min=FROM_SCENARIO_SEED,
        max=MAX_SEED,
    ),
    ParamSpec(
        'lidar',
        False,
        "beyond the paper: publish each vehicle's 2D LiDAR scan (sensor_msgs/LaserScan on "
        "scan, frame laser); false: as the scenario's sensing.mode says (lidar: published)",
    ),
    ParamSpec(
        'lidar_beams', 0, "beams over a full turn; 0: the scenario's sensing.beams",
        min=0, max=MAX_LIDAR_BEAMS,
    ),
    ParamSpec(
        'lidar_range', 0.0, "the farthest return; 0: the scenario's sensing.range",
        min=0.0, max=MAX_LIDAR_RANGE, unit='m',
    ),
    ParamSpec(
        'lidar_rate', 0.0, "scans per second of sim time; 0: the scenario's sensing.rate",
        min=0.0, max=MAX_LIDAR_RATE, unit='Hz',
    ),
    ParamSpec(
        'lidar_noise', FROM_FILE,
        "standard deviation of a return's Gaussian noise; negative: the scenario's sensing.noise",
        min=FROM_FILE, max=MAX_LIDAR_NOISE, unit='m',
    ),
    ParamSpec(
        'lidar_dropout', FROM_FILE,
        "probability that a beam returns nothing; negative: the scenario's sensing.dropout",
        min=FROM_FILE, max=MAX_LIDAR_DROPOUT,
    ),
    ParamSpec(
        'lidar_seed', FROM_SCENARIO_SEED,
        "the noise's and dropouts' seed; negative: the scenario's sensing.seed",
        min=FROM_SCENARIO_SEED, max=MAX_SEED,
    ),
    *(
        ParamSpec(
            name,
            FROM_FILE,
            f"beyond the paper, the odometry sensor's {what}; negative: the scenario's "
            f'odometry.{key}',
            min=FROM_FILE,
            max=high,
            unit=unit,
        )
        for name, key, what, high, unit in ODOMETRY_PARAMS
    ),
    ParamSpec(
        'odom_seed',
        FROM_SCENARIO_SEED,
        "the odometry noise's and drops' random seed; negative: the scenario's odometry.seed",
        min=FROM_SCENARIO_SEED,
        max=MAX_SEED,
    ),
)  # fmt: skip


def simulated_air(p: dict, scenario: Scenario) -> Air:
    """The air the simulator flies in: aerodynamics when the parameter or the scenario
    turns them on; the parameter's wind when it is not zero, else the scenario's; the
    parameter's gusts when not none and seed when not negative, else the scenario's. Raises
    ParameterError for a wind beyond the limit or a wind or gusts without aerodynamics."""
    aerodynamics = p['aerodynamics'] or scenario.air.aerodynamics
    wind = scenario.air.wind
    if any(p['wind_velocity']):
        try:
            wind = check_wind(p['wind_velocity'], 'parameter wind_velocity')
        except ScenarioError as err:
            raise ParameterError(str(err)) from None
    gusts = p['wind_gusts'] if p['wind_gusts'] != NO_GUSTS else scenario.air.gusts
    seed = p['wind_seed'] if p['wind_seed'] >= 0 else scenario.air.seed
    for name, on in (('wind_velocity', wind != NO_WIND), ('wind_gusts', gusts != NO_GUSTS)):
        if on and not aerodynamics:
            raise ParameterError(
                f'parameter {name}: the wind acts through the drag, which is off: set '
                'aerodynamics:=true (or aerodynamics: true in the scenario)'
            )
    return Air(aerodynamics, wind, gusts, seed)


def simulated_odometry(p: dict, scenario: Scenario) -> OdometrySettings:
    """The odometry sensor: each ``odom_*`` parameter when it is not negative, else the
    scenario's ``odometry`` key; ParameterError for a drop of 1."""
    given = scenario.odometry
    values = {}
    for name, key, *_ in ODOMETRY_PARAMS:
        values[key] = p[name] if p[name] >= 0.0 else getattr(given, key)
    if values['drop'] >= 1.0:
        raise ParameterError(
            f'parameter odom_drop: {values["drop"]:g} is not a probability in [0, 1)'
        )
    values['seed'] = p['odom_seed'] if p['odom_seed'] >= 0 else given.seed
    return OdometrySettings(**values)
