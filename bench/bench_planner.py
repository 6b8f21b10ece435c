"""Benchmark of the APF planner methods against OMPL on seeded fields, judged independently.

What it measures, per field class, robot radius and method: how many fields are feasible,
the success rate on the feasible ones, collisions, false successes, the median path
length over the shortest path, and the median and p95 planning time. Then the paper
scenario's median `verlet` planning time over 50 runs, and PASS/FAIL against the targets
for the default method at each radius.

- Fields (bench/planner_fields.py): 14 x 6 m; four random classes (circles; boxes, L and U
  shapes; mixed shapes with per-obstacle gains 0.5-5; starts and goals near walls and in
  corners), 3-15 obstacles at least 0.6 m apart; and ten classic traps jittered by the
  seed (a U opening towards the start, a circle on the start-goal line, the goal 0.35 m
  from an obstacle, a 0.7 m gap between two long blocks, a fence of three circles with
  0.6 m gaps, a funnel with a plug, the start in a pocket, an L in the goal's corner, a
  three-wall slalom, the paper's layout). Each field is planned at every radius (default
  0 and 0.37 m).
- Feasibility (bench/planner_geometry.py): the exact signed distance of circles, polygons
  and walls at the centres of a 2 cm grid; the field is feasible when the start's and the
  goal's cells are in one 8-connected component of the cells with clearance > R, or when
  the tangent graph below finds a path (a passage within about a cell of 2 R, which the
  grid cannot resolve; both verdicts are printed).
- Path check: every returned polyline, segment by segment, with exact geometry
  (segment-circle, segment-segment and containment for polygons, walls). Success = it
  ends within the scenario's goal tolerance and no segment comes within R (<= R) of an
  obstacle or wall; the planner's own flag is not used. A collision is any returned path
  that comes within R; a false success is a success claimed by the planner that this
  check rejects, or any claim on an infeasible field.
- Shortest path at clearance R, exact: Dijkstra on the tangent graph (the start, the
  goal, every circle grown by R and a circle of radius R at every convex polygon corner;
  the common tangents that keep more than R from everything, by the exact segment check,
  and the arcs between them, sampled every 5 mm). It finds its own verdict on
  reachability, which is compared with the grid's. Length/shortest counts the rest of the
  way to the goal for paths that stop within the tolerance.
- OMPL (bench/requirements.txt) in the same run: RealVectorStateSpace(2) over the field,
  a validity checker with the exact clearance > R (a distance grid screens the states
  far from the boundary, which is exact as the distance is 1-Lipschitz), motion checks
  every 1 cm, and its paths judged by the same exact check. RRTConnect stops at its
  first solution (no smoothing; one run, counted a success within a budget when solved
  within it). BIT* (path length objective) runs each budget, the same search continued
  from one budget to the next; budgets above 0.5 s on a seeded subsample (--subsample,
  default half) of the field-radius pairs, to keep the run short. OMPL's time is the
  solve() wall time; BIT* times are its budgets by design.

Run (from the workspace; `make bench` installs bench/requirements.txt first):

    .venv/bin/python bench/bench_planner.py [--fields N] [--seed S] [--no-ompl]
        [--budgets 0.05 0.2 1] [--subsample F] [--classes ...] [--radii 0 0.37]
        [--json PATH]

The default run (500 fields, two radii, OMPL) takes about 13 minutes on a shared 2-core
machine; progress goes to stderr every few seconds.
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
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy
from planner_fields import CLASSES, allocate, make_field
from planner_geometry import Geometry, Grid, check_path, tangent_shortest

from apf_common.argtypes import float_in, non_negative_float, positive_float, positive_int
from apf_planner.planner import plan
from apf_world.scenario import (
    PLANNER_METHODS,
    PlannerSettings,
    Scenario,
    ScenarioError,
    paper_scenario,
    parse_scenario,
)

GRID = 0.02  # m, feasibility grid
OMPL_RESOLUTION = 0.01  # m between OMPL's motion-check samples
LONG_BUDGET = 0.5  # s, BIT* budgets above this run on the subsample
GRAZE = 0.001  # m: a collision this shallow is what a sampled motion check lets through
PAPER_RUNS = 50
PROGRESS_S = 5.0
# Targets (issue 10) for the default method, on the feasible fields of each radius.
TARGET_SUCCESS = 0.99
TARGET_RATIO = 1.05
TARGET_PLAN_MS = 20.0
TARGET_PAPER_MS = 10.0


@dataclass
class Row:
    """One plan of one field at one radius."""

    cls: str
    index: int
    radius: float
    feasible: bool
    shortest_m: float
    method: str
    status: str
    claimed: bool  # the planner says it succeeded
    reached: bool
    collided: bool
    clearance_m: float
    length_m: float
    time_ms: float

    @property
    def success(self) -> bool:
        return self.reached and not self.collided

    @property
    def false_success(self) -> bool:
        return self.claimed and (not self.success or not self.feasible)

    @property
    def ratio(self) -> float:
        if not (self.success and self.feasible and math.isfinite(self.shortest_m)):
            return math.nan
        return self.length_m / self.shortest_m

    def to_dict(self) -> dict[str, Any]:
        out = {k: v for k, v in self.__dict__.items()}
        out |= {'success': self.success, 'ratio': self.ratio}
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in out.items()}  # fmt: skip


@dataclass
class Pair:
    """A field at one radius, with the independent verdicts."""

    cls: str
    index: int
    radius: float
    raw: dict[str, Any]
    scenario: Scenario
    geometry: Geometry
    grid: Grid
    grid_feasible: bool = False
    shortest_m: float = math.inf  # inf: the tangent graph finds no path

    @property
    def feasible(self) -> bool:
        # The grid decides, but an exact path from the tangent graph is a witness it
        # cannot argue with (a passage within about a cell of 2 R).
        return self.grid_feasible or math.isfinite(self.shortest_m)

    rows: list[Row] = field(default_factory=list)

    def judge(self, method: str, status: str, claimed: bool, waypoints, time_s: float) -> Row:
        s = self.scenario
        check = check_path(self.geometry, waypoints, self.radius, s.goal, s.planner.goal_tolerance)
        row = Row(
            self.cls, self.index, self.radius, self.feasible, self.shortest_m, method, status,
            claimed, check.reached, check.collided, check.clearance, check.length, time_s * 1e3,
        )  # fmt: skip
        self.rows.append(row)
        return row


def run_apf(pair: Pair, methods: Iterable[str]) -> None:
    for method in methods:
        t0 = time.perf_counter()
        try:
            result = plan(pair.scenario, method)
        except Exception as err:  # a failure to report, not a reason to lose the run
            elapsed = time.perf_counter() - t0
            print(f'{pair.cls} {pair.index} R={pair.radius:g} {method}: {err!r}', file=sys.stderr)
            pair.judge(method, 'error', False, pair.scenario.start[None], elapsed)
            continue
        elapsed = time.perf_counter() - t0
        pair.judge(method, result.status, result.success, result.waypoints, elapsed)


class Ompl:
    """OMPL 2.x (nanobind bindings): ``from ompl import base, geometric, util``."""

    def __init__(self, seed: int) -> None:
        from ompl import base, geometric, util

        self.ob, self.og, self.ou = base, geometric, util
        util.setLogLevel(util.LogLevel.LOG_ERROR)
        util.RNG.setSeed(seed)
        self.version = _version('ompl')

    def _setup(self, pair: Pair):
        ob, og = self.ob, self.og
        lx, ly = (float(v) for v in pair.scenario.field_size)
        space = ob.RealVectorStateSpace(2)
        bounds = ob.RealVectorBounds(2)
        bounds.setLow(0, 0.0)
        bounds.setHigh(0, lx)
        bounds.setLow(1, 0.0)
        bounds.setHigh(1, ly)
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)
        ss.setStateValidityChecker(_validity_checker(pair.grid, pair.radius))
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(OMPL_RESOLUTION / space.getMaximumExtent())
        start, goal = space.allocState(), space.allocState()
        start[0], start[1] = (float(v) for v in pair.scenario.start)
        goal[0], goal[1] = (float(v) for v in pair.scenario.goal)
        ss.setStartAndGoalStates(start, goal)
        return ss, si

    def _path(self, ss) -> tuple[bool, np.ndarray]:
        if not ss.haveSolutionPath():
            return False, np.zeros((0, 2))
        states = ss.getSolutionPath().getStates()
        return ss.haveExactSolutionPath(), np.array([[s[0], s[1]] for s in states])

    def rrt_connect(self, pair: Pair, budgets: list[float]) -> None:
        """One run with the largest budget: RRTConnect stops at its first solution, so the
        smaller budgets' outcomes follow from the time it took."""
        ss, si = self._setup(pair)
        ss.setPlanner(self.og.RRTConnect(si))
        t0 = time.perf_counter()
        ss.solve(max(budgets))
        elapsed = time.perf_counter() - t0
        exact, waypoints = self._path(ss)
        for b in budgets:
            solved = exact and elapsed <= b
            pair.judge(
                f'RRTConnect {b:g}s',
                'solved' if solved else 'timeout',
                solved,
                waypoints if solved else waypoints[:1],
                min(elapsed, b),
            )

    def bit_star(self, pair: Pair, budgets: list[float]) -> None:
        ss, si = self._setup(pair)
        ss.setOptimizationObjective(self.ob.PathLengthOptimizationObjective(si))
        ss.setPlanner(self.og.BITstar(si))
        spent = 0.0
        for b in budgets:
            t0 = time.perf_counter()
            ss.solve(b - spent)  # continues the same search
            spent += time.perf_counter() - t0
            exact, waypoints = self._path(ss)
            pair.judge(f'BIT* {b:g}s', 'solved' if exact else 'timeout', exact, waypoints, spent)


