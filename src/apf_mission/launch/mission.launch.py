"""The mission on a ROS 2 install: the nodes ``apf_mission`` starts, with its parameters.

    ros2 launch apf_mission mission.launch.py [scenario:=FILE] [bag:=PATH]
        [record:=true|false] [namespace:=NS] [use_lockstep:=true|false] [rate:=FACTOR]

The simulator, planner, controller, mission monitor and (``record:=true``) recorder, with
the command lines of ``apf_mission.mission_commands.node_commands`` (docs/mission.md). The
arguments and the scenario are checked before anything starts (a refusal: one line, exit
status 2). A fleet's scenario (``vehicles:``) starts one simulator and one process per
other role (planners, controllers, mission monitors), each hosting every vehicle's node
of its role in the vehicle's namespace (``--node /NAME``).

Every node is needed: what ends the launch, with which exit status and which one line, is
decided by :class:`apf_mission.launch_judge.LaunchJudge` (``apf_mission``'s statuses):
every monitor's verdict (0 when every vehicle reached its goal, 1 when one collided or
timed out), any node's exit before that (3; 2 when it refused its parameters), a monitor's
``failed`` verdict (sim time stopped while flying: 3), a Ctrl-C (130). ``launch`` itself
exits 0 or 1 only, so the decided status is given at the process's exit (an ``atexit``
hook, after ``launch`` has stopped every node).
"""

from __future__ import annotations

import atexit
import logging
import os
import sys

from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    LogInfo,
    OpaqueFunction,
    RegisterEventHandler,
    SetEnvironmentVariable,
)
from launch.event_handlers import OnProcessExit, OnProcessIO, OnShutdown
from launch.events import Shutdown
from launch.logging import get_logger
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from apf_bag.bag_writer import BagError
from apf_common.dds import PROFILES_VARIABLE, use_discovery_profile
from apf_common.node_main import LAUNCHER_VARIABLE
from apf_mission.launch_judge import EXIT_BAD_INPUT, LaunchEnd, LaunchJudge, read_arguments
from apf_mission.mission import MissionConfig, node_of, validate
from apf_mission.mission_checks import DOMAIN_VARIABLE

ARGUMENTS = (
    ('scenario', '', 'scenario YAML (docs/scenarios.md); empty: the paper scenario'),
    ('bag', '', 'MCAP bag to record to; empty: a new bag in bags/'),
    ('record', 'true', 'record every topic to the bag'),
    ('namespace', '', 'namespace of every node and topic (for example uav1; not for a fleet)'),
    ('use_lockstep', 'true', 'advance sim time only when the control command arrived'),
    ('rate', '0.0', 'sim seconds per wall second; 0: as fast as the machine allows'),
)
LOGGER = 'apf_mission'


class _Ending:
    """How this launch ends: the judge's decision, given as the process's exit status."""

    def __init__(self) -> None:
        self.judge: LaunchJudge | None = None
        self.refusal: LaunchEnd | None = None
        self.armed = False

    def arm(self) -> None:
        """Give the decided status at the process's exit (once, for a real launch)."""
        if not self.armed:
            self.armed = True
            atexit.register(self.exit)

    def status(self) -> int:
        if self.refusal is not None:
            return self.refusal.status
        return 0 if self.judge is None else self.judge.exit_status()

    def exit(self) -> None:
        """At the interpreter's exit (``launch`` has stopped every node): a status other
        than 0 replaces ``launch``'s own (0, or 1 after an error of its own)."""
        status = self.status()
        if status == 0:
            return
        logging.shutdown()
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        os._exit(status)


_ENDING = _Ending()


def _nodes(context):
    try:
        return _start(context)
    except (ValueError, OSError, BagError) as err:  # nothing started
        end = LaunchEnd(EXIT_BAD_INPUT, f'mission.launch.py: {err}')
        _ENDING.refusal = end
        get_logger(LOGGER).error(end.line)
        return [EmitEvent(event=Shutdown(reason=end.line))]


def _start(context):
    text = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
    arguments = read_arguments(text)
    namespace = text['namespace']
    config = MissionConfig(
        scenario_path=text['scenario'] or None,
        bag=text['bag'] or None,
        record=arguments.record,
        lockstep=arguments.lockstep,
        real_time_factor=arguments.rate,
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
    # `ros2 launch` dies at once of a SIGTERM (launch's own handling): its nodes stop then.
    actions.append(SetEnvironmentVariable(LAUNCHER_VARIABLE, str(os.getpid())))
    # The domain as rcl reads it (validate refused a malformed one): ' 7' reaches the nodes
    # as '7', which rcl takes.
    actions.append(SetEnvironmentVariable(DOMAIN_VARIABLE, str(setup.domain_id)))
    if arguments.record:
        actions.append(LogInfo(msg=f'recording to {setup.bag}'))
    commands = setup.commands
    monitors = [c.name for key, c in commands.items() if node_of(key) == 'monitor']
    vehicles = max(1, len(setup.scenario.vehicles))
    judge = LaunchJudge({c.name: c.executable for c in commands.values()}, monitors, vehicles)
    _ENDING.judge = judge
    for command in commands.values():
        params = dict(command.params)
        if command.name in monitors:
            params['exit_on_verdict'] = True  # its exit ends the launch
        node = Node(
            package=command.package,
            executable=command.executable,
            namespace=_within(namespace, command.namespace),
            arguments=command.own_args(),
            parameters=[params, *command.params_files] if params else command.params_files,
            remappings=list(command.remaps.items()),
            output='screen',
        )
        actions += [node, *_watch(judge, command.name, node)]
    actions.append(RegisterEventHandler(OnShutdown(on_shutdown=_on_shutdown(judge))))
    return actions


def _within(outer: str, vehicle: str) -> str | None:
    """A node's namespace: a fleet's vehicle's, else the launch's (``namespace:=``).

    None when there is neither: launch_ros turns an empty namespace into ``-r __ns:=/``,
    a remap of the whole process that would override every hosted node's ``--node``.
    """
    return vehicle or outer or None


def _watch(judge: LaunchJudge, name: str, node: Node) -> list[RegisterEventHandler]:
    """The handlers that tell ``judge`` of the node's output and exit."""

    def output(event) -> None:
        judge.on_output(name, event.text)

    def exited(event, _context):
        return _end(judge.on_exit(name, event.returncode))

    return [
        RegisterEventHandler(OnProcessIO(target_action=node, on_stdout=output, on_stderr=output)),
        RegisterEventHandler(OnProcessExit(target_action=node, on_exit=exited)),
    ]


def _on_shutdown(judge: LaunchJudge):
    def handler(event, _context) -> None:
        if getattr(event, 'due_to_sigint', False):
            _end(judge.on_interrupt('SIGINT (Ctrl-C)'), shutdown=False)

    return handler


def _end(end: LaunchEnd | None, shutdown: bool = True):
    """The judge's end, if it decided one: its line, then (``shutdown``) stop every node."""
    if end is None:
        return None
    logger = get_logger(LOGGER)
    (logger.info if end.status == 0 else logger.error)(end.line)
    return [EmitEvent(event=Shutdown(reason=end.line))] if shutdown else None


def generate_launch_description() -> LaunchDescription:
    declared = [
        DeclareLaunchArgument(name, default_value=default, description=text)
        for name, default, text in ARGUMENTS
    ]
    _ENDING.arm()
    return LaunchDescription([*declared, OpaqueFunction(function=_nodes)])
