"""A second source of sim time or odometry is seen and said: a second publisher of /clock or
of quad/odom (the graph), odometry stamps that go back in time; the mission monitor node
logs it, apf_mission's in-process monitor puts it under the verdict."""

from dataclasses import replace
from pathlib import Path

import pytest
import rclpy
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock

from apf_common import qos, topics
from apf_common.testing import spin_until
from apf_common.time_sources import BackwardsStamps
from apf_mission.mission import MissionResult, format_report
from apf_mission.mission_core import MissionJudge, Outcome
from apf_mission.mission_monitor import MissionMonitor
from apf_mission.monitor_node import MonitorNode
from apf_world.scenario import paper_scenario

pytestmark = pytest.mark.ros


def odometry(t: float) -> Odometry:
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), round((t % 1) * 1e9)
    msg.header.frame_id = topics.ODOM_FRAME
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = 1.0, 5.0, 1.0
    msg.pose.pose.orientation.w = 1.0
    return msg


def test_backwards_stamps_are_counted_from_the_first():
    stamps = BackwardsStamps('/quad/odom')
    assert [stamps.update(t) for t in (0.0, 0.02, 0.02, 0.04)] == [False] * 4
    assert stamps.note() is None
    assert stamps.update(0.01) and not stamps.update(0.06) and stamps.update(-1e300)
    assert stamps.count == 2
    assert stamps.note().startswith('/quad/odom went back in time 2 times (first to t = 0.010')


@pytest.fixture
def graph():
    ctx = Context()
    rclpy.init(context=ctx)
    monitor = MonitorNode(context=ctx)
    lines: list[str] = []
    watcher = MissionMonitor(
        ctx, MissionJudge([12.02, 2.4, 1.0]), lines.append, scenario=paper_scenario()
    )
    sim = rclpy.create_node('quad_sim', context=ctx)
    intruder = rclpy.create_node('intruder', namespace='/elsewhere', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    for node in (monitor, watcher.node, sim, intruder):
        executor.add_node(node)
    yield monitor, watcher, lines, sim, intruder, executor
    executor.shutdown()
    for node in (monitor, sim, intruder):
        node.destroy_node()
    watcher.destroy()
    rclpy.try_shutdown(context=ctx)


def test_one_source_each_is_not_a_warning(graph):
    monitor, watcher, _, sim, _, executor = graph
    sim.create_publisher(Clock, topics.CLOCK, qos.STREAM)
    sim.create_publisher(Odometry, topics.ODOM, qos.STREAM)
    spin_until(executor, lambda: False, timeout=2.5)  # two looks of each watcher
    monitor.check_sources()
    watcher.check_sources()
    assert watcher.graph_warnings == [] and monitor.sources_seen == {}


def test_a_second_clock_and_odometry_source_are_said_under_the_verdict(graph, capfd):
    monitor, watcher, lines, sim, intruder, executor = graph
    plan = sim.create_publisher(PathMsg, topics.PLAN, qos.LATCHED)
    plan.publish(PathMsg())  # the watcher takes odometry once a plan is here
    assert spin_until(executor, lambda: watcher.plans)
    odoms = []
    for node in (sim, intruder):
        node.create_publisher(Clock, topics.CLOCK, qos.STREAM)
        odoms.append(node.create_publisher(Odometry, '/' + topics.ODOM, qos.STREAM))
    assert spin_until(
        executor, lambda: len(watcher.graph_warnings) == 2 and len(monitor.sources_seen) == 2
    )
    clock_line, odom_line = watcher.graph_warnings
    assert clock_line.startswith('/clock has 2 publishers (/elsewhere/intruder, /quad_sim)')
    assert odom_line.startswith('/quad/odom has 2 publishers') and 'odometry' in odom_line
    # the intruder's odometry goes back in time: both watchers count it
    assert spin_until(executor, lambda: all(p.get_subscription_count() >= 2 for p in odoms))
    odoms[0].publish(odometry(5.0))
    assert spin_until(executor, lambda: monitor.backwards.last == 5.0)
    assert spin_until(executor, lambda: watcher.backwards.last == 5.0)
    odoms[1].publish(odometry(3.0))
    assert spin_until(executor, lambda: monitor.backwards.count == watcher.backwards.count == 1)
    assert any('went back in time 1 times' in line for line in lines)
    assert len(watcher.graph_warnings) == 3
    err = capfd.readouterr().err
    assert err.count('/clock has 2 publishers') == 1 and 'went back in time' in err
    # under the verdict of the runner's report, each once
    result = replace(
        MissionResult(
            outcome=Outcome.REACHED,
            reason='hovering at the goal',
            scenario=paper_scenario(),
            sim_time=5.0,
            wall_time=1.0,
            real_time_factor=5.0,
            final_position=[12.0, 2.4, 1.0],
            goal=[12.02, 2.4, 1.0],
            bag=None,
            bag_finalized=False,
            report_dir=Path('bags/x_report'),
            analysis=None,
            analysis_error=None,
            plots=[],
            plans=[],
            events=[],
            statuses=[],
            node_exit_codes={},
        ),
        graph_warnings=watcher.graph_warnings,
    )
    report = format_report(result).splitlines()
    assert report[1].startswith('  WARNING') and '/clock has 2 publishers' in report[1]
    assert result.summary()['warnings'] == watcher.graph_warnings
