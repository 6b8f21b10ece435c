"""Swarms through the cores against ORCA: the antipodal ring swap, corridors, bottlenecks and
random fleets among obstacles, with a judge of their own.

Each field is flown twice in the same run:

- **cores**: the fleet in-process in lockstep through the same cores as its nodes
  (bench/fleet_cores.py: the planner with the fleet's rules, its tie-break and give-way,
  the controller with its reactive layer at 50 Hz, the simulator's dynamics).
- **ORCA**: RVO2 (the ``pyrvo`` wheel) with holonomic discs of the vehicle's collision
  radius (``quad_model.vehicle.vehicle_radius``) and the controller's ``max_speed``, the
  same starts, goals and obstacles (circles as circumscribed 32-gons, the walls as
  boxes outside the field). ORCA has no planner: each disc's preferred velocity points
  along a static route planned by the same planner (RVO2's roadmap example does the
  same with its roadmap), at ``max_speed``, slowing into the goal.

The judge is this script's own geometry on the recorded positions (every 0.02 s for the
cores, every ORCA step), not the code under test: a contact is two centres closer than
twice the radius, or a centre closer than the radius to an obstacle or a wall, by more
than 1 mm (ORCA's discs touch); a vehicle
reaches when it comes within the mission's goal tolerance (0.25 m) and stays; its time
is when it came there, over the straight-line time (distance / ``max_speed``).

    python bench/bench_swarm.py [--quick] [--seed N] [--jobs N] [--rings 4 8 16 32]

The rings: N vehicles evenly on a circle (radius the larger of 8 m and 1.5 m x N / 2 pi,
so that neighbours start 1.5 m apart), each flying to the opposite point (RVO2's Circle
example). The other classes are drawn from ``--seed``: corridors and random fleets as
bench/bench_fleet.py draws them, bottlenecks here (a wall across the field with a gap
that fits one vehicle, half the fleet on each side).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from apf_planner.planner import plan
from apf_world.scenario import parse_scenario
from quad_controller.trajectory import TrajectoryLimits
from quad_model.vehicle import load_vehicle_params, vehicle_radius

sys.path.insert(0, str(Path(__file__).parent))

from bench_fleet import ROBOT_RADIUS, make_fleet
from fleet_cores import fly_fleet

RADIUS = vehicle_radius(load_vehicle_params(None))  # m, the collision sphere
MAX_SPEED = TrajectoryLimits().max_speed  # m/s, the controller's
GOAL_TOLERANCE = 0.25  # m, the mission's (apf_common.contracts.hover.GoalCriteria)
RING_SPACING = 1.5  # m between neighbours on a ring, at least
RING_RADIUS = 8.0  # m, at least: legs of 16 m
# RVO2's Circle example scaled to the vehicle: its neighbour distance is 10 radii.
ORCA_STEP = 0.1  # s
ORCA_NEIGHBOUR_DISTANCE = 10.0 * RADIUS  # m
ORCA_MAX_NEIGHBOURS = 10
ORCA_TIME_HORIZON = 5.0  # s, other agents
ORCA_TIME_HORIZON_OBSTACLES = 2.0  # s
ORCA_PERTURBATION = 0.01  # m/s: RVO2's 1e-4 leaves the exact rings deadlocked
TOUCH = 1e-3  # m: an overlap deeper than this is a contact (ORCA's discs touch)
CIRCLE_SIDES = 32


# --- fields -------------------------------------------------------------------------------
def ring(n: int) -> dict:
    """``n`` vehicles on a ring, each flying to the opposite point."""
    radius = max(RING_RADIUS, RING_SPACING * n / (2.0 * math.pi))
    size = 2.0 * radius + 4.0
    c = size / 2.0
    vehicles = []
    for k in range(n):
        a = 2.0 * math.pi * k / n
        s = [c + radius * math.cos(a), c + radius * math.sin(a)]
        g = [c - radius * math.cos(a), c - radius * math.sin(a)]
        vehicles.append({'name': f'uav{k + 1}', 'start': s, 'goal': g})
    return _scenario(f'ring_{n}', [size, size], vehicles, [])


def bottleneck(n: int, rng: np.random.Generator) -> dict:
    """A wall across a 12 x 8 m field with one gap that fits one vehicle; half the fleet
    on each side, each flying to the other side."""
    gap = float(rng.uniform(0.9, 1.2))
    y = float(rng.uniform(2.5, 5.5))
    x0, x1 = 5.8, 6.2
    obstacles = [
        {'name': 'south', 'polygon': [[x0, 0.0], [x1, 0.0], [x1, y - gap / 2], [x0, y - gap / 2]]},
        {'name': 'north', 'polygon': [[x0, y + gap / 2], [x1, y + gap / 2], [x1, 8.0], [x0, 8.0]]},
    ]
    rows = np.linspace(1.5, 6.5, max(2, (n + 1) // 2))
    rng.shuffle(rows)
    vehicles = []
    for k in range(n):
        left = k % 2 == 0
        row = float(rows[k // 2])
        other = float(rows[(k // 2 + 1) % len(rows)])
        s, g = ([1.5, row], [10.5, other]) if left else ([10.5, row], [1.5, other])
        vehicles.append({'name': f'uav{k + 1}', 'start': s, 'goal': g})
    return _scenario(f'bottleneck_{n}', [12.0, 8.0], vehicles, obstacles)


def _scenario(name: str, size, vehicles, obstacles) -> dict:
    raw = {
        'name': name,
        'field': {'size': size},
        'altitude': 1.0,
        'vehicles': vehicles,
        'obstacles': obstacles,
        'planner': {'robot_radius': ROBOT_RADIUS},
    }
    parse_scenario(raw)  # a valid scenario, or the bench stops here
    return raw


def fields(quick: bool, seed: int, rings: list[int]) -> list[tuple[str, dict]]:
    rng = np.random.default_rng(seed)
    per = 1 if quick else 3
    out = [('ring', ring(n)) for n in (r for r in rings if not quick or r <= 8)]
    out += [('corridor', make_fleet('corridor', 2, rng)) for _ in range(per)]
    out += [('bottleneck', bottleneck(n, rng)) for n in (2, 4) for _ in range(per)]
    out += [('random', make_fleet('random', n, rng)) for n in (4, 8) for _ in range(per)]
    return out


# --- the judge ------------------------------------------------------------------------------
def _polygon_distance(vertices: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Signed distance of points ``p`` (K, 2) to a polygon's boundary, < 0 inside."""
    a, b = vertices, np.roll(vertices, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum('kni,ni->kn', p[:, None] - a[None], ab) / (ab * ab).sum(1), 0, 1)
    d = np.hypot(*(p[:, None] - (a[None] + t[..., None] * ab[None])).transpose(2, 0, 1))
    y = p[:, 1][:, None]
    crosses = (a[None, :, 1] > y) != (b[None, :, 1] > y)
    dy = np.where(ab[:, 1] == 0.0, 1.0, ab[:, 1])
    x_at = a[None, :, 0] + (y - a[None, :, 1]) * ab[None, :, 0] / dy[None]
    inside = (crosses & (p[:, 0][:, None] < x_at)).sum(1) % 2 == 1
    return np.where(inside, -d.min(1), d.min(1))


