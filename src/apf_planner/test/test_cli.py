"""apf_plan: summary, --json contract, --plot; a bad scenario exits 2 with one line."""

import json
import subprocess
import sys

import pytest
import yaml

from apf_planner.plan_cli import main

VALID = {
    'name': 't',
    'field': {'size': [14.0, 6.0]},
    'start': [1.0, 1.0],
    'goal': [13.0, 5.0],
    'obstacles': [{'name': 'a', 'circle': {'center': [4.0, 3.0], 'radius': 0.8}}],
}
# A few of the invalid scenarios (all of them: apf_world's test_scenario.py).
CASES = {
    'unknown top key': (dict(VALID, colour='red'), 'colour'),
    'start outside': (dict(VALID, start=[15.0, 1.0]), 'start'),
    'goal inside obstacle': (dict(VALID, goal=[4.0, 3.0]), 'goal'),
    'bad method': (dict(VALID, planner={'method': 'magic'}), 'planner.method'),
}


def test_summary_by_default(capsys):
    assert main([]) == 0
    out = capsys.readouterr().out
    assert 'method hybrid: reached' in out and 'local minima   2' in out
    assert 'neglected: center' in out


def test_json_is_one_object(capsys):
    assert main(['--method', 'plain', '--json']) == 1  # a failed plan exits 1
    out = json.loads(capsys.readouterr().out)
    assert out['method'] == 'plain' and out['reached'] is False and out['collided'] is False
    assert out['status'] == 'trapped' and len(out['waypoints']) > 10
    assert out['robot_radius_m'] == 0.37


def test_json_clearance_is_from_the_centre(capsys):
    assert main(['--json']) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['reached'] and out['robot_radius_m'] == 0.37
    assert out['min_clearance_m'] >= out['robot_radius_m'] + 0.05


def test_plot_writes_png(tmp_path, capsys):
    png = tmp_path / 'plan.png'
    assert main(['--plot', str(png)]) == 0
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert png.stat().st_size > 20_000


@pytest.mark.parametrize('case', sorted(CASES))
def test_apf_plan_exits_2_with_one_line(case, tmp_path, capsys):
    raw, key = CASES[case]
    path = tmp_path / 's.yaml'
    path.write_text(yaml.safe_dump(raw))
    assert main([str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert '\n' not in err and key in err and 'Traceback' not in err


def test_apf_plan_subprocess_no_traceback(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('field: {size: [14, 6]}\nstart: [1, 1]\ngoal: [2, 2]\nobstacles: 3\n')
    proc = subprocess.run(
        [sys.executable, '-m', 'apf_planner.plan_cli', str(path)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert 'obstacles' in proc.stderr and 'Traceback' not in proc.stderr
    missing = subprocess.run(
        [sys.executable, '-m', 'apf_planner.plan_cli', str(tmp_path / 'none.yaml')],
        capture_output=True,
        text=True,
    )
    assert missing.returncode == 2 and 'cannot read' in missing.stderr
