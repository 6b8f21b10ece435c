"""The runner's plumbing without a flight: node commands, process stop, bags, CLI refusals."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from apf_mission import mission_launch
from apf_mission.mission import (
    MCAP_MAGIC,
    MissionConfig,
    NodeParameterError,
    bag_is_finalized,
    node_commands,
    report_dir_for,
    scenario_file,
    validate,
)
from apf_mission.mission_cli import main
from apf_mission.mission_launch import (
    NodeCommand,
    NodeProcess,
    check_commands,
    format_param,
    stop_processes,
)
from apf_world.scenario import load_scenario


def test_nodes_get_sim_time_and_the_same_scenario(tmp_path):
    config = MissionConfig(
        real_time_factor=0.0,
        vehicle_file='/v.yaml',
        node_params={'controller': {'max_speed': 1.5}},
    )
    commands = node_commands(config, '/s.yaml', tmp_path / 'b.mcap')
    sim, ctrl, plan = commands['sim'], commands['controller'], commands['planner']
    for cmd in (ctrl, plan):
        assert cmd.params['use_sim_time'] is True
    assert 'use_sim_time' not in sim.params  # the clock source itself
    assert sim.params['scenario_file'] == plan.params['scenario_file'] == '/s.yaml'
    assert ctrl.params['scenario_file'] == '/s.yaml'  # it checks plans against the world
    assert sim.params['lockstep'] is True and sim.params['real_time_factor'] == 0.0
    assert sim.params['vehicle_file'] == ctrl.params['vehicle_file'] == '/v.yaml'
    assert ctrl.params['max_speed'] == 1.5
    assert plan.params['prediction_speed'] == 1.5  # the controller's speed limit
    argv = sim.argv('/bin/quad_sim_node')
    assert argv[:2] == ['/bin/quad_sim_node', '--ros-args']
    assert '-p' in argv and 'lockstep:=true' in argv and 'real_time_factor:=0.0' in argv
    assert '-r' not in plan.argv('/bin/apf_planner_node')  # the plan goes to `plan`
    monitor = commands['monitor']
    assert monitor.executable == 'mission_monitor_node'
    assert monitor.params['exit_on_verdict'] is False  # apf_mission stops the nodes
    rec = commands['recorder'].argv('/bin/apf_record')
    assert rec == ['/bin/apf_record', '--output', str(tmp_path / 'b.mcap'), '--use-sim-time']


def test_format_param_keeps_types():
    assert format_param(True) == 'true'
    assert format_param(2.0) == '2.0'  # a double, not the integer 2
    assert format_param(3) == '3'
    assert format_param('x.yaml') == 'x.yaml'
    assert format_param('') == "''"  # rcl refuses -p name:= with nothing after it
    # rcl reads the value as YAML: a string YAML would read otherwise goes quoted.
    for text in ('*/quad_controller:*/quad/odom', 'true', '1.0', "it's: here", '[a]'):
        value = format_param(text)
        assert value != text and yaml.safe_load(value) == text, value
    assert format_param('quad_controller:quad/odom apf_record:/clock') == (
        'quad_controller:quad/odom apf_record:/clock'
    )


def test_default_scenario_is_the_embedded_paper_file():
    path = Path(scenario_file(None))
    assert path.is_file() and path.name == 'paper.yaml'
    assert load_scenario(path).name == 'paper'


def test_default_bag_path_never_reuses_a_name(tmp_path):
    first = validate(MissionConfig(bag_directory=tmp_path)).bag
    assert first.parent == tmp_path and first.name.startswith('paper_')
    assert first.suffix == '.mcap'
    first.write_bytes(b'')
    second = validate(MissionConfig(bag_directory=tmp_path)).bag
    assert second != first and not second.exists()
    assert report_dir_for(first) == tmp_path / (first.stem + '_report')
    # a report folder left without its bag also keeps the name taken
    report_dir_for(second).mkdir()
    third = validate(MissionConfig(bag_directory=tmp_path)).bag
    assert third not in (first, second)


def test_bag_is_finalized_looks_at_the_closing_magic(tmp_path):
    bag = tmp_path / 'x.mcap'
    assert not bag_is_finalized(bag)
    bag.write_bytes(MCAP_MAGIC + b'records')
    assert not bag_is_finalized(bag)
    bag.write_bytes(MCAP_MAGIC + b'records' + MCAP_MAGIC)
    assert bag_is_finalized(bag)


def test_find_executable_prefers_the_running_environment():
    path = mission_launch.find_executable('apf_bag', 'apf_record')
    assert Path(path).parent == Path(sys.executable).parent
    with pytest.raises(mission_launch.LaunchError, match='no_such_tool'):
        mission_launch.find_executable('apf_mission', 'no_such_tool')


STUBBORN = """
import signal, sys, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
print('up', flush=True)
while True:
    time.sleep(0.05)
