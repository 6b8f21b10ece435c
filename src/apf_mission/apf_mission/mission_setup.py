"""Phase 1's checks that need the mission's configuration (:func:`apf_mission.mission.validate`
runs them): its numbers and node parameters, the bag's path, the files and command lines the
nodes will get, their clocks in parameter files, and each node's own check of the parameters
it is given. The checks of single values are :mod:`apf_mission.mission_checks`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from apf_bag.recorder import default_bag_path
from apf_common.ros_args import RosArgsError, read_params_file
from apf_common.safe_yaml import excerpt
from apf_common.untrusted import printable
from apf_mission.mission_checks import (
    NODE_NUMBERS,
    RUNNER_NUMBERS,
    MissionConfigError,
    check_argv,
    check_bag_path,
    check_inside,
    check_numbers,
    check_owned,
    check_path_name,
    check_regular_file,
)
from apf_mission.mission_commands import NODE_KEYS, node_of
from apf_mission.mission_config import MissionConfig
from apf_mission.mission_files import report_dir_for
from apf_mission.mission_launch import (
    NodeCommand,
    check_commands,
)
from apf_world.scenario import Scenario, embedded_scenario_path
from quad_model.vehicle import VehicleParamsError, load_vehicle_params


def scenario_file(path: str | Path | None) -> str:
    """The file every node but the recorder gets: the given one or the embedded one."""
    if path is not None and str(path) != '':
        return str(Path(path).resolve())
    return str(embedded_scenario_path().resolve())


def check_config(config: MissionConfig) -> None:
    """The configuration's own numbers and node parameters (before any file is read):
    :class:`MissionConfigError` for a number out of its range or a parameter the mission
    sets itself (``node_params``)."""
    default = MissionConfig()
    values, defaults = {}, {}
    for option in (*NODE_NUMBERS, *RUNNER_NUMBERS):
        values[option] = _option(config, option)
        defaults[option] = _option(default, option)
    check_numbers(values, defaults)
    for node, params in config.node_params.items():
        check_owned('node_params', node, params, 'node_params')


def _option(config: MissionConfig, option: str) -> Any:
    """The value of a (dotted) MissionConfig option: ``limits.sim_time``."""
    value: Any = config
    for part in option.split('.'):
        value = getattr(value, part)
    return value


def mission_bag_path(config: MissionConfig, scenario: Scenario) -> Path:
    """The bag: the given one, else a new one in the bag folder named after the scenario
    (``apf_bag.recorder.default_bag_path``), which must stay inside that folder; either
    must be a name the mission can write with its report folder beside it
    (:func:`apf_mission.mission_checks.check_bag_path`)."""
    if config.bag is not None:
        bag = Path(config.bag)
        check_bag_path(bag, 'bag')
        return bag
    folder = Path(config.bag_directory)
    check_path_name(folder, 'bag folder')
    try:
        bag = default_bag_path(scenario.name, folder, taken=lambda p: report_dir_for(p).exists())
    except (ValueError, OSError) as err:
        raise MissionConfigError(
            f'scenario name {printable(repr(scenario.name))}: cannot name the bag after it: '
            f'{printable(str(getattr(err, "strerror", None) or err))}',
            'bag',
        ) from None
    check_inside(bag, folder)
    check_bag_path(bag, 'bag')
    return bag


def check_command_files(config: MissionConfig, commands: dict[str, NodeCommand]) -> None:
    """Every command line without a control character, every parameter file a regular
    file, and every vehicle file a node will read (the mission's, a fleet vehicle's, one
    given as a node parameter) loaded as the nodes will (``quad_model``'s loader), once
    ``stat`` said it is a regular file: :class:`MissionConfigError` for the first one
    that is not."""
    for command in commands.values():
        check_argv(command.name, command.argv(command.executable))
    for path in dict.fromkeys(config.params_files):
        check_regular_file(str(path), 'params file')
    check_file_clocks(config, commands)
    vehicle_files: dict[str, str] = {}
    for command in commands.values():
        for name, params in command.node_params().items():
            path = params.get('vehicle_file')
            if isinstance(path, str) and path:
                vehicle_files.setdefault(path, f'vehicle_file of {name}')
    for path, what in vehicle_files.items():
        check_regular_file(path, what)
        try:
            load_vehicle_params(path)
        except VehicleParamsError as err:
            raise MissionConfigError(f'{what}: {printable(str(err))}', 'vehicle_file') from None


def check_file_clocks(config: MissionConfig, commands: dict[str, NodeCommand]) -> None:
    """Refuse a parameter file that gives a node another ``use_sim_time`` than the
    mission does (the lockstep depends on it; rclpy refuses to change it later): the
    value of the last section naming that node, else of the last one for every node
    (``/**``). A file the nodes will refuse anyway is left to them
    (:func:`check_node_parameters`)."""
    try:
        sections = [s for path in config.params_files for s in read_params_file(str(path))]
    except RosArgsError:
        return
    for key, command in commands.items():
        if key == 'recorder':
            continue
        for node, params in command.node_params().items():
            _check_file_clock(sections, command.namespace, node, params)


def _check_file_clock(sections: list, namespace: str, node: str, params: dict) -> None:
    """:func:`check_file_clocks` for node ``node`` (its graph name) of a command."""
    fqn = f'{namespace.rstrip("/")}/{node}' if namespace else f'/{node}'
    given = [s for s in sections if 'use_sim_time' in s.params and s.applies_to(fqn)]
    chosen = [s for s in given if not s.shared][-1:] or given[-1:]
    mission_value = params.get('use_sim_time', False)
    if chosen and chosen[0].params['use_sim_time'] != mission_value:
        value = chosen[0].params['use_sim_time']
        raise MissionConfigError(
            f'{printable(chosen[0].source)}: use_sim_time {excerpt(value)} for '
            f'{node}, which the mission runs with use_sim_time {mission_value} '
            '(set by the mission itself: the lockstep needs each node on the clock the '
            'mission gives it)'
        )


class NodeParameterError(ValueError):
    """A node refuses the parameters the mission would start it with (its one line)."""


def check_node_parameters(
    config: MissionConfig, commands: dict[str, NodeCommand], scenario: Scenario | None = None
) -> None:
    """Phase 1, the nodes' part: every node given parameters by the user (``node_params``,
    ``params_files``, a fleet's vehicle ``parameters`` in ``scenario``) checks its whole
    command line against its own parameter table
    (:func:`apf_mission.mission_launch.check_commands`), before anything starts. Raises
    :class:`NodeParameterError` with the first refusal; the mission's own parameters,
    alone, are known good (tests keep them so) and cost no check."""
    keys = set(config.node_params) | (set(NODE_KEYS) if config.params_files else set())
    own = {
        node
        for spec in (scenario.vehicles if scenario is not None else ())
        for node in spec.parameters
    }
    chosen = [cmd for key, cmd in commands.items() if node_of(key) in keys or key in own]
    if not chosen:
        return
    for result in check_commands(chosen):
        if result.refusal is not None:
            raise NodeParameterError(result.refusal)
