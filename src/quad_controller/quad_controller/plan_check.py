"""Checks a plan must pass before the controller flies it (no ROS).

Anyone on the DDS domain can publish ``plan`` (docs/security.md), so a plan is data from
an untrusted peer: it is refused unless it is finite, short and sparse enough to design a
trajectory from in bounded time and memory, inside the field, and clear of every known
static obstacle and wall by the vehicle's radius. The refusal names the first reason
found (:class:`PlanRefusedError`, with a ``kind`` for counting); the caller keeps flying what
it had.

Two layers: :func:`checked_waypoints` needs nothing but the limits (:class:`PlanLimits`);
:class:`KnownWorld` adds the scenario's field, its static obstacles and the vehicle's
radius. Moving obstacles are not checked: where they will be when the vehicle gets
there is the planner's business, and checking where they are now would refuse the
planner's own replans around them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from apf_world.clearance import source_clearances, source_names
from apf_world.scenario import Scenario
from apf_world.world import default_obstacle_height

# Refusal kinds (counted per kind, logged at shutdown).
NOT_FINITE = 'not_finite'
MALFORMED = 'malformed'
TOO_LONG = 'too_long'
TOO_DENSE = 'too_dense'
OUT_OF_BOUNDS = 'out_of_bounds'
OBSTACLE = 'obstacle'
UNFLYABLE = 'unflyable'  # the trajectory design refused it (sample cap)

DUPLICATE_DISTANCE = 1e-9  # m: consecutive waypoints this close are one waypoint
CORNER_MARGIN = 0.1  # m beyond the vehicle radius that a cut corner keeps from what is known
SEGMENT_CHUNK = 256  # segments measured at once: bounds the clearance arrays' size


class PlanRefusedError(ValueError):
    """A plan the controller will not fly; the message says why, ``kind`` sorts it."""

    def __init__(self, kind: str, reason: str) -> None:
        super().__init__(reason)
        self.kind = kind


@dataclass(frozen=True)
class PlanLimits:
    """What a plan may ask of the controller (the node's parameters of the same names)."""

    max_waypoints: int = 100_000
    max_length: float = 1000.0  # m, the polyline's length
    min_spacing: float = 1e-4  # m, between consecutive waypoints once duplicates are dropped


def _point(p: np.ndarray) -> str:
    return '(' + ', '.join(f'{float(v):.3g}' for v in p) + ')'


def checked_waypoints(waypoints: np.ndarray, limits: PlanLimits) -> np.ndarray:
    """The plan as an (N, 3) array without consecutive duplicates, or :class:`PlanRefusedError`.

    Checked in order: shape, count (before any work that grows with it), finiteness,
    spacing, length.
    """
    points = np.asarray(waypoints, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise PlanRefusedError(
            MALFORMED, f'waypoints must be (N, 3) with N >= 1, got {points.shape}'
        )
    if len(points) > limits.max_waypoints:
        raise PlanRefusedError(
            TOO_LONG,
            f'{len(points)} waypoints, more than max_plan_waypoints {limits.max_waypoints}',
        )
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise PlanRefusedError(NOT_FINITE, f'waypoint {k} is not finite: {points[k].tolist()}')
    if len(points) == 1:
        return points
    with np.errstate(over='ignore', invalid='ignore'):  # 1e308 apart is too long, below
        steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    keep = np.concatenate(([True], steps > DUPLICATE_DISTANCE))
    points, steps = points[keep], steps[keep[1:]]
    if len(steps) and steps.min() < limits.min_spacing:
        k = int(np.argmin(steps))
        raise PlanRefusedError(
            TOO_DENSE,
            f'waypoints {k} and {k + 1} (after dropping duplicates) are {steps[k]:.2g} m apart, '
            f'closer than min_waypoint_spacing {limits.min_spacing:g} m',
        )
    length = float(steps.sum())
    if not math.isfinite(length) or length > limits.max_length:
        raise PlanRefusedError(
            TOO_LONG,
            f'path length {length:.4g} m, more than max_plan_length {limits.max_length:g} m',
        )
    return points


class KnownWorld:
    """The scenario's field and static obstacles, and the vehicle as a sphere of
    ``radius``: what a plan must stay clear of."""

    def __init__(self, scenario: Scenario, radius: float) -> None:
        if not math.isfinite(radius) or radius <= 0.0:
            raise ValueError(f'radius: must be positive, got {radius}')
        self.name = scenario.name
        self.bounds = scenario.field_bounds
        self.radius = float(radius)
        self.ceiling = default_obstacle_height(scenario.altitude)
        static = tuple(o for o in scenario.obstacles if not o.is_moving)
        self.moving = len(scenario.obstacles) - len(static)
        self._scenario = scenario.with_obstacles(static)
        self._names = list(source_names(self._scenario))

    def check(self, path: np.ndarray) -> None:
        """Refuse (:class:`PlanRefusedError`) a polyline (N, 3) that leaves the field, the
        altitudes from ``radius`` above the ground to the world's ceiling, or passes
        within ``radius`` of a static obstacle or a wall."""
        path = np.atleast_2d(np.asarray(path, dtype=float))
        x0, y0, x1, y1 = self.bounds
        outside = (path[:, 0] < x0) | (path[:, 0] > x1) | (path[:, 1] < y0) | (path[:, 1] > y1)
        if outside.any():
            k = int(np.argmax(outside))
            raise PlanRefusedError(
                OUT_OF_BOUNDS,
                f'waypoint {k} {_point(path[k])} is outside the field [{x0:g}, {x1:g}] x '
                f'[{y0:g}, {y1:g}] of scenario {self.name}',
            )
        z = path[:, 2]
        low, high = z < self.radius, z > self.ceiling
        if low.any() or high.any():
            k = int(np.argmax(low | high))
            where = (
                f'below the vehicle radius {self.radius:.3f} m above the ground'
                if low[k]
                else f"above the world's ceiling {self.ceiling:g} m (the obstacles' height)"
            )
            raise PlanRefusedError(OUT_OF_BOUNDS, f'waypoint {k} {_point(path[k])} is {where}')
        ends = path[:, :2]
        a, b = (ends[:-1], ends[1:]) if len(ends) > 1 else (ends, ends)
        self._check_segments(a, b, 'segment')

    def corner_room(self, points: np.ndarray) -> np.ndarray:
        """How far (m) the reference may leave each point (N, 3) of a polyline and still
        keep ``radius`` + CORNER_MARGIN from every static obstacle and wall: the room the
        trajectory's corners may be cut by (:data:`quad_controller.trajectory.CornerRoom`).
        Moving obstacles give no room and take none: the planner plans around where they
        are going, the reactive layer around where they are."""
        p = np.atleast_2d(np.asarray(points, dtype=float))[:, :2]
        cap = self.radius + CORNER_MARGIN + 2.0  # the node's largest open_corner_tolerance
        room = np.empty(len(p))
        for first in range(0, len(p), SEGMENT_CHUNK):
            chunk = p[first : first + SEGMENT_CHUNK]
            d = source_clearances(self._scenario, chunk, chunk, cap)
            room[first : first + SEGMENT_CHUNK] = d.min(axis=1)
        return room - self.radius - CORNER_MARGIN

    def check_link(self, start: np.ndarray, end: np.ndarray) -> None:
        """Refuse the straight flight from ``start`` (where the vehicle's motion is now)
        onto the plan at ``end`` when it passes within ``radius`` of something."""
        a = np.asarray(start, dtype=float)[None, :2]
        b = np.asarray(end, dtype=float)[None, :2]
        self._check_segments(a, b, 'the link from the vehicle onto the plan')

    def _check_segments(self, a: np.ndarray, b: np.ndarray, label: str) -> None:
        for first in range(0, len(a), SEGMENT_CHUNK):
            last = first + SEGMENT_CHUNK
            # Sources beyond ``radius`` read ``radius`` (the cap), so the test is strict,
            # as the simulator's collision test is.
            d = source_clearances(self._scenario, a[first:last], b[first:last], self.radius)
            rows, cols = np.nonzero(d < self.radius)
            if len(rows):
                k, j = int(rows[0]), int(cols[0])
                seg = first + k
                name = f'{label} {seg}' if label == 'segment' else label
                raise PlanRefusedError(
                    OBSTACLE,
                    f'{name} {_point(a[seg])} -> {_point(b[seg])} passes {d[k, j]:.3f} m from '
                    f'{self._names[j]}, within the vehicle radius {self.radius:.3f} m',
                )

    @staticmethod
    def checks_line(world: KnownWorld | None) -> str:
        """The controller's start-up words for the plan checks against ``world``."""
        if world is None:
            return 'plans not checked against a world (plan_world_check false)'
        moving = f'; {world.moving} moving obstacles not checked)' if world.moving else ')'
        radius = f'vehicle radius {world.radius:.3f} m'
        return f'plans checked against scenario {world.name} ({radius}{moving}'
