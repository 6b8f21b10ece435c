"""A node's command line read as rcl reads it: the same parameters for the same node as
rclpy gives it, the same refusals, each in one line; and run_node's check before ROS."""

from __future__ import annotations

import math

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node

from apf_common.node_main import check_command_line, run_node, stop_requested
from apf_common.params import ParameterError, ParamSpec, check_overrides
from apf_common.ros_args import (
    Override,
    RosArgsError,
    parse_node_arguments,
    scalar_value,
    section_pattern,
)

FILES = {
    'plain.yaml': 'quad_sim:\n  ros__parameters:\n    a: 1\n',
    'wildcards.yaml': (
        '/**:\n  ros__parameters:\n    a: 1\n'
        '/**/quad_sim:\n  ros__parameters:\n    b: 2.5\n'
        '/other:\n  ros__parameters:\n    c: 3\n'
    ),
    'namespaced.yaml': (
        '/uav1/quad_sim:\n  ros__parameters:\n    a: 1\n'
        '/uav1:\n  quad_sim:\n    ros__parameters:\n      b: two\n'
        '/*/quad_sim:\n  ros__parameters:\n    c: [1, 2]\n'
        '/uav1/*:\n  ros__parameters:\n    d: true\n'
        '/quad_sim:\n  ros__parameters:\n    e: 5\n'
        'uav1/quad_sim:\n  ros__parameters:\n    f: "6"\n'
    ),
    'grouped.yaml': 'quad_sim:\n  ros__parameters:\n    grp:\n      x: 1\n      y: [1.5, 2.0]\n',
    'empty.yaml': '',
    'comment.yaml': '# nothing\n',
    'no_parameters.yaml': 'quad_sim:\n  ros__parameters: {}\n',
    'typed.yaml': (
        'quad_sim:\n  ros__parameters:\n    a: 1e-3\n    b: .nan\n    c: yes\n    d: 0x10\n'
        '    e: ~\n    f: "1"\n    g: >-\n      folded\n      text\n'
    ),
    # refused by rcl too
    'mixed_list.yaml': 'quad_sim:\n  ros__parameters:\n    a: [1, "x"]\n',
    'value_first.yaml': 'quad_sim:\n  notros:\n    a: 1\n',
}

SAME_AS_RCLPY = [
    ['-p', 'a:=1', '-p', 'b:=1.5', '-p', 'c:=yes', '-p', 'd:=[1,2]', '-p', 'e:=nan'],
    ['-p', 'f:=1e-3', '-p', 'g:=.inf', '-p', 'h:=0x10', '-p', 'i:="1"', '-p', 'k:=1_000'],
    ['-p', 'l:=~', '-p', 'm:=null', '-p', 'n:=On', '-p', 'o:=017', '-p', 'p:=08', '-p', 'q:=+1'],
    ['-p', 'r:=-.5', '-p', 's:=-inf', '-p', 't:=0o17', '-p', 'u:=1e400', '-p', 'v:=1:2'],
    ['-p', 'w:=99999999999999999999', '-p', 'x:=[a,b]', '-p', 'y:=a:=b', '-p', 'z.z:=1'],
    ['-p', 'quad_sim:a:=1', '-p', 'other:b:=2'],
    ['-r', '__ns:=/uav1', '-p', 'quad_sim:a:=1'],
    ['--params-file', 'plain.yaml'],
    ['--params-file', 'wildcards.yaml'],
    ['-r', '__ns:=/uav1', '--params-file', 'wildcards.yaml'],
    ['-r', '__ns:=/uav1', '--params-file', 'namespaced.yaml'],
    ['--params-file', 'namespaced.yaml'],
    ['--params-file', 'grouped.yaml', '--params-file', 'typed.yaml'],
    ['--params-file', 'empty.yaml', '--params-file', 'comment.yaml'],
    ['--params-file', 'no_parameters.yaml'],
    ['-r', '__node:=foo', '--params-file', 'plain.yaml', '-p', 'z:=1'],
    ['-r', 'quad_sim:__node:=foo', '--params-file', 'plain.yaml'],
    ['-r', 'other:__node:=foo', '--params-file', 'plain.yaml'],
    ['-r', '__name:=foo', '-r', '__node:=bar', '-p', 'foo:a:=1', '-p', 'bar:b:=1'],
    ['-r', '__ns:=/a', '-r', '__ns:=/b', '-r', 'foo:=bar', '-r', '~/x:=/y'],
    ['--log-level', 'DEBUG', '--log-level', 'rcl:=warn', '--disable-stdout-logs', '-e', '/x'],
    ['-p', 'a:=1', '--', '--ros-args', '-p', 'b:=2'],
]

