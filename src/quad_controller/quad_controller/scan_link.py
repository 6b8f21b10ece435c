"""The controller node on its vehicle's scans (``sensing: {mode: lidar}``): the reactive
layer is handed the nearest returns of the last scan (:func:`apf_world.lidar.nearest_returns`,
as the cores' lockstep hands them), with the other vehicles of ``world/obstacles``, in
place of the world's obstacles.

A scan is taken at the first control step at or after its stamp, from the pose of that
step (the simulator stamps a scan with its period's odometry: in lockstep the step of the
scan's own stamp). Under replan_sync the odometry stamped ``t`` waits for every scan
stamped up to ``t`` (:meth:`ScanLink.ready`), as it waits for the world stamped ``t``, so
the returns a step acts on are those of its time, whatever arrived first.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sensor_msgs.msg import LaserScan

from apf_common import qos, topics
from apf_common.contracts.replan_sync import PeriodicStream
from apf_common.node_main import WARN_THROTTLE_S
from apf_world.lidar import heading, nearest_returns, scan_of_message
from apf_world.scenario import Obstacle, Scenario

SCANS_KEPT = 100  # scans waiting for their control step; more are refused
MAX_BEAMS = 100_000  # a scan with more ranges is refused (anyone can publish one)


class ScanLink:
    """The ``scan`` subscription of a controller whose reactive layer acts on the scans,
    for the vehicle of ``told`` (its scenario as told: the scans' rate and RFC, the other
    vehicles); ``on_scan()``: a scan came (held odometry may be answered now)."""

    def __init__(self, node: Any, told: Scenario, on_scan: Callable[[], None]) -> None:
        self.node = node
        self.gain = told.planner.repulsive_gain
        self.on_scan_cb = on_scan
        period_ns = round(1e9 / told.sensing.rate)
        self.waiting: PeriodicStream[Any] = PeriodicStream(period_ns, SCANS_KEPT)
        self.returns: tuple[Obstacle, ...] = ()
        self.told = frozenset(o.name for o in told.obstacles)
        # world/obstacles' other vehicles and its stamp (they move from it).
        self.vehicles: tuple[float, tuple[Obstacle, ...]] = (0.0, told.obstacles)
        self.taken = self.refused = 0
        node.create_subscription(LaserScan, topics.SCAN, self.on_scan, qos.STREAM)

    def on_scan(self, msg: LaserScan) -> None:
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if stamp_ns == self.waiting.latest_ns:
            return  # the same again (the simulator republishes t_0 at its start gate)
        scan = 0 < len(msg.ranges) <= MAX_BEAMS and msg.range_max > 0.0
        if scan and self.waiting.put(stamp_ns, msg):
            self.on_scan_cb()
            return
        self.refused += 1
        self.node.get_logger().warning(
            f'scan stamped {stamp_ns * 1e-9:.3f} s ignored: not a scan, a repeat, older than '
            f'one taken, or too many waiting ({self.refused} ignored so far)',
            throttle_duration_sec=WARN_THROTTLE_S,
        )

    def with_vehicles(
        self, stamp: float, obstacles: tuple[Obstacle, ...]
    ) -> tuple[float, tuple[Obstacle, ...]]:
        """A ``world/obstacles`` message stamped ``stamp``: of its ``obstacles`` the other
        vehicles kept; the reactive layer's obstacles (:meth:`obstacles`)."""
        self.vehicles = (stamp, tuple(o for o in obstacles if o.name in self.told))
        return self.obstacles()

    def step(self, odometry: Any, hand: Callable[..., None]) -> None:
        """The control step of ``odometry`` (an OdometrySample): when a scan came since the
        last, ``hand(stamp, obstacles)`` the reactive layer its returns."""
        if self.take(odometry.stamp_ns, odometry.position, odometry.orientation):
            hand(*self.obstacles())

    def obstacles(self) -> tuple[float, tuple[Obstacle, ...]]:
        """The reactive layer's obstacles: the other vehicles, stamped as they came, and
        the last scan's returns (static)."""
        stamp, vehicles = self.vehicles
        return stamp, vehicles + self.returns

    def ready(self, stamp_ns: int) -> bool:
        """Every scan stamped up to ``stamp_ns`` has come."""
        return self.waiting.complete(stamp_ns)

    def take(self, stamp_ns: int, position: Any, orientation: Any) -> bool:
        """The control step at ``stamp_ns`` with the vehicle's ``position`` and
        ``orientation`` (x, y, z, w): the last scan stamped up to it, if one came since
        the last step, gives the returns; True when they changed."""
        scans = self.waiting.take(stamp_ns)
        if not scans:
            return False
        yaw = heading(*orientation)
        scan = scan_of_message(scans[-1], float(position[0]), float(position[1]), yaw)
        self.returns = nearest_returns(scan, self.gain)
        self.taken += len(scans)
        return True
