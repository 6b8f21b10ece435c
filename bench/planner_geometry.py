"""Exact geometry for the planner bench, written independently of the planner's own code.

- :class:`Geometry`: a field's circles, polygons and walls, with exact signed distances.
- :meth:`Geometry.segment_clearance`: the exact distance of each segment of a polyline to
  the nearest obstacle or wall (segment-to-circle, segment-to-polygon as segment-segment
  distances plus containment, so polygon corners count; walls at the segment's ends).
- :func:`check_path`: collision (clearance <= R anywhere) and arrival (within the goal
  tolerance) of a returned polyline.
- :class:`Grid`: the exact signed distance at the centres of a fine grid; feasibility as
  the 8-connected component (scipy.ndimage.label) of the cells with clearance > R that
  holds the start and the goal.
- :func:`tangent_shortest`: the exact shortest path at clearance R on the tangent graph.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

EPS = 1e-6  # m: tangent circles are grown by this, so that their tangents clear R strictly


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points ``p`` to segments a-b (all broadcast, last axis x/y)."""
    abx, aby = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    apx, apy = p[..., 0] - a[..., 0], p[..., 1] - a[..., 1]
    denom = abx * abx + aby * aby
    t = np.clip((apx * abx + apy * aby) / np.where(denom > 0.0, denom, 1.0), 0.0, 1.0)
    return np.hypot(apx - t * abx, apy - t * aby)


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (
        b[..., 0] - o[..., 0]
    )


def segment_segment_distance(
    p0: np.ndarray, p1: np.ndarray, a: np.ndarray, b: np.ndarray
) -> np.ndarray:
    """Exact distance between segments p0-p1 and a-b (broadcast): 0 when they cross,
    otherwise the least of the four endpoint-to-segment distances."""
    d1, d2 = _cross(a, b, p0), _cross(a, b, p1)
    d3, d4 = _cross(p0, p1, a), _cross(p0, p1, b)
    crossing = (d1 * d2 < 0.0) & (d3 * d4 < 0.0)
    dist = np.minimum(
        np.minimum(_point_segment_distance(p0, a, b), _point_segment_distance(p1, a, b)),
        np.minimum(_point_segment_distance(a, p0, p1), _point_segment_distance(b, p0, p1)),
    )
    return np.where(crossing, 0.0, dist)


