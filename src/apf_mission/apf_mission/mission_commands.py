"""The node processes of a mission and their command lines: what ``apf_mission`` starts and what
``mission.launch.py`` starts (:func:`node_commands`), the simulator's start gate
(:func:`start_gate_spec`) and the names of the nodes and of their commands.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from apf_common import topics
from apf_mission.mission_config import MissionConfig
from apf_mission.mission_launch import NodeCommand
from apf_world.odometry import true_state_topic
from apf_world.scenario import Scenario

RECORDER_NODE = 'apf_recorder'
RECORDER_PROCESS = 'apf_record'  # its NodeCommand's name
NODE_KEYS = ('sim', 'planner', 'controller', 'monitor')  # node_params keys; each a ROS node
PLANNER_NODE = 'apf_planner'
CONTROLLER_NODE = 'quad_controller'
SIM_NODE = 'quad_sim'
MONITOR_NODE = 'mission_monitor'
RUNNER_NODE = 'apf_mission'  # the runner's in-process monitor
LOCKSTEP_TIMEOUT = 5.0  # wall s (the simulator's default is 1 s)
DISCOVERY_WAIT = 30.0  # wall s for the graph to connect before the flight; then go on


# Hz, sim time: the rate of the streams only the bag takes (quad/reference,
# quad/rotor_speeds), below the lockstep's 50 Hz: each message is a delivery on the
# lockstep's two cores (docs/mission.md, 'Where the wall time goes'). Defaults a user may
# override (node_params), unlike OWNED_PARAMS.
RECORDED_STREAM_RATE = 10.0
MISSION_DEFAULTS = {
    'sim': {'rotor_speeds_rate': RECORDED_STREAM_RATE},
    'controller': {'reference_rate': RECORDED_STREAM_RATE},
}


# The order the node processes are started in (the planner, the slowest to import, first).
START_ORDER = ('planner', 'sim', 'controller', 'monitor', 'recorder')


RECORDED_BEFORE_START = (
    topics.ODOM,
    topics.CLOCK,
    topics.ROTOR_SPEEDS,
    topics.ROTOR_SPEED_CMD,
    topics.REFERENCE,
    topics.TRAJECTORY,
    topics.PLAN,
    topics.SIM_STATUS,
    topics.WORLD_OBSTACLES,
    topics.PLANNER_EVENTS,
    topics.MISSION_STATUS,
)


# Each vehicle's nodes (command key -> node, package, executable), in the order of the
# commands.
VEHICLE_NODES = {
    'controller': (CONTROLLER_NODE, 'quad_controller', 'quad_controller_node'),
    'planner': (PLANNER_NODE, 'apf_planner', 'apf_planner_node'),
    'monitor': (MONITOR_NODE, 'apf_mission', 'mission_monitor_node'),
}


def node_of(key: str) -> str:
    """The node part of a command key (``planner`` of ``planner@uav1``, the form a key
    of a process per vehicle had)."""
    return key.partition('@')[0]


def _in(vehicle: str, name: str) -> str:
    """``name`` relative to the simulator's (root) namespace for ``vehicle``."""
    return f'{vehicle}/{name}' if vehicle else name


def scenario_topics(scenario: Scenario | None) -> tuple[str, ...]:
    """The flight topics of ``scenario`` beyond the paper's, to record: the truth beside a
    sensor's odometry (per vehicle), the wind (one), on the scans each vehicle's ``scan``
    and the planner's ``planner/map``."""
    if scenario is None:
        return ()
    sensed = () if scenario.odometry.perfect else (topics.ODOM_TRUTH,)
    scans = (topics.SCAN, topics.PLANNER_MAP) if scenario.sensing.lidar else ()
    return sensed + scans + ((topics.WIND,) if scenario.air.aerodynamics else ())


