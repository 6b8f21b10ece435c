"""What the mission refuses before anything starts (apf_mission.mission_checks, through
validate): each refusal is one line, nothing is started and nothing is left behind.

Hostile cases: ROS_DOMAIN_ID as rcl would misread it, numbers near the float limits, the
parameters the mission sets itself, vehicle and parameter files that are special files,
control characters and NUL in names, paths and parameter values, bag names too long or
outside their folder."""

from __future__ import annotations

import io
import math
import os
import tempfile
from dataclasses import replace
from pathlib import Path

import pytest
import yaml

from apf_bag.recorder import default_bag_path
from apf_mission import mission_setup as mission_module
from apf_mission.mission import (
    MissionConfig,
    MissionConflictError,
    domain_lock,
    mission_bag_path,
    node_commands,
    scenario_file,
    validate,
)
from apf_mission.mission_checks import (
    NODE_NUMBERS,
    OWNED_PARAMS,
    MissionConfigError,
    node_spec,
    printable,
    ros_domain_id,
)
from apf_mission.mission_commands import MISSION_DEFAULTS, RECORDED_STREAM_RATE
from apf_mission.mission_core import GoalCriteria, Limits
from apf_mission.mission_printer import Printer as _Printer
from apf_world.scenario import ScenarioError, paper_scenario

FILE_REFUSALS = (MissionConfigError, ScenarioError)

FLEET = {
    'name': 'swap',
    'field': {'size': [14.0, 6.0]},
    'altitude': 1.0,
    'vehicles': [
        {'name': 'uav1', 'start': [0.98, 5.26], 'goal': [12.02, 2.4]},
        {'name': 'uav2', 'start': [12.02, 2.4], 'goal': [0.98, 5.26]},
    ],
}


def refused(config: MissionConfig, *named: str, errors=MissionConfigError) -> str:
    """validate(config) refuses it in one line naming ``named``; nothing is left behind."""
    with pytest.raises(errors) as err:
        validate(config)
    line = str(err.value)
    assert '\n' not in line and len(line) < 400, line
    for what in named:
        assert what in line, f'{what!r} not named in: {line}'
    assert not any(ch in line for ch in '\x00\x1b\x07'), repr(line)
    return line


@pytest.fixture
def bag(tmp_path) -> Path:
    return tmp_path / 'bags' / 'b.mcap'


@pytest.fixture(autouse=True)
def nothing_left(tmp_path):
    yield
    assert not (tmp_path / 'bags').exists(), 'a refused mission made its bag folder'


# -- ROS_DOMAIN_ID ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ('text', 'domain'),
    [('', 0), ('0', 0), ('7', 7), (' 7', 7), ('7 ', 7), ('\t88\n', 88), ('232', 232)],
)
def test_the_domain_is_the_number_rcl_reads(text, domain):
    assert ros_domain_id({'ROS_DOMAIN_ID': text}) == domain
    assert ros_domain_id({}) == 0


@pytest.mark.parametrize(
    'text',
    [
        'abc', ' ', '-1', '+7', '999999', '99999999999999999999999', '233', '0x10', '010',
        '1e3', '7abc', '7.0', '1_0', '0 ', '7\x00', '\x1b[2J', '\u0663', '7 8',
    ],
)  # fmt: skip
def test_a_domain_rcl_would_misread_or_refuse_is_refused_in_one_line(text):
    with pytest.raises(MissionConfigError) as err:
        ros_domain_id({'ROS_DOMAIN_ID': text})
    line = str(err.value)
    assert line.startswith('ROS_DOMAIN_ID=') and '\n' not in line
    assert '\x00' not in line and '\x1b' not in line