def judge(raw: dict, times: np.ndarray, track: np.ndarray) -> dict:
    """The metrics of one flight from its positions ``track`` (T, N, 2) at ``times``."""
    n = track.shape[1]
    starts = np.array([v['start'] for v in raw['vehicles']], dtype=float)
    goals = np.array([v['goal'] for v in raw['vehicles']], dtype=float)
    hit = np.zeros(n, dtype=bool)
    gap = math.inf
    for i in range(n):
        for j in range(i + 1, n):
            d = np.hypot(*(track[:, i] - track[:, j]).T) - 2.0 * RADIUS
            gap = min(gap, float(d.min()))
            if (d < -TOUCH).any():
                hit[i] = hit[j] = True
    size = raw['field']['size']
    for i in range(n):
        p = track[:, i]
        walls = np.minimum.reduce([p[:, 0], p[:, 1], size[0] - p[:, 0], size[1] - p[:, 1]])
        clear = walls
        for o in raw['obstacles']:
            if 'circle' in o:
                c, r = np.array(o['circle']['center']), o['circle']['radius']
                clear = np.minimum(clear, np.hypot(*(p - c).T) - r)
            else:
                clear = np.minimum(clear, _polygon_distance(np.array(o['polygon'], float), p))
        hit[i] |= bool((clear < RADIUS - TOUCH).any())
    ratios = []
    for i in range(n):
        off = np.hypot(*(track[:, i] - goals[i]).T) > GOAL_TOLERANCE
        if off[-1]:
            continue
        last_off = np.flatnonzero(off)
        arrival = times[last_off[-1] + 1] if len(last_off) else times[0]
        straight = float(np.hypot(*(goals[i] - starts[i]))) / MAX_SPEED
        ratios.append(arrival / straight)
    return {
        'reached': len(ratios),
        'vehicles': n,
        'contacts': int(hit.sum()),
        'gap': gap,
        'ratios': ratios,
    }


