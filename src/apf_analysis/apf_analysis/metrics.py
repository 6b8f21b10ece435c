"""One vehicle's flight metrics (:func:`compute_metrics`, the ``apf_analyze --json`` contract
of docs/mission.md), from a decoded :class:`~apf_analysis.flight.FlightData` alone.

Definitions (all lengths in metres, times in seconds of the odometry header stamps):

- the vehicle: with ``namespace`` given, the topics ``NS/quad/odom`` etc. (``/clock`` is
  global); without, the one vehicle of the bag (:func:`vehicle_namespaces`; several are
  an :class:`AnalysisError` naming them).
- the odometry measured on (``state_source``): ``quad/odom_truth``, the true state, when
  the bag has it (a flight on a sensor's noisy, late ``quad/odom``: docs/simulator.md,
  'Odometry as a sensor'); else ``quad/odom``, which is the true state without a sensor.
  Every metric below that says odometry means this one.
- the flight starts at the first ``quad/odom`` (t = 0 in a complete bag). ``complete_start``
  is false, with the reason under ``missing['start']``, when that first odometry is later
  than one odometry period (the median interval between stamps) after t = 0, or the
  vehicle moves faster than :data:`REST_SPEED` there: the bag misses the start of the
  flight. The metrics are still those of the recorded part (flagged, not hidden).
- the flight ends at the verdict (``flight_end`` says which one): the ``verdict_time_s`` of
  a terminal ``mission/status`` when the bag has one; else the first collision
  (``quad/status``); else the moment the vehicle has hovered at the goal (within
  ``goal_tolerance_m`` horizontally, slower than 0.1 m/s, for 1 s of sim time:
  :class:`apf_common.contracts.hover.HoverDetector`, the mission judge's rule); else the last
  odometry. Everything recorded after the verdict (a graph left hovering until Ctrl-C)
  is left out of the flight metrics below. ``odometry_gaps``: stretches of the flight
  longer than two periods without odometry (a warning: the bag lost them).
- ``flight_time_s``: the flight's end minus its start.
- ``flown_path_length_m``: length of the polyline of odometry positions (3-D) in the flight.
- ``planned_path_length_m``: length of the last ``plan`` (3-D polyline of its poses).
- ``first_planned_path_length_m``: length of the first ``plan`` (from the start); ``plans``:
  how many plans came.
- goal (``goal_source`` says which): the last ``goal_pose`` taken by the planner's rule
  (:func:`apf_world.goals.goal_refusal`: not one in another frame than ``map``), else the
  scenario's goal when a scenario is given, else the goal of the recorded
  ``mission/status``, else none (``reached_goal`` is then null). Never the end of a plan:
  a plan ends wherever the planner stopped, which is not where the vehicle was sent.
- ``final_goal_error_m``: horizontal (x, y) distance from the position at the flight's end
  to the goal; ``reached_goal``: that error is at most ``goal_tolerance_m`` and no
  collision.
- ``tracking_rmse_m`` / ``max_tracking_error_m``: 3-D distance between each
  ``quad/reference`` position and the odometry position at the reference's stamp
  (linear interpolation between odometry samples); references outside the flight are
  left out.
- ``min_clearance_m``: smallest horizontal signed distance from the vehicle's centre to an
  obstacle (``world/obstacles`` as it was at that time, moving obstacles included) or a
  wall of the field (when the field is known), over the flight; negative means inside.
- ``collided``: a ``quad/status`` message with ``collided`` true up to the flight's end
  (without that topic: whether the clearance went negative, when obstacles are known).
- ``rotor_commands``: the simulator's counts of rotor commands this controller never sends
  (``saturated_commands`` beyond the rotor limits, clipped and applied;
  ``rejected_commands``; ``future_commands``: :mod:`apf_common.contracts.sim_status`), the highest
  each ``quad/status`` in the bag gave; None when no status has them. Any makes a warning.
- ``local_minima_events``: the number of local-minimum ``planner/events`` messages
  (``local_minima``: those events); ``fallbacks``: the events of plans that the navigation
  function took over (docs/planner.md).
- ``moving_obstacles``: for each obstacle whose position changes between
  ``world/obstacles`` messages, its closest approach over the flight: the smallest
  horizontal signed distance from the vehicle's centre to the obstacle where it was at
  that moment (``closest_approach_m``), when (``time_s``), where the vehicle and the
  obstacle's centre were (``position``, ``obstacle_position``), and how far the obstacle
  travelled in the flight (``track_length_m``); sorted by closest approach. The tracks
  themselves (:func:`obstacle_tracks`) are drawn on the field plot.
- ``evasive_actions``: the controller's evasive actions within the flight, from
  ``quad/evasion`` (docs/interfaces.md, ``apf_common.contracts.evasion``): ``stamp``, ``kind``
  (``evasion_start`` or ``evasion_end``),
  ``obstacle``, ``distance_m``, in stamp order; ``evasion_recorded``: whether the bag
  has that topic at all (without it the list is empty and says nothing).
- ``topics``: message count per recorded topic.

A metric whose topics are absent is ``None`` and listed in ``missing`` with the reason.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from apf_analysis.flight import (
    FlightData,
)
from apf_analysis.flight_span import (
    flight_end,
    missed_start,
    odometry_gaps,
    odometry_period,
)
from apf_common import topics as names
from apf_common.contracts import mission_status, sim_status
from apf_common.contracts.sim_status import command_counts, command_warning
from apf_world.clearance import MAP_SOURCE
from apf_world.geometry import polyline_length
from apf_world.walls import WALL_NAMES, wall_gaps

DEFAULT_GOAL_TOLERANCE = 0.2  # m
METRIC_KEYS = (
    'flight_time_s',
    'flown_path_length_m',
    'planned_path_length_m',
    'reached_goal',
    'final_goal_error_m',
    'tracking_rmse_m',
    'max_tracking_error_m',
    'min_clearance_m',
    'collided',
    'local_minima_events',
)


# -- the flight's start and end ------------------------------------------------------------


# -- metrics -------------------------------------------------------------------------------


def tracking_errors(
    flight: FlightData, until: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(times, 3-D errors) of each reference inside the odometry's time span (and not after
    ``until`` when given)."""
    if len(flight.odom_t) < 2 or not len(flight.reference_t):
        return np.zeros(0), np.zeros(0)
    end = flight.odom_t[-1] if until is None else min(until, flight.odom_t[-1])
    inside = (flight.reference_t >= flight.odom_t[0]) & (flight.reference_t <= end)
    t = flight.reference_t[inside]
    actual = np.column_stack(
        [np.interp(t, flight.odom_t, flight.odom_p[:, axis]) for axis in range(3)]
    )
    return t, np.linalg.norm(flight.reference_p[inside] - actual, axis=1)