def test_validate_refuses_a_malformed_domain_and_starts_nothing(bag, monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', 'abc')
    refused(MissionConfig(bag=bag), 'ROS_DOMAIN_ID', "'abc'")
    monkeypatch.setenv('ROS_DOMAIN_ID', ' 42 ')
    assert validate(MissionConfig(bag=bag, record=False)).domain_id == 42


def test_the_domain_lock_is_keyed_on_the_number(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, 'tempdir', str(tmp_path))
    first = domain_lock(ros_domain_id({'ROS_DOMAIN_ID': '88'}))
    try:
        with pytest.raises(MissionConflictError, match='ROS_DOMAIN_ID=88'):
            domain_lock(ros_domain_id({'ROS_DOMAIN_ID': '88 '}))
        domain_lock(89).close()  # another domain is free
    finally:
        first.close()
    domain_lock(88).close()  # released with its handle


def test_a_lock_file_that_cannot_be_opened_is_a_conflict_not_a_traceback(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, 'tempdir', str(tmp_path))
    (tmp_path / 'apf_mission-domain-5.lock').mkdir()  # in the way, as another user's
    with pytest.raises(MissionConflictError, match='cannot take the lock of ROS_DOMAIN_ID=5'):
        domain_lock(5)


# -- numbers ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ('change', 'named'),
    [
        ({'control_rate': 5000.0}, ('control_rate', 'odom_rate', '1000')),
        ({'control_rate': 0.5}, ('control_rate',)),
        ({'control_rate': math.nan}, ('control_rate',)),
        ({'control_rate': True}, ('control_rate', 'expected a number')),
        ({'control_rate': '50'}, ('control_rate', 'expected a number')),
        ({'real_time_factor': 1e9}, ('real_time_factor',)),
        ({'real_time_factor': -1.0}, ('real_time_factor',)),
        ({'real_time_factor': math.inf}, ('real_time_factor',)),
        ({'limits': Limits(sim_time=1e300)}, ('limits.sim_time', 'sim_time_limit')),
        ({'limits': Limits(sim_time=-5.0)}, ('limits.sim_time',)),
        ({'limits': Limits(wall_time=math.inf)}, ('limits.wall_time',)),
        ({'limits': Limits(startup=math.nan)}, ('limits.startup',)),
        ({'limits': Limits(stall=0.0)}, ('limits.stall',)),
        ({'criteria': GoalCriteria(hold_time=1e6)}, ('criteria.hold_time', 'hold_time')),
        ({'criteria': GoalCriteria(tolerance=1e-300)}, ('criteria.tolerance', 'goal_tolerance')),
        ({'criteria': GoalCriteria(hold_speed=1e308)}, ('criteria.hold_speed', 'hold_speed')),
        ({'stop_grace': -1.0}, ('stop_grace',)),
        ({'stop_grace': 1e12}, ('stop_grace',)),
        ({'graph_wait': 1e9}, ('graph_wait',)),
    ],
)
def test_a_number_out_of_its_range_is_refused_before_anything_starts(bag, change, named):
    refused(MissionConfig(bag=bag, **change), *named)


def test_the_numbers_keep_the_ranges_of_the_parameters_they_become():
    for option, targets in NODE_NUMBERS.items():
        for _node, module, name in targets:
            spec = node_spec(module, name)  # each parameter exists, with a range
            assert spec.min is not None and spec.max is not None, (option, name)
    defaults = node_commands(MissionConfig(), scenario_file(None), Path('b.mcap'))
    assert defaults['sim'].params['odom_rate'] == MissionConfig().control_rate


def test_numbers_at_the_ends_of_their_ranges_are_taken(bag):
    config = MissionConfig(
        bag=bag,
        record=False,
        control_rate=1000.0,
        real_time_factor=1000.0,
        limits=Limits(sim_time=1e6, wall_time=0.1),
        criteria=GoalCriteria(tolerance=100.0, hold_speed=0.001, hold_time=0.0),
        stop_grace=0.0,
    )
    assert validate(config).commands['controller'].params['control_rate'] == 1000.0


# -- the parameters the mission sets ------------------------------------------------------


@pytest.mark.parametrize(
    ('node', 'name', 'value'),
    [
        ('controller', 'use_sim_time', False),
        ('planner', 'use_sim_time', False),
        ('sim', 'use_sim_time', True),
        ('controller', 'control_rate', 40.0),
        ('sim', 'odom_rate', 100.0),
        ('sim', 'lockstep', False),
        ('sim', 'start_gate', ''),
        ('sim', 'real_time_factor', 1.0),
        ('planner', 'scenario_file', '/etc/passwd'),
        ('controller', 'vehicle_file', '/dev/zero'),
        ('monitor', 'exit_on_verdict', True),
    ],
)
def test_a_parameter_the_mission_sets_is_refused_in_node_params(bag, node, name, value):
    line = refused(MissionConfig(bag=bag, node_params={node: {name: value}}), f'{node}:{name}')
    assert 'set by the mission itself' in line