REFUSED_BY_BOTH = [
    ['-p'],
    ['-p', 'foo'],
    ['-p', 'j:='],
    ['-p', ':=1'],
    ['-p', '1a:=1'],
    ['-p', 'a.:=1'],
    ['-p', 'A-b:=1'],
    ['-p', 'a:=[1,1.5]'],
    ['-p', 'a:={a: 1}'],
    ['-p', 'a:="unterminated'],
    ['-p', '/uav1/quad_sim:b:=1'],
    ['--params-file', 'nonexistent.yaml'],
    ['--params-file', 'mixed_list.yaml'],
    ['--params-file', 'value_first.yaml'],
    ['-r', 'garbage'],
    ['-r', 'a:=1b'],
    ['-r', '__ns:=relative'],
    ['-r', '__ns:=/1a'],
    ['-r', '*:=b'],
    ['--log-level', 'warning'],
    ['--unknown'],
    ['--params-file'],
    ['-e', 'relative'],
]


def rclpy_reading(args: list[str], name: str = 'quad_sim') -> tuple[str, dict] | None:
    """(fully qualified name, parameter overrides) rclpy gives node ``name``; None when
    rclpy refuses the command line."""
    context = Context()
    try:
        rclpy.init(args=['node', '--ros-args', *args], context=context)
        node = Node(name, context=context)
    except Exception:
        context.try_shutdown()
        return None
    try:
        return node.get_fully_qualified_name(), {
            key: p.value for key, p in node._parameter_overrides.items()
        }
    finally:
        node.destroy_node()
        context.try_shutdown()


def our_reading(args: list[str], name: str = 'quad_sim') -> tuple[str, dict]:
    arguments = parse_node_arguments(['--ros-args', *args])
    node, namespace = arguments.identity(name)
    values = {o.name: o.value for o in arguments.overrides(name)}
    return namespace.rstrip('/') + '/' + node, values


def typed(value):
    """A value with its type, NaN equal to itself."""
    if isinstance(value, list):
        return ('list', tuple(typed(v) for v in value))
    if isinstance(value, float) and math.isnan(value):
        return ('float', 'nan')
    return (type(value).__name__, value)


@pytest.fixture
def files(tmp_path, monkeypatch):
    for name, text in FILES.items():
        (tmp_path / name).write_text(text)
    monkeypatch.chdir(tmp_path)


@pytest.mark.parametrize('args', SAME_AS_RCLPY, ids=lambda a: ' '.join(a)[:50])
def test_the_parameters_a_node_gets_are_rclpys(files, args):
    expected = rclpy_reading(args)
    assert expected is not None
    fqn, values = our_reading(args)
    assert fqn == expected[0]
    assert {k: typed(v) for k, v in values.items()} == {
        k: typed(v) for k, v in expected[1].items()
    }


@pytest.mark.parametrize('args', REFUSED_BY_BOTH, ids=lambda a: ' '.join(a)[:50])
def test_what_rclpy_refuses_is_refused_in_one_line(files, args):
    assert rclpy_reading(args) is None
    with pytest.raises(RosArgsError) as err:
        parse_node_arguments(['--ros-args', *args])
    assert '\n' not in str(err.value) and len(str(err.value)) < 300


@pytest.mark.parametrize(
    ('args', 'named'),
    [
        (['-p', 'a:=[]'], 'an empty list'),
        (['-p', 'a:=[1, [2]]'], 'only plain values'),
        (['--log-config-file', 'x.conf'], '--log-config-file'),
        (['-p', 'a:=&x 1'], None),
    ],
)
def test_what_rclpy_misreads_is_refused_too(files, args, named):
    """rclpy takes an empty list as a parameter that is not set, and keeps the last item
    of a nested list; both are refused here. An anchor alone is harmless."""
    if named is None:
        assert our_reading(args)[1] == {'a': 1}
        return
    with pytest.raises(RosArgsError, match=named):
        parse_node_arguments(['--ros-args', *args])


