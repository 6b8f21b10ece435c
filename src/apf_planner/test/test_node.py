"""apf_planner_node in-process: latched plan, replans on a new goal and a moved obstacle."""

import subprocess
import sys
from dataclasses import asdict

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from apf_common import qos, topics
from apf_common.contracts import planner_events
from apf_common.contracts.replan_sync import parse_answer
from apf_common.params import ParameterError
from apf_common.testing import spin_until
from apf_planner.planner import plan
from apf_planner.planner_node import PlannerNode
from apf_world.scenario import paper_scenario

pytestmark = pytest.mark.ros


@pytest.fixture
def graph():
    ctx = Context()
    rclpy.init(context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    nodes = []

    def add(node):
        nodes.append(node)
        executor.add_node(node)
        return node

    try:
        yield ctx, executor, add
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=ctx)


def test_late_subscriber_gets_the_plan_and_a_new_goal_replans(graph):
    ctx, executor, add = graph
    planner = add(
        PlannerNode(context=ctx, parameter_overrides=[Parameter('replan_period', value=0.1)])
    )
    # Let the planner publish its start-up plan before anyone listens.
    for _ in range(5):
        executor.spin_once(timeout_sec=0.02)
    probe = add(rclpy.create_node('probe', context=ctx))
    paths, events = [], []
    probe.create_subscription(Path, topics.PLAN, paths.append, qos.LATCHED)
    probe.create_subscription(String, topics.PLANNER_EVENTS, events.append, qos.EVENTS)
    assert spin_until(executor, lambda: len(paths) >= 1 and len(events) >= 2)
    first = paths[0]
    scenario = paper_scenario()
    assert first.header.frame_id == 'map'
    xy = np.array([[p.pose.position.x, p.pose.position.y] for p in first.poses])
    np.testing.assert_allclose(xy, plan(scenario, 'verlet').waypoints)  # deterministic
    assert {p.pose.position.z for p in first.poses} == {scenario.altitude}
    event = planner_events.decode(events[0].data)
    assert event['plan_id'] == 1 and event['neglected'] == ['center']
    assert {'predicted', 'position', 'distances_m', 'stamp'} <= set(event)

    goal_pub = probe.create_publisher(PoseStamped, topics.GOAL_POSE, qos.CONTROL)
    goal = PoseStamped()
    goal.header.frame_id = 'map'
    goal.pose.position.x, goal.pose.position.y = 8.0, 1.0
    assert spin_until(executor, lambda: goal_pub.get_subscription_count() > 0)
    goal_pub.publish(goal)
    assert spin_until(executor, lambda: len(paths) >= 2)
    last = paths[-1].poses[-1].pose.position
    assert np.hypot(last.x - 8.0, last.y - 1.0) <= scenario.planner.goal_tolerance + 1e-9
    assert planner.plan_id == 2


def test_moved_obstacle_triggers_a_replan(graph):
    ctx, executor, add = graph
    planner = add(
        PlannerNode(context=ctx, parameter_overrides=[Parameter('replan_period', value=0.1)])
    )
    probe = add(rclpy.create_node('world', context=ctx))
    paths = []
    probe.create_subscription(Path, topics.PLAN, paths.append, qos.LATCHED)
    world_pub = probe.create_publisher(MarkerArray, topics.WORLD_OBSTACLES, qos.LATCHED)
    assert spin_until(executor, lambda: len(paths) >= 1)
    markers = MarkerArray()
    for i, o in enumerate(paper_scenario().obstacles):
        m = Marker(ns='obstacles', id=i, type=Marker.CYLINDER, action=Marker.ADD, text=o.name)
        m.pose.position.x, m.pose.position.y = float(o.center[0]), float(o.center[1])
        if o.name == 'right':
            m.pose.position.y = 4.5  # moved out of the way of the goal
        m.scale.x = m.scale.y = 2.0 * o.radius
        markers.markers.append(m)
    world_pub.publish(markers)
    assert spin_until(executor, lambda: len(paths) >= 2)
    assert planner.last_result is not None and planner.last_result.success
    # With right moved away from the goal only the first local minimum remains.
    assert len(planner.last_result.local_minima) == 1