def test_node_params_for_a_node_the_mission_does_not_have_are_refused(bag):
    refused(MissionConfig(bag=bag, node_params={'recorder': {'x': 1}}), "'recorder'")


def test_every_parameter_the_mission_sets_is_one_it_owns_or_a_vehicle_s_criterion():
    config = MissionConfig(vehicle_file='/v.yaml')
    commands = node_commands(config, scenario_file(None), Path('b.mcap'))
    criteria = {'goal_tolerance', 'hold_speed', 'hold_time', 'sim_time_limit', 'wall_time_limit'}
    for key, command in commands.items():
        if key == 'recorder':
            continue
        given = set(command.params) - criteria - set(MISSION_DEFAULTS.get(key, {}))
        assert given <= set(OWNED_PARAMS[key]), (key, given - set(OWNED_PARAMS[key]))
    # The mission's defaults are the user's to override, not the mission's to refuse.
    config = MissionConfig(node_params={'controller': {'reference_rate': 50.0}})
    commands = node_commands(config, scenario_file(None), Path('b.mcap'))
    assert commands['controller'].params['reference_rate'] == 50.0
    assert commands['sim'].params['rotor_speeds_rate'] == RECORDED_STREAM_RATE


def test_a_fleet_vehicle_s_parameters_may_not_set_what_the_mission_sets(tmp_path, bag):
    fleet = {**FLEET, 'vehicles': [dict(FLEET['vehicles'][0]), FLEET['vehicles'][1]]}
    fleet['vehicles'][0]['parameters'] = {'controller': {'use_sim_time': False}}
    path = tmp_path / 'fleet.yaml'
    path.write_text(yaml.safe_dump(fleet))
    refused(MissionConfig(scenario_path=path, bag=bag), 'vehicles[0] (uav1)', 'use_sim_time')
    # Its monitor's own goal criteria are the vehicle's to set.
    fleet['vehicles'][0]['parameters'] = {'monitor': {'hold_time': 2.0}}
    path.write_text(yaml.safe_dump(fleet))
    setup = validate(MissionConfig(scenario_path=path, bag=bag, record=False))
    assert setup.commands['monitor'].node_params()['uav1/mission_monitor']['hold_time'] == 2.0


# -- vehicle and parameter files ----------------------------------------------------------


def special_files(tmp_path: Path) -> dict[str, tuple[str, str]]:
    """name -> (path, what the refusal names)."""
    fifo = tmp_path / 'fifo.yaml'
    os.mkfifo(fifo)  # no writer: opening it for reading would block
    loop = tmp_path / 'loop.yaml'
    loop.symlink_to(loop)
    big = tmp_path / 'big.yaml'
    with open(big, 'wb') as f:
        f.truncate(10 * 1024 * 1024)
    binary = tmp_path / 'binary.yaml'
    binary.write_bytes(bytes(range(256)) * 4)
    return {
        '/dev/zero': ('/dev/zero', 'character device'),
        'a FIFO': (str(fifo), 'FIFO'),
        'a directory': (str(tmp_path), 'directory'),
        'a symlink loop': (str(loop), 'symbolic links'),
        '10 MB': (str(big), 'larger than'),
        'binary': (str(binary), 'UTF-8'),
        '/etc/passwd': ('/etc/passwd', '/etc/passwd'),
        'missing': (str(tmp_path / 'missing.yaml'), 'No such file'),
        'a NUL in its name': (str(tmp_path / 'v\x00.yaml'), 'control character'),
    }


def test_a_mission_vehicle_file_that_is_not_a_vehicle_file_is_refused(tmp_path, bag):
    for name, (path, named) in special_files(tmp_path).items():
        line = refused(MissionConfig(bag=bag, vehicle_file=path), 'vehicle_file', named)
        assert 'quad_sim' in line, name  # the first node that reads it


