"""Planning against where the moving obstacles are going (beyond the paper). No ROS.

The paper's field (section II) is static: the planner sees each obstacle where it is when
the plan is made. A moving obstacle is replaced here by the region it sweeps over the
next ``horizon`` seconds at its velocity (bouncing off the walls as the simulator moves
it, :mod:`apf_world.motion`): a circle becomes a capsule (as a polygon around it), a
polygon the convex hull of its positions, one piece per straight stretch between bounces.
The paper's field, the Verlet heuristic and the navigation function then plan around the
swept regions exactly as around static obstacles: every method works unchanged, and a
scenario with no moving obstacle is planned exactly as before.

A path clear of the swept region is clear of the obstacle over the horizon, whenever the
vehicle passes. The sweep is cut where it would come within the robot's radius (plus
``clearance_margin``) of the start or of the goal: an obstacle heading for the vehicle is
planned around as far as it gets before it reaches the vehicle (the vehicle's reactive
layer deals with what comes closer), and one crossing the goal does not make the goal
unreachable for a whole horizon.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from apf_common.limits import MAX_EVALUATION_CELLS
from apf_world.motion import circle_centers, trajectory
from apf_world.scenario import Obstacle, Scenario

SAMPLE_PERIOD = 0.05  # s between the positions the sweep is built from
ARC_SEGMENTS = 6  # polygon edges around each half circle of a capsule
MIN_SWEEP = 1e-3  # m: a shorter sweep keeps the circle as it is
EARLY_SLACK = 0.5  # s: the vehicle may be somewhere this much before its speed limit allows
LATE_FACTOR = 1.5  # the vehicle gets somewhere at 1 / LATE_FACTOR of its speed limit or faster
LATE_SLACK = 1.0  # s: ... and this much later (the trajectory starts from rest)
CHECK_SPACING = 0.1  # m between the points of a path checked for conflicts
CONFLICT_MARGIN = 0.3  # m beyond the robot radius: a moving obstacle this close conflicts
END_ROOM = 0.1  # m: sweeps keep robot_radius + clearance_margin + this from the start and goal


def _capsule(center_a: np.ndarray, center_b: np.ndarray, radius: float) -> np.ndarray:
    """A convex polygon that contains the circle of ``radius`` swept from ``center_a`` to
    ``center_b``: its half circles circumscribed by ARC_SEGMENTS edges each."""
    d = center_b - center_a
    theta = math.atan2(d[1], d[0])
    step = math.pi / ARC_SEGMENTS
    r = radius / math.cos(step / 2.0)
    angles_b = theta - math.pi / 2.0 + (np.arange(ARC_SEGMENTS) + 0.5) * step
    angles_a = angles_b + math.pi
    ring_b = center_b + r * np.column_stack([np.cos(angles_b), np.sin(angles_b)])
    ring_a = center_a + r * np.column_stack([np.cos(angles_a), np.sin(angles_a)])
    return np.vstack([ring_b, ring_a])


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (Andrew's monotone chain), counter-clockwise, no repeated vertex."""
    pts = sorted({(round(float(x), 9), round(float(y), 9)) for x, y in points})
    if len(pts) < 3:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _swept(first: Obstacle, last: Obstacle, name: str) -> Obstacle:
    """The region ``first`` sweeps in a straight line to ``last`` (a convex polygon)."""
    if first.is_circle:
        if np.linalg.norm(last.center - first.center) < MIN_SWEEP:
            return replace(first, name=name)
        vertices = _capsule(first.center, last.center, float(first.radius))
    else:
        vertices = _hull(np.vstack([first.vertices, last.vertices]))
    return Obstacle(name, first.repulsive_gain, vertices=vertices, velocity=first.velocity.copy())


def _pieces(track: list[Obstacle], name: str) -> list[Obstacle]:
    """The swept regions of a sampled track, one per straight stretch between bounces."""
    pieces: list[Obstacle] = []
    first = track[0]
    for k in range(1, len(track)):
        if not np.array_equal(track[k].velocity, track[k - 1].velocity):
            pieces.append(_swept(first, track[k - 1], name))
            first = track[k - 1]
    pieces.append(_swept(first, track[-1], name))
    return pieces