def _inside_polygon(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Even-odd containment of ``points`` (N, 2) in a simple polygon."""
    inside = np.zeros(len(points), dtype=bool)
    x, y = points[:, 0], points[:, 1]
    for (ax, ay), (bx, by) in zip(vertices, np.roll(vertices, -1, axis=0), strict=True):
        if ay == by:
            continue
        crosses = (ay > y) != (by > y)
        x_at = ax + (y - ay) * (bx - ax) / (by - ay)
        inside ^= crosses & (x < x_at)
    return inside


@dataclass
class Geometry:
    """Obstacles and walls of a field; distances in m."""

    size: np.ndarray  # [lx, ly]
    centres: np.ndarray  # (C, 2) circle centres
    radii: np.ndarray  # (C,)
    polygons: list[np.ndarray]  # each (M, 2)

    def __post_init__(self) -> None:
        # All polygon edges at once, for the vectorized segment distances.
        if self.polygons:
            self.edge_a = np.vstack(self.polygons)
            self.edge_b = np.vstack([np.roll(v, -1, axis=0) for v in self.polygons])
        else:
            self.edge_a = self.edge_b = np.zeros((0, 2))

    @classmethod
    def from_scenario(cls, scenario: Any) -> Geometry:
        """From an apf_planner Scenario (read through its public fields only)."""
        circles = [o for o in scenario.obstacles if o.radius is not None]
        return cls(
            size=np.asarray(scenario.field_size, dtype=float),
            centres=np.array([o.center for o in circles], dtype=float).reshape(-1, 2),
            radii=np.array([o.radius for o in circles], dtype=float),
            polygons=[
                np.asarray(o.vertices, dtype=float) for o in scenario.obstacles if o.radius is None
            ],
        )

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Least signed distance of ``points`` (N, 2) to any obstacle or wall (< 0 inside)."""
        points = np.atleast_2d(points)
        x, y = points[:, 0], points[:, 1]
        lx, ly = self.size
        d = np.minimum(np.minimum(x, lx - x), np.minimum(y, ly - y))
        for c, r in zip(self.centres, self.radii, strict=True):
            d = np.minimum(d, np.hypot(x - c[0], y - c[1]) - r)
        for v in self.polygons:
            edge = np.full(len(points), np.inf)
            for a, b in zip(v, np.roll(v, -1, axis=0), strict=True):
                edge = np.minimum(edge, _point_segment_distance(points, a, b))
            d = np.minimum(d, np.where(_inside_polygon(points, v), -edge, edge))
        return d

    def point_clearance(self, x: float, y: float) -> float:
        """The same as :meth:`signed_distance` for one point, in plain floats (fast for one)."""
        lx, ly = float(self.size[0]), float(self.size[1])
        d = min(x, lx - x, y, ly - y)
        for (cx, cy), r in zip(self.centres.tolist(), self.radii.tolist(), strict=True):
            d = min(d, math.hypot(x - cx, y - cy) - r)
        for v in self.polygons:
            best, inside = math.inf, False
            pts = v.tolist()
            for i, (ax, ay) in enumerate(pts):
                bx, by = pts[(i + 1) % len(pts)]
                ex, ey = bx - ax, by - ay
                t = ((x - ax) * ex + (y - ay) * ey) / (ex * ex + ey * ey)
                t = min(1.0, max(0.0, t))
                best = min(best, math.hypot(x - ax - t * ex, y - ay - t * ey))
                if (ay > y) != (by > y) and x < ax + (y - ay) * ex / ey:
                    inside = not inside
            d = min(d, -best if inside else best)
        return d

    def segment_clearance(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """Exact least distance of each segment p0[i]-p1[i] to any obstacle or wall; 0 when
        it touches or enters an obstacle (and below 0 when an end leaves the field)."""
        p0, p1 = np.atleast_2d(p0), np.atleast_2d(p1)
        lx, ly = self.size
        # A wall is a line: the distance of a segment to it is least at one of its ends.
        ends = np.stack([p0, p1])
        d = np.min(
            np.minimum(
                np.minimum(ends[..., 0], lx - ends[..., 0]),
                np.minimum(ends[..., 1], ly - ends[..., 1]),
            ),
            axis=0,
        )
        if len(self.radii):
            dc = (
                _point_segment_distance(self.centres[None], p0[:, None], p1[:, None])
                - self.radii[None]
            )
            d = np.minimum(d, np.maximum(dc.min(axis=1), 0.0))
        if len(self.edge_a):
            dp = segment_segment_distance(
                p0[:, None], p1[:, None], self.edge_a[None], self.edge_b[None]
            ).min(axis=1)
            # A segment that crosses no edge is inside a polygon when its first end is.
            for v in self.polygons:
                dp = np.where(_inside_polygon(p0, v), 0.0, dp)
            d = np.minimum(d, dp)
        return d

    def clear(self, p0: np.ndarray, p1: np.ndarray, radius: float) -> np.ndarray:
        """Segments that keep more than ``radius`` from every obstacle and wall."""
        return self.segment_clearance(p0, p1) > radius


@dataclass
class PathCheck:
    collided: bool  # some segment comes within R of an obstacle or a wall
    reached: bool  # ends within the goal tolerance
    clearance: float  # least distance of the path to any obstacle or wall, m
    length: float  # polyline length plus the rest of the way to the goal, m

    @property
    def success(self) -> bool:
        return self.reached and not self.collided


def check_path(
    geometry: Geometry, waypoints: np.ndarray, radius: float, goal: np.ndarray, tolerance: float
) -> PathCheck:
    """Judge a returned polyline with the exact segment distances."""
    w = np.asarray(waypoints, dtype=float).reshape(-1, 2)
    if len(w) == 0:
        return PathCheck(False, False, math.nan, math.nan)
    if len(w) == 1:
        w = np.vstack([w, w])
    clearance = float(geometry.segment_clearance(w[:-1], w[1:]).min())
    rest = float(np.linalg.norm(w[-1] - goal))
    length = float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum()) + rest
    return PathCheck(clearance <= radius, rest <= tolerance, clearance, length)


class Grid:
    """Exact signed distance (obstacles and walls) at the cell centres of a grid."""

    def __init__(self, geometry: Geometry, resolution: float) -> None:
        self.geometry = geometry
        self.h = resolution
        lx, ly = geometry.size
        self.nx, self.ny = round(lx / resolution), round(ly / resolution)
        xs = (np.arange(self.nx) + 0.5) * resolution
        ys = (np.arange(self.ny) + 0.5) * resolution
        gx, gy = np.meshgrid(xs, ys, indexing='ij')
        self.centres = np.stack([gx.ravel(), gy.ravel()], axis=1)
        self.distance = geometry.signed_distance(self.centres).reshape(self.nx, self.ny)

    def cell(self, p: np.ndarray) -> tuple[int, int]:
        i = min(self.nx - 1, max(0, int(p[0] / self.h)))
        j = min(self.ny - 1, max(0, int(p[1] / self.h)))
        return i, j

    def free(self, radius: float, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
        free = self.distance > radius
        # The start and goal are clear themselves (the scenario checks that); their cells
        # count as free even when the centre, up to 0.7 cells away, is not.
        free[self.cell(start)] = True
        free[self.cell(goal)] = True
        return free

    def feasible(self, radius: float, start: np.ndarray, goal: np.ndarray) -> bool:
        labels, _ = ndimage.label(self.free(radius, start, goal), structure=np.ones((3, 3)))
        a, b = labels[self.cell(start)], labels[self.cell(goal)]
        return bool(a and a == b)


def _tangent_circles(geometry: Geometry, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The circles a shortest path at clearance ``radius`` can bend around: every circle
    grown by the radius, and a circle of the radius at every convex polygon corner (the
    free space's other boundary pieces are straight or concave, where no shortest path
    bends)."""
    centres = [geometry.centres]
    rho = [geometry.radii + radius + EPS]
    for v in geometry.polygons:
        prev, nxt = np.roll(v, 1, axis=0), np.roll(v, -1, axis=0)
        area = np.sum(v[:, 0] * nxt[:, 1] - nxt[:, 0] * v[:, 1])
        turn = _cross(prev, v, nxt)
        convex = turn * area > 0.0
        # Outward along the corner's bisector by EPS, for the point robot's strict clearance.
        e1 = (v - prev) / np.linalg.norm(v - prev, axis=1)[:, None]
        e2 = (nxt - v) / np.linalg.norm(nxt - v, axis=1)[:, None]
        out = e1 - e2
        out /= np.maximum(np.linalg.norm(out, axis=1), 1e-12)[:, None]
        centres.append((v + (EPS if radius == 0.0 else 0.0) * out)[convex])
        rho.append(np.full(int(convex.sum()), radius + (0.0 if radius == 0.0 else EPS)))
    return np.vstack(centres).reshape(-1, 2), np.concatenate(rho)


def tangent_shortest(
    geometry: Geometry, radius: float, start: np.ndarray, goal: np.ndarray
) -> tuple[float, np.ndarray]:
    """Exact length of the shortest path at clearance ``radius`` (``inf``: none), and the
    tangent points it passes (the arcs between them left out).

    The tangent graph: the start, the goal and the circles of :func:`_tangent_circles`;
    edges are the common tangents that keep more than the radius from everything (exact
    segment check) and the arcs between consecutive tangent points on each circle that do
    (sampled every 5 mm); Dijkstra on it. A shortest path is made of such pieces.
    """
    circ, rho = _tangent_circles(geometry, radius)
    circ = np.vstack([np.asarray(start, float), np.asarray(goal, float), circ])
    rho = np.concatenate([[0.0, 0.0], rho])
    n = len(circ)
    i, j = np.triu_indices(n, 1)
    c1, c2, r1, r2 = circ[i], circ[j], rho[i], rho[j]
    delta = c2 - c1
    d = np.linalg.norm(delta, axis=1)
    u = delta / np.maximum(d, 1e-12)[:, None]
    perp = np.stack([-u[:, 1], u[:, 0]], axis=1)
    p1s, p2s, a1s, a2s = [], [], [], []
    for inner in (False, True):
        cos = (r1 + r2 if inner else r1 - r2) / np.maximum(d, 1e-12)
        ok = (np.abs(cos) <= 1.0) & (d > 1e-9)
        sin = np.sqrt(np.clip(1.0 - cos * cos, 0.0, 1.0))
        for side in (1.0, -1.0):
            normal = u * cos[:, None] + side * perp * sin[:, None]
            p1 = c1 + r1[:, None] * normal
            p2 = c2 + (-1.0 if inner else 1.0) * r2[:, None] * normal
            p1s.append(p1[ok])
            p2s.append(p2[ok])
            a1s.append(i[ok])
            a2s.append(j[ok])
    p1, p2 = np.vstack(p1s), np.vstack(p2s)
    own1, own2 = np.concatenate(a1s), np.concatenate(a2s)
    # Drop tangents touching a point-sized circle twice (the four coincide) and those
    # whose ends are not clear; then the exact segment check.
    keep = (geometry.signed_distance(p1) > radius) & (geometry.signed_distance(p2) > radius)
    p1, p2, own1, own2 = p1[keep], p2[keep], own1[keep], own2[keep]
    clear = np.zeros(len(p1), dtype=bool)
    for k in range(0, len(p1), 2000):
        clear[k : k + 2000] = geometry.clear(p1[k : k + 2000], p2[k : k + 2000], radius)
    p1, p2, own1, own2 = p1[clear], p2[clear], own1[clear], own2[clear]
    m = len(p1)
    if m == 0:
        return math.inf, np.zeros((0, 2))
    # Nodes: both ends of every tangent; the segments themselves are edges.
    points = np.vstack([p1, p2])
    owner = np.concatenate([own1, own2])
    rows, cols = [np.arange(m)], [np.arange(m) + m]
    weights = [np.maximum(np.linalg.norm(p2 - p1, axis=1), 1e-12)]
    # Arcs between consecutive tangent points on each circle (zero length on a point).
    for c in np.unique(owner):
        nodes = np.flatnonzero(owner == c)
        if len(nodes) < 2:
            continue
        if rho[c] == 0.0:
            rows.append(nodes[:-1])
            cols.append(nodes[1:])
            weights.append(np.full(len(nodes) - 1, 1e-12))
            continue
        rel = points[nodes] - circ[c]
        angle = np.arctan2(rel[:, 1], rel[:, 0])
        order = np.argsort(angle)
        nodes, angle = nodes[order], angle[order]
        span = np.diff(np.append(angle, angle[0] + 2.0 * math.pi))
        a_from, a_to = nodes, np.roll(nodes, -1)
        # Sample each arc; an arc is kept when every sample is clear.
        steps = np.maximum(2, np.ceil(rho[c] * span / 0.005).astype(int))
        seg = np.repeat(np.arange(len(nodes)), steps)
        offs = np.arange(len(seg)) - np.repeat(np.cumsum(steps) - steps, steps)
        theta = angle[seg] + span[seg] * (offs + 0.5) / steps[seg]
        samples = circ[c] + rho[c] * np.stack([np.cos(theta), np.sin(theta)], axis=1)
        bad = np.zeros(len(nodes), dtype=bool)
        np.logical_or.at(bad, seg, geometry.signed_distance(samples) <= radius)
        good = ~bad
        rows.append(a_from[good])
        cols.append(a_to[good])
        weights.append(np.maximum(rho[c] * span[good], 1e-12))
    source, target = 2 * m, 2 * m + 1
    for node, circle in ((source, 0), (target, 1)):
        ends = np.flatnonzero(owner == circle)
        rows.append(np.full(len(ends), node))
        cols.append(ends)
        weights.append(np.full(len(ends), 1e-12))
    graph = coo_matrix(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
        shape=(2 * m + 2, 2 * m + 2),
    ).tocsr()
    dist, pred = dijkstra(graph, directed=False, indices=source, return_predecessors=True)
    if not math.isfinite(dist[target]):
        return math.inf, np.zeros((0, 2))
    chain = [int(pred[target])]
    while pred[chain[-1]] != source:
        chain.append(int(pred[chain[-1]]))
    return float(dist[target]), points[chain[::-1]]