def test_a_fleet_vehicle_s_vehicle_file_is_loaded_before_anything_starts(tmp_path, bag):
    files = special_files(tmp_path)
    fleet = {**FLEET, 'vehicles': [dict(FLEET['vehicles'][0]), FLEET['vehicles'][1]]}
    path = tmp_path / 'fleet.yaml'
    for name in ('/dev/zero', 'a FIFO', 'a directory', '/etc/passwd', 'missing', 'binary'):
        vehicle_file, named = files[name]
        fleet['vehicles'][0]['vehicle_file'] = vehicle_file
        path.write_text(yaml.safe_dump(fleet))
        # The scenario loader may refuse it first (its own check of the file name).
        refused(MissionConfig(scenario_path=path, bag=bag), named, errors=FILE_REFUSALS)
    (tmp_path / 'heavy.yaml').write_text('mass: 1.0\n')
    fleet['vehicles'][0]['vehicle_file'] = 'heavy.yaml'
    path.write_text(yaml.safe_dump(fleet))
    setup = validate(MissionConfig(scenario_path=path, bag=bag, record=False))
    assert setup.commands['controller'].node_params()['uav1/quad_controller'][
        'vehicle_file'
    ] == str(tmp_path / 'heavy.yaml')


def test_a_parameter_file_that_is_a_special_file_is_refused_by_type(tmp_path, bag):
    files = special_files(tmp_path)
    for name in ('/dev/zero', 'a FIFO', 'a directory', 'a symlink loop', 'missing', '10 MB'):
        path, named = files[name]
        refused(MissionConfig(bag=bag, params_files=[path]), 'params file', named)


# -- control characters, NUL, names -------------------------------------------------------


def test_no_control_character_reaches_a_command_line(tmp_path, bag):
    for value in ('a\x00b', 'map\x1b[2J', 'line\nbreak', 'bell\x07', 'c1\x9b31m'):
        refused(
            MissionConfig(bag=bag, node_params={'planner': {'frame_id': value}}),
            'apf_planner',
            'control character',
        )
    fleet = {**FLEET, 'vehicles': [dict(FLEET['vehicles'][0]), FLEET['vehicles'][1]]}
    fleet['vehicles'][0]['parameters'] = {'planner': {'frame_id': 'x\x00y'}}
    path = tmp_path / 'fleet.yaml'
    path.write_text(yaml.safe_dump(fleet))  # the NUL written as a YAML escape: "x\0y"
    assert '\\0' in path.read_text()
    refused(MissionConfig(scenario_path=path, bag=bag), 'U+0000', errors=FILE_REFUSALS)


def test_a_control_character_in_a_path_is_refused_and_shown_escaped(tmp_path, bag):
    refused(MissionConfig(scenario_path=tmp_path / 's\x00.yaml', bag=bag), 'U+0000')
    line = refused(MissionConfig(bag=tmp_path / 'x\x1b[2J.mcap'), 'U+001B')
    assert '\\x1b' in line
    refused(MissionConfig(bag_directory=tmp_path / 'b\x07'), 'bag folder', 'U+0007')


def test_a_bag_name_that_cannot_be_a_file_is_refused_in_one_line(tmp_path):
    refused(MissionConfig(bag=tmp_path / ('b' * 300 + '.mcap')), 'longer than')
    refused(MissionConfig(bag=tmp_path / ('d' * 300) / 'b.mcap'), 'longer than')
    refused(MissionConfig(bag=tmp_path / ('b' * 245 + '.mcap')), 'longer than')  # + _report
    refused(MissionConfig(bag=tmp_path / 'b.bag'), '.mcap')
    refused(MissionConfig(bag=tmp_path / '.mcap'), '.mcap')
    (tmp_path / 'dangling.mcap').symlink_to(tmp_path / 'nowhere')
    with pytest.raises(FileExistsError, match='never overwritten'):
        validate(MissionConfig(bag=tmp_path / 'dangling.mcap'))


@pytest.mark.parametrize(
    'name', ['../escape', '/etc/cron.d/x', 'a/b', 'x\x1b[2J', 'nul\x00', '', 'é' * 200]
)
def test_a_default_bag_stays_inside_its_folder_or_is_refused(tmp_path, name):
    scenario = replace(paper_scenario(), name=name)
    config = MissionConfig(bag_directory=tmp_path / 'bags')
    with pytest.raises(MissionConfigError) as err:
        mission_bag_path(config, scenario)
    assert '\n' not in str(err.value) and '\x1b' not in str(err.value)
    assert not list(tmp_path.rglob('*.mcap'))


