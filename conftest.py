"""Test-run isolation: every pytest run gets its own ROS domain, localhost only.

Set before any test imports rclpy, and inherited by every node process a test starts,
so two runs on one machine (or a run beside a mission) never see each other's topics.
"""

import os

if 'APF_TEST_KEEP_DOMAIN' not in os.environ:
    # Domain ids 1..100 stay within Fast DDS's default port range.
    os.environ['ROS_DOMAIN_ID'] = str(1 + os.getpid() % 100)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('MPLBACKEND', 'Agg')
