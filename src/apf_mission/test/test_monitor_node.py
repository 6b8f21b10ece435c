"""mission_monitor_node in an executor: waiting -> flying -> the verdict on mission/status."""

import contextlib
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from apf_common import qos, topics
from apf_common.contracts import sim_status
from apf_common.contracts.mission_status import parse_status
from apf_mission.monitor_node import MonitorNode

pytestmark = pytest.mark.ros

SCENARIO = """
name: monitor_test
field: {size: [6.0, 4.0]}
start: [1.0, 1.0]
goal: [5.0, 3.0]
altitude: 1.0
"""


@pytest.fixture
def graph(tmp_path, request):
    path = tmp_path / 's.yaml'
    path.write_text(SCENARIO)
    ctx = Context()
    rclpy.init(context=ctx)
    overrides = {'scenario_file': str(path), **getattr(request, 'param', {})}
    monitor = MonitorNode(
        context=ctx,
        parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()],
    )
    sim = Node('fake_sim', context=ctx)
    statuses = []
    sim.create_subscription(
        DiagnosticStatus,
        topics.MISSION_STATUS,
        lambda m: statuses.append(parse_status(m)),
        qos.LATCHED,
    )
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(monitor)
    executor.add_node(sim)
    yield monitor, sim, executor, statuses
    executor.shutdown()
    monitor.destroy_node()
    sim.destroy_node()
    rclpy.try_shutdown(context=ctx)


def spin(executor, seconds=0.3, until=None):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and not (until and until()):
        executor.spin_once(timeout_sec=0.02)


def odometry(t, x, y, z=1.0):
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), round((t % 1) * 1e9)
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = x, y, z
    return msg


def test_waiting_flying_reached_and_the_exit(graph):
    monitor, sim, executor, statuses = graph
    odom = sim.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
    spin(executor, 2.0, until=lambda: statuses and odom.get_subscription_count())
    assert statuses[-1].phase == 'waiting' and statuses[-1].goal == (5.0, 3.0, 1.0)
    odom.publish(odometry(0.0, 1.0, 1.0))
    spin(executor)
    assert statuses[-1].phase == 'waiting'  # t_0 again and again is not a flight
    odom.publish(odometry(0.02, 1.0, 1.0))
    spin(executor, 2.0, until=lambda: statuses[-1].phase == 'flying')
    assert statuses[-1].flight_start_s == 0.0
    for k in range(80):  # at the goal, at rest, for 1.6 s of sim time
        odom.publish(odometry(1.0 + 0.02 * k, 5.0, 3.0))
        spin(executor, 0.01)
    spin(executor, 2.0, until=lambda: statuses[-1].terminal)
    final = statuses[-1]
    assert final.phase == 'reached' and 'hovering at the goal' in final.reason
    assert final.verdict_time_s == pytest.approx(2.0, abs=0.1)
    assert [s.phase for s in statuses].index('flying') < len(statuses) - 1
    spin(executor, 2.0, until=lambda: monitor.exit_code is not None)
    assert monitor.exit_code == 0  # after the verdict went out


def test_a_collision_is_the_verdict_and_exits_1(graph):
    monitor, sim, executor, statuses = graph
    status = sim.create_publisher(String, topics.SIM_STATUS, qos.LATCHED)
    status.publish(
        String(
            data=sim_status.encode(
                sim_status.status_record(3.2, [1.0, 5.8, 1.0], 0, 0, 0, ('wall', 'wall_north'))
            )
        )
    )
    spin(executor, 2.0, until=lambda: statuses and statuses[-1].terminal)
    assert statuses[-1].phase == 'collided' and 'wall_north' in statuses[-1].reason
    spin(executor, 2.0, until=lambda: monitor.exit_code is not None)
    assert monitor.exit_code == 1


def test_a_goal_outside_the_field_is_not_the_missions(graph):
    monitor, sim, executor, _ = graph
    goals = sim.create_publisher(PoseStamped, topics.GOAL_POSE, qos.CONTROL)
    spin(executor, 2.0, until=lambda: goals.get_subscription_count() > 0)
    for x, y in ((50.0, 2.0), (3.0, 2.0)):
        msg = PoseStamped()
        msg.header.frame_id = 'map'
        msg.pose.position.x, msg.pose.position.y = x, y
        goals.publish(msg)
        spin(executor, 0.3)
    assert tuple(monitor.judge.goal) == (3.0, 2.0, 1.0)  # the second one only


