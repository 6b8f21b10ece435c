"""apf_record and apf_play as processes: SIGINT/SIGTERM finish the bag, SIGKILL leaves a
bag the analysis reads, a replayed bag recorded again holds the same messages in the same
order, and refusals (existing file, unwritable path) exit 2 with a message."""

from __future__ import annotations

import json
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from builtin_interfaces.msg import Time
from mcap.reader import make_reader
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from apf_bag.bag_reader import read_bag
from apf_bag.bag_writer import BagWriter, default_qos_profile
from apf_bag.msg_definitions import message_class
from apf_common import qos, topics

pytestmark = pytest.mark.ros

BIN = Path(sys.executable).parent


def command(name: str, *args: str) -> list[str]:
    return [str(BIN / name), *args]


def start(name: str, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        command(name, *args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def odometry(k: int) -> Odometry:
    msg = Odometry()
    msg.header.stamp = Time(sec=k // 100, nanosec=(k % 100) * 10_000_000)
    msg.header.frame_id = 'odom'
    msg.pose.pose.position.x = 1.0 + 0.01 * k
    msg.pose.pose.position.y = 1.0
    msg.pose.pose.position.z = 1.0
    return msg


@pytest.fixture
def odometry_talker(ros_context, executor):
    """Publishes quad/odom at 100 Hz while the test spins the executor."""
    node = rclpy.create_node('odom_talker', context=ros_context)
    publisher = node.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
    count = [0]

    def tick() -> None:
        publisher.publish(odometry(count[0]))
        count[0] += 1

    node.create_timer(0.01, tick)
    executor.add_node(node)
    yield publisher, count
    node.destroy_node()


def wait_for_bytes(path: Path, size: int, spin_until, timeout: float = 30.0) -> bool:
    return spin_until(lambda: path.exists() and path.stat().st_size >= size, timeout)


def test_sigkill_leaves_a_bag_the_reader_reads(tmp_path, odometry_talker, spin_until):
    publisher, count = odometry_talker
    bag_path = tmp_path / 'killed.mcap'
    recorder = start('apf_record', '-o', str(bag_path), '--flush-interval', '0.2', topics.ODOM)
    try:
        assert spin_until(lambda: publisher.get_subscription_count() >= 1, 30.0)
        # Several chunks on disk: the bag grows while the recorder runs.
        assert wait_for_bytes(bag_path, 8_000, spin_until)
        spin_until(lambda: False, 0.5)
    finally:
        recorder.send_signal(signal.SIGKILL)
        recorder.communicate(timeout=10)
    assert recorder.returncode == -signal.SIGKILL
    bag = read_bag(bag_path)
    assert not bag.complete and bag.problem
    received = bag.counts()['/' + topics.ODOM]
    assert 10 <= received <= count[0]
    stamps = [m.log_time for m in bag.messages]
    assert max(stamps) - min(stamps) > 0.05e9  # every chunk up to the kill, in order
    # --recover makes it whole for readers that need the summary (rosbags here).
    fixed = tmp_path / 'fixed.mcap'
    result = subprocess.run(
        command('apf_record', '--recover', str(bag_path), '-o', str(fixed)),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    with AnyReader([fixed]) as reader:
        assert sum(1 for _ in reader.messages()) == len(bag.messages)


@pytest.mark.parametrize(
    'stop',
    # Twice: the terminal's Ctrl-C, then a non-interactive ros2 launch's own SIGINT.
    [[signal.SIGINT], [signal.SIGTERM], [signal.SIGINT, signal.SIGINT]],
    ids=['SIGINT', 'SIGTERM', 'SIGINT twice'],
)
def test_sigint_and_sigterm_finish_the_bag(tmp_path, odometry_talker, spin_until, stop):
    publisher, _ = odometry_talker
    bag_path = tmp_path / 'stopped.mcap'
    recorder = start('apf_record', '-o', str(bag_path))
    try:
        assert spin_until(lambda: publisher.get_subscription_count() >= 1, 30.0)
        assert wait_for_bytes(bag_path, 4_000, spin_until)
    finally:
        for k, sig in enumerate(stop):
            time.sleep(0.02 * k)
            recorder.send_signal(sig)
        _, err = recorder.communicate(timeout=30)
    assert recorder.returncode == 0, err
    assert 'bag closed' in err
    bag = read_bag(bag_path)
    assert bag.complete and bag.metadata is not None
    with bag_path.open('rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics is not None
    odom_count = bag.counts()['/' + topics.ODOM]
    assert odom_count > 0
    channel_id = next(c.id for c in summary.channels.values() if c.topic == '/' + topics.ODOM)
    assert summary.statistics.channel_message_counts[channel_id] == odom_count


def write_replay_source(path: Path) -> Path:
    """A bag of three topics, messages 40 ms apart, a latched plan first."""
    latched = [default_qos_profile(depth=1, durability='transient_local')]
    with BagWriter(path) as bag:
        bag.add_topic('/' + topics.PLAN, 'nav_msgs/msg/Path', latched)
        bag.add_topic('/' + topics.ODOM, 'nav_msgs/msg/Odometry', [default_qos_profile()])
        bag.add_topic('/' + topics.PLANNER_EVENTS, 'std_msgs/msg/String', [default_qos_profile()])
        bag.add_topic(topics.CLOCK, 'rosgraph_msgs/msg/Clock', [default_qos_profile()])
        t = 5 * 10**9
        bag.write('/' + topics.PLAN, serialize_message(PathMsg()), t)
        for k in range(24):
            t += 40_000_000
            if k % 3 == 0:
                clock = Clock(clock=Time(sec=t // 10**9, nanosec=t % 10**9))
                bag.write(topics.CLOCK, serialize_message(clock), t)
            elif k % 3 == 1:
                bag.write('/' + topics.ODOM, serialize_message(odometry(k)), t)
            else:
                bag.write(
                    '/' + topics.PLANNER_EVENTS,
                    serialize_message(String(data=json.dumps({'k': k}))),
                    t,
                )
    return path


def decoded(message) -> tuple[str, object]:
    return message.topic, deserialize_message(
        message.data, message_class(message.channel.type_name)
    )


def test_replayed_bag_recorded_again_is_the_same(tmp_path):
    source = write_replay_source(tmp_path / 'source.mcap')
    again = tmp_path / 'again.mcap'
    names = ['/' + topics.PLAN, '/' + topics.ODOM, '/' + topics.PLANNER_EVENTS, topics.CLOCK]
    recorder = start('apf_record', '-o', str(again), *names)
    try:
        player = subprocess.run(
            command('apf_play', str(source), '--wait-subscribers', '30', '--delay', '1.0'),
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert player.returncode == 0, player.stderr
        assert 'published 25 of 25' in player.stderr
        time.sleep(1.0)
    finally:
        recorder.send_signal(signal.SIGINT)
        _, err = recorder.communicate(timeout=30)
    assert recorder.returncode == 0, err
    original, replayed = read_bag(source), read_bag(again)
    # Compared decoded: DDS may pad a serialized payload to 4 bytes, so bytes can differ.
    assert [decoded(m) for m in replayed.messages] == [decoded(m) for m in original.messages]
    for name in names:
        recorded = replayed.channels[name].qos_profiles[0]
        for policy in ('reliability', 'durability'):
            assert recorded[policy] == original.channels[name].qos_profiles[0][policy]
    # The recorded timing is kept: the 24 spaced messages span about 0.96 s.
    span = (replayed.messages[-1].log_time - replayed.messages[1].log_time) * 1e-9
    assert 0.5 < span < 5.0


def test_play_makes_a_clock_from_log_times(tmp_path):
    source = tmp_path / 'noclock.mcap'
    times = [7 * 10**9 + k * 50_000_000 for k in range(6)]
    with BagWriter(source) as bag:
        bag.add_topic('/chatter', 'std_msgs/msg/String', [default_qos_profile()])
        for k, t in enumerate(times):
            bag.write('/chatter', serialize_message(String(data=str(k))), t)
    again = tmp_path / 'clocked.mcap'
    recorder = start('apf_record', '-o', str(again), topics.CLOCK, '/chatter')
    try:
        player = subprocess.run(
            command('apf_play', str(source), '--clock', '--wait-subscribers', '30'),
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert player.returncode == 0, player.stderr
        time.sleep(1.0)
    finally:
        recorder.send_signal(signal.SIGINT)
        recorder.communicate(timeout=30)
    clocks = [deserialize_message(m.data, Clock).clock for m in read_bag(again).on(topics.CLOCK)]
    assert [c.sec * 10**9 + c.nanosec for c in clocks] == times


def test_refusals_exit_2_with_a_message(tmp_path):
    existing = tmp_path / 'taken.mcap'
    existing.write_bytes(b'precious')
    result = subprocess.run(
        command('apf_record', '-o', str(existing)), capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 2 and 'not overwriting' in result.stderr
    assert existing.read_bytes() == b'precious'
    blocked = tmp_path / 'file'
    blocked.write_text('x')
    result = subprocess.run(
        command('apf_record', '-o', str(blocked / 'bag.mcap')),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2 and 'cannot create folder' in result.stderr
    assert 'Traceback' not in result.stderr
    result = subprocess.run(
        command('apf_play', str(existing)), capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 2 and 'not an MCAP file' in result.stderr
    for tool in ('apf_record', 'apf_play', 'apf_analyze'):
        result = subprocess.run(
            command(tool, '--help'), capture_output=True, text=True, timeout=60
        )
        assert result.returncode == 0 and 'usage:' in result.stdout


def test_a_damaged_bag_is_refused_by_play_unless_asked_and_recovered_in_part(tmp_path):
    source = write_replay_source(tmp_path / 'source.mcap')
    data = bytearray(source.read_bytes())
    first_chunk = 8 + 9 + struct.unpack_from('<Q', data, 9)[0]
    assert data[first_chunk] == 0x06
    data[first_chunk + 200] ^= 0x01  # the only chunk with the topics' channels
    damaged = tmp_path / 'damaged.mcap'
    damaged.write_bytes(bytes(data))
    refused = subprocess.run(
        command('apf_play', str(damaged)), capture_output=True, text=True, timeout=60
    )
    assert refused.returncode == 3
    (line,) = refused.stderr.strip().splitlines()
    assert 'damaged, not played' in line and 'CRC mismatch' in line
    verified = read_bag(damaged)
    played = subprocess.run(
        command('apf_play', str(damaged), '--skip-damaged', '--delay', '0', '--rate', '10'),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert played.returncode == 0, played.stderr
    assert 'warning' in played.stderr and 'Traceback' not in played.stderr
    n = len(verified.messages)
    assert f'published {n} of {n}' in played.stderr and n < 25
    fixed = tmp_path / 'fixed.mcap'
    recovered = subprocess.run(
        command('apf_record', '--recover', str(damaged), '-o', str(fixed)),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert recovered.returncode == 0, recovered.stderr
    assert 'is damaged' in recovered.stdout and read_bag(fixed).complete
    assert len(read_bag(fixed).messages) == n
