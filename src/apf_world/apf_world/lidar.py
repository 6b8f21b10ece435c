"""A simulated 2D LiDAR: beams in the vehicle's horizontal plane, ray-cast against the world
as the simulator knows it (no ROS, numpy).

The scan is taken level at the vehicle's position, its beams at the angles of
:class:`LidarSettings` from the vehicle's heading (yaw); the vehicle's roll and pitch are
not in it (a stabilised 2D scanner, docs/deviations.md). Each beam returns the distance to
the first solid it meets (exact for every kind): a circle, a polygon's edge, a wall of the
field (the vertical planes of :mod:`apf_world.walls`, seen from inside), a blocked cell of
the occupancy map (an exact grid traversal, the cells closed squares), and the moving
obstacles where they are at the scan's time. Obstacles and map cells are prisms as high as
the world's ``height``: a scan plane above them sees only the walls.

What comes back follows sensor_msgs/LaserScan (REP 117): ``inf`` where nothing is within
``range_max``, ``nan`` for a dropped beam; a return has Gaussian noise of ``noise`` m (its
standard deviation) and is never below ``range_min``. The noise and the dropouts are drawn
from a generator seeded by (``seed``, the scan's index ``round(t * rate)``), so a scan is
a function of its time: the same world and time give the same scan, whoever asks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from apf_world.walls import wall_corners

if TYPE_CHECKING:  # the scenario's sensing key reads LidarSettings: no import at load
    from apf_world.scenario import Obstacle

NEAREST_RETURNS = 16  # the returns handed to the reactive layer, nearest first
RETURN_REACH = 2.0  # m: returns farther than this from the vehicle are not handed
RETURN_RADIUS = 0.05  # m: each return is a circle this wide (half a map cell)

NO_RETURN = math.inf  # nothing within range_max (REP 117)
PARALLEL = 1e-12  # |cross| below this: a beam parallel to an edge does not cross it


@dataclass(frozen=True)
class LidarSettings:
    """The scanner: ``beams`` evenly over ``field_of_view`` (rad, centred on the heading; a
    full turn has no beam twice), ``range_min`` and ``range_max`` (m), ``rate`` (scans per
    s), the returns' Gaussian ``noise`` (m, standard deviation), the probability
    ``dropout`` that a beam gives nothing, and the ``seed`` of both."""

    beams: int = 180
    field_of_view: float = 2.0 * math.pi
    range_min: float = 0.05
    range_max: float = 8.0
    rate: float = 10.0
    noise: float = 0.01
    dropout: float = 0.0
    seed: int = 0

    @property
    def angle_increment(self) -> float:
        """rad between two beams."""
        full = self.field_of_view >= 2.0 * math.pi - 1e-12
        gaps = self.beams if full else max(1, self.beams - 1)
        return self.field_of_view / gaps

    @property
    def angle_min(self) -> float:
        """The first beam's angle from the heading, rad."""
        return -0.5 * self.field_of_view if self.beams > 1 else 0.0

    @property
    def angles(self) -> np.ndarray:
        """Every beam's angle from the heading (rad), first to last."""
        return self.angle_min + self.angle_increment * np.arange(self.beams)

    @property
    def period(self) -> float:
        """s between two scans."""
        return 1.0 / self.rate


@dataclass(frozen=True)
class Scan:
    """One scan: taken at ``stamp`` (sim s) from ``origin`` (x, y, world frame) facing
    ``yaw``; ``ranges[k]`` along ``yaw + angles[k]`` (inf: no return, nan: dropped)."""

    stamp: float
    origin: np.ndarray
    yaw: float
    angles: np.ndarray
    ranges: np.ndarray
    range_max: float

    @property
    def directions(self) -> np.ndarray:
        """(beams, 2) unit vectors of the beams in the world frame."""
        a = self.yaw + self.angles
        return np.column_stack([np.cos(a), np.sin(a)])

    @property
    def hits(self) -> np.ndarray:
        """True where a beam returned (finite range)."""
        return np.isfinite(self.ranges)

    def endpoints(self) -> np.ndarray:
        """(n, 2) the returns in the world frame (the beams that hit, in beam order)."""
        hit = self.hits
        return self.origin + self.directions[hit] * self.ranges[hit][:, None]


