"""Frames (REP 105) and TF of quad_sim_node: odometry in odom, map -> odom the identity on
/tf_static, odom -> base_link on /tf with each odometry, only where tf2_msgs is installed.
"""

import math

import pytest
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from apf_common import qos, topics
from quad_model.rotation import quaternion_from_euler_zxy, world_to_body
from quad_model.vehicle import VehicleParams
from quad_sim import sim_node
from quad_sim.sim_node import (
    TF_UNAVAILABLE,
    SimNode,
    fill_body_transform,
    fill_odometry,
    identity_transform,
)
from quad_sim.simulation import Simulation

HOVER = VehicleParams().hover_rotor_speed
SCENARIO = """
name: frames_test
field: {size: [10.0, 8.0]}
start: [2.0, 3.0]
goal: [8.0, 6.0]
altitude: 1.5
obstacles: []
"""


def _state(x=1.5, y=-2.0, z=3.25, roll=0.1, pitch=-0.2, yaw=2.0):
    qx, qy, qz, qw = (float(v) for v in quaternion_from_euler_zxy(roll, pitch, yaw))
    return (x, y, z, 0.3, -0.4, 0.5, qx, qy, qz, qw, 0.01, 0.02, 0.03, *[HOVER] * 4)


def test_the_body_transform_is_the_odometry_pose_with_its_stamp():
    state = _state()
    stamp_ns = 12_345_000_000 + 678
    odom = fill_odometry(Odometry(), stamp_ns, state)
    body = identity_transform(topics.ODOM_FRAME, topics.BODY_FRAME)
    assert fill_body_transform(body, stamp_ns, state) is body  # filled in place
    assert (body.header.frame_id, body.child_frame_id) == ('odom', 'base_link')
    assert body.header.stamp == odom.header.stamp
    assert (body.header.stamp.sec, body.header.stamp.nanosec) == (12, 345_000_678)
    t, r = body.transform.translation, body.transform.rotation
    p, o = odom.pose.pose.position, odom.pose.pose.orientation
    assert (t.x, t.y, t.z) == (p.x, p.y, p.z) == (1.5, -2.0, 3.25)
    assert (r.x, r.y, r.z, r.w) == (o.x, o.y, o.z, o.w) == state[6:10]
    # The odometry's twist is in base_link: R^T v.
    lin = odom.twist.twist.linear
    assert (lin.x, lin.y, lin.z) == pytest.approx(world_to_body(*state[6:10], *state[3:6]))
    # Refilled from another state, the same message follows it.
    fill_body_transform(body, stamp_ns + 10_000_000, _state(x=4.0, roll=0.0, pitch=0.0, yaw=-1.0))
    assert body.transform.translation.x == 4.0 and body.header.stamp.nanosec == 355_000_678
    assert body.transform.rotation.z == pytest.approx(math.sin(-0.5))


def test_map_to_odom_is_the_identity():
    static = identity_transform(topics.MAP_FRAME, topics.ODOM_FRAME)
    assert (static.header.frame_id, static.child_frame_id) == ('map', 'odom')
    t, r = static.transform.translation, static.transform.rotation
    assert (t.x, t.y, t.z, r.x, r.y, r.z, r.w) == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


def test_the_simulation_state_layout_is_the_one_the_fill_functions_read(tmp_path):
    """position, velocity, quaternion, rates, rotor speeds: 17 floats."""
    from quad_sim.dynamics import QuadrotorDynamics, QuadState

    initial = QuadState.hover([1.0, 2.0, 3.0], VehicleParams(), yaw=0.5)
    sim = Simulation(QuadrotorDynamics(VehicleParams()), None, initial, 0.001)
    body = fill_body_transform(identity_transform('odom', 'base_link'), 0, sim.vector)
    t, r = body.transform.translation, body.transform.rotation
    assert (t.x, t.y, t.z) == (1.0, 2.0, 3.0)
    assert (r.x, r.y, r.z, r.w) == pytest.approx((0.0, 0.0, math.sin(0.25), math.cos(0.25)))


class _Recorder:
    """Stands in for the node's logger: records (level, message)."""

    def __init__(self, records):
        self.records = records

    def __getattr__(self, level):
        return lambda message, **_: self.records.append((level, message))


@pytest.fixture
def scenario_file(tmp_path):
    path = tmp_path / 'scenario.yaml'
    path.write_text(SCENARIO)
    return str(path)