def start_gate_spec(
    record: bool,
    watcher: str | None = None,
    replan_sync: bool = False,
    vehicles: Sequence[str] = ('',),
    extra: Sequence[str] = (),
    judged: str = topics.ODOM,
) -> str:
    """The simulator's ``start_gate``: who must be subscribed to what before sim time
    starts (the controller to its inputs, the planner to the vehicle and the world, the
    judge to the vehicle and the collisions, and, when recording, the recorder to every
    flight topic; ``watcher``: one more node, on ``quad/odom`` and ``plan``;
    ``replan_sync``: the controller and the recorder on ``planner/sync`` too; ``extra``: the
    recorder on these too, :func:`scenario_topics`, ``world/wind`` once, and with ``scan``
    among them the controller and the planner on it (from the first scan); ``judged``: the
    odometry the judges follow, ``quad/odom_truth`` beside a sensor's). For a
    fleet (``vehicles``: the names) every vehicle's nodes and topics, in its namespace,
    as entries for all of them (``*/quad_controller:*/quad/odom``), the watcher one node
    per vehicle too."""
    pairs: list[tuple[str, str]] = []
    recorded: list[str] = []
    # A fleet's entries once, with "*" for every vehicle (the simulator expands them): the
    # line stays short (a parameter value is at most 10,000 characters) at any size.
    if any(vehicles):
        vehicles = ('*',)
    scanning = (CONTROLLER_NODE, PLANNER_NODE) if topics.SCAN in extra else ()
    for v in vehicles:
        pairs += [
            (_in(v, CONTROLLER_NODE), _in(v, topics.ODOM)),
            (_in(v, CONTROLLER_NODE), _in(v, topics.PLAN)),
            *([(_in(v, CONTROLLER_NODE), _in(v, topics.PLANNER_SYNC))] if replan_sync else []),
            (_in(v, PLANNER_NODE), _in(v, topics.ODOM)),
            (_in(v, PLANNER_NODE), _in(v, topics.WORLD_OBSTACLES)),
            *[(_in(v, node), _in(v, topics.SCAN)) for node in scanning],
            (_in(v, MONITOR_NODE), _in(v, judged)),
            (_in(v, MONITOR_NODE), _in(v, topics.SIM_STATUS)),
        ]
        # /clock is global: once.
        recorded += [t if t.startswith('/') else _in(v, t) for t in RECORDED_BEFORE_START]
        if replan_sync:
            recorded.append(_in(v, topics.PLANNER_SYNC))
        recorded += [_in(v, t) for t in extra if t != topics.WIND]
    if topics.WIND in extra:
        recorded.append(topics.WIND)  # the one air's
    if any(vehicles):
        recorded.append(topics.WORLD_OBSTACLES)  # the world's own, as the simulator has it
    if record:
        pairs += [(RECORDER_NODE, t) for t in dict.fromkeys(recorded)]
    if watcher:
        for v in vehicles:
            pairs += [
                (_in(v, watcher), _in(v, judged)),
                (_in(v, watcher), _in(v, topics.PLAN)),
            ]
    return ' '.join(f'{node}:{topic}' for node, topic in pairs)


def node_commands(
    config: MissionConfig,
    scenario_path: str,
    bag: Path | None,
    scenario: Scenario | None = None,
) -> dict[str, NodeCommand]:
    """The processes with their parameters: what ``apf_mission`` starts and what
    ``mission.launch.py`` starts (``recorder`` only when ``config.record``).

    ``sim``, ``planner``, ``controller``, ``monitor``, for one vehicle (``scenario`` None
    or not a fleet) or a fleet: one ``sim`` (root namespace) and one process per other
    role that hosts every vehicle's node of that role in the namespace ``/NAME``
    (``--node /NAME``, :mod:`apf_common.hosted_nodes`), each node with the vehicle's
    ``parameters`` for that node over the mission's (``node_params``), and the controller
    with the vehicle's ``vehicle_file`` (else the mission's)."""
    extra = config.node_params
    files = list(config.params_files)
    fleet = scenario.vehicles if scenario is not None and scenario.is_fleet else ()
    names = [spec.name for spec in fleet] or ['']
    sim = {
        **_sim_params(config, scenario_path, names, scenario),
        **MISSION_DEFAULTS['sim'],
        **extra.get('sim', {}),
    }
    commands = {
        'sim': NodeCommand(
            'quad_sim', 'quad_sim', 'quad_sim_node', params=sim, params_files=files
        ),
    }
    chosen_by_vehicle = []
    for spec in fleet or (None,):
        name = spec.name if spec is not None else ''
        own = spec.parameters if spec is not None else {}
        vehicle_file = config.vehicle_file
        if spec is not None and spec.vehicle_file:
            vehicle_file = spec.vehicle_file
        params = _vehicle_params(config, scenario_path, vehicle_file)
        # The vehicle's own parameters over the mission's.
        chosen = {key: {**params[key], **extra.get(key, {}), **own.get(key, {})} for key in params}
        chosen['planner'] = _with_prediction_speed(chosen['planner'], chosen['controller'])
        chosen_by_vehicle.append((name, chosen))
    for key, (node, package, executable) in VEHICLE_NODES.items():
        if not fleet:
            commands[key] = NodeCommand(
                node, package, executable, params=chosen_by_vehicle[0][1][key], params_files=files
            )
            continue
        # A fleet: one process per role, hosting every vehicle's node in its namespace
        # (apf_common.hosted_nodes); what all vehicles share on its command line once.
        each = [(name, chosen[key]) for name, chosen in chosen_by_vehicle]
        shared = {
            k: v for k, v in each[0][1].items() if all(k in p and p[k] == v for _, p in each)
        }
        commands[key] = NodeCommand(
            node,
            package,
            executable,
            params=shared,
            params_files=files,
            hosted={f'/{n}': {k: v for k, v in p.items() if k not in shared} for n, p in each},
        )
    if config.record and bag is not None:
        output = f'./{bag}' if str(bag).startswith('-') else str(bag)  # not an option
        commands['recorder'] = NodeCommand(
            RECORDER_PROCESS, 'apf_bag', 'apf_record', ['--output', output, '--use-sim-time']
        )
    return commands


