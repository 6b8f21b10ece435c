"""apf_analyze on synthetic flight bags whose answers are known by construction, and on
bad input (not MCAP, empty, truncated, topics missing); bags that miss the start of the
flight, hover on after the verdict, carry a mission status, or hold several vehicles."""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped, Transform
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from apf_analysis import plot_worker
from apf_analysis.analyze import (
    END_COLLISION,
    END_HOVER,
    END_RECORDING,
    END_VERDICT,
    AnalysisError,
    analyze_bag,
    format_summary,
    missed_start,
    obstacle_tracks,
    odometry_period,
    odometry_sources,
)
from apf_analysis.analyze_cli import main as analyze_main
from apf_analysis.plot_worker import PlotWorkers
from apf_analysis.plots import FIGURES, write_plots
from apf_bag.bag_reader import read_bag
from apf_bag.bag_writer import BagWriter
from apf_common import topics
from apf_common.contracts.mission_status import MissionStatus, status_fields

DT = 0.01  # s
LEG1 = 400  # samples (4 s at 1 m/s): (1, 1) -> (5, 1)
LEG2 = 290  # samples (2.9 s at 1 m/s): (5, 1) -> (5, 3.9)
N = LEG1 + LEG2  # the last sample of the motion; the vehicle stops there
DZ = 0.3  # m: reference error on the first REF_OFF references
REF_OFF = 100
MOVE_AT = 1.0  # s: the obstacle 'left' jumps away at this time
JITTER = 1e-4  # m: the hover after the motion wobbles by this much in x
HOVER_SPEED = 0.02  # m/s: its speed (slow: a hover)
GOAL = (5.0, 4.0, 1.0)  # the mission status's goal: 0.1 m beyond where the vehicle stops


def stamp(t: float) -> Time:
    ns = round(t * 1e9)
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


def position(k: int) -> np.ndarray:
    if k <= LEG1:
        return np.array([1.0 + k * DT, 1.0, 1.0])
    if k <= N:
        return np.array([5.0, 1.0 + (k - LEG1) * DT, 1.0])
    return np.array([5.0 + JITTER * (-1) ** k, 3.9, 1.0])  # hovering on


def speed(k: int) -> float:
    """At rest at the start and where it stops, 1 m/s in between, slow while hovering."""
    if k == 0 or k == N:
        return 0.0
    return 1.0 if k < N else HOVER_SPEED


def path_length(k_last: int, k_first: int = 0) -> float:
    points = np.array([position(k) for k in range(k_first, k_last + 1)])
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def odometry(k: int, t0: float = 0.0, moving: bool = False) -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp(t0 + k * DT)
    msg.header.frame_id = 'odom'
    msg.child_frame_id = 'base_link'
    p = position(k)
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = map(float, p)
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.x = 1.0 if moving else speed(k)  # body frame: only the norm counts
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


def mission_status_msg(phase: str, t: float, goal=GOAL, verdict: float | None = None):
    status = MissionStatus(
        phase=phase,
        reason='test',
        goal=goal,
        sim_time_s=t,
        flight_start_s=0.0,
        verdict_time_s=verdict,
    )
    fields = status_fields(status)
    return DiagnosticStatus(
        level=fields['level'],
        name=fields['name'],
        message=fields['message'],
        hardware_id=fields['hardware_id'],
        values=[KeyValue(key=k, value=v) for k, v in fields['values']],
    )


TYPES = {
    topics.ODOM: 'nav_msgs/msg/Odometry',
    topics.PLAN: 'nav_msgs/msg/Path',
    topics.REFERENCE: 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    topics.SIM_STATUS: 'std_msgs/msg/String',
    topics.PLANNER_EVENTS: 'std_msgs/msg/String',
    topics.WORLD_OBSTACLES: 'visualization_msgs/msg/MarkerArray',
    topics.ROTOR_SPEEDS: 'sensor_msgs/msg/JointState',
    topics.GOAL_POSE: 'geometry_msgs/msg/PoseStamped',
    topics.MISSION_STATUS: 'diagnostic_msgs/msg/DiagnosticStatus',
    topics.EVASION: 'std_msgs/msg/String',
    topics.ODOM_TRUTH: 'nav_msgs/msg/Odometry',
}
SENSOR_NOISE = 0.05  # m: a sensed flight's quad/odom, one sigma per axis
SENSOR_DELAY = 2  # samples