@pytest.mark.parametrize(
    ('text', 'reason'),
    [
        (bytes(range(256)) * 4, 'not UTF-8'),
        ('quad_sim:\n  ros__parameters:\n    ' + 'a: {' * 40 + '1' + '}' * 40 + '\n', 'nested'),
        ('quad_sim:\n  ros__parameters:\n    a: 1\n    a: 2\n', "duplicate key 'a'"),
        ('x: &a {ros__parameters: {b: 1}}\ny: *a\n', 'alias'),
        ('- quad_sim\n', 'a mapping of node names'),
        ('quad-sim:\n  ros__parameters:\n    a: 1\n', 'not a node name'),
        ('ros__parameters:\n  a: 1\n', 'outside a node section'),
        ('quad_sim:\n  ros__parameters: 3\n', 'not a mapping'),
        ('quad_sim:\n  ros__parameters:\n    a b: 1\n', 'not a parameter name'),
        ('quad_sim:\n  ros__parameters:\n    a: ' + 'x' * 20_000 + '\n', 'characters'),
    ],
)
def test_a_hostile_parameter_file_is_refused_naming_it(tmp_path, text, reason):
    path = tmp_path / 'params.yaml'
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(RosArgsError) as err:
        parse_node_arguments(['--ros-args', '--params-file', str(path)])
    message = str(err.value)
    assert message.startswith(f'--params-file {path}: ') and reason in message
    assert '\n' not in message and len(message) < 300


def test_arguments_outside_ros_args_are_the_programs_own():
    arguments = parse_node_arguments(['--check-params', '--ros-args', '-p', 'a:=1', '--', 'x'])
    assert arguments.own == ['--check-params', 'x']


@pytest.mark.parametrize(
    ('text', 'value'),
    [('true', True), ('off', False), ('017', 15), ('-0x1F', -31), ('08', 8.0), ('1.', 1.0)],
)
def test_scalars_are_typed_as_rcl_types_them(text, value):
    got = scalar_value(text)
    assert got == value and type(got) is type(value)
    assert scalar_value(text, quoted=True) == text


def test_section_patterns():
    assert section_pattern('/**').fullmatch('/uav1/quad_sim')
    assert section_pattern('/**/quad_sim').fullmatch('/quad_sim')
    assert section_pattern('/*/quad_sim').fullmatch('/uav1/quad_sim')
    assert not section_pattern('/*/quad_sim').fullmatch('/quad_sim')
    assert not section_pattern('/quad_sim').fullmatch('/uav1/quad_sim')


SPECS = (
    ParamSpec('max_speed', 1.0, 'a limit', min=0.05, max=20.0, unit='m/s'),
    ParamSpec('count', 3, 'how many', min=1, max=10),
    ParamSpec('method', 'verlet', 'a method', choices=('verlet', 'plain')),
    ParamSpec('enabled', True, 'a flag'),
)


@pytest.mark.parametrize(
    ('name', 'value', 'message'),
    [
        (
            'max_sped',
            1.0,
            "unknown parameter 'max_sped' (here): quad has no such parameter; "
            'did you mean max_speed?',
        ),
        ('max_speed', 'fast', "parameter max_speed must be a number, got 'fast' (here)"),
        ('max_speed', math.nan, 'parameter max_speed must be finite, got nan (here)'),
        ('max_speed', 50.0, 'parameter max_speed = 50.0 is out of range [0.05, 20.0] m/s'),
        ('count', 2.0, 'parameter count must be an integer, got 2.0 (here)'),
        ('count', True, 'parameter count must be an integer, got True (here)'),
        ('method', 'astar', 'parameter method must be one of verlet, plain'),
        ('method', 1, 'parameter method must be a string'),
        ('enabled', 1, 'parameter enabled must be true or false, got 1 (here)'),
        ('use_sim_time', 'abc', "parameter use_sim_time must be true or false, got 'abc'"),
    ],
)
def test_unknown_names_and_bad_values_are_refused(name, value, message):
    with pytest.raises(ParameterError) as err:
        check_overrides('quad', SPECS, [Override(name, value, 'here')])
    assert message in str(err.value)


def test_good_values_and_rclpys_own_parameters_pass():
    given = [
        Override('max_speed', 2.0, '-p'),
        Override('use_sim_time', True, '-p'),
        Override('start_type_description_service', False, '-p'),
        Override('enabled', False, '-p'),
    ]
    check_overrides('quad', SPECS, given)


