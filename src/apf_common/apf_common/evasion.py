"""The records of ``quad/evasion`` (docs/interfaces.md): one JSON object per start or end
of an evasive action of the controller's reactive layer, read by the mission monitor,
the analysis and the plots. No ROS here.

A start has ``stamp`` (the odometry's, sim s), ``obstacle`` and ``clearance_m`` (from the
vehicle's surface); an end has ``stamp``, ``started``, ``duration_s``, ``obstacles``,
``min_clearance_m`` and ``escape_steps`` (absent from records of older bags).
"""

from __future__ import annotations

from typing import Any

START = 'evasion_start'
END = 'evasion_end'


def is_start(record: dict[str, Any]) -> bool:
    return record.get('kind') == START


def start_stamps(records: list[dict[str, Any]]) -> list[float]:
    """When each evasive action began (sim s), in the order of the records."""
    return [
        float(r['stamp'])
        for r in records
        if is_start(r) and isinstance(r.get('stamp'), int | float)
    ]


def describe(record: dict[str, Any]) -> str:
    """One record in a line: when, what, which obstacle, how near."""
    stamp = record.get('stamp')
    when = f't = {stamp:.2f} s: ' if isinstance(stamp, int | float) else ''
    if record.get('kind') == END:
        names = record.get('obstacles')
        which = ', '.join(map(str, names)) if isinstance(names, list) and names else '?'
        clearance = record.get('min_clearance_m')
        near = f', closest {clearance:.2f} m' if isinstance(clearance, int | float) else ''
        duration = record.get('duration_s')
        took = f' after {duration:.2f} s' if isinstance(duration, int | float) else ''
        steps = record.get('escape_steps')
        escaped = f', escape check {steps} steps' if isinstance(steps, int) and steps > 0 else ''
        return f'{when}end evading {which}{took}{near}{escaped}'
    clearance = record.get('clearance_m')
    near = f' at {clearance:.2f} m' if isinstance(clearance, int | float) else ''
    kind = 'start' if is_start(record) else str(record.get('kind', '?'))
    return f'{when}{kind} evading {record.get("obstacle", "?")}{near}'
