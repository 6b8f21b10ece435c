"""How planning time grows with field area, obstacle count and grid resolution; replans.

Seeded random fields (circles of radius 0.3-1.0 m and boxes up to 1.5 x 2.5 m, gains
0.5-5, the robot radius 0.37 m; start and goal at mid-height near the west and east
walls). For each configuration, over ``--seeds`` fields: how many reach the goal, and the
median planning time of the navigation function alone and of the default ``hybrid``
(verlet first). Times are also given as a ratio to the first row of their table (the
growth).

Then the choice of the grid search: the cost-to-go on the same grids by scipy's compiled
Dijkstra (the planner's: its predecessor tree is a descent that always ends at the goal)
and, when scikit-fmm is installed (bench/requirements.txt), by its fast marching
(``skfmm.travel_time``), which has less grid bias but no such tree.

Then replanning: a 14 x 6 m field is planned, one obstacle moves 0.3 m, and the plan is
made again from a third of the way along the first path; the median time of that replan.

    .venv/bin/python bench/bench_planner_scale.py [--seeds N]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import time
from dataclasses import replace

import numpy as np

from apf_common.argtypes import positive_int
from apf_planner.navigation import HALF_DIAGONAL, NavigationFunction, NavigationGrid
from apf_planner.planner import plan
from apf_world.scenario import Scenario, _parse_obstacle, parse_scenario

RADIUS = 0.37


def random_field(length: float, width: float, count: int, seed: int, **planner) -> Scenario:
    """``count`` obstacles drawn uniformly (those on the start or goal dropped)."""
    rng = np.random.default_rng(seed)
    start, goal = [1.0, width / 2.0], [length - 1.0, width / 2.0]
    ends = np.array([start, goal])
    obstacles = []
    while len(obstacles) < count:
        x, y = rng.uniform(1.5, length - 1.5), rng.uniform(0.5, width - 0.5)
        if rng.random() < 0.6:
            o = {'circle': {'center': [x, y], 'radius': float(rng.uniform(0.3, 1.0))}}
        else:
            w, h = rng.uniform(0.3, 1.5), rng.uniform(0.3, 2.5)
            o = {'polygon': [[x, y], [x + w, y], [x + w, y + h], [x, y + h]]}
        o['repulsive_gain'] = float(rng.uniform(0.5, 5.0))
        o['name'] = f'o{len(obstacles)}'
        obstacles.append(o)
    keep = [
        o
        for k, o in enumerate(obstacles)
        if _parse_obstacle(o, k, 1.0).signed_distance(ends).min() > RADIUS + 0.05
    ]
    return parse_scenario(
        {
            'name': f'{length:g}x{width:g}-{count}-{seed}',
            'field': {'size': [length, width]},
            'start': start,
            'goal': goal,
            'obstacles': keep,
            'planner': {'robot_radius': RADIUS, **planner},
        }
    )


def timed(scenario: Scenario, method: str, start: np.ndarray | None = None):
    t0 = time.perf_counter()
    result = plan(scenario, method, start=start)
    return time.perf_counter() - t0, result


def table(title: str, rows: list[tuple[str, list[Scenario]]]) -> None:
    print(f'\n{title}')
    print(f'| {"fields":<22} | n | reached | navigation ms | growth | hybrid ms | growth |')
    print('| --- | --- | --- | --- | --- | --- | --- |')
    base: list[float] = []
    for label, fields in rows:
        nav, hyb, reached = [], [], 0
        for s in fields:
            t, _ = timed(s, 'navigation')
            nav.append(t)
            t, r2 = timed(s, 'hybrid')
            hyb.append(t)
            reached += r2.success
        m = [statistics.median(nav) * 1e3, statistics.median(hyb) * 1e3]
        base = base or m
        print(
            f'| {label:<22} | {len(fields)} | {reached}/{len(fields)} | {m[0]:.1f} | '
            f'{m[0] / base[0]:.1f}x | {m[1]:.1f} | {m[1] / base[1]:.1f}x |'
        )


def grid_search_choice(seeds: int) -> None:
    try:
        import skfmm
    except ImportError:
        skfmm = None
    print('\nthe grid search: cost-to-go on the same grid (median ms)')
    print('| field | cells | scipy Dijkstra | scikit-fmm travel_time | ratio |')
    print('| --- | --- | --- | --- | --- |')
    for size, count, h in (
        ((14.0, 6.0), 10, 0.05),
        ((50.0, 50.0), 100, 0.1),
        ((100, 100), 500, 0.1),
    ):
        dj, fm = [], []
        for seed in range(seeds):
            s = random_field(size[0], size[1], count, seed)
            grid = NavigationGrid(s, h, RADIUS, 0.5, 1.0)
            safe = grid.clearance > RADIUS + HALF_DIAGONAL * h
            goal = grid.cell_of(s.goal)
            if not safe[goal]:
                continue
            t0 = time.perf_counter()
            NavigationFunction(grid, safe, goal, 0.25)
            dj.append(time.perf_counter() - t0)
            if skfmm is not None:
                phi = np.ma.MaskedArray(np.ones(grid.shape), mask=~safe)
                phi[goal] = -1.0
                speed = 1.0 / (1.0 + 0.25 * grid.penalty)
                t0 = time.perf_counter()
                skfmm.travel_time(phi, speed, dx=h)
                fm.append(time.perf_counter() - t0)
        if not dj:
            continue
        d = statistics.median(dj) * 1e3
        f = statistics.median(fm) * 1e3 if fm else math.nan
        cells = int(size[0] / h) * int(size[1] / h)
        print(
            f'| {size[0]:g} x {size[1]:g} m, {count} obst., h {h:g} m | {cells} | {d:.1f} | '
            f'{f:.1f} | {f / d:.2f} |'
        )


def replans(seeds: int) -> None:
    times, first = [], []
    for seed in range(seeds * 4):
        s = random_field(14.0, 6.0, 10, 100 + seed)
        t, r = timed(s, 'hybrid')
        if not r.success or not s.obstacles:
            continue
        first.append(t)
        k = len(r.waypoints) // 3
        moved = list(s.obstacles)
        moved[0] = moved[0].translated(np.array([0.0, 0.3]))
        changed = replace(s, obstacles=tuple(moved))
        if changed.obstacles[0].signed_distance(r.waypoints[k])[0] <= RADIUS + 0.01:
            continue
        t, _ = timed(changed, 'hybrid', start=r.waypoints[k])
        times.append(t)
    print(
        f'\nreplan on a changed 14 x 6 m field (one obstacle moved 0.3 m), hybrid: median '
        f'{statistics.median(times) * 1e3:.1f} ms, p95 {np.percentile(times, 95) * 1e3:.1f} ms '
        f'over {len(times)} (first plans: median {statistics.median(first) * 1e3:.1f} ms)'
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=positive_int, default=5, help='fields per configuration')
    args = parser.parse_args()
    machine = f'{platform.machine()}, {os.cpu_count()} cores'
    print(f'machine: {machine}, Python {platform.python_version()}')
    n = args.seeds
    table(
        'field area (one obstacle per 20 m^2; grid 0.1 m, coarsened to at most 250,000 cells)',
        [
            (
                f'{a:g} x {b:g} m, {round(a * b / 20)} obst.',
                [random_field(a, b, round(a * b / 20), s) for s in range(n)],
            )
            for a, b in ((14, 6), (28, 12), (50, 50), (100, 100))
        ],
    )
    table(
        'obstacle count (100 x 100 m)',
        [
            (f'{c} obstacles', [random_field(100, 100, c, s) for s in range(n)])
            for c in (10, 50, 200, 500)
        ],
    )
    table(
        'grid resolution (14 x 6 m, 10 obstacles)',
        [
            (
                f'grid {h:g} m',
                [
                    random_field(
                        14, 6, 10, s, grid_resolution=h, min_grid_resolution=min(h, 0.0125)
                    )
                    for s in range(n)
                ],
            )
            for h in (0.2, 0.1, 0.05, 0.025)
        ],
    )
    grid_search_choice(n)
    replans(n)


if __name__ == '__main__':
    main()
