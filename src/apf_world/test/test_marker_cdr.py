"""A MarkerArray read from its CDR bytes (apf_world.marker_cdr) holds what rclpy's message
holds, to the bit, for every marker kind the nodes publish and markers with every field
set; hostile bytes are refused with MarkerDecodeError, never another exception."""

import contextlib
import math
import random

import numpy as np
import pytest
from geometry_msgs.msg import Point
from rclpy.serialization import serialize_message
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray, UVCoordinate

from apf_world.marker_cdr import MarkerDecodeError, read_marker_array
from apf_world.markers import obstacle_markers, obstacles_from_markers, world_obstacles
from apf_world.scenario import Obstacle, paper_scenario

FIELDS = ('ns', 'id', 'type', 'action', 'text')


def same(view, msg: MarkerArray) -> None:
    assert len(view.markers) == len(msg.markers)
    for got, want in zip(view.markers, msg.markers, strict=True):
        for name in FIELDS:
            assert getattr(got, name) == getattr(want, name), name
        assert (got.header.stamp.sec, got.header.stamp.nanosec) == (
            want.header.stamp.sec,
            want.header.stamp.nanosec,
        )
        assert got.header.frame_id == want.header.frame_id
        p, q = got.pose.position, want.pose.position
        assert (p.x, p.y, p.z) == (q.x, q.y, q.z)
        assert (got.scale.x, got.scale.y, got.scale.z) == (
            want.scale.x,
            want.scale.y,
            want.scale.z,
        )
        assert [(a.x, a.y, a.z) for a in got.points] == [(b.x, b.y, b.z) for b in want.points]


def moving_world() -> MarkerArray:
    obstacles = (
        *paper_scenario().obstacles,
        Obstacle('drifter', 1.0, center=np.array([4.0, 1.0]), radius=0.3,
                 velocity=np.array([0.1, -0.2])),
    )  # fmt: skip
    return obstacle_markers(obstacles, 1.0, 1_234_567_891)


def full_marker(rng: random.Random, k: int) -> Marker:
    m = Marker()
    m.header.stamp.sec, m.header.stamp.nanosec = rng.randrange(-(2**31), 2**31), k
    m.header.frame_id = 'map' * (k % 3)
    m.ns, m.id, m.type, m.action = 'ns\u00e9' * (k % 2), k - 5, k % 12, k % 4
    m.pose.position.x, m.pose.position.y, m.pose.position.z = rng.random(), -1e300, math.pi
    m.pose.orientation.w = 0.5
    m.scale.x, m.scale.y, m.scale.z = 1e-300, rng.random(), 2.0
    m.color = ColorRGBA(r=0.1, g=0.2, b=0.3, a=0.4)
    m.lifetime.sec = 3
    m.frame_locked = bool(k % 2)
    m.points = [Point(x=rng.random(), y=rng.random(), z=float(i)) for i in range(k % 5)]
    m.colors = [ColorRGBA(r=0.5) for _ in range(k % 3)]
    m.texture_resource = 'x' * k
    m.texture.header.frame_id = 'tex'
    m.texture.format = 'png' if k % 2 else ''
    m.texture.data = bytes(range(k % 7))
    m.uv_coordinates = [UVCoordinate(u=0.1, v=0.2) for _ in range(k % 4)]
    m.text = 'name ' * (k % 4)
    m.mesh_resource = 'mesh' * (k % 2)
    m.mesh_file.filename = 'f' * (k % 3)
    m.mesh_file.data = bytes(k % 5)
    m.mesh_use_embedded_materials = bool(k % 3)
    return m


def test_the_bytes_read_as_the_message_for_the_worlds_markers():
    for msg in (
        obstacle_markers(paper_scenario().obstacles, 1.0, 0),
        moving_world(),
        MarkerArray(),
    ):
        same(read_marker_array(serialize_message(msg)), msg)


def test_every_field_of_a_marker_is_stepped_over_as_cdr_lays_it_out():
    rng = random.Random(7)
    for size in (1, 2, 5, 17):
        msg = MarkerArray(markers=[full_marker(rng, k) for k in range(size)])
        same(read_marker_array(serialize_message(msg)), msg)


def test_the_obstacles_read_from_the_bytes_are_those_of_the_message():
    msg = moving_world()
    view = read_marker_array(serialize_message(msg))
    for a, b in zip(world_obstacles(view), world_obstacles(msg), strict=True):
        assert a.name == b.name and np.array_equal(a.velocity, b.velocity)
        assert a.radius == b.radius and (a.center is None) == (b.center is None)
        assert a.center is None or np.array_equal(a.center, b.center)
        assert a.vertices is None or np.array_equal(a.vertices, b.vertices)
    current = (*paper_scenario().obstacles, moving_world_obstacle())
    for a, b in zip(obstacles_from_markers(view, current), obstacles_from_markers(msg, current),
                    strict=True):  # fmt: skip
        assert np.array_equal(a.velocity, b.velocity)


def moving_world_obstacle() -> Obstacle:
    return Obstacle('drifter', 1.0, center=np.array([0.0, 0.0]), radius=0.3)


@pytest.mark.parametrize(
    'hostile',
    [
        b'',
        b'\x00\x01',
        b'\x00\x01\x00\x00',
        b'\x01\x00\x00\x00\x00\x00\x00\x00',
        b'\x00\x01\x00\x00\xff\xff\xff\xff',
        b'\x00\x01\x00\x00\x01\x00\x00\x00' + bytes(12),
        bytes(range(256)),
    ],
)
def test_hostile_bytes_are_refused(hostile):
    with pytest.raises(MarkerDecodeError):
        read_marker_array(hostile)


def test_truncated_and_flipped_bytes_are_refused_or_read_never_crash():
    data = bytearray(serialize_message(moving_world()))
    rng = random.Random(3)
    for cut in range(0, len(data), 7):
        with pytest.raises(MarkerDecodeError):
            read_marker_array(bytes(data[:cut]))
    for _ in range(300):
        flipped = bytearray(data)
        for _ in range(rng.randrange(1, 6)):
            flipped[rng.randrange(4, len(data))] = rng.randrange(256)
        with contextlib.suppress(MarkerDecodeError):  # any other exception fails
            view = read_marker_array(bytes(flipped))
            assert all(isinstance(m.text, str) for m in view.markers)