def test_an_obstacle_coming_within_sensing_range_triggers_a_replan(graph):
    ctx, executor, add = graph
    planner = add(
        PlannerNode(
            context=ctx,
            parameter_overrides=[
                Parameter('replan_period', value=0.1),
                Parameter('sensing_range', value=1.0),
            ],
        )
    )
    # From the start every obstacle is more than 1 m away: a straight first plan.
    assert not planner.known.any()
    assert planner.last_result.success and not planner.last_result.local_minima
    probe = add(rclpy.create_node('odom', context=ctx))
    paths = []
    probe.create_subscription(Path, topics.PLAN, paths.append, qos.LATCHED)
    odom_pub = probe.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
    assert spin_until(executor, lambda: len(paths) >= 1 and odom_pub.get_subscription_count())
    odom = Odometry()
    odom.header.frame_id = 'odom'
    odom.pose.pose.position.x, odom.pose.pose.position.y = 2.9, 4.5
    odom_pub.publish(odom)
    assert spin_until(executor, lambda: len(paths) >= 2)
    assert planner.known.tolist() == [True, True, False]  # left and center, not right
    start = paths[-1].poses[0].pose.position
    assert (start.x, start.y) == (2.9, 4.5)  # replanned from the current position
    assert planner.last_result.success


def test_robot_radius_parameter(graph):
    ctx, _, add = graph
    scenario = paper_scenario()
    # Default -1: the scenario's planner.robot_radius.
    planner = add(PlannerNode(context=ctx))
    assert planner.scenario.planner.robot_radius == scenario.planner.robot_radius == 0.37
    assert planner.last_result.robot_radius_m == 0.37
    assert planner.last_result.min_clearance_m > 0.37
    # 0: the paper's point robot (a different path).
    point = add(
        PlannerNode(context=ctx, parameter_overrides=[Parameter('robot_radius', value=0.0)])
    )
    assert point.scenario.planner.robot_radius == point.last_result.robot_radius_m == 0.0
    assert point.last_result.waypoints.shape != planner.last_result.waypoints.shape
    # Larger than the start's clearance (0.74 m from the north wall): refused, naming it.
    with pytest.raises(ParameterError, match=r'robot_radius.*start'):
        PlannerNode(context=ctx, parameter_overrides=[Parameter('robot_radius', value=0.8)])


U_TRAP = """
name: u_trap
field: {size: [14.0, 6.0]}
start: [1.0, 3.0]
goal: [13.0, 3.0]
obstacles:
  - name: U
    polygon: [[6, 1.5], [8, 1.5], [8, 4.5], [6, 4.5], [6, 4.0], [7.6, 4.0], [7.6, 2.0], [6, 2.0]]
    repulsive_gain: 2.0
planner: {robot_radius: 0.37}
"""


def test_a_trap_is_planned_by_the_fallback_and_says_so(graph, tmp_path):
    ctx, executor, add = graph
    path = tmp_path / 'u.yaml'
    path.write_text(U_TRAP)
    probe = add(rclpy.create_node('probe', context=ctx))
    paths, events = [], []
    probe.create_subscription(Path, topics.PLAN, paths.append, qos.LATCHED)
    probe.create_subscription(String, topics.PLANNER_EVENTS, events.append, qos.EVENTS)
    add(
        PlannerNode(context=ctx, parameter_overrides=[Parameter('scenario_file', value=str(path))])
    )
    assert spin_until(executor, lambda: paths and any('fallback' in e.data for e in events))
    last = paths[-1].poses[-1].pose.position
    assert np.hypot(last.x - 13.0, last.y - 3.0) <= 0.1 + 1e-9
    fallback = next(planner_events.decode(e.data) for e in events if '"fallback"' in e.data)
    assert fallback['kind'] == 'fallback' and fallback['method'] == 'navigation'
    assert fallback['verlet_status'] == 'trapped' and fallback['status'] == 'reached'
    assert fallback['segments'][-1]['method'] == 'navigation'


def test_a_flood_of_bad_goals_is_refused_with_one_warning_and_no_replan(graph, capfd):
    ctx, executor, add = graph
    planner = add(PlannerNode(context=ctx))
    probe = add(rclpy.create_node('probe', context=ctx))
    goal_pub = probe.create_publisher(PoseStamped, topics.GOAL_POSE, qos.CONTROL)
    assert spin_until(executor, lambda: goal_pub.get_subscription_count() > 0)
    goal = PoseStamped()
    goal.header.frame_id = 'map'
    for k in range(1, 31):  # outside the field, inside an obstacle, not finite
        x, y = [(1e9, 1e9), (2.97, 2.97), (float('nan'), 1.0)][k % 3]
        goal.pose.position.x, goal.pose.position.y = x, y
        goal_pub.publish(goal)
        assert spin_until(executor, lambda n=k: planner.goals_refused == n)
    assert planner.plan_id == 1  # the start-up plan only
    warnings = [line for line in capfd.readouterr().err.splitlines() if 'WARN' in line]
    assert len(warnings) == 1 and '(1 goals refused so far)' in warnings[0], warnings