# --- the flights ------------------------------------------------------------------------------
def max_time(raw: dict) -> float:
    legs = [math.dist(v['start'], v['goal']) for v in raw['vehicles']]
    return 3.0 * max(legs) / MAX_SPEED + 30.0


def fly_cores(raw: dict) -> tuple[np.ndarray, np.ndarray]:
    run = fly_fleet(parse_scenario(raw), max_time=max_time(raw))
    track = run.track[:, :, :2]
    return 0.02 * np.arange(len(track)), track


def _box(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float]]:
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]  # counter-clockwise, as RVO2 wants


def fly_orca(raw: dict) -> tuple[np.ndarray, np.ndarray]:
    import pyrvo

    scenario = parse_scenario(raw)
    sim = pyrvo.RVOSimulator(
        ORCA_STEP,
        ORCA_NEIGHBOUR_DISTANCE,
        ORCA_MAX_NEIGHBOURS,
        ORCA_TIME_HORIZON,
        ORCA_TIME_HORIZON_OBSTACLES,
        RADIUS,
        MAX_SPEED,
    )
    for o in raw['obstacles']:
        if 'circle' in o:
            (cx, cy), r = o['circle']['center'], o['circle']['radius']
            r /= math.cos(math.pi / CIRCLE_SIDES)  # circumscribed
            sim.add_obstacle(
                [
                    (cx + r * math.cos(a), cy + r * math.sin(a))
                    for a in np.linspace(0, 2 * math.pi, CIRCLE_SIDES, endpoint=False)
                ]
            )
        else:
            vertices = [tuple(v) for v in o['polygon']]
            area = sum(
                x0 * y1 - x1 * y0
                for (x0, y0), (x1, y1) in zip(vertices, vertices[1:] + vertices[:1], strict=True)
            )
            sim.add_obstacle(vertices if area > 0 else vertices[::-1])
    w, h = raw['field']['size']
    for box in (
        _box(-1, -1, w + 1, 0),
        _box(w, -1, w + 1, h + 1),
        _box(-1, h, w + 1, h + 1),
        _box(-1, -1, 0, h + 1),
    ):
        sim.add_obstacle(box)
    sim.process_obstacles()
    routes = []
    for spec in scenario.vehicles:
        seen = scenario.for_vehicle(spec.name).with_obstacles(scenario.obstacles)
        result = plan(seen, 'hybrid')
        routes.append(result.waypoints if result.success else np.array([spec.start, spec.goal]))
        sim.add_agent(tuple(float(v) for v in spec.start))
    nxt = [1] * len(routes)
    rng = np.random.default_rng(0)
    steps = round(max_time(raw) / ORCA_STEP)
    track = np.zeros((steps + 1, len(routes), 2))
    for k in range(steps + 1):
        for i in range(len(routes)):
            p = sim.get_agent_position(i)
            track[k, i] = (p.x, p.y)
        if k == steps:
            break
        for i, route in enumerate(routes):
            p = track[k, i]
            while nxt[i] < len(route) - 1 and math.dist(p, route[nxt[i]]) < 0.5:
                nxt[i] += 1
            to = route[min(nxt[i], len(route) - 1)] - p
            d = math.hypot(*to)
            speed = MAX_SPEED if nxt[i] < len(route) - 1 else min(MAX_SPEED, d / ORCA_STEP)
            v = to / d * speed if d > 1e-9 else np.zeros(2)
            # As RVO2's Blocks example: a tiny perturbation breaks the ring's symmetry.
            a, r = rng.uniform(0.0, 2.0 * math.pi), rng.uniform(0.0, ORCA_PERTURBATION)
            v = v + r * np.array([math.cos(a), math.sin(a)])
            sim.set_agent_pref_velocity(i, (float(v[0]), float(v[1])))
        sim.do_step()
    return ORCA_STEP * np.arange(steps + 1), track


