"""Obstacles and walls to and from visualization_msgs markers (docs/interfaces.md).

- ``world/obstacles`` (simulator): one marker per obstacle, ``ns = "obstacles"``, ``id`` =
  index in the scenario, ``text`` = name. Circle: ``CYLINDER`` at the centre (z = half
  height), ``scale.x = scale.y`` = diameter, ``scale.z`` = height. Polygon: ``LINE_STRIP``,
  identity pose, ``points`` = the vertices, ``scale.x`` = line width. A moving obstacle has
  one more marker, ``ns = "obstacle_velocities"``, same ``id`` and ``text``: an ``ARROW``
  whose two ``points`` run from its centre (centroid) to where it is 1 s later at its
  velocity now, so ``points[1] - points[0]`` is the velocity (m/s, x and y).
- ``planner/markers`` (planner) draws the same obstacles (polygons at the flight altitude,
  closed) and the field's outline in the ``walls`` namespace.

Reading back: :func:`obstacles_from_markers` updates known obstacles (the planner follows
the simulator's moving obstacles); :func:`markers_to_obstacles` builds new ones and
collects wall points (the analysis, which has no scenario).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from visualization_msgs.msg import Marker, MarkerArray

from apf_common import topics
from apf_common.limits import MAX_OBSTACLE_SPEED
from apf_world.marker_cdr import MarkerArrayView
from apf_world.scenario import Obstacle
from apf_world.walls import wall_corners

OBSTACLES_NS = 'obstacles'
VELOCITIES_NS = 'obstacle_velocities'
VELOCITY_COLOR = (1.0, 0.5, 0.0, 0.9)
WALLS_NS = 'walls'
LINE_WIDTH = 0.05  # m
WORLD_COLOR = (0.5, 0.5, 0.5, 0.8)  # world/obstacles


def stamp_from_ns(nanoseconds: int) -> Time:
    sec, nanosec = divmod(int(nanoseconds), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def shape_marker(
    ns: str,
    marker_id: int,
    marker_type: int,
    rgba: Sequence[float],
    frame_id: str = topics.MAP_FRAME,
    stamp: Time | None = None,
) -> Marker:
    """An ADD marker with identity orientation, in ``frame_id``."""
    marker = Marker(ns=ns, id=marker_id, type=marker_type, action=Marker.ADD)
    marker.header.frame_id = frame_id
    if stamp is not None:
        marker.header.stamp = stamp
    marker.color.r, marker.color.g, marker.color.b, marker.color.a = rgba
    marker.pose.orientation.w = 1.0
    return marker


def obstacle_marker(
    obstacle: Obstacle,
    index: int,
    height: float,
    *,
    frame_id: str = topics.MAP_FRAME,
    stamp: Time | None = None,
    circle_rgba: Sequence[float] = WORLD_COLOR,
    polygon_rgba: Sequence[float] = WORLD_COLOR,
    polygon_z: float = 0.0,
    closed: bool = False,
) -> Marker:
    """One obstacle as a marker: a cylinder of ``height`` or the polygon's line strip (at
    ``polygon_z``, repeating the first vertex at the end when ``closed``)."""
    if obstacle.is_circle:
        marker = shape_marker(OBSTACLES_NS, index, Marker.CYLINDER, circle_rgba, frame_id, stamp)
        marker.pose.position.x = float(obstacle.center[0])
        marker.pose.position.y = float(obstacle.center[1])
        marker.pose.position.z = height / 2.0
        marker.scale.x = marker.scale.y = 2.0 * float(obstacle.radius)
        marker.scale.z = height
    else:
        marker = shape_marker(
            OBSTACLES_NS, index, Marker.LINE_STRIP, polygon_rgba, frame_id, stamp
        )
        marker.scale.x = LINE_WIDTH
        marker.points = [
            Point(x=float(x), y=float(y), z=float(polygon_z)) for x, y in obstacle.vertices
        ]
        if closed:
            marker.points.append(marker.points[0])
    marker.text = obstacle.name
    return marker


def velocity_marker(
    obstacle: Obstacle, index: int, z: float, *, frame_id: str = topics.MAP_FRAME,
    stamp: Time | None = None,
) -> Marker:  # fmt: skip
    """A moving obstacle's velocity: an arrow from its centre to where it is 1 s later."""
    marker = shape_marker(VELOCITIES_NS, index, Marker.ARROW, VELOCITY_COLOR, frame_id, stamp)
    c = obstacle.centroid()
    v = obstacle.velocity
    marker.points = [
        Point(x=float(c[0]), y=float(c[1]), z=float(z)),
        Point(x=float(c[0] + v[0]), y=float(c[1] + v[1]), z=float(z)),
    ]
    marker.scale.x, marker.scale.y, marker.scale.z = 0.05, 0.1, 0.1
    marker.text = obstacle.name
    return marker


