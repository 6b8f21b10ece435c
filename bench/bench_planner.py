"""Benchmark of the APF planner: plain (Khatib) against the paper's Verlet heuristic.

Seeded random solvable fields (Table I-like: 14 x 6 m, circles at least 0.6 m apart, RFC
drawn from the paper's [0.6, 2.4, 5], AFC 0.8) plus classic traps (a U-shaped obstacle,
the goal close to an obstacle, a narrow gap). For each method: success rate, collisions
(must be 0), path length over the shortest collision-free path (computed here: Dijkstra
on a 0.1 m grid, 16-connected, then string-pulled), median planning time. Then the paper
scenario's median planning time against the paper's figures. The random fields and traps
plan for the paper's point robot (planner.robot_radius 0); the paper scenario for the
0.37 m robot it embeds.

    .venv/bin/python bench/bench_planner.py [--random N] [--seed S]
"""

from __future__ import annotations

import argparse
import heapq
import math
import os
import platform
import statistics
import time

import numpy as np

from apf_planner.planner import plan
from apf_world.scenario import Scenario, ScenarioError, paper_scenario, parse_scenario

GRID = 0.1  # m, Dijkstra resolution
METHODS = ('plain', 'verlet')
NEIGHBOURS = [
    (dx, dy)
    for dx in range(-2, 3)
    for dy in range(-2, 3)
    if (dx, dy) != (0, 0) and math.gcd(abs(dx), abs(dy)) == 1
]