MOVING = """name: moving
field:
  size: [8.0, 4.0]
start: [1.0, 2.0]
goal: [7.0, 2.0]
altitude: 1.0
obstacles:
  - name: drifter
    circle: {center: [4.0, 1.4], radius: 0.3}
    velocity: [0.0, -0.15]
    repulsive_gain: 1.0
"""


def _odometry(t_ns: int, x: float = 1.0, y: float = 2.0) -> Odometry:
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    return msg


def _world(t_ns: int, y: float) -> MarkerArray:
    m = Marker(ns='obstacles', id=0, type=Marker.CYLINDER, action=Marker.ADD, text='drifter')
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    m.pose.position.x, m.pose.position.y = 4.0, y
    m.scale.x = m.scale.y = 0.6
    return MarkerArray(markers=[m])


def test_lockstep_replans_use_the_inputs_stamped_for_the_check(graph, tmp_path):
    """replan_sync: the check at 0.5 s waits for the odometry and the world stamped 0.5 s,
    takes those (not a newer world), stamps its plan 0.5 s + latency and answers on
    planner/sync; the start-up plan is the answer to the check at 0."""
    path = tmp_path / 'moving.yaml'
    path.write_text(MOVING)
    ctx, executor, add = graph
    planner = add(
        PlannerNode(
            context=ctx,
            parameter_overrides=[
                Parameter('scenario_file', value=str(path)),
                Parameter('replan_sync', value=True),
                Parameter('planning_latency', value=0.05),
            ],
        )
    )
    probe = add(rclpy.create_node('sync_probe', context=ctx))
    paths, answers = [], []
    probe.create_subscription(Path, topics.PLAN, paths.append, qos.EVENTS)
    probe.create_subscription(
        String,
        topics.PLANNER_SYNC,
        lambda m: answers.append(asdict(parse_answer(m.data))),
        qos.SYNC,
    )
    odom_pub = probe.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
    world_pub = probe.create_publisher(MarkerArray, topics.WORLD_OBSTACLES, qos.LATCHED)
    assert spin_until(executor, lambda: len(answers) >= 1 and len(paths) >= 1)
    assert answers[0] == {
        'check_ns': 0, 'input_ns': 0, 'effective_ns': 0, 'replanned': True,
        'next_check_ns': 500_000_000, 'latency_ns': 50_000_000, 'plan_id': 1,
        'reason': 'start-up',
    }  # fmt: skip
    assert paths[0].header.stamp.sec == 0 and paths[0].header.stamp.nanosec == 0
    assert spin_until(
        executor,
        lambda: odom_pub.get_subscription_count() > 0 and world_pub.get_subscription_count() > 0,
    )
    # Before the check time: nothing happens, whatever arrives.
    odom_pub.publish(_odometry(480_000_000, 1.4))
    world_pub.publish(_world(480_000_000, 1.33))
    # The check's odometry alone: the world stamped for it is awaited.
    odom_pub.publish(_odometry(500_000_000, 1.5))
    for _ in range(20):
        executor.spin_once(timeout_sec=0.01)
    assert len(answers) == 1, 'answered without the world stamped for the check'
    # Then that world and a later one, the newest: the check takes the one of its time.
    world_pub.publish(_world(500_000_000, 1.0))
    world_pub.publish(_world(520_000_000, 0.5))
    assert spin_until(executor, lambda: len(answers) >= 2)
    answer = answers[1]
    assert answer['check_ns'] == answer['input_ns'] == 500_000_000
    assert answer['effective_ns'] == 550_000_000 and answer['replanned'] is True
    assert answer['reason'] == 'obstacle moved' and answer['next_check_ns'] == 1_000_000_000
    assert spin_until(executor, lambda: len(paths) >= 2)
    assert (paths[1].header.stamp.sec, paths[1].header.stamp.nanosec) == (0, 550_000_000)
    # Planned from the odometry of 0.5 s, around the drifter where it was at 0.5 s.
    first = paths[1].poses[0].pose.position
    assert (first.x, first.y) == pytest.approx((1.5, 2.0))
    assert planner.planned_world[0].center.tolist() == pytest.approx([4.0, 1.0])
    # The next check: the obstacle has not moved since (within move_tolerance): answered
    # without a plan.
    world_pub.publish(_world(1_000_000_000, 1.005))
    odom_pub.publish(_odometry(1_000_000_000, 2.0))
    assert spin_until(executor, lambda: len(answers) >= 3)
    assert answers[2]['replanned'] is False and answers[2]['plan_id'] is None
    assert answers[2]['effective_ns'] == 1_050_000_000 and len(paths) == 2
    # The world is taken raw (converted only for the check that uses it): bytes that are
    # no MarkerArray's are counted and ignored, kept by stamp or not.
    planned = planner.planned_world
    for hostile in (b'', b'\x00\x01\x00\x00\x05', bytes(range(256)), b'\x00\x01' + bytes(30)):
        planner.on_world(hostile)
    assert planner.worlds_undecodable >= 2 and planner.planned_world is planned
    world_pub.publish(_world(1_500_000_000, 1.0))
    odom_pub.publish(_odometry(1_500_000_000, 2.5))
    assert spin_until(executor, lambda: len(answers) >= 4)  # and it goes on answering


