"""The mission on a ROS 2 install: the nodes ``apf_mission`` starts, with its parameters.

    ros2 launch apf_mission mission.launch.py [scenario:=FILE] [bag:=PATH]
        [record:=true|false] [namespace:=NS] [use_lockstep:=true|false] [rate:=FACTOR]

The simulator, planner, controller, mission monitor and (``record:=true``) recorder, with
the command lines of ``apf_mission.mission.node_commands`` (docs/mission.md). The
scenario is validated before anything starts. The launch ends by itself when the mission
monitor reaches its verdict (``mission/status``): exit status 0 when the goal was
reached, 1 when the vehicle collided or the mission timed out. A fleet's scenario
(``vehicles:``) starts one simulator and per vehicle a planner, a controller and a
mission monitor in the vehicle's namespace (under ``namespace:=NS`` when given); the
launch ends when every vehicle's monitor has its verdict, with status 0 when every
vehicle reached its goal.
"""

from __future__ import annotations

from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    LogInfo,
    OpaqueFunction,
    RegisterEventHandler,
    SetEnvironmentVariable,
)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from apf_common.dds import PROFILES_VARIABLE, use_discovery_profile
from apf_mission.mission import MissionConfig, node_of, validate

ARGUMENTS = (
    ('scenario', '', 'scenario YAML (docs/scenarios.md); empty: the paper scenario'),
    ('bag', '', 'MCAP bag to record to; empty: a new bag in bags/'),
    ('record', 'true', 'record every topic to the bag'),
    ('namespace', '', 'namespace of every node and topic (for example uav1; not for a fleet)'),
    ('use_lockstep', 'true', 'advance sim time only when the control command arrived'),
    ('rate', '0.0', 'sim seconds per wall second; 0: as fast as the machine allows'),
)


def _flag(context, name: str) -> bool:
    value = LaunchConfiguration(name).perform(context).strip().lower()
    if value not in ('true', 'false'):
        raise ValueError(f'{name}:={value}: expected true or false')
    return value == 'true'


def _nodes(context):
    scenario = LaunchConfiguration('scenario').perform(context) or None
    bag = LaunchConfiguration('bag').perform(context) or None
    namespace = LaunchConfiguration('namespace').perform(context)
    rate_text = LaunchConfiguration('rate').perform(context)
    try:
        rate = float(rate_text)
    except ValueError:
        raise ValueError(f'rate:={rate_text}: expected a number') from None
    record = _flag(context, 'record')
    config = MissionConfig(
        scenario_path=scenario,
        bag=bag,
        record=record,
        lockstep=_flag(context, 'use_lockstep'),
        real_time_factor=rate,
        watch_in_process=False,  # no apf_mission process here: its monitor is not awaited
    )
    setup = validate(config)  # a bad scenario or an existing bag: nothing starts
    if namespace.strip('/') and setup.scenario.is_fleet:
        # Each vehicle's nodes find their vehicle by their namespace: /<name> exactly.
        raise ValueError(
            f'namespace:={namespace}: a fleet runs each vehicle in a namespace of its own '
            '(/<vehicle name>); leave namespace empty'
        )
    actions = [LogInfo(msg=f'mission {setup.scenario.name}: {setup.scenario_path}')]
    # A large fleet under the LOCALHOST discovery range needs a wider discovery profile
    # (apf_common.dds); the nodes get it from their environment.
    profile = use_discovery_profile(len(setup.commands))
    actions.append(SetEnvironmentVariable(PROFILES_VARIABLE, profile))
    if record:
        actions.append(LogInfo(msg=f'recording to {setup.bag}'))
    monitors = []
    for key, command in setup.commands.items():
        params = dict(command.params)
        if node_of(key) == 'monitor':
            params['exit_on_verdict'] = True  # its exit ends the launch
        node = Node(
            package=command.package,
            executable=command.executable,
            namespace=_within(namespace, command.namespace),
            arguments=list(command.args),
            parameters=[params, *command.params_files] if params else command.params_files,
            remappings=list(command.remaps.items()),
            output='screen',
        )
        if node_of(key) == 'monitor':
            monitors.append((command.name, node))
        actions.append(node)
    verdicts = _Verdicts(len(monitors))
    actions += [
        RegisterEventHandler(OnProcessExit(target_action=node, on_exit=verdicts.handler(name)))
        for name, node in monitors
    ]
    return actions


def _within(outer: str, vehicle: str) -> str:
    """A node's namespace: a fleet's vehicle's, else the launch's (``namespace:=``)."""
    return vehicle or outer


class _Verdicts:
    """The monitors' exits (each at its vehicle's verdict): the launch ends at the last."""

    def __init__(self, monitors: int) -> None:
        self.waiting = monitors
        self.failed: list[str] = []

    def handler(self, name: str):
        return lambda event, context: self.on_exit(name, event.returncode)

    def on_exit(self, name: str, returncode: int):
        self.waiting -= 1
        if returncode != 0:
            self.failed.append(f'{name} exited with {returncode}')
        if self.waiting > 0:
            return None
        if not self.failed:
            return [
                LogInfo(msg='mission reached: shutting down'),
                EmitEvent(event=Shutdown(reason='mission reached')),
            ]
        # An exception ends the launch with a non-zero status (launch's own convention).
        raise RuntimeError(
            f'mission not reached ({"; ".join(self.failed)}): see the verdicts above'
        )


def generate_launch_description() -> LaunchDescription:
    declared = [
        DeclareLaunchArgument(name, default_value=default, description=text)
        for name, default, text in ARGUMENTS
    ]
    return LaunchDescription([*declared, OpaqueFunction(function=_nodes)])
