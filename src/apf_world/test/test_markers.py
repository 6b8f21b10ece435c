"""Obstacles to markers and back (docs/interfaces.md, 'world/obstacles markers')."""

import numpy as np
from visualization_msgs.msg import Marker, MarkerArray

from apf_world.markers import (
    markers_to_obstacles,
    obstacle_marker,
    obstacle_markers,
    obstacles_from_markers,
    walls_marker,
)
from apf_world.scenario import paper_scenario, parse_scenario
from apf_world.world import default_obstacle_height

SCENARIO = parse_scenario(
    {
        'field': {'size': [10.0, 6.0]},
        'start': [1.0, 1.0],
        'goal': [9.0, 5.0],
        'altitude': 1.5,
        'obstacles': [
            {'name': 'pillar', 'circle': {'center': [4.0, 3.0], 'radius': 0.5}},
            {'name': 'block', 'polygon': [[6.0, 1.0], [7.0, 1.0], [7.0, 2.0], [6.0, 2.0]]},
        ],
    }
)
HEIGHT = default_obstacle_height(SCENARIO.altitude)


def test_world_obstacles_follow_the_interface():
    msg = obstacle_markers(SCENARIO.obstacles, HEIGHT, stamp_ns=2_500_000_000)
    pillar, block = msg.markers
    assert (pillar.ns, pillar.id, pillar.text, pillar.type) == (
        'obstacles',
        0,
        'pillar',
        Marker.CYLINDER,
    )
    assert pillar.header.frame_id == 'map'
    assert (pillar.header.stamp.sec, pillar.header.stamp.nanosec) == (2, 500_000_000)
    assert pillar.scale.x == pillar.scale.y == 1.0 and pillar.scale.z == HEIGHT == 4.0
    assert pillar.pose.position.z == HEIGHT / 2
    assert block.type == Marker.LINE_STRIP and len(block.points) == 4  # not closed
    assert block.pose.orientation.w == 1.0


def test_markers_round_trip_to_obstacles():
    for closed in (False, True):
        msg = MarkerArray(
            markers=[
                obstacle_marker(o, i, HEIGHT, polygon_z=1.5, closed=closed)
                for i, o in enumerate(SCENARIO.obstacles)
            ]
        )
        obstacles, walls = markers_to_obstacles(msg)
        assert [o.name for o in obstacles] == ['pillar', 'block'] and walls == []
        np.testing.assert_allclose(obstacles[0].center, [4.0, 3.0])
        assert obstacles[0].radius == 0.5
        np.testing.assert_allclose(obstacles[1].vertices, SCENARIO.obstacles[1].vertices)


def test_known_obstacles_take_the_markers_geometry_and_keep_their_gains():
    moved = [o.translated(np.array([0.5, -0.25])) for o in SCENARIO.obstacles]
    msg = obstacle_markers(moved, HEIGHT, 0)
    updated = obstacles_from_markers(msg, SCENARIO.obstacles)
    np.testing.assert_allclose(updated[0].center, [4.5, 2.75])
    shift = np.array([0.5, -0.25])
    np.testing.assert_allclose(updated[1].vertices, SCENARIO.obstacles[1].vertices + shift)
    assert [o.repulsive_gain for o in updated] == [o.repulsive_gain for o in SCENARIO.obstacles]


def test_the_walls_marker_gives_the_field():
    marker = walls_marker(SCENARIO.field_size, 1.5, (0.0, 0.0, 0.0, 1.0))
    assert marker.ns == 'walls' and len(marker.points) == 5
    _, walls = markers_to_obstacles(MarkerArray(markers=[marker]))
    points = np.vstack(walls)
    np.testing.assert_allclose(points.min(axis=0), [0.0, 0.0])
    np.testing.assert_allclose(points.max(axis=0), [10.0, 6.0])