def write_flight(
    path: Path,
    *,
    skip=(),
    goal_pose=None,
    goal_frame: str = 'map',
    first_k: int = 0,
    t0: float = 0.0,
    hover_s: float = 0.0,
    verdict: tuple[str, float] | None = None,
    collision_at: float | None = None,
    moving: bool = False,
    sim_statuses: tuple[tuple[float, dict], ...] = (),
    evasions: tuple[dict, ...] = (),
    sensed: bool = False,
) -> Path:
    """The synthetic flight: messages in time order, log time = sim time.

    ``first_k``: the first odometry sample recorded (a recorder started late); ``t0``: the
    stamp of sample 0; ``hover_s``: seconds of hovering on after the motion;
    ``verdict``: a terminal mission status (phase, verdict time); ``collision_at``: a
    ``quad/status`` collision at that time; ``moving``: every sample says 1 m/s;
    ``sim_statuses``: more ``quad/status`` messages (time, content); ``evasions``:
    ``quad/evasion`` messages (the topic is in the bag only with them); ``sensed``: the
    flight on a sensor's odometry, the true track on ``quad/odom_truth`` and on
    ``quad/odom`` every other sample, ``SENSOR_DELAY`` samples late, with noise.
    """
    last = N + round(hover_s / DT)
    t_last = t0 + last * DT
    pre = max(0.0, t0 + first_k * DT - 0.1)  # the latched messages, before the odometry
    timeline: list[tuple[float, str, object]] = [
        (pre, topics.PLAN, plan([(1.0, 1.0), (2.0, 2.0)])),  # replaced below
        (pre, topics.PLAN, plan([(1.0, 1.0), (3.0, 1.0), (5.0, 1.0), (5.0, 4.0)])),
        (pre, topics.SIM_STATUS, String(data=json.dumps({'collided': False, 'time': 0.0}))),
        (pre, topics.MISSION_STATUS, mission_status_msg('waiting', pre)),
        (t0, topics.MISSION_STATUS, mission_status_msg('flying', t0)),
        (t0, topics.WORLD_OBSTACLES, world(t0, (3.0, 1.3))),
        (t0 + MOVE_AT, topics.WORLD_OBSTACLES, world(t0 + MOVE_AT, (3.0, 2.5))),
        (
            t0 + 1.5,
            topics.PLANNER_EVENTS,
            String(
                data=json.dumps({'plan_id': 1, 'predicted': [2.9, 5.0], 'position': [2.8, 4.9]})
            ),
        ),
        (
            t0 + 2.5,
            topics.PLANNER_EVENTS,
            String(
                data=json.dumps({'plan_id': 1, 'predicted': [4.0, 2.0], 'position': [4.1, 2.0]})
            ),
        ),
        # After the last odometry: must not count.
        (t_last + 0.2, topics.REFERENCE, reference(t_last + 0.2, np.array([50.0, 50.0, 50.0]))),
    ]
    if goal_pose is not None:
        goal = PoseStamped()
        goal.header.frame_id = goal_frame
        goal.pose.position.x, goal.pose.position.y = goal_pose
        timeline.append((pre, topics.GOAL_POSE, goal))
    if verdict is not None:
        phase, at = verdict
        timeline.append((at, topics.MISSION_STATUS, mission_status_msg(phase, at, verdict=at)))
    if collision_at is not None:
        hit = {'collided': True, 'object': 'block', 'kind': 'obstacle', 'time': collision_at}
        timeline.append((collision_at, topics.SIM_STATUS, String(data=json.dumps(hit))))
    for at, status in sim_statuses:
        timeline.append((at, topics.SIM_STATUS, String(data=json.dumps(status))))
    for action in evasions:
        timeline.append((action['stamp'], topics.EVASION, String(data=json.dumps(action))))
    noise = np.random.default_rng(26)
    for k in range(first_k, last + 1):
        t = t0 + k * DT
        if not sensed:
            timeline.append((t, topics.ODOM, odometry(k, t0, moving)))
        else:
            timeline.append((t, topics.ODOM_TRUTH, odometry(k, t0, moving)))
            if k % 2 == 0 and k - SENSOR_DELAY >= first_k:
                msg = odometry(k - SENSOR_DELAY, t0, moving)
                p = msg.pose.pose.position
                dx, dy, dz = noise.normal(0.0, SENSOR_NOISE, 3)
                p.x, p.y, p.z = p.x + dx, p.y + dy, p.z + dz
                timeline.append((t, topics.ODOM, msg))
        if k % 2 == 0:
            # References: off by DZ at first; off by 0.5 m from 1.5 s into the hover on (after
            # the hover rule's verdict at 1 s).
            late = k > N + round(1.5 / DT)
            offset = np.array([0.0, 0.0, DZ if k // 2 < REF_OFF else 0.5 if late else 0.0])
            timeline.append((t, topics.REFERENCE, reference(t, position(k) + offset)))
        if k % 10 == 0:
            rotors = JointState(name=list(topics.ROTOR_NAMES), velocity=[600.0 + k] * 4)
            rotors.header.stamp = stamp(t)
            timeline.append((t, topics.ROTOR_SPEEDS, rotors))
    timeline.sort(key=lambda item: item[0])  # stable: the latched messages stay first
    with BagWriter(path) as bag:
        for topic, type_name in TYPES.items():
            optional = {
                topics.GOAL_POSE: goal_pose is not None,
                topics.EVASION: bool(evasions),
                topics.ODOM_TRUTH: sensed,
            }
            if topic not in skip and optional.get(topic, True):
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


def test_a_sensed_flight_is_measured_against_the_truth(flight_bag, tmp_path):
    exact, _, _ = analyze_bag(flight_bag)
    assert exact['state_source'] == topics.ODOM
    sensed, flight, _ = analyze_bag(write_flight(tmp_path / 'sensed.mcap', sensed=True))
    assert sensed['state_source'] == flight.odometry_topic == topics.ODOM_TRUTH
    # The truth is the exact flight's odometry: the same metrics, to the bit.
    for key in ('tracking_rmse_m', 'max_tracking_error_m', 'min_clearance_m',
                'flown_path_length_m', 'final_goal_error_m', 'flight_time_s'):  # fmt: skip
        assert sensed[key] == exact[key], key
    assert sensed['reached_goal'] is True and sensed['collided'] is False
    text = format_summary(sensed)
    assert 'measured against         the true state (quad/odom_truth' in text
    assert 'measured against' not in format_summary(exact)
    # Without the truth (a bag that did not record it) the same flight is measured on the
    # noisy, late odometry, as bags were before: worse, and said to be.
    noisy, _, _ = analyze_bag(
        write_flight(tmp_path / 'noisy.mcap', sensed=True, skip=(topics.ODOM_TRUTH,))
    )
    assert noisy['state_source'] == topics.ODOM
    assert noisy['tracking_rmse_m'] > exact['tracking_rmse_m'] + 0.02
    assert noisy['flown_path_length_m'] > exact['flown_path_length_m'] + 1.0


def test_metrics_match_the_known_answers(flight_bag):
    metrics, _, bag = analyze_bag(flight_bag)
    assert bag.complete
    assert metrics['flight_time_s'] == pytest.approx((LEG1 + LEG2) * DT, abs=1e-9)
    assert metrics['flown_path_length_m'] == pytest.approx(4.0 + 2.9, abs=1e-9)
    assert metrics['planned_path_length_m'] == pytest.approx(7.0)  # the last plan, not the first
    assert metrics['first_planned_path_length_m'] == pytest.approx(math.sqrt(2.0))
    assert metrics['plans'] == 2
    # No scenario, no goal_pose: the mission status's goal (the plan also ends there, but
    # a plan's end is never taken for the goal).
    assert metrics['goal'] == [5.0, 4.0] and metrics['goal_source'] == 'mission status'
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
    # From t = 0 at rest; no verdict and no 1 s hover: the flight ends with the recording.
    assert metrics['complete_start'] is True and metrics['flight_start_s'] == 0.0
    assert metrics['odometry_period_s'] == pytest.approx(DT)
    assert metrics['flight_end'] == END_RECORDING
    assert metrics['flight_end_s'] == pytest.approx(N * DT)
    assert metrics['namespace'] == '/' and metrics['mission_status'] is None
    assert metrics['odometry_gaps'] == [] and 'warnings' not in metrics
    assert metrics['rotor_commands'] is None  # its quad/status has no counts


def test_goal_pose_overrides_the_mission_status_goal(tmp_path):
    bag = write_flight(tmp_path / 'goal.mcap', goal_pose=(5.0, 4.5))
    metrics, _, _ = analyze_bag(bag)
    assert metrics['goal'] == [5.0, 4.5] and metrics['goal_source'] == 'goal_pose'
    assert metrics['final_goal_error_m'] == pytest.approx(0.6)
    assert metrics['reached_goal'] is False


@pytest.mark.parametrize('frame', ['base_link', '', 'MAP', 'uav2/map'])
def test_a_goal_pose_the_planner_refuses_is_not_the_goal(tmp_path, frame):
    """The planner and the monitors refuse a goal in another frame than map (the recorder
    has it: docs/bags.md); the analysis judges the goal they kept."""
    bag = write_flight(tmp_path / 'refused.mcap', goal_pose=(5.0, 4.5), goal_frame=frame)
    metrics, _, _ = analyze_bag(bag)
    assert metrics['goal_source'] == 'mission status' and metrics['goal'] == [5.0, 4.0]


def test_missing_topics_are_marked_not_guessed(tmp_path):
    bag = write_flight(
        tmp_path / 'partial.mcap',
        skip=(
            topics.PLAN,
            topics.REFERENCE,
            topics.WORLD_OBSTACLES,
            topics.PLANNER_EVENTS,
            topics.MISSION_STATUS,
        ),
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
    assert metrics['goal'] is None and 'no goal' in metrics['missing']['reached_goal']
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
    assert out['goal'] == [5.0, 4.0] and out['goal_source'] == 'scenario'
    scenario.write_text(
        'name: t\nfield: {size: [8.0, 5.0]}\nstart: [1.0, 1.0]\ngoal: [5.0, 3.5]\n'
    )
    assert analyze_main([str(bag), '--json', '--scenario', str(scenario)]) == 0
    out = json.loads(capsys.readouterr().out)
    # Above the mission status's goal (5, 4) too.
    assert out['goal'] == [5.0, 3.5] and out['goal_source'] == 'scenario'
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


# -- the start of the flight ---------------------------------------------------------------


def test_a_bag_that_starts_mid_flight_is_flagged(tmp_path, capsys):
    bag = write_flight(tmp_path / 'late.mcap', first_k=300)  # recorder started at t = 3 s
    metrics, _, _ = analyze_bag(bag)
    assert metrics['complete_start'] is False
    reason = metrics['missing']['start']
    assert 'the first odometry is at t = 3.00 s, not within one period (0.01 s) of t = 0' in reason
    assert 'moves at 1.00 m/s' in reason and 'misses the start of the flight' in reason
    # The metrics are kept, of what was recorded: flagged, not hidden.
    assert metrics['flight_start_s'] == pytest.approx(3.0)
    assert metrics['flight_time_s'] == pytest.approx((N - 300) * DT)
    assert metrics['flown_path_length_m'] == pytest.approx(path_length(N, 300))
    assert analyze_main([str(bag)]) == 0
    out = capsys.readouterr().out
    assert 'start                    INCOMPLETE: the first odometry is at t = 3.00 s' in out
    assert analyze_main([str(bag), '--json']) == 0
    assert json.loads(capsys.readouterr().out)['missing']['start'] == reason


def test_a_recording_of_the_hover_only_is_flagged_not_a_complete_flight(tmp_path):
    """The case of a recorder started by hand long after the flight: 2 s of hovering at
    the goal from t = 30.7 s. reached_goal is what the bag shows (the vehicle is at the
    goal), but the bag says it misses the start, with the first stamp and the period."""
    bag = write_flight(tmp_path / 'hover.mcap', first_k=N + 1, t0=30.7 - (N + 1) * DT, hover_s=2.0)
    metrics, _, _ = analyze_bag(bag)
    assert metrics['complete_start'] is False
    assert metrics['missing']['start'] == (
        'the first odometry is at t = 30.70 s, not within one period (0.01 s) of t = 0: '
        'the bag misses the start of the flight'
    )
    assert metrics['reached_goal'] is True
    assert metrics['flight_end'] == END_HOVER
    assert metrics['flight_end_s'] == pytest.approx(31.7, abs=DT + 1e-9)
    text = format_summary(metrics)
    assert 'INCOMPLETE' in text and 'misses the start' in text


def test_a_start_from_rest_at_t_0_is_complete_and_a_moving_one_is_not(tmp_path):
    t = np.arange(0.0, 1.0, 0.02)
    assert odometry_period(np.concatenate([[0.0, 0.0, 0.0], t])) == pytest.approx(0.02)
    assert missed_start(t, np.zeros(len(t))) is None
    assert missed_start(t + 0.02, np.zeros(len(t))) is None  # within one period
    assert 'not within one period' in missed_start(t + 0.05, np.zeros(len(t)))
    assert missed_start(t, np.full(len(t), 0.04)) is None  # at rest: at most 0.05 m/s
    assert 'moves at 0.06 m/s' in missed_start(t, np.full(len(t), 0.06))
    moving = write_flight(tmp_path / 'moving.mcap', moving=True)
    metrics, _, _ = analyze_bag(moving)
    assert metrics['complete_start'] is False
    assert 'moves at 1.00 m/s at the first odometry' in metrics['missing']['start']
    assert 'not within one period' not in metrics['missing']['start']


# -- the end of the flight -----------------------------------------------------------------


def test_hovering_on_after_the_hover_verdict_does_not_count(tmp_path, flight_bag):
    """5 s of hovering on (as a `ros2 run` graph does until Ctrl-C), wobbling, with the
    references 0.5 m off: the flight ends 1 s into the hover (the hover rule), and nothing
    after it changes a metric."""
    bag = write_flight(tmp_path / 'hover.mcap', hover_s=5.0)
    metrics, _, _ = analyze_bag(bag)
    base, _, _ = analyze_bag(flight_bag)
    assert metrics['flight_end'] == END_HOVER
    # The hold starts where the vehicle stops (sample N, 0.1 m from the goal, at rest).
    assert metrics['flight_end_s'] == pytest.approx(N * DT + 1.0, abs=DT + 1e-9)
    assert metrics['flight_time_s'] == pytest.approx(metrics['flight_end_s'])
    assert metrics['recorded_after_flight_s'] == pytest.approx(4.0, abs=DT + 1e-9)
    k_end = round(metrics['flight_end_s'] / DT)
    assert metrics['flown_path_length_m'] == pytest.approx(path_length(k_end), abs=1e-9)
    assert metrics['flown_path_length_m'] < path_length(N + 500) - 0.07  # 4 s of wobble out
    assert metrics['max_tracking_error_m'] == pytest.approx(base['max_tracking_error_m'])
    assert metrics['final_goal_error_m'] == pytest.approx(0.1, abs=2 * JITTER)
    assert metrics['reached_goal'] is True
    assert 'hover at the goal' in format_summary(metrics)


def test_a_mission_status_verdict_bounds_the_flight(tmp_path):
    """A terminal mission status's verdict time is the end, before the analysis's own hover
    rule would end it (1 s into the hover) and long before the recording ends."""
    at = N * DT + 0.5
    bag = write_flight(tmp_path / 'verdict.mcap', hover_s=5.0, verdict=('reached', at))
    metrics, flight, _ = analyze_bag(bag)
    assert flight.verdict is not None and flight.verdict.phase == 'reached'
    assert metrics['flight_end'] == END_VERDICT
    assert metrics['flight_end_s'] == pytest.approx(at)
    assert metrics['flight_time_s'] == pytest.approx(at)
    assert metrics['flown_path_length_m'] == pytest.approx(path_length(round(at / DT)), abs=1e-9)
    assert metrics['mission_status'] == {
        'phase': 'reached',
        'reason': 'test',
        'verdict_time_s': at,
    }
    assert metrics['reached_goal'] is True
    # A verdict in the middle of the motion: the flight is measured to it, whatever came after.
    early = write_flight(tmp_path / 'early.mcap', hover_s=5.0, verdict=('timed_out', 2.0))
    metrics, _, _ = analyze_bag(early)
    assert metrics['flight_time_s'] == pytest.approx(2.0)
    assert metrics['flown_path_length_m'] == pytest.approx(2.0, abs=1e-9)
    assert metrics['final_goal_error_m'] == pytest.approx(math.hypot(2.0, 3.0))
    assert metrics['reached_goal'] is False


def test_a_collision_ends_the_flight_and_one_after_the_verdict_does_not_count(tmp_path):
    bag = write_flight(tmp_path / 'hit.mcap', hover_s=2.0, collision_at=3.0)
    metrics, _, _ = analyze_bag(bag)
    assert metrics['flight_end'] == END_COLLISION and metrics['flight_end_s'] == pytest.approx(3.0)
    assert metrics['collided'] is True and metrics['reached_goal'] is False
    assert metrics['flown_path_length_m'] == pytest.approx(3.0, abs=1e-9)
    late = write_flight(
        tmp_path / 'late_hit.mcap',
        hover_s=5.0,
        verdict=('reached', N * DT + 1.0),
        collision_at=9.0,
    )
    metrics, _, _ = analyze_bag(late)
    assert metrics['flight_end'] == END_VERDICT
    assert metrics['collided'] is False and metrics['reached_goal'] is True


# -- the goal ------------------------------------------------------------------------------


def test_goal_precedence_goal_pose_then_scenario_then_mission_status(tmp_path, capsys):
    scenario = tmp_path / 'field.yaml'
    scenario.write_text(
        'name: t\nfield: {size: [8.0, 5.0]}\nstart: [1.0, 1.0]\ngoal: [5.0, 3.7]\n'
    )
    both = write_flight(tmp_path / 'both.mcap', goal_pose=(5.0, 4.5))
    assert analyze_main([str(both), '--json', '--scenario', str(scenario)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out['goal'], out['goal_source']) == ([5.0, 4.5], 'goal_pose')
    plain = write_flight(tmp_path / 'plain.mcap')
    assert analyze_main([str(plain), '--json', '--scenario', str(scenario)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out['goal'], out['goal_source']) == ([5.0, 3.7], 'scenario')
    assert analyze_main([str(plain), '--json']) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out['goal'], out['goal_source']) == ([5.0, 4.0], 'mission status')
    # Neither: no goal, even though the last plan ends at (5, 4).
    bare = write_flight(tmp_path / 'bare.mcap', skip=(topics.MISSION_STATUS,))
    assert analyze_main([str(bare), '--json']) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['goal'] is None and out['goal_source'] is None
    assert out['reached_goal'] is None and out['final_goal_error_m'] is None
    assert 'no goal' in out['missing']['reached_goal'] and 'no goal' in out['missing']['goal']
    assert out['flight_end'] == END_RECORDING  # no goal, no hover rule


# -- namespaces ----------------------------------------------------------------------------


def write_vehicles(path: Path, vehicles: dict[str, int], extra: tuple[str, ...] = ()) -> Path:
    """One bag with several vehicles: namespace -> how many odometry samples (each flies
    along leg 1 from t = 0); ``extra`` topics get one empty path each."""
    with BagWriter(path) as bag:
        bag.add_topic(topics.CLOCK, 'rosgraph_msgs/msg/Clock')
        for topic in extra:
            bag.add_topic(topic, TYPES[topics.PLAN])
            bag.write(topic, serialize_message(plan([(1.0, 1.0), (2.0, 1.0)])), 0)
        for namespace, samples in vehicles.items():
            prefix = namespace.rstrip('/')
            bag.add_topic(f'{prefix}/{topics.ODOM}', TYPES[topics.ODOM])
            bag.add_topic(f'{prefix}/{topics.MISSION_STATUS}', TYPES[topics.MISSION_STATUS])
            status = mission_status_msg('flying', 0.0, goal=(float(samples), 7.0, 1.0))
            bag.write(f'{prefix}/{topics.MISSION_STATUS}', serialize_message(status), 0)
            for k in range(samples):
                bag.write(f'{prefix}/{topics.ODOM}', serialize_message(odometry(k)), k)
    return path


def test_a_bag_of_one_namespaced_vehicle_is_analysed_as_that_vehicle(tmp_path, capsys):
    bag = write_vehicles(tmp_path / 'one.mcap', {'/uav1': 21})
    metrics, flight, _ = analyze_bag(bag)
    assert flight.namespace == metrics['namespace'] == '/uav1'
    assert metrics['flown_path_length_m'] == pytest.approx(0.2)
    assert metrics['goal'] == [21.0, 7.0]  # its own mission status
    assert analyze_main([str(bag), '--namespace', 'uav1', '--json']) == 0
    assert json.loads(capsys.readouterr().out)['namespace'] == '/uav1'
    assert analyze_main([str(bag)]) == 0
    assert 'vehicle                  /uav1' in capsys.readouterr().out


def test_several_vehicles_are_a_fleet_unless_a_namespace_picks_one(tmp_path, capsys):
    bag = write_vehicles(tmp_path / 'two.mcap', {'/uav1': 21, '/uav2': 41})
    with pytest.raises(AnalysisError, match=r'2 vehicles \(/uav1, /uav2\).*--namespace'):
        analyze_bag(bag)  # the one-vehicle analysis
    assert analyze_main([str(bag), '--json']) == 0  # the fleet's (test_fleet_analysis)
    fleet = json.loads(capsys.readouterr().out)
    assert sorted(fleet['vehicles']) == ['uav1', 'uav2'] and 'namespace' in fleet
    assert fleet['vehicles']['uav2']['flown_path_length_m'] == pytest.approx(40 * DT)
    for namespace, samples in (('/uav2', 41), ('uav1/', 21)):
        assert analyze_main([str(bag), '--json', '--namespace', namespace]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out['flown_path_length_m'] == pytest.approx((samples - 1) * DT)
        assert out['goal'] == [float(samples), 7.0]
        assert out['namespace'] == '/' + namespace.strip('/')
    assert analyze_main([str(bag), '--namespace', '/uav3']) == 2
    err = capsys.readouterr().err
    assert 'no flight topic under the namespace /uav3' in err and '/uav1, /uav2' in err


def test_a_root_vehicle_and_a_namespaced_one_are_two_vehicles(tmp_path, capsys):
    bag = write_vehicles(tmp_path / 'mixed.mcap', {'/': 11, '/uav1': 21})
    assert analyze_main([str(bag)]) == 2
    assert '(/, /uav1)' in capsys.readouterr().err
    assert analyze_main([str(bag), '--json', '--namespace', '/']) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['namespace'] == '/' and out['flown_path_length_m'] == pytest.approx(0.1)


def test_a_remapped_planner_topic_is_not_a_vehicle(tmp_path):
    """Earlier apf_mission bags hold the planner's output as planner/plan beside plan: one
    vehicle."""
    bag = write_vehicles(tmp_path / 'mission.mcap', {'/': 11}, extra=('/plan', '/planner/plan'))
    metrics, _, _ = analyze_bag(bag)
    assert metrics['namespace'] == '/' and metrics['plans'] == 1


def test_a_verdict_after_the_recording_and_a_collided_verdict_without_sim_status(tmp_path):
    cut_short = write_flight(tmp_path / 'short.mcap', verdict=('reached', N * DT + 3.0))
    metrics, _, _ = analyze_bag(cut_short)
    assert metrics['flight_end'] == END_RECORDING
    assert metrics['flight_time_s'] == pytest.approx(N * DT)
    assert any('after the last odometry' in w for w in metrics['warnings'])
    hit = write_flight(
        tmp_path / 'hit.mcap', hover_s=1.0, verdict=('collided', 3.0), skip=(topics.SIM_STATUS,)
    )
    metrics, _, _ = analyze_bag(hit)
    assert metrics['flight_end'] == END_VERDICT and metrics['flight_time_s'] == pytest.approx(3.0)
    assert metrics['collided'] is True and 'mission/status' in metrics['collided_from']
    assert metrics['reached_goal'] is False


def test_odometry_lost_inside_the_flight_is_a_warning(tmp_path):
    full = write_flight(tmp_path / 'full.mcap')
    holed = tmp_path / 'holed.mcap'
    source = read_bag(full)
    with BagWriter(holed) as writer:
        for topic, channel in source.channels.items():
            writer.add_topic(topic, channel.type_name, definition=channel.definition)
        for m in source.messages:  # the odometry from 2 s to 3 s (log time = stamp) lost
            if not (m.topic == '/' + topics.ODOM and 2.0e9 < m.log_time < 3.0e9):
                writer.write(m.topic, m.data, m.log_time, m.publish_time)
    metrics, _, _ = analyze_bag(holed)
    assert metrics['odometry_gaps'] == [[pytest.approx(2.0), pytest.approx(3.0)]]
    assert any('the longest 1.00 s after t = 2.00 s' in w for w in metrics['warnings'])
    assert metrics['complete_start'] is True
    assert metrics['flown_path_length_m'] == pytest.approx(6.9)  # straight across the hole


def test_rotor_commands_this_controller_never_sends_are_counted_and_warned(tmp_path, capsys):
    counts = {'saturated_commands': 3, 'rejected_commands': 0, 'future_commands': 1}
    clean = {'collided': False, 'time': 0.0, **dict.fromkeys(counts, 0)}
    bag = write_flight(
        tmp_path / 'hostile.mcap',
        sim_statuses=((0.5, clean), (2.0, {**clean, 'time': 2.0, **counts})),
    )
    metrics, _, _ = analyze_bag(bag)
    assert metrics['rotor_commands'] == counts
    assert metrics['reached_goal'] is not None  # the verdict is not changed by them
    (warning,) = [w for w in metrics['warnings'] if 'rotor commands' in w]
    assert '3 beyond the rotor limits (clipped and applied)' in warning
    assert '1 stamped ahead of the lockstep period (ignored)' in warning
    assert 'invalid' not in warning  # no rejected ones
    assert f'warning: {warning}' in format_summary(metrics)
    quiet = write_flight(tmp_path / 'quiet.mcap', sim_statuses=((0.5, clean),))
    metrics, _, _ = analyze_bag(quiet)
    assert metrics['rotor_commands'] == dict.fromkeys(counts, 0) and 'warnings' not in metrics


def odometry_chunk(path: Path) -> tuple[int, int]:
    """(offset, length) of a chunk in the middle of the flight bag."""
    data, pos, chunks = path.read_bytes(), 8, []
    while pos < len(data) - 8:
        (length,) = struct.unpack_from('<Q', data, pos + 1)
        if data[pos] == 0x06:
            chunks.append((pos, length))
        pos += 9 + length
    return chunks[len(chunks) // 2]


def test_a_damaged_bag_is_measured_over_what_verified(flight_bag, tmp_path, capsys):
    data = bytearray(flight_bag.read_bytes())
    offset, length = odometry_chunk(flight_bag)
    data[offset + 9 + length - 4] ^= 0x08
    damaged = tmp_path / 'damaged.mcap'
    damaged.write_bytes(bytes(data))
    assert analyze_main([str(damaged), '--json']) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    bag = out['bag']
    assert bag['complete'] is False and bag['truncated'] is False
    assert len(bag['damage']) == 1 and f'at offset {offset}' in bag['damage'][0]
    lost = bag['lost']['/' + topics.ODOM]
    assert bag['messages_lost'] >= lost > 0
    assert out['topics']['/' + topics.ODOM] == N + 1 - lost
    assert 'warning' in captured.err and f'at offset {offset}' in captured.err
    # The lost stretch of odometry is a gap of the flight, not interpolated silently.
    assert out['odometry_gaps'] and any('gap' in w for w in out['warnings'])
    assert analyze_main([str(damaged)]) == 0
    assert 'INCOMPLETE (chunk' in capsys.readouterr().out


def test_a_figure_that_cannot_be_drawn_is_skipped(flight_bag, tmp_path, capsys, monkeypatch):
    from apf_analysis import plots

    def broken(flight, path):
        raise ValueError('Axis limits cannot be NaN or Inf')

    monkeypatch.setattr(plots, 'plot_field', broken)
    out_dir = tmp_path / 'plots'
    assert analyze_main([str(flight_bag), '--plots', str(out_dir)]) == 0
    err = capsys.readouterr().err
    assert 'plot skipped: field.png: cannot be drawn' in err and 'Traceback' not in err
    assert sorted(p.name for p in out_dir.iterdir()) == [
        'altitude.png',
        'position_error.png',
        'rotor_speeds.png',
    ]


def test_nothing_to_plot_is_one_line_and_exit_3(tmp_path, capsys):
    path = tmp_path / 'status_only.mcap'
    with BagWriter(path) as bag:
        bag.add_topic('/' + topics.SIM_STATUS, 'std_msgs/msg/String')
        bag.write('/' + topics.SIM_STATUS, serialize_message(String(data='{}')), 1)
    assert analyze_main([str(path), '--plots', str(tmp_path / 'p')]) == 3
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1] == f'apf_analyze: {path}: nothing to plot'
    assert 'Traceback' not in err


# -- moving obstacles and evasive actions --------------------------------------------------


def test_the_closest_approach_to_each_moving_obstacle_is_where_it_was_then(flight_bag):
    """'left' moves (it jumps at MOVE_AT), 'block' does not: only 'left' is reported, at
    the sample where the vehicle came nearest to it as it was at that moment."""
    metrics, flight, _ = analyze_bag(flight_bag)
    assert [m['obstacle'] for m in metrics['moving_obstacles']] == ['left']
    left = metrics['moving_obstacles'][0]
    # Before the jump the vehicle was last sampled at x = 1.99, 0.3 m below the centre.
    assert left['closest_approach_m'] == pytest.approx(math.hypot(3.0 - 1.99, 0.3) - 0.1)
    assert left['time_s'] == pytest.approx(0.99)
    assert left['position'] == pytest.approx([1.99, 1.0])
    assert left['obstacle_position'] == pytest.approx([3.0, 1.3])
    assert left['track_length_m'] == pytest.approx(1.2)
    tracks = obstacle_tracks(flight)
    assert set(tracks) == {'left'}
    times, xy = tracks['left']
    assert times.tolist() == pytest.approx([0.0, MOVE_AT])
    np.testing.assert_allclose(xy, [[3.0, 1.3], [3.0, 2.5]])
    assert metrics['evasive_actions'] == [] and metrics['evasion_recorded'] is False
    text = format_summary(metrics)
    assert 'closest approach' in text and 'to left (moving) at t = 0.99 s' in text
    assert 'evasive actions' not in text  # no quad/evasion: nothing said about them


def test_evasive_actions_within_the_flight_are_reported_in_time_order(tmp_path):
    actions = (
        {
            'stamp': 2.5,
            'kind': 'evasion_end',
            'obstacles': ['left'],
            'min_clearance_m': 0.38,
            'duration_s': 1.25,
        },
        {'stamp': 1.25, 'kind': 'evasion_start', 'obstacle': 'left', 'clearance_m': 0.42},
        # After the verdict at 6 s: not the flight's.
        {'stamp': 6.5, 'kind': 'evasion_start', 'obstacle': 'block', 'clearance_m': 0.3},
    )
    path = write_flight(tmp_path / 'evasion.mcap', evasions=actions, verdict=('reached', 6.0))
    metrics, flight, _ = analyze_bag(path)
    assert metrics['evasion_recorded'] is True
    assert [(a['stamp'], a['kind']) for a in metrics['evasive_actions']] == [
        (1.25, 'evasion_start'),
        (2.5, 'evasion_end'),
    ]
    assert len(flight.evasions) == 3
    text = format_summary(metrics)
    assert 'evasive actions          1' in text
    assert 't = 1.25 s: start evading left at 0.42 m' in text
    assert 't = 2.50 s: end evading left after 1.25 s, closest 0.38 m' in text
    assert 'block' not in text.split('evasive actions')[1].split('topics:')[0]


def test_the_field_plot_draws_the_moving_obstacles_tracks(flight_bag, tmp_path, monkeypatch):
    from apf_analysis import plots

    drawn = []
    original = plots.plot_field

    def spy(flight, path):
        result = original(flight, path)
        drawn.append(flight)
        return result

    lines: list = []
    real_subplots = plots.plt.subplots

    def subplots(*args, **kwargs):
        fig, ax = real_subplots(*args, **kwargs)
        lines.append(ax)
        return fig, ax

    monkeypatch.setattr(plots.plt, 'subplots', subplots)
    monkeypatch.setattr(plots, 'plot_field', spy)
    assert analyze_main([str(flight_bag), '--plots', str(tmp_path / 'p')]) == 0
    field_ax = lines[0]
    labels = [line.get_label() for line in field_ax.get_lines()]
    assert 'moving obstacle tracks' in labels
    track = next(
        line for line in field_ax.get_lines() if line.get_label() == 'moving obstacle tracks'
    )
    np.testing.assert_allclose(track.get_xydata(), [[3.0, 1.3], [3.0, 2.5]])
    assert drawn and (tmp_path / 'p' / 'field.png').stat().st_size > 1000


# -- plots drawn by worker processes started ahead (apf_analysis.plot_worker): the same
# figures as in-process, a failed worker's share drawn by the caller, unused ones ended.


@pytest.fixture(scope='module')
def flight(flight_bag):
    return analyze_bag(flight_bag)[1]


def test_the_groups_cover_every_figure_once():
    for groups in (plot_worker.ALL_FIGURES, plot_worker.SPLIT, plot_worker.default_groups()):
        names = [name for group in groups for name in group]
        assert sorted(names) == sorted(FIGURES)


@pytest.mark.parametrize('groups', [plot_worker.ALL_FIGURES, plot_worker.SPLIT])
def test_workers_draw_the_figures_write_plots_draws(flight, tmp_path, groups):
    workers = PlotWorkers(groups)
    written, skipped = workers.draw(flight, tmp_path / 'workers')
    alone, alone_skipped = write_plots(flight, tmp_path / 'alone')
    assert [p.name for p in written] == [p.name for p in alone] == list(FIGURES)
    assert skipped == alone_skipped == []
    for path in written:
        assert path.parent == tmp_path / 'workers' and path.stat().st_size > 1000
        assert path.read_bytes().startswith(b'\x89PNG')
    workers.close()  # nothing left to end


def test_a_failed_worker_s_figures_are_drawn_by_the_caller(flight, tmp_path):
    workers = PlotWorkers(plot_worker.SPLIT)
    broken = workers._procs[0]
    broken.kill()
    broken.wait()
    written, _ = workers.draw(flight, tmp_path)
    assert [p.name for p in written] == list(FIGURES)
    assert all(p.stat().st_size > 1000 for p in written)


def test_a_folder_that_cannot_be_written_is_an_os_error(flight, tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('in the way')
    with pytest.raises(OSError):
        PlotWorkers().draw(flight, blocker / 'plots')


def test_unused_workers_exit_at_once_without_drawing(tmp_path):
    workers = PlotWorkers()
    procs = list(workers._procs)
    workers.close()
    assert [p.returncode for p in procs] == [0] * len(plot_worker.default_groups())
    assert not any(Path(tmp_path).iterdir())


def test_one_odometry_stream_is_one_source_even_when_lockstep_repeats_a_stamp():
    """The lockstep simulator republishes its first stamp while it waits (same position):
    one source. Stamps going back, one stamp at two positions, two channels: two."""
    t = np.array([0.0, 0.0, 0.0, 0.02, 0.04, 0.06])
    p = np.array([[1.0, 1.0, 1.0]] * 3 + [[1.01, 1.0, 1.0], [1.02, 1.0, 1.0], [1.03, 1.0, 1.0]])
    assert odometry_sources('/quad/odom', {1}, t, p) is None
    back = odometry_sources('/quad/odom', {1}, t[[0, 3, 4, 3, 5]], p[[0, 3, 4, 3, 5]])
    assert back and 'go back 1 time' in back and 'odometry sources' in back
    spoofed = p.copy()
    spoofed[4] = [40.0, -30.0, 1.0]
    twice = odometry_sources('/quad/odom', {1}, np.array([0, 0.02, 0.04, 0.04, 0.06]), spoofed[1:])
    assert twice and 'come twice with different positions' in twice
    assert 'from 2 channels' in odometry_sources('/quad/odom', {1, 2}, t, p)
    far = p.copy()
    far[4] = [2.5, 1.0, 1.0]  # 1.5 m in 0.02 s and back: 75 m/s
    assert odometry_sources('/quad/odom', {1}, t, far) is None
    far[4] = [3.1, 1.0, 1.0]  # 2.1 m: 105 m/s, and back
    assert 'faster than 100 m/s 2 time' in odometry_sources('/quad/odom', {1}, t, far)
