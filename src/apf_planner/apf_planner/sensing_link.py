"""The planner node's sensing loop on the graph (``sensing: {mode: lidar}``): the
simulator's ``scan`` (sensor_msgs/LaserScan, frame ``laser``, level at the vehicle's
position, its beams from the heading) with the vehicle's pose of the same stamp from
``quad/odom`` update the map built in flight (:class:`apf_planner.sensed.SensedPlanner`),
which goes out on ``planner/map`` (nav_msgs/OccupancyGrid, transient local) when it
changed; a scan that finds the plan blocked asks the node for a replan.

Scans are taken in stamp order, each once the odometry of its stamp has come (the pose
it was taken from; one writer's odometry arrives in order), and none stamped after the
time ``hold()`` gives: under replan_sync a check at input time ``t_i`` plans on the map of
exactly the scans stamped up to ``t_i`` and waits for them (:meth:`SensingLink.complete`),
as the cores' lockstep does, whatever arrived first.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import LaserScan

from apf_common import qos, topics
from apf_common.contracts.replan_sync import PeriodicStream
from apf_common.node_main import WARN_THROTTLE_S
from apf_planner.mapping import MappingSettings
from apf_planner.sensed import SensedPlanner
from apf_world.lidar import heading, scan_of_message
from apf_world.map_messages import MAP_QOS, occupancy_grid_message
from apf_world.occupancy import OccupancyMap
from apf_world.scenario import DEFAULT_VEHICLE_RADIUS, Scenario

POSES_KEPT = 200  # odometry poses kept by stamp for the scans to come (2 s at 100 Hz)
MAX_BEAMS = 100_000  # a scan with more ranges is refused (anyone can publish one)
SCANS_KEPT = 100  # scans waiting for their pose or a check; more are refused


def scan_period_mismatch(scan_time: float, period_ns: int) -> str | None:
    """The line to log when a scan says it comes every ``scan_time`` s (LaserScan's
    ``scan_time``; 0: not said) and the scenario's ``sensing.rate`` gives ``period_ns``:
    a replan check waits for scans of the scenario's period, which then never all come.
    None when they agree (to a microsecond) or the scan does not say."""
    if not scan_time > 0.0 or abs(scan_time * 1e9 - period_ns) <= 1e3:
        return None
    return (
        f"scans come every {scan_time:.6g} s, the scenario's sensing.rate every "
        f'{period_ns * 1e-9:.6g} s: replan checks wait for scans that do not come; give the '
        "simulator's lidar_rate the scenario's rate (or 0)"
    )


class SensingLink:
    """The scan subscription, the poses it is matched with, the map's publisher and the
    :class:`SensedPlanner` of ``scenario`` (the vehicle's, as its planner sees it);
    ``on_blocked(reason)``: the node's replan; ``hold()``: the latest stamp a scan may be
    taken at now (None: any); ``on_taken()``: scans were taken (a check may be ready)."""

    def __init__(
        self,
        node: Any,
        scenario: Scenario,
        on_blocked: Callable[[str], None],
        hold: Callable[[], int | None] = lambda: None,
        on_taken: Callable[[], None] = lambda: None,
        **planner: Any,
    ) -> None:
        sensing = scenario.sensing
        mapping = MappingSettings(unknown_is_free=sensing.unknown == 'free')
        self.sensed = SensedPlanner(
            scenario, None, 1.0 / sensing.rate, mapping=mapping,
            vehicle_radius=DEFAULT_VEHICLE_RADIUS, **planner,
        )  # fmt: skip
        self.node = node
        self.on_blocked = on_blocked
        self.hold = hold
        self.on_taken = on_taken
        self.poses: OrderedDict[int, tuple[float, float, float]] = OrderedDict()
        self.odom_ns = -1  # the latest odometry's stamp
        self.period_ns = round(1e9 / sensing.rate)
        self.waiting: PeriodicStream[tuple[int, Any]] = PeriodicStream(self.period_ns, SCANS_KEPT)
        self.scans = self.refused = 0
        self._published_version = -1
        self._blocked_plan: Any = None  # the plan a scan last found blocked
        node.create_subscription(LaserScan, topics.SCAN, self.on_scan, qos.STREAM)
        self.map_pub = node.create_publisher(OccupancyGrid, topics.PLANNER_MAP, MAP_QOS)

    def odometry(self, sample: Any) -> None:
        """A pose of the vehicle (an OdometrySample), kept by its stamp; the scans it
        gives the pose of are taken."""
        yaw = heading(*sample.orientation)
        self.poses[sample.stamp_ns] = (sample.position[0], sample.position[1], yaw)
        while len(self.poses) > POSES_KEPT:
            self.poses.popitem(last=False)
        self.odom_ns = max(self.odom_ns, sample.stamp_ns)
        self.release()

    def pose_at(self, stamp_ns: int) -> tuple[float, float, float] | None:
        """The pose stamped ``stamp_ns`` (the simulator stamps a scan with its odometry's
        stamp), else the latest before it; None: none."""
        if stamp_ns in self.poses:
            return self.poses[stamp_ns]
        before = [s for s in self.poses if s <= stamp_ns]
        return self.poses[before[-1]] if before else None

    def complete(self, t_ns: int) -> bool:
        """Every scan stamped up to ``t_ns`` has come and is in the map."""
        return self.waiting.complete(t_ns) and not any(s <= t_ns for s in self.waiting.items)

    def release(self) -> None:
        """Take the waiting scans whose pose has come, up to ``hold()``, in stamp order."""
        held = self.hold()
        up_to = self.odom_ns if held is None else min(self.odom_ns, held)
        taken = self.waiting.take(up_to)
        for stamp_ns, msg in taken:
            self.take(stamp_ns, msg)
        if taken:
            self.on_taken()

    def refuse(self, stamp_ns: int, why: str) -> None:
        self.refused += 1
        self.node.get_logger().warning(
            f'scan stamped {stamp_ns * 1e-9:.3f} s ignored: {why} ({self.refused} ignored so far)',
            throttle_duration_sec=WARN_THROTTLE_S,
        )

    def on_scan(self, msg: LaserScan) -> None:
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if stamp_ns == self.waiting.latest_ns:
            return  # the same again (the simulator republishes t_0 at its start gate)
        mismatch = scan_period_mismatch(msg.scan_time, self.period_ns)
        if mismatch is not None:
            self.node.get_logger().error(mismatch, throttle_duration_sec=WARN_THROTTLE_S)
        if not 0 < len(msg.ranges) <= MAX_BEAMS or not msg.range_max > 0.0:
            self.refuse(stamp_ns, 'not a scan')
        elif not self.waiting.put(stamp_ns, (stamp_ns, msg)):
            self.refuse(stamp_ns, 'a repeat, older than one taken, or too many waiting')
        else:
            self.release()

    def take(self, stamp_ns: int, msg: LaserScan) -> None:
        """One scan into the map (with the pose of its stamp); the map published when it
        changed; a replan asked for when the scan finds the plan blocked."""
        pose = self.pose_at(stamp_ns)
        if pose is None:
            self.refuse(stamp_ns, 'no pose of that time')
            return
        x, y, yaw = pose
        scan = scan_of_message(msg, x, y, yaw)
        _, blocked = self.sensed.observe(scan, np.array([x, y]))
        self.scans += 1
        if self.sensed.grid.version != self._published_version:
            self._published_version = self.sensed.grid.version
            grid = self.sensed.grid
            built = OccupancyMap(grid.cells(), grid.settings.resolution, grid.origin, True)
            self.map_pub.publish(occupancy_grid_message(built, stamp_ns))
        # Once per plan: under replan_sync the replan waits for the check, and the scans
        # until then find the same plan blocked.
        if blocked and self.sensed.current is not self._blocked_plan:
            self._blocked_plan = self.sensed.current
            self.on_blocked(f'plan blocked on the map, scan {self.scans}')
