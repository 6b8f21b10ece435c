"""quad_controller_node's parameters at run time: each is applied (the node's behaviour
changes) or refused as read-only. Callbacks are driven directly, in sim time."""

import contextlib
import os
import tempfile
import time

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.context import Context
from rclpy.parameter import Parameter

from apf_common import topics
from apf_common.node_main import WARN_THROTTLE_S
from quad_controller.controller_node import PARAMS, ControllerNode


@contextlib.contextmanager
def controller_node(*overrides: Parameter):
    """A controller node on sim time with ``overrides``, in a context of its own."""
    context = Context()
    rclpy.init(context=context)
    node = ControllerNode(
        context=context,
        parameter_overrides=[Parameter('use_sim_time', value=True), *overrides],
    )
    node.trajectories = []
    node._traj_pub.publish = node.trajectories.append  # what the node publishes
    try:
        yield node
    finally:
        node.destroy_node()
        context.try_shutdown()


@pytest.fixture
def controller():
    # These plans lie in no scenario: only the checks that need no world apply.
    with controller_node(Parameter('plan_world_check', value=False)) as node:
        yield node


def plan(node, points, frame=topics.MAP_FRAME):
    msg = Path()
    msg.header.frame_id = frame
    for x, y, z in points:
        pose = PoseStamped()
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, y, z
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    node._on_plan(msg)


def odometry(node, t, position=(0.0, 0.0, 1.0), frame=topics.ODOM_FRAME, child=topics.BODY_FRAME):
    msg = Odometry()
    msg.header.frame_id = frame
    msg.child_frame_id = child
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(round(t * 1e9), 1_000_000_000)
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = position
    msg.pose.pose.orientation.w = 1.0
    node._on_odom(msg)


def flying(node, points=((0.0, 0.0, 1.0), (30.0, 0.0, 1.0))):
    """A plan and the first odometry: a trajectory designed at t = 0."""
    plan(node, points)
    odometry(node, 0.0, points[0])
    assert node.core.trajectory is not None
    return node.core.trajectory


def profile(trajectory, t0=0.0):
    times = np.arange(t0, trajectory.end_time, 0.01)
    position, velocity, acceleration = trajectory.sample_many(times)
    return times, position, velocity, acceleration


def set_ok(node, name, value):
    result = node.set_parameters([Parameter(name, value=value)])[0]
    assert result.successful, result.reason


def applies_max_speed(node):
    before = flying(node).duration
    set_ok(node, 'max_speed', 3.0)
    assert node.core.limits.max_speed == 3.0
    after = node.core.trajectory
    _, _, velocity, _ = profile(after)
    assert np.linalg.norm(velocity, axis=1).max() > 1.5  # the old limit was 1 m/s
    assert after.duration < before - 5.0
    assert node.trajectories[-1] is not None  # the new trajectory went out


def applies_max_acceleration(node):
    _, _, _, acc = profile(flying(node))
    assert np.linalg.norm(acc, axis=1).max() > 0.5
    set_ok(node, 'max_acceleration', 0.2)
    _, _, _, acc = profile(node.core.trajectory)
    assert np.linalg.norm(acc, axis=1).max() <= 0.2 + 1e-6


def applies_max_jerk(node):
    def max_jerk(trajectory):
        times, _, _, acc = profile(trajectory, 0.05)
        return (np.linalg.norm(np.diff(acc, axis=0), axis=1) / np.diff(times)).max()

    assert max_jerk(flying(node)) > 0.3
    set_ok(node, 'max_jerk', 0.1)
    assert max_jerk(node.core.trajectory) <= 0.1 + 1e-3


def applies_corner_tolerance(node):
    corner = np.array([10.0, 0.0, 1.0])
    points = ((0.0, 0.0, 1.0), tuple(corner), (10.0, 10.0, 1.0))

    def cut(trajectory):
        return np.linalg.norm(profile(trajectory)[1] - corner, axis=1).min()

    set_ok(node, 'max_speed', 2.0)  # fast enough for the corner to be cut
    wide = cut(flying(node, points))
    set_ok(node, 'corner_tolerance', 0.01)
    assert cut(node.core.trajectory) < wide / 2


OPEN_FIELD = """name: open
field:
  size: [40.0, 40.0]
start: [2.0, 2.0]
goal: [30.0, 30.0]
altitude: 1.0
obstacles: []
"""


