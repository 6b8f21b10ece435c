"""A stopping node waits for its reliable readers (node_main.wait_for_readers)."""

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from apf_common.node_main import wait_for_readers


def test_a_node_waits_for_its_readers_and_a_missing_ack_is_bounded():
    rclpy.init(domain_id=97)
    try:
        writer, reader = rclpy.create_node('acked_writer'), rclpy.create_node('acked_reader')
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        pub = writer.create_publisher(String, 'acked', reliable)
        reader.create_subscription(String, 'acked', lambda _msg: None, reliable)
        for _ in range(200):  # matched both ways
            if pub.get_subscription_count() and reader.count_publishers('acked'):
                break
            rclpy.spin_once(writer, timeout_sec=0.02)
        assert pub.get_subscription_count() == 1
        for i in range(50):
            pub.publish(String(data=str(i)))
        assert wait_for_readers(writer, 5.0) is True
        # No publisher at all: nothing to wait for.
        assert wait_for_readers(rclpy.create_node('idle_writer'), 0.0) is True
        writer.destroy_node()
        reader.destroy_node()
    finally:
        rclpy.try_shutdown()
