"""Malformed ROS arguments and parameters, given to every node executable and to
apf_mission: each is refused with exit status 2 and one line on stderr that names what is
wrong, before anything of ROS starts (no traceback, no node on the graph, no bag).

Each case is a process (a node start costs about a second), so the cases run together
on a few threads once per module, and each test only reads its case's result.
"""

from __future__ import annotations

import os
import subprocess
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
from ros_helpers import executable

ROOT = Path(__file__).resolve().parents[1]
MISSION_YAML = ROOT / 'src' / 'apf_mission' / 'config' / 'mission.yaml'
WORKERS = 4
TIMEOUT = 60.0  # a refusal takes a second or two; a node that started runs on

# Two vehicles; the last one's entry is open for one more key.
FLEET = (
    'name: swap\nfield: {size: [14.0, 6.0]}\naltitude: 1.0\nvehicles:\n'
    '  - {name: uav1, start: [0.98, 5.26], goal: [12.02, 2.4]}\n'
    '  - name: uav2\n    start: [12.02, 2.4]\n    goal: [0.98, 5.26]\n'
)
SCENARIO = b'name: ok\nfield: {size: [14.0, 6.0]}\nstart: [1.0, 1.0]\ngoal: [13.0, 5.0]\n'
FILES: dict[str, bytes] = {
    'binary.yaml': bytes(range(256)) * 8,
    'deep.yaml': (
        'quad_sim:\n  ros__parameters:\n    a: ' + '{b: ' * 60 + '1' + '}' * 60 + '\n'
    ).encode(),
    'bomb.yaml': (
        'a: &a [x, x, x, x, x, x, x, x, x, x]\nb: &b [' + ', '.join(['*a'] * 10) + ']\n'
        'c: &c [' + ', '.join(['*b'] * 10) + ']\nd: [' + ', '.join(['*c'] * 60) + ']\n'
    ).encode(),
    'duplicate.yaml': (
        b'/**/quad_sim:\n  ros__parameters:\n    lockstep: true\n    lockstep: false\n'
    ),
    'unknown_sim.yaml': b'/**/quad_sim:\n  ros__parameters:\n    warp_speed: 9.0\n',
    'shared.yaml': b'/**:\n  ros__parameters:\n    scenario_file: x.yaml\n',
    'bad_everyone.yaml': b'/**:\n  ros__parameters:\n    use_sim_time: sometimes\n',
    'not_a_mapping.yaml': b'/**/mission_monitor:\n  ros__parameters: [1, 2]\n',
    'value_first.yaml': b'apf_planner:\n  method: plain\n',
    'other_node_only.yaml': b'/**/some_other_node:\n  ros__parameters:\n    anything: 1\n',
    'wrong_type.yaml': b'/**/quad_controller:\n  ros__parameters:\n    max_speed: fast\n',
    # fleets whose vehicles ask for what the mission refuses (the NUL as a YAML escape)
    'fleet_nul.yaml': (FLEET + '    parameters: {planner: {frame_id: "map\\0x"}}\n').encode(),
    'fleet_zero.yaml': (FLEET + '    vehicle_file: /dev/zero\n').encode(),
    'fleet_clock.yaml': (FLEET + '    parameters: {controller: {use_sim_time: false}}\n').encode(),
    'clock_off.yaml': b'/**:\n  ros__parameters:\n    use_sim_time: false\n',
    'int_for_double.yaml': b'/**/quad_controller:\n  ros__parameters:\n    max_speed: 2\n',
    # scenarios whose numbers and names are beyond what a mission can mean
    'mover.yaml': SCENARIO + b'obstacles: [{circle: {center: [7, 3], radius: 0.5}, '
    b'velocity: [1.0e300, 0]}]\n',
    'wall_start.yaml': SCENARIO.replace(b'[1.0, 1.0]', b'[0.1, 3.0]'),
    'evil_name.yaml': SCENARIO.replace(b'name: ok', b'name: ../../x'),
    'escape_name.yaml': SCENARIO.replace(b'name: ok', b'name: "a\\e[2Jb"'),
}
FIFO = 'fifo.yaml'  # made by the fixture: no writer, so a reader opening it would block


@dataclass(frozen=True)
class Case:
    program: str
    args: tuple[str, ...]
    named: tuple[str, ...]  # what the one line must name
    status: int = 2
    env: tuple[tuple[str, str], ...] = ()  # set for the case (ROS_DOMAIN_ID)


