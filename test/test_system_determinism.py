"""Replans in lockstep are deterministic (docs/interfaces.md, 'Replans in lockstep').

The moving-obstacle mission, which replans every half second of sim time, is flown
twice in lockstep with the real nodes, the second time beside a CPU hog on every core:
the two bags hold the same plans, stamped with the same effective times, the same
answers of the planner, and odometry equal to 1e-9 m at every common stamp.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from ros_helpers import scenario_path

from apf_analysis.analyze import END_VERDICT
from apf_mission.mission import MissionConfig, format_report, run_mission
from apf_mission.mission_core import Limits, Outcome
from quad_model.vehicle import load_vehicle_params, vehicle_radius

pytestmark = pytest.mark.ros

HOG = 'import time\nend = time.monotonic() + 300\nwhile time.monotonic() < end:\n    pass\n'


def logs(result) -> str:
    return '\n'.join(
        f'--- {p.name}\n{p.read_text()[-3000:]}'
        for p in sorted((result.report_dir / 'logs').glob('*.log'))
    )


def ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def read_bag(bag: Path) -> dict:
    out: dict = {'odom': {}, 'plans': [], 'sync': [], 'trajectories': [], 'world': {}}
    wanted = ['/quad/odom', '/plan', '/planner/sync', '/quad/trajectory', '/world/obstacles']
    with open(bag, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=wanted):
            if channel.topic == '/quad/odom':
                p = msg.pose.pose.position
                out['odom'][ns(msg.header.stamp)] = np.array([p.x, p.y, p.z])
            elif channel.topic == '/plan':
                points = [[q.pose.position.x, q.pose.position.y] for q in msg.poses]
                out['plans'].append((ns(msg.header.stamp), np.array(points)))
            elif channel.topic == '/planner/sync':
                out['sync'].append(json.loads(msg.data))
            elif channel.topic == '/quad/trajectory':
                out['trajectories'].append(ns(msg.header.stamp))
            elif msg.markers:
                out['world'][ns(msg.markers[0].header.stamp)] = msg
    return out


def fly(bag: Path):
    return run_mission(
        MissionConfig(
            scenario_path=scenario_path('moving'),
            bag=bag,
            plots=False,
            quiet=True,
            limits=Limits(sim_time=60.0, wall_time=400.0),
        )
    )


@pytest.fixture(scope='module')
def two_flights(tmp_path_factory):
    out = tmp_path_factory.mktemp('determinism')
    first = fly(out / 'quiet.mcap')
    hogs = [
        subprocess.Popen([sys.executable, '-c', HOG]) for _ in range(max(2, os.cpu_count() or 2))
    ]
    try:
        second = fly(out / 'hogged.mcap')
        alive = [h.poll() is None for h in hogs]
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    return first, second, alive


def test_the_moving_mission_replans_and_reaches_its_goal_both_times(two_flights):
    first, second, alive = two_flights
    assert all(alive), 'a CPU hog stopped before the second flight ended'
    for result in (first, second):
        assert result.outcome is Outcome.REACHED, f'{result.reason}\n{logs(result)}'
        assert result.bag_finalized
    bag = read_bag(first.bag)
    assert len(bag['plans']) >= 5, 'too few replans to say anything about them'


def test_every_plan_is_stamped_with_the_effective_time_of_its_check(two_flights):
    first, _, _ = two_flights
    bag = read_bag(first.bag)
    answers = bag['sync']
    # One answer per check, at every 0.5 s of sim time from 0, each on the odometry
    # stamped at its check, its plan effective planning_latency (0.1 s) later.
    checks = [a['check_ns'] for a in answers]
    assert checks == [500_000_000 * k for k in range(len(answers))]
    for a in answers[1:]:
        assert a['input_ns'] == a['check_ns'] and a['effective_ns'] == a['input_ns'] + 100_000_000
        assert a['input_ns'] in bag['odom'] and a['input_ns'] in bag['world']
    replanned = [a['effective_ns'] for a in answers if a['replanned']]
    assert [stamp for stamp, _ in bag['plans']] == replanned
    # The controller switched to each plan at its time: a trajectory starts at each plan's
    # stamp (to the trajectory's 10 ms sampling grid), never before it.
    starts = bag['trajectories']
    assert len(starts) == len(replanned)
    for start, effective in zip(starts[1:], replanned[1:], strict=True):
        assert effective - 10_000_000 < start <= effective


def test_two_lockstep_flights_one_beside_a_cpu_hog_give_the_same_bag(two_flights):
    first, second, _ = two_flights
    a, b = read_bag(first.bag), read_bag(second.bag)
    # The verdict is the monitor's, on odometry stamps: the same time in both. After it,
    # sim time runs on until the simulator hears of it, as long as the machine makes it.
    verdict = first.analysis['flight_end_s']
    assert first.analysis['flight_end'] == END_VERDICT
    assert second.analysis['flight_end_s'] == verdict
    verdict_ns = round(verdict * 1e9)
    assert [s for s in a['sync'] if s['check_ns'] <= verdict_ns] == [
        s for s in b['sync'] if s['check_ns'] <= verdict_ns
    ]
    assert len(a['plans']) == len(b['plans'])
    for (stamp_a, points_a), (stamp_b, points_b) in zip(a['plans'], b['plans'], strict=True):
        assert stamp_a == stamp_b
        assert np.array_equal(points_a, points_b)
    assert a['trajectories'] == b['trajectories']
    common = sorted(set(a['odom']) & set(b['odom']))
    # Both flights hold at the same verdict: all but the last few stamps are common.
    assert len(common) >= 0.95 * max(len(a['odom']), len(b['odom']))
    diff = max(float(np.abs(a['odom'][s] - b['odom'][s]).max()) for s in common)
    assert diff <= 1e-9, f'odometry differs by {diff} m'


def test_the_report_gives_the_closest_approach_to_the_moving_obstacle(two_flights):
    first, second, _ = two_flights
    approaches = [r.analysis['moving_obstacles'] for r in (first, second)]
    # Only the drifter moves (the post does not); the same flight gives the same figure.
    assert [[m['obstacle'] for m in a] for a in approaches] == [['drifter'], ['drifter']]
    drifter = approaches[0][0]
    assert drifter == approaches[1][0]
    assert drifter['closest_approach_m'] > vehicle_radius(load_vehicle_params(''))
    assert drifter['closest_approach_m'] >= first.analysis['min_clearance_m']
    # It drifts at 0.15 m/s (bouncing off no wall in this flight) for the whole flight.
    flight_time = first.analysis['flight_time_s']
    assert drifter['track_length_m'] == pytest.approx(0.15 * flight_time, abs=0.02)
    text = format_report(first)
    assert 'closest approach' in text and 'to drifter (moving)' in text
    summary = first.summary()
    assert summary['closest_approaches'] == approaches[0]
    assert summary['evasive_actions'] == []
