"""The obstacles of a stream of ``world/obstacles`` messages, read from their bytes, with
what one message shares with the one before read once.

A fleet's ``<name>/world/obstacles`` comes every period with the same markers, only their
stamps and the other vehicles' positions and velocities changed (docs/simulator.md,
'Fleet'). :class:`WorldReader` gives for each message's CDR bytes what
``world_obstacles(read_marker_array(data))`` and ``markers_stamp`` give, the same numbers
to the bit. When a message has the length of the one before and differs from it only in
the markers' stamps, positions and points (each marker's
:class:`~apf_world.marker_cdr.MarkerLayout`) and in bytes no obstacle depends on (the
alignment's padding, which the serializer need not write the same each time, the
colours, ...), only those numbers are read again, and only the obstacles whose markers
(or arrows) they belong to are made again. Any other difference (a marker more, a name,
a scale, a type) reads the message from the start, and bytes that are no MarkerArray's
raise :class:`~apf_world.marker_cdr.MarkerDecodeError` as :func:`read_marker_array`
does (the reader keeps what it had).
"""

from __future__ import annotations

import struct
from dataclasses import replace

import numpy as np
from visualization_msgs.msg import Marker, MarkerArray

from apf_common.limits import MAX_OBSTACLE_SPEED
from apf_world.marker_cdr import (
    ENCAPSULATIONS,
    MarkerLayout,
    MarkerView,
    Vector,
    read_marker_array,
)
from apf_world.markers import (
    OBSTACLES_NS,
    VELOCITIES_NS,
    arrow_velocity,
    markers_stamp,
    world_obstacle,
    world_obstacles,
    world_velocities,
)
from apf_world.scenario import Obstacle

# What a byte of a message is to the reader: one it must read the message again for,
# a stamp's, a marker's geometry, or one the obstacles do not depend on.
STRUCTURE, STAMP, GEOMETRY, UNREAD = 0, 1, 2, 3
# What a marker is to the reader: a circle obstacle, the two-point arrow (the last of its
# id) that gives an obstacle's velocity, such an arrow of another number of points, or a
# marker read one by one.
OTHER, CIRCLE, ARROW, LAST_ARROW = 0, 1, 2, 3


