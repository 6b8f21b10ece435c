"""Exact clearance of straight segments against a scenario's obstacles and walls (no ROS).

A path is a polyline, and the robot sweeps each of its segments; sampling the segments
can step over a polygon's corner by millimetres. These functions measure the distance
from a whole segment to each circle (centre to segment, less the radius), each polygon
(segment to edge, zero when they cross, negative when the segment starts inside) and the
walls (the distance to a wall is linear along a segment, so its minimum is at an end).
Everything is vectorized over the segments.
"""

from __future__ import annotations

import numpy as np

from apf_planner.scenario import Scenario


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points ``p`` to segments ``a``-``b`` (arrays broadcast over (..., 2))."""
    ab = b - a
    ap = p - a
    denom = np.einsum('...i,...i->...', ab, ab)
    t = np.einsum('...i,...i->...', ap, ab) / np.where(denom > 0.0, denom, 1.0)
    t = np.clip(t, 0.0, 1.0)
    d = ap - t[..., None] * ab
    return np.sqrt(np.einsum('...i,...i->...', d, d))


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (
        b[..., 0] - o[..., 0]
    )


def segment_segment_distance(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray
) -> np.ndarray:
    """Distance between segments ``a``-``b`` and ``c``-``d`` (broadcast over (..., 2));
    zero where they cross or touch."""
    d1, d2 = _cross(c, d, a), _cross(c, d, b)
    d3, d4 = _cross(a, b, c), _cross(a, b, d)
    crossing = (d1 * d2 < 0.0) & (d3 * d4 < 0.0)
    dist = np.minimum(
        np.minimum(point_segment_distance(a, c, d), point_segment_distance(b, c, d)),
        np.minimum(point_segment_distance(c, a, b), point_segment_distance(d, a, b)),
    )
    return np.where(crossing, 0.0, dist)


def source_clearances(scenario: Scenario, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (m) from each segment ``a[k]``-``b[k]`` (K, 2) to each source: the
    obstacles in scenario order, then the south, east, north and west walls (K, M + 4).
    Exact, corners included; <= 0 where a segment touches or enters an obstacle, or
    reaches or leaves a wall."""
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.atleast_2d(np.asarray(b, dtype=float))
    a, b = np.broadcast_arrays(a, b)
    n_obs = len(scenario.obstacles)
    out = np.empty((len(a), n_obs + 4))
    circles = [k for k, o in enumerate(scenario.obstacles) if o.is_circle]
    if circles:
        centres = np.array([scenario.obstacles[k].center for k in circles])  # (C, 2)
        radii = np.array([scenario.obstacles[k].radius for k in circles])
        out[:, circles] = point_segment_distance(centres[None], a[:, None], b[:, None]) - radii
    for k, o in enumerate(scenario.obstacles):
        if o.is_circle:
            continue
        v = o.vertices
        w = np.roll(v, -1, axis=0)
        d = segment_segment_distance(a[:, None], b[:, None], v[None], w[None]).min(axis=1)
        # A segment that crosses no edge is either wholly outside or wholly inside.
        out[:, k] = np.where(o.signed_distance(a) < 0.0, -d, d)
    lx, ly = (float(v) for v in scenario.field_size)
    # A wall's distance is linear along a segment: its minimum is at an end.
    out[:, n_obs] = np.minimum(a[:, 1], b[:, 1])
    out[:, n_obs + 1] = lx - np.maximum(a[:, 0], b[:, 0])
    out[:, n_obs + 2] = ly - np.maximum(a[:, 1], b[:, 1])
    out[:, n_obs + 3] = np.minimum(a[:, 0], b[:, 0])
    return out


def segment_clearance(scenario: Scenario, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest of :func:`source_clearances` per segment (K,)."""
    return source_clearances(scenario, a, b).min(axis=1)


def path_clearance(scenario: Scenario, waypoints: np.ndarray) -> np.ndarray:
    """:func:`segment_clearance` of each segment of a polyline (N - 1,); one value for a
    single point."""
    waypoints = np.atleast_2d(np.asarray(waypoints, dtype=float))
    if len(waypoints) == 1:
        return segment_clearance(scenario, waypoints, waypoints)
    return segment_clearance(scenario, waypoints[:-1], waypoints[1:])