"""


def test_stop_processes_escalates_to_sigterm(tmp_path, monkeypatch):
    monkeypatch.setattr(mission_launch, 'find_executable', lambda pkg, name: sys.executable)
    stubborn = NodeProcess(
        NodeCommand('stubborn', 'x', 'python', ['-c', STUBBORN]), tmp_path / 'stubborn.log'
    )
    polite = NodeProcess(
        NodeCommand('polite', 'x', 'python', ['-c', 'import time; time.sleep(60)']),
        tmp_path / 'polite.log',
    )
    deadline = time.monotonic() + 20.0
    while 'up' not in (tmp_path / 'stubborn.log').read_text() and time.monotonic() < deadline:
        time.sleep(0.05)
    started = time.monotonic()
    codes = stop_processes([stubborn, polite], grace=0.5, term_grace=5.0)
    assert codes['stubborn'] == -signal.SIGTERM  # ignored SIGINT, so SIGTERM after the grace
    assert codes['polite'] != 0  # KeyboardInterrupt
    assert time.monotonic() - started < 10.0
    assert stubborn.log_tail() == 'up'


def run_cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, '-m', 'apf_mission.mission_cli', *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )


def test_bad_scenario_is_refused_before_anything_starts(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('field: {size: [4.0, 4.0]}\nstart: [1.0, 1.0]\ngoal: [9.0, 1.0]\n')
    result = run_cli(str(bad), '--bag', str(tmp_path / 'b.mcap'), cwd=tmp_path)
    assert result.returncode == 2
    assert 'goal' in result.stderr and 'outside the field' in result.stderr
    assert 'Traceback' not in result.stderr
    assert not (tmp_path / 'b.mcap').exists() and not (tmp_path / 'bags').exists()


@pytest.mark.parametrize(
    ('args', 'named'),
    [
        (['--timeout', '-3'], '--timeout'),
        (['--goal-tolerance', 'near'], '--goal-tolerance'),
        (['-p', 'ctrl:max_speed=2'], 'NODE:NAME=VALUE'),
        (['--vehicle', 'missing.yaml'], 'missing.yaml'),
        (['unknown_scenario.yaml'], 'unknown_scenario.yaml'),
    ],
)
def test_bad_arguments_exit_2_with_one_line(tmp_path, args, named):
    result = run_cli(*args, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert named in result.stderr and 'Traceback' not in result.stderr


def test_an_existing_bag_is_never_overwritten(tmp_path):
    bag = tmp_path / 'old.mcap'
    bag.write_bytes(b'precious')
    assert main(['--bag', str(bag)]) == 2
    assert bag.read_bytes() == b'precious'


def test_help():
    result = run_cli('--help')
    assert result.returncode == 0
    for option in (
        '--bag',
        '--timeout',
        '--goal-tolerance',
        '--realtime-factor',
        '--no-plots',
        'exit status',
    ):
        assert option in result.stdout


def test_find_executable_uses_the_ament_index_under_a_colcon_install(tmp_path, monkeypatch):
    # A colcon install: <prefix>/lib/<package>/<executable>, the package in the ament index.
    prefix = tmp_path / 'install' / 'quad_sim'
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'quad_sim').touch()
    exe = prefix / 'lib' / 'quad_sim' / 'quad_sim_node'
    exe.parent.mkdir(parents=True)
    exe.write_text('#!/bin/sh\n')
    exe.chmod(0o755)
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(prefix))
    monkeypatch.setattr(sys, 'executable', str(tmp_path / 'elsewhere' / 'python3'))
    assert mission_launch.find_executable('quad_sim', 'quad_sim_node') == str(exe)


def test_the_parameter_file_is_what_apf_mission_and_the_launch_file_give():
    import yaml

    from apf_mission.mission import MissionConfig

    path = Path(__file__).resolve().parents[1] / 'config' / 'mission.yaml'
    sections = yaml.safe_load(path.read_text())
    everyone = sections.pop('/**')['ros__parameters']
    assert everyone == {'use_sim_time': True}
    commands = node_commands(MissionConfig(watch_in_process=False), '', Path('b.mcap'))
    by_node = {f'/**/{c.name}': c for c in commands.values() if c.package != 'apf_bag'}
    assert set(sections) == set(by_node)  # namespace-proof keys, one per node
    for key, command in by_node.items():
        given = {**everyone, **sections[key]['ros__parameters']}
        expected = {'use_sim_time': True, **command.params}
        if command.name == 'quad_sim':
            expected['use_sim_time'] = False
            given['start_gate'] = ' '.join(given['start_gate'].split())
        if command.name == 'mission_monitor':
            expected['use_sim_time'] = False
            expected['exit_on_verdict'] = True  # by hand, the monitor ends the flight
        assert given == expected, key


def test_every_node_takes_the_command_line_the_mission_gives_it(tmp_path):
    """Each node executable checks its mission command line (--check-params) and accepts
    it, with the installed parameter file and an empty string among the values."""
    config_file = Path(__file__).resolve().parents[1] / 'config' / 'mission.yaml'
    config = MissionConfig(
        params_files=[str(config_file)],
        node_params={'planner': {'frame_id': 'map', 'scenario_file': ''}},
    )
    commands = node_commands(config, scenario_file(None), tmp_path / 'b.mcap')
    flight = [c for c in commands.values() if c.package != 'apf_bag']
    results = check_commands(flight)
    assert [(r.command.name, r.status, r.refusal) for r in results] == [
        (c.name, 0, None) for c in flight
    ]


@pytest.mark.parametrize(
    ('config', 'named'),
    [
        ({'node_params': {'controller': {'max_sped': 2.0}}}, "unknown parameter 'max_sped'"),
        ({'node_params': {'sim': {'physics_step': 'fast'}}}, 'physics_step must be a number'),
    ],
)
def test_a_parameter_a_node_refuses_stops_the_mission_before_it_starts(tmp_path, config, named):
    bag = tmp_path / 'bags' / 'b.mcap'
    with pytest.raises(NodeParameterError) as err:
        validate(MissionConfig(bag=bag, **config))
    assert named in str(err.value) and '\n' not in str(err.value)
    assert not (tmp_path / 'bags').exists()


def test_the_planner_predicts_the_vehicle_at_the_controller_s_speed_limit(tmp_path):
    """Without a controller max_speed the planner keeps its default, which is the
    controller's; a planner prediction_speed given wins over the derived one."""
    bag = tmp_path / 'b.mcap'
    plain = node_commands(MissionConfig(), '/s.yaml', bag)['planner']
    assert 'prediction_speed' not in plain.params
    given = MissionConfig(
        node_params={'controller': {'max_speed': 1.5}, 'planner': {'prediction_speed': 0.0}}
    )
    assert node_commands(given, '/s.yaml', bag)['planner'].params['prediction_speed'] == 0.0


