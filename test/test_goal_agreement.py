"""The three readers of goal_pose agree on the current goal, and a flood says little.

The planner (the goal it flies to), the mission monitor node (the goal its verdict judges)
and apf_mission's in-process monitor (the goal of its progress line) run in one graph; a
peer publishes goals in other frames (apf_world.goals: only 'map', spelled exactly, is
taken), off the field, not finite, then good ones; after each, all three hold the same
goal. A flood of goals at 10 kHz gives one line per WARN_THROTTLE_S per kind, with a count.
"""

import re
import threading
import time

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from apf_common import qos, topics
from apf_common.node_main import WARN_THROTTLE_S
from apf_common.testing import spin_until
from apf_mission.mission_core import MissionJudge
from apf_mission.mission_monitor import NOTE_BURST, MissionMonitor
from apf_mission.monitor_node import MonitorNode
from apf_planner.planner_node import PlannerNode
from apf_world.scenario import paper_scenario

pytestmark = pytest.mark.ros

SCENARIO = paper_scenario()  # the readers' default: field 14 x 6
FIRST = (10.0, 3.0)
SECOND = (11.0, 4.0)
HOSTILE_FRAMES = (
    '',
    'map ',
    'MAP',
    '/map',
    'uav2/map',
    'base_link',
    'odom',
    'map\x01',
    'x' * 5000,
)


def pose(x: float, y: float, frame: str = 'map') -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y = float(x), float(y)
    msg.pose.orientation.w = 1.0
    return msg


@pytest.fixture
def readers():
    ctx = Context()
    rclpy.init(context=ctx)
    planner = PlannerNode(context=ctx)
    monitor = MonitorNode(context=ctx)
    lines: list[str] = []
    judge = MissionJudge([*SCENARIO.goal, SCENARIO.altitude])
    watcher = MissionMonitor(ctx, judge, lines.append, scenario=SCENARIO)
    peer = rclpy.create_node('goal_peer', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    for node in (planner, monitor, watcher.node, peer):
        executor.add_node(node)
    goals = peer.create_publisher(PoseStamped, topics.GOAL_POSE, qos.CONTROL)
    assert spin_until(executor, lambda: goals.get_subscription_count() >= 3)
    yield planner, monitor, watcher, lines, executor, goals
    executor.shutdown()
    for node in (planner, monitor, peer):
        node.destroy_node()
    watcher.destroy()
    rclpy.try_shutdown(context=ctx)


def current_goals(planner, monitor, watcher) -> set[tuple[float, float]]:
    return {
        tuple(float(v) for v in planner.goal[:2]),
        tuple(float(v) for v in monitor.judge.goal[:2]),
        tuple(float(v) for v in watcher.judge.goal[:2]),
    }


def test_all_three_readers_take_and_refuse_the_same_goals(readers):
    planner, monitor, watcher, lines, executor, goals = readers
    start = tuple(float(v) for v in SCENARIO.goal)
    assert current_goals(planner, monitor, watcher) == {start}
    hostile = [pose(*FIRST, frame) for frame in HOSTILE_FRAMES]
    hostile += [pose(float('nan'), 3.0), pose(1e308, 3.0), pose(2.97, 2.97), pose(0.1, 3.0)]
    for n, msg in enumerate(hostile, start=1):
        goals.publish(msg)
        assert spin_until(
            executor,
            lambda n=n: (
                planner.goals_refused == monitor.goals_refused == watcher.goals_refused == n
            ),
        ), (n, msg.header.frame_id[:20], planner.goals_refused, monitor.goals_refused)
        assert current_goals(planner, monitor, watcher) == {start}
    assert planner.plan_id == 1  # the start-up plan only: nothing refused replans
    for target, n in ((FIRST, 1), (SECOND, 2)):
        goals.publish(pose(*target))
        assert spin_until(
            executor,
            lambda n=n: (
                planner.goals_taken == monitor.goals_taken == n
                and watcher.notes.counts.get('goals') == n
            ),
        )
        assert current_goals(planner, monitor, watcher) == {target}
    assert planner.plan_id == 3
    assert any('no frame' in line for line in lines)


def publish_flood(goals, seconds: float, rate: float) -> int:
    """Publish bad and good goals at ``rate`` for ``seconds``; the last is FIRST."""
    cycle = [pose(*SECOND, 'base_link'), pose(*SECOND), pose(1e9, 1.0), pose(*FIRST)]
    sent, period = 0, 1.0 / rate
    start = time.monotonic()
    while time.monotonic() - start < seconds:
        goals.publish(cycle[sent % len(cycle)])
        sent += 1
        time.sleep(max(0.0, start + sent * period - time.monotonic()))
    while sent % len(cycle):  # end on FIRST
        goals.publish(cycle[sent % len(cycle)])
        sent += 1
    return sent


def test_a_goal_flood_gives_one_line_per_throttle_period_with_counts(readers, capfd):
    planner, monitor, watcher, lines, executor, goals = readers
    capfd.readouterr()
    seconds = 2.0
    flood = threading.Thread(target=lambda: publish_flood(goals, seconds, 10_000.0))
    flood.start()
    while flood.is_alive():
        executor.spin_once(timeout_sec=0.01)
    flood.join()
    assert spin_until(executor, lambda: current_goals(planner, monitor, watcher) == {FIRST})
    err = capfd.readouterr().err.splitlines()
    most = 1 + int(seconds / WARN_THROTTLE_S) + 1  # the first, then one per period (+ slack)
    plans = [line for line in err if re.search(r'plan \d+ \(new goal, \d+ taken so far\)', line)]
    refused = [line for line in err if 'goals refused so far' in line]
    judged_refused = [line for line in err if 'not a goal for the mission' in line]
    judged_new = [line for line in err if re.search(r'new goal \(.*\) \(\d+ taken so far\)', line)]
    assert monitor.goals_taken > 2 and planner.goals_taken >= 2, 'the flood did not arrive'
    for kind in (plans, refused, judged_refused, judged_new):
        assert 1 <= len(kind) <= most, (len(kind), kind[:3])
    # the in-process monitor: NOTE_BURST lines of each kind, then throttled
    said = [line for line in lines if line.startswith('new goal')]
    assert NOTE_BURST <= len(said) <= NOTE_BURST + most
    assert watcher.notes.counts['goals'] > len(said)