def applies_open_corner_tolerance(_node):
    # Corners are cut by the room the scenario leaves: a node that knows a world.
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, 'open.yaml')
        with open(path, 'w') as f:
            f.write(OPEN_FIELD)
        with controller_node(Parameter('scenario_file', value=path)) as node:
            points = ((2.0, 2.0, 1.0), (20.0, 2.0, 1.0), (20.0, 20.0, 1.0))
            wide = flying(node, points).duration
            set_ok(node, 'open_corner_tolerance', 0.1)  # = corner_tolerance: no room taken
            assert node.core.limits.open_corner_tolerance == 0.1
            assert node.core.trajectory.duration > wide + 0.5


def applies_wait_for_plan(node):
    odometry(node, 0.0)
    assert node.commands_sent == 0  # waits for a plan
    set_ok(node, 'wait_for_plan', False)
    odometry(node, 0.02)
    assert node.commands_sent == 1  # holds where it is without one


def applies_trajectory_sample_period(node):
    flying(node)
    set_ok(node, 'trajectory_sample_period', 0.5)
    plan(node, ((0.0, 0.0, 1.0), (5.0, 0.0, 1.0)))
    times = [
        p.time_from_start.sec + p.time_from_start.nanosec * 1e-9
        for p in node.trajectories[-1].points
    ]
    assert np.diff(times)[:-1] == pytest.approx(0.5)


APPLIED = {
    'max_speed': applies_max_speed,
    'max_acceleration': applies_max_acceleration,
    'max_jerk': applies_max_jerk,
    'corner_tolerance': applies_corner_tolerance,
    'open_corner_tolerance': applies_open_corner_tolerance,
    'wait_for_plan': applies_wait_for_plan,
    'trajectory_sample_period': applies_trajectory_sample_period,
}
READ_ONLY = sorted(spec.name for spec in PARAMS if spec.read_only)


def test_every_parameter_is_applied_or_read_only():
    dynamic = {spec.name for spec in PARAMS if spec.dynamic}
    assert dynamic == set(APPLIED)
    assert set(READ_ONLY) | dynamic == {spec.name for spec in PARAMS}


@pytest.mark.parametrize('name', sorted(APPLIED))
def test_a_dynamic_parameter_changes_what_the_node_does(controller, name):
    APPLIED[name](controller)


@pytest.mark.parametrize('name', READ_ONLY)
def test_a_read_only_parameter_is_refused_with_the_reason(controller, name):
    spec = next(s for s in PARAMS if s.name == name)
    before = controller.get_parameter(name).value
    value = {
        bool: not before,
        str: 'other.yaml',
        float: (spec.min or 0.0) + 0.5,
        int: int(spec.min or 0) + 1,
    }[type(spec.default)]
    result = controller.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful and 'read-only' in result.reason
    assert controller.get_parameter(name).value == before


class _Recorder:
    """Stands in for the node's logger: records (level, message)."""

    def __init__(self, records):
        self.records = records

    def __getattr__(self, level):
        return lambda message, **_: self.records.append((level, message))


def test_messages_in_unexpected_frames_are_used_as_they_are_and_warned_once(controller):
    records = []
    controller.get_logger = lambda: _Recorder(records)
    warnings = lambda: [m for level, m in records if level == 'warning']  # noqa: E731
    # The expected frames (plan in map, odometry in odom, twist in base_link): silent.
    plan(controller, ((0.0, 0.0, 1.0), (5.0, 0.0, 1.0)))
    odometry(controller, 0.0)
    assert warnings() == []
    # A plan in odom and odometry in map: used (map -> odom is the identity), one line each.
    for k in range(3):
        plan(controller, ((0.0, 0.0, 1.0), (6.0, 0.0, 1.0)), frame='odom')
        odometry(controller, 0.02 * (k + 1), frame='map')
    assert controller.core.plan[-1].tolist() == [6.0, 0.0, 1.0]
    assert controller.commands_sent == 4
    assert warnings() == [
        "plan has header.frame_id 'odom', expected 'map': used as is "
        '(map -> odom is taken as the identity; warned once per frame)',
        "quad/odom has header.frame_id 'map', expected 'odom': used as is "
        '(map -> odom is taken as the identity; warned once per frame)',
    ]
    # Another wrong frame is another line; an empty child frame too.
    odometry(controller, 0.1, frame='world', child='')
    odometry(controller, 0.12, frame='world', child='')
    assert len(warnings()) == 4
    assert "header.frame_id 'world'" in warnings()[2] and "child_frame_id ''" in warnings()[3]