def clearances(flight: FlightData) -> tuple[np.ndarray, list[str]]:
    """Per odometry sample: the smallest signed horizontal distance, and to what."""
    n = len(flight.odom_t)
    best = np.full(n, np.inf)
    what = [''] * n
    if not n:
        return best, what
    xy = flight.odom_p[:, :2]
    if flight.obstacles:
        starts = np.array([t for t, _ in flight.obstacles])
        # The obstacles in force at each sample: the last message at or before it (the first
        # message also covers samples before it: latched worlds arrive with the first odometry).
        which = np.clip(np.searchsorted(starts, flight.odom_t, side='right') - 1, 0, None)
        for index, (_, obstacles) in enumerate(flight.obstacles):
            rows = np.nonzero(which == index)[0]
            for obstacle in obstacles:
                if not len(rows):
                    break
                distance = obstacle.signed_distance(xy[rows])
                closer = distance < best[rows]
                best[rows[closer]] = distance[closer]
                for row in rows[closer]:
                    what[row] = obstacle.name
    if flight.field_bounds is not None:
        xmin, ymin, xmax, ymax = flight.field_bounds
        gaps = wall_gaps(xy[:, 0], xy[:, 1], (xmax - xmin, ymax - ymin), (xmin, ymin))
        for name, distance in zip(WALL_NAMES, gaps, strict=True):
            closer = distance < best
            best[closer] = distance[closer]
            for row in np.nonzero(closer)[0]:
                what[row] = name
    if flight.occupancy is not None:
        # Blocked cells are solid, so inside one the distance is 0 (the map has no sign);
        # a sample beyond the field's size from the map is not near it (nor measurable).
        offset = np.abs(xy - np.asarray(flight.occupancy.origin))
        finite = np.flatnonzero(np.isfinite(xy).all(axis=1) & (offset.max(axis=1) < 1e6))
        distance = flight.occupancy.clearance(xy[finite])
        closer = distance < best[finite]
        best[finite[closer]] = distance[closer]
        for row in finite[closer]:
            what[row] = MAP_SOURCE
    return best, what