def _with_prediction_speed(planner: dict[str, Any], controller: dict[str, Any]) -> dict[str, Any]:
    """The planner's parameters with ``prediction_speed`` the controller's ``max_speed``
    (the planner predicts the vehicle at its speed limit, docs/planner.md) when the
    controller's is given and the planner's is not; the two defaults are equal."""
    speed = controller.get('max_speed')
    if 'prediction_speed' in planner or not isinstance(speed, float):
        return planner
    return {**planner, 'prediction_speed': speed}


def _sim_params(
    config: MissionConfig, scenario_path: str, names: list[str], scenario: Scenario | None
) -> dict[str, Any]:
    """The simulator's parameters from the mission (``names``: a fleet's vehicles, or
    ``['']``), before the user's ``node_params``."""
    vehicle = {'vehicle_file': config.vehicle_file} if config.vehicle_file else {}
    # The simulator is the clock source: its timers run on the steady clock and its stamps
    # are its own integrated time, so use_sim_time would only make it take every /clock
    # message it publishes back, one more callback per period on the lockstep loop.
    # Replans in lockstep follow the protocol of docs/interfaces.md: the planner's checks at
    # fixed sim times, the simulator and the controller waiting for its answers.
    return {
        'scenario_file': scenario_path,
        'lockstep': config.lockstep,
        'replan_sync': config.lockstep,
        # A command later than this is taken as lost and the last one held, which would
        # make the run depend on the machine's load; a dead controller ends the mission
        # anyway, so wait long.
        'lockstep_timeout': LOCKSTEP_TIMEOUT,
        'real_time_factor': float(config.real_time_factor),
        'odom_rate': float(config.control_rate),
        'start_gate': start_gate_spec(
            config.record,
            RUNNER_NODE if config.watch_in_process else None,
            config.lockstep,
            names,
            scenario_topics(scenario),
            topics.ODOM if scenario is None else true_state_topic(scenario.odometry),
        ),
        'start_gate_timeout': DISCOVERY_WAIT,
        **vehicle,
    }


def _vehicle_params(
    config: MissionConfig, scenario_path: str, vehicle_file: str
) -> dict[str, dict[str, Any]]:
    """One vehicle's nodes' parameters from the mission, by command key (``controller``,
    ``planner``, ``monitor``), before the user's and the vehicle's own; ``vehicle_file``:
    the vehicle's, else the mission's ('' for none)."""
    common: dict[str, Any] = {'use_sim_time': True}
    sync = {'replan_sync': config.lockstep}
    limits, criteria = config.limits, config.criteria
    return {
        'controller': {
            **common,
            'control_rate': float(config.control_rate),
            **MISSION_DEFAULTS['controller'],
            **sync,
            # Plans are checked against the field and the obstacles (docs/security.md).
            'scenario_file': scenario_path,
            **({'vehicle_file': vehicle_file} if vehicle_file else {}),
        },
        'planner': {**common, 'scenario_file': scenario_path, **sync},
        'monitor': {
            # Its sim time is the odometry's stamps and its timers are steady: on
            # /clock it would only take one more message per period.
            'use_sim_time': False,
            'scenario_file': scenario_path,
            'goal_tolerance': criteria.tolerance,
            'hold_speed': criteria.hold_speed,
            'hold_time': criteria.hold_time,
            'sim_time_limit': limits.sim_time,
            'wall_time_limit': limits.wall_time,
            # apf_mission stops every node itself, in order, after the verdict.
            'exit_on_verdict': False,
        },
    }
