"""The simulator's LiDAR on the graph: which scanner runs (the scenario's sensing keys,
the node's lidar_* parameters over them), scans at the LiDAR's rate in sim time with the
ranges of the core's ray-cast, in each vehicle's laser frame."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from apf_world.lidar import LidarSettings, scan_world
from apf_world.scenario import parse_scenario
from apf_world.world import World
from quad_model.rotation import quaternion_from_yaw
from quad_sim.scan_publisher import ScanPublisher, laser_transforms, lidar_settings

RAW = {
    'name': 's',
    'field': {'size': [10.0, 6.0]},
    'start': [1.0, 3.0],
    'goal': [9.0, 3.0],
    'obstacles': [{'name': 'pillar', 'circle': {'center': [5.0, 3.0], 'radius': 0.5}}],
}
UNSET = {
    'lidar': False, 'lidar_beams': 0, 'lidar_range': 0.0, 'lidar_rate': 0.0,
    'lidar_noise': -1.0, 'lidar_dropout': -1.0, 'lidar_seed': -1,
}  # fmt: skip


class FakeNode:
    def __init__(self):
        self.sent = {}

    def create_publisher(self, _type, topic, _qos):
        self.sent[topic] = []
        return SimpleNamespace(publish=lambda msg: self.sent[topic].append(copy(msg)))


def copy(msg):
    return SimpleNamespace(
        frame=msg.header.frame_id,
        stamp=msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
        ranges=list(msg.ranges),
        angle_min=msg.angle_min,
        angle_increment=msg.angle_increment,
    )


def test_no_scan_unless_the_scenario_or_the_parameter_asks():
    known = parse_scenario(RAW)
    assert lidar_settings(UNSET, known) is None
    assert lidar_settings({**UNSET, 'lidar': True}, known) == LidarSettings()
    sensed = parse_scenario({**RAW, 'sensing': {'mode': 'lidar', 'beams': 90, 'seed': 4}})
    settings = lidar_settings(UNSET, sensed)
    assert (settings.beams, settings.seed) == (90, 4)
    given = {**UNSET, 'lidar_beams': 45, 'lidar_noise': 0.0, 'lidar_seed': 9}
    over = lidar_settings(given, sensed)
    assert (over.beams, over.noise, over.seed, over.range_max) == (45, 0.0, 9, 8.0)


def test_scans_go_out_at_the_rate_with_the_cores_ranges():
    scenario = parse_scenario(RAW)
    world = World(scenario, 0.3)
    settings = LidarSettings(beams=36, rate=10.0, noise=0.02, seed=3)
    links = [SimpleNamespace(name='', body_frame='base_link')]
    node = FakeNode()
    scans = ScanPublisher(node, links, world, settings)
    yaw = 0.3
    state = [1.0, 3.0, 1.0, 0, 0, 0, *quaternion_from_yaw(yaw), 0, 0, 0, 0, 0, 0, 0]
    for k in range(26):  # 0.25 s at 100 Hz
        scans.publish(k * 10_000_000, [state])
    sent = node.sent['scan']
    assert [s.stamp for s in sent] == pytest.approx([0.0, 0.1, 0.2])
    assert sent[0].frame == 'laser' and sent[0].angle_min == pytest.approx(-math.pi)
    expected = scan_world(world, settings, state[0:3], yaw, 0.1).ranges
    np.testing.assert_allclose(sent[1].ranges, expected.astype(np.float32))
    # The period republished (t_0 at the start gate): the same scans again, counted once.
    scans.publish(200_000_000, [[9.0, 3.0, *state[2:]]])
    assert [s.stamp for s in sent[3:]] == [0.2] and sent[3].ranges == sent[2].ranges
    assert scans.published == 3


def test_a_fleet_vehicle_s_laser_is_under_its_name():
    links = [
        SimpleNamespace(name='uav1', body_frame='uav1/base_link'),
        SimpleNamespace(name='uav2', body_frame='uav2/base_link'),
    ]
    node = FakeNode()
    ScanPublisher(node, links, World(parse_scenario(RAW), 0.3), LidarSettings())
    assert set(node.sent) == {'uav1/scan', 'uav2/scan'}

    def identity(parent, child, stamp):
        return (parent, child, stamp)

    assert laser_transforms(links, 0, identity) == [
        ('uav1/base_link', 'uav1/laser', 0),
        ('uav2/base_link', 'uav2/laser', 0),
    ]
