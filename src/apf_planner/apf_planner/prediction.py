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

from apf_world.motion import trajectory
from apf_world.scenario import Obstacle, Scenario

SAMPLE_PERIOD = 0.05  # s between the positions the sweep is built from
ARC_SEGMENTS = 6  # polygon edges around each half circle of a capsule
MIN_SWEEP = 1e-3  # m: a shorter sweep keeps the circle as it is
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


def swept_obstacles(
    scenario: Scenario,
    horizon: float,
    start: np.ndarray | None = None,
    goal: np.ndarray | None = None,
) -> tuple[Obstacle, ...]:
    """The scenario's obstacles with each moving one replaced by what it sweeps over the
    next ``horizon`` s (several pieces when it bounces: the first keeps the obstacle's
    name, the next ones are named ``<name>@1``, ``<name>@2``, ...). Static ones are kept
    as they are, in their order; the pieces follow their obstacle."""
    if horizon <= 0.0 or not any(o.is_moving for o in scenario.obstacles):
        return scenario.obstacles
    start = np.asarray(scenario.start if start is None else start, dtype=float)
    goal = np.asarray(scenario.goal if goal is None else goal, dtype=float)
    keep_clear = scenario.planner.robot_radius + scenario.planner.clearance_margin + END_ROOM
    ends = [start, goal]
    out: list[Obstacle] = []
    for o in scenario.obstacles:
        if not o.is_moving:
            out.append(o)
            continue
        track = trajectory(o, horizon, SAMPLE_PERIOD, scenario.field_size)
        # Cut the sweep before it reaches the start or the goal (kept when it is there now).
        cut = len(track)
        for k, at in enumerate(track):
            if not _keeps_clear(at, ends, keep_clear):
                cut = k
                break
        pieces = _pieces(track[: max(cut, 1)], o.name)
        # The capsules' polygons reach a little beyond the circles: shorten the sweep
        # until every piece keeps clear of the start and the goal too.
        while cut > 1 and not all(_keeps_clear(p, ends, keep_clear) for p in pieces):
            cut -= 1
            pieces = _pieces(track[:cut], o.name)
        for k, piece in enumerate(pieces):
            out.append(piece if k == 0 else replace(piece, name=f'{o.name}@{k}'))
    return tuple(out)


def predicted_scenario(
    scenario: Scenario, horizon: float, start: np.ndarray | None = None
) -> Scenario:
    """The scenario with its moving obstacles swept over ``horizon`` s
    (:func:`swept_obstacles`); the scenario itself when nothing moves."""
    obstacles = swept_obstacles(scenario, horizon, start)
    if obstacles is scenario.obstacles:
        return scenario
    return scenario.with_obstacles(obstacles)