def heading(qx: float, qy: float, qz: float, qw: float) -> float:
    """The yaw (rad) of the Z-X-Y Euler angles (eq. 1) of the orientation quaternion (body
    to world, x y z w): the heading a level scan's beams are measured from."""
    # eq. 1: R[0, 1] / R[1, 1] = -tan(yaw), from the quaternion's rotation matrix.
    r01 = 2.0 * (qx * qy - qw * qz)
    r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
    return math.atan2(-r01, r11)


def ray_circles(
    origin: np.ndarray, directions: np.ndarray, centres: np.ndarray, radii: np.ndarray
) -> np.ndarray:
    """Distance along each beam (unit ``directions`` (N, 2) from ``origin``) to the first
    of the circles (``centres`` (M, 2), ``radii`` (M,)); 0 from inside one, inf for none."""
    out = np.full(len(directions), np.inf)
    if len(centres) == 0:
        return out
    oc = np.asarray(origin, dtype=float) - centres  # (M, 2)
    c = np.sum(oc * oc, axis=1) - radii * radii  # (M,): < 0 inside
    b = directions @ oc.T  # (N, M): d . (o - c)
    disc = b * b - c[None, :]
    root = np.sqrt(np.where(disc >= 0.0, disc, 0.0))
    near = -b - root
    t = np.where(c[None, :] <= 0.0, 0.0, np.where((disc >= 0.0) & (near >= 0.0), near, np.inf))
    return np.minimum(out, t.min(axis=1))