def _job(args: tuple[str, str, dict]) -> tuple[str, str, dict, dict, float]:
    kind, method, raw = args
    started = time.monotonic()
    times, track = (fly_cores if method == 'cores' else fly_orca)(raw)
    return kind, method, raw, judge(raw, times, track), time.monotonic() - started


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--quick', action='store_true', help='rings of 4 and 8, a field each')
    parser.add_argument('--seed', type=int, default=2027)
    parser.add_argument('--rings', type=int, nargs='+', default=[4, 8, 16, 32])
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1)
    args = parser.parse_args(argv)
    drawn = fields(args.quick, args.seed, args.rings)
    jobs = [(kind, method, raw) for kind, raw in drawn for method in ('cores', 'ORCA')]
    jobs.sort(key=lambda j: -len(j[2]['vehicles']))  # the longest first
    machine = f'{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}'
    print(f'{len(drawn)} fields, seed {args.seed}, {args.jobs} jobs; machine: {machine}')
    print(f'vehicle radius {RADIUS:.4f} m, max_speed {MAX_SPEED:g} m/s', flush=True)
    started = time.monotonic()
    with multiprocessing.Pool(args.jobs) as pool:
        results = pool.map(_job, jobs, chunksize=1)
    print(f'({time.monotonic() - started:.0f} s)\n')
    print(
        '| field | vehicles | method | fields all reached | vehicles reached | contacts | '
        'smallest gap | time / straight-line, median / max | wall per field |'
    )
    print('| --- | --- | --- | --- | --- | --- | --- | --- | --- |')
    keys = sorted(
        {(k, len(r['vehicles'])) for k, _, r, _, _ in results},
        key=lambda kn: (['ring', 'corridor', 'bottleneck', 'random'].index(kn[0]), kn[1]),
    )
    for kind, n in keys:
        for method in ('cores', 'ORCA'):
            rows = [
                (m, w)
                for k, me, r, m, w in results
                if k == kind and me == method and len(r['vehicles']) == n
            ]
            full = sum(m['reached'] == m['vehicles'] for m, _ in rows)
            reached = sum(m['reached'] for m, _ in rows)
            ratios = [x for m, _ in rows for x in m['ratios']]
            ratio = f'{statistics.median(ratios):.2f} / {max(ratios):.2f}' if ratios else '-'
            wall = statistics.median(w for _, w in rows)
            print(
                f'| {kind} | {n} | {method} | {full}/{len(rows)} | {reached}/{n * len(rows)} | '
                f'{sum(m["contacts"] for m, _ in rows)} | '
                f'{min(m["gap"] for m, _ in rows):.3f} m | {ratio} | {wall:.0f} s |'
            )
    print(
        f'\nsmallest gap: between two collision spheres ({RADIUS:.4f} m), centres less '
        f'{2 * RADIUS:.4f} m; contacts: vehicles that touched another or an obstacle or wall.'
    )
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
