"""The runner's in-process monitor takes the controller's evasive actions (quad/evasion)
from a volatile or a transient-local writer, and says each in a line."""

import json

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from apf_common import qos, topics
from apf_common.testing import spin_until
from apf_mission.mission_core import MissionJudge
from apf_mission.mission_monitor import MissionMonitor

pytestmark = pytest.mark.ros

VOLATILE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


def test_evasive_actions_reach_the_monitor_from_either_kind_of_writer():
    context = Context()
    rclpy.init(context=context)
    lines: list[str] = []
    monitor = MissionMonitor(context, MissionJudge((5.0, 3.0, 1.0)), lines.append)
    peer = rclpy.create_node('controller_peer', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(monitor.node)
    executor.add_node(peer)
    try:
        latched = peer.create_publisher(String, topics.EVASION, qos.EVENTS)
        volatile = peer.create_publisher(String, topics.EVASION, VOLATILE)
        assert spin_until(
            executor,
            lambda: latched.get_subscription_count() and volatile.get_subscription_count(),
        )
        start = {'stamp': 3.5, 'kind': 'evasion_start', 'obstacle': 'crosser', 'clearance_m': 0.4}
        end = {'stamp': 4.25, 'kind': 'evasion_end', 'obstacles': ['crosser'], 'duration_s': 0.75}
        latched.publish(String(data=json.dumps(start)))
        volatile.publish(String(data=json.dumps(end)))
        volatile.publish(String(data='not json'))
        assert spin_until(executor, lambda: len(monitor.evasions) == 2 and monitor.not_json)
        assert sorted(e['stamp'] for e in monitor.evasions) == [3.5, 4.25]
        assert 'evasive action: t = 3.50 s: start evading crosser at 0.40 m' in lines
        assert monitor.not_json == {topics.EVASION: 1}
    finally:
        executor.shutdown()
        peer.destroy_node()
        monitor.destroy()
        rclpy.try_shutdown(context=context)


def test_note_throttle_says_a_burst_then_one_line_per_period_with_the_count():
    from apf_mission.mission_monitor import NoteThrottle

    said: list[str] = []
    notes = NoteThrottle(said.append, burst=3, period=5.0)
    results = [notes.note('goals', f'goal {k}', now=0.1 * k) for k in range(10)]
    assert results == [True] * 3 + [False] * 7 and said == ['goal 0', 'goal 1', 'goal 2']
    assert notes.note('plans', 'plan 1', now=1.0)  # another kind has its own burst
    assert notes.note('goals', 'goal 10', now=7.1)  # 5 s after the last line said
    assert said[-1] == 'goal 10 (11 goals so far; one line per 5 s)'
    assert not notes.note('goals', 'goal 11', now=12.0)  # within 5 s of that one
    assert notes.counts == {'goals': 12, 'plans': 1}
