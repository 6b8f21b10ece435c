"""Declared parameters: ranges, choices and types are enforced at start-up and at run time."""

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from apf_common.node_main import wants_help
from apf_common.params import ParameterError, ParamSpec, declare_parameters, format_help

SPECS = (
    ParamSpec('rate', 100.0, 'loop rate', min=1.0, max=1000.0, unit='Hz'),
    ParamSpec('count', 3, 'how many', min=1, max=10),
    ParamSpec('method', 'verlet', 'planner method', choices=('verlet', 'plain')),
    ParamSpec('enabled', True, 'a flag'),
)


@pytest.fixture
def context():
    ctx = Context()
    yield ctx
    ctx.try_shutdown()


def make_node(context, overrides):
    args = ['--ros-args'] + [a for k, v in overrides.items() for a in ('-p', f'{k}:={v}')]
    rclpy.init(args=args, context=context)
    return Node('params_under_test', context=context)


def test_defaults_are_declared_with_descriptions_and_ranges(context):
    node = make_node(context, {})
    values = declare_parameters(node, SPECS)
    assert values == {'rate': 100.0, 'count': 3, 'method': 'verlet', 'enabled': True}
    descriptor = node.describe_parameter('rate')
    assert 'loop rate' in descriptor.description and 'Hz' in descriptor.description
    assert descriptor.floating_point_range[0].from_value == 1.0
    assert node.describe_parameter('count').integer_range[0].to_value == 10
    assert 'verlet' in node.describe_parameter('method').additional_constraints
    node.destroy_node()


def test_integer_given_for_a_float_parameter_is_accepted_as_float(context):
    node = make_node(context, {'rate': 50})
    values = declare_parameters(node, SPECS)
    assert values['rate'] == 50.0 and isinstance(values['rate'], float)
    node.destroy_node()


@pytest.mark.parametrize(
    ('overrides', 'expected'),
    [
        ({'rate': 5000.0}, 'rate'),
        ({'rate': 'fast'}, 'rate'),
        ({'count': 0}, 'count'),
        ({'count': 2.5}, 'count'),
        ({'method': 'astar'}, 'method'),
        ({'enabled': 3}, 'enabled'),
    ],
)
def test_bad_start_up_values_are_refused_naming_the_parameter(context, overrides, expected):
    node = make_node(context, overrides)
    with pytest.raises(ParameterError, match=expected):
        declare_parameters(node, SPECS)
    node.destroy_node()


def test_bad_values_at_run_time_are_refused_and_the_old_value_kept(context):
    node = make_node(context, {})
    declare_parameters(node, SPECS)
    results = node.set_parameters(
        [
            Parameter('rate', value=0.5),
            Parameter('method', value='astar'),
            Parameter('rate', value=float('nan')),
        ]
    )
    assert [r.successful for r in results] == [False, False, False]
    assert 'out of range' in results[0].reason or 'range' in results[0].reason.lower()
    assert 'astar' in results[1].reason
    assert node.get_parameter('rate').value == 100.0
    assert node.get_parameter('method').value == 'verlet'
    ok = node.set_parameters([Parameter('rate', value=200.0)])
    assert ok[0].successful and node.get_parameter('rate').value == 200.0
    node.destroy_node()


def test_help_lists_every_parameter_with_its_limits():
    text = format_help('demo_node', 'Does a demo.', SPECS)
    assert text.startswith('usage: demo_node')
    for spec in SPECS:
        assert spec.name in text and spec.description in text
    assert 'range [1.0, 1000.0]' in text and 'one of verlet|plain' in text


def test_help_flag_only_counts_before_ros_args():
    assert wants_help(['x', '--help'])
    assert wants_help(['x', '-h', '--ros-args'])
    assert not wants_help(['x', '--ros-args', '-p', 'a:=1', '--help'])
    assert not wants_help(['x'])