def test_lockstep_replans_without_a_changing_world_have_no_checks(graph):
    """The paper scenario (nothing moves, no sensing): the start-up answer says there will
    be no checks, and a new goal replans at once."""
    ctx, executor, add = graph
    planner = add(
        PlannerNode(context=ctx, parameter_overrides=[Parameter('replan_sync', value=True)])
    )
    probe = add(rclpy.create_node('static_probe', context=ctx))
    answers = []
    probe.create_subscription(
        String,
        topics.PLANNER_SYNC,
        lambda m: answers.append(asdict(parse_answer(m.data))),
        qos.SYNC,
    )
    assert spin_until(executor, lambda: len(answers) >= 1)
    assert answers[0]['next_check_ns'] is None and answers[0]['replanned'] is True
    assert planner.next_check_ns is None
    goal_pub = probe.create_publisher(PoseStamped, topics.GOAL_POSE, qos.CONTROL)
    goal = PoseStamped()
    goal.header.frame_id = 'map'
    goal.pose.position.x, goal.pose.position.y = 8.0, 1.0
    assert spin_until(executor, lambda: goal_pub.get_subscription_count() > 0)
    goal_pub.publish(goal)
    assert spin_until(executor, lambda: planner.plan_id == 2)
    assert len(answers) == 1


def test_lockstep_checks_with_sensing_need_only_the_odometry(graph):
    """A static world with sensing_range: a check at every 0.5 s on the odometry stamped
    for it (no world to wait for); an obstacle coming within range there replans."""
    ctx, executor, add = graph
    planner = add(
        PlannerNode(
            context=ctx,
            parameter_overrides=[
                Parameter('replan_sync', value=True),
                Parameter('sensing_range', value=1.0),
            ],
        )
    )
    probe = add(rclpy.create_node('sensing_probe', context=ctx))
    answers = []
    probe.create_subscription(
        String,
        topics.PLANNER_SYNC,
        lambda m: answers.append(asdict(parse_answer(m.data))),
        qos.SYNC,
    )
    odom_pub = probe.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
    assert spin_until(executor, lambda: answers and odom_pub.get_subscription_count() > 0)
    assert answers[0]['next_check_ns'] == 500_000_000
    start = paper_scenario().start
    odom_pub.publish(_odometry(500_000_000, float(start[0]), float(start[1])))
    assert spin_until(executor, lambda: len(answers) >= 2)
    assert answers[1]['replanned'] is False and answers[1]['input_ns'] == 500_000_000
    # Next to the obstacle 'left' at the check of 1 s: sensed, replanned from there.
    left = next(o for o in paper_scenario().obstacles if o.name == 'left')
    x, y = float(left.center[0]), float(left.center[1] - left.radius - 0.8)
    odom_pub.publish(_odometry(1_000_000_000, x, y))
    assert spin_until(executor, lambda: len(answers) >= 3)
    assert answers[2]['replanned'] is True and answers[2]['reason'] == 'obstacle sensed'
    assert planner.known.any() and planner.last_result is not None


CROSSING = """
name: crossing
field: {size: [14.0, 6.0]}
start: [1.5, 3.0]
goal: [12.5, 3.0]
obstacles:
  - name: mover
    circle: {center: [3.5, 0.8], radius: 0.4}
    velocity: [0.0, 0.6]
planner: {robot_radius: 0.37}
"""


