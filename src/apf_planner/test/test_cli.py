"""apf_plan: summary, --json contract, --plot."""

import json

from apf_planner.plan_cli import main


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
