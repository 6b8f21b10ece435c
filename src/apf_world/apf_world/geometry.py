"""Plane geometry of the world: polygon signed distance, simple polygons, polyline length.

The polygon signed distance has two forms that give the same values: a vectorized one over
many points (planner, analysis, scenario checks) and a plain-float one for one point (the
simulator's per-step collision check, where a numpy call would cost more than the
arithmetic). Both take the polygon's vertices in order, not repeated at the end, and use
the even-odd rule for inside.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def polygon_signed_distance(vertices: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Signed distance (m) from each of ``points`` (N, 2) to the polygon's boundary; < 0
    inside."""
    a = vertices
    b = np.roll(vertices, -1, axis=0)
    ab = b - a  # (M, 2)
    ap = points[:, None, :] - a[None, :, :]  # (N, M, 2)
    t = np.clip(np.sum(ap * ab, axis=2) / np.sum(ab * ab, axis=1), 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    dist = np.linalg.norm(points[:, None, :] - closest, axis=2).min(axis=1)
    # Even-odd rule for inside.
    y = points[:, 1][:, None]
    crosses = (a[:, 1][None] > y) != (b[:, 1][None] > y)
    x_at = (
        a[:, 0][None]
        + (y - a[:, 1][None]) * ab[:, 0][None] / np.where(ab[:, 1] == 0.0, 1.0, ab[:, 1])[None]
    )
    inside = np.sum(crosses & (points[:, 0][:, None] < x_at), axis=1) % 2 == 1
    return np.where(inside, -dist, dist)


def polygon_signed_distance_xy(
    vertices: Sequence[tuple[float, float]], x: float, y: float
) -> float:
    """:func:`polygon_signed_distance` of one point, in plain floats (``vertices`` a list of
    ``(x, y)`` tuples)."""
    best = math.inf
    inside = False
    ax, ay = vertices[-1]
    for bx, by in vertices:
        ex, ey = bx - ax, by - ay
        t = ((x - ax) * ex + (y - ay) * ey) / (ex * ex + ey * ey)
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        d = math.hypot(x - ax - t * ex, y - ay - t * ey)
        best = min(best, d)
        if (ay > y) != (by > y) and x < ax + (y - ay) * ex / ey:
            inside = not inside
        ax, ay = bx, by
    return -best if inside else best


def _segments_intersect(p1, p2, p3, p4) -> bool:
    def orient(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    d1, d2 = orient(p3, p4, p1), orient(p3, p4, p2)
    d3, d4 = orient(p1, p2, p3), orient(p1, p2, p4)
    return d1 * d2 < 0 and d3 * d4 < 0


def polygon_is_simple(vertices: np.ndarray) -> bool:
    """True when no two non-adjacent edges cross and the area is not zero."""
    n = len(vertices)
    area = 0.5 * np.sum(
        vertices[:, 0] * np.roll(vertices[:, 1], -1) - np.roll(vertices[:, 0], -1) * vertices[:, 1]
    )
    if abs(area) < 1e-12:
        return False
    if len(np.unique(vertices, axis=0)) != n:
        return False
    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue
            if _segments_intersect(
                vertices[i], vertices[(i + 1) % n], vertices[j], vertices[(j + 1) % n]
            ):
                return False
    return True


def polyline_length(points: Sequence[Sequence[float]] | np.ndarray) -> float:
    """Sum of the segment lengths (m) of an (N, d) polyline; 0 for fewer than 2 points."""
    points = np.asarray(points, dtype=float)
    if len(points) < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