def test_a_moving_obstacle_is_planned_around_where_it_will_be(graph, tmp_path):
    from dataclasses import replace

    from apf_world.markers import obstacle_markers
    from apf_world.scenario import load_scenario

    path = tmp_path / 'crossing.yaml'
    path.write_text(CROSSING)
    ctx, executor, add = graph
    planner = add(
        PlannerNode(
            context=ctx,
            parameter_overrides=[
                Parameter('scenario_file', value=str(path)),
                Parameter('replan_period', value=0.1),
            ],
        )
    )
    scenario = load_scenario(path)
    snapshot = plan(scenario, 'hybrid')
    predicted = plan(scenario, 'hybrid', prediction_horizon=3.0, prediction_speed=1.0)
    first = planner.last_result
    # The start-up plan is the predicted one (the scenario's velocity), not the snapshot's
    # straight line through where the mover is going.
    np.testing.assert_allclose(first.waypoints, predicted.waypoints)
    assert not np.array_equal(first.waypoints, snapshot.waypoints)
    # world/obstacles says it now moves away (south): the velocity arrow is read, and the
    # replan keeps the straight line.
    probe = add(rclpy.create_node('world', context=ctx))
    world_pub = probe.create_publisher(MarkerArray, topics.WORLD_OBSTACLES, qos.LATCHED)
    (mover,) = scenario.obstacles
    away = replace(mover.translated(np.array([0.0, 0.1])), velocity=np.array([0.0, -0.6]))
    assert spin_until(executor, lambda: world_pub.get_subscription_count() > 0)
    world_pub.publish(obstacle_markers((away,), 3.0, 0))
    assert spin_until(executor, lambda: planner.plan_id >= 2)
    assert np.allclose(planner.world[0].velocity, [0.0, -0.6])
    straight = planner.last_result.waypoints
    assert np.abs(straight[:, 1] - 3.0).max() < 1e-6


FLEET_LINE = """
name: line
field: {size: [10.0, 4.0]}
planner: {robot_radius: 0.37}
vehicles:
  - {name: uav1, start: [1.0, 2.0], goal: [9.0, 2.0]}
  - {name: uav2, start: [9.0, 2.0], goal: [1.0, 2.0]}
"""


def test_a_fleet_planner_plans_for_its_namespace_around_the_other_vehicle(graph, tmp_path):
    ctx, executor, add = graph
    file = tmp_path / 'line.yaml'
    file.write_text(FLEET_LINE)
    planner = add(
        PlannerNode(
            context=ctx,
            namespace='/uav2',
            parameter_overrides=[
                Parameter('scenario_file', value=str(file)),
                Parameter('replan_period', value=0.1),
            ],
        )
    )
    assert [o.name for o in planner.world] == ['uav1'] and planner.world[0].vehicle
    probe = add(rclpy.create_node('world', context=ctx))
    paths = []
    probe.create_subscription(Path, '/uav2/plan', paths.append, qos.LATCHED)
    world_pub = probe.create_publisher(MarkerArray, '/uav2/world/obstacles', qos.LATCHED)
    assert spin_until(executor, lambda: len(paths) >= 1)
    xy = np.array([[p.pose.position.x, p.pose.position.y] for p in paths[0].poses])
    # Its own start and goal; uav1, still on uav2's goal, is left out of the plan.
    np.testing.assert_allclose(xy[0], [9.0, 2.0])
    assert np.hypot(*(xy[-1] - [1.0, 2.0])) <= 0.1 + 1e-9
    assert planner.last_result.success
    # uav1 moves to the middle of the line: uav2 plans around it.
    m = Marker(ns='obstacles', id=0, type=Marker.CYLINDER, action=Marker.ADD, text='uav1')
    m.pose.position.x, m.pose.position.y = 5.0, 2.0
    m.scale.x = m.scale.y = 2 * 0.3216
    world_pub.publish(MarkerArray(markers=[m]))
    assert spin_until(executor, lambda: len(paths) >= 2)
    xy = np.array([[p.pose.position.x, p.pose.position.y] for p in paths[-1].poses])
    clearance = np.hypot(xy[:, 0] - 5.0, xy[:, 1] - 2.0).min() - 0.3216
    assert clearance > 0.37, clearance
    assert planner.last_result.success