@pytest.mark.parametrize('graph', [{'stall_limit': 0.5}], indirect=True)
def test_sim_time_that_stops_in_flight_is_a_failed_verdict_and_exits_3(graph):
    monitor, sim, executor, statuses = graph
    odom = sim.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
    spin(executor, 2.0, until=lambda: statuses and odom.get_subscription_count())
    for _ in range(15):  # t_0 held for 1.5 s, three stall limits: the start gate, no stall
        odom.publish(odometry(0.0, 1.0, 1.0))
        spin(executor, 0.1)
    assert statuses[-1].phase == 'waiting' and not statuses[-1].terminal
    odom.publish(odometry(0.02, 1.0, 1.0))
    odom.publish(odometry(0.04, 1.1, 1.0))
    spin(executor, 2.0, until=lambda: statuses[-1].phase == 'flying')
    spin(executor, 5.0, until=lambda: statuses[-1].terminal)  # then nothing: a dead clock
    final = statuses[-1]
    assert final.phase == 'failed' and final.level == 2  # ERROR
    assert 'sim time stalled at 0.04 s for 0.5 s' in final.reason
    spin(executor, 2.0, until=lambda: monitor.exit_code is not None)
    assert monitor.exit_code == 3  # apf_mission's 'node failed'


@contextlib.contextmanager
def monitored(path):
    """A monitor node on the scenario ``path`` and a stand-in simulator node reading its
    mission status, on one executor: (monitor, sim, executor, statuses)."""
    ctx = Context()
    rclpy.init(context=ctx)
    monitor = MonitorNode(
        context=ctx, parameter_overrides=[Parameter('scenario_file', value=str(path))]
    )
    sim = Node('fake_sim', context=ctx)
    statuses = []
    sim.create_subscription(
        DiagnosticStatus, topics.MISSION_STATUS, lambda m: statuses.append(parse_status(m)),
        qos.LATCHED,
    )  # fmt: skip
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(monitor)
    executor.add_node(sim)
    try:
        yield monitor, sim, executor, statuses
    finally:
        executor.shutdown()
        monitor.destroy_node()
        sim.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_a_sensors_flight_is_judged_on_the_truth(tmp_path):
    """With the scenario's odometry a sensor, the verdict is the true state's: hovering at
    the goal on quad/odom_truth reaches it while quad/odom, the sensor's, is far off."""
    path = tmp_path / 'sensed.yaml'
    path.write_text(SCENARIO + 'odometry: {position_noise: 0.03, delay: 0.02}\n')
    with monitored(path) as (monitor, sim, executor, statuses):
        assert monitor.odom_topic == topics.ODOM_TRUTH
        truth = sim.create_publisher(Odometry, topics.ODOM_TRUTH, qos.CONTROL)
        sensed = sim.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
        spin(executor, 2.0, until=lambda: statuses and truth.get_subscription_count())
        assert sensed.get_subscription_count() == 0
        for k in range(100):  # the truth at the goal, the sensor somewhere else
            truth.publish(odometry(0.02 * k, 5.0, 3.0))
            sensed.publish(odometry(0.02 * k, 1.0, 1.0))
            spin(executor, 0.01)
        spin(executor, 2.0, until=lambda: statuses[-1].terminal)
        assert statuses[-1].phase == 'reached'


def test_in_gusts_a_jittering_hover_at_the_goal_is_reached(tmp_path):
    """With gusts in the scenario the hold's mean speed is judged (GoalCriteria.in_gusts):
    a vehicle jittering 4 cm about the goal at 0.4 m/s reaches it."""
    path = tmp_path / 'gusty.yaml'
    path.write_text(SCENARIO + 'aerodynamics: true\nwind: {velocity: [6.0, 0.0, 0.0], '
                    'gusts: moderate, seed: 7}\n')  # fmt: skip
    with monitored(path) as (monitor, sim, executor, statuses):
        assert monitor.judge.detector.criteria.averaged
        odom = sim.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
        spin(executor, 2.0, until=lambda: statuses and odom.get_subscription_count())
        for k in range(100):
            msg = odometry(0.02 * k, 5.0 + 0.04 * (-1) ** k, 3.0)
            msg.twist.twist.linear.x = 0.4
            odom.publish(msg)
            spin(executor, 0.01)
        spin(executor, 2.0, until=lambda: statuses[-1].terminal)
        assert statuses[-1].phase == 'reached'
