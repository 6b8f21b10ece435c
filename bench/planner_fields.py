"""Seeded fields for the planner bench: four random classes and ten classic traps.

Every field is a scenario mapping (docs/scenarios.md) on the paper's 14 x 6 m field, made
by :func:`make_field` from (seed, class, index) alone, so that the same field is planned
at every robot radius. The distributions are drawn wide on purpose (sizes, counts,
gains, positions), not tuned to any planner. Start and goal keep more than ``CLEAR``
from every obstacle and wall, so that they are valid at every benchmarked radius (the
one exception is ``goal_near``, whose goal is ``GOAL_GAP`` from the robot's surface).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from planner_geometry import Geometry, segment_segment_distance

from apf_world.scenario import paper_scenario

LX, LY = 14.0, 6.0  # Table I
CLEAR = 0.40  # m, start and goal from every obstacle and wall (> the 0.37 m robot)
GAP = 0.6  # m, least gap between the obstacles of the random classes (the paper's 0.6 m)
GOAL_GAP = 0.35  # m, goal_near: from the robot's surface to the obstacle
ATTEMPTS = 200

RANDOM_CLASSES = ('circles', 'polygons', 'mixed_gains', 'walls_corners')
TRAP_CLASSES = (
    'u_trap',
    'circle_on_line',
    'goal_near',
    'gap_0_7',
    'fence',
    'funnel_plug',
    'start_pocket',
    'corner_l',
    'slalom',
    'paper',
)
CLASSES = RANDOM_CLASSES + TRAP_CLASSES
# Share of the fields per class: 60 % random (four classes), 40 % traps (ten).
WEIGHTS = {**dict.fromkeys(RANDOM_CLASSES, 15), **dict.fromkeys(TRAP_CLASSES, 4)}

Shape = dict[str, Any]  # an obstacle mapping of the scenario format
Drawn = tuple[list[Shape], np.ndarray, np.ndarray]  # obstacles, start, goal


def allocate(total: int, classes: tuple[str, ...]) -> dict[str, int]:
    """Fields per class, in proportion to WEIGHTS (largest remainders), summing to total."""
    weight = sum(WEIGHTS[c] for c in classes)
    exact = {c: total * WEIGHTS[c] / weight for c in classes}
    counts = {c: int(v) for c, v in exact.items()}
    order = sorted(classes, key=lambda c: counts[c] - exact[c])
    for c in order[: total - sum(counts.values())]:
        counts[c] += 1
    return counts


def _circle(c: np.ndarray, r: float) -> Shape:
    return {'circle': {'center': [float(c[0]), float(c[1])], 'radius': float(r)}}


def _polygon(vertices: np.ndarray) -> Shape:
    return {'polygon': [[float(x), float(y)] for x, y in vertices]}


def _rotate(vertices: np.ndarray, angle: float, centre: np.ndarray) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return vertices @ np.array([[c, s], [-s, c]]) + centre


def _box(w: float, h: float) -> np.ndarray:
    return np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2.0


def _l_shape(a: float, b: float, t: float) -> np.ndarray:
    v = np.array([[0, 0], [a, 0], [a, t], [t, t], [t, b], [0, b]], dtype=float)
    return v - v.mean(axis=0)


def _u_shape(w: float, d: float, t: float) -> np.ndarray:
    """A U of outer width w (along y) and depth d (along x), thickness t, open towards -x."""
    v = np.array(
        [[0, 0], [d, 0], [d, w], [0, w], [0, w - t], [d - t, w - t], [d - t, t], [0, t]],
        dtype=float,
    )
    return v - np.array([d / 2, w / 2])


def _geometry(shapes: list[Shape]) -> Geometry:
    circles = [s['circle'] for s in shapes if 'circle' in s]
    return Geometry(
        size=np.array([LX, LY]),
        centres=np.array([c['center'] for c in circles], dtype=float).reshape(-1, 2),
        radii=np.array([c['radius'] for c in circles], dtype=float),
        polygons=[np.array(s['polygon'], dtype=float) for s in shapes if 'polygon' in s],
    )


def _inside_field(shape: Shape) -> bool:
    if 'circle' in shape:
        (x, y), r = shape['circle']['center'], shape['circle']['radius']
        return r <= x <= LX - r and r <= y <= LY - r
    v = np.array(shape['polygon'])
    return bool(np.all(v >= 0.0) and np.all(v[:, 0] <= LX) and np.all(v[:, 1] <= LY))


def _distance(a: Shape, b: Shape) -> float:
    """Exact gap between two obstacles (<= 0 when they overlap)."""
    if 'circle' in a and 'circle' in b:
        ca, cb = np.array(a['circle']['center']), np.array(b['circle']['center'])
        return float(np.linalg.norm(ca - cb)) - a['circle']['radius'] - b['circle']['radius']
    if 'circle' in b:
        a, b = b, a
    if 'circle' in a:
        c = np.array(a['circle']['center'])
        return float(_geometry([b]).signed_distance(c[None])[0]) - a['circle']['radius']
    va, vb = np.array(a['polygon']), np.array(b['polygon'])
    d = segment_segment_distance(
        va[:, None], np.roll(va, -1, axis=0)[:, None], vb[None], np.roll(vb, -1, axis=0)[None]
    ).min()
    if (
        _geometry([a]).signed_distance(vb[:1])[0] < 0
        or _geometry([b]).signed_distance(va[:1])[0] < 0
    ):
        return 0.0
    return float(d)


def _clearance(shapes: list[Shape], point: np.ndarray) -> float:
    return float(_geometry(shapes).signed_distance(np.asarray(point)[None])[0])


def _random_shape(rng: np.random.Generator, kind: str) -> Shape:
    centre = rng.uniform([1.0, 0.0], [13.0, LY])
    angle = float(rng.uniform(0.0, 2.0 * math.pi))
    if kind == 'circle':
        return _circle(centre, float(rng.uniform(0.2, 1.2)))
    if kind == 'box':
        v = _box(*rng.uniform(0.3, 2.5, size=2))
    elif kind == 'l':
        a, b = rng.uniform(0.8, 2.5, size=2)
        v = _l_shape(a, b, float(rng.uniform(0.2, 0.6)))
    else:
        v = _u_shape(
            float(rng.uniform(1.0, 2.5)), float(rng.uniform(0.8, 2.2)), rng.uniform(0.2, 0.5)
        )
    return _polygon(_rotate(v, angle, centre))


def _end_points(rng: np.random.Generator, corners: bool) -> tuple[np.ndarray, np.ndarray]:
    """Start near x = 1 and goal near x = 13, anywhere in y; or (corners) near the walls."""
    if not corners:
        start = rng.uniform([0.5, CLEAR], [1.5, LY - CLEAR])
        goal = rng.uniform([12.5, CLEAR], [13.5, LY - CLEAR])
        return start, goal
    points = []
    for west in (True, False):
        mode = rng.choice(['corner', 'end_wall', 'side_wall'])
        near = CLEAR + float(rng.uniform(0.005, 0.3))  # a wall's distance, just over CLEAR
        if mode == 'corner':
            x, y = near, CLEAR + float(rng.uniform(0.005, 0.3))
            y = y if rng.random() < 0.5 else LY - y
        elif mode == 'end_wall':
            x, y = near, float(rng.uniform(CLEAR, LY - CLEAR))
        else:
            x = float(rng.uniform(CLEAR, 2.0))
            y = near if rng.random() < 0.5 else LY - near
        points.append(np.array([x if west else LX - x, y]))
    return points[0], points[1]


def _random_field(rng: np.random.Generator, cls: str) -> Drawn:
    kinds = {
        'circles': ['circle'],
        'polygons': ['box', 'l', 'u'],
        'mixed_gains': ['circle', 'box', 'l', 'u'],
        'walls_corners': ['circle', 'box', 'l', 'u'],
    }[cls]
    # Circles take half of the mixed fields' draws.
    p = [0.5, 1 / 6, 1 / 6, 1 / 6] if len(kinds) == 4 else None
    start, goal = _end_points(rng, corners=cls == 'walls_corners')
    wanted = int(rng.integers(3, 16))
    shapes: list[Shape] = []
    for _ in range(ATTEMPTS):
        if len(shapes) == wanted:
            break
        shape = _random_shape(rng, str(rng.choice(kinds, p=p)))
        if not _inside_field(shape):
            continue
        if min(_clearance([shape], start), _clearance([shape], goal)) <= CLEAR:
            continue
        if all(_distance(shape, other) >= GAP for other in shapes):
            shapes.append(shape)
    if cls in ('mixed_gains', 'walls_corners'):
        for shape in shapes:
            shape['repulsive_gain'] = float(rng.uniform(0.5, 5.0))
    return shapes, start, goal


def _u_trap(rng: np.random.Generator, radius: float) -> Drawn:
    cx, cy = rng.uniform([5.0, 2.2], [9.0, 3.8])
    t = float(rng.uniform(0.2, 0.5))
    inner = float(rng.uniform(1.0, 2.0))
    u = _u_shape(inner + 2 * t, float(rng.uniform(0.8, 2.0)), t) + np.array([cx, cy])
    start = np.array([rng.uniform(0.6, 1.5), cy + rng.uniform(-0.3, 0.3)])
    goal = np.array([rng.uniform(12.5, 13.5), cy + rng.uniform(-0.3, 0.3)])
    return [_polygon(u)], start, goal


def _circle_on_line(rng: np.random.Generator, radius: float) -> Drawn:
    start, goal = _end_points(rng, corners=False)
    c = start + float(rng.uniform(0.3, 0.7)) * (goal - start)
    return [_circle(c, float(rng.uniform(0.4, 1.5)))], start, goal


def _goal_near(rng: np.random.Generator, radius: float) -> Drawn:
    start = rng.uniform([0.5, CLEAR], [1.5, LY - CLEAR])
    goal = rng.uniform([9.0, 1.0], [13.0, 5.0])
    heading = math.atan2(*(goal - start)[::-1])
    # The obstacle sits anywhere on the far half around the goal.
    angle = heading + float(rng.uniform(-math.pi / 2, math.pi / 2))
    u = np.array([math.cos(angle), math.sin(angle)])
    gap = radius + GOAL_GAP
    if rng.random() < 0.5:
        r = float(rng.uniform(0.3, 0.8))
        shape = _circle(goal + (gap + r) * u, r)
    else:
        w, h = rng.uniform(0.3, 1.6, size=2)
        # The face nearest the goal is perpendicular to u and centred on its line.
        shape = _polygon(_rotate(_box(w, h), angle, goal + (gap + w / 2) * u))
    return [shape], start, goal


def _gap_0_7(rng: np.random.Generator, radius: float) -> Drawn:
    x = float(rng.uniform(5.0, 9.0))
    t = float(rng.uniform(0.3, 1.0))
    y = float(rng.uniform(1.0, 5.0))  # the gap's centre
    lower = np.array([[x, 0.0], [x + t, 0.0], [x + t, y - 0.35], [x, y - 0.35]])
    upper = np.array([[x, y + 0.35], [x + t, y + 0.35], [x + t, LY], [x, LY]])
    start, goal = _end_points(rng, corners=False)
    return [_polygon(lower), _polygon(upper)], start, goal


def _fence(rng: np.random.Generator, radius: float) -> Drawn:
    start, goal = _end_points(rng, corners=False)
    x = float(rng.uniform(5.0, 9.0))
    r = float(rng.uniform(0.3, 0.6))
    y = start[1] + (x - start[0]) / (goal[0] - start[0]) * (goal[1] - start[1])
    y = float(np.clip(y, 3 * r + 0.6, LY - 3 * r - 0.6))
    shapes = [_circle(np.array([x, y + k * (2 * r + 0.6)]), r) for k in (-1, 0, 1)]
    return shapes, start, goal


def _funnel_plug(rng: np.random.Generator, radius: float) -> Drawn:
    mouth, throat = float(rng.uniform(2.5, 4.0)), float(rng.uniform(0.8, 1.4))
    t, length = float(rng.uniform(0.2, 0.4)), float(rng.uniform(1.5, 3.0))
    x0 = float(rng.uniform(4.0, 8.0))
    cy = float(rng.uniform(mouth / 2 + t, LY - mouth / 2 - t))
    x1 = x0 + length
    upper = np.array(
        [[x0, cy + mouth / 2], [x1, cy + throat / 2], [x1, cy + throat / 2 + t],
         [x0, cy + mouth / 2 + t]]
    )  # fmt: skip
    lower = upper * [1, -1] + [0, 2 * cy]
    r = float(rng.uniform(0.5, 0.8))
    plug = _circle(np.array([x1 + r + rng.uniform(0.1, 0.3), cy]), r)
    start = np.array([rng.uniform(0.6, 1.5), cy + rng.uniform(-0.5, 0.5)])
    goal = np.array([rng.uniform(12.5, 13.5), cy + rng.uniform(-0.5, 0.5)])
    return [_polygon(upper), _polygon(lower[::-1]), plug], start, goal


def _start_pocket(rng: np.random.Generator, radius: float) -> Drawn:
    """A block in front of the start with one or two arms back towards the west wall: the
    start sits in the pocket, whose ways out are between the arms' tips and the wall."""
    y0 = float(rng.uniform(1.6, 4.4))
    start = np.array([rng.uniform(0.5, 0.9), y0])
    tip = float(rng.uniform(0.8, 1.6))  # the arms end this far from the west wall
    base = max(tip, float(start[0])) + float(rng.uniform(0.4, 1.0))  # the face in front
    t, width = float(rng.uniform(0.2, 0.5)), float(rng.uniform(1.6, 3.0))
    depth = base + t - tip
    if rng.random() < 0.5:
        block = _u_shape(width, depth, t)
    else:  # one arm only, to the south or the north
        # Mirrored so that the bar faces the start, and to the north half of the time.
        block = _l_shape(depth, width, t) * [-1, 1 if rng.random() < 0.5 else -1]
        block = block - (block.min(axis=0) + block.max(axis=0)) / 2
    goal = np.array([rng.uniform(12.5, 13.5), rng.uniform(CLEAR, LY - CLEAR)])
    return [_polygon(block + np.array([tip + depth / 2, y0]))], start, goal


