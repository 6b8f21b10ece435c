"""Wall time and real-time factor of the paper mission, flown end to end as `apf_mission` does.

Each run starts the four node processes, flies the embedded paper scenario in lockstep as
fast as the machine allows, stops, and (when recording) finalizes and analyses the bag.
Figures per run:

- flight wall time and real-time factor: sim seconds flown per wall second, from the
  first odometry to the end of the flight (what lockstep allows on this machine);
- total wall time: start-up, flight, shutdown, analysis and plots included;
- the same mission without the recorder (the baseline of the recorder's cost), without
  the CPU placement of the lockstep pair (``--no-cpu-placement``), with a 100 Hz lockstep
  (twice the round trips per sim second), and with rclpy's classic
  SingleThreadedExecutor in every node instead of its EventsExecutor; the configurations
  take turns, one run each per round;
- for the default configuration, whose runs draw the plots as `make run` does: the wall
  time per phase of the run (median), with the imports of a new `apf_mission` process,
  and the whole run's real-time factor beside the flight phase's.

- the command itself, as a user runs it (``apf_mission --bag ...`` in a new process, the
  ROS wheels' bootstrapper included): wall time from the command to the printed report,
  and to its exit.

Targets on the project's machine (2 cores): the flight at least 20x faster than real
time; the command, with the bag and the plots, at most 3 s to the printed report.

    python bench/bench_mission.py [--runs N] [--scenario YAML] [--default-only]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from apf_common.argtypes import positive_int
from apf_mission.mission import PHASES, MissionConfig, run_mission
from apf_mission.mission_core import Limits

TARGET_RTF = 20.0
TARGET_COMMAND_S = 3.0  # wall s from the command to the printed report


# (name, record, node parameters, environment, CPU placement): the mission as
# `apf_mission` runs it (a 50 Hz lockstep, the nodes on rclpy's EventsExecutor, the
# lockstep pair on a CPU of its own), the same without the recorder (the baseline of the
# recorder's cost), without the CPU placement, with a 100 Hz lockstep (the nodes' own
# defaults), and with the classic SingleThreadedExecutor in every node.
CONFIGURATIONS = (
    ('no recorder (baseline)', False, {}, {}, True),
    ('apf_mission (default)', True, {}, {}, True),
    ('no CPU placement', True, {}, {}, False),
    (
        '100 Hz lockstep',
        True,
        {'sim': {'odom_rate': 100.0}, 'controller': {'control_rate': 100.0}},
        {},
        True,
    ),
    ('SingleThreadedExecutor', True, {}, {'APF_EXECUTOR': 'single'}, True),
)
DEFAULT = CONFIGURATIONS[1][0]  # as `make run` flies it: its runs also draw the plots


# What the command imports before its first phase (its module defers the runner's).
IMPORTS = 'import apf_mission.mission_cli, apf_mission.mission'


def import_time() -> float:
    """Wall s of a new Python process that imports what `apf_mission` imports (the ROS
    wheels' bootstrapper re-executes Python once, as it does for the command)."""
    started = time.monotonic()
    subprocess.run([sys.executable, '-c', IMPORTS], check=True)
    return time.monotonic() - started


def command_time(scenario: str | None, out: Path, index: int) -> tuple[float, float]:
    """Wall s from starting ``apf_mission`` to its printed report, and to its exit."""
    bag = out / f'command_{index}.mcap'
    argv = [str(Path(sys.executable).parent / 'apf_mission'), '--bag', str(bag)]
    if scenario:
        argv.insert(1, scenario)
    started = time.monotonic()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    report = None
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if report is None and line.startswith('== mission'):
            report = time.monotonic() - started
    proc.wait()
    ended = time.monotonic() - started
    if proc.returncode != 0 or report is None:
        raise RuntimeError(f'apf_mission exited with {proc.returncode}:\n' + ''.join(lines))
    return report, ended


def fly(
    scenario: str | None, record: bool, params: dict, out: Path, plots: bool, place: bool = True
) -> dict:
    started = time.monotonic()
    result = run_mission(
        MissionConfig(
            scenario_path=scenario,
            bag_directory=out,
            record=record,
            analyze=record,
            plots=plots,
            place_cpus=place,
            quiet=True,
            node_params=params,
            limits=Limits(sim_time=120.0, wall_time=900.0),
        )
    )
    total = time.monotonic() - started
    flight_wall = result.sim_time / result.real_time_factor if result.real_time_factor else None
    return {
        'outcome': result.outcome.value,
        'sim_time': result.sim_time or 0.0,
        'flight_wall': flight_wall,
        'rtf': result.real_time_factor,
        'total': total,
        'flown': (result.analysis or {}).get('flown_path_length_m'),
        'phases': result.phase_walls,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--runs', type=positive_int, default=1, help='runs per configuration')
    parser.add_argument('--scenario', default=None, help="scenario YAML (default: the paper's)")
    parser.add_argument(
        '--default-only',
        action='store_true',
        help='only apf_mission as it runs by default (the phase table and the command)',
    )
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    load = os.getloadavg()
    print(
        f'machine: {os.cpu_count()} cores, {platform.machine()}, Python '
        f'{platform.python_version()}; load average at start {load[0]:.2f} '
        '(the cores are shared: figures vary with what else runs)'
    )
    print(f'scenario: {args.scenario or "paper (embedded)"}; lockstep, real_time_factor 0\n')
    with tempfile.TemporaryDirectory() as tmp:
        configurations = [c for c in CONFIGURATIONS if c[0] == DEFAULT or not args.default_only]
        runs_of: dict[str, list[dict]] = {c[0]: [] for c in configurations}
        # Round by round, every configuration once per round: a load that drifts during
        # the bench weighs on all of them alike.
        for _ in range(args.runs):
            for name, record, params, env, place in configurations:
                saved = {key: os.environ.get(key) for key in env}
                os.environ.update(env)  # inherited by the node processes
                try:
                    run = fly(args.scenario, record, params, Path(tmp), name == DEFAULT, place)
                finally:
                    for key, value in saved.items():
                        if value is None:
                            os.environ.pop(key, None)
                        else:
                            os.environ[key] = value
                runs_of[name].append(run)
        rows = list(runs_of.items())
        commands = [command_time(args.scenario, Path(tmp), i) for i in range(args.runs)]
    header = (
        f'{"configuration":24s} {"outcome":10s} {"sim s":>7s} {"flight wall s":>13s} '
        f'{"x real time":>11s} {"total wall s":>12s} {"flown m":>8s}'
    )
    print(header)
    print('-' * len(header))
    medians = {}
    for name, runs in rows:
        for run in runs:
            fw = f'{run["flight_wall"]:.2f}' if run['flight_wall'] else 'n/a'
            rtf = f'{run["rtf"]:.2f}' if run['rtf'] else 'n/a'
            flown = f'{run["flown"]:.2f}' if run['flown'] is not None else '-'
            print(
                f'{name:24s} {run["outcome"]:10s} {run["sim_time"]:7.2f} {fw:>13s} '
                f'{rtf:>11s} {run["total"]:12.2f} {flown:>8s}'
            )
        rates = [r['rtf'] for r in runs if r['rtf']]
        medians[name] = statistics.median(rates) if rates else None
    print()
    base = medians.get(CONFIGURATIONS[0][0])
    full = medians.get(DEFAULT)
    for name, rate in medians.items():
        if rate and base:
            print(f'{name:24s} median {rate:5.2f}x real time, {rate / base:4.2f} of the baseline')
    if full:
        verdict = 'met' if full >= TARGET_RTF else 'NOT met'
        print(f'target {TARGET_RTF:g}x real time for apf_mission as it runs by default: {verdict}')
    print_phases(dict(rows)[DEFAULT], [import_time() for _ in range(args.runs)])
    to_report = statistics.median(c[0] for c in commands)
    to_exit = statistics.median(c[1] for c in commands)
    print(
        f'\nthe command apf_mission (bag and plots), median of {len(commands)}: '
        f'{to_report:.2f} s to the printed report '
        f'({", ".join(f"{c[0]:.2f}" for c in commands)}), {to_exit:.2f} s to its exit; '
        f'target {TARGET_COMMAND_S:g} s: {"met" if to_report <= TARGET_COMMAND_S else "NOT met"}'
    )
    return 0


def print_phases(runs: list[dict], imports: list[float]) -> None:
    """Where the wall time of `apf_mission` as `make run` flies it goes: the median per
    phase, and the whole run's real-time factor beside the flight's."""
    print(f'\n{DEFAULT}, wall time per phase (median of {len(runs)}):')
    rows = [("apf_mission's own imports (a new process)", statistics.median(imports))]
    for phase in PHASES:
        walls = [run['phases'][phase] for run in runs if phase in run['phases']]
        if walls:
            rows.append((phase, statistics.median(walls)))
    total = sum(wall for _, wall in rows)
    for phase, wall in rows:
        print(f'  {phase:44s} {wall:6.2f} s  {100 * wall / total:4.0f} %')
    print(f'  {"total":44s} {total:6.2f} s')
    sim = statistics.median(run['sim_time'] for run in runs)
    flight = statistics.median(run['phases'].get('flight', math.nan) for run in runs)
    print(
        f'  sim time {sim:.2f} s: the whole run at {sim / total:.1f}x real time, '
        f'the flight phase at {sim / flight:.1f}x'
    )


if __name__ == '__main__':
    raise SystemExit(main())
