"""Hostile scenario files: each is refused with one line and exit status 2, before
anything plans or flies, in bounded time and memory (no traceback, no huge message);
a value inside the Limits (docs/scenarios.md) plans without a float warning."""

from __future__ import annotations

import copy
import math
import subprocess

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image
from ros_helpers import executable

from apf_common.limits import MAX_FIELD_SIDE, MAX_GAIN, MAX_OBSTACLE_SPEED, MIN_FIELD_SIDE
from apf_planner.plan_cli import main as apf_plan
from apf_world.scenario import ScenarioError, parse_scenario

GOOD = """name: ok
field: {size: [14.0, 6.0]}
start: [1.0, 1.0]
goal: [13.0, 5.0]
obstacles:
  - {name: a, circle: {center: [7.0, 3.0], radius: 0.5}}
"""


def bomb(levels: int) -> str:
    lines = ['a0: &a0 [x, x, x, x, x, x, x, x, x, x]']
    for k in range(1, levels):
        refs = ', '.join([f'*a{k - 1}'] * 10)
        lines.append(f'a{k}: &a{k} [{refs}]')
    return '\n'.join(lines) + f'\nfield: {{size: *a{levels - 1}}}\n'


def replace(old: str, new: str) -> str:
    assert old in GOOD
    return GOOD.replace(old, new)