def obstacle_markers(obstacles: Sequence[Obstacle], height: float, stamp_ns: int) -> MarkerArray:
    """``world/obstacles``: one marker per obstacle, extruded to ``height``, stamped; and
    the velocity arrow of each moving one (none in a static world)."""
    stamp = stamp_from_ns(stamp_ns)
    markers = [obstacle_marker(o, i, height, stamp=stamp) for i, o in enumerate(obstacles)]
    markers += [
        velocity_marker(o, i, height / 2.0, stamp=stamp)
        for i, o in enumerate(obstacles)
        if o.is_moving
    ]
    return MarkerArray(markers=markers)


def walls_marker(
    field_size: Sequence[float],
    z: float,
    rgba: Sequence[float],
    frame_id: str = topics.MAP_FRAME,
    stamp: Time | None = None,
    origin: Sequence[float] = (0.0, 0.0),
) -> Marker:
    """The field's outline (the four walls) as one closed line strip at height ``z``."""
    marker = shape_marker(WALLS_NS, 0, Marker.LINE_STRIP, rgba, frame_id, stamp)
    marker.scale.x = LINE_WIDTH
    corners = wall_corners(field_size, origin)
    marker.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y in (*corners, corners[0])]
    return marker


def arrow_velocity(marker: Marker) -> np.ndarray | None:
    """The velocity (m/s) of an ``obstacle_velocities`` arrow; None when it has not two
    points, is not finite or is faster than ``MAX_OBSTACLE_SPEED`` (docs/scenarios.md,
    'Limits': no obstacle a scenario may give, so a corrupt or hostile message)."""
    if len(marker.points) != 2:
        return None
    a, b = marker.points
    v = np.array([b.x - a.x, b.y - a.y])
    if not np.all(np.isfinite(v)) or float(np.hypot(*v)) > MAX_OBSTACLE_SPEED:
        return None
    return v


def obstacles_from_markers(
    msg: MarkerArray, current: tuple[Obstacle, ...]
) -> tuple[Obstacle, ...]:
    """``current`` obstacles with the geometry of ``world/obstacles`` markers.

    A marker (ns ``obstacles``) is matched by ``id`` (the scenario index), or by its
    ``text`` (the name) when the id does not fit; gains stay the scenario's. Velocities
    come from the ``obstacle_velocities`` arrows: when the message has any, an obstacle
    without one is at rest; a message with none keeps the velocities ``current`` has.
    """
    updated = list(current)
    by_name = {o.name: i for i, o in enumerate(current)}
    velocities: dict[int, np.ndarray] = {}
    for marker in msg.markers:
        if marker.ns == VELOCITIES_NS and marker.action == Marker.ADD:
            index = marker.id if 0 <= marker.id < len(current) else by_name.get(marker.text)
            v = arrow_velocity(marker)
            if index is not None and v is not None:
                velocities[index] = v
    for marker in msg.markers:
        if marker.ns != OBSTACLES_NS or marker.action != Marker.ADD:
            continue
        index = marker.id if 0 <= marker.id < len(current) else by_name.get(marker.text)
        if index is None:
            continue
        old = updated[index]
        if marker.type == Marker.CYLINDER:
            p = marker.pose.position
            updated[index] = replace(
                old,
                center=np.array([p.x, p.y]),
                radius=float(marker.scale.x) / 2.0,
                vertices=None,
            )
        elif marker.type == Marker.LINE_STRIP and len(marker.points) >= 3:
            vertices = np.array([[q.x, q.y] for q in marker.points])
            updated[index] = replace(old, vertices=vertices, center=None, radius=None)
    if velocities:
        updated = [
            replace(o, velocity=velocities.get(i, np.zeros(2))) for i, o in enumerate(updated)
        ]
    return tuple(updated)


