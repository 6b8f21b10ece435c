"""``<name>/world/obstacles`` of a fleet: the world as each vehicle sees it, as markers.

Vehicle ``name``'s message holds the markers of ``scenario.for_vehicle(name).obstacles``
at their current positions (docs/simulator.md, 'Fleet'): the world's obstacles (ids
0..M-1, as ``world/obstacles``) and then every other vehicle in fleet order, a CYLINDER
(ns ``obstacles``, id = its index in that order, text = its name, diameter = twice its
collision radius, centred on it) with an ARROW of its world-frame x, y velocity (ns
``obstacle_velocities``, same id). So a vehicle's planner, controller and monitor read
the others as moving circle obstacles.

N vehicles make N (M + 2 N - 2) markers a period. They are built once and refilled in
place: vehicle j has the id ``M + j - 1`` in the worlds of the vehicles listed before it
and ``M + j`` in those after it, so two cylinders and two arrows per vehicle serve every
world. And the messages are serialized once: rclpy's conversion of a Marker at publish
time costs more than everything else a period does, so each world is kept as its CDR
bytes, and a period writes the numbers that change (stamps, positions, velocities) at
their byte offsets, found once by serializing the world with a distinct sentinel in each
of those numbers (:meth:`FleetWorldMarkers.serialized`; the messages themselves stay
current too, :attr:`FleetWorldMarkers.arrays`).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.serialization import serialize_message
from visualization_msgs.msg import Marker, MarkerArray

from apf_world.markers import OBSTACLES_NS, obstacle_marker, obstacle_markers, velocity_marker
from apf_world.scenario import Obstacle, Scenario

VEHICLE_COLOR = (0.1, 0.4, 0.9, 0.8)  # the other vehicles in a vehicle's world
CDR_LE = b'\x00\x01'  # the encapsulation of little-endian CDR, as numpy writes floats
# Sentinels: doubles no marker has (distinct for up to 2^40 numbers), and a stamp.
SENTINEL_BASE = -1.0e300
SENTINEL_STAMP = struct.pack('<iI', 0x5EA1_C0DE, 987_654_321)


def _doubles(marker: Marker) -> list[tuple[object, str]]:
    """The (object, attribute) pairs of a marker's numbers that move: a cylinder's centre,
    a line strip's or an arrow's points."""
    if marker.type == Marker.CYLINDER:
        p = marker.pose.position
        return [(p, 'x'), (p, 'y'), (p, 'z')]
    return [(q, a) for q in marker.points for a in ('x', 'y', 'z')]


class FleetWorldMarkers:
    """One MarkerArray per vehicle of ``scenario`` (a fleet), refilled by :meth:`update`.

    ``radii``: each vehicle's collision radius (m), in fleet order; ``moving``: whether the
    world's obstacles move (then :meth:`set_world` gives their markers every period).
    """

    def __init__(
        self, scenario: Scenario, radii: Sequence[float], height: float, moving: bool = False
    ) -> None:
        self.names = tuple(v.name for v in scenario.vehicles)
        self.radii = tuple(float(r) for r in radii)
        self.height = float(height)
        self.moving = moving
        # Shared by every marker here: refilling it stamps them all.
        self.stamp = Time()
        # (vehicle index, marker id) -> its cylinder and its velocity arrow
        self._vehicle_markers: dict[tuple[int, int], tuple[Marker, Marker]] = {}
        others: list[list[tuple[Marker, Marker]]] = []
        for name in self.names:
            world = scenario.for_vehicle(name)
            others.append(
                [
                    self._markers_of(self.names.index(o.name), index)
                    for index, o in enumerate(world.obstacles)
                    if o.vehicle
                ]
            )
        # The world's markers, the same objects in every vehicle's world.
        self._world = obstacle_markers(scenario.obstacles, self.height, 0).markers
        for marker in self._world:
            marker.header.stamp = self.stamp
        shapes = [m for m in self._world if m.ns == OBSTACLES_NS]
        arrows = [m for m in self._world if m.ns != OBSTACLES_NS]
        self.arrays = [
            MarkerArray(markers=shapes + [c for c, _ in mine] + arrows + [a for _, a in mine])
            for mine in others
        ]
        # The numbers a period changes, in the order of :attr:`_values`: each vehicle
        # marker pair's 9, then (moving world) each world marker's.
        self._slots = [
            slot
            for cylinder, arrow in self._vehicle_markers.values()
            for slot in _doubles(cylinder) + _doubles(arrow)
        ]
        if moving:
            self._slots += [slot for m in self._world for slot in _doubles(m)]
        self._values = np.zeros(len(self._slots))
        self._templates = self._make_templates()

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

    def _make_templates(self) -> list[tuple[bytearray, np.ndarray, np.ndarray]] | None:
        """Per world: its bytes, and where (byte offsets) each changing number goes and
        which byte of (values, stamp) it takes; None when a sentinel is not found once
        (then :meth:`serialized` gives the messages)."""
        for k, (obj, attr) in enumerate(self._slots):
            setattr(obj, attr, SENTINEL_BASE * (1.0 + k * 2.0**-40))
        sec, nanosec = struct.unpack('<iI', SENTINEL_STAMP)
        self.stamp.sec, self.stamp.nanosec = sec, nanosec
        index = {id(obj): [] for obj, _ in self._slots}
        for k, (obj, _) in enumerate(self._slots):
            index[id(obj)].append(k)
        stamp_source = 8 * len(self._slots) + np.arange(8)
        templates = []
        try:
            for array in self.arrays:
                data = serialize_message(array)
                if data[:2] != CDR_LE:
                    return None
                dst, src = [], []
                wanted = [k for m in array.markers for k in self._slot_indices(m, index)]
                for k in wanted:
                    pattern = struct.pack('<d', SENTINEL_BASE * (1.0 + k * 2.0**-40))
                    at = data.find(pattern)
                    if at < 0 or data.find(pattern, at + 1) >= 0:
                        return None
                    dst.append(at + np.arange(8))
                    src.append(8 * k + np.arange(8))
                stamps = _find_all(data, SENTINEL_STAMP)
                if len(stamps) != len(array.markers):
                    return None
                dst += [at + np.arange(8) for at in stamps]
                src += [stamp_source] * len(stamps)
                templates.append(
                    (bytearray(data), np.concatenate(dst or [[]]), np.concatenate(src or [[]]))
                )
        finally:
            for obj, attr in self._slots:
                setattr(obj, attr, 0.0)
            self.stamp.sec = self.stamp.nanosec = 0
        return [(buf, dst.astype(np.intp), src.astype(np.intp)) for buf, dst, src in templates]

    @staticmethod
    def _slot_indices(marker: Marker, index: dict[int, list[int]]) -> list[int]:
        if marker.type == Marker.CYLINDER:
            return index.get(id(marker.pose.position), [])
        return [k for q in marker.points for k in index.get(id(q), [])]

    def set_world(self, markers: Sequence[Marker]) -> None:
        """The world's obstacles now, from the markers of ``world/obstacles`` (the same
        obstacles in the same order): copied into this world's markers."""
        for own, new in zip(self._world, markers, strict=True):
            if own.type == Marker.CYLINDER:
                p, q = own.pose.position, new.pose.position
                p.x, p.y, p.z = q.x, q.y, q.z
            else:
                for p, q in zip(own.points, new.points, strict=True):
                    p.x, p.y, p.z = q.x, q.y, q.z

    def update(self, stamp_ns: int, vectors: Sequence[Sequence[float]]) -> None:
        """Stamp every marker ``stamp_ns`` and move each vehicle's markers to its state
        (``vectors``: the fleet's flat states, x y z vx vy vz first)."""
        self.stamp.sec, self.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        values = []
        for (j, _), (cylinder, arrow) in self._vehicle_markers.items():
            x, y, z, vx, vy = vectors[j][0:5]
            p = cylinder.pose.position
            p.x, p.y, p.z = x, y, z
            a, b = arrow.points
            a.x, a.y, a.z = x, y, z
            b.x, b.y, b.z = x + vx, y + vy, z
            values += (x, y, z, x, y, z, x + vx, y + vy, z)
        if self.moving:
            values += [getattr(obj, attr) for obj, attr in self._slots[len(values) :]]
        self._values[:] = values

    def serialized(self) -> list[bytes | MarkerArray]:
        """Every vehicle's world as of the last :meth:`update`, ready to publish: its CDR
        bytes, patched (or the message, where no template could be made)."""
        if self._templates is None:
            return list(self.arrays)
        source = np.concatenate(
            [self._values.view(np.uint8), np.frombuffer(self._stamp_bytes(), np.uint8)]
        )
        out = []
        for buf, dst, src in self._templates:
            np.frombuffer(buf, np.uint8)[dst] = source[src]
            out.append(bytes(buf))
        return out

    def _stamp_bytes(self) -> bytes:
        return struct.pack('<iI', self.stamp.sec, self.stamp.nanosec)


def _find_all(data: bytes, pattern: bytes) -> list[int]:
    out, at = [], data.find(pattern)
    while at >= 0:
        out.append(at)
        at = data.find(pattern, at + 1)
    return out
