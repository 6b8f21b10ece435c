"""``<name>/world/obstacles`` of a fleet: the world as each vehicle sees it, as markers.

Vehicle ``name``'s message holds the markers of ``scenario.for_vehicle(name).obstacles``
at their current positions (docs/simulator.md, 'Fleet'): the world's obstacles (ids
0..M-1, as ``world/obstacles``) and then every other vehicle in fleet order, a CYLINDER
(ns ``obstacles``, id = its index in that order, text = its name, diameter = twice its
collision radius, centred on it) with an ARROW of its world-frame x, y velocity (ns
``obstacle_velocities``, same id). So a vehicle's planner, controller and monitor read
the others as moving circle obstacles.

N vehicles make N (M + N - 1) markers a period: they are built once and refilled in
place. Vehicle j has the id ``M + j - 1`` in the worlds of the vehicles listed before it
and ``M + j`` in those of the vehicles after it, so two markers (and two arrows) per
vehicle serve every world, and a period refills 4 N markers, not 2 N (N - 1).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from visualization_msgs.msg import Marker, MarkerArray

from apf_world.markers import OBSTACLES_NS, obstacle_marker, obstacle_markers, velocity_marker
from apf_world.scenario import Obstacle, Scenario

VEHICLE_COLOR = (0.1, 0.4, 0.9, 0.8)  # the other vehicles in a vehicle's world


class FleetWorldMarkers:
    """One MarkerArray per vehicle of ``scenario`` (a fleet), refilled by :meth:`update`.

    ``radii``: each vehicle's collision radius (m), in fleet order.
    """

    def __init__(self, scenario: Scenario, radii: Sequence[float], height: float) -> None:
        self.names = tuple(v.name for v in scenario.vehicles)
        self.radii = tuple(float(r) for r in radii)
        self.height = float(height)
        # Shared by every marker built here: refilling it stamps them all.
        self.stamp = Time()
        # (vehicle index, marker id) -> its cylinder and its velocity arrow
        self._vehicle_markers: dict[tuple[int, int], tuple[Marker, Marker]] = {}
        self._others: list[list[tuple[Marker, Marker]]] = []
        for name in self.names:
            world = scenario.for_vehicle(name)
            mine = []
            for index, obstacle in enumerate(world.obstacles):
                if obstacle.vehicle:
                    mine.append(self._markers_of(self.names.index(obstacle.name), index))
            self._others.append(mine)
        self.arrays = [MarkerArray() for _ in self.names]
        self.set_world(self._world_markers(scenario.obstacles))

    def _markers_of(self, j: int, marker_id: int) -> tuple[Marker, Marker]:
        key = (j, marker_id)
        if key not in self._vehicle_markers:
            r = self.radii[j]
            circle = Obstacle(self.names[j], 0.0, center=np.zeros(2), radius=r, vehicle=True)
            cylinder = obstacle_marker(
                circle, marker_id, 2.0 * r, stamp=self.stamp, circle_rgba=VEHICLE_COLOR
            )
            arrow = velocity_marker(circle, marker_id, 0.0, stamp=self.stamp)
            self._vehicle_markers[key] = (cylinder, arrow)
        return self._vehicle_markers[key]

    def _world_markers(self, obstacles: Sequence[Obstacle]) -> list[Marker]:
        """The world's obstacles, stamped with :attr:`stamp` (a static world's, once)."""
        markers = obstacle_markers(obstacles, self.height, 0).markers
        for marker in markers:
            marker.header.stamp = self.stamp
        return markers

    def set_world(self, markers: Sequence[Marker]) -> None:
        """The world's own markers (shapes, then velocity arrows, as ``world/obstacles``
        has them) for every vehicle's array: called each period when obstacles move."""
        shapes = [m for m in markers if m.ns == OBSTACLES_NS]
        arrows = [m for m in markers if m.ns != OBSTACLES_NS]
        for array, others in zip(self.arrays, self._others, strict=True):
            array.markers = shapes + [c for c, _ in others] + arrows + [a for _, a in others]

    def update(self, stamp_ns: int, vectors: Sequence[Sequence[float]]) -> None:
        """Stamp every marker ``stamp_ns`` and move each vehicle's markers to its state
        (``vectors``: the fleet's flat states, x y z vx vy vz first)."""
        self.stamp.sec, self.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        for (j, _), (cylinder, arrow) in self._vehicle_markers.items():
            x, y, z, vx, vy = vectors[j][0:5]
            p = cylinder.pose.position
            p.x, p.y, p.z = x, y, z
            a, b = arrow.points
            a.x, a.y, a.z = x, y, z
            b.x, b.y, b.z = x + vx, y + vy, z