def _sim(context, scenario_file, **params):
    overrides = [Parameter('scenario_file', value=scenario_file)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return SimNode(context=context, parameter_overrides=overrides)


def _published_topics(node):
    return {pub.topic_name for pub in node.publishers}


@pytest.mark.ros
@pytest.mark.parametrize('publish_tf', [True, False])
def test_without_tf2_msgs_there_is_no_tf_and_one_line_says_why(
    context, scenario_file, monkeypatch, publish_tf
):
    """As in the venv of PyPI wheels: no /tf publisher; one info line at start-up says so,
    unless publish_tf is off (nothing to explain then)."""
    monkeypatch.setattr(sim_node, 'TFMessage', None)
    records = []
    monkeypatch.setattr(SimNode, 'get_logger', lambda self: _Recorder(records))
    sim = _sim(context, scenario_file, real_time_factor=0.0, publish_tf=publish_tf)
    try:
        published = _published_topics(sim)
        assert '/quad/odom' in published
        assert not published & {'/tf', '/tf_static'}
        about_tf = [r for r in records if '/tf' in r[1]]
        assert about_tf == ([('info', TF_UNAVAILABLE)] if publish_tf else [])
        odom = sim.links[0].odom
        assert (odom.header.frame_id, odom.child_frame_id) == ('odom', 'base_link')
    finally:
        sim.destroy_node()


@pytest.mark.ros
def test_tf_follows_the_odometry_where_tf2_msgs_is_installed(context, scenario_file):
    """On a full ROS install: map -> odom once (latched, so a late subscriber gets it),
    odom -> base_link with each odometry, same stamp and pose, never a stamp twice."""
    try:
        import tf2_msgs.msg as tf2_msgs
    except ImportError:  # the PyPI wheels: no /tf at all (the full check needs a ROS install)
        sim = _sim(context, scenario_file, lockstep=True, real_time_factor=0.0)
        try:
            assert not sim.count_publishers(topics.TF) and not sim.count_publishers(
                topics.TF_STATIC
            )
        finally:
            sim.destroy_node()
        return
    sim = _sim(context, scenario_file, lockstep=True, real_time_factor=0.0)
    probe = Node('frames_probe', context=context)
    odoms, tfs, statics = [], [], []
    pub = probe.create_publisher(JointState, topics.ROTOR_SPEED_CMD, qos.CONTROL)

    def on_odom(msg):
        odoms.append(msg)
        if len(odoms) > 3:  # lockstep republishes t_0 until the first command
            cmd = JointState(name=list(topics.ROTOR_NAMES), velocity=[HOVER * 1.01] * 4)
            cmd.header.stamp = msg.header.stamp
            pub.publish(cmd)

    probe.create_subscription(Odometry, topics.ODOM, on_odom, qos.CONTROL)
    probe.create_subscription(tf2_msgs.TFMessage, topics.TF, tfs.append, qos.TF)
    probe.create_subscription(tf2_msgs.TFMessage, topics.TF_STATIC, statics.append, qos.TF_STATIC)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(sim)
    executor.add_node(probe)
    try:
        for _ in range(2000):
            if len(tfs) > 20 and statics:
                break
            executor.spin_once(timeout_sec=0.05)
        assert len(tfs) > 20 and len(statics) == 1
        (static,) = statics[0].transforms
        assert (static.header.frame_id, static.child_frame_id) == ('map', 'odom')
        assert static.transform.rotation.w == 1.0 and static.transform.translation.x == 0.0
        by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in odoms}
        stamps = []
        for msg in tfs:
            (body,) = msg.transforms
            assert (body.header.frame_id, body.child_frame_id) == ('odom', 'base_link')
            stamp = (body.header.stamp.sec, body.header.stamp.nanosec)
            stamps.append(stamp)
            if stamp in by_stamp:
                pose = by_stamp[stamp].pose.pose
                t, r = body.transform.translation, body.transform.rotation
                assert (t.x, t.y, t.z) == (pose.position.x, pose.position.y, pose.position.z)
                o = pose.orientation
                assert (r.x, r.y, r.z, r.w) == (o.x, o.y, o.z, o.w)
        assert len(set(stamps)) == len(stamps)
        assert tfs[-1].transforms[0].transform.translation.z > 1.5  # it climbs
    finally:
        executor.shutdown()
        probe.destroy_node()
        sim.destroy_node()
