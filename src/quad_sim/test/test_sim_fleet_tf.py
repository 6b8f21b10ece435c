"""TF of a fleet and of a namespaced vehicle: every vehicle's frames under its name
(``uav1/odom``, ``uav1/base_link``; ``map`` shared), map -> <vehicle>/odom once on
/tf_static, every vehicle's <vehicle>/odom -> <vehicle>/base_link in ONE /tf message per
odometry period, with the odometry's stamp and pose.

tf2_msgs is not among the ROS 2 PyPI wheels, so the node's TFMessage is replaced by a
stand-in with the same ``transforms`` field, and its two TF publishers by recorders: what
is checked is what the node hands to them (a full ROS install publishes exactly that).
"""

import copy

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from apf_common import topics
from apf_common.topics import vehicle_frame
from quad_sim import sim_node
from quad_sim.sim_node import SimNode

pytestmark = pytest.mark.ros

FLEET = """
name: fleet_tf_test
field: {size: [10.0, 8.0]}
altitude: 2.0
vehicles:
  - {name: uav1, start: [4.0, 4.0], goal: [8.0, 6.0]}
  - {name: uav2, start: [5.2, 4.0], goal: [2.0, 2.0]}
  - {name: uav3, start: [2.0, 2.0], goal: [5.0, 6.0]}
obstacles: []
"""
SOLO = """
name: solo_tf_test
field: {size: [10.0, 8.0]}
start: [2.0, 3.0]
goal: [8.0, 6.0]
altitude: 1.5
obstacles: []
"""


class StandInTF:
    """tf2_msgs/TFMessage's one field."""

    def __init__(self, transforms=()):
        self.transforms = list(transforms)


class Recorded:
    """A publisher that keeps a copy of each message (the node refills its own)."""

    def __init__(self, topic):
        self.topic = topic
        self.messages = []

    def publish(self, msg):
        self.messages.append(copy.deepcopy(msg))


class TFSimNode(SimNode):
    def create_publisher(self, msg_type, topic, *args, **kwargs):
        if msg_type is StandInTF:
            self.recorded = getattr(self, 'recorded', {})
            self.recorded[topic] = Recorded(topic)
            return self.recorded[topic]
        return super().create_publisher(msg_type, topic, *args, **kwargs)


def test_a_vehicle_frame_is_under_its_namespace_and_map_never():
    assert vehicle_frame('/uav1', 'base_link') == 'uav1/base_link'
    assert vehicle_frame('/a/b/', 'odom') == 'a/b/odom'
    assert vehicle_frame('/', 'base_link') == 'base_link'
    assert vehicle_frame('', 'odom') == 'odom'
    assert vehicle_frame('/uav1', 'uav1/base_link') == 'uav1/base_link'  # a full name: kept


def run_sim(tmp_path, monkeypatch, text, namespace=None, periods=25):
    monkeypatch.setattr(sim_node, 'TFMessage', StandInTF)
    path = tmp_path / 'scenario.yaml'
    path.write_text(text)
    context = Context()
    rclpy.init(context=context)
    sim = TFSimNode(
        context=context,
        namespace=namespace,
        parameter_overrides=[
            Parameter('scenario_file', value=str(path)),
            Parameter('lockstep', value=False),
            Parameter('real_time_factor', value=0.0),
        ],
    )
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(sim)
    try:
        tf = sim.recorded[topics.TF]
        for _ in range(5000):
            if len(tf.messages) >= periods:
                break
            executor.spin_once(timeout_sec=0.01)
        last_odometry = {link.name: copy.deepcopy(link.odom) for link in sim.links}
        return sim.recorded, last_odometry
    finally:
        executor.shutdown()
        sim.destroy_node()
        context.try_shutdown()


def test_a_fleet_publishes_every_vehicles_tf_in_one_message_per_period(tmp_path, monkeypatch):
    recorded, last = run_sim(tmp_path, monkeypatch, FLEET)
    names = ['uav1', 'uav2', 'uav3']
    (static,) = recorded[topics.TF_STATIC].messages
    assert [(t.header.frame_id, t.child_frame_id) for t in static.transforms] == [
        ('map', f'{n}/odom') for n in names
    ]
    assert all(t.transform.rotation.w == 1.0 for t in static.transforms)
    tfs = recorded[topics.TF].messages
    assert len(tfs) >= 25
    stamps = []
    for msg in tfs:
        assert [(t.header.frame_id, t.child_frame_id) for t in msg.transforms] == [
            (f'{n}/odom', f'{n}/base_link') for n in names
        ]
        (stamp,) = {(t.header.stamp.sec, t.header.stamp.nanosec) for t in msg.transforms}
        stamps.append(stamp)
    assert len(set(stamps)) == len(stamps) and stamps == sorted(stamps)  # each period once
    for name, transform in zip(names, tfs[-1].transforms, strict=True):
        odom = last[name]
        assert (odom.header.frame_id, odom.child_frame_id) == (f'{name}/odom', f'{name}/base_link')
        assert transform.header.stamp == odom.header.stamp
        p, t = odom.pose.pose.position, transform.transform.translation
        assert (t.x, t.y, t.z) == (p.x, p.y, p.z)
    starts = {t.transform.translation.x for t in tfs[0].transforms}
    assert starts == {4.0, 5.2, 2.0}  # each vehicle's own pose


def test_a_namespaced_vehicle_has_its_frames_under_its_namespace(tmp_path, monkeypatch):
    recorded, last = run_sim(tmp_path, monkeypatch, SOLO, namespace='/solo', periods=5)
    (static,) = recorded[topics.TF_STATIC].messages
    assert [(t.header.frame_id, t.child_frame_id) for t in static.transforms] == [
        ('map', 'solo/odom')
    ]
    for msg in recorded[topics.TF].messages:
        assert [(t.header.frame_id, t.child_frame_id) for t in msg.transforms] == [
            ('solo/odom', 'solo/base_link')
        ]
    odom = last['']
    assert (odom.header.frame_id, odom.child_frame_id) == ('solo/odom', 'solo/base_link')
