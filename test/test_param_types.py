"""A parameter keeps its declared type (as ROS): a node refuses an integer for a double in
one line, and apf_mission's `-p controller:max_speed=2` is given to the node as 2.0: the
runner asks the node for its parameter types (`--param-types`)."""

import json
import subprocess

import pytest

from apf_mission.mission import (
    MissionConfig,
    NodeParameterError,
    node_commands,
    scenario_file,
    validate,
)
from apf_mission.mission_cli import NODE_EXECUTABLES, as_declared
from apf_mission.mission_launch import check_commands, declared_types, find_executable
from quad_controller.controller_node import PARAMS as CONTROLLER_PARAMS


def test_a_node_says_the_type_of_each_parameter_and_starts_nothing():
    exe = find_executable('quad_controller', 'quad_controller_node')
    result = subprocess.run([exe, '--param-types'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and result.stderr == ''
    types = json.loads(result.stdout)
    assert types == {spec.name: type(spec.default).__name__ for spec in CONTROLLER_PARAMS}
    assert types['max_speed'] == 'float' and types['max_plan_waypoints'] == 'int'
    assert types['wait_for_plan'] == 'bool'


def test_the_runner_gives_each_integer_the_type_its_node_declares():
    given = {
        'controller': {
            'max_speed': 2,  # a double: 2.0
            'max_plan_waypoints': 5000,  # an integer: kept
            'max_acceleration': 2**60,  # not exact as a double: left for the node to refuse
            'wait_for_plan': True,  # a bool is no integer here
            'no_such_parameter': 3,  # the node names it at its check
        },
        'planner': {'method': 'plain'},  # no integer: the node is not asked
    }
    got = as_declared(given)['controller']
    assert got['max_speed'] == 2.0 and type(got['max_speed']) is float
    assert type(got['max_plan_waypoints']) is int and type(got['max_acceleration']) is int
    assert got['wait_for_plan'] is True and type(got['no_such_parameter']) is int
    assert set(NODE_EXECUTABLES) == {'planner', 'sim', 'controller'}


def test_a_node_that_cannot_say_gives_no_types():
    assert declared_types('apf_bag', 'apf_record') == {}  # no such flag: refused, status 2


def test_the_converted_value_passes_the_nodes_own_check_and_the_integer_does_not(tmp_path):
    params = as_declared({'controller': {'max_speed': 2}})
    converted = MissionConfig(bag=tmp_path / 'b.mcap', node_params=params)
    commands = node_commands(converted, scenario_file(None), tmp_path / 'b.mcap')
    assert 'max_speed:=2.0' in commands['controller'].argv('quad_controller_node')
    (result,) = check_commands([commands['controller']])
    assert (result.status, result.refusal) == (0, None)
    with pytest.raises(NodeParameterError) as err:
        validate(
            MissionConfig(bag=tmp_path / 'c.mcap', node_params={'controller': {'max_speed': 2}})
        )
    assert 'max_speed' in str(err.value) and 'write 2.0' in str(err.value)
    assert '\n' not in str(err.value)