def test_a_sensors_flight_records_the_truth_and_the_wind_and_is_judged_on_the_truth(tmp_path):
    root = Path(__file__).resolve().parents[3]
    path = root / 'test' / 'scenarios' / 'noisy.yaml'
    commands = node_commands(MissionConfig(), str(path), tmp_path / 'b.mcap', load_scenario(path))
    gate = commands['sim'].params['start_gate'].split()
    assert {'apf_recorder:quad/odom_truth', 'apf_recorder:world/wind'} <= set(gate)
    # The judges on the truth; the controller and the planner on what the sensor gives.
    assert 'mission_monitor:quad/odom_truth' in gate and 'apf_mission:quad/odom_truth' in gate
    assert 'mission_monitor:quad/odom' not in gate
    assert {'quad_controller:quad/odom', 'apf_planner:quad/odom'} <= set(gate)
    plain = node_commands(MissionConfig(), '/s.yaml', tmp_path / 'b.mcap', load_scenario(None))
    assert 'odom_truth' not in plain['sim'].params['start_gate']
    assert 'world/wind' not in plain['sim'].params['start_gate']


def test_a_sensed_flight_waits_for_the_recorder_and_the_planner_on_the_scans(tmp_path):
    root = Path(__file__).resolve().parents[3]
    path = root / 'test' / 'scenarios' / 'sensed.yaml'
    commands = node_commands(MissionConfig(), str(path), tmp_path / 'b.mcap', load_scenario(path))
    gate = commands['sim'].params['start_gate'].split()
    assert {'apf_recorder:scan', 'apf_recorder:planner/map', 'apf_planner:scan'} <= set(gate)
    assert 'quad_controller:scan' in gate
    plain = node_commands(MissionConfig(), '/s.yaml', tmp_path / 'b.mcap', load_scenario(None))
    assert 'scan' not in plain['sim'].params['start_gate']
    assert 'planner/map' not in plain['sim'].params['start_gate']