def _keeps_clear(obstacle: Obstacle, points: list[np.ndarray], distance: float) -> bool:
    return all(float(obstacle.signed_distance(p)[0]) > distance for p in points)


def _arrival_window(distance: float, speed: float) -> tuple[float, float]:
    """When the vehicle may be ``distance`` (m) from where it is now: not before it could
    fly there at ``speed`` (less EARLY_SLACK), not after it would at half of it (plus
    LATE_SLACK: the trajectory starts from rest and slows at corners)."""
    return distance / speed - EARLY_SLACK, LATE_FACTOR * distance / speed + LATE_SLACK


def swept_obstacles(
    scenario: Scenario,
    horizon: float,
    start: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    speed: float = 0.0,
    only: set[str] | None = None,
) -> tuple[Obstacle, ...]:
    """The scenario's obstacles with each moving one replaced by what it sweeps over the
    next ``horizon`` s (several pieces when it bounces or, with ``speed``, when the vehicle
    cannot be near it for a while: the first keeps the obstacle's name, the next ones are
    named ``<name>@1``, ``<name>@2``, ...). Static ones are kept as they are, in their
    order; the pieces follow their obstacle.

    ``speed`` > 0 (m/s, the vehicle's speed limit): keep only the positions at times the
    vehicle may be there, by :func:`_arrival_window` of their distance from ``start``
    (where the obstacle will be when the vehicle gets there); 0: the whole horizon.
    ``only``: sweep just the moving obstacles of these names (the others stay as they are).
    """
    if horizon <= 0.0 or not any(o.is_moving for o in scenario.obstacles):
        return scenario.obstacles
    start = np.asarray(scenario.start if start is None else start, dtype=float)
    goal = np.asarray(scenario.goal if goal is None else goal, dtype=float)
    keep_clear = scenario.planner.robot_radius + scenario.planner.clearance_margin + END_ROOM
    ends = [start, goal]
    out: list[Obstacle] = []
    for o in scenario.obstacles:
        if not o.is_moving or (only is not None and o.name not in only):
            out.append(o)
            continue
        track = trajectory(o, horizon, SAMPLE_PERIOD, scenario.field_size, scenario.field_origin)
        keep = [True] * len(track)
        for k, at in enumerate(track):
            if k == 0:
                # Where it is now stays, even at the start (the plan then fails), unless,
                # with time along the path, the vehicle cannot be there yet: a mover on
                # the goal now, gone when the vehicle gets there, blocks nothing.
                if speed > 0.0:
                    early, _ = _arrival_window(max(float(at.signed_distance(start)[0]), 0.0),
                                               speed)  # fmt: skip
                    keep[0] = early <= 0.0 or _keeps_clear(at, [goal], keep_clear)
                continue
            if not _keeps_clear(at, [start], keep_clear):
                keep[k:] = [False] * (len(track) - k)  # it reaches the vehicle: cut here
                break
            if not _keeps_clear(at, [goal], keep_clear):
                keep[k] = False
            elif speed > 0.0:
                early, late = _arrival_window(max(float(at.signed_distance(start)[0]), 0.0), speed)
                keep[k] = early <= k * SAMPLE_PERIOD <= late
        pieces: list[Obstacle] = []
        for run in _runs(track, keep):
            # The capsules' polygons reach a little beyond the circles: shorten the run
            # until its pieces keep clear of the start and the goal too.
            swept = _pieces(run, o.name)
            while len(run) > 1 and not all(_keeps_clear(p, ends, keep_clear) for p in swept):
                near_first = min(float(run[0].signed_distance(e)[0]) for e in ends)
                near_last = min(float(run[-1].signed_distance(e)[0]) for e in ends)
                run = run[1:] if near_first < near_last else run[:-1]
                swept = _pieces(run, o.name)
            if run[0] is track[0] or all(_keeps_clear(p, ends, keep_clear) for p in swept):
                pieces += swept
        for k, piece in enumerate(pieces):
            out.append(piece if k == 0 else replace(piece, name=f'{o.name}@{k}'))
    return tuple(out)


