"""A stream of world/obstacles bytes read by WorldReader gives, message after message, what
world_obstacles(read_marker_array(...)) and markers_stamp give, to the bit: for a fleet's
worlds whose vehicles move, for hostile numbers (NaN, infinities, -0.0, an arrow too
fast), for a message changed elsewhere than its numbers (read from the start again), and
for bytes that are no MarkerArray's (refused, the reader keeps what it had)."""

import struct

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from visualization_msgs.msg import MarkerArray

from apf_world.marker_cdr import MarkerDecodeError, read_marker_array
from apf_world.markers import markers_stamp, obstacle_markers, world_obstacles
from apf_world.scenario import Obstacle, paper_scenario
from apf_world.world_reader import WorldReader

HOSTILE = (float('nan'), float('inf'), -float('inf'), -0.0, 1e308, -1e-320, 5e-324)


def bits(value) -> bytes:
    if value is None:
        return b'none'
    return np.asarray(value, dtype=float).tobytes()


def same(got: tuple, want: tuple) -> None:
    """Two readings (stamp, obstacles) equal to the bit."""
    (stamp_a, a), (stamp_b, b) = got, want
    assert bits(stamp_a) == bits(stamp_b)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert (x.name, x.repulsive_gain, x.vehicle) == (y.name, y.repulsive_gain, y.vehicle)
        for name in ('center', 'radius', 'vertices', 'velocity'):
            assert bits(getattr(x, name)) == bits(getattr(y, name)), name


def reference(data: bytes) -> tuple:
    view = read_marker_array(data)
    return markers_stamp(view), world_obstacles(view)


def fleet_world(rng: np.random.Generator, stamp_ns: int, vehicles: int = 6) -> MarkerArray:
    """The paper's obstacles and ``vehicles`` moving circles, as a fleet's world has them."""
    others = [
        Obstacle(f'uav{k}', 0.0, center=rng.uniform(0, 10, 2), radius=0.25,
                 velocity=rng.uniform(-1, 1, 2))
        for k in range(vehicles)
    ]  # fmt: skip
    return obstacle_markers((*paper_scenario().obstacles, *others), 1.0, stamp_ns)


def test_a_fleets_worlds_read_as_the_bytes_say_and_only_their_numbers_again():
    rng = np.random.default_rng(3)
    reader = WorldReader()
    for period in range(40):
        data = serialize_message(fleet_world(rng, 20_000_000 * period))
        same(reader.read(data), reference(data))
    assert (reader.full_reads, reader.partial_reads) == (1, 39)


def test_the_same_bytes_twice_and_a_message_object():
    rng = np.random.default_rng(4)
    msg = fleet_world(rng, 5)
    data = serialize_message(msg)
    reader = WorldReader()
    same(reader.read(data), reference(data))
    same(reader.read(data), reference(data))
    same(reader.read(msg), reference(data))
    assert reader.partial_reads == 1


def test_hostile_numbers_read_as_a_full_read_gives_them():
    rng = np.random.default_rng(5)
    reader = WorldReader()
    for k, value in enumerate(HOSTILE * 3):
        msg = fleet_world(rng, 1_000 * k)
        cylinder = msg.markers[-7]  # one of the vehicles
        arrow = msg.markers[-1]
        cylinder.pose.position.x = value
        arrow.points[1].y = value if k % 2 else arrow.points[0].y + 1e6  # too fast
        msg.markers[0].header.stamp.sec = -(2**31) if k % 3 == 0 else 2**31 - 1
        msg.markers[0].header.stamp.nanosec = 2**32 - 1
        data = serialize_message(msg)
        same(reader.read(data), reference(data))
    assert reader.partial_reads == len(HOSTILE) * 3 - 1


def test_a_change_beyond_the_numbers_is_read_from_the_start():
    rng = np.random.default_rng(6)
    reader = WorldReader()
    first = fleet_world(rng, 0)
    reader.read(serialize_message(first))
    changes = [
        lambda m: setattr(m.markers[-7].scale, 'x', 3.0),  # a vehicle's size, same length
        lambda m: setattr(m.markers[2], 'text', m.markers[2].text[:-1] + 'Z'),  # a name
        lambda m: setattr(m.markers[-1], 'id', 0),  # an arrow for another obstacle
        lambda m: setattr(m.markers[1], 'action', 2),  # a marker deleted
        lambda m: m.markers.pop(),  # one arrow fewer
        lambda m: m.markers[-7].points.append(m.markers[-7].pose.position),  # a point more
    ]
    for k, change in enumerate(changes):
        msg = fleet_world(np.random.default_rng(6), 0)
        change(msg)
        data = serialize_message(msg)
        same(reader.read(data), reference(data))
        assert reader.full_reads == 2 + 2 * k  # and the first again, each time
        same(reader.read(serialize_message(first)), reference(serialize_message(first)))


def test_two_arrows_of_one_id_the_last_one_counts():
    msg = fleet_world(np.random.default_rng(7), 0)
    copy = type(msg.markers[-1])()
    copy.header, copy.ns, copy.id, copy.type = (
        msg.markers[-1].header, msg.markers[-1].ns, msg.markers[-1].id, msg.markers[-1].type
    )  # fmt: skip
    copy.points = [type(p)(x=p.x, y=p.y, z=p.z) for p in msg.markers[-1].points]
    both = MarkerArray(markers=[*msg.markers, copy])
    reader = WorldReader()
    reader.read(serialize_message(both))
    for arrow in (both.markers[-2], both.markers[-1], both.markers[-2]):
        arrow.points[1].x += 0.5
        data = serialize_message(both)
        same(reader.read(data), reference(data))
    assert reader.partial_reads == 3


def test_bytes_that_are_no_marker_array_refused_and_the_reader_goes_on():
    rng = np.random.default_rng(8)
    reader = WorldReader()
    data = serialize_message(fleet_world(rng, 10))
    same(reader.read(data), reference(data))
    for hostile in (b'', b'\x00\x01\x00\x00', data[: len(data) // 2], b'\x07\x07' + data[2:]):
        with pytest.raises(MarkerDecodeError):
            reader.read(hostile)
    # A count that runs past the end, at the same length as a good message.
    broken = bytearray(data)
    struct.pack_into('<I', broken, 4, 10_000)
    with pytest.raises(MarkerDecodeError):
        reader.read(bytes(broken))
    following = serialize_message(fleet_world(rng, 20))
    same(reader.read(following), reference(following))
    assert reader.partial_reads == 1  # the good ones: read on from the first


def test_every_byte_flipped_reads_as_a_full_read_does_or_is_refused_as_it_is():
    rng = np.random.default_rng(9)
    good = serialize_message(fleet_world(rng, 30, vehicles=2))
    for at in range(0, len(good), 3):
        reader = WorldReader()
        reader.read(good)
        flipped = bytearray(good)
        flipped[at] ^= 0x5A
        flipped = bytes(flipped)
        try:
            want = reference(flipped)
        except MarkerDecodeError:
            with pytest.raises(MarkerDecodeError):
                reader.read(flipped)
            continue
        same(reader.read(flipped), want)