CASES: dict[str, bytes | str] = {
    # encoding and size
    'latin-1 bytes': GOOD.replace('ok', 'caf\xe9').encode('latin-1'),
    'invalid utf-8': b'name: \xff\xfe\xfd\n' + GOOD.encode(),
    'utf-16': GOOD.encode('utf-16'),
    'NUL byte': GOOD + '\x00\n',
    'a raw ESC in a comment': GOOD + '# \x1b[2J\n',
    'a raw BEL in a value': GOOD.replace('name: ', 'name: a\x07', 1),
    'binary garbage': bytes(range(256)) * 4,
    'empty file': '',
    'only a comment': '# nothing here\n',
    'a list at the top': '- 1\n- 2\n',
    'a scalar at the top': '42\n',
    'over 1 MB': GOOD + '#' + 'x' * 1_100_000 + '\n',
    # YAML structure
    'alias bomb 9 levels': bomb(9),
    'alias bomb 4 levels': bomb(4),
    'deep lists': 'field: {size: ' + '[' * 500 + ']' * 500 + '}\n',
    'deep mappings': 'field: ' + '{a: ' * 300 + '1' + '}' * 300 + '\n',
    'duplicate top key': GOOD + 'start: [2.0, 2.0]\n',
    'duplicate nested key': replace('{size: [14.0, 6.0]}', '{size: [14.0, 6.0], size: [1, 1]}'),
    'python tag': GOOD + 'x: !!python/object/apply:os.system [echo hi]\n',
    'unknown tag': replace('[1.0, 1.0]', '!vector [1.0, 1.0]'),
    'broken flow': replace('{size: [14.0, 6.0]}', '{size: [14.0, 6.0'),
    'tab indentation': GOOD.replace('  - ', '\t- '),
    'a 5000-digit integer': replace('14.0', '1' + '0' * 5000),
    'a 100-kB string': replace('name: ok', 'name: ' + 'n' * 100_000),
    'a long name': replace('name: ok', 'name: ' + 'n' * 500),
    # values
    'field 1e9 m': replace('[14.0, 6.0]', '[1.0e9, 6.0]'),
    'field 1e+9 m': replace('[14.0, 6.0]', '[1.0e+9, 6.0]'),
    'field inf': replace('[14.0, 6.0]', '[.inf, 6.0]'),
    'field nan': replace('[14.0, 6.0]', '[.nan, 6.0]'),
    'field negative': replace('[14.0, 6.0]', '[-14.0, 6.0]'),
    'field zero': replace('[14.0, 6.0]', '[0, 6.0]'),
    'field three numbers': replace('[14.0, 6.0]', '[14.0, 6.0, 2.0]'),
    'field strings': replace('[14.0, 6.0]', '["14", "6"]'),
    'field booleans': replace('[14.0, 6.0]', '[true, true]'),
    'spacing 1e-7 m': GOOD + 'planner: {point_spacing: 1.0e-7}\n',
    'spacing giving 10 M points': replace('[14.0, 6.0]', '[9000.0, 9000.0]')
    + 'planner: {point_spacing: 0.001}\n',
    'step 1e-9 m': GOOD + 'planner: {step_size: 1.0e-9}\n',
    'grid 1e-9 m': GOOD + 'planner: {grid_resolution: 1.0e-9, min_grid_resolution: 1.0e-9}\n',
    'iterations 1e12': GOOD + 'planner: {max_iterations: 1000000000000}\n',
    'iterations float': GOOD + 'planner: {max_iterations: 10.5}\n',
    'negative robot radius': GOOD + 'planner: {robot_radius: -1}\n',
    'robot bigger than the field': GOOD + 'planner: {robot_radius: 50}\n',
    'unknown method': GOOD + 'planner: {method: astar}\n',
    'method a list': GOOD + 'planner: {method: [verlet]}\n',
    'planner a list': GOOD + 'planner: [1, 2]\n',
    'unknown top key': GOOD + 'fields: 3\n',
    'start outside': replace('start: [1.0, 1.0]', 'start: [100.0, 1.0]'),
    'goal inside the obstacle': replace('goal: [13.0, 5.0]', 'goal: [7.0, 3.0]'),
    'start missing': GOOD.replace('start: [1.0, 1.0]\n', ''),
    'obstacles a mapping': GOOD.split('obstacles:')[0] + 'obstacles: {a: 1}\n',
    'obstacle without shape': GOOD.split('obstacles:')[0] + 'obstacles: [{name: a}]\n',
    'obstacle with both shapes': GOOD.split('obstacles:')[0]
    + 'obstacles: [{circle: {center: [7, 3], radius: 1}, polygon: [[1, 1], [2, 1], [2, 2]]}]\n',
    'circle radius zero': replace('radius: 0.5', 'radius: 0'),
    'circle radius nan': replace('radius: 0.5', 'radius: .nan'),
    'polygon of two points': GOOD.split('obstacles:')[0]
    + 'obstacles: [{polygon: [[1, 1], [2, 2]]}]\n',
    'self-intersecting polygon': GOOD.split('obstacles:')[0]
    + 'obstacles: [{polygon: [[5, 1], [6, 2], [6, 1], [5, 2]]}]\n',
    'polygon of 5000 vertices': GOOD.split('obstacles:')[0]
    + 'obstacles: [{polygon: ['
    + ', '.join(
        f'[{7 + math.cos(2 * math.pi * k / 5000):.6f}, {3 + math.sin(2 * math.pi * k / 5000):.6f}]'
        for k in range(5000)
    )
    + ']}]\n',
    '6000 obstacles': GOOD.split('obstacles:')[0]
    + 'obstacles:\n'
    + ''.join('  - {circle: {center: [7.0, 0.5], radius: 0.01}}\n' for _ in range(6000)),
    'duplicate obstacle names': GOOD
    + '  - {name: a, circle: {center: [3.0, 3.0], radius: 0.5}}\n',
    'negative gain': replace('radius: 0.5}', 'radius: 0.5}, repulsive_gain: -1'),
    'velocity of three': replace('radius: 0.5}', 'radius: 0.5}, velocity: [1, 2, 3]'),
    # the air (aerodynamics and wind)
    'aerodynamics a string': GOOD + 'aerodynamics: "yes"\n',
    'aerodynamics a number': GOOD + 'aerodynamics: 1\n',
    'wind without aerodynamics': GOOD + 'wind: {velocity: [6.0, 0.0, 0.0]}\n',
    'wind a list': GOOD + 'aerodynamics: true\nwind: [6.0, 0.0, 0.0]\n',
    'wind of two': GOOD + 'aerodynamics: true\nwind: {velocity: [6.0, 0.0]}\n',
    'wind strings': GOOD + 'aerodynamics: true\nwind: {velocity: ["6", "0", "0"]}\n',
    'wind nan': GOOD + 'aerodynamics: true\nwind: {velocity: [.nan, 0.0, 0.0]}\n',
    'wind inf': GOOD + 'aerodynamics: true\nwind: {velocity: [0.0, -.inf, 0.0]}\n',
    'wind 1e308': GOOD + 'aerodynamics: true\nwind: {velocity: [1.0e308, 1.0e308, 0.0]}\n',
    'wind 40 m/s': GOOD + 'aerodynamics: true\nwind: {velocity: [24.0, 24.0, 24.0]}\n',
    'gusts unknown': GOOD + 'aerodynamics: true\nwind: {gusts: hurricane}\n',
    'gusts a number': GOOD + 'aerodynamics: true\nwind: {gusts: 3}\n',
    'gusts a list': GOOD + 'aerodynamics: true\nwind: {gusts: [light, severe]}\n',
    'gusts without aerodynamics': GOOD + 'wind: {gusts: light}\n',
    'seed negative': GOOD + 'aerodynamics: true\nwind: {gusts: light, seed: -1}\n',
    'seed a float': GOOD + 'aerodynamics: true\nwind: {gusts: light, seed: 7.5}\n',
    'seed a string': GOOD + 'aerodynamics: true\nwind: {gusts: light, seed: "7"}\n',
    'seed a boolean': GOOD + 'aerodynamics: true\nwind: {gusts: light, seed: true}\n',
    'seed 2**64': GOOD + f'aerodynamics: true\nwind: {{gusts: light, seed: {2**64}}}\n',
    'seed of 4000 digits': GOOD + 'aerodynamics: true\nwind: {seed: ' + '9' * 4000 + '}\n',
    'seed nan': GOOD + 'aerodynamics: true\nwind: {gusts: light, seed: .nan}\n',
    # the controller (its disturbance rejection)
    'controller a list': GOOD + 'controller: [integral]\n',
    'controller unknown key': GOOD + 'controller: {integral_gain: 0.3}\n',
    'rejection unknown': GOOD + 'controller: {disturbance_rejection: pid}\n',
    'rejection a number': GOOD + 'controller: {disturbance_rejection: 1}\n',
    'rejection null': GOOD + 'controller: {disturbance_rejection: null}\n',
    'rejection a list': GOOD + 'controller: {disturbance_rejection: [integral, observer]}\n',
    'rejection of 5000 chars': GOOD + 'controller: {disturbance_rejection: ' + 'i' * 5000 + '}\n',
    'gains unknown': GOOD + 'controller: {gains: stiff}\n',
    'gains a number': GOOD + 'controller: {gains: 20}\n',
    'gains null': GOOD + 'controller: {gains: null}\n',
    'gains a mapping': GOOD + 'controller: {gains: {position_kp_xy: 12}}\n',
    'gains of 5000 chars': GOOD + 'controller: {gains: ' + 'g' * 5000 + '}\n',
    'gains a path': GOOD + 'controller: {gains: ../gust}\n',
    'gains with NUL': GOOD + 'controller: {gains: "gust\\0"}\n',
    'gains with ESC': GOOD + 'controller: {gains: "\\e[2Jgust"}\n',
    'gains 1e308': GOOD + 'controller: {gains: 1.0e+308}\n',
    'gust gains, delay 1e308': GOOD + 'controller: {gains: gust}\nodometry: {delay: 1.0e+308}\n',
    'gust gains, rate 1e-300': GOOD + 'controller: {gains: gust}\nodometry: {rate: 1.0e-300}\n',
    # the gust set on odometry later than its attitude loop holds with
    'gust gains, 100 ms late': GOOD + 'controller: {gains: gust}\nodometry: {delay: 0.1}\n',
    'gust gains, 12.5 Hz': GOOD + 'controller: {gains: gust}\nodometry: {delay: 0.06, rate: 12.5}'
    '\n',
    'gust gains, 1 s late': GOOD + 'controller: {gains: gust}\nodometry: {delay: 1.0, rate: 1}\n',
    'field of 400 digits': GOOD.replace('[14.0, 6.0]', '[' + '9' * 400 + ', 6.0]'),
    'goal of 400 digits': GOOD.replace('[13.0, 5.0]', '[13.0, -' + '9' * 400 + ']'),
    'wind of 4000 digits': (
        GOOD + 'aerodynamics: true\nwind: {velocity: [' + '9' * 4000 + ', 0, 0]}\n'
    ),
    'wind key unknown': GOOD + 'aerodynamics: true\nwind: {gust: light}\n',
    # what the vehicle knows (sensing)
    'sensing a list': GOOD + 'sensing: [lidar]\n',
    'sensing a string': GOOD + 'sensing: lidar\n',
    'sensing mode unknown': GOOD + 'sensing: {mode: radar}\n',
    'sensing mode a number': GOOD + 'sensing: {mode: 1}\n',
    'sensing key unknown': GOOD + 'sensing: {mode: lidar, fov: 3.14}\n',
    'sensing keys with mode known': GOOD + 'sensing: {beams: 90}\n',
    'sensing beams 0': GOOD + 'sensing: {mode: lidar, beams: 0}\n',
    'sensing beams negative': GOOD + 'sensing: {mode: lidar, beams: -5}\n',
    'sensing beams a float': GOOD + 'sensing: {mode: lidar, beams: 90.5}\n',
    'sensing beams a boolean': GOOD + 'sensing: {mode: lidar, beams: true}\n',
    'sensing beams 2**63': GOOD + f'sensing: {{mode: lidar, beams: {2**63}}}\n',
    'sensing beams of 4000 digits': GOOD + 'sensing: {mode: lidar, beams: ' + '9' * 4000 + '}\n',
    'sensing range 0': GOOD + 'sensing: {mode: lidar, range: 0}\n',
    'sensing range 1e308': GOOD + 'sensing: {mode: lidar, range: 1.0e308}\n',
    'sensing range nan': GOOD + 'sensing: {mode: lidar, range: .nan}\n',
    'sensing range inf': GOOD + 'sensing: {mode: lidar, range: .inf}\n',
    'sensing range a string': GOOD + 'sensing: {mode: lidar, range: "8"}\n',
    'sensing rate 0': GOOD + 'sensing: {mode: lidar, rate: 0}\n',
    'sensing rate 5e-324': GOOD + 'sensing: {mode: lidar, rate: 5.0e-324}\n',
    'sensing rate 1e6': GOOD + 'sensing: {mode: lidar, rate: 1.0e6}\n',
    'sensing noise negative': GOOD + 'sensing: {mode: lidar, noise: -0.01}\n',
    'sensing noise 1e308': GOOD + 'sensing: {mode: lidar, noise: 1.0e308}\n',
    'sensing dropout 1': GOOD + 'sensing: {mode: lidar, dropout: 1.0}\n',
    'sensing dropout negative': GOOD + 'sensing: {mode: lidar, dropout: -0.5}\n',
    'sensing dropout nan': GOOD + 'sensing: {mode: lidar, dropout: .nan}\n',
    'sensing seed negative': GOOD + 'sensing: {mode: lidar, seed: -1}\n',
    'sensing seed 2**64': GOOD + f'sensing: {{mode: lidar, seed: {2**64}}}\n',
    'sensing seed a float': GOOD + 'sensing: {mode: lidar, seed: 1.5}\n',
    'sensing unknown other': GOOD + 'sensing: {mode: lidar, unknown: maybe}\n',
    'sensing unknown a boolean': GOOD + 'sensing: {mode: lidar, unknown: true}\n',
    'sensing nested': GOOD + 'sensing: {mode: {mode: lidar}}\n',
    # the odometry sensor
    'odometry a list': GOOD + 'odometry: [0.03, 0.05]\n',
    'odometry a string': GOOD + 'odometry: noisy\n',
    'odometry key unknown': GOOD + 'odometry: {position_sigma: 0.03}\n',
    'odometry noise negative': GOOD + 'odometry: {position_noise: -0.01}\n',
    'odometry noise nan': GOOD + 'odometry: {velocity_noise: .nan}\n',
    'odometry noise inf': GOOD + 'odometry: {attitude_noise: .inf}\n',
    'odometry noise 1e308': GOOD + 'odometry: {rate_noise: 1.0e308}\n',
    'odometry noise a string': GOOD + 'odometry: {position_noise: "0.03"}\n',
    'odometry noise a boolean': GOOD + 'odometry: {position_noise: true}\n',
    'odometry noise a list': GOOD + 'odometry: {position_noise: [0.03, 0.03, 0.01]}\n',
    'odometry noise of 4000 digits': GOOD + 'odometry: {position_noise: ' + '9' * 4000 + '}\n',
    'odometry delay negative': GOOD + 'odometry: {delay: -0.02}\n',
    'odometry delay 1e9 s': GOOD + 'odometry: {delay: 1.0e9}\n',
    'odometry rate negative': GOOD + 'odometry: {rate: -50}\n',
    'odometry rate 1e6 Hz': GOOD + 'odometry: {rate: 1000000}\n',
    'odometry drop 1': GOOD + 'odometry: {drop: 1.0}\n',
    'odometry drop negative': GOOD + 'odometry: {drop: -0.1}\n',
    'odometry drop nan': GOOD + 'odometry: {drop: .nan}\n',
    'odometry seed a float': GOOD + 'odometry: {seed: 7.5}\n',
    'odometry seed 2**64': GOOD + f'odometry: {{seed: {2**64}}}\n',
}


