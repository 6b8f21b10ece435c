"""A bag recorded from real publishers is read back, field for field, by two independent
readers: the rosbags library (AnyReader, types from the bag's own schemas) and
mcap-ros2-support's decoder. Also checks the recorded QoS, type hashes and sim-time
log times."""

from __future__ import annotations

import array
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from apf_bag.bag_reader import read_bag
from apf_bag.msg_definitions import full_definition
from apf_bag.recorder import RecorderNode
from apf_common import qos, topics
from apf_common.testing import spin_until as spin_executor_until

pytestmark = pytest.mark.ros

SIM_START = 1000  # s: sim time far from wall time, so log times show which clock was used
COUNT = 5
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


def odometry(i: int) -> Odometry:
    msg = Odometry()
    msg.header.stamp = Time(sec=SIM_START + i, nanosec=250_000_000)
    msg.header.frame_id = topics.ODOM_FRAME
    msg.child_frame_id = topics.BODY_FRAME
    msg.pose.pose.position.x = 1.0 + i
    msg.pose.pose.position.y = -2.5 * i
    msg.pose.pose.position.z = 1.0
    msg.pose.pose.orientation.w = 1.0
    msg.pose.covariance = [float(k + i) for k in range(36)]
    msg.twist.twist.linear.x = 0.125 * i
    msg.twist.twist.angular.z = -0.5
    return msg


def plan(i: int) -> PathMsg:
    msg = PathMsg()
    msg.header.frame_id = topics.MAP_FRAME
    msg.header.stamp = Time(sec=SIM_START, nanosec=i)
    for k in range(3):
        pose = PoseStamped()
        pose.header.frame_id = topics.MAP_FRAME
        pose.pose.position.x = float(k + i)
        pose.pose.position.y = 0.5 * k
        pose.pose.position.z = 1.0
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def rotor_speeds(i: int) -> JointState:
    msg = JointState()
    msg.header.stamp = Time(sec=SIM_START + i)
    msg.name = list(topics.ROTOR_NAMES)
    msg.velocity = [600.0 + i, 601.0, 602.5, 603.25]
    return msg


def event(i: int) -> String:
    return String(data=json.dumps({'plan_id': i, 'predicted': [2.9, 5.0], 'neglected': ['c']}))


def markers(i: int) -> MarkerArray:
    cylinder = Marker(ns='obstacles', id=0, type=Marker.CYLINDER, text='left')
    cylinder.header.frame_id = topics.MAP_FRAME
    cylinder.pose.position.x, cylinder.pose.position.y = 4.0 + i, 3.0
    cylinder.scale.x = cylinder.scale.y = 1.6
    cylinder.scale.z = 3.0
    cylinder.color.r, cylinder.color.a = 0.5, 1.0
    strip = Marker(ns='obstacles', id=1, type=Marker.LINE_STRIP, text='block')
    strip.points = [Point(x=6.0, y=1.0), Point(x=7.0, y=1.0), Point(x=7.0, y=2.0)]
    strip.scale.x = 0.05
    return MarkerArray(markers=[cylinder, strip])


def clock(i: int) -> Clock:
    return Clock(clock=Time(sec=SIM_START + i))