def node(exe: str, *ros_args: str, named: tuple[str, ...] | str, status: int = 2) -> Case:
    named = (named,) if isinstance(named, str) else named
    return Case(exe, ('--ros-args', *ros_args), named, status)


def hosted(exe: str, *own: str, named: tuple[str, ...] | str) -> Case:
    """Arguments before ``--ros-args``: the nodes a process hosts (``--node``)."""
    return Case(exe, own, (named,) if isinstance(named, str) else named, 2)


def mission(*args: str, named: tuple[str, ...] | str, domain: str | None = None) -> Case:
    named = (named,) if isinstance(named, str) else named
    env = () if domain is None else (('ROS_DOMAIN_ID', domain),)
    # If a case got through, the flight would be short and leave nothing behind.
    return Case('apf_mission', ('--no-bag', '--wall-timeout', '5', *args), named, env=env)


PLANNER, SIM, CONTROLLER = 'apf_planner_node', 'quad_sim_node', 'quad_controller_node'
MONITOR = 'mission_monitor_node'

CASES: dict[str, Case] = {
    # malformed --ros-args
    '-p with nothing after': node(PLANNER, '-p', named='-p needs NAME:=VALUE'),
    '-p without :=': node(SIM, '-p', 'foo', named=("'foo'", 'NAME:=VALUE')),
    '-p with no value': node(CONTROLLER, '-p', 'control_rate:=', named='no value'),
    '-p a bad name': node(MONITOR, '-p', 'hold-time:=1.0', named='hold-time'),
    '-r garbage': node(PLANNER, '-r', 'garbage', named="'garbage'"),
    '-r relative namespace': node(CONTROLLER, '-r', '__ns:=uav1', named=('__ns', 'absolute')),
    'unknown ROS flag': node(SIM, '--bogus-flag', named='--bogus-flag'),
    'bad log level': node(MONITOR, '--log-level', 'loud', named='loud'),
    'unknown own argument': Case(PLANNER, ('--verbose',), ('--verbose',)),
    # parameter files
    'params file missing': node(SIM, '--params-file', '/nonexistent/p.yaml', named='/nonexistent'),
    'params file binary': node(CONTROLLER, '--params-file', 'binary.yaml', named='not UTF-8'),
    'params file endless': node(MONITOR, '--params-file', '/dev/zero', named='not a regular file'),
    'params file nested deep': node(SIM, '--params-file', 'deep.yaml', named='nested'),
    'params file alias bomb': node(PLANNER, '--params-file', 'bomb.yaml', named='aliases'),
    'params file duplicate key': node(SIM, '--params-file', 'duplicate.yaml', named='duplicate'),
    'params file not a mapping': node(
        MONITOR, '--params-file', 'not_a_mapping.yaml', named='not a mapping'
    ),
    'params file value first': node(PLANNER, '--params-file', 'value_first.yaml', named='method'),
    # wrong types and ranges
    'use_sim_time not a bool': node(PLANNER, '-p', 'use_sim_time:=abc', named='use_sim_time'),
    'a string for a float': node(SIM, '-p', 'physics_step:=fast', named='physics_step'),
    'a float out of range': node(CONTROLLER, '-p', 'max_speed:=1e9', named='max_speed'),
    'nan for a float': node(SIM, '-p', 'odom_rate:=nan', named=('odom_rate', 'finite')),
    'negative hold time': node(MONITOR, '-p', 'hold_time:=-1.0', named='hold_time'),
    'a reference rate of 0': node(CONTROLLER, '-p', 'reference_rate:=0.0', named='reference_rate'),
    'rotor speeds at inf': node(SIM, '-p', 'rotor_speeds_rate:=inf', named='rotor_speeds_rate'),
    # several nodes in one process: each --node's own values checked as that node's
    'a hosted node without a namespace': hosted(CONTROLLER, '--node', named='--node needs'),
    'a hosted node twice': hosted(PLANNER, '--node', '/uav1', '--node', '/uav1', named='twice'),
    'a hosted node out of range': hosted(
        CONTROLLER,
        '--node',
        '/uav1',
        '--node',
        '/uav2',
        'max_speed:=1e9',
        named=('/uav2/quad_controller', 'max_speed'),
    ),
    'not one of the choices': node(PLANNER, '-p', 'method:=astar', named='method'),
    'a number for a bool': node(CONTROLLER, '-p', 'wait_for_plan:=2', named='wait_for_plan'),
    'a list for a string': node(PLANNER, '-p', 'frame_id:=[1, 2]', named='frame_id'),
    'a list of two types': node(SIM, '-p', 'initial_x:=[1.0, x]', named=('initial_x', 'one type')),
    'wrong type in a file': node(
        CONTROLLER, '--params-file', 'wrong_type.yaml', named=('max_speed', 'wrong_type.yaml')
    ),
    # a parameter keeps its declared type, as in ROS (rclpy refuses the others)
    'an integer for a double': node(CONTROLLER, '-p', 'max_speed:=2', named=('max_speed', '2.0')),
    'an integer for a double in a file': node(
        CONTROLLER, '--params-file', 'int_for_double.yaml', named=('max_speed', '2.0')
    ),
    'a bool for a double': node(SIM, '-p', 'odom_rate:=true', named='odom_rate'),
    'a double for a bool': node(PLANNER, '-p', 'replan_sync:=1.0', named='replan_sync'),
    'an integer for a string': node(PLANNER, '-p', 'frame_id:=1', named=('frame_id', 'quote')),
    'an integer for a double of the monitor': node(MONITOR, '-p', 'hold_time:=1', named='1.0'),
    # magnitudes near the float limits, and scenarios no mission can mean
    'initial pose at 1e308': node(SIM, '-p', 'initial_x:=1e308', named=('initial_x', '10000')),
    'a speed of 1e308': node(CONTROLLER, '-p', 'max_speed:=1e308', named='max_speed'),
    'a robot of -1e308': node(PLANNER, '-p', 'robot_radius:=-1e308', named='robot_radius'),
    'a vehicle of 1e308': node(SIM, '-p', 'vehicle_radius:=1e308', named='vehicle_radius'),
    'a wind of two': node(SIM, '-p', 'wind_velocity:=[6.0, 0.0]', named=('wind_velocity', '3')),
    'a wind of integers': node(SIM, '-p', 'wind_velocity:=[6, 0, 0]', named='wind_velocity'),
    'a wind of nan': node(
        SIM, '-p', 'wind_velocity:=[nan, 0.0, 0.0]', named=('wind_velocity', 'finite')
    ),
    'a wind of 1e308': node(
        SIM, '-p', 'wind_velocity:=[1e308, 0.0, 0.0]', named=('wind_velocity', 'range')
    ),
    'a wind without aerodynamics': node(
        SIM, '-p', 'wind_velocity:=[6.0, 0.0, 0.0]', named=('wind_velocity', 'aerodynamics')
    ),
    'aerodynamics a string': node(SIM, '-p', 'aerodynamics:=2.5', named='aerodynamics'),
    'gusts unknown': node(
        SIM, '-p', 'aerodynamics:=true', '-p', 'wind_gusts:=gale', named=('wind_gusts', 'one of')
    ),
    'gusts a number': node(
        SIM, '-p', 'aerodynamics:=true', '-p', 'wind_gusts:=3', named='wind_gusts'
    ),
    'gusts without aerodynamics': node(
        SIM, '-p', 'wind_gusts:=severe', named=('wind_gusts', 'aerodynamics')
    ),
    'a seed of -2': node(SIM, '-p', 'wind_seed:=-2', named='wind_seed'),
    'a seed of 2**63': node(SIM, '-p', f'wind_seed:={2**63}', named='wind_seed'),
    'a seed of 2**32': node(SIM, '-p', f'wind_seed:={2**32}', named='wind_seed'),
    'a seed of 7.5': node(SIM, '-p', 'wind_seed:=7.5', named='wind_seed'),
    'a rejection not one of the choices': node(
        CONTROLLER, '-p', 'disturbance_rejection:=pid', named=('disturbance_rejection', 'one of')
    ),
    'a rejection of a number': node(
        CONTROLLER, '-p', 'disturbance_rejection:=2', named='disturbance_rejection'
    ),
    'a gain set not one of the choices': node(
        CONTROLLER, '-p', 'gains:=stiff', named=('gains', 'one of')
    ),
    'a gain set of a number': node(CONTROLLER, '-p', 'gains:=12', named='gains'),
    'a gain set that looks like a path': node(
        CONTROLLER, '-p', 'gains:=../gust', named=('gains', 'one of')
    ),
    'a gain set with an escape': node(CONTROLLER, '-p', 'gains:=gust\x1b[2J', named='gains'),
    'a negative motor pole': node(
        CONTROLLER, '-p', 'attitude_motor_pole:=-1.0', named='attitude_motor_pole'
    ),
    'a motor pole of nan': node(
        CONTROLLER, '-p', 'attitude_motor_pole:=nan', named='attitude_motor_pole'
    ),
    'a motor pole of 1e9': node(
        CONTROLLER, '-p', 'attitude_motor_pole:=1e9', named='attitude_motor_pole'
    ),
    'a negative odometry prediction': node(
        CONTROLLER, '-p', 'odometry_prediction:=-0.02', named='odometry_prediction'
    ),
    'an odometry prediction of nan': node(
        CONTROLLER, '-p', 'odometry_prediction:=nan', named='odometry_prediction'
    ),
    'an odometry prediction of 10 s': node(
        CONTROLLER, '-p', 'odometry_prediction:=10.0', named='odometry_prediction'
    ),
    'an odometry prediction of a string': node(
        CONTROLLER, '-p', 'odometry_prediction:=soon', named='odometry_prediction'
    ),
    'a negative integral gain': node(
        CONTROLLER, '-p', 'disturbance_integral_gain:=-1.0', named='disturbance_integral_gain'
    ),
    'an observer bandwidth of nan': node(
        CONTROLLER,
        '-p',
        'disturbance_observer_bandwidth:=nan',
        named=('disturbance_observer_bandwidth', 'finite'),
    ),
    'a disturbance limit of 1e9': node(
        CONTROLLER, '-p', 'disturbance_limit:=1e9', named='disturbance_limit'
    ),
    'lidar a number': node(SIM, '-p', 'lidar:=2', named='lidar'),
    'lidar beams negative': node(SIM, '-p', 'lidar_beams:=-3', named='lidar_beams'),
    'lidar beams 2**63': node(SIM, '-p', f'lidar_beams:={2**63}', named='lidar_beams'),
    'lidar beams a float': node(SIM, '-p', 'lidar_beams:=90.5', named='lidar_beams'),
    'lidar range 1e308': node(SIM, '-p', 'lidar_range:=1e308', named='lidar_range'),
    'lidar range nan': node(SIM, '-p', 'lidar_range:=nan', named='lidar_range'),
    'lidar rate 1e6': node(SIM, '-p', 'lidar_rate:=1.0e6', named='lidar_rate'),
    'lidar rate an integer': node(SIM, '-p', 'lidar_rate:=10', named='lidar_rate'),
    'lidar noise -5': node(SIM, '-p', 'lidar_noise:=-5.0', named='lidar_noise'),
    'lidar dropout 1': node(SIM, '-p', 'lidar_dropout:=1.0', named='lidar_dropout'),
    'lidar seed 2**32': node(SIM, '-p', f'lidar_seed:={2**32}', named='lidar_seed'),
    'lidar seed a string': node(SIM, '-p', 'lidar_seed:=seven', named='lidar_seed'),
    # the odometry sensor
    'odometry noise of 1e308': node(
        SIM, '-p', 'odom_position_noise:=1e308', named='odom_position_noise'
    ),
    'odometry noise of nan': node(
        SIM, '-p', 'odom_attitude_noise:=nan', named=('odom_attitude_noise', 'finite')
    ),
    'odometry noise an integer': node(SIM, '-p', 'odom_rate_noise:=1', named='odom_rate_noise'),
    'a delay of a part period': node(
        SIM, '-p', 'odom_delay:=0.015', named=('odom_delay', 'whole number')
    ),
    'a sensor rate not dividing': node(
        SIM, '-p', 'odom_sensor_rate:=30.0', named=('odom_sensor_rate', 'divide')
    ),
    'a drop of 1': node(SIM, '-p', 'odom_drop:=1.0', named=('odom_drop', 'probability')),
    'an odometry seed of 2**63': node(SIM, '-p', f'odom_seed:={2**63}', named='odom_seed'),
    'a gain of 1e308': node(PLANNER, '-p', 'attractive_gain:=1.0e308', named='attractive_gain'),
    'a time limit of 1e308': node(MONITOR, '-p', 'sim_time_limit:=1e308', named='sim_time_limit'),
    'a count of 2**63': node(
        CONTROLLER, '-p', f'max_plan_waypoints:={2**63}', named='max_plan_waypoints'
    ),
    'a tolerance of 5e-324': node(MONITOR, '-p', 'goal_tolerance:=5e-324', named='goal_tolerance'),
    'a mover at 1e300 m/s': node(
        CONTROLLER, '-p', 'scenario_file:=mover.yaml', named=('velocity', '100 m/s')
    ),
    'a start touching a wall': node(
        SIM, '-p', 'scenario_file:=wall_start.yaml', named=('start', 'wall_west')
    ),
    'a scenario named ../../x': node(PLANNER, '-p', 'scenario_file:=evil_name.yaml', named='name'),
    'a scenario named with ESC': node(
        MONITOR, '-p', 'scenario_file:=escape_name.yaml', named=('name', 'control character')
    ),
    'mission: a start touching a wall': mission('wall_start.yaml', named=('start', 'wall_west')),
    'mission: a scenario named ../../x': mission('evil_name.yaml', named=('name', 'bag')),
    'mission: a mover at 1e300 m/s': mission('mover.yaml', named='velocity'),
    'mission: a vehicle of 1e308': mission(
        '-p', 'controller:vehicle_radius=1e308', named='vehicle_radius'
    ),
    # names the node does not declare
    'unknown -p': node(CONTROLLER, '-p', 'max_sped:=2.0', named=("'max_sped'", 'max_speed')),
    'unknown in its file section': node(
        SIM, '--params-file', 'unknown_sim.yaml', named=("'warp_speed'", 'unknown_sim.yaml')
    ),
    'a bad type in the /** section': node(
        MONITOR, '--params-file', 'bad_everyone.yaml', named=('use_sim_time', 'section /**')
    ),
    'unknown for the recorder': Case(
        'apf_record', ('--ros-args', '-p', 'max_speed:=1.0'), ("'max_speed'",)
    ),
    'garbage remap for the player': Case(
        'apf_play', ('any.mcap', '--ros-args', '-r', 'garbage'), ("'garbage'",)
    ),
    # through apf_mission: checked before any process of the mission starts
    'mission: unknown -p': mission('-p', 'controller:max_sped=2', named="'max_sped'"),
    'mission: nan for a float': mission('-p', 'sim:odom_rate=nan', named='odom_rate'),
    'mission: not a choice': mission('-p', 'planner:method=astar', named='method'),
    'mission: unknown in a file': mission(
        '--params-file', 'unknown_sim.yaml', named=("'warp_speed'", 'quad_sim_node')
    ),
    'mission: binary file': mission('--params-file', 'binary.yaml', named='not UTF-8'),
    'mission: deep file': mission('--params-file', 'deep.yaml', named='nested'),
    'mission: out of range with its own file': mission(
        '--params-file', str(MISSION_YAML), '-p', 'controller:max_speed=30', named='max_speed'
    ),
    # numbers the mission gives its nodes, beyond their ranges: refused before they start
    'mission: control rate too high': mission(
        '--control-rate', '5000', named=('--control-rate', 'odom_rate', '1000')
    ),
    'mission: control rate near the float limit': mission(
        '--control-rate', '1.7e308', named='--control-rate'
    ),
    'mission: sim-time limit too long': mission('--timeout', '1e300', named='--timeout'),
    'mission: hold time too long': mission('--hold-time', '1e6', named='--hold-time'),
    'mission: goal tolerance too fine': mission(
        '--goal-tolerance', '1e-300', named='--goal-tolerance'
    ),
    'mission: real-time factor too high': mission(
        '--realtime-factor', '1e9', named='--realtime-factor'
    ),
    'mission: wall timeout too long': mission('--wall-timeout', '1e12', named='--wall-timeout'),
    # parameters the mission sets itself
    'mission: use_sim_time off': mission(
        '-p', 'controller:use_sim_time=false', named=('use_sim_time', 'set by the mission')
    ),
    'mission: use_sim_time on the clock source': mission(
        '-p', 'sim:use_sim_time=true', named='use_sim_time'
    ),
    'mission: the lockstep off': mission('-p', 'sim:lockstep=false', named='lockstep'),
    'mission: the clock off in a params file': mission(
        '--params-file', 'clock_off.yaml', named=('clock_off.yaml', 'use_sim_time')
    ),
    "mission: a vehicle's clock in the scenario": mission(
        'fleet_clock.yaml', named=('vehicles[1] (uav2)', 'use_sim_time')
    ),
    # vehicle files that are not
    'mission: vehicle /dev/zero': mission('--vehicle', '/dev/zero', named='character device'),
    'mission: vehicle a FIFO': mission('--vehicle', FIFO, named='FIFO'),
    'mission: vehicle a directory': mission('--vehicle', '.', named='directory'),
    'mission: vehicle /etc/passwd': mission('--vehicle', '/etc/passwd', named='/etc/passwd'),
    'mission: vehicle missing': mission('--vehicle', 'missing.yaml', named='No such file'),
    'mission: vehicle binary': mission('--vehicle', 'binary.yaml', named='UTF-8'),
    "mission: a fleet vehicle's /dev/zero": mission('fleet_zero.yaml', named='/dev/zero'),
    'mission: params file a FIFO': mission('--params-file', FIFO, named='FIFO'),
    # names, paths and values
    'mission: a NUL in a scenario value': mission(
        'fleet_nul.yaml', named=('frame_id', 'control character')
    ),
    'mission: an escape in a -p value': mission(
        '-p', 'planner:frame_id=map\x1b[2J', named=('apf_planner', 'U+001B')
    ),
    'mission: a bag name of 300 characters': mission(
        '--bag', 'b' * 300 + '.mcap', named=('bag', 'longer than')
    ),
    'mission: an escape in the bag name': mission('--bag', 'x\x1b[2J.mcap', named='U+001B'),
    # the ROS domain, as rcl reads it
    **{
        f'mission: ROS_DOMAIN_ID={domain!r}': mission(named='ROS_DOMAIN_ID', domain=domain)
        for domain in (' ', '-1', '999999', '0x10', '1e3', 'abc', '0 ', '233', '010', '\x1b[2J')
    },
}

