"""The simulator's LiDAR on the graph: each vehicle's ``sensor_msgs/LaserScan`` on
``scan`` (``<name>/scan`` in a fleet) at the LiDAR's rate in sim time, ray-cast against the
simulator's world (:func:`apf_world.lidar.scan_world`), in the vehicle's ``laser`` frame
under ``base_link`` (the identity, on /tf_static). The scanner's settings are the
scenario's ``sensing`` keys unless the node's ``lidar_*`` parameters give others.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from sensor_msgs.msg import LaserScan

from apf_common import qos, topics
from apf_world.lidar import LidarSettings, heading, scan_world
from apf_world.scenario import Scenario
from quad_sim.sim_messages import stamp_time


def lidar_settings(p: dict, scenario: Scenario) -> LidarSettings | None:
    """The LiDAR the simulator runs: the scenario's (``sensing: {mode: lidar}``) or the
    parameter ``lidar``'s, each ``lidar_*`` parameter over the scenario's value where it
    gives one; None: no scan is published."""
    if not (p['lidar'] or scenario.sensing.lidar):
        return None
    base = scenario.sensing.lidar_settings()
    given = {
        'beams': p['lidar_beams'] if p['lidar_beams'] > 0 else base.beams,
        'range_max': p['lidar_range'] if p['lidar_range'] > 0.0 else base.range_max,
        'rate': p['lidar_rate'] if p['lidar_rate'] > 0.0 else base.rate,
        'noise': p['lidar_noise'] if p['lidar_noise'] >= 0.0 else base.noise,
        'dropout': p['lidar_dropout'] if p['lidar_dropout'] >= 0.0 else base.dropout,
        'seed': p['lidar_seed'] if p['lidar_seed'] >= 0 else base.seed,
    }
    return replace(base, **given)


class ScanPublisher:
    """Every hosted vehicle's scan publisher (``links``: their names and body frames), a
    scan each time sim time reaches the next scan of ``settings.rate``."""

    def __init__(self, node: Any, links: Sequence[Any], world: Any, settings: LidarSettings):
        self.world = world
        self.settings = settings
        self.period_ns = round(1e9 / settings.rate)
        self.next_ns = 0
        self.last_ns = -1  # the stamp of the scans last published
        self.published = 0
        self.publishers = []
        self.messages = []
        for link in links:
            prefix = f'{link.name}/' if link.name else ''
            pub = node.create_publisher(LaserScan, prefix + topics.SCAN, qos.STREAM)
            self.publishers.append(pub)
            msg = LaserScan()
            msg.header.frame_id = self.laser_frame(link)
            msg.angle_min = settings.angle_min
            msg.angle_increment = settings.angle_increment
            msg.angle_max = settings.angle_min + settings.angle_increment * (settings.beams - 1)
            msg.scan_time = 1.0 / settings.rate
            msg.range_min, msg.range_max = settings.range_min, settings.range_max
            self.messages.append(msg)

    @staticmethod
    def laser_frame(link: Any) -> str:
        """The vehicle's laser frame: beside its base_link ('uav1/base_link' -> 'uav1/laser')."""
        head = link.body_frame.rpartition('/')[0]
        return f'{head}/{topics.LASER_FRAME}' if head else topics.LASER_FRAME

    def publish(self, stamp_ns: int, vectors: Sequence[Sequence[float]]) -> None:
        """The scans due at ``stamp_ns`` (one per vehicle), from each state vector; the
        same scans again when the period is republished (t_0 while the simulator waits at
        its start gate, for the subscribers that came since)."""
        if stamp_ns == self.last_ns:
            for pub, msg in zip(self.publishers, self.messages, strict=True):
                pub.publish(msg)
            return
        if stamp_ns < self.next_ns:
            return
        self.last_ns = stamp_ns
        self.next_ns = (stamp_ns // self.period_ns + 1) * self.period_ns
        t = stamp_ns * 1e-9
        for pub, msg, s in zip(self.publishers, self.messages, vectors, strict=True):
            yaw = heading(*s[6:10])
            scan = scan_world(self.world, self.settings, s[0:3], yaw, t)
            stamp_time(stamp_ns, msg.header.stamp)
            msg.ranges = scan.ranges.astype(np.float32).tolist()
            pub.publish(msg)
        self.published += 1


def laser_transforms(links: Sequence[Any], stamp_ns: int, identity: Any) -> list[Any]:
    """base_link -> laser of every vehicle, the identity, for /tf_static."""
    return [identity(link.body_frame, ScanPublisher.laser_frame(link), stamp_ns) for link in links]