def _validity_checker(grid: Grid, radius: float) -> Callable[[Any], bool]:
    """Exact clearance > radius. The grid's distance at the nearest cell centre differs
    from the exact one by at most h / sqrt(2) (the distance is 1-Lipschitz): states
    farther than that from the decision are settled by the grid alone."""
    distance = grid.distance.ravel().tolist()
    nx, ny, h = grid.nx, grid.ny, grid.h
    margin = h / math.sqrt(2.0) + 1e-9
    clear, blocked = radius + margin, radius - margin
    exact = grid.geometry.point_clearance

    def valid(state) -> bool:
        x, y = state[0], state[1]
        d = distance[min(nx - 1, int(x / h)) * ny + min(ny - 1, int(y / h))]
        if d > clear:
            return True
        if d <= blocked:
            return False
        return exact(x, y) > radius

    return valid


def _version(package: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(package)
    except PackageNotFoundError:
        return 'not installed'


def _median(values: list[float]) -> float:
    return statistics.median(values) if values else math.nan


def _p95(values: list[float]) -> float:
    return float(np.percentile(values, 95)) if values else math.nan


@dataclass
class Stats:
    n: int
    feasible: int
    success: int
    collisions: int
    false_success: int
    unreachable: int  # 'unreachable' on a feasible field (a wrong proof)
    grazes: int  # collisions whose deepest point is within GRAZE of the clearance R
    ratio: float
    ratio_min: float
    time_ms: float
    p95_ms: float

    @property
    def rate(self) -> float:
        return self.success / self.feasible if self.feasible else math.nan


def summarize(rows: list[Row]) -> Stats:
    feasible = [r for r in rows if r.feasible]
    ratios = [r.ratio for r in feasible if math.isfinite(r.ratio)]
    times = [r.time_ms for r in rows]
    return Stats(
        n=len(rows),
        feasible=len(feasible),
        success=sum(r.success for r in feasible),
        collisions=sum(r.collided for r in rows),
        false_success=sum(r.false_success for r in rows),
        unreachable=sum(r.status == 'unreachable' for r in feasible),
        grazes=sum(r.collided and r.clearance_m > r.radius - GRAZE for r in rows),
        ratio=_median(ratios),
        ratio_min=min(ratios) if ratios else math.nan,
        time_ms=_median(times),
        p95_ms=_p95(times),
    )


HEADER = (
    f'{"class":15} {"method":17} {"feasible":>9} {"success":>8} {"coll":>5} {"false ok":>8} '
    f'{"len/short":>9} {"median ms":>9} {"p95 ms":>8}'
)


def _line(cls: str, method: str, s: Stats) -> str:
    return (
        f'{cls:15} {method:17} {s.feasible:>4}/{s.n:<4} {s.rate:>8.1%} {s.collisions:>5} '
        f'{s.false_success:>8} {s.ratio:>9.3f} {s.time_ms:>9.1f} {s.p95_ms:>8.1f}'
    )


def report(pairs: list[Pair], radii: list[float], methods: list[str]) -> dict[float, Stats]:
    rows = [r for p in pairs for r in p.rows]
    classes = list(dict.fromkeys(p.cls for p in pairs))
    only_tangent = [p for p in pairs if not p.grid_feasible and math.isfinite(p.shortest_m)]
    only_grid = [p for p in pairs if p.grid_feasible and not math.isfinite(p.shortest_m)]
    print(
        f'\nfeasible fields per class and radius (the 2 cm grid, clearance > R, or a path of '
        f'the tangent graph): the grid alone misses {len(only_tangent)}'
        + ''.join(f' ({p.cls} {p.index} R={p.radius:g})' for p in only_tangent[:5])
        + f', the tangent graph alone misses {len(only_grid)}'
        + ''.join(f' ({p.cls} {p.index} R={p.radius:g})' for p in only_grid[:5])
    )
    print(f'  {"class":15} ' + ' '.join(f'{f"R={r:g} m":>12}' for r in radii) + '  obstacles')
    for cls in classes:
        cells = []
        for radius in radii:
            sel = [p for p in pairs if p.cls == cls and p.radius == radius]
            cells.append(f'{sum(p.feasible for p in sel):>5} of {len(sel):<4}')
        counts = [len(p.scenario.obstacles) for p in pairs if p.cls == cls]
        spread = f'{min(counts)}-{max(counts)} (median {statistics.median(counts):g})'
        print(f'  {cls:15} ' + ' '.join(f'{c:>12}' for c in cells) + f'  {spread}')
    default = {}
    for radius in radii:
        print(f'\n== robot radius {radius:g} m (success % of feasible fields; coll = returned '
              'paths within R of an obstacle or wall; false ok = claimed successes the exact '
              'check rejects or on infeasible fields)')  # fmt: skip
        print(HEADER)
        at = [r for r in rows if r.radius == radius]
        for cls in classes:
            for method in methods:
                sel = [r for r in at if r.cls == cls and r.method == method]
                if sel:
                    print(_line(cls, method, summarize(sel)))
        print('-' * len(HEADER))
        for method in methods:
            sel = [r for r in at if r.method == method]
            if not sel:
                continue
            s = summarize(sel)
            extra = f'  (min len/short {s.ratio_min:.3f}'
            if s.collisions:
                extra += f'; {s.grazes} of the collisions within {GRAZE * 1e3:g} mm of R'
            if s.unreachable:
                extra += f'; says unreachable on {s.unreachable} feasible'
            extra += ')'
            print(_line('all', method, s) + extra)
            if method == PlannerSettings().method:
                default[radius] = s
        infeasible = [r for r in at if not r.feasible]
        proved = {m: sum(r.status == 'unreachable' for r in infeasible if r.method == m)
                  for m in methods}  # fmt: skip
        n_inf = len({(r.cls, r.index) for r in infeasible})
        if n_inf:
            said = ', '.join(f'{m} {k}' for m, k in proved.items() if k)
            passed = sum(r.success for r in infeasible)
            print(
                f'infeasible fields: {n_inf}; reported unreachable: {said or "none"}; paths '
                f'the exact check accepts on them: {passed}'
            )
    return default


def paper_times(runs: int) -> dict[str, float]:
    """Median planning time per method on the embedded paper scenario, interleaved."""
    scenario = paper_scenario()
    times: dict[str, list[float]] = {m: [] for m in PLANNER_METHODS}
    for _ in range(runs):
        for method in PLANNER_METHODS:
            t0 = time.perf_counter()
            plan(scenario, method)
            times[method].append(time.perf_counter() - t0)
    for method in PLANNER_METHODS:
        result = plan(scenario, method)
        print(
            f'  {method:8} {result.status:12} length {result.path_length_m:6.2f} m, median '
            f'{statistics.median(times[method]) * 1e3:6.2f} ms over {runs} runs'
        )
    return {m: statistics.median(t) * 1e3 for m, t in times.items()}


def build_pairs(args: argparse.Namespace) -> list[Pair]:
    pairs = []
    grids: dict[str, Grid] = {}  # one distance grid per distinct field
    counts = allocate(args.fields, tuple(args.classes))
    for cls in args.classes:
        for index in range(counts[cls]):
            for radius in args.radii:
                raw = make_field(args.seed, cls, index, radius)
                raw['planner'] = {'robot_radius': radius}
                try:
                    scenario = parse_scenario(raw)
                except ScenarioError as err:
                    print(f'refused {cls} {index} at R={radius:g}: {err}', file=sys.stderr)
                    continue
                geometry = Geometry.from_scenario(scenario)
                key = json.dumps(raw['obstacles'])
                if key not in grids:
                    grids[key] = Grid(geometry, GRID)
                pairs.append(Pair(cls, index, radius, raw, scenario, geometry, grids[key]))
    return pairs


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--fields', type=positive_int, default=500, help='fields (default 500)')
    parser.add_argument('--seed', type=int, default=2021, help='seed (default 2021)')
    parser.add_argument('--no-ompl', action='store_true', help='skip OMPL')
    parser.add_argument(
        '--budgets',
        type=positive_float,
        nargs='+',
        default=[0.05, 0.2, 1.0],
        help='OMPL budgets, s',
    )
    parser.add_argument(
        '--subsample',
        type=float_in(0.0, 1.0),
        default=0.5,
        help=f'share of the field-radius pairs for BIT* budgets above {LONG_BUDGET:g} s '
        '(default 0.5)',
    )
    parser.add_argument('--classes', nargs='+', default=list(CLASSES), choices=CLASSES)
    parser.add_argument(
        '--radii', type=non_negative_float, nargs='+', default=[0.0, 0.37], help='m'
    )
    parser.add_argument('--json', metavar='PATH', help='write per-field rows as JSON')
    args = parser.parse_args(argv)
    args.budgets = sorted(set(args.budgets))
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    t_start = time.perf_counter()
    ompl = None
    if not args.no_ompl:
        try:
            ompl = Ompl(args.seed)
        except ImportError:
            print('error: OMPL is not installed: pip install -r bench/requirements.txt, or '
                  'run with --no-ompl', file=sys.stderr)  # fmt: skip
            return 2
    print(
        f'machine: {platform.platform()}, {platform.machine()}, {os.cpu_count()} cores '
        f'(shared), Python {platform.python_version()}, numpy {np.__version__}, '
        f'scipy {scipy.__version__}, ompl {_version("ompl") if ompl else "off"}'
    )
    methods = list(PLANNER_METHODS)
    short = [b for b in args.budgets if b <= LONG_BUDGET]
    if ompl:
        methods += [f'RRTConnect {b:g}s' for b in args.budgets]
        methods += [f'BIT* {b:g}s' for b in args.budgets]
    radii = ', '.join(f'{r:g}' for r in args.radii)
    budgets = ', '.join(f'{b:g}' for b in args.budgets)
    print(
        f'fields: {args.fields} (seed {args.seed}), radii {radii} m; methods: '
        f'{", ".join(PLANNER_METHODS)} (default {PlannerSettings().method})'
    )
    if ompl:
        print(
            f'OMPL {ompl.version}: RRTConnect (first solution, no smoothing) and BIT* '
            f'(path length), budgets {budgets} s, motion checks every {OMPL_RESOLUTION * 100:g} cm'
        )
    pairs = build_pairs(args)
    long_pairs = set()
    if ompl and len(short) < len(args.budgets):
        # The long BIT* budgets on a seeded subsample (they dominate the run time).
        rng = np.random.default_rng(args.seed)
        k = max(1, round(args.subsample * len(pairs)))
        long_pairs = set(rng.choice(len(pairs), size=min(k, len(pairs)), replace=False).tolist())
        print(
            f'BIT* {", ".join(f"{b:g}" for b in args.budgets if b > LONG_BUDGET)} s on a seeded '
            f'subsample: {len(long_pairs)} of {len(pairs)} field-radius pairs'
        )
    print(f'built {len(pairs)} field-radius pairs in {time.perf_counter() - t_start:.0f} s',
          file=sys.stderr)  # fmt: skip
    t_loop = last = time.perf_counter()
    for k, pair in enumerate(pairs):
        s = pair.scenario
        pair.grid_feasible = pair.grid.feasible(pair.radius, s.start, s.goal)
        pair.shortest_m, _ = tangent_shortest(pair.geometry, pair.radius, s.start, s.goal)
        run_apf(pair, PLANNER_METHODS)
        if ompl:
            ompl.rrt_connect(pair, args.budgets)
            ompl.bit_star(pair, args.budgets if k in long_pairs else short)
        now = time.perf_counter()
        if now - last >= PROGRESS_S or k == len(pairs) - 1:
            last = now
            elapsed = now - t_start
            eta = (now - t_loop) / (k + 1) * (len(pairs) - k - 1)
            print(
                f'[{k + 1}/{len(pairs)} field-radius pairs, {elapsed:.0f} s, ~{eta:.0f} s left] '
                f'{pair.cls} {pair.index} R={pair.radius:g}',
                file=sys.stderr,
                flush=True,
            )
    default = report(pairs, args.radii, methods)

    print(f'\npaper scenario (embedded, robot radius {paper_scenario().planner.robot_radius} m)')
    paper = paper_times(PAPER_RUNS)

    name = PlannerSettings().method
    print(f'\ntargets for the default method ({name}) on the feasible fields:')
    for radius, s in default.items():
        checks = [
            (f'success {s.rate:.1%} >= {TARGET_SUCCESS:.0%}', s.rate >= TARGET_SUCCESS),
            (f'collisions {s.collisions} == 0', s.collisions == 0),
            (f'median length/shortest {s.ratio:.3f} <= {TARGET_RATIO}', s.ratio <= TARGET_RATIO),
            (f'median plan {s.time_ms:.1f} ms <= {TARGET_PLAN_MS:g} ms',
             s.time_ms <= TARGET_PLAN_MS),
        ]  # fmt: skip
        for text, ok in checks:
            print(f'  R={radius:g} m: {"PASS" if ok else "FAIL"}  {text}')
    ok = paper['verlet'] <= TARGET_PAPER_MS
    print(f'  paper: {"PASS" if ok else "FAIL"}  verlet median {paper["verlet"]:.2f} ms <= '
          f'{TARGET_PAPER_MS:g} ms')  # fmt: skip

    if args.json:
        with open(args.json, 'w') as f:
            json.dump(
                {
                    'seed': args.seed,
                    'fields': [
                        {'class': p.cls, 'index': p.index, 'radius': p.radius,
                         'feasible': p.feasible, 'grid_feasible': p.grid_feasible,
                         'shortest_m': p.shortest_m if math.isfinite(p.shortest_m) else None,
                         'scenario': p.raw}
                        for p in pairs
                    ],
                    'rows': [r.to_dict() for p in pairs for r in p.rows],
                },
                f,
            )  # fmt: skip
        print(f'\nper-field rows: {args.json}')
    print(f'\nbench wall time {time.perf_counter() - t_start:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
