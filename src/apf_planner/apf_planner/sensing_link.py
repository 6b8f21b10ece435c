"""The planner node's sensing loop on the graph (``sensing: {mode: lidar}``): the
simulator's ``scan`` (sensor_msgs/LaserScan, frame ``laser``, level at the vehicle's
position, its beams from the heading) with the vehicle's pose of the same stamp from
``quad/odom`` update the map built in flight (:class:`apf_planner.sensed.SensedPlanner`),
which goes out on ``planner/map`` (nav_msgs/OccupancyGrid, transient local) when it
changed; a scan that finds the plan blocked asks the node for a replan.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import LaserScan

from apf_common import qos, topics
from apf_common.node_main import WARN_THROTTLE_S
from apf_planner.mapping import MappingSettings
from apf_planner.sensed import SensedPlanner
from apf_world.lidar import Scan, heading
from apf_world.map_messages import MAP_QOS, occupancy_grid_message
from apf_world.occupancy import OccupancyMap
from apf_world.scenario import DEFAULT_VEHICLE_RADIUS, Scenario

POSES_KEPT = 200  # odometry poses kept by stamp for the scans to come (2 s at 100 Hz)
MAX_BEAMS = 100_000  # a scan with more ranges is refused (anyone can publish one)


class SensingLink:
    """The scan subscription, the poses it is matched with, the map's publisher and the
    :class:`SensedPlanner` of ``scenario`` (the vehicle's, as its planner sees it);
    ``on_blocked(reason)``: the node's replan."""

    def __init__(
        self, node: Any, scenario: Scenario, on_blocked: Callable[[str], None], **planner: Any
    ) -> None:
        sensing = scenario.sensing
        mapping = MappingSettings(unknown_is_free=sensing.unknown == 'free')
        self.sensed = SensedPlanner(
            scenario, None, 1.0 / sensing.rate, mapping=mapping,
            vehicle_radius=DEFAULT_VEHICLE_RADIUS, **planner,
        )  # fmt: skip
        self.node = node
        self.on_blocked = on_blocked
        self.poses: OrderedDict[int, tuple[float, float, float]] = OrderedDict()
        self.scans = self.refused = 0
        self._published_version = -1
        node.create_subscription(LaserScan, topics.SCAN, self.on_scan, qos.STREAM)
        self.map_pub = node.create_publisher(OccupancyGrid, topics.PLANNER_MAP, MAP_QOS)

    def odometry(self, sample: Any) -> None:
        """A pose of the vehicle (an OdometrySample), kept by its stamp."""
        yaw = heading(*sample.orientation)
        self.poses[sample.stamp_ns] = (sample.position[0], sample.position[1], yaw)
        while len(self.poses) > POSES_KEPT:
            self.poses.popitem(last=False)

    def pose_at(self, stamp_ns: int) -> tuple[float, float, float] | None:
        """The pose stamped ``stamp_ns`` (the simulator stamps a scan with its odometry's
        stamp), else the latest before it; None: none."""
        if stamp_ns in self.poses:
            return self.poses[stamp_ns]
        before = [s for s in self.poses if s <= stamp_ns]
        return self.poses[before[-1]] if before else None

    def on_scan(self, msg: LaserScan) -> None:
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        pose = self.pose_at(stamp_ns)
        ranges = np.asarray(msg.ranges, dtype=float)
        if pose is None or not 0 < len(ranges) <= MAX_BEAMS or not msg.range_max > 0.0:
            self.refused += 1
            self.node.get_logger().warning(
                f'scan stamped {stamp_ns * 1e-9:.3f} s ignored: no pose of that time, or '
                f'not a scan ({self.refused} ignored so far)',
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            return
        angles = msg.angle_min + msg.angle_increment * np.arange(len(ranges))
        # REP 117: beyond range_max is no return; below range_min, or not a number, none.
        ranges = np.where(ranges > msg.range_max, np.inf, ranges)
        ranges = np.where(ranges < msg.range_min, np.nan, ranges)
        x, y, yaw = pose
        scan = Scan(stamp_ns * 1e-9, np.array([x, y]), yaw, angles, ranges, float(msg.range_max))
        _, blocked = self.sensed.observe(scan, np.array([x, y]))
        self.scans += 1
        if self.sensed.grid.version != self._published_version:
            self._published_version = self.sensed.grid.version
            grid = self.sensed.grid
            built = OccupancyMap(grid.cells(), grid.settings.resolution, grid.origin, True)
            self.map_pub.publish(occupancy_grid_message(built, stamp_ns))
        if blocked:
            self.on_blocked(f'plan blocked on the map, scan {self.scans}')