def test_a_fleet_planner_outside_the_fleet_namespaces_is_refused(graph, tmp_path):
    ctx, _, _ = graph
    file = tmp_path / 'line.yaml'
    file.write_text(FLEET_LINE)
    with pytest.raises(ParameterError, match='namespace /uav3 is none of'):
        PlannerNode(
            context=ctx,
            namespace='/uav3',
            parameter_overrides=[Parameter('scenario_file', value=str(file))],
        )


def test_the_first_vehicle_of_a_fleet_plans_through_the_ones_that_give_way(graph, tmp_path):
    ctx, _, add = graph
    file = tmp_path / 'line.yaml'
    file.write_text(FLEET_LINE)
    paths = {}
    # One namespace per vehicle: the node of /uav1 gives way to nobody, and with
    # fleet_priority false it plans around uav2 like any moving obstacle.
    for priority in (True, False):
        node = add(
            PlannerNode(
                context=ctx,
                namespace='/uav1',
                parameter_overrides=[
                    Parameter('scenario_file', value=str(file)),
                    Parameter('fleet_priority', value=priority),
                ],
            )
        )
        assert node.given_way == (frozenset({'uav2'}) if priority else frozenset())
        node.world = (node.world[0].translated(np.array([-4.0, 0.0])),)  # uav2 at [5, 2]
        node.replan('test')
        xy = node.last_result.waypoints
        paths[priority] = np.hypot(xy[:, 0] - 5.0, xy[:, 1] - 2.0).min()
        if priority:
            # uav2 gives way: uav1 does not plan around it, it only keeps it on its left
            # (the side rule of head-on meetings, apf_planner.give_way.KeepRight).
            node.keep_right = None
            node.replan('test')
            straight = node.last_result.waypoints
            assert np.hypot(straight[:, 0] - 5.0, straight[:, 1] - 2.0).min() < 0.1
            beside = xy[np.argmin(np.abs(xy[:, 0] - 5.0))]
            assert beside[1] < 2.0 - 0.3  # passed on its right (south, flying east)
    assert paths[False] > 0.3216 + 0.37


FLEET_CORRIDOR = """
name: corridor
field: {size: [14.0, 6.0]}
planner: {robot_radius: 0.37}
vehicles:
  - {name: uav1, start: [1.0, 3.0], goal: [13.0, 3.0]}
  - {name: uav2, start: [13.0, 3.0], goal: [1.0, 3.0]}
obstacles:
  - {name: north, polygon: [[5.0, 3.9], [9.0, 3.9], [9.0, 5.5], [5.0, 5.5]]}
  - {name: south, polygon: [[5.0, 0.5], [9.0, 0.5], [9.0, 2.1], [5.0, 2.1]]}
"""


def test_the_vehicle_that_gives_way_plans_a_retreat_then_its_goal(graph, tmp_path):
    ctx, _, add = graph
    file = tmp_path / 'corridor.yaml'
    file.write_text(FLEET_CORRIDOR)
    node = add(
        PlannerNode(
            context=ctx,
            namespace='/uav2',
            parameter_overrides=[Parameter('scenario_file', value=str(file))],
        )
    )
    # The start-up plan: uav1 will come through the corridor, too narrow for both.
    assert node.give_way.yielding_to == ('uav1',)
    end = node.last_result.waypoints[-1]
    assert abs(end[1] - 3.0) > node.give_way.abreast and end[0] > 9.0
    assert node.world_changed() == 'giving way'  # checked again whether anything moves
    # uav1 through the corridor, by uav2's start: the plan goes to the goal.
    uav1 = next(i for i, o in enumerate(node.world) if o.name == 'uav1')
    world = list(node.world)
    world[uav1] = world[uav1].translated(np.array([11.5, 0.0]))
    node.world = tuple(world)
    node.replan('test')
    assert node.give_way.yielding_to == ()
    assert np.hypot(*(node.last_result.waypoints[-1] - [1.0, 3.0])) < 0.15


def test_the_node_starts_without_scipy():
    """scipy (half a second of start-up) is imported only when the navigation function
    runs: the paper's field, planned by the heuristic, never needs it."""
    code = (
        'import sys, apf_planner.planner_node\n'
        'from apf_planner.planner import plan\n'
        'from apf_world.scenario import paper_scenario\n'
        'result = plan(paper_scenario())\n'
        "assert 'scipy' not in sys.modules, sorted(m for m in sys.modules if 'scipy' in m)[:3]\n"
        'print(result.reached)\n'
    )
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().endswith('True')
