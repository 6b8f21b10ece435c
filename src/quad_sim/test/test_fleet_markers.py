"""Each vehicle's world as markers: the other vehicles in it, and the patched bytes are
the messages rclpy would have serialized."""

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import Marker, MarkerArray

from apf_world.markers import VELOCITIES_NS, obstacle_markers
from apf_world.scenario import parse_scenario
from apf_world.world import World
from quad_sim.fleet_markers import FleetWorldMarkers

SCENARIO = parse_scenario(
    {
        'field': {'size': [12.0, 8.0]},
        'altitude': 1.0,
        'vehicles': [
            {'name': 'uav1', 'start': [2.0, 2.0], 'goal': [10.0, 6.0]},
            {'name': 'uav2', 'start': [4.0, 2.0], 'goal': [8.0, 6.0]},
            {'name': 'uav3', 'start': [6.0, 2.0], 'goal': [6.0, 6.0]},
        ],
        'obstacles': [
            {'name': 'pillar', 'circle': {'center': [6.0, 4.5], 'radius': 0.5}},
            {'name': 'box', 'polygon': [[9.0, 1.0], [10.0, 1.0], [10.0, 2.0], [9.0, 2.0]]},
            {
                'name': 'drifter',
                'circle': {'center': [2.0, 6.5], 'radius': 0.3},
                'velocity': [0.7, -0.2],
            },
        ],
    }
)
RADII = (0.3, 0.4, 0.5)


def _vectors(t):
    rng = np.random.default_rng(int(t * 1000))
    return [
        (2.0 + 2.0 * i + 0.3 * t, 2.0 + 0.1 * t, 1.0 + 0.01 * i, *rng.uniform(-1, 1, 3))
        for i in range(3)
    ]


def _decoded(item):
    if isinstance(item, MarkerArray):
        return item
    return deserialize_message(item, MarkerArray)


@pytest.mark.parametrize('moving', [False, True])
def test_the_patched_bytes_are_the_refilled_messages(moving):
    scenario = SCENARIO if moving else SCENARIO.with_obstacles(SCENARIO.obstacles[:2])
    world = World(scenario, 0.3)
    markers = FleetWorldMarkers(scenario, RADII, world.height, world.has_moving_obstacles)
    assert markers._templates is not None  # the fast path, not the fallback
    for k in range(1, 60):
        world.advance(0.01)
        stamp_ns = k * 10_000_000
        if moving:
            markers.set_world(obstacle_markers(world.obstacles, world.height, stamp_ns).markers)
        markers.update(stamp_ns, _vectors(k * 0.01))
        sent = markers.serialized()
        for item, array in zip(sent, markers.arrays, strict=True):
            assert isinstance(item, bytes)
            assert _decoded(item) == deserialize_message(serialize_message(array), MarkerArray)
    # And they say where everything is: uav2's world at the last update.
    world2 = _decoded(sent[1])
    shapes = [m for m in world2.markers if m.ns == 'obstacles']
    arrows = [m for m in world2.markers if m.ns == VELOCITIES_NS]
    m = len(scenario.obstacles)
    assert [(s.id, s.text) for s in shapes] == [
        *[(i, o.name) for i, o in enumerate(scenario.obstacles)],
        (m, 'uav1'),
        (m + 1, 'uav3'),
    ]
    assert {(s.header.stamp.sec, s.header.stamp.nanosec) for s in world2.markers} == {
        (0, 590_000_000)
    }
    v = _vectors(0.59)
    uav3 = shapes[m + 1]
    assert uav3.type == Marker.CYLINDER and uav3.scale.x == pytest.approx(2 * RADII[2])
    assert (uav3.pose.position.x, uav3.pose.position.y, uav3.pose.position.z) == v[2][0:3]
    arrow = next(a for a in arrows if a.text == 'uav3')
    assert arrow.id == m + 1
    assert (arrow.points[1].x - arrow.points[0].x) == pytest.approx(v[2][3])
    assert (arrow.points[1].y - arrow.points[0].y) == pytest.approx(v[2][4])
    if moving:
        drifter = next(s for s in shapes if s.text == 'drifter')
        assert drifter.pose.position.x == pytest.approx(2.0 + 0.7 * 0.59)
        assert any(a.text == 'drifter' for a in arrows)