ACCEPTED: dict[str, Case] = {
    # a section for another node is not this node's business
    'another node section': node(SIM, '--params-file', 'other_node_only.yaml', named=(), status=0),
    # /** is every node's: a parameter of some of them (not the controller's) is fine
    'a shared section': node(CONTROLLER, '--params-file', 'shared.yaml', named=(), status=0),
    # the installed file, under a namespace, with use_sim_time from /**
    'mission.yaml in a namespace': node(
        CONTROLLER, '-r', '__ns:=/uav1', '--params-file', str(MISSION_YAML), named=(), status=0
    ),
}


@dataclass(frozen=True)
class Run:
    status: int
    stdout: str
    stderr: str


def run(case: Case, cwd: Path) -> Run:
    args = list(case.args)
    if case.status == 0:  # accepted: check only, start nothing
        args.insert(0, '--check-params')
    try:
        result = subprocess.run(
            [executable(case.program), *args],
            cwd=cwd,
            capture_output=True,
            text=True,
            errors='replace',
            timeout=TIMEOUT,
            env={**os.environ, **dict(case.env)},
        )
    except subprocess.TimeoutExpired:  # it started instead of refusing: killed
        return Run(-1, '', f'still running after {TIMEOUT:g} s: not refused\n')
    return Run(result.returncode, result.stdout, result.stderr)


