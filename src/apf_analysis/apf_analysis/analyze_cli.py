"""apf_analyze: flight metrics and plots from a recorded bag."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from apf_analysis.analyze import (
    DEFAULT_GOAL_TOLERANCE,
    AnalysisError,
    analyze_bag,
    analyze_fleet,
    fleet_namespaces,
    format_fleet_summary,
    format_summary,
)
from apf_bag.bag_reader import read_bag
from apf_bag.bag_writer import BagError
from apf_common.argtypes import positive_float
from apf_common.untrusted import json_text, printable

EXIT_BAD_INPUT = 2
EXIT_NOTHING_PLOTTED = 3
EPILOG = """\
A fleet's bag (vehicles in namespaces of their own: /uav1/quad/odom, /uav2/quad/odom, ...)
is analysed vehicle by vehicle, plus the closest approach of every pair of vehicles, unless
--namespace picks one; the JSON then has `vehicles` (name -> metrics) and `fleet`, and
--plots writes each vehicle's figures into DIR/<name>/ and the fleet's (fleet.png) into DIR.

exit status: 0 analysed (check bag.complete: a cut or damaged bag, or one over the
reader's memory limit, is analysed over what verified); 2 bad input (not a regular file,
not a readable bag, too large for the memory there is, no flight topic, a vehicle in the
root namespace beside namespaced ones without --namespace, a bad option or scenario, a
plot folder that cannot be written); 3 --plots was given and not one figure could be drawn
(the report is still printed).
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='apf_analyze',
        description=(
            'Metrics (flight time, path lengths, goal error, tracking RMSE, clearance, '
            'collision, local minima, message counts) and PNG plots from a bag recorded by '
            'apf_record or apf_mission. The flight is measured from its first odometry to '
            'its verdict (a terminal mission/status, else a collision or 1 s of hovering at '
            'the goal, else the last odometry); a bag that misses the start of the flight is '
            'flagged (complete_start, missing.start). Every CRC of the bag is checked: a bag '
            'cut short (a killed recorder) is read up to its last complete chunk, a damaged '
            'one without its damaged chunks; either is reported (bag.complete false, the '
            'reason and the messages lost) and the metrics cover what verified.'
        ),
        epilog=EPILOG,
    )
    parser.add_argument('bag', help='the .mcap bag')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--plots', metavar='DIR', help='write PNG figures into DIR')
    parser.add_argument(
        '--scenario',
        metavar='YAML',
        help=(
            'scenario file: field walls and obstacles when the bag lacks them, and the goal '
            'unless a goal_pose was sent'
        ),
    )
    parser.add_argument(
        '--namespace',
        metavar='NS',
        help=(
            'the vehicle to analyse: its topics are NS/quad/odom etc. (/clock stays '
            "global); default: the bag's only vehicle ('/' for the root namespace)"
        ),
    )
    parser.add_argument(
        '--goal-tolerance',
        type=positive_float,
        default=DEFAULT_GOAL_TOLERANCE,
        metavar='M',
        help='goal reached within this distance (default %(default)s m)',
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    scenario = None
    if args.scenario:
        from apf_world.scenario import ScenarioError, load_scenario

        try:
            scenario = load_scenario(args.scenario)
        except ScenarioError as err:
            print(f'apf_analyze: {err}', file=sys.stderr)
            return EXIT_BAD_INPUT
    flights = None  # a fleet's: name -> flight
    try:
        bag = read_bag(args.bag)
        if args.namespace is None and fleet_namespaces(bag.channels):
            metrics, flights, _ = analyze_fleet(bag, scenario, args.goal_tolerance)
        else:
            metrics, flight, _ = analyze_bag(
                bag, scenario, args.goal_tolerance, namespace=args.namespace
            )
    except (BagError, AnalysisError) as err:
        print(f'apf_analyze: {printable(err)}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except MemoryError:  # the reader's limits keep far below; a machine short of memory
        print(f'apf_analyze: {printable(args.bag)}: not enough memory', file=sys.stderr)
        return EXIT_BAD_INPUT
    metrics['bag']['path'] = args.bag
    shown = printable(args.bag)
    if not metrics['bag']['complete']:
        print(f'apf_analyze: warning: {shown}: {metrics["bag"]["problem"]}', file=sys.stderr)
    status = 0
    if args.plots:
        from apf_analysis.plots import write_fleet_plots, write_plots

        try:
            if flights is not None:
                written, skipped = write_fleet_plots(flights, args.plots, fleet=metrics['fleet'])
            else:
                written, skipped = write_plots(flight, args.plots)
        except OSError as err:
            print(
                f'apf_analyze: cannot write plots to {args.plots}: {err.strerror or err}',
                file=sys.stderr,
            )
            return EXIT_BAD_INPUT
        metrics['plots'] = [str(p) for p in written]
        for reason in skipped:
            print(f'apf_analyze: plot skipped: {reason}', file=sys.stderr)
        if not written:
            status = EXIT_NOTHING_PLOTTED
    if args.json:
        print(json_text(metrics, indent=2))
    else:
        print(format_fleet_summary(metrics) if flights is not None else format_summary(metrics))
        for plot in metrics.get('plots', []):
            print(f'plot: {plot}')
    if status == EXIT_NOTHING_PLOTTED:
        print(f'apf_analyze: {shown}: nothing to plot', file=sys.stderr)
    return status


if __name__ == '__main__':
    raise SystemExit(main())
