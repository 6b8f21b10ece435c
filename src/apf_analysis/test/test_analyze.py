"""apf_analyze on a synthetic flight bag whose answers are known by construction, and on
bad input (not MCAP, empty, truncated, topics missing)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseStamped, Transform
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from apf_analysis.analyze import analyze_bag
from apf_analysis.analyze_cli import main as analyze_main
from apf_bag.bag_writer import BagWriter
from apf_common import topics

T0 = 10.0  # s, sim time of the first odometry
DT = 0.01  # s
LEG1 = 400  # samples (4 s at 1 m/s): (1, 1) -> (5, 1)
LEG2 = 290  # samples (2.9 s at 1 m/s): (5, 1) -> (5, 3.9)
DZ = 0.3  # m: reference error on the first REF_OFF references
REF_OFF = 100
MOVE_AT = 11.0  # s: the obstacle 'left' jumps away at this time


def stamp(t: float) -> Time:
    ns = round(t * 1e9)
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


def position(k: int) -> np.ndarray:
    if k <= LEG1:
        return np.array([1.0 + k * DT, 1.0, 1.0])
    return np.array([5.0, 1.0 + (k - LEG1) * DT, 1.0])


def odometry(k: int) -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp(T0 + k * DT)
    msg.header.frame_id = 'odom'
    msg.child_frame_id = 'base_link'
    p = position(k)
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = map(float, p)
    msg.pose.pose.orientation.w = 1.0
    return msg


def reference(t: float, p: np.ndarray) -> MultiDOFJointTrajectory:
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = stamp(t)
    msg.joint_names = ['base_link']
    point = MultiDOFJointTrajectoryPoint()
    transform = Transform()
    transform.translation.x, transform.translation.y, transform.translation.z = map(float, p)
    transform.rotation.w = 1.0
    point.transforms = [transform]
    msg.points = [point]
    return msg


def plan(points) -> PathMsg:
    msg = PathMsg()
    msg.header.frame_id = 'map'
    for x, y in points:
        pose = PoseStamped()
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, y, 1.0
        msg.poses.append(pose)
    return msg


def world(t: float, circle_center) -> MarkerArray:
    circle = Marker(ns='obstacles', id=0, type=Marker.CYLINDER, text='left')
    circle.header.stamp = stamp(t)
    circle.pose.position.x, circle.pose.position.y = circle_center
    circle.scale.x = circle.scale.y = 0.2
    square = Marker(ns='obstacles', id=1, type=Marker.LINE_STRIP, text='block')
    square.header.stamp = stamp(t)
    square.points = [
        Point(x=6.0, y=2.0),
        Point(x=7.0, y=2.0),
        Point(x=7.0, y=3.0),
        Point(x=6.0, y=3.0),
    ]
    walls = Marker(ns='walls', id=0, type=Marker.LINE_STRIP)
    walls.points = [
        Point(x=0.0, y=0.0),
        Point(x=8.0, y=0.0),
        Point(x=8.0, y=5.0),
        Point(x=0.0, y=5.0),
        Point(x=0.0, y=0.0),
    ]
    return MarkerArray(markers=[circle, square, walls])


TYPES = {
    topics.ODOM: 'nav_msgs/msg/Odometry',
    topics.PLAN: 'nav_msgs/msg/Path',
    topics.REFERENCE: 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    topics.SIM_STATUS: 'std_msgs/msg/String',
    topics.PLANNER_EVENTS: 'std_msgs/msg/String',
    topics.WORLD_OBSTACLES: 'visualization_msgs/msg/MarkerArray',
    topics.ROTOR_SPEEDS: 'sensor_msgs/msg/JointState',
    topics.GOAL_POSE: 'geometry_msgs/msg/PoseStamped',
}


def write_flight(path: Path, *, skip=(), goal_pose=None) -> Path:
    """The synthetic flight: messages in time order, log time = sim time."""
    timeline: list[tuple[float, str, object]] = [
        (T0 - 0.5, topics.PLAN, plan([(1.0, 1.0), (2.0, 2.0)])),  # replaced below
        (T0 - 0.4, topics.PLAN, plan([(1.0, 1.0), (3.0, 1.0), (5.0, 1.0), (5.0, 4.0)])),
        (T0 - 0.3, topics.SIM_STATUS, String(data=json.dumps({'collided': False}))),
        (T0, topics.WORLD_OBSTACLES, world(T0, (3.0, 1.3))),
        (MOVE_AT, topics.WORLD_OBSTACLES, world(MOVE_AT, (3.0, 2.5))),
        (
            T0 + 1.5,
            topics.PLANNER_EVENTS,
            String(
                data=json.dumps({'plan_id': 1, 'predicted': [2.9, 5.0], 'position': [2.8, 4.9]})
            ),
        ),
        (
            T0 + 2.5,
            topics.PLANNER_EVENTS,
            String(
                data=json.dumps({'plan_id': 1, 'predicted': [4.0, 2.0], 'position': [4.1, 2.0]})
            ),
        ),
        # Outside the odometry's time span: must not count.
        (T0 - 0.2, topics.REFERENCE, reference(T0 - 0.2, np.array([50.0, 50.0, 50.0]))),
    ]
    if goal_pose is not None:
        goal = PoseStamped()
        goal.pose.position.x, goal.pose.position.y = goal_pose
        timeline.append((T0 - 0.1, topics.GOAL_POSE, goal))
    for k in range(LEG1 + LEG2 + 1):
        t = T0 + k * DT
        timeline.append((t, topics.ODOM, odometry(k)))
        if k % 2 == 0:
            offset = np.array([0.0, 0.0, DZ if k // 2 < REF_OFF else 0.0])
            timeline.append((t, topics.REFERENCE, reference(t, position(k) + offset)))
        if k % 10 == 0:
            rotors = JointState(name=list(topics.ROTOR_NAMES), velocity=[600.0 + k] * 4)
            rotors.header.stamp = stamp(t)
            timeline.append((t, topics.ROTOR_SPEEDS, rotors))
    timeline.sort(key=lambda item: item[0])
    with BagWriter(path) as bag:
        for topic, type_name in TYPES.items():
            if topic not in skip and (topic != topics.GOAL_POSE or goal_pose is not None):
                bag.add_topic('/' + topic, type_name)
        for t, topic, msg in timeline:
            if topic not in skip:
                bag.write('/' + topic, serialize_message(msg), round(t * 1e9))
    return path


def expected_rmse() -> float:
    references = (LEG1 + LEG2) // 2 + 1
    return math.sqrt(REF_OFF * DZ**2 / references)


@pytest.fixture(scope='module')
def flight_bag(tmp_path_factory) -> Path:
    return write_flight(tmp_path_factory.mktemp('flight') / 'flight.mcap')


def test_metrics_match_the_known_answers(flight_bag):
    metrics, _, bag = analyze_bag(flight_bag)
    assert bag.complete
    assert metrics['flight_time_s'] == pytest.approx((LEG1 + LEG2) * DT, abs=1e-9)
    assert metrics['flown_path_length_m'] == pytest.approx(4.0 + 2.9, abs=1e-9)
    assert metrics['planned_path_length_m'] == pytest.approx(7.0)  # the last plan, not the first
    assert metrics['first_planned_path_length_m'] == pytest.approx(math.sqrt(2.0))
    assert metrics['plans'] == 2
    assert metrics['goal'] == [5.0, 4.0]
    assert metrics['final_goal_error_m'] == pytest.approx(0.1, abs=1e-9)
    assert metrics['reached_goal'] is True
    assert metrics['tracking_rmse_m'] == pytest.approx(expected_rmse(), rel=1e-9)
    assert metrics['max_tracking_error_m'] == pytest.approx(DZ)
    # 'left' at (3, 1.3) until MOVE_AT (the vehicle last sampled at x = 1.99 before it),
    # then at (3, 2.5): a time-blind analysis would give 0.2 (first world) or 1.0 (last).
    assert metrics['min_clearance_m'] == pytest.approx(math.hypot(3.0 - 1.99, 0.3) - 0.1)
    assert metrics['min_clearance_object'] == 'left'
    assert metrics['collided'] is False
    assert metrics['local_minima_events'] == 2
    counts = metrics['topics']
    assert counts['/' + topics.ODOM] == LEG1 + LEG2 + 1
    assert counts['/' + topics.REFERENCE] == (LEG1 + LEG2) // 2 + 2
    assert metrics['missing'] == {}


def test_goal_pose_overrides_the_plan_end(tmp_path):
    bag = write_flight(tmp_path / 'goal.mcap', goal_pose=(5.0, 4.5))
    metrics, _, _ = analyze_bag(bag)
    assert metrics['goal'] == [5.0, 4.5]
    assert metrics['final_goal_error_m'] == pytest.approx(0.6)
    assert metrics['reached_goal'] is False


def test_missing_topics_are_marked_not_guessed(tmp_path):
    bag = write_flight(
        tmp_path / 'partial.mcap',
        skip=(topics.PLAN, topics.REFERENCE, topics.WORLD_OBSTACLES, topics.PLANNER_EVENTS),
    )
    metrics, _, _ = analyze_bag(bag)
    assert metrics['flown_path_length_m'] == pytest.approx(6.9)
    for key in (
        'planned_path_length_m',
        'tracking_rmse_m',
        'min_clearance_m',
        'final_goal_error_m',
        'reached_goal',
        'local_minima_events',
    ):
        assert metrics[key] is None
        assert key in metrics['missing']
    assert 'plan' in metrics['missing']['planned_path_length_m']
    assert metrics['collided'] is False  # quad/status is there


def test_json_output_and_plots(flight_bag, tmp_path, capsys):
    plots = tmp_path / 'plots'
    assert analyze_main([str(flight_bag), '--json', '--plots', str(plots)]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in (
        'flight_time_s',
        'flown_path_length_m',
        'planned_path_length_m',
        'reached_goal',
        'final_goal_error_m',
        'tracking_rmse_m',
        'max_tracking_error_m',
        'min_clearance_m',
        'collided',
        'local_minima_events',
        'topics',
    ):
        assert key in out
    assert out['tracking_rmse_m'] == pytest.approx(expected_rmse())
    names = sorted(p.name for p in plots.iterdir())
    assert names == ['altitude.png', 'field.png', 'position_error.png', 'rotor_speeds.png']
    for png in plots.iterdir():
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 10_000


def test_text_summary(flight_bag, capsys):
    assert analyze_main([str(flight_bag)]) == 0
    out = capsys.readouterr().out
    assert 'tracking_rmse_m' in out and 'min_clearance_m' in out and '(to left)' in out


def test_truncated_bag_is_read_up_to_its_last_chunk(flight_bag, tmp_path, capsys):
    cut = tmp_path / 'cut.mcap'
    data = flight_bag.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    assert analyze_main([str(cut), '--json']) == 0
    captured = capsys.readouterr()
    assert 'warning' in captured.err
    out = json.loads(captured.out)
    assert out['bag']['complete'] is False
    assert 0 < out['topics']['/' + topics.ODOM] < LEG1 + LEG2 + 1


@pytest.mark.parametrize(
    ('content', 'message'),
    [
        (b'', 'not an MCAP file'),
        (b'hello, this is not a bag at all', 'not an MCAP file'),
        (b'\x89MCAP0\r\n\x01\x05', 'not a readable MCAP file'),
    ],
)
def test_bad_files_exit_2_with_a_message(tmp_path, capsys, content, message):
    path = tmp_path / 'bad.mcap'
    path.write_bytes(content)
    assert analyze_main([str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err and 'Traceback' not in err


def test_missing_file_and_foreign_bag_exit_2(tmp_path, capsys):
    assert analyze_main([str(tmp_path / 'nope.mcap')]) == 2
    assert 'cannot read' in capsys.readouterr().err
    other = tmp_path / 'other.mcap'
    with BagWriter(other) as bag:
        bag.add_topic('/chatter', 'std_msgs/msg/String')
        bag.write('/chatter', serialize_message(String(data='hi')), 1)
    assert analyze_main([str(other)]) == 2
    assert 'none of the flight topics' in capsys.readouterr().err


def test_scenario_supplies_field_and_obstacles(tmp_path, capsys):
    bag = write_flight(tmp_path / 'noworld.mcap', skip=(topics.WORLD_OBSTACLES,))
    scenario = tmp_path / 'field.yaml'
    scenario.write_text(
        'name: t\nfield: {size: [8.0, 5.0]}\nstart: [1.0, 1.0]\ngoal: [5.0, 4.0]\n'
        'obstacles:\n  - name: post\n    circle: {center: [3.0, 1.5], radius: 0.2}\n'
    )
    assert analyze_main([str(bag), '--json', '--scenario', str(scenario)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['min_clearance_m'] == pytest.approx(0.3)  # passes (3, 1) below the post
    assert out['min_clearance_object'] == 'post'
    # The scenario's goal, not the end of the last plan, when no goal_pose came.
    assert out['goal'] == [5.0, 4.0]
    scenario.write_text(
        'name: t\nfield: {size: [8.0, 5.0]}\nstart: [1.0, 1.0]\ngoal: [5.0, 3.5]\n'
    )
    assert analyze_main([str(bag), '--json', '--scenario', str(scenario)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['goal'] == [5.0, 3.5]
    assert out['final_goal_error_m'] == pytest.approx(0.4, abs=1e-9)
    scenario.write_text('name: t\nfield: {size: [-1.0, 5.0]}\nstart: [1, 1]\ngoal: [2, 2]\n')
    assert analyze_main([str(bag), '--scenario', str(scenario)]) == 2
    assert 'field.size' in capsys.readouterr().err


def test_topics_under_a_namespace_are_found(tmp_path):
    path = tmp_path / 'ns.mcap'
    with BagWriter(path) as bag:
        bag.add_topic('/uav1/' + topics.ODOM, TYPES[topics.ODOM])
        for k in range(11):
            bag.write('/uav1/' + topics.ODOM, serialize_message(odometry(k)), k)
    metrics, _, _ = analyze_bag(path)
    assert metrics['flown_path_length_m'] == pytest.approx(0.1)
    assert metrics['flight_time_s'] == pytest.approx(0.1)