def _corner_l(rng: np.random.Generator, radius: float) -> Drawn:
    north = rng.random() < 0.5
    a, b = rng.uniform(1.6, 2.6, size=2)  # the arms' inner faces from the east/corner wall
    t = float(rng.uniform(0.2, 0.5))
    gaps = rng.uniform(0.85, 1.6, size=2)
    if rng.random() < 0.5:
        gaps[int(rng.integers(2))] = 0.0  # that arm reaches its wall
    gx, gy = gaps
    # Built for the north-east corner, mirrored for the south-east one.
    vertices = np.array(
        [[LX - a - t, LY - gy], [LX - a, LY - gy], [LX - a, LY - b], [LX - gx, LY - b],
         [LX - gx, LY - b - t], [LX - a - t, LY - b - t]]
    )  # fmt: skip
    goal = np.array(
        [LX - rng.uniform(CLEAR + 0.05, a - 0.5), LY - rng.uniform(CLEAR + 0.05, b - 0.5)]
    )
    start = rng.uniform([0.5, CLEAR], [1.5, LY - CLEAR])
    if not north:
        vertices = vertices[::-1] * [1, -1] + [0, LY]
        goal = goal * [1, -1] + [0, LY]
    return [_polygon(vertices)], start, goal


def _slalom(rng: np.random.Generator, radius: float) -> Drawn:
    xs = np.linspace(3.5, 10.5, 3) + rng.uniform(-0.7, 0.7, size=3)
    from_south = rng.random() < 0.5
    shapes = []
    for k, x in enumerate(xs):
        t = float(rng.uniform(0.2, 0.5))
        passage = float(rng.uniform(0.9, 1.8))
        y0, y1 = (0.0, LY - passage) if (k % 2 == 0) == from_south else (passage, LY)
        shapes.append(_polygon(np.array([[x, y0], [x + t, y0], [x + t, y1], [x, y1]])))
    start, goal = _end_points(rng, corners=False)
    return shapes, start, goal