def test_moving_obstacles_carry_their_velocity_and_static_worlds_are_unchanged():
    from dataclasses import replace

    from apf_world.markers import VELOCITIES_NS, markers_stamp

    static = obstacle_markers(SCENARIO.obstacles, HEIGHT, 0)
    assert [m.ns for m in static.markers] == ['obstacles', 'obstacles']  # no arrows
    pillar, block = SCENARIO.obstacles
    moving = (
        replace(pillar, velocity=np.array([0.3, -0.4])),
        replace(block, velocity=np.array([-0.2, 0.0])),
    )
    msg = obstacle_markers(moving, HEIGHT, stamp_ns=2_500_000_000)
    arrows = [m for m in msg.markers if m.ns == VELOCITIES_NS]
    assert [(m.id, m.text, m.type) for m in arrows] == [
        (0, 'pillar', Marker.ARROW), (1, 'block', Marker.ARROW)
    ]  # fmt: skip
    assert markers_stamp(msg) == 2.5
    back = obstacles_from_markers(msg, SCENARIO.obstacles)
    assert np.allclose(back[0].velocity, [0.3, -0.4])
    assert np.allclose(back[1].velocity, [-0.2, 0.0])
    # One mover and one at rest: the one without an arrow is at rest.
    one = obstacle_markers((moving[0], block), HEIGHT, 0)
    back = obstacles_from_markers(one, moving)
    assert np.allclose(back[1].velocity, 0.0) and np.allclose(back[0].velocity, [0.3, -0.4])
    # A message without arrows keeps the velocities known before.
    assert np.allclose(obstacles_from_markers(static, moving)[0].velocity, [0.3, -0.4])
    # The analysis's reader takes the arrows for neither obstacles nor walls.
    obstacles, walls = markers_to_obstacles(msg)
    assert [o.name for o in obstacles] == ['pillar', 'block'] and walls == []


def test_an_arrow_faster_than_any_scenario_allows_is_read_as_none():
    from dataclasses import replace

    from apf_world.markers import VELOCITIES_NS, world_obstacles

    pillar, block = SCENARIO.obstacles
    moving = (replace(pillar, velocity=np.array([0.3, 0.0])), replace(block, velocity=np.ones(2)))
    msg = obstacle_markers(moving, HEIGHT, 0)
    arrow = next(m for m in msg.markers if m.ns == VELOCITIES_NS and m.id == 1)
    for speed in (1e300, 101.0, float('nan')):
        arrow.points[1].x = arrow.points[0].x + speed
        for back in (obstacles_from_markers(msg, SCENARIO.obstacles), world_obstacles(msg)):
            assert np.allclose(back[0].velocity, [0.3, 0.0])  # the sane one stays
            assert np.all(back[1].velocity == 0.0)
    arrow.points[1].x = arrow.points[0].x + 99.0
    assert obstacles_from_markers(msg, SCENARIO.obstacles)[1].velocity[0] == 99.0


def test_the_stamp_of_serialized_markers_is_read_without_converting_them():
    """``serialized_markers_stamp_ns``: the first marker's stamp from the CDR bytes, as
    the message holds it; hostile bytes give None, never an exception."""
    from rclpy.serialization import serialize_message

    from apf_world.markers import serialized_markers_stamp_ns

    scenario = paper_scenario()
    for stamp_ns in (0, 1, 1_500_000_000, 2**31 * 1_000_000_000 - 1):
        msg = obstacle_markers(scenario.obstacles, 1.0, stamp_ns)
        data = serialize_message(msg)
        assert serialized_markers_stamp_ns(data) == stamp_ns
    assert serialized_markers_stamp_ns(serialize_message(MarkerArray())) == -1
    big_endian = (
        b'\x00\x00'
        + b'\x00\x00'
        + (1).to_bytes(4, 'big')
        + (7).to_bytes(4, 'big')
        + (5).to_bytes(4, 'big')
    )
    assert serialized_markers_stamp_ns(big_endian) == 7_000_000_005
    for hostile in (b'', b'\x00', b'\x00\x01\x00\x00', b'\x01\x01' + bytes(14),
                    b'\x00\x07' + bytes(14), b'\x00\x01\x00\x00\x01\x00\x00\x00\x05'):  # fmt: skip
        assert serialized_markers_stamp_ns(hostile) is None, hostile