def test_the_expected_frames_are_parameters():
    context = Context()
    rclpy.init(context=context)
    node = ControllerNode(
        context=context,
        parameter_overrides=[
            Parameter('use_sim_time', value=True),
            Parameter('plan_world_check', value=False),
            Parameter('plan_frame', value='world'),
            Parameter('odom_frame', value='world'),
            Parameter('base_frame', value='uav1/base_link'),
        ],
    )
    try:
        records = []
        node.get_logger = lambda: _Recorder(records)
        plan(node, ((0.0, 0.0, 1.0), (5.0, 0.0, 1.0)), frame='world')
        odometry(node, 0.0, frame='world', child='uav1/base_link')
        assert [r for r in records if r[0] == 'warning'] == []
        assert node._ref_msg.header.frame_id == 'world'
        assert list(node._ref_msg.joint_names) == ['uav1/base_link']
    finally:
        node.destroy_node()
        context.try_shutdown()


def test_in_a_namespace_the_vehicles_frames_are_under_it_as_the_simulator_names_them():
    context = Context()
    rclpy.init(context=context)
    node = ControllerNode(
        context=context,
        namespace='/uav1',
        parameter_overrides=[
            Parameter('use_sim_time', value=True),
            Parameter('plan_world_check', value=False),
        ],
    )
    try:
        records = []
        node.get_logger = lambda: _Recorder(records)
        plan(node, ((0.0, 0.0, 1.0), (5.0, 0.0, 1.0)))  # map: every vehicle's
        odometry(node, 0.0, frame='uav1/odom', child='uav1/base_link')
        assert [r for r in records if r[0] == 'warning'] == []
        assert list(node._ref_msg.joint_names) == ['uav1/base_link']
        assert node._cmd_msg.header.frame_id == 'uav1/base_link'
        odometry(node, 0.02, frame='odom', child='uav2/base_link')  # not this vehicle's
        warned = [m for level, m in records if level == 'warning']
        assert len(warned) == 2 and "expected 'uav1/odom'" in warned[0]
        assert "'uav2/base_link', expected 'uav1/base_link'" in warned[1]
    finally:
        node.destroy_node()
        context.try_shutdown()


def test_a_flood_of_plans_and_limit_sets_gives_one_line_of_each_with_a_count(controller, capfd):
    """Anyone may publish plans and set parameters at will: one line per WARN_THROTTLE_S
    (wall time) of each kind, with how many so far."""
    capfd.readouterr()
    start = time.monotonic()
    flying(controller)
    for k in range(50):
        plan(controller, ((0.0, 0.0, 1.0), (10.0 + 0.01 * k, 0.0, 1.0)))
        set_ok(controller, 'max_speed', 1.0 + 0.001 * k)
    most = 1 + int((time.monotonic() - start) / WARN_THROTTLE_S) + 1
    err = capfd.readouterr().err.splitlines()
    plans = [line for line in err if 'plan of 2 waypoints' in line]
    limits = [line for line in err if 'trajectory limits:' in line]
    assert controller.plans_taken == 51 and controller.limit_sets == 50
    assert 1 <= len(plans) <= most and '(1 plans taken so far)' in plans[0], plans[:3]
    assert 1 <= len(limits) <= most and '(1 limit sets so far)' in limits[0], limits[:3]


def test_the_gust_gain_set_replaces_the_gain_parameters(tmp_path):
    """``gains`` gust, or ``scenario`` with the scenario's ``controller.gains: gust``: the
    core flies the gust set (its position gains, tilt, observer and the motor feedback in
    the attitude loop); ``paper`` the gain parameters as given."""
    scenario = tmp_path / 'gusty.yaml'
    scenario.write_text(
        'name: gusty\nfield: {size: [6.0, 4.0]}\nstart: [1.0, 1.0]\ngoal: [5.0, 3.0]\n'
        'controller: {disturbance_rejection: observer, gains: gust}\n'
    )
    for given in ('gust', 'scenario'):
        with controller_node(Parameter('plan_world_check', value=False),
                             Parameter('scenario_file', value=str(scenario)),
                             Parameter('gains', value=given)) as node:  # fmt: skip
            core = node.core.controller
            assert core.position_gains.kp == (12.0, 12.0, 12.0)
            assert core.max_tilt == 0.8 and core.motors is not None
            assert core.disturbance.settings.observer_bandwidth == 15.0
            assert core.disturbance.settings.rejection == 'observer'
    with controller_node(Parameter('plan_world_check', value=False),
                         Parameter('scenario_file', value=str(scenario)),
                         Parameter('gains', value='paper'),
                         Parameter('position_kp_xy', value=2.0)) as node:  # fmt: skip
        core = node.core.controller
        assert core.position_gains.kp == (2.0, 2.0, 1.0) and core.motors is None
        assert core.max_tilt == 0.35