def _paper(rng: np.random.Generator, radius: float, index: int) -> Drawn:
    paper = paper_scenario()
    jitter = 0.0 if index == 0 else 0.12  # the first is the embedded scenario itself
    shapes = []
    for o in paper.obstacles:
        c = o.center + rng.uniform(-jitter, jitter, size=2)
        c = np.clip(c, o.radius, [LX - o.radius, LY - o.radius])
        shapes.append(_circle(c, o.radius) | {'name': o.name, 'repulsive_gain': o.repulsive_gain})
    start = paper.start + rng.uniform(-jitter, jitter, size=2)
    goal = paper.goal + rng.uniform(-jitter, jitter, size=2)
    return shapes, start, goal


TRAPS: dict[str, Callable[[np.random.Generator, float], Drawn]] = {
    'u_trap': _u_trap,
    'circle_on_line': _circle_on_line,
    'goal_near': _goal_near,
    'gap_0_7': _gap_0_7,
    'fence': _fence,
    'funnel_plug': _funnel_plug,
    'start_pocket': _start_pocket,
    'corner_l': _corner_l,
    'slalom': _slalom,
}


def make_field(seed: int, cls: str, index: int, radius: float) -> dict[str, Any]:
    """The scenario mapping of field ``index`` of class ``cls``, planned at ``radius``.

    Drawn from a generator seeded by (seed, class, index) only: the same field at every
    radius (``goal_near`` moves its goal with the radius, to keep GOAL_GAP from the
    robot's surface). Redrawn until the start and goal are clear and every obstacle lies
    inside the field.
    """
    rng = np.random.default_rng([seed, CLASSES.index(cls), index])
    for _ in range(ATTEMPTS):
        if cls in RANDOM_CLASSES:
            shapes, start, goal = _random_field(rng, cls)
        elif cls == 'paper':
            shapes, start, goal = _paper(rng, radius, index)
        else:
            shapes, start, goal = TRAPS[cls](rng, radius)
        if not all(_inside_field(s) for s in shapes):
            continue
        if cls in RANDOM_CLASSES and len(shapes) < 3:
            continue
        if _clearance(shapes, start) <= CLEAR:
            continue
        # goal_near's goal is GOAL_GAP from the robot's surface by construction.
        goal_clear = _clearance(shapes, goal)
        if cls == 'goal_near':
            walls = min(goal[0], LX - goal[0], goal[1], LY - goal[1])
            if walls <= CLEAR or goal_clear < radius + GOAL_GAP - 1e-9:
                continue
        elif goal_clear <= CLEAR:
            continue
        break
    else:
        raise RuntimeError(f'{cls} {index}: no valid field in {ATTEMPTS} draws')
    obstacles = [{'name': s.pop('name', f'o{k}'), **s} for k, s in enumerate(shapes)]
    return {
        'name': f'{cls}_{index}',
        'field': {'size': [LX, LY]},
        'start': [float(v) for v in start],
        'goal': [float(v) for v in goal],
        'obstacles': obstacles,
    }