def world_obstacles(msg: MarkerArray | MarkerArrayView) -> tuple[Obstacle, ...]:
    """The obstacles of a ``world/obstacles`` message (or of its bytes read by
    :func:`apf_world.marker_cdr.read_marker_array`) as they are, each with the velocity
    of its ``obstacle_velocities`` arrow (same ``id``; none: at rest), named by ``text``
    (gains 0: whoever needs a gain has its own). Needs no scenario."""
    velocities = world_velocities(msg.markers)
    out = (world_obstacle(marker, velocities) for marker in msg.markers)
    return tuple(o for o in out if o is not None)


def world_velocities(markers: Sequence[Marker]) -> dict[int, np.ndarray | None]:
    """Marker id -> the velocity of its ``obstacle_velocities`` arrow (the last arrow of
    that id; None: an arrow :func:`arrow_velocity` refuses), as :func:`world_obstacles`
    reads them."""
    return {
        m.id: arrow_velocity(m)
        for m in markers
        if m.ns == VELOCITIES_NS and m.action == Marker.ADD
    }


def world_obstacle(marker: Marker, velocities: dict[int, np.ndarray | None]) -> Obstacle | None:
    """The obstacle one marker of ``world/obstacles`` describes, with its velocity from
    ``velocities`` (:func:`world_velocities`); None for a marker that describes none."""
    if marker.ns != OBSTACLES_NS or marker.action != Marker.ADD:
        return None
    shapes, _ = markers_to_obstacles(MarkerArrayView([marker]))
    if not shapes:
        return None
    velocity = velocities.get(marker.id)
    if velocity is None:
        velocity = np.zeros(2)
    return replace(shapes[0], velocity=velocity)


def markers_stamp(msg: MarkerArray) -> float | None:
    """The stamp (sim s) of a ``world/obstacles`` message: its first obstacle marker's."""
    for marker in msg.markers:
        if marker.ns == OBSTACLES_NS:
            return marker.header.stamp.sec + marker.header.stamp.nanosec * 1e-9
    return None


def serialized_markers_stamp_ns(data: bytes) -> int | None:
    """The stamp (ns) of the first marker of a MarkerArray's CDR bytes, read without
    converting the message: what a node that keeps ``world/obstacles`` by stamp, and
    converts only the one it uses, needs of every message. None for bytes too short for
    a marker, of an unknown encapsulation, or an empty array (-1 for the stamp)."""
    if len(data) < 8 or data[0] != 0 or data[1] not in (0, 1):
        return None
    order = '<' if data[1] == 1 else '>'
    (count,) = struct.unpack_from(f'{order}I', data, 4)
    if count == 0:
        return -1
    if len(data) < 16:
        return None
    sec, nanosec = struct.unpack_from(f'{order}iI', data, 8)
    return sec * 1_000_000_000 + nanosec


def markers_to_obstacles(markers: MarkerArray) -> tuple[list[Obstacle], list[np.ndarray]]:
    """New obstacles (circles, polygons; gain 0) and wall points from a MarkerArray.

    Reads the markers of either topic: a closed line strip loses its repeated vertex;
    any namespace containing ``wall`` gives wall points (line points or a cube's corners).
    """
    obstacles: list[Obstacle] = []
    wall_points: list[np.ndarray] = []
    for marker in markers.markers:
        if marker.action != Marker.ADD:  # only ADD/MODIFY describe a shape
            continue
        points = np.array([[p.x, p.y] for p in marker.points]) if marker.points else None
        if 'wall' in marker.ns:
            if points is not None:
                wall_points.append(points)
            elif marker.type == Marker.CUBE:
                c = np.array([marker.pose.position.x, marker.pose.position.y])
                half = np.array([marker.scale.x, marker.scale.y]) / 2.0
                wall_points.append(np.array([c - half, c + half]))
            continue
        if marker.ns != OBSTACLES_NS:
            continue
        name = marker.text or f'obstacle_{marker.id}'
        if marker.type == Marker.CYLINDER and marker.scale.x > 0.0:
            center = np.array([marker.pose.position.x, marker.pose.position.y])
            obstacles.append(Obstacle(name, 0.0, center=center, radius=marker.scale.x / 2.0))
        elif (
            marker.type in (Marker.LINE_STRIP, Marker.LINE_LIST)
            and points is not None
            and len(points) >= 3
        ):
            offset = np.array([marker.pose.position.x, marker.pose.position.y])
            vertices = points + offset
            if np.allclose(vertices[0], vertices[-1]):
                vertices = vertices[:-1]
            if len(vertices) >= 3:
                obstacles.append(Obstacle(name, 0.0, vertices=vertices))
    return obstacles, wall_points