@pytest.mark.parametrize('name', sorted(CASES))
def test_a_hostile_scenario_is_refused_in_one_line(name, tmp_path, capsys):
    path = tmp_path / 'hostile.yaml'
    content = CASES[name]
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    assert apf_plan([str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == ''
    lines = err.strip().splitlines()
    assert len(lines) == 1, err[:2000]
    assert lines[0].startswith('apf_plan: invalid scenario: ') and str(path) in lines[0]
    assert len(lines[0]) < 400 + len(str(path))  # an excerpt, never the whole value
    assert 'Traceback' not in err


def test_the_good_scenario_plans(tmp_path, capsys):
    path = tmp_path / 'ok.yaml'
    path.write_text(GOOD)
    assert apf_plan([str(path)]) == 0


@pytest.mark.parametrize(
    'name', ['alias bomb 9 levels', 'invalid utf-8', 'field 1e9 m', 'spacing 1e-7 m']
)
def test_apf_mission_refuses_it_before_starting_anything(name, tmp_path):
    path = tmp_path / 'hostile.yaml'
    content = CASES[name]
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    run = subprocess.run(
        [executable('apf_mission'), str(path), '--bag', str(tmp_path / 'b.mcap')],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 2, run.stdout + run.stderr
    assert 'Traceback' not in run.stderr and len(run.stderr.strip().splitlines()) == 1
    assert not (tmp_path / 'b.mcap').exists()


# --- magnitudes, sizes and strings: every numeric key and every string of the format ---

BASE: dict = {
    'name': 'hostile',
    'field': {'size': [14.0, 6.0]},
    'start': [1.0, 1.0],
    'goal': [13.0, 5.0],
    'altitude': 1.0,
    'obstacles': [
        {
            'name': 'a',
            'circle': {'center': [7.0, 3.0], 'radius': 0.5},
            'repulsive_gain': 1.0,
            'velocity': [0.0, 0.0],
        },
        {'name': 'b', 'polygon': [[3.0, 4.0], [4.0, 4.0], [4.0, 5.0]]},
    ],
    'planner': {
        'attractive_gain': 0.8,
        'repulsive_gain': 1.0,
        'influence_distance': 0.5,
        'point_spacing': 0.2,
        'attractive_threshold': 1.0,
        'step_size': 0.05,
        'goal_tolerance': 0.1,
        'max_iterations': 4000,
        'robot_radius': 0.0,
        'grid_resolution': 0.1,
        'min_grid_resolution': 0.0005,
        'repulsion_weight': 0.25,
        'clearance_margin': 0.05,
        'corner_radius': 0.3,
    },
}
NUMERIC_KEYS = [
    ('field', 'size', 0),
    ('field', 'size', 1),
    ('start', 0),
    ('start', 1),
    ('goal', 0),
    ('goal', 1),
    ('altitude',),
    ('obstacles', 0, 'circle', 'center', 0),
    ('obstacles', 0, 'circle', 'radius'),
    ('obstacles', 0, 'repulsive_gain'),
    ('obstacles', 0, 'velocity', 0),
    ('obstacles', 1, 'polygon', 2, 0),
    *(('planner', key) for key in BASE['planner'] if key != 'max_iterations'),
]
HUGE = (1e308, -1e308, 1e12, -1e12)  # refused: no such mission
TINY = (5e-324, 1e-300, -5e-324)  # refused, or planned without a warning
HUGE_COUNTS = (10**18, 2**63, -(2**63))


def key_name(path: tuple) -> str:
    return '.'.join(map(str, path))


def with_value(path: tuple, value) -> dict:
    raw = copy.deepcopy(BASE)
    node = raw
    for step in path[:-1]:
        node = node[step]
    node[path[-1]] = value
    return raw


def with_planner(**values) -> dict:
    raw = copy.deepcopy(BASE)
    raw['planner'].update(values)
    return raw


def with_vehicles(*vehicles: dict) -> dict:
    raw = copy.deepcopy(BASE)
    del raw['start'], raw['goal']
    raw['vehicles'] = list(vehicles)
    return raw


def vehicle(name='uav1', **extra) -> dict:
    return {'name': name, 'start': [1.0, 1.0], 'goal': [13.0, 5.0], **extra}


REFUSED: dict[str, dict] = {
    **{
        f'{key_name(path)} = {value:g}': with_value(path, value)
        for path in NUMERIC_KEYS
        for value in HUGE
    },
    **{
        f'planner.max_iterations = {value}': with_planner(max_iterations=value)
        for value in HUGE_COUNTS
    },
    # sizes: a field that is no field, fine steps on a large one
    'field 10 km x 1 mm': with_value(('field', 'size'), [10_000.0, 0.001]),
    'field 10 km x 10 km, 1 mm spacing': {
        **with_planner(point_spacing=0.001),
        'field': {'size': [10_000.0, 10_000.0]},
    },
    'a mover at 1e300 m/s': with_value(('obstacles', 0, 'velocity'), [1e300, 0.0]),
    'a mover at 71 + 71 m/s': with_value(('obstacles', 0, 'velocity'), [71.0, 71.0]),
    'a robot of 1 km': with_planner(robot_radius=1000.0),
    'a start touching the west wall': with_value(('start',), [0.2, 3.0]),
    'a start touching obstacle a': with_value(('start',), [7.0, 3.7]),
    'a goal on the wall, robot 0.37 m': {**with_planner(robot_radius=0.37), 'goal': [13.8, 3.0]},
    'an altitude the vehicle touches the ground at': with_value(('altitude',), 0.3),
    # names that look like paths, control characters, long strings
    **{
        f'name {text!r}': with_value(('name',), text)
        for text in (
            '/etc/x',
            '../../x',
            'a/b',
            '.hidden',
            '..',
            '-rf',
            'a b',
            'a\x00b',
            'a\x1b[31mb',
            'a\nb',
            'caf\xe9',
            'n' * 65,
            '',
        )
    },
    **{
        f'vehicle name {text!r}': with_vehicles(vehicle(text))
        for text in ('a__b', '1a', 'a_', '_a', '/uav1', 'uav 1', 'u\x00', 'u\x1b', 'u' * 65)
    },
    'obstacle name with ESC': with_value(('obstacles', 0, 'name'), 'a\x1b]0;owned\x07'),
    'obstacle name with NUL': with_value(('obstacles', 0, 'name'), 'a\x00'),
    'obstacle name with a bidi override': with_value(('obstacles', 0, 'name'), 'a\u202eb'),
    'obstacle name with a zero-width space': with_value(('obstacles', 0, 'name'), 'a\u200b'),
    'vehicle_file with NUL': with_vehicles(vehicle(vehicle_file='heavy\x00.yaml')),
    'vehicle_file with ESC': with_vehicles(vehicle(vehicle_file='\x1b[2Jheavy.yaml')),
    'a parameter value with NUL': with_vehicles(
        vehicle(parameters={'planner': {'frame_id': 'map\x00'}})
    ),
    'a parameter name with ESC': with_vehicles(
        vehicle(parameters={'controller': {'\x1b[31mmax_speed': 1.0}})
    ),
    '65 vehicles': with_vehicles(
        *(
            {'name': f'v{k}', 'start': [0.5 + k * 0.2, 1.0], 'goal': [0.5 + k * 0.2, 5.0]}
            for k in range(65)
        )
    ),
}
SURVIVE: dict[str, dict] = {
    f'{key_name(path)} = {value:g}': with_value(path, value)
    for path in NUMERIC_KEYS
    for value in TINY
}
SURVIVE.update(
    {
        # the largest the limits allow: planned in bounded memory, or refused in one line
        'field 10 km x 0.7 m, 0.1 mm grid': {
            **with_planner(method='navigation', grid_resolution=1e-4, min_grid_resolution=1e-4),
            'field': {'size': [10_000.0, 0.7]},
            'start': [0.35, 0.35],
            'goal': [9_999.5, 0.35],
            'obstacles': [],
        },
        'spacing 0.1 mm, influence 10 km': with_planner(
            point_spacing=1e-4, influence_distance=1e4
        ),
        'every gain at its limit': with_planner(
            attractive_gain=100.0, repulsive_gain=100.0, repulsion_weight=100.0
        ),
    }
)


def apf_plan_on(raw: dict, tmp_path) -> str:
    path = tmp_path / 'hostile.yaml'
    path.write_text(yaml.safe_dump(raw, allow_unicode=False))
    return str(path)


def test_every_numeric_key_is_probed():
    assert len(NUMERIC_KEYS) == 12 + len(BASE['planner']) - 1
    assert len(REFUSED) + len(SURVIVE) > 150


@pytest.mark.filterwarnings('error::RuntimeWarning')
@pytest.mark.parametrize('name', sorted(REFUSED))
def test_an_insane_magnitude_or_string_is_refused_in_one_line(name, tmp_path, capsys):
    path = apf_plan_on(REFUSED[name], tmp_path)
    assert apf_plan([path]) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert out == '' and len(lines) == 1, err[:2000]
    assert lines[0].startswith(f'apf_plan: invalid scenario: {path}: ')
    assert len(lines[0]) < 400 + len(path)
    assert not any(c in lines[0] for c in '\x00\x1b\x07\n'), 'a control character printed'


@pytest.mark.filterwarnings('error::RuntimeWarning')
@pytest.mark.parametrize('name', sorted(SURVIVE))
def test_a_tiny_or_largest_allowed_value_plans_or_is_refused_cleanly(name, tmp_path, capsys):
    # A RuntimeWarning (an overflow, a division by zero in the field's math) is an error.
    path = apf_plan_on(SURVIVE[name], tmp_path)
    status = apf_plan([path])
    out, err = capsys.readouterr()
    if status == 2:
        assert out == '' and len(err.strip().splitlines()) == 1, err[:2000]
    else:
        assert status in (0, 1) and err == '', err[:2000]
        assert out.startswith('scenario hostile, method ')


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    path=st.sampled_from(NUMERIC_KEYS),
    value=st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(min_value=-(2**70), max_value=2**70),
        st.text(max_size=5),
        st.booleans(),
        st.none(),
    ),
)
def test_any_value_of_any_key_loads_or_is_one_scenario_error(path, value):
    # The loader alone (no plan): a Scenario whose numbers are inside the Limits, or a
    # ScenarioError of one line naming the key; never another exception.
    try:
        scenario = parse_scenario(with_value(path, value))
    except ScenarioError as err:
        message = str(err)
        assert '\n' not in message and ': ' in message
        return
    assert (
        MIN_FIELD_SIDE
        <= scenario.field_size.min()
        <= scenario.field_size.max()
        <= (MAX_FIELD_SIDE)
    )
    p = scenario.planner
    assert max(p.attractive_gain, p.repulsive_gain, p.repulsion_weight) <= MAX_GAIN
    assert all(np.hypot(*o.velocity) <= MAX_OBSTACLE_SPEED for o in scenario.obstacles)


# -- a map scenario's hostile cases: each refused by apf_plan in one line, exit 2 ---------

MAP_YAML = (
    'image: {image}\nresolution: {resolution}\norigin: [{ox}, 0.0, 0.0]\nnegate: 0\n'
    'occupied_thresh: {occupied}\nfree_thresh: 0.196\n'
)


def write_map_world(folder, image='m.pgm', resolution='0.1', ox='0.0', occupied='0.65'):
    """A free 40 x 30 cell room (a one-cell wall around it) and its map YAML."""
    pixels = np.full((30, 40), 254, dtype=np.uint8)
    pixels[0, :] = pixels[-1, :] = pixels[:, 0] = pixels[:, -1] = 0
    Image.fromarray(pixels).save(folder / 'm.pgm')
    text = MAP_YAML.format(image=image, resolution=resolution, ox=ox, occupied=occupied)
    (folder / 'm.yaml').write_text(text)


MAP_GOOD = 'name: on_map\nmap: m.yaml\nstart: [0.8, 0.8]\ngoal: [3.2, 2.2]\n'

MAP_CASES: dict[str, tuple[str, dict]] = {
    'map and field': (MAP_GOOD + 'field: {size: [4, 3]}\n', {}),
    'map missing': (MAP_GOOD.replace('m.yaml', 'absent.yaml'), {}),
    'map is /dev/zero': (MAP_GOOD.replace('m.yaml', '/dev/zero'), {}),
    'map is /etc/passwd': (MAP_GOOD.replace('m.yaml', '/etc/passwd'), {}),
    'map is a directory': (MAP_GOOD.replace('m.yaml', '.'), {}),
    'map name with NUL': (MAP_GOOD.replace('m.yaml', '"m\\0.yaml"'), {}),
    'map name with ESC': (MAP_GOOD.replace('m.yaml', '"m\\e.yaml"'), {}),
    'map a number': (MAP_GOOD.replace('m.yaml', '42'), {}),
    'map a list': (MAP_GOOD.replace('m.yaml', '[m.yaml]'), {}),
    'image missing': (MAP_GOOD, {'image': 'gone.pgm'}),
    'image /etc/passwd': (MAP_GOOD, {'image': '/etc/passwd'}),
    'image /dev/zero': (MAP_GOOD, {'image': '/dev/zero'}),
    'resolution 1e308': (MAP_GOOD, {'resolution': '1.0e308'}),
    'resolution nan': (MAP_GOOD, {'resolution': '.nan'}),
    'resolution zero': (MAP_GOOD, {'resolution': '0'}),
    'origin 1e300': (MAP_GOOD, {'ox': '1.0e300'}),
    'thresholds crossed': (MAP_GOOD, {'occupied': '0.1'}),
    'unknown maybe': (MAP_GOOD + 'unknown: maybe\n', {}),
    'unknown without a map': (GOOD + 'unknown: free\n', {}),
    'start in the wall': (MAP_GOOD.replace('[0.8, 0.8]', '[0.05, 0.05]'), {}),
    'goal outside the map': (MAP_GOOD.replace('[3.2, 2.2]', '[30.0, 2.2]'), {}),
}


@pytest.mark.parametrize('name', sorted(MAP_CASES))
def test_a_hostile_map_scenario_is_refused_in_one_line(name, tmp_path, capsys):
    scenario, map_keys = MAP_CASES[name]
    write_map_world(tmp_path, **map_keys)
    path = tmp_path / 'hostile.yaml'
    path.write_text(scenario)
    assert apf_plan([str(path)]) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert out == '' and len(lines) == 1, err[:2000]
    assert lines[0].startswith('apf_plan: invalid scenario: ') and 'Traceback' not in err
    assert '\x00' not in err and '\x1b' not in err


def test_the_good_map_scenario_plans(tmp_path, capsys):
    write_map_world(tmp_path)
    path = tmp_path / 'ok.yaml'
    path.write_text(MAP_GOOD)
    assert apf_plan([str(path)]) == 0
