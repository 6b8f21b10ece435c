"""Recorder throughput: nav_msgs/Odometry published at 1 kHz, recorded by apf_record.

Prints messages published vs. recorded (no drops expected), the recorded data rate and
the file size, and as a baseline the bag writer alone (same messages, no ROS) with zstd
and without compression, measured in this process. The recorder runs as its own process
(`apf_record`), like in a mission. Machine: 2 cores shared with the publisher.

    .venv/bin/python bench/bench_recorder.py [--rate HZ] [--seconds S]
"""

from __future__ import annotations

import argparse
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault('ROS_DOMAIN_ID', '14')
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import rclpy
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message

from apf_bag.bag_reader import read_bag
from apf_bag.bag_writer import BagWriter
from apf_common import qos, topics
from apf_common.argtypes import positive_float


def odometry(k: int, dt: float) -> Odometry:
    msg = Odometry()
    t = k * dt
    msg.header.stamp.sec = int(t)
    msg.header.stamp.nanosec = int((t - int(t)) * 1e9)
    msg.header.frame_id = topics.ODOM_FRAME
    msg.child_frame_id = topics.BODY_FRAME
    msg.pose.pose.position.x = 1.0 + 0.001 * k
    msg.pose.pose.position.y = 1.0 + 0.0005 * k
    msg.pose.pose.position.z = 1.0
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.x = 1.0
    return msg


def writer_baseline(directory: Path, count: int, compression: str) -> tuple[float, float, int]:
    """(messages/s, MB/s of message data, file bytes) of BagWriter alone."""
    data = [serialize_message(odometry(k, 0.001)) for k in range(count)]
    path = directory / f'baseline_{compression}.mcap'
    start = time.perf_counter()
    with BagWriter(path, compression=compression) as bag:
        bag.add_topic('/quad/odom', 'nav_msgs/msg/Odometry')
        for k, payload in enumerate(data):
            bag.write('/quad/odom', payload, k * 1_000_000)
    elapsed = time.perf_counter() - start
    return count / elapsed, sum(map(len, data)) / elapsed / 1e6, path.stat().st_size


def record_run(directory: Path, rate: float, seconds: float) -> dict:
    bag_path = directory / 'recorded.mcap'
    recorder = subprocess.Popen(
        [str(Path(sys.executable).parent / 'apf_record'), '-o', str(bag_path), '/' + topics.ODOM],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    rclpy.init()
    node = rclpy.create_node('bench_odom_publisher')
    publisher = node.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
    try:
        deadline = time.monotonic() + 30.0
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        if publisher.get_subscription_count() == 0:
            raise SystemExit('bench: the recorder never subscribed')
        time.sleep(1.0)  # let the match settle on both sides
        period = 1.0 / rate
        total = int(rate * seconds)
        start = time.perf_counter()
        for k in range(total):
            due = start + k * period
            while (now := time.perf_counter()) < due:
                time.sleep(min(due - now, 0.0005))
            publisher.publish(odometry(k, period))
        publish_elapsed = time.perf_counter() - start
        time.sleep(1.5)  # the recorder drains its queue
    finally:
        recorder.send_signal(signal.SIGINT)
        _, err = recorder.communicate(timeout=60)
        node.destroy_node()
        rclpy.try_shutdown()
    if recorder.returncode != 0:
        raise SystemExit(f'bench: apf_record failed: {err}')
    bag = read_bag(bag_path)
    messages = bag.on('/' + topics.ODOM)
    span = (messages[-1].log_time - messages[0].log_time) * 1e-9 if len(messages) > 1 else 0.0
    return {
        'published': total,
        'recorded': len(messages),
        'publish_rate': total / publish_elapsed,
        'data_mb': sum(len(m.data) for m in messages) / 1e6,
        'span': span,
        'file_bytes': bag_path.stat().st_size,
        'seconds': publish_elapsed,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rate', type=positive_float, default=1000.0, help='publish rate, Hz')
    parser.add_argument('--seconds', type=positive_float, default=5.0, help='how long to publish')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        run = record_run(directory, args.rate, args.seconds)
        count = run['published']
        zstd_rate, zstd_mbs, zstd_bytes = writer_baseline(directory, count, 'zstd')
        none_rate, none_mbs, none_bytes = writer_baseline(directory, count, 'none')
    mbs = run['data_mb'] / run['seconds']
    print(
        f'machine: {platform.machine()}, {os.cpu_count()} cores (shared), '
        f'Python {platform.python_version()}, Fast DDS, localhost'
    )
    print(
        f'odometry at {args.rate:.0f} Hz for {args.seconds:.1f} s '
        f'(achieved publish rate {run["publish_rate"]:.0f} Hz)'
    )
    print()
    print(f'{"":38s} {"value":>12s}')
    print(f'{"messages published":38s} {run["published"]:12d}')
    print(f'{"messages recorded":38s} {run["recorded"]:12d}')
    lost = run['published'] - run['recorded']
    print(f'{"lost":38s} {lost:12d}  ({100.0 * lost / max(1, run["published"]):.2f} %)')
    print(f'{"recorded message data, MB/s":38s} {mbs:12.3f}')
    print(f'{"bag file size, MB (zstd chunks)":38s} {run["file_bytes"] / 1e6:12.3f}')
    print(
        f'{"compression ratio (data / file)":38s} {run["data_mb"] * 1e6 / run["file_bytes"]:12.2f}'
    )
    print()
    print('baseline: BagWriter alone, same messages, in this process')
    print(f'{"":38s} {"msg/s":>12s} {"MB/s":>8s} {"file MB":>8s} {"headroom":>9s}')
    for name, rate, mb, size in (
        ('zstd (default)', zstd_rate, zstd_mbs, zstd_bytes),
        ('no compression', none_rate, none_mbs, none_bytes),
    ):
        print(f'{name:38s} {rate:12.0f} {mb:8.2f} {size / 1e6:8.3f} {rate / args.rate:9.1f}')
    print(f'(headroom: writer capacity in msg/s over the {args.rate:.0f} Hz it has to sustain)')
    return 0 if lost == 0 else 1


if __name__ == '__main__':
    raise SystemExit(main())