def free_mask(scenario: Scenario, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres (nx, ny, 2) and which are outside every obstacle and the walls."""
    lx, ly = scenario.field_size
    xs = np.arange(resolution / 2, lx, resolution)
    ys = np.arange(resolution / 2, ly, resolution)
    gx, gy = np.meshgrid(xs, ys, indexing='ij')
    centres = np.stack([gx, gy], axis=-1)
    flat = centres.reshape(-1, 2)
    free = np.ones(len(flat), dtype=bool)
    for o in scenario.obstacles:
        free &= o.signed_distance(flat) > 0.0
    return centres, free.reshape(gx.shape)


def segment_free(scenario: Scenario, a: np.ndarray, b: np.ndarray) -> bool:
    """True when the segment a-b stays outside every obstacle (sampled every 2 cm)."""
    n = max(2, math.ceil(float(np.linalg.norm(b - a)) / 0.02) + 1)
    samples = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    return all(o.signed_distance(samples).min() > 0.0 for o in scenario.obstacles)


def shortest_path_length(scenario: Scenario) -> float:
    """Shortest collision-free path from start to goal: Dijkstra on a 16-connected grid,
    then shortened by line of sight (greedy string pulling on the exact obstacles), so the
    grid's direction error (up to ~3 %) does not make an APF path look shorter than the
    shortest. ``inf`` when unreachable.

    A grid edge is usable when the fine (GRID / 4) samples along it are all free.
    """
    _, free = free_mask(scenario, GRID)
    fine_res = GRID / 4
    _, fine = free_mask(scenario, fine_res)
    nx, ny = free.shape
    fx, fy = fine.shape

    def cell(p):
        return min(nx - 1, int(p[0] / GRID)), min(ny - 1, int(p[1] / GRID))

    def edge_free(i, j, di, dj):
        for t in (0.25, 0.5, 0.75):
            x = (i + 0.5 + t * di) * GRID
            y = (j + 0.5 + t * dj) * GRID
            if not fine[min(fx - 1, int(x / fine_res)), min(fy - 1, int(y / fine_res))]:
                return False
        return True

    start, goal = cell(scenario.start), cell(scenario.goal)
    dist = {start: 0.0}
    parent: dict[tuple[int, int], tuple[int, int]] = {}
    heap = [(0.0, start)]
    while heap:
        d, (i, j) = heapq.heappop(heap)
        if (i, j) == goal:
            break
        if d > dist.get((i, j), math.inf):
            continue
        for di, dj in NEIGHBOURS:
            a, b = i + di, j + dj
            if not (0 <= a < nx and 0 <= b < ny) or not free[a, b]:
                continue
            if not edge_free(i, j, di, dj):
                continue
            nd = d + GRID * math.hypot(di, dj)
            if nd < dist.get((a, b), math.inf):
                dist[(a, b)] = nd
                parent[(a, b)] = (i, j)
                heapq.heappush(heap, (nd, (a, b)))
    else:
        return math.inf
    cells = [goal]
    while cells[-1] != start:
        cells.append(parent[cells[-1]])
    points = [np.array([(c[0] + 0.5) * GRID, (c[1] + 0.5) * GRID]) for c in reversed(cells)]
    points = [scenario.start, *points[1:-1], scenario.goal]
    # Greedy string pulling: from each anchor, go as far along the grid path as is visible.
    length, anchor, k = 0.0, 0, 1
    while k < len(points):
        while k + 1 < len(points) and segment_free(scenario, points[anchor], points[k + 1]):
            k += 1
        length += float(np.linalg.norm(points[k] - points[anchor]))
        anchor, k = k, k + 1
    return length


def random_field(rng: np.random.Generator, index: int) -> Scenario | None:
    obstacles = []
    for k in range(int(rng.integers(3, 7))):
        for _ in range(50):
            c = rng.uniform([2.5, 0.6], [11.5, 5.4])
            r = float(rng.uniform(0.3, 1.0))
            if all(
                np.linalg.norm(c - o['circle']['center']) - r - o['circle']['radius'] >= 0.6
                for o in obstacles
            ):
                obstacles.append(
                    {
                        'name': f'o{k}',
                        'circle': {'center': [float(c[0]), float(c[1])], 'radius': r},
                        'repulsive_gain': float(rng.choice([0.6, 2.4, 5.0])),
                    }
                )
                break
    raw = {
        'name': f'random_{index}',
        'field': {'size': [14.0, 6.0]},
        'start': [float(rng.uniform(0.6, 1.5)), float(rng.uniform(0.6, 5.4))],
        'goal': [float(rng.uniform(12.5, 13.4)), float(rng.uniform(0.6, 5.4))],
        'obstacles': obstacles,
    }
    try:
        scenario = parse_scenario(raw)
    except ScenarioError:
        return None
    for point in (scenario.start, scenario.goal):
        if min(o.signed_distance(point)[0] for o in scenario.obstacles) < 0.6:
            return None
    return scenario


def trap_fields(rng: np.random.Generator) -> dict[str, list[Scenario]]:
    traps: dict[str, list[Scenario]] = {'u_shape': [], 'goal_near_obstacle': [], 'narrow_gap': []}
    for k in range(6):
        cx, cy = 7.0 + rng.uniform(-0.5, 0.5), 3.0 + rng.uniform(-0.3, 0.3)
        w, h, t = 1.2, 2.4, 0.3  # a U opening toward the start (west)
        u = [
            [cx - w, cy + h / 2],
            [cx + t, cy + h / 2],
            [cx + t, cy - h / 2],
            [cx - w, cy - h / 2],
            [cx - w, cy - h / 2 + t],
            [cx, cy - h / 2 + t],
            [cx, cy + h / 2 - t],
            [cx - w, cy + h / 2 - t],
        ]
        traps['u_shape'].append(
            parse_scenario(
                {
                    'name': f'u_{k}',
                    'field': {'size': [14.0, 6.0]},
                    'start': [1.0, float(cy + rng.uniform(-0.2, 0.2))],
                    'goal': [12.5, float(cy)],
                    'obstacles': [{'name': 'u', 'polygon': u, 'repulsive_gain': 2.4}],
                }
            )
        )
        gx, gy = 11.0 + rng.uniform(-1, 1), 3.0 + rng.uniform(-1, 1)
        r = 0.5
        clearance = float(rng.uniform(0.15, 0.35))
        angle = float(rng.uniform(-0.6, 0.6))  # the obstacle sits beyond the goal
        c = [gx + (r + clearance) * math.cos(angle), gy + (r + clearance) * math.sin(angle)]
        traps['goal_near_obstacle'].append(
            parse_scenario(
                {
                    'name': f'goal_near_{k}',
                    'field': {'size': [14.0, 6.0]},
                    'start': [1.0, float(rng.uniform(1.0, 5.0))],
                    'goal': [float(gx), float(gy)],
                    'obstacles': [
                        {
                            'name': 'near',
                            'circle': {'center': c, 'radius': r},
                            'repulsive_gain': float(rng.choice([2.4, 5.0])),
                        },
                    ],
                }
            )
        )
        gap = float(rng.uniform(0.6, 0.8))
        r = 0.8
        y0 = 3.0 + rng.uniform(-0.1, 0.1)
        traps['narrow_gap'].append(
            parse_scenario(
                {
                    'name': f'gap_{k}',
                    'field': {'size': [14.0, 6.0]},
                    'start': [1.0, float(y0)],
                    'goal': [13.0, float(y0)],
                    'obstacles': [
                        {
                            'name': 'upper',
                            'circle': {'center': [7.0, y0 + r + gap / 2], 'radius': r},
                            'repulsive_gain': 2.4,
                        },
                        {
                            'name': 'lower',
                            'circle': {'center': [7.0, y0 - r - gap / 2], 'radius': r},
                            'repulsive_gain': 5.0,
                        },
                    ],
                }
            )
        )
    return traps


def run_group(scenarios: list[Scenario]) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    shortest = [shortest_path_length(s) for s in scenarios]
    for method in METHODS:
        ok = collisions = 0
        ratios, times = [], []
        for s, best in zip(scenarios, shortest, strict=True):
            result = plan(s, method)
            times.append(result.plan_time_s)
            collisions += int(result.collided)
            if result.success:
                ok += 1
                # Completed to the goal itself: the plan stops within the goal tolerance.
                rest = float(np.linalg.norm(result.waypoints[-1] - s.goal))
                ratios.append((result.path_length_m + rest) / best)
        out[method] = {
            'n': len(scenarios),
            'success': ok / len(scenarios),
            'collisions': collisions,
            'length_ratio': statistics.median(ratios) if ratios else math.nan,
            'time_ms': statistics.median(times) * 1e3,
        }
    return out


def median_times(scenario: Scenario, runs: int) -> dict[str, float]:
    """Median planning time per method, the methods interleaved so load hits both alike."""
    times: dict[str, list[float]] = {m: [] for m in METHODS}
    for _ in range(runs):
        for method in METHODS:
            t0 = time.perf_counter()
            plan(scenario, method)
            times[method].append(time.perf_counter() - t0)
    return {m: statistics.median(t) for m, t in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--random', type=int, default=60, help='random fields (default 60)')
    parser.add_argument('--seed', type=int, default=2021, help='random seed (default 2021)')
    args = parser.parse_args()
    t_start = time.perf_counter()
    print(
        f'machine: {platform.machine()}, {os.cpu_count()} cores (shared), '
        f'Python {platform.python_version()}, numpy {np.__version__}'
    )
    rng = np.random.default_rng(args.seed)
    randoms: list[Scenario] = []
    index = 0
    while len(randoms) < args.random:
        s = random_field(rng, index)
        index += 1
        if s is not None and math.isfinite(shortest_path_length(s)):
            randoms.append(s)
    groups = {'random': randoms, **trap_fields(rng)}
    print(
        f'\n{"group":20} {"method":7} {"n":>3} {"success":>8} {"collisions":>10} '
        f'{"length/shortest":>16} {"median ms":>10}'
    )
    totals = {m: [0, 0, 0] for m in METHODS}
    for name, scenarios in groups.items():
        stats = run_group(scenarios)
        for method in METHODS:
            s = stats[method]
            totals[method][0] += round(s['success'] * s['n'])
            totals[method][1] += s['n']
            totals[method][2] += s['collisions']
            print(
                f'{name:20} {method:7} {s["n"]:>3} {s["success"]:>8.0%} {s["collisions"]:>10} '
                f'{s["length_ratio"]:>16.3f} {s["time_ms"]:>10.2f}'
            )
    for method in METHODS:
        ok, n, col = totals[method]
        print(f'{"all":20} {method:7} {n:>3} {ok / n:>8.0%} {col:>10}')
    ratio = (totals['verlet'][0] + 1e-9) / (totals['plain'][0] + 1e-9)
    print(f'verlet / plain successes: {ratio:.2f}x')

    paper = paper_scenario()
    print('\npaper scenario (reconstruction; the paper: 11.50 m, ~105 s)')
    medians = median_times(paper, 50)
    for method in METHODS:
        result = plan(paper, method)
        t = medians[method]
        print(
            f'  {method:7} {result.status:9} length {result.path_length_m:6.2f} m, '
            f'{len(result.local_minima)} local minima, median {t * 1e3:6.2f} ms over 50 runs '
            f'({t / medians["plain"]:.2f}x plain; the paper: 105 s), min clearance '
            f'{result.min_clearance_m:.3f} m (robot radius {result.robot_radius_m:g} m)'
        )
    verdict = 'met' if medians['verlet'] <= 0.010 else 'MISSED'
    print(f'  target: verlet median <= 10 ms on this machine: {verdict}')
    print(f'\nbench wall time {time.perf_counter() - t_start:.1f} s')


if __name__ == '__main__':
    main()