def plain(value):
    """Messages of rclpy, rosbags (dataclasses) and mcap_ros2 (slots) as nested dicts."""
    if hasattr(value, 'get_fields_and_field_types'):
        return {name: plain(getattr(value, name)) for name in value.get_fields_and_field_types()}
    if dataclasses.is_dataclass(value):
        return {
            f.name: plain(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if not f.name.startswith('__') and not f.name.isupper()  # type name, constants
        }
    if hasattr(value, '__slots__') and hasattr(type(value), '_type'):
        return {name: plain(getattr(value, name)) for name in value.__slots__}
    if isinstance(value, bytes | bytearray):
        return list(value)
    if isinstance(value, np.ndarray | array.array):
        return [plain(v) for v in value.tolist()]
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


@pytest.fixture(scope='module')
def recorded_bag(tmp_path_factory):
    """Publish every kind of message of the graph and record it with RecorderNode (once)."""
    ros_context = rclpy.context.Context()
    rclpy.init(context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    try:
        yield _record(tmp_path_factory.mktemp('interop'), ros_context, executor)
    finally:
        executor.shutdown(timeout_sec=1.0)
        ros_context.try_shutdown()


def _record(tmp_path: Path, ros_context, executor):
    def spin_until(condition, timeout=20.0):
        return spin_executor_until(executor, condition, timeout)

    talker = rclpy.create_node('interop_talker', context=ros_context)
    executor.add_node(talker)
    publishers = {
        '/' + topics.ODOM: (talker.create_publisher(Odometry, topics.ODOM, qos.CONTROL), odometry),
        '/' + topics.PLAN: (talker.create_publisher(PathMsg, topics.PLAN, qos.LATCHED), plan),
        '/' + topics.ROTOR_SPEEDS: (
            talker.create_publisher(JointState, topics.ROTOR_SPEEDS, BEST_EFFORT),
            rotor_speeds,
        ),
        '/' + topics.PLANNER_EVENTS: (
            talker.create_publisher(String, topics.PLANNER_EVENTS, qos.EVENTS),
            event,
        ),
        '/' + topics.WORLD_OBSTACLES: (
            talker.create_publisher(MarkerArray, topics.WORLD_OBSTACLES, qos.LATCHED),
            markers,
        ),
        topics.CLOCK: (talker.create_publisher(Clock, topics.CLOCK, qos.CONTROL), clock),
    }
    published: dict[str, list] = {topic: [] for topic in publishers}

    def publish(topic: str, i: int) -> None:
        publisher, make = publishers[topic]
        msg = make(i)
        publisher.publish(msg)
        published[topic].append(msg)

    # A latched message published before the recorder exists must still be recorded.
    publish('/' + topics.PLAN, 0)
    path = tmp_path / 'interop.mcap'
    recorder = RecorderNode(
        path,
        context=ros_context,
        parameter_overrides=[Parameter('use_sim_time', value=True)],
        discovery_period=0.1,
    )
    executor.add_node(recorder)
    assert spin_until(lambda: set(publishers) <= set(recorder.recorded_topics)), (
        recorder.recorded_topics
    )
    # Let the subscriptions match the publishers before publishing.
    assert spin_until(
        lambda: all(p.get_subscription_count() >= 1 for p, _ in publishers.values()), 20.0
    )
    # The latched plan arrives from the publisher's history. (Publishing the next one at
    # once could replace it there before delivery: keep-last depth 1, not a recorder loss.)
    assert spin_until(lambda: recorder.topic_counts.get('/' + topics.PLAN, 0) == 1)
    publish(topics.CLOCK, 0)
    assert spin_until(lambda: recorder.get_clock().now().nanoseconds >= SIM_START * 10**9)
    for i in range(COUNT):
        for topic in publishers:
            if topic == '/' + topics.PLAN and i == 0:
                continue
            publish(topic, i + 1 if topic == topics.CLOCK else i)
        executor.spin_once(timeout_sec=0.01)

    def all_recorded() -> bool:
        counts = recorder.topic_counts
        return all(counts.get(t, 0) >= len(msgs) for t, msgs in published.items())

    assert spin_until(all_recorded, 30.0), recorder.topic_counts
    recorder.close()
    executor.remove_node(recorder)
    recorder.destroy_node()
    talker.destroy_node()
    return path, published


def test_rosbags_and_mcap_ros2_read_every_message_field_for_field(recorded_bag):
    path, published = recorded_bag
    expected = {topic: [plain(m) for m in msgs] for topic, msgs in published.items()}

    with AnyReader([path]) as reader:
        by_rosbags: dict[str, list] = {}
        for connection, _, raw in reader.messages():
            decoded = reader.deserialize(raw, connection.msgtype)  # every topic, /rosout too
            by_rosbags.setdefault(connection.topic, []).append(plain(decoded))
    by_mcap: dict[str, list] = {}
    with path.open('rb') as stream:
        for _, channel, _, decoded in make_reader(
            stream, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages():
            by_mcap.setdefault(channel.topic, []).append(plain(decoded))

    for topic, messages in expected.items():
        assert by_rosbags.get(topic) == messages, _first_difference(
            by_rosbags.get(topic), messages
        )
        assert by_mcap.get(topic) == messages, f'mcap_ros2 differs on {topic}'
    assert by_rosbags.keys() == by_mcap.keys()


def test_channels_carry_rosbag2_qos_type_hash_and_schema(recorded_bag):
    path, published = recorded_bag
    bag = read_bag(path)
    assert bag.complete and bag.profile == 'ros2'
    profiles = {t: bag.channels[t].qos_profiles[0] for t in published}
    assert profiles['/' + topics.ROTOR_SPEEDS]['reliability'] == 'best_effort'
    assert profiles['/' + topics.PLAN]['durability'] == 'transient_local'
    assert profiles['/' + topics.ODOM]['reliability'] == 'reliable'
    assert profiles['/' + topics.ODOM]['durability'] == 'volatile'
    infinite = {'sec': 9223372036, 'nsec': 854775807}
    assert profiles['/' + topics.ODOM]['deadline'] == infinite
    for topic in published:
        channel = bag.channels[topic]
        assert channel.message_encoding == 'cdr'
        assert channel.schema_encoding == 'ros2msg'
        assert channel.definition == full_definition(channel.type_name)
        assert channel.type_hash.startswith('RIHS01_') and len(channel.type_hash) == 7 + 64
        # The YAML text itself, as rosbag2 writes it: a list of string-policy mappings.
        assert yaml.safe_load(channel.metadata['offered_qos_profiles'])[0]['liveliness'] == (
            'automatic'
        )
    assert bag.channels['/' + topics.ODOM].type_name == 'nav_msgs/msg/Odometry'
    assert bag.metadata is not None and bag.metadata['storage_identifier'] == 'mcap'
    counts = {
        t['topic_metadata']['name']: t['message_count']
        for t in bag.metadata['topics_with_message_count']
    }
    assert all(counts[t] == len(m) for t, m in published.items())
    assert bag.statistics is not None and bag.statistics.message_count == len(bag.messages)


def test_log_time_follows_sim_clock(recorded_bag):
    path, _ = recorded_bag
    bag = read_bag(path)
    odom_times = [m.log_time for m in bag.on('/' + topics.ODOM)]
    # Received after /clock said SIM_START s and before the last tick (+1 s): sim, not wall.
    assert all(SIM_START * 10**9 <= t <= (SIM_START + COUNT + 1) * 10**9 for t in odom_times)
    assert odom_times == sorted(odom_times)
    # publish_time is the publisher's (wall-clock) source timestamp.
    assert all(m.publish_time > 10**18 for m in bag.on('/' + topics.ODOM))


def _first_difference(a, b, where=''):
    if isinstance(a, dict) and isinstance(b, dict):
        for key in a.keys() | b.keys():
            found = _first_difference(a.get(key), b.get(key), f'{where}.{key}')
            if found:
                return found
        return None
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            found = _first_difference(x, y, f'{where}[{i}]')
            if found:
                return found
        return None
    return None if a == b else f'{where}: {a!r} != {b!r}'


def test_the_graph_s_types_are_prepared_ahead_and_missing_ones_named():
    """A held recorder imports the graph's message classes before it joins the graph;
    a type that is not installed is named, not raised. In a process of its own: this
    module has imported the message packages already."""
    code = (
        'import sys\n'
        'from apf_bag.recorder import prepare_types\n'
        "assert 'visualization_msgs.msg' not in sys.modules\n"
        "print(prepare_types(('visualization_msgs/msg/MarkerArray', 'no_pkg/msg/Nothing')))\n"
        "assert 'visualization_msgs.msg' in sys.modules\n"
    )
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "['no_pkg/msg/Nothing']"
