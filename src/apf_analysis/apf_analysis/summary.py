"""The human-readable reports of ``apf_analyze``: one vehicle's (:func:`format_summary`), a
fleet's (:func:`format_fleet_summary`), and the lines the mission's report shares with
them (the moving obstacles, the evasive actions, the fleet's closest approach)."""

from __future__ import annotations

from typing import Any

from apf_analysis.fleet import closest_to_others
from apf_analysis.metrics import METRIC_KEYS
from apf_common import topics as names
from apf_common.contracts import evasion

_UNITS = {
    'flight_time_s': 's',
    'flown_path_length_m': 'm',
    'planned_path_length_m': 'm',
    'final_goal_error_m': 'm',
    'tracking_rmse_m': 'm',
    'max_tracking_error_m': 'm',
    'min_clearance_m': 'm',
}


def _flight_lines(metrics: dict[str, Any]) -> list[str]:
    """The report's lines on the vehicle, the flight's start and end, and the goal."""
    lines = []
    if metrics.get('namespace') not in (None, '/'):
        lines.append(f'{"vehicle":24s} {metrics["namespace"]}')
    missing = metrics.get('missing', {})
    if metrics.get('complete_start') is False:
        lines.append(f'{"start":24s} INCOMPLETE: {missing.get("start")}')
    elif metrics.get('complete_start'):
        lines.append(
            f'{"start":24s} complete (first odometry at t = {metrics["flight_start_s"]:.2f} s)'
        )
    if metrics.get('flight_end') is not None:
        text = f'{metrics["flight_end"]} (t = {metrics["flight_end_s"]:.2f} s)'
        after = metrics.get('recorded_after_flight_s') or 0.0
        if after > 0.0:
            text += f'; {after:.2f} s recorded after it are left out'
        lines.append(f'{"flight end":24s} {text}')
    if metrics.get('state_source') == names.ODOM_TRUTH:
        lines.append(f'{"measured against":24s} the true state ({names.ODOM_TRUTH}; the '
                     f"controller flew on {names.ODOM}, a sensor's)")  # fmt: skip
    goal = metrics.get('goal')
    if goal is not None:
        lines.append(
            f'{"goal":24s} ({goal[0]:.2f}, {goal[1]:.2f}) from {metrics.get("goal_source")}'
        )
    else:
        lines.append(f'{"goal":24s} missing: {missing.get("goal", "not known")}')
    return lines


def format_evasion(action: dict[str, Any]) -> str:
    """One evasive action in a line: when, which obstacle, how near."""
    return evasion.describe(action)


def moving_obstacle_lines(metrics: dict[str, Any], indent: str = '', width: int = 24) -> list[str]:
    """The report's lines on the moving obstacles (closest approach to each) and on the
    evasive actions; none when there were neither. ``width``: of the label column."""
    lines = []
    for item in metrics.get('moving_obstacles') or []:
        x, y = item['position']
        lines.append(
            f'{indent}{"closest approach":{width}s} {item["closest_approach_m"]:.3f} m to '
            f'{item["obstacle"]} (moving) at t = {item["time_s"]:.2f} s, vehicle at '
            f'({x:.2f}, {y:.2f})'
        )
    actions = metrics.get('evasive_actions') or []
    if actions or (metrics.get('moving_obstacles') and metrics.get('evasion_recorded')):
        starts = sum(1 for a in actions if evasion.is_start(a))
        lines.append(f'{indent}{"evasive actions":{width}s} {starts}')
        lines += [f'{indent}  {i + 1}. {format_evasion(a)}' for i, a in enumerate(actions)]
    return lines


def format_summary(metrics: dict[str, Any]) -> str:
    """The human-readable report of ``apf_analyze``."""
    lines = []
    bag = metrics.get('bag', {})
    if bag:
        state = 'complete' if bag.get('complete') else f'INCOMPLETE ({bag.get("problem")})'
        lines.append(f'bag: {bag.get("path")} [{state}]')
    lines += _flight_lines(metrics)
    for key in METRIC_KEYS:
        value = metrics.get(key)
        if value is None:
            text = f'missing: {metrics["missing"].get(key, "not computable")}'
        elif isinstance(value, bool):
            text = 'yes' if value else 'no'
        elif isinstance(value, float):
            text = f'{value:.3f} {_UNITS.get(key, "")}'.rstrip()
        else:
            text = str(value)
        if key == 'min_clearance_m' and metrics.get('min_clearance_object'):
            text += f' (to {metrics["min_clearance_object"]})'
        if key == 'collided' and metrics.get('collision'):
            text += f' ({metrics["collision"].get("object")}, {metrics["collision"].get("kind")})'
        lines.append(f'{key:24s} {text}')
    lines += moving_obstacle_lines(metrics)
    return '\n'.join(lines + topic_and_warning_lines(metrics))