class WorldReader:
    """Reads ``world/obstacles`` bytes one message after the other (module docstring).

    ``full_reads`` and ``partial_reads`` count the messages read from the start and
    those read from their changed numbers only.
    """

    def __init__(self) -> None:
        self.full_reads = 0
        self.partial_reads = 0
        self._bytes: np.ndarray | None = None
        self._kind = np.zeros(0, np.uint8)  # per byte: STRUCTURE, STAMP, GEOMETRY, UNREAD
        self._owner = np.zeros(0, np.intp)  # per byte: the index of its marker
        self._markers: list[MarkerView] = []
        self._layouts: list[MarkerLayout] = []
        self._role = np.zeros(0, np.uint8)  # per marker: OTHER, CIRCLE or ARROW
        self._velocities: dict[int, np.ndarray | None] = {}
        self._shapes: dict[int, list[int]] = {}  # id -> the indices of its obstacle markers
        self._obstacles: list[Obstacle | None] = []
        self._stamp_at: int | None = None  # the first obstacle marker's stamp
        self._order = '<'

    def read(self, data: bytes | MarkerArray) -> tuple[float | None, tuple[Obstacle, ...]]:
        """(the stamp in sim s of ``data``, None for a message without an obstacle
        marker; its obstacles). A message given as a MarkerArray is read as it is."""
        if isinstance(data, MarkerArray):
            return markers_stamp(data), world_obstacles(data)
        data = bytes(data)  # the same object when it is bytes: kept, never copied
        new = np.frombuffer(data, np.uint8)
        old = self._bytes
        partial = False
        if old is not None and len(new) == len(old):
            changed = np.flatnonzero(new != old)
            kinds = self._kind[changed]
            partial = not np.any(kinds == STRUCTURE)
        if partial:
            self._reread(data, np.unique(self._owner[changed[kinds == GEOMETRY]]))
            self.partial_reads += 1
        else:
            self._read_all(data)
            self.full_reads += 1
        self._bytes = new
        stamp = None
        if self._stamp_at is not None:
            sec, nanosec = struct.unpack_from(self._order + 'iI', data, self._stamp_at)
            stamp = sec + nanosec * 1e-9
        return stamp, tuple([o for o in self._obstacles if o is not None])

    def _read_all(self, data: bytes) -> None:
        layouts: list[MarkerLayout] = []
        unread: list[tuple[int, int]] = []
        view = read_marker_array(data, layouts, unread)  # raises before anything is kept
        size = len(data)
        kind = np.zeros(size, np.uint8)
        owner = np.zeros(size, np.intp)
        for start, end in unread:
            kind[start:end] = UNREAD
        ends = [layout.stamp_at for layout in layouts[1:]] + [size]
        for k, layout in enumerate(layouts):
            owner[layout.stamp_at : ends[k]] = k
            kind[layout.stamp_at : layout.stamp_at + 8] = STAMP
            kind[layout.position_at : layout.position_at + 24] = GEOMETRY
            kind[layout.points_at : layout.points_at + 24 * layout.points] = GEOMETRY
        markers = view.markers
        self._order = ENCAPSULATIONS[bytes(data[:2])]
        self._kind, self._owner = kind, owner
        self._markers, self._layouts = markers, layouts
        self._velocities = world_velocities(markers)
        self._obstacles = [world_obstacle(m, self._velocities) for m in markers]
        last_arrow = {
            m.id: k
            for k, m in enumerate(markers)
            if m.ns == VELOCITIES_NS and m.action == Marker.ADD
        }
        self._shapes = {}
        self._role = np.full(len(markers), OTHER, np.uint8)
        self._stamp_at = None
        for k, m in enumerate(markers):
            if m.ns == OBSTACLES_NS:
                self._shapes.setdefault(m.id, []).append(k)
                if self._stamp_at is None:
                    self._stamp_at = layouts[k].stamp_at
                if self._obstacles[k] is not None and m.type == Marker.CYLINDER:
                    self._role[k] = CIRCLE
            elif last_arrow.get(m.id) == k:
                self._role[k] = ARROW if len(m.points) == 2 else LAST_ARROW
        # Where each marker's position and first point are, in doubles from the payload.
        self._position = np.array([(lay.position_at - 4) // 8 for lay in layouts], np.intp)
        self._point = np.array([(lay.points_at - 4) // 8 for lay in layouts], np.intp)

    def _reread(self, data: bytes, changed: np.ndarray) -> None:
        """The markers ``changed`` (indices) with their new geometry, and the obstacles
        they (or their arrows) make, again: circles and two-point arrows from every
        changed one at once, other markers one by one."""
        f64 = np.frombuffer(data, self._order + 'f8', (len(data) - 4) // 8, 4).astype(
            float, copy=False
        )
        role = self._role[changed]
        dirty = set(changed[(role == CIRCLE) | (role == OTHER)].tolist())
        arrows = changed[role == ARROW]
        if arrows.size:
            at = self._point[arrows]
            v = np.stack((f64[at + 3] - f64[at], f64[at + 4] - f64[at + 1]), axis=1)
            fine = np.isfinite(v).all(axis=1) & ~(np.hypot(v[:, 0], v[:, 1]) > MAX_OBSTACLE_SPEED)
            for k, row, ok in zip(arrows.tolist(), v, fine.tolist(), strict=True):
                marker_id = self._markers[k].id
                self._velocities[marker_id] = row if ok else None
                dirty.update(self._shapes.get(marker_id, ()))
        for k in changed[role == LAST_ARROW].tolist():
            self._update_view(data, k)
            marker = self._markers[k]
            self._velocities[marker.id] = arrow_velocity(marker)
            dirty.update(self._shapes.get(marker.id, ()))
        ordered = sorted(dirty)
        circles = [k for k in ordered if self._role[k] == CIRCLE]
        if circles:
            at = self._position[circles]
            centers = np.stack((f64[at], f64[at + 1]), axis=1)
            for k, center in zip(circles, centers, strict=True):
                velocity = self._velocities.get(self._markers[k].id)
                self._obstacles[k] = replace(
                    self._obstacles[k], center=center,
                    velocity=np.zeros(2) if velocity is None else velocity,
                )  # fmt: skip
        for k in ordered:
            if self._role[k] == OTHER:
                self._update_view(data, k)
                self._obstacles[k] = world_obstacle(self._markers[k], self._velocities)

    def _update_view(self, data: bytes, k: int) -> None:
        """Marker ``k``'s view with the position and points ``data`` has."""
        triple = struct.Struct(self._order + 'ddd')
        marker, layout = self._markers[k], self._layouts[k]
        position = Vector(*triple.unpack_from(data, layout.position_at))
        points = [
            Vector(*triple.unpack_from(data, layout.points_at + 24 * i))
            for i in range(layout.points)
        ]
        self._markers[k] = replace(
            marker, pose=replace(marker.pose, position=position), points=points
        )
