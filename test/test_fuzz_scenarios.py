"""Hostile scenario files: each is refused with one line and exit status 2, before
anything plans or flies, in bounded time and memory (no traceback, no huge message)."""

from __future__ import annotations

import math
import subprocess

import pytest
from ros_helpers import executable

from apf_planner.plan_cli import main as apf_plan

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
