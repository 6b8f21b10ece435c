"""The bag format without a ROS graph: rosbag2's schema text layout, the MCAP records
rosbag2 writes, never overwriting, disk-full errors, and what a kill loses at most."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from std_msgs.msg import String

from apf_bag import msg_definitions
from apf_bag.bag_reader import read_bag
from apf_bag.bag_writer import BagError, BagWriter, default_qos_profile
from apf_bag.msg_definitions import MessageDefinitionError, full_definition

SHARE = Path(sys.prefix) / 'share'


def msg_text(name: str) -> str:
    package, type_name = name.split('/')
    return (SHARE / package / 'msg' / f'{type_name}.msg').read_text()


def test_odometry_schema_is_rosbag2_layout():
    # rosbag2 (Jazzy): own text, then each nested type once, depth first, sorted per file.
    nested = [
        'geometry_msgs/PoseWithCovariance',
        'geometry_msgs/Pose',
        'geometry_msgs/Point',
        'geometry_msgs/Quaternion',
        'geometry_msgs/TwistWithCovariance',
        'geometry_msgs/Twist',
        'geometry_msgs/Vector3',
        'std_msgs/Header',
        'builtin_interfaces/Time',
    ]
    expected = msg_text('nav_msgs/Odometry') + ''.join(
        '\n' + '=' * 80 + '\nMSG: ' + name + '\n' + msg_text(name) for name in nested
    )
    assert full_definition('nav_msgs/msg/Odometry') == expected


def test_every_nested_type_appears_once():
    text = full_definition('visualization_msgs/msg/MarkerArray')
    headers = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert len(headers) == len(set(headers))
    assert 'MSG: builtin_interfaces/Duration' in headers
    assert 'MSG: sensor_msgs/CompressedImage' in headers  # Marker.texture, another package
    assert all('/msg/' not in h for h in headers)


def test_share_lookup_falls_back_to_colcon_prefix(tmp_path, monkeypatch):
    fake = tmp_path / 'prefix' / 'share' / 'fake_msgs' / 'msg'
    fake.mkdir(parents=True)
    (fake / 'Thing.msg').write_text('# a thing\nstd_msgs/Header header\nPart[] parts\n')
    (fake / 'Part.msg').write_text('float64 mass  # kg\nuint8 KIND=1\n')
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    monkeypatch.setenv('COLCON_PREFIX_PATH', str(tmp_path / 'prefix'))
    msg_definitions.package_share_directory.cache_clear()
    try:
        text = full_definition('fake_msgs/msg/Thing')
    finally:
        msg_definitions.package_share_directory.cache_clear()
        msg_definitions.full_definition.cache_clear()
        msg_definitions.msg_file_text.cache_clear()
    headers = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert headers == [
        'MSG: fake_msgs/Part',
        'MSG: std_msgs/Header',
        'MSG: builtin_interfaces/Time',
    ]


def test_lookup_works_without_any_prefix_variable():
    env = {
        k: v for k, v in os.environ.items() if k not in ('AMENT_PREFIX_PATH', 'COLCON_PREFIX_PATH')
    }
    code = (
        'from apf_bag.msg_definitions import full_definition;'
        'print(full_definition("nav_msgs/msg/Path").count("MSG: "))'
    )
    result = subprocess.run(
        [sys.executable, '-c', code], env=env, capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stderr
    assert int(result.stdout) == 6  # PoseStamped, Header, Time, Pose, Point, Quaternion


def test_unknown_type_is_a_clear_error():
    with pytest.raises(MessageDefinitionError, match='no_such_msgs'):
        full_definition('no_such_msgs/msg/Thing')


def odometry(k: int) -> bytes:
    msg = Odometry()
    msg.header.frame_id = 'odom'
    msg.pose.pose.position.x = float(k)
    return serialize_message(msg)


def test_records_are_those_rosbag2_writes(tmp_path):
    path = tmp_path / 'b.mcap'
    profile = default_qos_profile(reliability='best_effort')
    with BagWriter(path) as bag:
        bag.add_topic('/quad/odom', 'nav_msgs/msg/Odometry', [profile], 'RIHS01_' + 'ab' * 32)
        for k in range(10):
            bag.write('/quad/odom', odometry(k), 1_000 + k, publish_time_ns=2_000 + k)
    with path.open('rb') as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = list(reader.iter_metadata())
        messages = list(reader.iter_messages())
    assert header.profile == 'ros2'
    schema = next(iter(summary.schemas.values()))
    assert (schema.name, schema.encoding) == ('nav_msgs/msg/Odometry', 'ros2msg')
    channel = next(iter(summary.channels.values()))
    assert channel.message_encoding == 'cdr'
    assert channel.metadata['topic_type_hash'] == 'RIHS01_' + 'ab' * 32
    offered = yaml.safe_load(channel.metadata['offered_qos_profiles'])
    assert offered == [profile]
    assert offered[0]['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    assert summary.statistics.message_count == 10
    assert summary.chunk_indexes and all(c.compression == 'zstd' for c in summary.chunk_indexes)
    assert [m.name for m in metadata] == ['rosbag2']
    info = yaml.safe_load(metadata[0].metadata['serialized_metadata'])
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['message_count'] == 10
    assert info['topics_with_message_count'][0]['topic_metadata']['type'] == (
        'nav_msgs/msg/Odometry'
    )
    assert [(m[2].log_time, m[2].publish_time, m[2].sequence) for m in messages] == [
        (1_000 + k, 2_000 + k, 0) for k in range(10)
    ]
    with AnyReader([path]) as reader:  # rosbags takes the bare .mcap, types from the bag
        decoded = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]
    assert [m.pose.pose.position.x for m in decoded] == [float(k) for k in range(10)]


@pytest.mark.parametrize('compression', ['none', 'lz4'])
def test_other_compressions(tmp_path, compression):
    path = tmp_path / f'{compression}.mcap'
    with BagWriter(path, compression=compression) as bag:
        bag.add_topic('/chatter', 'std_msgs/msg/String')
        bag.write('/chatter', serialize_message(String(data='hello')), 5)
    bag = read_bag(path)
    assert bag.complete
    assert deserialize_message(bag.messages[0].data, String).data == 'hello'


def test_never_overwrites(tmp_path):
    path = tmp_path / 'taken.mcap'
    path.write_bytes(b'keep me')
    with pytest.raises(BagError, match='not overwriting'):
        BagWriter(path)
    assert path.read_bytes() == b'keep me'


def test_disk_full_is_an_error_not_a_hang(tmp_path):
    bag = BagWriter(tmp_path / 'full.mcap', chunk_size=1024)
    bag.add_topic('/quad/odom', 'nav_msgs/msg/Odometry')
    # The same file descriptor now points at /dev/full: every write fails with ENOSPC.
    full = os.open('/dev/full', os.O_WRONLY)
    os.dup2(full, bag._file.fileno())
    os.close(full)
    with pytest.raises(BagError, match='disk full'):
        for k in range(100):
            bag.write('/quad/odom', odometry(k), k)
    assert bag.closed
    with pytest.raises(BagError):
        bag.write('/quad/odom', odometry(0), 0)


def test_a_kill_loses_at_most_the_chunk_being_filled(tmp_path):
    path = tmp_path / 'live.mcap'
    bag = BagWriter(path, chunk_size=4096, flush_interval=3600.0)
    bag.add_topic('/quad/odom', 'nav_msgs/msg/Odometry')
    size = len(odometry(0))
    for k in range(200):
        bag.write('/quad/odom', odometry(k), k)
    # What a SIGKILL now would leave: the bytes on disk (no user-space buffer).
    snapshot = tmp_path / 'snapshot.mcap'
    snapshot.write_bytes(path.read_bytes())
    survived = read_bag(snapshot)
    assert not survived.complete
    kept = len(survived.messages)
    # Lost: only messages of the unfinished chunk (at most chunk_size bytes of them).
    assert 0 < 200 - kept <= 4096 // size + 1
    assert [
        deserialize_message(m.data, Odometry).pose.pose.position.x for m in survived.messages
    ] == [float(k) for k in range(kept)]
    # A flush puts the chunk on disk: then nothing is lost.
    bag.flush()
    snapshot.unlink()
    snapshot.write_bytes(path.read_bytes())
    assert len(read_bag(snapshot).messages) == 200
    bag.close()
    assert read_bag(path).complete


def test_flush_if_due_closes_a_chunk_after_the_interval(tmp_path):
    bag = BagWriter(tmp_path / 'slow.mcap', flush_interval=0.0)
    bag.add_topic('/chatter', 'std_msgs/msg/String')
    bag.write('/chatter', serialize_message(String(data='rare')), 1)
    assert bag.flush_if_due()
    snapshot = (tmp_path / 'slow.mcap').read_bytes()
    (tmp_path / 'copy.mcap').write_bytes(snapshot)
    assert len(read_bag(tmp_path / 'copy.mcap').messages) == 1
    bag.close()


def test_default_bag_name_is_timestamped_and_never_reused(tmp_path):
    from apf_bag.recorder import default_bag_path

    first = default_bag_path('apf', tmp_path)
    assert first.parent == tmp_path and first.name.startswith('apf_') and first.suffix == '.mcap'
    first.write_bytes(b'')
    second = default_bag_path('apf', tmp_path)
    assert second != first and not second.exists()