def topic_and_warning_lines(metrics: dict[str, Any]) -> list[str]:
    """The closing lines of a summary: the messages per topic, then the warnings."""
    lines = ['topics:']
    lines += [f'  {t:30s} {n}' for t, n in sorted(metrics.get('topics', {}).items())]
    return lines + [f'warning: {w}' for w in metrics.get('warnings', [])]


def signed(value: float, digits: int = 3) -> str:
    """``value`` to ``digits`` places, without the sign of a value that rounds to zero
    (two vehicles touching: -0.000 would read as a mistake)."""
    text = f'{value:.{digits}f}'
    return text[1:] if text.startswith('-') and float(text) == 0.0 else text


def _cell(value: Any, unit: str = 'm', digits: int = 3) -> str:
    if value is None:
        return 'n/a'
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    return f'{signed(value, digits)} {unit}'


def fleet_approach_line(
    pair: dict[str, Any] | None, label: str = 'closest approach', width: int = 24, note: str = ''
) -> str:
    """The fleet's closest approach in one line (``label`` first, ``width`` wide;
    ``note``: appended, where the figure comes from)."""
    if pair is None:
        return f'{label:{width}s} n/a (fewer than two vehicles flew)'
    first, second = pair['vehicles']
    return (
        f'{label:{width}s} {signed(pair["clearance_m"])} m between {first} and {second} (centres '
        f'{pair["distance_m"]:.3f} m apart, less both collision radii) at t = '
        f'{pair["time_s"]:.2f} s{note}'
    )


def format_fleet_summary(metrics: dict[str, Any]) -> str:
    """The human-readable report of ``apf_analyze`` on a fleet's bag: one row per vehicle,
    the fleet's closest approach, then each vehicle's full report."""
    lines = []
    bag = metrics.get('bag', {})
    if bag:
        state = 'complete' if bag.get('complete') else f'INCOMPLETE ({bag.get("problem")})'
        lines.append(f'bag: {bag.get("path")} [{state}]')
    vehicles = metrics['vehicles']
    fleet = metrics['fleet']
    nearest = closest_to_others(fleet)
    lines.append(f'fleet of {len(vehicles)}: {", ".join(vehicles)}')
    lines.append(
        f'  {"vehicle":12s} {"reached":8s} {"goal error":11s} {"flown path":11s} '
        f'{"flight time":12s} {"min clearance":14s} closest vehicle'
    )
    for name, m in vehicles.items():
        near = nearest.get(name)
        other = 'n/a' if near is None else f'{signed(near["clearance_m"])} m to {near["other"]}'
        lines.append(
            f'  {name:12s} {_cell(m.get("reached_goal")):8s} '
            f'{_cell(m.get("final_goal_error_m")):11s} '
            f'{_cell(m.get("flown_path_length_m"), digits=2):11s} '
            f'{_cell(m.get("flight_time_s"), "s", 2):12s} '
            f'{_cell(m.get("min_clearance_m")):14s} {other}'
        )
    lines.append(fleet_approach_line(fleet.get('closest_approach')))
    short = [n for n, m in vehicles.items() if m.get('reached_goal') is not True]
    hit = [n for n, m in vehicles.items() if m.get('collided')]
    reached = _cell(metrics.get('reached_goal'))
    lines.append(
        f'{"reached_goal":24s} {reached} '
        + ('(every vehicle)' if not short else f'(not: {", ".join(short)})')
    )
    collided = _cell(metrics.get('collided'))
    lines.append(f'{"collided":24s} {collided}' + (f' ({", ".join(hit)})' if hit else ''))
    for name, m in vehicles.items():
        lines.append(f'== {name}')
        own = format_summary({k: v for k, v in m.items() if k not in ('bag', 'warnings')})
        lines += ['  ' + line for line in own.splitlines() if line != 'topics:']
    return '\n'.join(lines + topic_and_warning_lines(metrics))
