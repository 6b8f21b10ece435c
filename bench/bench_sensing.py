"""Benchmark of flying on the LiDAR's scans: fields and real maps flown knowing nothing,
through the cores in lockstep (bench/sensing_cores.py), against the same flights knowing
the world.

What it measures, per case: whether the goal is reachable (the known world's plan reaches
it: `apf_planner.planner.plan`, hybrid), then two flights of the same vehicle, one told
the world (the mission's flight) and one told nothing but its field (`sensing: {mode:
lidar}`, 180 beams, 8 m, 10 Hz, 1 cm noise, 2 % dropouts, seeded per case); for each:
reached (the mission's hover rule), collided (the simulator's contact, or the flown track
within the vehicle's sphere of the true world's obstacles, map or walls, measured
segment by segment by `apf_world.clearance`, not by the simulator), the flight time and
the flown path length; for the sensed flight, the plans, the replans a scan found
blocked, and the built map against the truth (coverage of the free space, false
occupied, false free: `apf_planner.mapping.map_quality`).

- Fields: seeded fields of bench/planner_fields.py (its random classes and traps, the
  paper's 14 x 6 m field, robot radius 0.37 m) and two dead ends the vehicle cannot see
  the end of from outside (a scanner of 4 m): a U open towards the start, and a closed
  corridor along the way to the goal.
- Maps: the real maps of bench/maps (nav2's depot and warehouse, TurtleBot3's world,
  the smoothers' world; bench/maps/README.md), seeded start-goal pairs 3 to 15 m apart,
  each more than the robot radius and 0.1 m from every blocked cell.
- Targets: >= 95 % of the reachable goals reached flying on the scans, no collision,
  median flight time <= 1.5 x the known world's, each dead end entered and left.

Run (from the workspace):

    .venv/bin/python bench/bench_sensing.py [--fields N] [--pairs N] [--seed S]
        [--maps NAME ...] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from planner_fields import CLASSES, allocate, make_field
from sensing_cores import fly, quality

from apf_common.argtypes import positive_int
from apf_planner.planner import plan
from apf_world.occupancy import load_map
from apf_world.scenario import Scenario, ScenarioError, parse_scenario

MAPS = Path(__file__).resolve().parent / 'maps'
MAP_NAMES = ('depot', 'smoothers_world', 'turtlebot3_world', 'warehouse')
RADIUS = 0.37  # m: the robot (the vehicle's 0.3216 m sphere and a margin)
SENSING = {'mode': 'lidar', 'beams': 180, 'range': 8.0, 'rate': 10.0, 'noise': 0.01,
           'dropout': 0.02}  # fmt: skip
DEAD_END_RANGE = 4.0  # m: a scanner that cannot see a dead end's far end from outside it
PAIR_CLEARANCE = RADIUS + 0.1  # m from every blocked cell, at a start and a goal
PAIR_DISTANCE = (3.0, 15.0)  # m between a start and its goal
TIME_FACTOR = 3.0  # the sensed flight may take this x the known one's (plus SLACK) at most
SLACK = 40.0  # s
MAX_TIME = 200.0  # s of sim time for a flight knowing the world


def _box(name: str, x0: float, y0: float, x1: float, y1: float) -> dict[str, Any]:
    return {'name': name, 'polygon': [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]}


# (obstacles, the dead end's box (x0, y0, x1, y1) a track enters when it goes in)
DEAD_ENDS = {
    'u_dead_end': (
        [_box('arm_north', 4.0, 4.2, 9.2, 4.4), _box('arm_south', 4.0, 1.6, 9.2, 1.8),
         _box('back', 9.0, 1.6, 9.2, 4.4)],
        (5.0, 2.2, 9.0, 3.8),
    ),
    'closed_corridor': (
        [_box('north', 3.0, 3.8, 11.2, 4.0), _box('south', 3.0, 2.0, 11.2, 2.2),
         _box('end', 11.0, 2.0, 11.2, 4.0)],
        (4.0, 2.2, 11.0, 3.8),
    ),
}  # fmt: skip


@dataclass
class Row:
    """One case: its flights knowing the world and on the scans."""

    name: str
    kind: str  # field | dead_end | map
    reachable: bool
    known_time: float | None = None  # s, the hover rule held from; None: not reached
    known_length: float = math.nan
    known_collided: bool = False
    sensed_time: float | None = None
    sensed_length: float = math.nan
    sensed_collided: bool = False
    sensed_clearance: float = math.nan  # m, the track's least, from the vehicle's sphere
    plans: int = 0
    blocked: int = 0
    coverage: float = math.nan
    false_occupied: float = math.nan
    false_free: float = math.nan
    entered_and_left: bool | None = None  # a dead end: the track went in, then reached
    wall_s: float = 0.0

    @property
    def ratio(self) -> float:
        if self.known_time is None or self.sensed_time is None:
            return math.nan
        return self.sensed_time / self.known_time


def field_cases(count: int, seed: int) -> list[tuple[str, str, Scenario, Any]]:
    """Seeded fields of planner_fields at the robot radius, and the two dead ends."""
    cases = []
    for cls, n in allocate(count, CLASSES).items():
        for index in range(n):
            raw = make_field(seed, cls, index, RADIUS)
            raw['planner'] = {'robot_radius': RADIUS}
            raw['sensing'] = {**SENSING, 'seed': seed + len(cases)}
            try:
                cases.append((raw['name'], 'field', parse_scenario(raw), None))
            except ScenarioError as err:  # a start the vehicle's sphere does not fit
                print(f'  {raw["name"]}: skipped: {err}')
    for name, (obstacles, box) in DEAD_ENDS.items():
        raw = {
            'name': name, 'field': {'size': [14.0, 6.0]}, 'start': [1.5, 3.0],
            'goal': [12.5, 3.0], 'obstacles': obstacles, 'planner': {'robot_radius': RADIUS},
            'sensing': {**SENSING, 'range': DEAD_END_RANGE, 'seed': seed},
        }  # fmt: skip
        cases.append((name, 'dead_end', parse_scenario(raw), box))
    return cases


def map_cases(names: list[str], pairs: int, seed: int) -> list[tuple[str, str, Scenario, Any]]:
    """Seeded start-goal pairs on the real maps."""
    cases = []
    for name in names:
        occupancy = load_map(MAPS / f'{name}.yaml')
        rng = np.random.default_rng([seed, MAP_NAMES.index(name)])
        x0, y0 = occupancy.origin
        x1 = x0 + occupancy.width * occupancy.resolution
        y1 = y0 + occupancy.height * occupancy.resolution
        drawn = 0
        for _ in range(2000):
            if drawn == pairs:
                break
            ends = rng.uniform([x0, y0], [x1, y1], size=(2, 2))
            gap = float(np.linalg.norm(ends[0] - ends[1]))
            if not PAIR_DISTANCE[0] <= gap <= PAIR_DISTANCE[1]:
                continue
            if not all(occupancy.is_free(*p) for p in ends):
                continue
            if float(occupancy.clearance(ends).min()) <= PAIR_CLEARANCE:
                continue
            raw = {
                'name': f'{name}_{drawn}', 'map': f'{name}.yaml',
                'start': [round(float(v), 3) for v in ends[0]],
                'goal': [round(float(v), 3) for v in ends[1]],
                'planner': {'robot_radius': RADIUS},
                'sensing': {**SENSING, 'seed': seed + drawn},
            }  # fmt: skip
            try:
                scenario = parse_scenario(raw, MAPS)
            except ScenarioError:
                continue
            cases.append((raw['name'], 'map', scenario, None))
            drawn += 1
    return cases


def run_case(name: str, kind: str, scenario: Scenario, box: Any) -> Row:
    """Both flights of one case (the sensed one only when the goal is reachable)."""
    t0 = time.perf_counter()
    reachable = plan(scenario).success
    row = Row(name, kind, reachable)
    if not reachable:
        row.wall_s = time.perf_counter() - t0
        return row
    known = fly(scenario, sensed=False, max_time=MAX_TIME)
    row.known_time, row.known_length = known.reached_at, known.length
    row.known_collided = known.collided
    budget = TIME_FACTOR * (known.reached_at or MAX_TIME) + SLACK
    sensed = fly(scenario, sensed=True, max_time=budget)
    row.sensed_time, row.sensed_length = sensed.reached_at, sensed.length
    row.sensed_collided, row.sensed_clearance = sensed.collided, sensed.clearance
    row.plans, row.blocked = sensed.plans, sensed.blocked
    q = quality(scenario, sensed)
    row.coverage, row.false_occupied, row.false_free = q.coverage, q.false_occupied, q.false_free
    if box is not None:
        x, y = sensed.track[:, 0], sensed.track[:, 1]
        went_in = ((x > box[0]) & (x < box[2]) & (y > box[1]) & (y < box[3])).any()
        row.entered_and_left = bool(went_in) and sensed.reached_at is not None
    row.wall_s = time.perf_counter() - t0
    return row


def _time(value: float | None) -> str:
    return '-' if value is None else f'{value:.1f}'


def print_table(rows: list[Row]) -> None:
    print(f'\n{"case":24} {"reach":5} {"known s":>8} {"sensed s":>8} {"x":>5} '
          f'{"known m":>8} {"sensed m":>8} {"plans":>5} {"blkd":>4} {"cover":>6} '
          f'{"f.occ":>6} {"f.free":>6} {"clear m":>7} {"coll":>4}')  # fmt: skip
    for r in rows:
        if not r.reachable:
            print(f'{r.name:24} {"no":5}')
            continue
        coll = 'yes' if (r.sensed_collided or r.known_collided) else 'no'
        print(f'{r.name:24} {"yes":5} {_time(r.known_time):>8} {_time(r.sensed_time):>8} '
              f'{r.ratio:5.2f} {r.known_length:8.2f} {r.sensed_length:8.2f} {r.plans:5d} '
              f'{r.blocked:4d} {r.coverage:6.1%} {r.false_occupied:6.2%} {r.false_free:6.2%} '
              f'{r.sensed_clearance:7.3f} {coll:>4}')  # fmt: skip


def targets(rows: list[Row]) -> list[tuple[str, bool]]:
    flown = [r for r in rows if r.reachable]
    reached = [r for r in flown if r.sensed_time is not None]
    share = len(reached) / max(1, len(flown))
    collided = sum(r.sensed_collided or r.known_collided for r in flown)
    ratios = [r.ratio for r in flown if math.isfinite(r.ratio)]
    median = statistics.median(ratios) if ratios else math.nan
    dead = [r for r in rows if r.kind == 'dead_end']
    left = [r for r in dead if r.entered_and_left]
    return [
        (f'{share:.1%} of {len(flown)} reachable goals reached on the scans (>= 95 %)',
         share >= 0.95),
        (f'{collided} collisions (0), judged on the tracks against the true world',
         collided == 0),
        (f'median flight time {median:.2f} x the known world\'s (<= 1.5 x)', median <= 1.5),
        (f'{len(left)} of {len(dead)} dead ends entered and left', len(left) == len(dead) > 0),
    ]  # fmt: skip


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog='\n'.join(__doc__.splitlines()[2:]),
    )  # fmt: skip
    parser.add_argument('--fields', type=int, default=28,
                        help='seeded fields of planner_fields (default 28)')  # fmt: skip
    parser.add_argument('--pairs', type=positive_int, default=4,
                        help='start-goal pairs per map (default 4)')  # fmt: skip
    parser.add_argument('--seed', type=int, default=2027, help='seed (default 2027)')
    parser.add_argument('--maps', nargs='*', default=list(MAP_NAMES), choices=MAP_NAMES,
                        help='the maps of bench/maps flown (default all four)')  # fmt: skip
    parser.add_argument('--json', metavar='PATH', help='write the rows as JSON')
    return parser.parse_args(argv)


def machine_line() -> str:
    return (
        f'machine: {platform.platform()}, {platform.machine()}, {os.cpu_count()} cores '
        f'(shared), Python {platform.python_version()}, numpy {np.__version__}'
    )


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    print(machine_line())
    print(f'seed {args.seed}, {args.fields} fields, {args.pairs} pairs per map '
          f'({", ".join(args.maps) or "none"}); sensing {SENSING}')  # fmt: skip
    t0 = time.perf_counter()
    cases = field_cases(args.fields, args.seed) + map_cases(args.maps, args.pairs, args.seed)
    rows = []
    for k, case in enumerate(cases, 1):
        rows.append(run_case(*case))
        r = rows[-1]
        print(f'  [{k}/{len(cases)}] {r.name}: known {_time(r.known_time)} s, sensed '
              f'{_time(r.sensed_time)} s ({r.wall_s:.1f} s wall)', flush=True)  # fmt: skip
    print_table(rows)
    print('\ntargets:')
    for text, ok in targets(rows):
        print(f'  {"PASS" if ok else "FAIL"}  {text}')
    if args.json:
        Path(args.json).write_text(json.dumps([asdict(r) for r in rows], indent=1))
    print(f'\nbench wall time {time.perf_counter() - t0:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
