"""Fleets: what N vehicles in one world cost, and how they fly.

Two parts, each with its own fields drawn from a seeded distribution:

- **nodes** (the default): fleets of 1, 2, 4, 8, 16 and 32 vehicles flown end to end
  as `apf_mission` flies them (one simulator; one process each hosting every vehicle's
  planner, controller or mission monitor; the recorder), in lockstep as fast as the
  machine allows, with the bag. Per fleet: the verdict, the flight's real-time factor
  (sim s per wall s), the wall time of the whole run, the CPU per vehicle per sim second
  over the flight, and that CPU by kind of process (read from /proc every 0.2 s), so
  that where the fleet stops scaling the process is named; then the issue's targets
  (8 vehicles >= 2x real time, 16 >= 1x, 32 >= 0.5x, the CPU per vehicle per sim second
  at 32 within 1.5x of that at 4), met or not.
- **cores** (``--cores``): fleets of 2, 4 and 8 vehicles in four classes (a ring whose
  vehicles all fly to the opposite side, through the centre; random starts and goals
  among static obstacles; pairs swapping ends through obstacles; two vehicles meeting
  in a corridor) flown in-process through the same cores as the nodes
  (bench/fleet_cores.py), with the fleet's tie-break (``fleet_priority``) on and off in
  the same run: fleets that reached every goal, contacts, vehicles held up at the end
  (deadlocks), the closest approach between two vehicles and the time to the goals.

No peer flies a fleet with potential fields (RotorPy, PythonRobotics: one vehicle), so
the baseline is the same code without its tie-break.

    python bench/bench_fleet.py [--sizes 1 2 4 8 16 32] [--seed N] [--runs N]
    python bench/bench_fleet.py --cores [--fields N] [--seed N] [--jobs N]
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from apf_common.argtypes import positive_int
from apf_world.scenario import paper_scenario, parse_scenario
from quad_model.vehicle import DEFAULT_VEHICLE_RADIUS

sys.path.insert(0, str(Path(__file__).parent))

ROBOT_RADIUS = paper_scenario().planner.robot_radius  # m: the vehicle and a tracking margin
SEPARATION = 1.2  # m between two starts, or two goals, of a drawn fleet
CLASSES = ('ring', 'random', 'swap', 'corridor')
SAMPLE_PERIOD = 0.2  # wall s between looks at the processes' CPU times


# --- fields -------------------------------------------------------------------------------
def _clear(point, obstacles, size, margin: float) -> bool:
    x, y = point
    if min(x, y, size[0] - x, size[1] - y) <= margin:
        return False
    for o in obstacles:
        if 'circle' in o:
            c, r = o['circle']['center'], o['circle']['radius']
            if math.hypot(x - c[0], y - c[1]) - r <= margin:
                return False
        else:
            (x0, y0), _, (x1, y1), _ = o['polygon']  # a box: distance 0 inside it
            if math.hypot(max(x0 - x, 0.0, x - x1), max(y0 - y, 0.0, y - y1)) <= margin:
                return False
    return True


def _apart(point, others, distance: float) -> bool:
    return all(math.hypot(point[0] - q[0], point[1] - q[1]) > distance for q in others)


def _circles(rng, count: int, size, keep_out=()) -> list[dict]:
    out: list[dict] = []
    while len(out) < count:
        r = float(rng.uniform(0.4, 1.0))
        c = [float(rng.uniform(2.0, size[0] - 2.0)), float(rng.uniform(2.0, size[1] - 2.0))]
        if _clear(c, out, size, r + 1.0) and _apart(c, keep_out, r + 1.2):
            out.append({'name': f'o{len(out)}', 'circle': {'center': c, 'radius': r}})
    return out


def _random_vehicles(
    rng, n: int, obstacles, size, min_leg: float, all_apart: bool = False
) -> list[dict]:
    """``n`` vehicles; ``all_apart``: every start and goal apart from every other (a
    swap's vehicles start on each other's goals)."""
    vehicles: list[dict] = []
    for _ in range(10_000):
        if len(vehicles) == n:
            break
        s = [float(rng.uniform(0.8, size[0] - 0.8)), float(rng.uniform(0.8, size[1] - 0.8))]
        g = [float(rng.uniform(0.8, size[0] - 0.8)), float(rng.uniform(0.8, size[1] - 0.8))]
        if math.hypot(g[0] - s[0], g[1] - s[1]) < min_leg:
            continue
        if not (_clear(s, obstacles, size, ROBOT_RADIUS + 0.3)
                and _clear(g, obstacles, size, ROBOT_RADIUS + 0.3)):  # fmt: skip
            continue
        points = [p for v in vehicles for p in (v['start'], v['goal'])]
        if all_apart:
            ok = math.hypot(g[0] - s[0], g[1] - s[1]) > SEPARATION and all(
                _apart(p, points, SEPARATION) for p in (s, g)
            )
        else:
            ok = _apart(s, [v['start'] for v in vehicles], SEPARATION) and _apart(
                g, [v['goal'] for v in vehicles], SEPARATION
            )
        if ok:
            vehicles.append({'name': f'uav{len(vehicles) + 1}', 'start': s, 'goal': g})
    return vehicles


def make_fleet(kind: str, n: int, rng: np.random.Generator) -> dict:
    """A fleet scenario (the YAML mapping of docs/scenarios.md) of class ``kind``."""
    size = [16.0, 16.0]
    obstacles: list[dict] = []
    if kind == 'ring':
        centre, radius = np.array([8.0, 8.0]), float(rng.uniform(5.0, 6.5))
        phase = float(rng.uniform(0.0, 2.0 * math.pi))
        vehicles = []
        for k in range(n):
            a = phase + 2.0 * math.pi * k / n + float(rng.uniform(-0.1, 0.1))
            s = centre + radius * np.array([math.cos(a), math.sin(a)])
            g = centre - radius * np.array([math.cos(a), math.sin(a)]) + rng.uniform(-0.3, 0.3, 2)
            vehicles.append({'name': f'uav{k + 1}', 'start': s.tolist(), 'goal': g.tolist()})
    elif kind == 'random':
        obstacles = _circles(rng, 4, size)
        vehicles = _random_vehicles(rng, n, obstacles, size, 6.0)
    elif kind == 'swap':
        obstacles = _circles(rng, 3, size)
        half = _random_vehicles(rng, (n + 1) // 2, obstacles, size, 8.0, all_apart=True)
        vehicles = []
        for v in half:
            vehicles.append(v)
            if len(vehicles) < n:
                back = {'start': v['goal'], 'goal': v['start']}
                vehicles.append({'name': f'uav{len(vehicles) + 1}', **back})
        for k, v in enumerate(vehicles):
            v['name'] = f'uav{k + 1}'
    elif kind == 'corridor':
        size = [14.0, 6.0]
        width = float(rng.uniform(1.6, 2.6))
        x0, x1 = float(rng.uniform(3.5, 5.0)), float(rng.uniform(9.0, 10.5))
        y = float(rng.uniform(2.6, 3.4))
        obstacles = [
            {'name': 'north', 'polygon': [[x0, y + width / 2], [x1, y + width / 2],
                                          [x1, 5.5], [x0, 5.5]]},
            {'name': 'south', 'polygon': [[x0, 0.5], [x1, 0.5], [x1, y - width / 2],
                                          [x0, y - width / 2]]},
        ]  # fmt: skip
        vehicles = [
            {'name': 'uav1', 'start': [1.0, y], 'goal': [13.0, y]},
            {'name': 'uav2', 'start': [13.0, y], 'goal': [1.0, y]},
        ][:n]
    else:
        raise ValueError(kind)
    raw = {
        'name': f'fleet_{kind}_{n}',
        'field': {'size': size},
        'altitude': 1.0,
        'vehicles': vehicles,
        'obstacles': obstacles,
        'planner': {'robot_radius': ROBOT_RADIUS},
    }
    parse_scenario(raw)  # a drawn fleet is a valid scenario, or the bench stops here
    return raw


# --- nodes --------------------------------------------------------------------------------
def _process_kind(pid: int) -> str | None:
    """The node a process of the mission runs, from its command line."""
    try:
        argv = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
    except OSError:
        return None
    text = b' '.join(argv).decode(errors='replace')
    for kind in ('quad_sim_node', 'apf_planner_node', 'quad_controller_node',
                 'mission_monitor_node', 'apf_record', 'plot_worker'):  # fmt: skip
        if kind in text:
            return kind
    return None


def _cpu_seconds(pid: int) -> float | None:
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


class FlightCpu:
    """The CPU time of each process of a mission over its flight: read from /proc every
    SAMPLE_PERIOD from the runner's tick (``MissionConfig.on_tick``), from the first look
    with sim time past 0 to the last one while sim time still advanced, so the processes'
    imports, start-up and stop are left out. The runner (this process, with its
    in-process monitors) counts as one more kind."""

    def __init__(self) -> None:
        self.start: tuple[float, dict[int, tuple[str, float]]] | None = None
        self.end: tuple[float, dict[int, tuple[str, float]]] | None = None
        self._next = 0.0

    def on_tick(self, monitor, processes: dict) -> None:
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + SAMPLE_PERIOD
        sim = monitor.progress().sim_time
        if sim is None or sim <= 0.0:
            return
        cpu = {}
        for pid, fallback in [(os.getpid(), 'runner')] + [
            (p.pid, p.name) for p in processes.values()
        ]:
            seconds = _cpu_seconds(pid)
            if seconds is not None:
                cpu[pid] = (
                    (_process_kind(pid) if pid != os.getpid() else None) or fallback,
                    seconds,
                )
        if self.start is None:
            self.start = (sim, cpu)
        elif sim > (self.end or self.start)[0]:
            self.end = (sim, cpu)

    def by_kind(self) -> tuple[float, dict[str, float]]:
        """(sim s between the two looks, kind -> CPU s over them)."""
        if self.start is None or self.end is None:
            return 0.0, {}
        out: dict[str, float] = {}
        for pid, (kind, seconds) in self.end[1].items():
            before = self.start[1].get(pid, (kind, seconds))[1]
            out[kind] = out.get(kind, 0.0) + seconds - before
        return self.end[0] - self.start[0], out


def fly_nodes(raw: dict, folder: Path) -> dict:
    from apf_mission.mission import MissionConfig, run_mission
    from apf_mission.mission_core import Limits

    path = folder / f'{raw["name"]}.yaml'
    path.write_text(yaml.safe_dump(raw))
    started = time.monotonic()
    flight_cpu = FlightCpu()
    result = run_mission(
        MissionConfig(
            scenario_path=path,
            bag_directory=folder,
            plots=False,
            quiet=True,
            limits=Limits(sim_time=120.0, wall_time=3600.0),
            on_tick=flight_cpu.on_tick,
        )
    )
    total = time.monotonic() - started
    flight_wall = result.sim_time / result.real_time_factor if result.real_time_factor else None
    sampled, cpu = flight_cpu.by_kind()
    return {
        'outcome': result.outcome.value,
        'reason': result.reason,
        'sim_time': result.sim_time or 0.0,
        'flight_wall': flight_wall,
        'rtf': result.real_time_factor,
        'total': total,
        'cpu_sim': sampled,
        'cpu': cpu,
        'processes': len(result.node_exit_codes),
    }


KINDS = ('quad_sim_node', 'apf_planner_node', 'quad_controller_node', 'mission_monitor_node',
         'apf_record', 'runner')  # fmt: skip


def run_nodes(sizes: list[int], seed: int, runs: int) -> int:
    rng = np.random.default_rng(seed)
    machine = f'{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}'
    print(f'fleets flown by the nodes, {runs} per size, seed {seed}; machine: {machine}')
    rows = []
    with tempfile.TemporaryDirectory(prefix='bench_fleet_') as tmp:
        for n in sizes:
            for r in range(runs):
                raw = make_fleet('random', n, rng)
                raw['name'] = f'fleet_random_{n}_{r}'
                out = fly_nodes(raw, Path(tmp))
                rows.append((n, out))
                why = '' if out['outcome'] == 'reached' else f' ({out["reason"]})'
                print(
                    f'  {n:2d} vehicles, run {r + 1}: {out["outcome"]}{why}, '
                    f'{out["sim_time"]:.1f} s of sim time, flight '
                    f'{out["rtf"] or 0.0:.2f}x, {out["total"]:.1f} s in all, '
                    f'{out["processes"]} processes, load average {os.getloadavg()[0]:.1f}',
                    flush=True,
                )
    print()
    print(
        '| vehicles | verdicts | flight real-time factor | whole run wall | CPU per vehicle '
        'per sim s | CPU per sim s: simulator / planners / controllers / monitors / recorder '
        '/ runner |'
    )
    print('| --- | --- | --- | --- | --- | --- |')
    per_vehicle = {}
    for n in sizes:
        # Figures per sim second need a flight: a run that never started has none.
        outs = [o for m, o in rows if m == n and o['cpu_sim'] > 0.0] or [
            o for m, o in rows if m == n
        ]
        rtf = statistics.median(o['rtf'] or 0.0 for o in outs)
        total = statistics.median(o['total'] for o in outs)
        verdicts = ', '.join(sorted({o['outcome'] for o in outs}))
        cpu = [
            statistics.median(o['cpu'].get(kind, 0.0) / max(o['cpu_sim'], 1e-9) for o in outs)
            for kind in KINDS
        ]
        per_vehicle[n] = statistics.median(
            sum(o['cpu'].values()) / max(o['cpu_sim'], 1e-9) / n for o in outs
        )
        print(
            f'| {n} | {verdicts} | {rtf:.2f}x | {total:.1f} s | {per_vehicle[n]:.3f} s | '
            f'{" / ".join(f"{c:.3f}" for c in cpu)} s |'
        )
    print()
    print(
        'CPU: seconds of CPU per second of sim time, over the flight (from the first look '
        'with sim time past 0 to the last while it advanced; imports, start-up and stop '
        'left out), summed over the processes of a kind; the runner is this process.'
    )
    targets = {8: 2.0, 16: 1.0, 32: 0.5}
    for n, target in targets.items():
        got = [o['rtf'] or 0.0 for m, o in rows if m == n]
        if got:
            rtf = statistics.median(got)
            print(f'  target {n} vehicles >= {target}x real time: {rtf:.2f}x '
                  f'({"met" if rtf >= target else "not met"})')  # fmt: skip
    if 4 in per_vehicle and 32 in per_vehicle:
        ratio = per_vehicle[32] / per_vehicle[4]
        print(f'  target CPU per vehicle per sim s at 32 within 1.5x of 4: {ratio:.2f}x '
              f'({"met" if ratio <= 1.5 else "not met"})')  # fmt: skip
    return 0


# --- cores --------------------------------------------------------------------------------
def _cores_job(args: tuple[str, int, int]) -> tuple[str, int, int, dict]:
    from fleet_cores import fly_fleet

    kind, n, seed = args
    raw = make_fleet(kind, n, np.random.default_rng(seed))
    scenario = parse_scenario(raw)
    return (
        kind,
        n,
        seed,
        {
            'priority': fly_fleet(scenario, priority=True),
            'no priority': fly_fleet(scenario, priority=False),
        },
    )


def run_cores(fields: int, seed: int, jobs: int) -> int:
    jobs_list = []
    for kind in CLASSES:
        sizes = (2,) if kind == 'corridor' else (2, 4, 8)
        for n in sizes:
            for _ in range(fields):
                jobs_list.append((kind, n, seed * 1000 + len(jobs_list)))
    print(
        f'fleets flown through the cores in-process, {fields} fields per class and size, '
        f'seed {seed}, {len(jobs_list)} fields, {jobs} jobs'
    )
    started = time.monotonic()
    with multiprocessing.Pool(jobs) as pool:
        results = pool.map(_cores_job, jobs_list)
    print(f'({time.monotonic() - started:.0f} s)\n')
    print(
        '| class | vehicles | tie-break | fleets all at goal | contacts | held up | '
        'closest approach, median / min | time to goal, median / max |'
    )
    print('| --- | --- | --- | --- | --- | --- | --- | --- |')
    contact_at = 2.0 * DEFAULT_VEHICLE_RADIUS
    for kind in CLASSES:
        for n in sorted({n for k, n, _, _ in results if k == kind}):
            for config in ('priority', 'no priority'):
                runs = [r[config] for k, m, _, r in results if k == kind and m == n]
                reached = sum(run.all_reached for run in runs)
                contacts = sum(run.contacts for run in runs)
                stuck = sum(run.stuck for run in runs)
                closest = [run.closest - contact_at for run in runs]
                times = [v.reached_at for run in runs for v in run.vehicles if v.reached_at]
                time_text = (
                    f'{statistics.median(times):.1f} / {max(times):.1f} s' if times else '-'
                )
                print(
                    f'| {kind} | {n} | {config} | {reached}/{len(runs)} | {contacts} | '
                    f'{stuck} | {statistics.median(closest):.2f} / {min(closest):.2f} m | '
                    f'{time_text} |'
                )
    print(
        f"\nclosest approach: between two vehicles' collision spheres (centres less "
        f'{contact_at:.3f} m; below 0 is a contact); held up: vehicles neither at the goal nor '
        'hit after 90 s of sim time.'
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--cores', action='store_true', help='the in-process part')
    parser.add_argument('--sizes', type=positive_int, nargs='+', default=[1, 2, 4, 8, 16, 32])
    parser.add_argument('--runs', type=positive_int, default=1, help='nodes: runs per size')
    parser.add_argument('--fields', type=positive_int, default=5, help='cores: per class')
    parser.add_argument('--seed', type=int, default=2026)
    parser.add_argument('--jobs', type=positive_int, default=os.cpu_count() or 1)
    args = parser.parse_args(argv)
    if args.cores:
        return run_cores(args.fields, args.seed, args.jobs)
    return run_nodes(args.sizes, args.seed, args.runs)


if __name__ == '__main__':
    raise SystemExit(main())
