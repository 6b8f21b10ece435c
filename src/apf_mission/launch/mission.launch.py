"""The mission on a ROS 2 install: the nodes ``apf_mission`` starts, with its parameters.

    ros2 launch apf_mission mission.launch.py [scenario:=FILE] [bag:=PATH]
        [record:=true|false] [namespace:=NS] [use_lockstep:=true|false] [rate:=FACTOR]

The simulator, planner, controller, mission monitor and (``record:=true``) recorder, with
the command lines of ``apf_mission.mission.node_commands`` (docs/mission.md). The
scenario is validated before anything starts. The launch ends by itself when the mission
monitor reaches its verdict (``mission/status``): exit status 0 when the goal was
reached, 1 when the vehicle collided or the mission timed out.
"""

from __future__ import annotations

from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    LogInfo,
    OpaqueFunction,
    RegisterEventHandler,
)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from apf_mission.mission import MissionConfig, validate

ARGUMENTS = (
    ('scenario', '', 'scenario YAML (docs/scenarios.md); empty: the paper scenario'),
    ('bag', '', 'MCAP bag to record to; empty: a new bag in bags/'),
    ('record', 'true', 'record every topic to the bag'),
    ('namespace', '', 'namespace of every node and topic (for example uav1)'),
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
    actions = [LogInfo(msg=f'mission {setup.scenario.name}: {setup.scenario_path}')]
    if record:
        actions.append(LogInfo(msg=f'recording to {setup.bag}'))
    monitor = None
    for key, command in setup.commands.items():
        params = dict(command.params)
        if key == 'monitor':
            params['exit_on_verdict'] = True  # its exit ends the launch
        node = Node(
            package=command.package,
            executable=command.executable,
            namespace=namespace,
            arguments=list(command.args),
            parameters=[params, *command.params_files] if params else command.params_files,
            remappings=list(command.remaps.items()),
            output='screen',
        )
        if key == 'monitor':
            monitor = node
        actions.append(node)
    actions.append(RegisterEventHandler(OnProcessExit(target_action=monitor, on_exit=_on_verdict)))
    return actions


def _on_verdict(event, _context):
    if event.returncode == 0:
        return [
            LogInfo(msg='mission reached: shutting down'),
            EmitEvent(event=Shutdown(reason='mission reached')),
        ]
    # An exception ends the launch with a non-zero status (launch's own convention).
    raise RuntimeError(
        f'mission not reached (mission_monitor exited with {event.returncode}): '
        'see its verdict above'
    )


def generate_launch_description() -> LaunchDescription:
    declared = [
        DeclareLaunchArgument(name, default_value=default, description=text)
        for name, default, text in ARGUMENTS
    ]
    return LaunchDescription([*declared, OpaqueFunction(function=_nodes)])