@pytest.fixture(scope='module')
def results(tmp_path_factory) -> dict[str, Run]:
    cwd = tmp_path_factory.mktemp('fuzz_parameters')
    for name, data in FILES.items():
        (cwd / name).write_bytes(data)
    os.mkfifo(cwd / FIFO)
    every = {**CASES, **ACCEPTED}
    with ThreadPoolExecutor(max_workers=WORKERS) as pool:
        futures = {name: pool.submit(run, case, cwd) for name, case in every.items()}
        out = {name: future.result() for name, future in futures.items()}
    assert not list(cwd.glob('bags')) and not list(cwd.glob('*.mcap')), 'something was recorded'
    return out


def test_there_are_enough_cases():
    assert len(CASES) >= 20
    programs = {case.program for case in CASES.values()}
    assert {PLANNER, SIM, CONTROLLER, MONITOR, 'apf_mission'} <= programs


@pytest.mark.parametrize('name', sorted(CASES))
def test_refused_in_one_line_with_status_2(results, name):
    case, got = CASES[name], results[name]
    assert got.status == 2, f'{name}: status {got.status}\n{got.stderr}{got.stdout}'
    lines = got.stderr.splitlines()
    assert len(lines) == 1, f'{name}: expected one line on stderr, got:\n{got.stderr}'
    line = lines[0]
    assert line.startswith(f'{case.program}: '), line
    for what in case.named:
        assert what in line, f'{name}: {what!r} not named in: {line}'
    assert 'Traceback' not in got.stderr + got.stdout
    assert '\x1b' not in got.stderr and '\x00' not in got.stderr  # shown escaped
    assert len(line) < 400


@pytest.mark.parametrize('name', sorted(ACCEPTED))
def test_good_command_lines_pass_the_check(results, name):
    got = results[name]
    assert got.status == 0, got.stderr
    assert got.stderr == ''
