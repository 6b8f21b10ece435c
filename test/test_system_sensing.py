"""A mission flown on the LiDAR's scans through the nodes (``sensing: {mode: lidar}``,
test/scenarios/sensed.yaml): the simulator publishes ``scan``, the planner builds the map
from it, publishes ``planner/map`` and replans when the scan shows its plan through the
block; the vehicle reaches the goal without touching the true world, and the bag holds
the scans and the maps, the last one agreeing with the truth where it knows."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from ros_helpers import scenario_path

from apf_mission.mission import MissionConfig, run_mission
from apf_mission.mission_core import Limits, Outcome
from apf_world.scenario import load_scenario

pytestmark = pytest.mark.ros

BLOCK = (3.6, 1.2, 4.2, 2.8)  # the scenario's block, x0 y0 x1 y1


@pytest.fixture(scope='module')
def flight(tmp_path_factory):
    out = tmp_path_factory.mktemp('sensed')
    return run_mission(
        MissionConfig(
            scenario_path=scenario_path('sensed'),
            bag=out / 'sensed.mcap',
            quiet=True,
            limits=Limits(sim_time=60.0, wall_time=240.0),
        )
    )


def messages(bag, topic):
    with open(bag, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [msg for _, _, _, msg in reader.iter_decoded_messages(topics=[topic])]


def test_the_sensed_mission_reaches_the_goal_clear_of_the_block(flight):
    assert flight.outcome is Outcome.REACHED, flight.reason
    assert not any(s.get('collided') for s in flight.statuses)
    a = flight.analysis
    assert a is not None and a['collided'] is False and a['min_clearance_m'] > 0.0
    # The first plan, told nothing, runs straight through the block; a later one around it.
    assert len(flight.plans) >= 2


def test_the_bag_holds_the_scans_and_the_map_built(flight):
    scans = messages(flight.bag, '/scan')
    assert len(scans) > 20
    scan = scans[-1]
    assert scan.header.frame_id == 'laser' and len(scan.ranges) == 180
    assert scan.angle_increment == pytest.approx(2 * math.pi / 180)
    assert all(r >= scan.range_min or math.isinf(r) or math.isnan(r) for r in scan.ranges)
    # From t = 0, every scan period (the start gate waits for the recorder on scan).
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in scans]
    assert sorted(set(stamps))[:10] == [100_000_000 * k for k in range(10)]
    maps = messages(flight.bag, '/planner/map')
    assert maps, 'no map was published'
    grid = maps[-1]
    assert grid.header.frame_id == 'map' and grid.info.resolution == pytest.approx(0.1)
    cells = np.array(grid.data, dtype=np.int8).reshape(grid.info.height, grid.info.width)
    xs = grid.info.origin.position.x + (np.arange(grid.info.width) + 0.5) * 0.1
    ys = grid.info.origin.position.y + (np.arange(grid.info.height) + 0.5) * 0.1
    gx, gy = np.meshgrid(xs, ys)
    inside = (gx > BLOCK[0]) & (gx < BLOCK[2]) & (gy > BLOCK[1]) & (gy < BLOCK[3])
    x0, y0, x1, y1 = BLOCK
    far = (gx < x0 - 0.15) | (gx > x1 + 0.15) | (gy < y0 - 0.15) | (gy > y1 + 0.15)
    assert (cells[inside] == 100).any()  # the block was seen
    assert not (cells[inside] == 0).any()  # never read free
    assert not (cells[far] == 100).any()  # nothing seen where there is nothing
    assert (cells == 0).mean() > 0.5  # most of the field seen free
    scenario = load_scenario(scenario_path('sensed'))
    assert grid.info.width == round(scenario.field_size[0] / 0.1)


def test_the_analysis_draws_the_map_built_beside_the_world(flight):
    from PIL import Image

    from apf_analysis.analyze import analyze_bag

    _, data, _ = analyze_bag(flight.bag)
    assert data.built_map is not None
    assert data.built_map.blocked.any() and (data.built_map.cells == 0).mean() > 0.5
    field = next(p for p in flight.plots if p.name == 'field.png')
    width, height = Image.open(field).size
    assert width > 2.5 * height  # two panels: the world and the map as built


def by_stamp(bag, topic):
    """The messages of ``topic`` by header stamp (ns), the first of each."""
    out = {}
    for msg in messages(bag, topic):
        out.setdefault(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, msg)
    return out


def test_the_sensed_mission_flown_twice_is_the_same_flight_to_the_bit(flight, tmp_path):
    again = run_mission(
        MissionConfig(
            scenario_path=scenario_path('sensed'),
            bag=tmp_path / 'again.mcap',
            quiet=True,
            limits=Limits(sim_time=60.0, wall_time=240.0),
        )
    )
    assert again.outcome is Outcome.REACHED, again.reason
    # Each check planned on the map of exactly the scans stamped up to its input: the
    # same answers, the same plans at the same stamps, the same maps, the same track.
    first, second = (by_stamp(f.bag, '/quad/odom') for f in (flight, again))
    common = sorted(set(first) & set(second))
    assert len(common) > 0.9 * min(len(first), len(second))
    for s in common:
        a, b = first[s].pose.pose.position, second[s].pose.pose.position
        assert (a.x, a.y, a.z) == (b.x, b.y, b.z), f'the flights part at {s * 1e-9:.2f} s'
    end = min(common[-1], round(flight.analysis['flight_end_s'] * 1e9))
    answers = [
        [m.data for m in messages(f.bag, '/planner/sync') if json.loads(m.data)['check_ns'] <= end]
        for f in (flight, again)
    ]
    assert answers[0] == answers[1] and any('blocked' in a for a in answers[0])
    plans = [
        [(s, [(p.pose.position.x, p.pose.position.y) for p in m.poses])
         for s, m in by_stamp(f.bag, '/plan').items() if s <= end]
        for f in (flight, again)
    ]  # fmt: skip
    assert plans[0] == plans[1] and len(plans[0]) >= 2
    maps = [by_stamp(f.bag, '/planner/map') for f in (flight, again)]
    for s in sorted(set(maps[0]) & set(maps[1])):
        assert list(maps[0][s].data) == list(maps[1][s].data)