def test_an_integer_for_a_double_is_refused_in_one_line_as_ros_does():
    with pytest.raises(ParameterError) as err:
        check_overrides('quad', SPECS, [Override('max_speed', 2, '-p')])
    assert str(err.value) == (
        'parameter max_speed must be a number with a decimal point (write 2.0: ROS keeps '
        'the type), got 2 (-p)'
    )


def test_a_shared_section_may_hold_other_nodes_parameters(tmp_path):
    """``/**`` (and any key ending in a wildcard) is for every node it matches: a name
    this node does not declare is another node's; its own parameters are checked."""
    path = tmp_path / 'p.yaml'
    path.write_text(
        '/**:\n  ros__parameters:\n    scenario_file: x.yaml\n    use_sim_time: true\n'
        '/*:\n  ros__parameters:\n    other_thing: 1\n'
    )
    check_command_line(['quad', '--ros-args', '--params-file', str(path)], 'quad', SPECS)
    path.write_text('/**:\n  ros__parameters:\n    use_sim_time: abc\n')
    with pytest.raises(ParameterError, match='use_sim_time must be true or false'):
        check_command_line(['quad', '--ros-args', '--params-file', str(path)], 'quad', SPECS)
    path.write_text('/**/quad:\n  ros__parameters:\n    scenario_file: x.yaml\n')
    with pytest.raises(ParameterError, match="unknown parameter 'scenario_file'"):
        check_command_line(['quad', '--ros-args', '--params-file', str(path)], 'quad', SPECS)
    with pytest.raises(ParameterError, match="unknown parameter 'scenario_file'"):
        check_command_line(['quad', '--ros-args', '-p', 'scenario_file:=x'], 'quad', SPECS)


def test_a_section_for_another_node_is_not_checked(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**/other:\n  ros__parameters:\n    anything: 1\n')
    arguments = check_command_line(
        ['quad', '--ros-args', '--params-file', str(path)], 'quad', SPECS
    )
    assert list(arguments.overrides('quad')) == []
    with pytest.raises(ParameterError, match='anything'):
        check_command_line(['other', '--ros-args', '--params-file', str(path)], 'other', SPECS)


def never_made() -> Node:
    raise AssertionError('the node must not be made')


@pytest.mark.parametrize(
    ('args', 'named'),
    [
        (['--ros-args', '-p'], '-p needs NAME:=VALUE'),
        (['--ros-args', '-p', 'nosuch:=1'], "unknown parameter 'nosuch'"),
        (['--ros-args', '-p', 'count:=11'], 'count = 11 is out of range'),
        (['--ros-args', '-r', 'garbage'], "-r 'garbage'"),
        (['--verbose'], "unknown argument '--verbose'"),
        (['--check-params', '--ros-args', '-p', 'use_sim_time:=abc'], 'use_sim_time'),
        # Several nodes in one process (apf_common.hosted_nodes): each --node's own values
        # are checked as the node's, and a malformed --node is refused by name.
        (['--node'], '--node needs a namespace after it'),
        (
            ['--node', 'uav1'],
            "--node needs a namespace after it (/NAME, letters, digits and _), not 'uav1'",
        ),
        (['--node', '/1uav'], '--node needs a namespace'),
        (['--node', '/uav1', '--node', '/uav1'], '--node /uav1 given twice'),
        (['--node', '/uav1', 'nosuch:=1'], "unknown parameter 'nosuch' (--node /uav1"),
        (['--node', '/uav1', '--node', '/uav2', 'count:=11'], 'count = 11 is out of range'),
        (['--node', '/uav1', 'count:='], 'no value after :='),
        (['--node', '/uav1', '9count:=1'], 'is not a parameter name'),
        (['count:=1', '--node', '/uav1'], "unknown argument 'count:=1'"),
        (['--node', '/uav1', '--ros-args', '-p', 'count:=11'], '/uav1/q'),
    ],
)
def test_run_node_refuses_before_ros_starts(capsys, args, named):
    code = run_node(never_made, 'quad_node', 'a node', SPECS, ['quad_node', *args], node_name='q')
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith('quad_node: ') and named in err
    assert err.count('\n') == 1 and 'Traceback' not in err


def test_check_params_checks_without_starting_ros(capsys):
    argv = ['quad_node', '--check-params', '--ros-args', '-p', 'count:=4']
    assert run_node(never_made, 'quad_node', 'a node', SPECS, argv, node_name='q') == 0
    assert capsys.readouterr().err == ''
    assert not stop_requested()