def ray_segments(origin: np.ndarray, directions: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distance along each beam to the first of ``segments`` (K, 4) rows (ax, ay, bx, by)
    it crosses or touches; inf for none (a beam along a segment does not meet it)."""
    out = np.full(len(directions), np.inf)
    if len(segments) == 0:
        return out
    a, e = segments[:, :2], segments[:, 2:] - segments[:, :2]  # (K, 2)
    w = a - np.asarray(origin, dtype=float)  # (K, 2)
    dx, dy = directions[:, :1], directions[:, 1:]  # (N, 1)
    cross = dx * e[None, :, 1] - dy * e[None, :, 0]  # d x e, (N, K)
    ok = np.abs(cross) > PARALLEL
    safe = np.where(ok, cross, 1.0)
    t = (w[None, :, 0] * e[None, :, 1] - w[None, :, 1] * e[None, :, 0]) / safe  # along beam
    s = (w[None, :, 0] * dy - w[None, :, 1] * dx) / safe  # along segment
    hit = ok & (t >= 0.0) & (s >= 0.0) & (s <= 1.0)
    return np.minimum(out, np.where(hit, t, np.inf).min(axis=1))


def ray_grid(
    origin: np.ndarray,
    directions: np.ndarray,
    blocked: np.ndarray,
    resolution: float,
    grid_origin: Sequence[float],
    max_range: float,
) -> np.ndarray:
    """Distance along each beam to the first blocked cell (``blocked[row, column]``, row 0
    at the bottom, cells closed squares of side ``resolution`` from ``grid_origin``) within
    ``max_range``; inf for none. An exact traversal of the cells each beam passes
    (Amanatides and Woo), all beams at once: 0 from inside a blocked cell."""
    n = len(directions)
    out = np.full(n, np.inf)
    height, width = blocked.shape
    u0 = (float(origin[0]) - float(grid_origin[0])) / resolution
    v0 = (float(origin[1]) - float(grid_origin[1])) / resolution
    dx, dy = directions[:, 0], directions[:, 1]
    reach = max_range / resolution
    # The part of each beam within the grid (slabs), in cells along the beam.
    enter, leave = np.zeros(n), np.full(n, reach)
    for p0, d, size in ((u0, dx, width), (v0, dy, height)):
        with np.errstate(divide='ignore', invalid='ignore'):
            t1, t2 = (0.0 - p0) / d, (size - p0) / d
        lo = np.where(d != 0.0, np.minimum(t1, t2), np.where(0.0 <= p0 <= size, -np.inf, np.inf))
        hi = np.where(d != 0.0, np.maximum(t1, t2), np.where(0.0 <= p0 <= size, np.inf, -np.inf))
        enter, leave = np.maximum(enter, lo), np.minimum(leave, hi)
    beam = np.nonzero(enter <= leave)[0]
    t = enter[beam]
    u, v = u0 + t * dx[beam], v0 + t * dy[beam]
    step_u = np.where(dx[beam] > 0.0, 1, -1)
    step_v = np.where(dy[beam] > 0.0, 1, -1)
    # The cell the beam is in just after entering (a point on an edge: the cell ahead).
    col = np.clip(np.where(dx[beam] > 0.0, np.floor(u), np.ceil(u) - 1), 0, width - 1)
    row = np.clip(np.where(dy[beam] > 0.0, np.floor(v), np.ceil(v) - 1), 0, height - 1)
    col, row = col.astype(np.intp), row.astype(np.intp)
    with np.errstate(divide='ignore'):
        delta_u = np.where(dx[beam] != 0.0, 1.0 / np.abs(dx[beam]), np.inf)
        delta_v = np.where(dy[beam] != 0.0, 1.0 / np.abs(dy[beam]), np.inf)
        next_u = np.where(dx[beam] > 0.0, col + 1 - u0, u0 - col) * delta_u
        next_v = np.where(dy[beam] > 0.0, row + 1 - v0, v0 - row) * delta_v
    next_u = np.where(np.isfinite(delta_u), next_u, np.inf)
    next_v = np.where(np.isfinite(delta_v), next_v, np.inf)
    stop = leave[beam]
    for _ in range(width + height + 2):
        if not len(beam):
            break
        hit = blocked[row, col]
        out[beam[hit]] = t[hit]
        across_u = next_u < next_v
        t = np.where(across_u, next_u, next_v)
        col = col + np.where(across_u, step_u, 0)
        row = row + np.where(across_u, 0, step_v)
        next_u = np.where(across_u, next_u + delta_u, next_u)
        next_v = np.where(across_u, next_v, next_v + delta_v)
        go = (
            ~hit & (t <= stop) & (col >= 0) & (col < width) & (row >= 0) & (row < height)
        )  # fmt: skip
        beam, t, col, row = beam[go], t[go], col[go], row[go]
        step_u, step_v, delta_u, delta_v = step_u[go], step_v[go], delta_u[go], delta_v[go]
        next_u, next_v, stop = next_u[go], next_v[go], stop[go]
    return out * resolution


def obstacle_shapes(obstacles: Sequence[Obstacle]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centres (M, 2), radii (M,), segments (K, 4)) of the circles and polygon edges."""
    circles = [o for o in obstacles if o.is_circle]
    centres = np.array([o.center for o in circles], dtype=float).reshape(-1, 2)
    radii = np.array([o.radius for o in circles], dtype=float)
    edges = [
        np.hstack([o.vertices, np.roll(o.vertices, -1, axis=0)])
        for o in obstacles
        if not o.is_circle
    ]
    segments = np.vstack(edges) if edges else np.zeros((0, 4))
    return centres, radii, segments


def wall_segments(field_size: Sequence[float], origin: Sequence[float]) -> np.ndarray:
    """The four walls of the field as segments (4, 4), in :data:`WALL_NAMES` order."""
    corners = wall_corners(field_size, origin)
    return np.hstack([corners, np.roll(corners, -1, axis=0)])


def true_ranges(
    world: Any, position: Sequence[float], directions: np.ndarray, max_range: float, t: float
) -> np.ndarray:
    """Exact distances along ``directions`` from ``position`` (x, y, z) to the first solid
    of ``world`` (an :class:`apf_world.world.World`), its moving obstacles where they are
    at time ``t``; inf beyond ``max_range``."""
    origin = np.asarray(position[:2], dtype=float)
    d = ray_segments(origin, directions, wall_segments(world.size, world.origin))
    if float(position[2]) >= world.height:  # above the obstacles' tops: the walls only
        return np.where(d <= max_range, d, np.inf)
    from apf_world.motion import propagate  # here: the scenario module imports this one

    dt = t - world.time
    obstacles = world.obstacles
    if dt != 0.0:
        obstacles = tuple(propagate(o, dt, world.size, world.origin) for o in obstacles)
    centres, radii, segments = obstacle_shapes(obstacles)
    d = np.minimum(d, ray_circles(origin, directions, centres, radii))
    d = np.minimum(d, ray_segments(origin, directions, segments))
    grid = world.occupancy
    if grid is not None:
        cells = ray_grid(origin, directions, grid.blocked, grid.resolution, grid.origin, max_range)
        d = np.minimum(d, cells)
    return np.where(d <= max_range, d, np.inf)


def scan_world(
    world: Any, settings: LidarSettings, position: Sequence[float], yaw: float, t: float
) -> Scan:
    """The scan of ``world`` at time ``t`` from ``position`` (x, y, z) facing ``yaw``: the
    exact ranges of :func:`true_ranges`, with the noise and dropouts of ``settings``."""
    angles = settings.angles
    a = yaw + angles
    directions = np.column_stack([np.cos(a), np.sin(a)])
    ranges = true_ranges(world, position, directions, settings.range_max, t)
    return Scan(
        float(t),
        np.asarray(position[:2], dtype=float).copy(),
        float(yaw),
        angles,
        measured(ranges, settings, t),
        settings.range_max,
    )


def measured(ranges: np.ndarray, settings: LidarSettings, t: float) -> np.ndarray:
    """``ranges`` as the sensor gives them at ``t``: noise on the returns (kept within
    ``range_min``), ``nan`` for the dropped beams, drawn from (``seed``, scan index)."""
    index = max(0, round(t * settings.rate))
    rng = np.random.default_rng([settings.seed, index])
    noise = rng.standard_normal(len(ranges)) * settings.noise
    dropped = rng.random(len(ranges)) < settings.dropout
    out = np.where(np.isfinite(ranges), np.maximum(ranges + noise, settings.range_min), ranges)
    return np.where(dropped, np.nan, out)


def nearest_returns(scan: Scan, gain: float) -> tuple[Obstacle, ...]:
    """The scan's returns within ``RETURN_REACH`` of the sensor, nearest first (at most
    ``NEAREST_RETURNS``), as static circles of ``RETURN_RADIUS`` with RFC ``gain``: what
    the reactive layer is handed of a scan (the cores' lockstep and the controller node)."""
    from apf_world.scenario import Obstacle

    hit = scan.hits & (scan.ranges <= RETURN_REACH)
    ranges = scan.ranges[hit]
    order = np.argsort(ranges, kind='stable')[:NEAREST_RETURNS]
    points = scan.origin + scan.directions[hit][order] * ranges[order][:, None]
    return tuple(
        Obstacle(f'scan_{k}', gain, center=p, radius=RETURN_RADIUS) for k, p in enumerate(points)
    )


def scan_of_message(msg: Any, x: float, y: float, yaw: float) -> Scan:
    """A ``sensor_msgs/LaserScan`` taken with the sensor at (``x``, ``y``) facing ``yaw``,
    as a :class:`Scan` (REP 117: beyond ``range_max`` no return; below ``range_min``, or
    not a number, none)."""
    stamp = (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) * 1e-9
    ranges = np.asarray(msg.ranges, dtype=float)
    angles = msg.angle_min + msg.angle_increment * np.arange(len(ranges))
    ranges = np.where(ranges > msg.range_max, np.inf, ranges)
    ranges = np.where(ranges < msg.range_min, np.nan, ranges)
    return Scan(stamp, np.array([x, y], dtype=float), yaw, angles, ranges, float(msg.range_max))
