"""Flight metrics from a recorded bag (the ``apf_analyze --json`` contract of docs/mission.md).

Two layers: :func:`load_flight` decodes the topics of docs/interfaces.md from a bag into
a :class:`FlightData` of numpy arrays (it needs the message classes and
``rclpy.serialization``, but no ROS graph); :func:`compute_metrics` works on that alone.

Definitions (all lengths in metres, times in seconds of the odometry header stamps):

- ``flight_time_s``: last minus first ``quad/odom`` stamp.
- ``flown_path_length_m``: length of the polyline of odometry positions (3-D).
- ``planned_path_length_m``: length of the last ``plan`` (3-D polyline of its poses).
- ``first_planned_path_length_m``: length of the first ``plan`` (from the start); ``plans``:
  how many plans came.
- goal: the last ``goal_pose`` if one was sent, else the scenario's goal when a scenario
  is given, else the last pose of the last plan.
- ``final_goal_error_m``: horizontal (x, y) distance from the last odometry position to the
  goal; ``reached_goal``: that error is at most ``goal_tolerance_m`` and no collision.
- ``tracking_rmse_m`` / ``max_tracking_error_m``: 3-D distance between each
  ``quad/reference`` position and the odometry position at the reference's stamp
  (linear interpolation between odometry samples); references outside the odometry's
  time span are left out.
- ``min_clearance_m``: smallest horizontal signed distance from the vehicle's centre to an
  obstacle (``world/obstacles`` as it was at that time, moving obstacles included) or a
  wall of the field (when the field is known); negative means inside.
- ``collided``: a ``quad/status`` message with ``collided`` true (without that topic:
  whether the clearance went negative, when obstacles are known).
- ``local_minima_events``: the number of local-minimum ``planner/events`` messages
  (``local_minima``: those events); ``fallbacks``: the events of plans that the navigation
  function took over (docs/planner.md).
- ``topics``: message count per recorded topic.

A metric whose topics are absent is ``None`` and listed in ``missing`` with the reason.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from apf_bag.bag_reader import Bag, read_bag
from apf_common import topics as names
from apf_common.planner_events import FALLBACK, event_kind
from apf_world.geometry import polyline_length
from apf_world.markers import markers_to_obstacles
from apf_world.scenario import Obstacle, Scenario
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


class AnalysisError(ValueError):
    """The bag cannot be analysed at all (not a bag, nothing of a flight in it)."""


@dataclass
class FlightData:
    """The decoded flight: arrays in SI units, times in seconds (sim time)."""

    odom_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    odom_p: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    plans: list[tuple[float, np.ndarray]] = field(default_factory=list)  # (t, (M, 3))
    goal_poses: list[tuple[float, np.ndarray]] = field(default_factory=list)  # (t, [x, y])
    reference_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    reference_p: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    statuses: list[dict[str, Any]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)  # local minima
    fallbacks: list[dict[str, Any]] = field(default_factory=list)
    obstacles: list[tuple[float, tuple[Obstacle, ...]]] = field(default_factory=list)
    field_bounds: tuple[float, float, float, float] | None = None  # xmin, ymin, xmax, ymax
    rotor_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rotor_w: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    topics: dict[str, int] = field(default_factory=dict)
    present: set[str] = field(default_factory=set)  # relative names of topics in the bag
    scenario_goal: np.ndarray | None = None  # [x, y], when a scenario was given
    warnings: list[str] = field(default_factory=list)

    @property
    def plan(self) -> np.ndarray | None:
        return self.plans[-1][1] if self.plans else None

    @property
    def goal(self) -> np.ndarray | None:
        if self.goal_poses:
            return self.goal_poses[-1][1]
        if self.scenario_goal is not None:
            return self.scenario_goal
        if self.plans and len(self.plans[-1][1]):
            return self.plans[-1][1][-1, :2]
        return None

    @property
    def t0(self) -> float:
        return float(self.odom_t[0]) if len(self.odom_t) else 0.0


# -- decoding ------------------------------------------------------------------------------


def _stamp(header: Any) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def _decoder():
    from rclpy.serialization import deserialize_message

    from apf_bag.msg_definitions import message_class

    classes: dict[str, type] = {}

    def decode(message) -> Any | None:
        type_name = message.channel.type_name
        try:
            if type_name not in classes:
                classes[type_name] = message_class(type_name)
            return deserialize_message(message.data, classes[type_name])
        except Exception:  # a damaged or foreign message: skip it, counted by the caller
            return None

    return decode


def load_flight(bag: Bag | str | Path, scenario: Scenario | None = None) -> FlightData:
    """Decode a bag's flight topics (relative names of docs/interfaces.md, any namespace)."""
    if not isinstance(bag, Bag):
        bag = read_bag(bag)
    decode = _decoder()
    flight = FlightData(topics=bag.counts())
    if scenario is not None:
        flight.scenario_goal = np.asarray(scenario.goal, dtype=float)
    undecodable = 0

    def messages(name: str) -> list[tuple[float, Any]]:
        nonlocal undecodable
        topic = bag.find_topic(name)
        if topic is None:
            return []
        flight.present.add(name)
        out = []
        for message in bag.on(topic):
            decoded = decode(message)
            if decoded is None:
                undecodable += 1
                continue
            out.append((message.log_time * 1e-9, decoded))
        return out

    odom = messages(names.ODOM)
    if odom:
        flight.odom_t = np.array([_stamp(m.header) for _, m in odom])
        flight.odom_p = np.array(
            [
                [m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                for _, m in odom
            ]
        )
        order = np.argsort(flight.odom_t, kind='stable')
        flight.odom_t, flight.odom_p = flight.odom_t[order], flight.odom_p[order]
    for t, path in messages(names.PLAN):
        poses = np.array(
            [[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses]
        ).reshape(-1, 3)
        flight.plans.append((_stamp(path.header) or t, poses))
    for t, pose in messages(names.GOAL_POSE):
        flight.goal_poses.append(
            (_stamp(pose.header) or t, np.array([pose.pose.position.x, pose.pose.position.y]))
        )
    reference = [
        (_stamp(m.header), m.points[0].transforms[0].translation)
        for _, m in messages(names.REFERENCE)
        if m.points and m.points[0].transforms
    ]
    if reference:
        flight.reference_t = np.array([t for t, _ in reference])
        flight.reference_p = np.array([[v.x, v.y, v.z] for _, v in reference])
    for _, status in messages(names.SIM_STATUS):
        parsed = _json(status.data)
        if parsed is not None:
            flight.statuses.append(parsed)
        else:
            flight.warnings.append(f'{names.SIM_STATUS}: a message is not JSON')
    for t, event in messages(names.PLANNER_EVENTS):
        parsed = _json(event.data)
        if parsed is None:
            flight.warnings.append(f'{names.PLANNER_EVENTS}: a message is not JSON')
            parsed = {}
        parsed.setdefault('stamp', t)
        if event_kind(parsed) == FALLBACK:
            flight.fallbacks.append(parsed)
        else:
            flight.events.append(parsed)
    wall_points: list[np.ndarray] = []
    for t, markers in messages(names.WORLD_OBSTACLES):
        obstacles, walls = markers_to_obstacles(markers)
        wall_points += walls
        stamp = max((_stamp(m.header) for m in markers.markers), default=0.0) or t
        flight.obstacles.append((stamp, tuple(obstacles)))
    for _, markers in messages(names.PLANNER_MARKERS):
        wall_points += markers_to_obstacles(markers)[1]
        if not flight.obstacles:  # the planner's view of the world, when the sim's is absent
            obstacles = markers_to_obstacles(markers)[0]
            if obstacles:
                flight.obstacles.append((-math.inf, tuple(obstacles)))
    flight.obstacles.sort(key=lambda item: item[0])
    rotors = messages(names.ROTOR_SPEEDS)
    rotors = [(t, m) for t, m in rotors if len(m.velocity) >= 4]
    if rotors:
        flight.rotor_t = np.array([_stamp(m.header) or t for t, m in rotors])
        flight.rotor_w = np.array([list(m.velocity[:4]) for _, m in rotors])
    if scenario is not None:
        flight.field_bounds = (
            0.0,
            0.0,
            float(scenario.field_size[0]),
            float(scenario.field_size[1]),
        )
        if not flight.obstacles:
            flight.obstacles.append((-math.inf, tuple(scenario.obstacles)))
    elif wall_points:
        allp = np.vstack(wall_points)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        flight.field_bounds = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
    if undecodable:
        flight.warnings.append(f'{undecodable} messages could not be decoded')
    return flight


def _json(text: str) -> dict[str, Any] | None:
    try:
        value = json.loads(text)
    except (json.JSONDecodeError, TypeError):
        return None
    return value if isinstance(value, dict) else None


# -- metrics -------------------------------------------------------------------------------


def tracking_errors(flight: FlightData) -> tuple[np.ndarray, np.ndarray]:
    """(times, 3-D errors) of each reference inside the odometry's time span."""
    if len(flight.odom_t) < 2 or not len(flight.reference_t):
        return np.zeros(0), np.zeros(0)
    inside = (flight.reference_t >= flight.odom_t[0]) & (flight.reference_t <= flight.odom_t[-1])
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
    return best, what


def compute_metrics(
    flight: FlightData, goal_tolerance: float = DEFAULT_GOAL_TOLERANCE
) -> dict[str, Any]:
    """The metrics of the contract, ``None`` for each one the bag cannot give."""
    metrics: dict[str, Any] = dict.fromkeys(METRIC_KEYS)
    missing: dict[str, str] = {}
    have_odom = len(flight.odom_t) > 0

    def need(keys: Sequence[str], reason: str) -> None:
        for key in keys:
            missing.setdefault(key, reason)

    no_odom = f'no messages on {names.ODOM}'
    if have_odom:
        metrics['flight_time_s'] = float(flight.odom_t[-1] - flight.odom_t[0])
        metrics['flown_path_length_m'] = polyline_length(flight.odom_p)
    else:
        need(('flight_time_s', 'flown_path_length_m'), no_odom)
    if flight.plan is not None:
        metrics['planned_path_length_m'] = polyline_length(flight.plan)
        # The first plan runs from the start: the figure to set beside a paper's.
        metrics['first_planned_path_length_m'] = polyline_length(flight.plans[0][1])
        metrics['plans'] = len(flight.plans)
    else:
        need(
            ('planned_path_length_m', 'first_planned_path_length_m'),
            f'no messages on {names.PLAN}',
        )
    goal = flight.goal
    if goal is not None and have_odom:
        metrics['final_goal_error_m'] = float(np.linalg.norm(flight.odom_p[-1, :2] - goal))
    else:
        need(
            ('final_goal_error_m', 'reached_goal'),
            no_odom if not have_odom else f'no goal: no {names.PLAN} and no {names.GOAL_POSE}',
        )
    _, errors = tracking_errors(flight)
    if len(errors):
        metrics['tracking_rmse_m'] = float(np.sqrt(np.mean(errors**2)))
        metrics['max_tracking_error_m'] = float(np.max(errors))
    else:
        need(
            ('tracking_rmse_m', 'max_tracking_error_m'),
            no_odom
            if not have_odom
            else f'no {names.REFERENCE} messages within the odometry time span',
        )
    clearance, what = clearances(flight)
    if have_odom and np.isfinite(clearance).any():
        row = int(np.argmin(clearance))
        metrics['min_clearance_m'] = float(clearance[row])
        metrics['min_clearance_object'] = what[row]
    else:
        need(
            ('min_clearance_m',),
            no_odom
            if not have_odom
            else f'no obstacles or walls: no {names.WORLD_OBSTACLES} and no scenario',
        )
    if flight.statuses:
        metrics['collided'] = any(bool(s.get('collided')) for s in flight.statuses)
        hits = [s for s in flight.statuses if s.get('collided')]
        if hits:
            metrics['collision'] = {k: hits[0].get(k) for k in ('object', 'kind', 'time')}
    elif metrics['min_clearance_m'] is not None:
        metrics['collided'] = metrics['min_clearance_m'] < 0.0
        metrics['collided_from'] = 'clearance (no quad/status in the bag)'
    else:
        need(('collided',), f'no messages on {names.SIM_STATUS} and no clearance')
    if metrics['final_goal_error_m'] is not None and metrics['collided'] is not None:
        metrics['reached_goal'] = bool(
            metrics['final_goal_error_m'] <= goal_tolerance and not metrics['collided']
        )
    else:
        need(('reached_goal',), 'needs the goal error and the collision flag')
    if names.PLANNER_EVENTS in flight.present:
        metrics['local_minima_events'] = len(flight.events)
        metrics['local_minima'] = flight.events
        metrics['fallbacks'] = flight.fallbacks
    else:
        need(('local_minima_events',), f'{names.PLANNER_EVENTS} is not in the bag')
    metrics['goal'] = None if goal is None else [float(v) for v in goal]
    metrics['goal_tolerance_m'] = goal_tolerance
    metrics['topics'] = dict(flight.topics)
    metrics['missing'] = {k: v for k, v in missing.items() if metrics.get(k) is None}
    if flight.warnings:
        metrics['warnings'] = list(flight.warnings)
    return metrics


def analyze_bag(
    path: str | Path,
    scenario: Scenario | None = None,
    goal_tolerance: float = DEFAULT_GOAL_TOLERANCE,
) -> tuple[dict[str, Any], FlightData, Bag]:
    """Read, decode and measure a bag. Raises BagError / AnalysisError on unusable input."""
    bag = read_bag(path)
    flight_topics = (
        names.ODOM,
        names.PLAN,
        names.REFERENCE,
        names.SIM_STATUS,
        names.PLANNER_EVENTS,
        names.WORLD_OBSTACLES,
        names.ROTOR_SPEEDS,
    )
    if not any(bag.find_topic(name) for name in flight_topics):
        found = ', '.join(sorted(bag.channels)) or 'no topics at all'
        raise AnalysisError(
            f'{path}: none of the flight topics ({", ".join(flight_topics)}) is in the bag '
            f'(it has {found})'
        )
    flight = load_flight(bag, scenario)
    metrics = compute_metrics(flight, goal_tolerance)
    metrics['bag'] = {'path': str(path), 'complete': bag.complete, 'problem': bag.problem}
    return metrics, flight, bag


_UNITS = {
    'flight_time_s': 's',
    'flown_path_length_m': 'm',
    'planned_path_length_m': 'm',
    'final_goal_error_m': 'm',
    'tracking_rmse_m': 'm',
    'max_tracking_error_m': 'm',
    'min_clearance_m': 'm',
}


def format_summary(metrics: dict[str, Any]) -> str:
    """The human-readable report of ``apf_analyze``."""
    lines = []
    bag = metrics.get('bag', {})
    if bag:
        state = 'complete' if bag.get('complete') else f'INCOMPLETE ({bag.get("problem")})'
        lines.append(f'bag: {bag.get("path")} [{state}]')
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
    lines.append('topics:')
    for topic, count in sorted(metrics.get('topics', {}).items()):
        lines.append(f'  {topic:30s} {count}')
    for warning in metrics.get('warnings', []):
        lines.append(f'warning: {warning}')
    return '\n'.join(lines)