def _runs(track: list[Obstacle], keep: list[bool]) -> list[list[Obstacle]]:
    """The stretches of consecutive kept samples."""
    runs: list[list[Obstacle]] = []
    current: list[Obstacle] = []
    for at, kept in zip(track, keep, strict=True):
        if kept:
            current.append(at)
        elif current:
            runs.append(current)
            current = []
    if current:
        runs.append(current)
    return runs


def conflicts(scenario: Scenario, waypoints: np.ndarray, horizon: float, speed: float) -> set[str]:
    """The moving obstacles that come within ``robot_radius`` + CONFLICT_MARGIN of the path
    ``waypoints`` (N, 2) at a time the vehicle may be there: each point of the path (every
    CHECK_SPACING along it) at the :func:`_arrival_window` of its distance along the path,
    flown at ``speed``, against the obstacle over the next ``horizon`` s."""
    waypoints = np.atleast_2d(np.asarray(waypoints, dtype=float))
    if len(waypoints) > 1:
        seg = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
        arc = np.concatenate(([0.0], np.cumsum(seg)))
        spacing = max(CHECK_SPACING, arc[-1] / MAX_EVALUATION_CELLS)  # the memory budget
        s = np.arange(0.0, arc[-1] + spacing, spacing).clip(max=arc[-1])
        points = np.column_stack([np.interp(s, arc, waypoints[:, k]) for k in range(2)])
    else:
        s, points = np.zeros(1), waypoints[:1]
    early, late = _arrival_window(s, speed)
    reach = scenario.planner.robot_radius + CONFLICT_MARGIN
    out: set[str] = set()
    for o in scenario.obstacles:
        if not o.is_moving:
            continue
        if o.is_circle:  # every vehicle of a fleet: its track's centres, all at once
            if _circle_conflicts(o, horizon, scenario, points, early, late, reach):
                out.add(o.name)
            continue
        track = trajectory(o, horizon, SAMPLE_PERIOD, scenario.field_size, scenario.field_origin)
        for k, at in enumerate(track):
            tau = k * SAMPLE_PERIOD
            when = (early <= tau) & (tau <= late)
            if when.any() and (at.signed_distance(points[when]) <= reach).any():
                out.add(o.name)
                break
    return out


def _circle_conflicts(
    circle: Obstacle,
    horizon: float,
    scenario: Scenario,
    points: np.ndarray,
    early: np.ndarray,
    late: np.ndarray,
    reach: float,
) -> bool:
    """Whether the moving ``circle`` comes within ``reach`` of one of ``points`` at a time
    in its window: what :func:`conflicts` asks of its track, the same distances to the bit,
    a block of samples at a time within the memory budget."""
    centers = circle_centers(
        circle, horizon, SAMPLE_PERIOD, scenario.field_size, scenario.field_origin
    )
    rows = max(1, MAX_EVALUATION_CELLS // max(1, len(points)))
    for first in range(0, len(centers), rows):
        block = centers[first : first + rows]
        tau = np.arange(first, first + len(block))[:, None] * SAMPLE_PERIOD
        when = (early[None, :] <= tau) & (tau <= late[None, :])
        if not when.any():
            continue
        distance = np.linalg.norm(points[None, :, :] - block[:, None, :], axis=2) - circle.radius
        if (when & (distance <= reach)).any():
            return True
    return False


def predicted_scenario(
    scenario: Scenario,
    horizon: float,
    start: np.ndarray | None = None,
    speed: float = 0.0,
    only: set[str] | None = None,
) -> Scenario:
    """The scenario with its moving obstacles swept over ``horizon`` s
    (:func:`swept_obstacles`, ``speed`` the vehicle's, ``only`` those obstacles); the
    scenario itself when nothing moves."""
    obstacles = swept_obstacles(scenario, horizon, start, speed=speed, only=only)
    if obstacles is scenario.obstacles:
        return scenario
    return scenario.with_obstacles(obstacles)
