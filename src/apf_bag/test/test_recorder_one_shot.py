"""A goal published once, right after its publisher is made (RViz's goal tool, `ros2 topic
pub --once`), is in the bag: the recorder reads goal_pose before any publisher exists, in
its namespace and wherever someone reads it (a fleet's /uav1/goal_pose), with the QoS such
a publisher offers (reliable, volatile)."""

from __future__ import annotations

import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from apf_bag.bag_reader import read_bag
from apf_bag.recorder import ONE_SHOT_QOS, RecorderNode, one_shot_type
from apf_common import qos, topics


def goal(x: float) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = topics.MAP_FRAME
    msg.pose.position.x, msg.pose.position.y = x, 2.0
    return msg


def test_one_shot_topics_are_known_by_their_last_name():
    assert one_shot_type('/goal_pose') == 'geometry_msgs/msg/PoseStamped'
    assert one_shot_type('/uav1/goal_pose') == 'geometry_msgs/msg/PoseStamped'
    assert one_shot_type('/goal_pose_x') is None and one_shot_type('/quad/odom') is None
    assert ONE_SHOT_QOS.reliability == ReliabilityPolicy.RELIABLE
    assert ONE_SHOT_QOS.durability == DurabilityPolicy.VOLATILE


def test_goal_pose_is_read_before_anyone_publishes_it(tmp_path, ros_context):
    recorder = RecorderNode(tmp_path / 'b.mcap', context=ros_context)
    try:
        readers = recorder.get_subscriptions_info_by_topic('/goal_pose')
        assert [r.node_name for r in readers] == ['apf_recorder']
        assert readers[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE
        assert '/goal_pose' in recorder.recorded_topics
        only = RecorderNode(tmp_path / 'c.mcap', ['/quad/odom'], context=ros_context)
        assert only.recorded_topics == []  # named topics: only those
        only.destroy_node()
    finally:
        recorder.destroy_node()


def test_a_goal_published_once_at_once_is_recorded_also_for_a_fleets_vehicle(
    tmp_path, ros_context, executor, spin_until
):
    """The peer is another participant that publishes as soon as its writer matches the
    reader it waits for (the planner's), as `ros2 topic pub --once -w 1` does."""
    planner = rclpy.create_node('apf_planner', context=ros_context)
    fleet_planner = rclpy.create_node('apf_planner', namespace='/uav1', context=ros_context)
    for node in (planner, fleet_planner):
        node.create_subscription(PoseStamped, topics.GOAL_POSE, lambda msg: None, qos.CONTROL)
    path = tmp_path / 'once.mcap'
    recorder = RecorderNode(path, context=ros_context, discovery_period=0.1)
    for node in (planner, fleet_planner, recorder):
        executor.add_node(node)
    # The fleet's topic has a reader but no writer yet: the recorder reads it too.
    assert spin_until(lambda: '/uav1/goal_pose' in recorder.recorded_topics)
    peer_context = rclpy.context.Context()
    rclpy.init(context=peer_context)
    peer = rclpy.create_node('goal_once', context=peer_context)
    try:
        for topic, x in (('/goal_pose', 3.0), ('/uav1/goal_pose', 4.0)):
            pub = peer.create_publisher(PoseStamped, topic, qos.CONTROL)
            assert spin_until(lambda p=pub: p.get_subscription_count() >= 1)
            pub.publish(goal(x))  # once, at once
        assert spin_until(
            lambda: (
                recorder.topic_counts.get('/goal_pose') == 1
                and recorder.topic_counts.get('/uav1/goal_pose') == 1
            )
        ), recorder.topic_counts
    finally:
        peer.destroy_node()
        peer_context.try_shutdown()
        for node in (planner, fleet_planner, recorder):
            executor.remove_node(node)
            node.destroy_node()
    bag = read_bag(path)
    xs = {
        topic: [deserialize_message(m.data, PoseStamped).pose.position.x for m in bag.on(topic)]
        for topic in ('/goal_pose', '/uav1/goal_pose')
    }
    assert xs == {'/goal_pose': [3.0], '/uav1/goal_pose': [4.0]}
