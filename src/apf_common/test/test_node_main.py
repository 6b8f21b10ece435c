"""The node entry point: a tool's own and ROS arguments apart, the held start (a node
started by a runner that first looks at the graph joins it only on the runner's start
line), profiling, and a stopping node waiting for its reliable readers
(node_main.wait_for_readers)."""

import os

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from apf_common.node_main import (
    READY_LINE,
    START_LINE,
    split_ros_args,
    wait_for_readers,
    wait_for_start,
)


def pipe_with(data: bytes, close: bool = True) -> int:
    read, write = os.pipe()
    os.write(write, data)
    if close:
        os.close(write)
    return read


def test_a_tools_own_arguments_end_where_the_ros_arguments_start():
    own, ros = split_ros_args(('bag.mcap', '--rate', '2', '--ros-args', '-r', 'a:=b'))
    assert own == ['bag.mcap', '--rate', '2'] and ros == ['--ros-args', '-r', 'a:=b']
    assert split_ros_args(['bag.mcap']) == (['bag.mcap'], [])
    assert split_ros_args(['--ros-args']) == ([], ['--ros-args'])


def test_the_start_line_starts_the_node(capsys):
    fd = pipe_with(f'{START_LINE}\n'.encode(), close=False)
    try:
        assert wait_for_start(stdin=fd)
    finally:
        os.close(fd)
    assert capsys.readouterr().out == READY_LINE + '\n'  # what the runner waits for


def test_the_end_of_the_input_or_another_line_does_not():
    for data in (b'', b'start', b'stop\n', b'starting\n'):
        fd = pipe_with(data)
        try:
            assert not wait_for_start(stdin=fd), data
        finally:
            os.close(fd)


def test_a_stop_request_ends_the_wait_without_starting():
    read, write = os.pipe()  # nothing ever comes: only the stop flag ends the wait
    looks = []

    def stop() -> bool:
        looks.append(1)
        return len(looks) > 2

    try:
        assert not wait_for_start(stop, stdin=read)
        assert len(looks) == 3
    finally:
        os.close(read)
        os.close(write)


def test_the_spin_loop_is_profiled_only_when_asked(tmp_path, monkeypatch):
    import pstats

    from apf_common.node_main import PROFILE_VARIABLE, profiled

    monkeypatch.delenv(PROFILE_VARIABLE, raising=False)
    with profiled('quiet_node'):
        sum(range(1000))
    assert not list(tmp_path.iterdir())
    monkeypatch.setenv(PROFILE_VARIABLE, str(tmp_path / 'prof'))
    with profiled('busy_node'):
        sorted(range(1000), key=lambda v: -v)
    (written,) = (tmp_path / 'prof').iterdir()
    assert written.name == f'busy_node-{os.getpid()}.prof'
    assert pstats.Stats(str(written)).total_calls > 1000  # the key function, at least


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


def test_one_process_hosts_a_node_per_namespace_with_its_own_values():
    """``--node NS NAME:=VALUE``: one node per namespace, all with the executable's node
    name, each with its own values over the command line's; the process ends once every
    node has its exit status, with the highest."""
    from rclpy.node import Node

    from apf_common.node_main import run_node
    from apf_common.params import ParamSpec, declare_parameters

    specs = (ParamSpec('count', 3, 'how many', min=1, max=10),)
    made = []

    class Counter(Node):
        def __init__(self, **options) -> None:
            super().__init__('counter', **options)
            self.count = declare_parameters(self, specs)['count']
            made.append((self.get_fully_qualified_name(), self.count))
            self.exit_code = self.count  # at once: the spin ends when every node has one

    argv = [
        'counter_node', '--node', '/uav1', 'count:=7', '--node', '/uav2',
        '--ros-args', '-p', 'count:=4',
    ]  # fmt: skip
    assert run_node(Counter, 'counter_node', 'counts', specs, argv, node_name='counter') == 7
    assert made == [('/uav1/counter', 7), ('/uav2/counter', 4)]
