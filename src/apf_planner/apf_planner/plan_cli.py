"""apf_plan: plan offline in a scenario's potential field and report (docs/planner.md).

    apf_plan [SCENARIO] [--method hybrid|verlet|plain|navigation] [--json] [--plot PNG]

Default scenario: the embedded reconstruction of the paper's (Table I, Fig. 3). Exit
status 0 when the plan reaches the goal, 1 when it does not (trapped, unreachable,
collided, ...), 2 for a bad scenario (one line naming the offending key) or an unwritable
plot.
"""

from __future__ import annotations

import argparse
import json
import sys

from apf_planner.field import field_from_scenario
from apf_planner.planner import PlanResult, plan
from apf_world.scenario import PLANNER_METHODS, ScenarioError, load_scenario


def summary(result: PlanResult, scenario_name: str) -> str:
    """The readable report: outcome, length, time, clearance and each local minimum."""
    lines = [
        f'scenario {scenario_name}, method {result.method}: {result.status}'
        + (f' ({result.failure} at {result.failure_point})' if result.failure else ''),
        f'  path length    {result.path_length_m:.2f} m, {len(result.waypoints)} waypoints, '
        f'{result.iterations} iterations',
        f'  planning time  {result.plan_time_s * 1e3:.2f} ms',
        f'  min clearance  {result.min_clearance_m:.3f} m from the centre '
        f'(robot radius {result.robot_radius_m:g} m)',
        f'  local minima   {len(result.local_minima)}',
    ]
    if len(result.segments) > 1 or result.fallback is not None:
        parts = ', '.join(
            f'{seg["method"]} {seg["from_index"]}-{seg["to_index"]}' for seg in result.segments
        )
        lines.append(f'  made by        {parts or "none"} (waypoint indices)')
    if result.fallback is not None:
        fb = result.fallback
        lines.append(
            f'  fallback       verlet {fb["verlet_status"]}; the navigation function took over '
            f'at {fb["position"]} (grid {fb["grid_resolution_m"]:g} m, '
            f'{fb["grid_levels"]} level(s))'
        )
    for k, event in enumerate(result.local_minima, 1):
        distances = ', '.join(f'{n} {d:.4f}' for n, d in event.distances_m.items())
        lines.append(
            f'    {k}. predicted {event.predicted} from {event.position} '
            f'({event.detected_by}); distances: {distances}; '
            f'neglected: {", ".join(event.neglected)}'
        )
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='apf_plan',
        description='Plan a path in a scenario with the APF field (paper sections II, IV).',
        epilog='exit status: 0 reached, 1 the plan failed (see status), 2 bad input',
    )
    parser.add_argument(
        'scenario',
        nargs='?',
        default=None,
        help='scenario YAML (default: the embedded reconstruction of the paper scenario)',
    )
    parser.add_argument(
        '--method',
        choices=PLANNER_METHODS,
        default=None,
        help="path generation method (default: the scenario's planner.method, hybrid): "
        "hybrid = the paper's verlet, then the navigation function where verlet is trapped; "
        'verlet and plain are the paper alone; navigation is the complete method alone',
    )
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--plot', metavar='PNG', help='draw the field, the path and events')
    args = parser.parse_args(argv)
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as err:
        print(f'apf_plan: invalid scenario: {err}', file=sys.stderr)
        return 2
    fld = field_from_scenario(scenario)
    result = plan(scenario, args.method, potential_field=fld)
    if args.plot:
        from apf_planner.plot import plot_plan  # matplotlib only when asked

        try:
            plot_plan(fld, [result], args.plot)
        except OSError as err:
            print(f'apf_plan: cannot write {args.plot}: {err.strerror}', file=sys.stderr)
            return 2
    if args.json:
        out = {'scenario': scenario.name, **result.to_dict()}
        print(json.dumps(out))
    else:
        print(summary(result, scenario.name))
        if args.plot:
            print(f'  plot           {args.plot}')
    return 0 if result.success else 1


if __name__ == '__main__':
    raise SystemExit(main())
