"""The report ``apf_mission`` prints at the end (:func:`format_report`): the verdict and the
flight's figures (a fleet's: one row per vehicle), then the bag, the plots, the logs."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from apf_common.topics import ODOM_TRUTH
from apf_common.untrusted import printable
from apf_mission.mission_core import (
    PAPER_PATH_LENGTH_M,
    Outcome,
    flies_the_paper_world,
    format_event,
)
from apf_mission.mission_result import MissionResult
from apf_world.geometry import polyline_length


def _fmt(value: Any, unit: str = '', digits: int = 2) -> str:
    if value is None:
        return 'n/a'
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    if isinstance(value, int | float):
        return f'{value:.{digits}f}{(" " + unit) if unit else ""}'
    return str(value)


def format_report(result: MissionResult) -> str:
    """The report ``apf_mission`` prints at the end: the verdict and the flight's figures
    (a fleet's: one row per vehicle), then the bag, the plots, the logs."""
    try:
        lines = _fleet_lines(result) if result.vehicles else _flight_lines(result)
        lines += _record_lines(result)
    except Exception as err:  # a bug: the verdict is still said, and report.json has the rest
        lines = [
            f'== mission {result.scenario.name}: {result.outcome.value.upper()} ({result.reason})',
            f'  report                 cannot be shown in full ({type(err).__name__}: {err})',
            f'  report and node logs   {result.report_dir}/',
        ]
    # Names, paths and reasons come from the user and the nodes: no raw control characters.
    return '\n'.join(printable(line) for line in lines)


def _flight_lines(result: MissionResult) -> list[str]:
    """The report's head for one vehicle: the verdict and the flight's figures."""
    a = result.analysis or {}
    first_plan = result.plans[0].length if result.plans else None
    flown = a.get('flown_path_length_m')
    paper = flies_the_paper_world(result.scenario)
    notes = [f'paper: {PAPER_PATH_LENGTH_M:.2f} m'] if paper else []
    if flown is None and len(result.odometry) > 1:  # no bag: from the monitor's samples
        flown = polyline_length([p for _, p in result.odometry])
        notes.append('from the sampled odometry')
    flown_note = f'({", ".join(notes)})' if notes else ''
    replans = ''
    if len(result.plans) > 1:
        replans = (
            f'   (then {len(result.plans) - 1} replans; the last {result.plans[-1].length:.2f} m)'
        )
    lines = [
        f'== mission {result.scenario.name}: {result.outcome.value.upper()} ({result.reason})',
        # Right under the verdict: it does not change it, but it must not be missed.
        *(f'  WARNING                {note}' for note in result.warnings),
        f'  flown path length      {_fmt(flown, "m")}   {flown_note}'.rstrip(),
        f'  planned path length    {_fmt(first_plan, "m")}{replans}',
        f'  flight time (sim)      {_fmt(a.get("flight_time_s", result.sim_time), "s")}',
        f'  wall time              {_fmt(result.wall_time, "s")}   '
        f'(the nodes released to the verdict; flight at '
        f'{_fmt(result.real_time_factor, "x", 1)} real time)',
        f'  final goal error       {_fmt(result.final_goal_error, "m", 3)}',
        f'  tracking RMSE / max    {_fmt(a.get("tracking_rmse_m"), "m", 3)} / '
        f'{_fmt(a.get("max_tracking_error_m"), "m", 3)}',
        f'  min clearance          {_fmt(a.get("min_clearance_m"), "m", 3)}',
        *_truth_line(a),
        f'  collided               {_fmt(a.get("collided", result.outcome is Outcome.COLLIDED))}',
        f'  local-minimum events   {len(result.events)}   plans received {len(result.plans)}',
    ]
    if result.events:
        lines += [f'    {i + 1}. {format_event(e)}' for i, e in enumerate(result.events)]
    if a.get('moving_obstacles') or a.get('evasive_actions'):
        from apf_analysis.analyze import moving_obstacle_lines

        lines += moving_obstacle_lines(a, '  ', 22)
    elif result.evasions:  # no bag: the evasive actions the monitor saw
        from apf_analysis.analyze import format_evasion
        from apf_common.contracts.evasion import is_start

        starts = sum(1 for e in result.evasions if is_start(e))
        lines.append(f'  evasive actions        {starts}')
        lines += [f'    {i + 1}. {format_evasion(e)}' for i, e in enumerate(result.evasions)]
    if result.fallbacks:
        lines.append(f'  navigation fallbacks   {len(result.fallbacks)}')
        lines += [f'    {i + 1}. {format_event(e)}' for i, e in enumerate(result.fallbacks)]
    return lines


def _truth_line(analysis: dict[str, Any]) -> list[str]:
    """Under the tracking and clearance: what they were measured against, when it is the
    truth beside a sensor's odometry."""
    if analysis.get('state_source') != ODOM_TRUTH:
        return []
    return [
        f'  measured against       the true state ({ODOM_TRUTH}; the controller flew on a '
        "sensor's odometry)"
    ]


def _record_lines(result: MissionResult) -> list[str]:
    """The report's tail: the bag, the analysis, the plots, the report, the logs."""
    a = result.analysis or {}
    lines = []
    if result.bag is not None:
        state = (
            'finalized'
            if result.bag_finalized
            else 'NOT finalized (readable up to its last chunk)'
        )
        lines.append(f'  bag                    {result.bag} ({state})')
    topic_counts = a.get('topics')
    if isinstance(topic_counts, dict) and topic_counts:
        lines.append(
            '  messages               '
            + ', '.join(f'{t} {n}' for t, n in sorted(topic_counts.items()))
        )
    if result.recording_error:
        lines.append(f'  recording              FAILED: {result.recording_error}')
    bag_state = a.get('bag') or {}
    if bag_state and not bag_state.get('complete'):
        lines.append(f'  bag check              {bag_state.get("problem")}')
    if result.analysis_error:
        lines.append(f'  analysis               {result.analysis_error}')
    if result.plots:
        lines.append(f'  plots                  {_plots_text(result.plots)}')
    if result.plots_error:
        lines.append(f'  plots                  {result.plots_error}')
    if result.report_path is not None and result.report_path.parent != result.report_dir:
        lines.append(f'  report                 {result.report_path}')
    elif result.report_path is None and result.report_error:
        lines.append(f'  report                 not written: {result.report_error}')
    lines.append(f'  report and node logs   {result.report_dir}/')
    for name, why in sorted(result.log_errors.items()):
        lines.append(f'  log of {name:16s} incomplete: {why}')
    bad = {k: v for k, v in result.node_exit_codes.items() if v not in (0, None)}
    if bad:
        lines.append('  node exit codes        ' + ', '.join(f'{k} {v}' for k, v in bad.items()))
    return lines


def _plots_text(plots: list[Path]) -> str:
    """``DIR/ (field.png, ...)``; a fleet's ``DIR/ (fleet.png; in uav1/, uav2/: field.png,
    ...)`` when every vehicle has the same figures (else each one's path)."""
    folder = plots[0].parent
    own = [p.name for p in plots if p.parent == folder]
    vehicles: dict[str, list[str]] = {}
    for p in plots:
        if p.parent != folder:
            vehicles.setdefault(p.parent.name, []).append(p.name)
    shares = {tuple(names) for names in vehicles.values()}
    if len(shares) == 1 and all(p.parent.parent == folder for p in plots if p.parent != folder):
        inside = ', '.join(f'{name}/' for name in vehicles)
        own.append(f'in {inside}: ' + ', '.join(next(iter(shares))))
        return f'{folder}/ (' + '; '.join(own) + ')'
    return f'{folder}/ (' + ', '.join(p.relative_to(folder).as_posix() for p in plots) + ')'


def _fleet_lines(result: MissionResult) -> list[str]:
    """The report's head for a fleet: the whole mission's verdict, then one row per
    vehicle (its verdict, goal error, flown path, flight time, closest approach to
    another vehicle), the fleet's closest approach and the times."""
    from apf_analysis.analyze import fleet_approach_line, signed

    lines = [
        f'== mission {result.scenario.name} ({len(result.vehicles)} vehicles): '
        f'{result.outcome.value.upper()} ({result.reason})',
        *(f'  WARNING                {note}' for note in result.warnings),
        f'  {"vehicle":12s} {"verdict":12s} {"goal error":11s} {"flown path":11s} '
        f'{"flight time":12s} closest vehicle',
    ]
    for v in result.vehicles:
        verdict = 'FLYING' if v.outcome is None else v.outcome.value.upper()
        near = v.closest_vehicle
        closest = (
            'n/a'
            if near is None
            else f'{signed(near["clearance_m"])} m to {near["other"]} '
            f'at t = {near["time_s"]:.2f} s'
        )
        lines.append(
            f'  {v.name:12s} {verdict:12s} {_fmt(v.final_goal_error, "m", 3):11s} '
            f'{_fmt(v.flown_path_length, "m"):11s} {_fmt(v.flight_time, "s"):12s} {closest}'
        )
    a = result.analysis or {}
    fleet = a.get('fleet') or {}
    pair = fleet.get('closest_approach')
    if pair is None:  # no bag: from the watchers' samples, as the rows
        pair = min(
            (v.closest_vehicle for v in result.vehicles if v.closest_vehicle),
            key=lambda near: near['clearance_m'],
            default=None,
        )
    source = '' if fleet or pair is None else ' (from the sampled odometry)'
    lines.append('  ' + fleet_approach_line(pair, width=22, note=source))
    lines += [
        f'  flight time (sim)      {_fmt(a.get("flight_time_s", result.sim_time), "s")}',
        f'  wall time              {_fmt(result.wall_time, "s")}   '
        f'(the nodes released to the verdict; flight at '
        f'{_fmt(result.real_time_factor, "x", 1)} real time)',
    ]
    for v in result.vehicles:  # why each one that has a verdict did not reach
        if v.outcome not in (Outcome.REACHED, None):
            lines.append(f'  {v.name + ":":22s} {v.reason}')
    return lines