def test_default_bag_path_refuses_a_name_with_a_separator_or_a_control_character(tmp_path):
    for name in ('../x', '/abs', 'a\x00', 'a\x1b', ''):
        with pytest.raises(ValueError, match='cannot be part of a file name'):
            default_bag_path(name, tmp_path)
    assert default_bag_path('..', tmp_path).parent == tmp_path  # '.._<stamp>.mcap': a file


def test_a_plain_default_bag_is_in_its_folder(tmp_path):
    config = MissionConfig(bag_directory=tmp_path / 'bags')
    bag = mission_bag_path(config, replace(paper_scenario(), name='a-b.c_1'))
    assert bag.parent == tmp_path / 'bags' and bag.name.startswith('a-b.c_1_')


# -- what the terminal is shown -----------------------------------------------------------


def test_control_characters_are_shown_escaped():
    assert printable('a\x1b[2Jb\x00c\x7f\x9b\u202e') == 'a\\x1b[2Jb\\x00c\\x7f\\x9b\\u202e'
    assert printable('one\ntwo\x07', newlines=True) == 'one\ntwo\\x07'
    assert printable('tab\there') == 'tab\\x09here'
    assert printable('plain (1.00, 2.00) é') == 'plain (1.00, 2.00) é'


def test_the_printer_escapes_what_it_is_given():
    out = io.StringIO()
    printer = _Printer(out, quiet=False)
    printer.note('apf_mission: scenario \x1b]0;owned\x07\x1b[2J\nlog line \x1b[31m')
    printer.progress('t 1.00 s \x1b[2J', 0.0, force=True)
    text = out.getvalue()
    assert '\x1b' not in text and '\x07' not in text
    assert text.count('\n') == 3 and '\\x1b[2J' in text


def test_the_check_of_a_refused_mission_uses_no_process(bag, monkeypatch):
    def started(*args, **kwargs):
        raise AssertionError('a process was started for a refused mission')

    monkeypatch.setattr(mission_module, 'check_commands', started)
    refused(MissionConfig(bag=bag, node_params={'planner': {'use_sim_time': False}}))


@pytest.mark.parametrize(
    ('text', 'named'),
    [
        ('/**:\n  ros__parameters:\n    use_sim_time: false\n', 'quad_controller'),
        ('/**/quad_sim:\n  ros__parameters:\n    use_sim_time: true\n', 'quad_sim'),
        ('apf_planner:\n  ros__parameters:\n    use_sim_time: false\n', 'apf_planner'),
    ],
)
def test_a_parameter_file_may_not_change_a_node_s_clock(tmp_path, bag, text, named):
    path = tmp_path / 'clock.yaml'
    path.write_text(text)
    line = refused(MissionConfig(bag=bag, params_files=[str(path)]), 'use_sim_time', named)
    assert 'set by the mission itself' in line


def test_the_installed_parameter_file_gives_every_node_the_mission_s_clock(bag, monkeypatch):
    installed = Path(mission_module.__file__).parents[1] / 'config' / 'mission.yaml'
    monkeypatch.setattr(mission_module, 'check_commands', lambda commands: [])  # no processes
    setup = validate(MissionConfig(bag=bag, record=False, params_files=[str(installed)]))
    assert setup.commands['sim'].params_files == [str(installed)]


def test_a_bag_named_like_an_option_reaches_the_recorder_as_a_file():
    commands = node_commands(MissionConfig(), scenario_file(None), Path('-b.mcap'))
    assert commands['recorder'].args[:2] == ['--output', './-b.mcap']


def test_more_hostile_names_and_links_are_refused(tmp_path, bag):
    refused(MissionConfig(bag=bag, node_params={'planner': {'frame\x1bid': 'map'}}), 'U+001B')
    refused(MissionConfig(scenario_path=tmp_path / 'evil\u202eyaml.txt', bag=bag), 'U+202E')
    link = tmp_path / 'looks_fine.yaml'
    link.symlink_to('/dev/zero')  # a regular-looking name for a device
    refused(MissionConfig(bag=bag, vehicle_file=str(link)), 'character device')
    refused(MissionConfig(bag_directory=tmp_path / ('d' * 300)), 'bag folder', 'longer than')
    refused(MissionConfig(bag=bag, vehicle_file=str(tmp_path / 'x\n.yaml')), 'U+000A')
