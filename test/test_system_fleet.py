"""A fleet with the real nodes, in lockstep: one simulator, and one process per role
hosting every vehicle's planner, controller or mission monitor, each node in its
vehicle's namespace. Two vehicles swap the ends of the
paper's field through its obstacles; four cross at the centre of an empty field; the
swap flown twice ends the same, to the bit. Every vehicle reaches its goal, none touches
another or an obstacle, and the report has a row per vehicle.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from ros_helpers import scenario_path

from apf_mission.mission import MissionConfig, format_report, run_mission
from apf_mission.mission_core import Limits, Outcome
from apf_world.scenario import load_scenario

pytestmark = pytest.mark.ros


def fly(name: str, bag: Path):
    result = run_mission(
        MissionConfig(
            scenario_path=scenario_path(name),
            bag=bag,
            quiet=True,
            plots=False,
            limits=Limits(sim_time=150.0, wall_time=900.0),
        )
    )
    text = format_report(result)
    names = [v.name for v in load_scenario(scenario_path(name)).vehicles]
    assert result.outcome is Outcome.REACHED, text
    assert [v.name for v in result.vehicles] == names, text
    for vehicle in result.vehicles:
        assert vehicle.outcome is Outcome.REACHED, text
        assert vehicle.final_goal_error is not None and vehicle.final_goal_error < 0.25, text
        # One row per vehicle in the report.
        assert any(line.split()[:1] == [vehicle.name] for line in text.splitlines()), text
    fleet = result.analysis['fleet']
    approach = fleet['closest_approach']
    # Collision spheres never touched (and the analysis agrees with the verdicts).
    assert approach['clearance_m'] > 0.0, text
    assert sorted(fleet['vehicles']) == sorted(names)
    return result, text


def odometry(bag: Path) -> dict[str, dict[int, np.ndarray]]:
    """Every vehicle's positions by stamp (ns), from ``/<name>/quad/odom``."""
    out: dict[str, dict[int, np.ndarray]] = {}
    with open(bag, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            parts = channel.topic.strip('/').split('/')
            if parts[1:] == ['quad', 'odom']:
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                p = msg.pose.pose.position
                out.setdefault(parts[0], {})[stamp] = np.array([p.x, p.y, p.z])
    return out


def test_two_vehicles_swap_the_ends_of_the_paper_field_and_repeat_to_the_bit(tmp_path):
    first, text = fly('fleet_swap', tmp_path / 'first.mcap')
    # They pass each other among the obstacles: closer than the field's length, apart.
    approach = first.analysis['fleet']['closest_approach']
    assert approach['distance_m'] < 6.0, text
    assert 'closest approach' in text
    again, _ = fly('fleet_swap', tmp_path / 'again.mcap')
    a, b = odometry(first.bag), odometry(again.bag)
    assert sorted(a) == sorted(b) == ['uav1', 'uav2']
    for name in a:
        common = sorted(set(a[name]) & set(b[name]))
        assert common[0] == 0
        assert len(common) >= 0.95 * min(len(a[name]), len(b[name])), name
        difference = max(np.linalg.norm(a[name][t] - b[name][t]) for t in common)
        assert difference <= 1e-9, f'{name}: largest difference {difference:.3g} m'


def test_four_vehicles_cross_at_the_centre(tmp_path):
    result, text = fly('fleet_cross4', tmp_path / 'cross.mcap')
    # Each flew through the middle of the field on its way (their straight lines meet
    # at [5, 5]); they kept apart there.
    flights = odometry(result.bag)
    assert sorted(flights) == ['uav1', 'uav2', 'uav3', 'uav4']
    for name, track in flights.items():
        points = np.array(list(track.values()))
        assert np.linalg.norm(points[:, :2] - [5.0, 5.0], axis=1).min() < 2.0, name
    assert len(result.analysis['fleet']['pairs']) == 6, text
    # One process per role, hosting every vehicle's node: one controller log, with each
    # vehicle's lines under its own logger, in its own frames as its controller expects.
    logs = sorted((result.report_dir / 'logs').rglob('*controller*.log'))
    assert len(logs) == 1, logs
    text_of_log = logs[0].read_text()
    assert 'frame_id' not in text_of_log, text_of_log[-2000:]
    names = ['uav1', 'uav2', 'uav3', 'uav4']
    for name in names:
        assert f'[{name}.quad_controller]' in text_of_log, text_of_log[-2000:]
    assert sorted(result.node_exit_codes) == sorted(
        ['quad_sim', 'apf_planner', 'quad_controller', 'mission_monitor', 'apf_record']
    )
    # The graph keeps a node per vehicle and role, named as a process per node names it:
    # each one's /rosout lines in the bag, and each vehicle's topics.
    loggers, topics = set(), set()
    with open(result.bag, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            topics.add(channel.topic)
            if channel.topic == '/rosout':
                loggers.add(msg.name)
    for name in names:
        for node in ('quad_controller', 'apf_planner', 'mission_monitor'):
            assert f'{name}.{node}' in loggers, sorted(loggers)
        for topic in ('quad/odom', 'quad/rotor_speed_cmd', 'quad/reference', 'plan'):
            assert f'/{name}/{topic}' in topics, sorted(topics)
