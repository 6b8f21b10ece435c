"""apf_planner_node on the scans (``sensing: {mode: lidar}``) under replan_sync: a check
plans on the map of exactly the scans stamped up to its input, whatever order the scans
and the odometry arrive in (docs/planner.md, 'Flying on the scans')."""

from dataclasses import asdict

import numpy as np
import pytest
import rclpy
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from apf_common import qos, topics
from apf_common.contracts.replan_sync import parse_answer
from apf_common.testing import spin_until
from apf_planner.planner_node import PlannerNode
from apf_world.map_messages import MAP_QOS
from apf_world.scenario import load_scenario
from apf_world.world import World

pytestmark = pytest.mark.ros

SENSED = """
name: sensed
field: {size: [8.0, 4.0]}
start: [1.0, 2.0]
goal: [7.0, 2.0]
obstacles:
  - name: block
    polygon: [[3.6, 1.2], [4.2, 1.2], [4.2, 2.8], [3.6, 2.8]]
planner: {robot_radius: 0.37}
sensing: {mode: lidar, beams: 180, range: 6.0, rate: 10.0, noise: 0.01, seed: 5}
"""
MS = 1_000_000


def stamp(msg, t_ns: int):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    return msg


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def odometry(t_ns: int, x: float) -> Odometry:
    msg = stamp(Odometry(), t_ns)
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, 2.0
    msg.pose.pose.orientation.w = 1.0
    return msg


def scan(scenario, t_ns: int, x: float) -> LaserScan:
    """The scan of the true world at ``t_ns`` from (x, 2), facing +x."""
    from apf_world.lidar import scan_world

    settings = scenario.sensing.lidar_settings()
    taken = scan_world(World(scenario, 0.3), settings, (x, 2.0, 1.0), 0.0, t_ns * 1e-9)
    msg = stamp(LaserScan(), t_ns)
    msg.header.frame_id = 'laser'
    msg.angle_min, msg.angle_increment = settings.angle_min, settings.angle_increment
    msg.range_min, msg.range_max = settings.range_min, settings.range_max
    msg.scan_time = 1.0 / settings.rate
    msg.ranges = taken.ranges.astype(np.float32).tolist()
    return msg


def fly(tmp_path, order: str):
    """The planner fed the first 0.6 s of a flight along y = 2 (odometry every 100 ms,
    a scan with each), in ``order``: 'in order' (each scan after its odometry), 'scans
    first' (every scan, the check's and the one after it too, before any odometry) or
    'odometry first' (the check's input before any scan). Each topic's messages in
    order, as one writer's arrive. Its answers, plans, maps (stamps), the log-odds of its
    map and the node."""
    path = tmp_path / f'sensed_{order.replace(" ", "_")}.yaml'
    path.write_text(SENSED)
    scenario = load_scenario(path)
    ctx = Context()
    rclpy.init(context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    params = [Parameter('scenario_file', value=str(path)), Parameter('replan_sync', value=True)]
    planner = PlannerNode(context=ctx, parameter_overrides=params)
    probe = rclpy.create_node('scan_probe', context=ctx)
    try:
        for node in (planner, probe):
            executor.add_node(node)
        answers, plans, maps = [], [], []
        probe.create_subscription(
            String, topics.PLANNER_SYNC, lambda m: answers.append(m.data), qos.SYNC
        )
        probe.create_subscription(Path, topics.PLAN, plans.append, qos.LATCHED)
        probe.create_subscription(OccupancyGrid, topics.PLANNER_MAP, maps.append, MAP_QOS)
        odom_pub = probe.create_publisher(Odometry, topics.ODOM, qos.STREAM)
        scan_pub = probe.create_publisher(LaserScan, topics.SCAN, qos.STREAM)
        assert spin_until(
            executor,
            lambda: (
                answers
                and odom_pub.get_subscription_count() > 0
                and scan_pub.get_subscription_count() > 0
            ),
        )
        xs = {k * 100 * MS: 1.0 + 0.2 * k for k in range(7)}
        odoms = [('odom', t, x) for t, x in xs.items()]
        scans = [('scan', t, x) for t, x in xs.items()]
        if order == 'in order':
            events = [e for pair in zip(odoms, scans, strict=True) for e in pair]
        else:
            events = scans + odoms if order == 'scans first' else odoms + scans
        for kind, t, x in events:
            if kind == 'odom':
                odom_pub.publish(odometry(t, x))
            else:
                scan_pub.publish(scan(scenario, t, x))
            # The messages of one writer arrive in order, the two topics in any.
            for _ in range(3):
                executor.spin_once(timeout_sec=0.01)
        assert spin_until(executor, lambda: len(answers) >= 2 and planner.sensing.scans == 7)
        # The map of the last scan (0.6 s), after the check's answer, reaches the probe.
        assert spin_until(executor, lambda: maps and stamp_ns(maps[-1]) == 600 * MS)
        return (
            [asdict(parse_answer(a)) for a in answers],
            [[(p.pose.position.x, p.pose.position.y) for p in msg.poses] for msg in plans],
            [stamp_ns(m) for m in maps],
            planner.sensing.sensed.grid.log_odds.copy(),
            planner,
        )
    finally:
        for node in (planner, probe):
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=ctx)


def test_a_check_plans_on_the_scans_stamped_up_to_its_input_whatever_came_first(tmp_path):
    flights = [fly(tmp_path, order) for order in ('in order', 'scans first', 'odometry first')]
    for answers, plans, maps, _, planner in flights:
        # The check at 0.5 s, on the odometry of 0.5 s, replans: the scans found the
        # first plan (straight through the block, told nothing) blocked.
        assert [a['check_ns'] for a in answers[:2]] == [0, 500 * MS]
        assert answers[1]['input_ns'] == 500 * MS and answers[1]['replanned'] is True
        # Said once: the scans after the first to find it blocked find the same plan.
        assert answers[1]['reason'].count('plan blocked on the map') == 1
        assert len(plans) == 2 and planner.sensing.refused == 0
        # Every scan went into the map in stamp order, each published once it changed it.
        assert maps == sorted(maps) and len(maps) > 2
    # The same scans in the map at the check (those of 0 to 0.5 s, not the one of 0.6 s
    # that came before the check's odometry): the same answer, the same plan to the bit.
    first = flights[0]
    for other in flights[1:]:
        assert other[0][:2] == first[0][:2]
        assert other[1] == first[1]
        np.testing.assert_array_equal(other[3], first[3])
    # The replan went around the block, not through it.
    around = np.array(first[1][1])
    inside = (around[:, 0] > 3.6) & (around[:, 0] < 4.2) & (np.abs(around[:, 1] - 2.0) < 0.8)
    assert not inside.any()