def obstacle_tracks(flight: FlightData) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The moving obstacles' tracks from ``world/obstacles``: name -> (times, (N, 2)
    centres, the centroid for a polygon), for each obstacle whose centre changes between
    messages (worlds that came from a scenario or the planner's markers are not
    counted: they are not recorded positions)."""
    samples: dict[str, list[tuple[float, np.ndarray]]] = {}
    for t, obstacles in flight.obstacles:
        if not math.isfinite(t):
            continue
        for obstacle in obstacles:
            samples.setdefault(obstacle.name, []).append((t, obstacle.centroid()))
    tracks = {}
    for name, points in samples.items():
        xy = np.array([p for _, p in points], dtype=float)
        if len(xy) > 1 and float(np.abs(xy - xy[0]).max()) > 1e-9:
            tracks[name] = (np.array([t for t, _ in points]), xy)
    return tracks


def closest_approaches(flight: FlightData, end: int | None = None) -> list[dict[str, Any]]:
    """Per moving obstacle, its closest approach to the vehicle over the odometry samples
    ``[:end]`` (the obstacle where it was at each sample: the last ``world/obstacles`` at
    or before it); sorted by distance."""
    tracks = obstacle_tracks(flight)
    n = len(flight.odom_t) if end is None else min(end, len(flight.odom_t))
    if not tracks or not n or not flight.obstacles:
        return []
    t, xy = flight.odom_t[:n], flight.odom_p[:n, :2]
    starts = np.array([s for s, _ in flight.obstacles])
    which = np.clip(np.searchsorted(starts, t, side='right') - 1, 0, None)
    best: dict[str, tuple[float, int, np.ndarray]] = {}
    for index, (_, obstacles) in enumerate(flight.obstacles):
        rows = np.nonzero(which == index)[0]
        if not len(rows):
            continue
        for obstacle in obstacles:
            if obstacle.name not in tracks:
                continue
            distance = obstacle.signed_distance(xy[rows])
            k = int(np.argmin(distance))
            if obstacle.name not in best or distance[k] < best[obstacle.name][0]:
                best[obstacle.name] = (float(distance[k]), int(rows[k]), obstacle.centroid())
    out = []
    for name, (distance, row, centre) in best.items():
        times, points = tracks[name]
        inside = (times >= t[0]) & (times <= t[-1])
        out.append(
            {
                'obstacle': name,
                'closest_approach_m': distance,
                'time_s': float(t[row]),
                'position': [float(v) for v in xy[row]],
                'obstacle_position': [float(v) for v in centre],
                'track_length_m': polyline_length(points[inside]) if inside.sum() > 1 else 0.0,
            }
        )
    return sorted(out, key=lambda item: item['closest_approach_m'])


# Positions near the float limit overflow in the lengths: reported as unknown, not warned.
@np.errstate(over='ignore', invalid='ignore')
def compute_metrics(
    flight: FlightData, goal_tolerance: float = DEFAULT_GOAL_TOLERANCE
) -> dict[str, Any]:
    """The metrics of the contract over the flight (its start to its verdict), ``None`` for
    each one the bag cannot give."""
    metrics: dict[str, Any] = dict.fromkeys(METRIC_KEYS)
    missing = _Missing()
    have_odom = len(flight.odom_t) > 0
    no_odom = flight.odometry_problem or f'no messages on {flight.odometry_topic}'
    goal, goal_source = flight.goal_and_source
    t_end, end_note, start_problem = _span_metrics(flight, goal_tolerance, metrics)
    # The samples of the flight: from the first odometry up to the verdict.
    end = 0
    notes: list[str] = []
    if have_odom:
        end = max(1, int(np.searchsorted(flight.odom_t, t_end + 1e-9, side='right')))
        notes += _path_metrics(flight, t_end, end, metrics, missing)
    else:
        missing.need(
            ('flight_time_s', 'flown_path_length_m', 'complete_start', 'flight_end'), no_odom
        )
    _plan_metrics(flight, metrics, missing)
    _goal_error(flight, goal, end, no_odom, metrics, missing)
    _tracking_metrics(flight, t_end, no_odom, metrics, missing)
    notes += _clearance_metrics(flight, end, no_odom, metrics, missing)
    _collision_metrics(flight, t_end, metrics, missing)
    if metrics['final_goal_error_m'] is not None and metrics['collided'] is not None:
        metrics['reached_goal'] = bool(
            metrics['final_goal_error_m'] <= goal_tolerance and not metrics['collided']
        )
    else:
        missing.need(('reached_goal',), 'needs the goal error and the collision flag')
    if names.PLANNER_EVENTS in flight.present:
        metrics['local_minima_events'] = len(flight.events)
        metrics['local_minima'] = flight.events
        metrics['fallbacks'] = flight.fallbacks
    else:
        missing.need(('local_minima_events',), f'{names.PLANNER_EVENTS} is not in the bag')
    metrics['moving_obstacles'] = closest_approaches(flight, end if have_odom else 0)
    slack = metrics['odometry_period_s'] or 0.0
    metrics['evasive_actions'] = [
        e for e in flight.evasions if t_end is None or float(e['stamp']) <= t_end + slack
    ]
    metrics['evasion_recorded'] = names.EVASION in flight.present
    metrics['rotor_commands'] = command_counts(flight.statuses)
    command_note = command_warning(metrics['rotor_commands'])
    metrics['goal'] = None if goal is None else [float(v) for v in goal]
    metrics['goal_source'] = goal_source
    metrics['state_source'] = flight.odometry_topic
    metrics['goal_tolerance_m'] = goal_tolerance
    metrics['topics'] = dict(flight.topics)
    metrics['missing'] = {k: v for k, v in missing.reasons.items() if metrics.get(k) is None}
    if start_problem is not None:
        # Not a missing metric but a missing part of the bag: the metrics above cover only
        # what was recorded, so say so where every reader of `missing` looks.
        metrics['missing']['start'] = start_problem
    warnings = list(flight.warnings) + ([end_note] if end_note else []) + notes
    warnings += [command_note] if command_note else []
    if warnings:
        metrics['warnings'] = warnings
    return metrics


class _Missing:
    """Why each metric the bag cannot give is missing: the first reason given for it."""

    def __init__(self) -> None:
        self.reasons: dict[str, str] = {}

    def need(self, keys: Sequence[str], reason: str) -> None:
        for key in keys:
            self.reasons.setdefault(key, reason)


def _span_metrics(
    flight: FlightData, goal_tolerance: float, metrics: dict[str, Any]
) -> tuple[float | None, str | None, str | None]:
    """The flight's start and end (:func:`flight_end`), the odometry's period and problems,
    and the mission status's verdict; returns (the end, a note on it, why the bag misses
    the start)."""
    have_odom = len(flight.odom_t) > 0
    t_end, end_rule, end_note = flight_end(flight, goal_tolerance)
    start_problem = missed_start(flight.odom_t, flight.odom_speed)
    metrics['namespace'] = flight.namespace
    metrics['complete_start'] = None if not have_odom else start_problem is None
    metrics['flight_start_s'] = flight.t0 if have_odom else None
    metrics['flight_end_s'] = t_end
    metrics['flight_end'] = end_rule
    metrics['odometry_period_s'] = odometry_period(flight.odom_t)
    metrics['odometry_problem'] = flight.odometry_problem
    metrics['clock_problem'] = flight.clock_problem
    verdict = flight.verdict
    metrics['mission_status'] = (
        None
        if verdict is None
        else {
            'phase': verdict.phase,
            'reason': verdict.reason,
            'verdict_time_s': verdict.verdict_time_s,
        }
    )
    return t_end, end_note, start_problem


def _path_metrics(
    flight: FlightData, t_end: float, end: int, metrics: dict[str, Any], missing: _Missing
) -> list[str]:
    """The flight's time and flown path over its samples ``[:end]``, what was recorded
    after it, and the gaps in its odometry; returns the warning on the gaps, if any."""
    metrics['flight_time_s'] = float(t_end - flight.odom_t[0])
    metrics['flown_path_length_m'] = _finite(polyline_length(flight.odom_p[:end]))
    missing.need(('flown_path_length_m',), 'the odometry positions are too large to measure')
    metrics['recorded_after_flight_s'] = float(flight.odom_t[-1] - t_end)
    gaps = odometry_gaps(flight.odom_t[:end], metrics['odometry_period_s'])
    metrics['odometry_gaps'] = [list(gap) for gap in gaps]
    if not gaps:
        return []
    longest = max(gaps, key=lambda gap: gap[1] - gap[0])
    return [
        f'{len(gaps)} gap(s) in the odometry of the flight, the longest '
        f'{longest[1] - longest[0]:.2f} s after t = {longest[0]:.2f} s: the bag lost '
        'those messages (the metrics interpolate across)'
    ]


def _plan_metrics(flight: FlightData, metrics: dict[str, Any], missing: _Missing) -> None:
    """The last plan's length, the first's (from the start: the figure to set beside a
    paper's) and how many came."""
    if flight.plan is not None:
        metrics['planned_path_length_m'] = polyline_length(flight.plan)
        metrics['first_planned_path_length_m'] = polyline_length(flight.plans[0][1])
        metrics['plans'] = len(flight.plans)
    else:
        missing.need(
            ('planned_path_length_m', 'first_planned_path_length_m'),
            f'no messages on {names.PLAN}',
        )


def _goal_error(
    flight: FlightData,
    goal: np.ndarray | None,
    end: int,
    no_odom: str,
    metrics: dict[str, Any],
    missing: _Missing,
) -> None:
    """The horizontal distance from the position at the flight's end to the goal."""
    if goal is not None and len(flight.odom_t):
        error = float(np.linalg.norm(flight.odom_p[end - 1, :2] - goal))
        metrics['final_goal_error_m'] = _finite(error)
        missing.need(('final_goal_error_m',), 'the final position is too far out to measure')
    else:
        missing.need(
            ('final_goal_error_m', 'reached_goal', 'goal'),
            no_odom
            if not len(flight.odom_t)
            else (
                f'no goal: no {names.GOAL_POSE}, no scenario (--scenario) and no goal in '
                f'{names.MISSION_STATUS}'
            ),
        )


def _tracking_metrics(
    flight: FlightData,
    t_end: float | None,
    no_odom: str,
    metrics: dict[str, Any],
    missing: _Missing,
) -> None:
    """The RMS and the largest distance between the references and the flight."""
    _, errors = tracking_errors(flight, t_end)
    if len(errors):
        metrics['tracking_rmse_m'] = float(np.sqrt(np.mean(errors**2)))
        metrics['max_tracking_error_m'] = float(np.max(errors))
    else:
        missing.need(
            ('tracking_rmse_m', 'max_tracking_error_m'),
            no_odom
            if not len(flight.odom_t)
            else f'no {names.REFERENCE} messages within the flight',
        )


def _clearance_metrics(
    flight: FlightData, end: int, no_odom: str, metrics: dict[str, Any], missing: _Missing
) -> list[str]:
    """The smallest clearance over the flight's samples ``[:end]`` and to what; returns
    the warning on samples without one, if any."""
    notes = []
    clearance, what = clearances(flight)
    clearance, what = clearance[:end], what[:end]
    unknown = np.isnan(clearance)
    if unknown.any():
        notes.append(
            f'{int(np.count_nonzero(unknown))} odometry samples have no clearance (an obstacle '
            'with NaN or infinite values): left out of min_clearance_m'
        )
        clearance = np.where(unknown, np.inf, clearance)
    if len(flight.odom_t) and np.isfinite(clearance).any():
        row = int(np.argmin(clearance))
        metrics['min_clearance_m'] = float(clearance[row])
        metrics['min_clearance_object'] = what[row]
    else:
        missing.need(
            ('min_clearance_m',),
            no_odom
            if not len(flight.odom_t)
            else f'no obstacles or walls: no {names.WORLD_OBSTACLES} and no scenario',
        )
    return notes


def _collision_metrics(
    flight: FlightData, t_end: float | None, metrics: dict[str, Any], missing: _Missing
) -> None:
    """Whether the vehicle collided up to the flight's end: from ``quad/status``, else the
    mission status's verdict, else the clearance."""
    verdict = flight.verdict
    if flight.statuses:
        # Collisions up to the flight's end (the verdict); one period of slack for a
        # verdict stamped by a monitor that saw the collision a sample late.
        slack = metrics['odometry_period_s'] or 0.0
        limit = math.inf if t_end is None else t_end + slack
        hits = [
            s
            for t, s in zip(flight.status_t, flight.statuses, strict=True)
            if sim_status.collided(s) and t <= limit
        ]
        metrics['collided'] = bool(hits)
        if hits:
            metrics['collision'] = {k: hits[0].get(k) for k in sim_status.HIT_KEYS}
    elif verdict is not None:
        metrics['collided'] = verdict.phase == mission_status.COLLIDED
        metrics['collided_from'] = f'{names.MISSION_STATUS} (no {names.SIM_STATUS} in the bag)'
    elif metrics['min_clearance_m'] is not None:
        metrics['collided'] = metrics['min_clearance_m'] < 0.0
        metrics['collided_from'] = f'clearance (no {names.SIM_STATUS} in the bag)'
    else:
        missing.need(('collided',), f'no messages on {names.SIM_STATUS} and no clearance')


def _finite(value: float) -> float | None:
    """``value``, or None when it is NaN or infinite (a measure that overflowed)."""
    return value if math.isfinite(value) else None
