"""A parameter keeps its declared type (as ROS): a node refuses an integer for a double in
one line, and apf_mission's `-p controller:max_speed=2` is given to the node as 2.0."""

import pytest

from apf_common.params import typed_like
from apf_mission.mission import (
    MissionConfig,
    NodeParameterError,
    node_commands,
    scenario_file,
    validate,
)
from apf_mission.mission_cli import _as_declared
from apf_mission.mission_launch import check_commands
from quad_controller.controller_node import PARAMS as CONTROLLER_PARAMS


@pytest.mark.parametrize(
    ('node', 'name', 'value', 'expected'),
    [
        ('controller', 'max_speed', 2, 2.0),  # an integer for a double: converted
        ('sim', 'odom_rate', 100, 100.0),
        ('planner', 'replan_period', 1, 1.0),
        ('controller', 'max_speed', True, True),  # a bool is no number: the node refuses it
        ('controller', 'max_speed', 'fast', 'fast'),
        ('controller', 'max_speed', 2**60, 2**60),  # not exact as a double: left to refuse
        ('planner', 'method', 1, 1),  # an integer for a string: left to refuse
        ('controller', 'wait_for_plan', 1, 1),  # nor for a bool
        ('controller', 'no_such_parameter', 2, 2),  # unknown: the node names it
    ],
)
def test_the_runner_gives_a_double_where_the_node_declares_one(node, name, value, expected):
    got = _as_declared(node, name, value)
    assert got == expected and type(got) is type(expected)


def test_typed_like_leaves_what_it_cannot_convert_without_loss():
    assert typed_like(CONTROLLER_PARAMS, 'max_speed', -3) == -3.0
    assert typed_like(CONTROLLER_PARAMS, 'max_speed', None) is None
    assert typed_like((), 'max_speed', 2) == 2


def test_the_converted_value_passes_the_nodes_own_check_and_the_integer_does_not(tmp_path):
    converted = MissionConfig(
        bag=tmp_path / 'b.mcap',
        node_params={'controller': {'max_speed': _as_declared('controller', 'max_speed', 2)}},
    )
    commands = node_commands(converted, scenario_file(None), tmp_path / 'b.mcap')
    (result,) = check_commands([commands['controller']])
    assert (result.status, result.refusal) == (0, None)
    with pytest.raises(NodeParameterError) as err:
        validate(
            MissionConfig(bag=tmp_path / 'c.mcap', node_params={'controller': {'max_speed': 2}})
        )
    assert 'max_speed' in str(err.value) and 'write 2.0' in str(err.value)
    assert '\n' not in str(err.value)
