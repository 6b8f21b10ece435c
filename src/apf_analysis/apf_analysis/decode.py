"""A bag decoded into a :class:`~apf_analysis.flight.FlightData` (:func:`load_flight`):
each message deserialized when it is reached (it needs the message classes and
``rclpy.serialization``, but no ROS graph), a channel of the wrong type or a message that
does not decode counted and left out, odometry from two sources or ``/clock`` going
back reported rather than measured."""

from __future__ import annotations

import math
from array import array
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from apf_analysis.flight import (
    TOPIC_TYPES,
    FlightData,
    namespace_of,
    normalize_namespace,
    resolve_namespace,
    topic_in,
)
from apf_bag.bag_reader import Bag, read_bag
from apf_common import topics as names
from apf_common.contracts import evasion, planner_events, sim_status
from apf_common.contracts.mission_status import parse_status
from apf_common.contracts.planner_events import FALLBACK, event_kind
from apf_world.goals import goal_refusal
from apf_world.map_messages import map_from_message
from apf_world.markers import markers_to_obstacles
from apf_world.occupancy import MapError
from apf_world.scenario import Scenario

# Faster than this between two odometry samples, the samples are not one vehicle's (the
# vehicles here fly a few m/s): a second source interleaved with its own positions.
MAX_ODOMETRY_SPEED = 100.0  # m/s


def _stamp(header: Any) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def _same_type(recorded: str, expected: str) -> bool:
    """Whether a recorded type name is ``expected`` (``pkg/msg/Type`` or ``pkg/Type``)."""
    return recorded.replace('/msg/', '/') == expected.replace('/msg/', '/')


def wrong_type_warning(topic: str, recorded: str, expected: str, count: int) -> str:
    """The one line on a channel of the wrong type."""
    return (
        f'{topic}: {count} message(s) recorded as {recorded or "an unknown type"}, not '
        f'{expected}: not decoded, not measured'
    )


@np.errstate(over='ignore', invalid='ignore', divide='ignore')  # near the float limit
def odometry_sources(topic: str, channels: set[int], t: np.ndarray, p: np.ndarray) -> str | None:
    """Why the odometry samples (in the order recorded) are not one vehicle's stream: several
    channels on the topic, stamps going back, one stamp with two positions, or positions
    that jump faster than :data:`MAX_ODOMETRY_SPEED` (a second publisher, a spoofer,
    interleaved); None when they are."""
    if len(channels) > 1:
        return (
            f'{topic} is recorded from {len(channels)} channels: two odometry sources, not '
            'measured as one path'
        )
    steps = np.diff(t)
    jumps = np.linalg.norm(np.diff(p, axis=0), axis=1) if len(p) > 1 else np.zeros(0)
    back = int(np.count_nonzero(steps < 0.0))
    twice = int(np.count_nonzero((steps == 0.0) & (jumps != 0.0)))
    fast = int(np.count_nonzero((steps > 0.0) & ~(jumps <= MAX_ODOMETRY_SPEED * steps)))
    if not back and not twice and not fast:
        return None
    parts = []
    if back:
        parts.append(f'its stamps go back {back} time(s) (by up to {-steps.min():.3f} s)')
    if twice:
        parts.append(f'{twice} stamp(s) come twice with different positions')
    if fast:
        parts.append(f'it jumps faster than {MAX_ODOMETRY_SPEED:g} m/s {fast} time(s)')
    return (
        f'{topic} holds two interleaved odometry sources ({"; ".join(parts)}): a second '
        'publisher; not measured as one path'
    )


def clock_problem(bag: Bag) -> str | None:
    """Why the recorded ``/clock`` is not one clock (it goes back: a second publisher), or
    None."""
    from apf_bag.recorder import clock_time_ns

    expected = TOPIC_TYPES[names.CLOCK]
    last = None
    back, largest, at = 0, 0, 0
    for message in bag.on(names.CLOCK):
        if not _same_type(message.channel.type_name, expected):
            continue
        now = clock_time_ns(message.data)
        if now is None:
            continue
        if last is not None and now < last:
            back, largest, at = back + 1, max(largest, last - now), last
        last = now if last is None else max(last, now)
    if not back:
        return None
    return (
        f'{names.CLOCK} goes back {back} time(s), by up to {largest * 1e-9:.3f} s (after '
        f't = {at * 1e-9:.2f} s): a second clock publisher; the log times are not one clock'
    )


# A channel whose first messages all fail to decode holds no messages of its type (a
# foreign or hostile writer's): the rest of it is counted undecodable without trying
# (a failed deserialization costs rclpy 0.1 ms; a bomb holds millions).
DECODE_TRIES = 100


def decoder():
    from rclpy.serialization import deserialize_message

    from apf_bag.msg_definitions import message_class

    classes: dict[str, type] = {}
    decoded_some: set[int] = set()  # channel ids
    failed: dict[int, int] = {}  # channel id -> failures before the first success

    def decode(message) -> Any | None:
        type_name, cid = message.channel.type_name, message.channel.id
        if cid not in decoded_some and failed.get(cid, 0) >= DECODE_TRIES:
            return None
        try:
            if len(message.data) < 4:  # not even CDR's encapsulation header
                raise ValueError('too short')
            if type_name not in classes:
                classes[type_name] = message_class(type_name)
            msg = deserialize_message(message.data, classes[type_name])
        except Exception:  # a damaged or foreign message: skip it, counted by the caller
            failed[cid] = failed.get(cid, 0) + 1
            return None
        decoded_some.add(cid)
        return msg

    return decode


class _Reader:
    """One vehicle's topics of a bag, each message decoded when it is reached (never all of
    a topic at once), counting what cannot be decoded and the channels of a wrong type."""

    def __init__(self, bag: Bag, vehicle: str | None, flight: FlightData) -> None:
        self.bag, self.vehicle, self.flight = bag, vehicle, flight
        self.decode = decoder()
        self.undecodable = 0
        self.wrong: dict[tuple[str, str, str], int] = {}  # (topic, recorded, expected) -> n

    def decoded(self, topic: str, name: str | None = None) -> Iterator[tuple[float, Any]]:
        """(log time s, message) of the messages on ``topic`` of the type ``name`` must
        have, decoded one at a time (never all of a topic at once)."""
        expected = TOPIC_TYPES.get(name or '')
        for message in self.bag.on(topic):
            recorded = message.channel.type_name
            if expected is not None and not _same_type(recorded, expected):
                key = (topic, recorded, expected)
                self.wrong[key] = self.wrong.get(key, 0) + 1
                continue
            msg = self.decode(message)
            if msg is None:
                self.undecodable += 1
                continue
            yield message.log_time * 1e-9, msg

    def messages(self, name: str) -> Iterator[tuple[float, Any]]:
        """The vehicle's messages on the relative topic ``name`` (none when the bag does not
        have it), the topic marked present."""
        topic = topic_in(self.bag, name, self.vehicle)
        if topic is None:
            return iter(())
        self.flight.present.add(name)
        return self.decoded(topic, name)

    def warnings(self) -> list[str]:
        """What could not be decoded, and the channels of a wrong type."""
        notes = [f'{self.undecodable} messages could not be decoded'] if self.undecodable else []
        return notes + [wrong_type_warning(*key, n) for key, n in sorted(self.wrong.items())]


def load_flight(
    bag: Bag | str | Path,
    scenario: Scenario | None = None,
    namespace: str | None = None,
    goal: Sequence[float] | None = None,
    world_namespace: str | None = None,
) -> FlightData:
    """Decode one vehicle's flight topics (relative names of docs/interfaces.md) from a bag.

    ``world_namespace``: whose ``world/obstacles`` to read (None: the vehicle's); a fleet's
    analysis reads the world's own (``/``), since the others' tracks are their odometry.

    ``namespace`` selects the vehicle (``/uav1``: ``/uav1/quad/odom`` ...); without it the
    bag's only vehicle (:func:`resolve_namespace`, which raises when there are several).
    ``goal``: the vehicle's goal (x, y) in the scenario, when it is not the scenario's own
    (a vehicle of a fleet).
    """
    if not isinstance(bag, Bag):
        bag = read_bag(bag)
    vehicle = resolve_namespace(bag, namespace)
    flight = FlightData(topics=bag.counts(), namespace=vehicle)
    if goal is not None:
        flight.scenario_goal = np.asarray(goal[:2], dtype=float)
    elif scenario is not None:
        flight.scenario_goal = np.asarray(scenario.goal, dtype=float)
    reader = _Reader(bag, vehicle, flight)
    _load_state(bag, flight, vehicle, reader)
    _load_plans_and_goals(flight, reader, scenario)
    _load_references(flight, reader)
    _load_sim_statuses(flight, reader)
    _load_mission_statuses(bag, flight, vehicle, reader.messages, reader.decoded)
    _load_planner_events(flight, reader)
    _load_evasions(flight, reader)
    wall_points = _load_world(flight, reader, world_namespace or vehicle)
    _load_rotor_speeds(flight, reader)
    _load_field(flight, scenario, wall_points)
    if flight.occupancy is None:
        _load_map(flight, reader)
    _load_built_map(flight, reader)
    flight.warnings += reader.warnings()
    flight.clock_problem = clock_problem(bag)
    if flight.clock_problem is not None:
        flight.warnings.append(flight.clock_problem)
    return flight


def _load_plans_and_goals(flight: FlightData, reader: _Reader, scenario: Scenario | None) -> None:
    """The plans (each a (M, 3) array of its poses), and the goals the planner took (not one
    its rule refuses: :func:`apf_world.goals.goal_refusal`)."""
    for t, path in reader.messages(names.PLAN):
        poses = np.array(
            [[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses]
        ).reshape(-1, 3)
        flight.plans.append((_stamp(path.header) or t, poses))
    for t, pose in reader.messages(names.GOAL_POSE):
        x, y = pose.pose.position.x, pose.pose.position.y
        if goal_refusal(pose.header.frame_id, x, y, scenario) is not None:
            continue  # the planner and the monitors refused it too (docs/interfaces.md)
        flight.goal_poses.append((_stamp(pose.header) or t, np.array([x, y])))


def _load_references(flight: FlightData, reader: _Reader) -> None:
    """The controller's reference positions (the first point of each), the ones with NaN or
    infinite values left out (a warning)."""
    reference_t, reference_p = array('d'), array('d')
    for _, m in reader.messages(names.REFERENCE):
        if m.points and m.points[0].transforms:
            v = m.points[0].transforms[0].translation
            reference_t.append(_stamp(m.header))
            reference_p.extend((v.x, v.y, v.z))
    if reference_t:
        t, xyz = np.array(reference_t), np.array(reference_p).reshape(-1, 3)
        finite = np.isfinite(xyz).all(axis=1)
        if not finite.all():
            flight.warnings.append(
                f'{names.REFERENCE}: {int(np.count_nonzero(~finite))} references hold NaN or '
                'infinite positions: left out'
            )
        flight.reference_t, flight.reference_p = t[finite], xyz[finite]


def _load_sim_statuses(flight: FlightData, reader: _Reader) -> None:
    """The simulator's ``quad/status`` (JSON), each with its sim time."""
    for t, status in reader.messages(names.SIM_STATUS):
        parsed = sim_status.decode(status.data)
        if parsed is not None:
            flight.statuses.append(parsed)
            when = parsed.get('time')
            flight.status_t.append(float(when) if isinstance(when, int | float) else t)
        else:
            flight.warnings.append(f'{names.SIM_STATUS}: a message is not JSON')


def _load_planner_events(flight: FlightData, reader: _Reader) -> None:
    """The planner's events: local minima, and the plans the navigation function made."""
    for t, event in reader.messages(names.PLANNER_EVENTS):
        parsed = planner_events.decode(event.data)
        if parsed is None:
            flight.warnings.append(f'{names.PLANNER_EVENTS}: a message is not JSON')
            parsed = {}
        parsed.setdefault('stamp', t)
        if event_kind(parsed) == FALLBACK:
            flight.fallbacks.append(parsed)
        else:
            flight.events.append(parsed)


def _load_evasions(flight: FlightData, reader: _Reader) -> None:
    """The controller's evasive actions (``quad/evasion``), in stamp order."""
    for t, record in reader.messages(names.EVASION):
        parsed = evasion.decode(record.data)
        if parsed is None or not isinstance(parsed.get('stamp', t), int | float):
            flight.warnings.append(f'{names.EVASION}: a message is not a JSON evasive action')
            continue
        parsed.setdefault('stamp', t)
        flight.evasions.append(parsed)
    flight.evasions.sort(key=lambda e: float(e['stamp']))


def _load_world(flight: FlightData, reader: _Reader, namespace: str | None) -> list[np.ndarray]:
    """The obstacles over time from ``world/obstacles`` in ``namespace`` (else the planner's
    markers), sorted by time; returns the walls' points the markers drew."""
    bag = reader.bag
    wall_points: list[np.ndarray] = []
    world_topic = topic_in(bag, names.WORLD_OBSTACLES, namespace)
    if world_topic is not None:
        flight.present.add(names.WORLD_OBSTACLES)
    worlds = []  # (the markers' stamp, the log time, obstacles)
    for t, markers in reader.decoded(world_topic, names.WORLD_OBSTACLES) if world_topic else []:
        obstacles, walls = markers_to_obstacles(markers)
        wall_points += walls
        stamp = max((_stamp(m.header) for m in markers.markers), default=0.0)
        worlds.append((stamp, t, tuple(obstacles)))
    # The markers' stamps are the times of the positions (the world at t = 0 included,
    # whenever the recorder got it); only a world never stamped is placed by log time.
    stamped = any(stamp > 0.0 for stamp, _, _ in worlds)
    flight.obstacles += [(stamp if stamped else t, o) for stamp, t, o in worlds]
    for _, markers in reader.messages(names.PLANNER_MARKERS):
        wall_points += markers_to_obstacles(markers)[1]
        if not flight.obstacles:  # the planner's view of the world, when the sim's is absent
            obstacles = markers_to_obstacles(markers)[0]
            if obstacles:
                flight.obstacles.append((-math.inf, tuple(obstacles)))
    flight.obstacles.sort(key=lambda item: item[0])
    return wall_points


def _load_rotor_speeds(flight: FlightData, reader: _Reader) -> None:
    """The rotor speeds (the first four velocities of each ``JointState``)."""
    rotor_t, rotor_w = array('d'), array('d')
    for t, m in reader.messages(names.ROTOR_SPEEDS):
        if len(m.velocity) >= 4:
            rotor_t.append(_stamp(m.header) or t)
            rotor_w.extend(m.velocity[:4])
    if rotor_t:
        flight.rotor_t, flight.rotor_w = np.array(rotor_t), np.array(rotor_w).reshape(-1, 4)


def _load_field(
    flight: FlightData, scenario: Scenario | None, wall_points: list[np.ndarray]
) -> None:
    """The field, its map and (when the bag has none) the obstacles from the scenario; else
    the field's bounds from the walls the markers drew."""
    if scenario is not None:
        flight.field_bounds = scenario.field_bounds
        flight.occupancy = scenario.occupancy
        if not flight.obstacles:
            flight.obstacles.append((-math.inf, tuple(scenario.obstacles)))
    elif wall_points:
        allp = np.vstack(wall_points)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        flight.field_bounds = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


def _load_map(flight: FlightData, reader: _Reader) -> None:
    """The world's map from the bag's ``/map`` (its last message) when no scenario gives
    one: its unknown cells count as blocked, the project's default (a scenario saying
    ``unknown: free`` is read with the scenario). The field is then the map's extent."""
    if names.MAP not in reader.bag.channels:
        return
    last = None
    for _, msg in reader.decoded(names.MAP, names.MAP):
        last = msg
    if last is None:
        return
    try:
        flight.occupancy = map_from_message(last)
    except MapError as err:
        flight.warnings.append(f'{names.MAP}: {err}')
        return
    if flight.field_bounds is None:
        x0, y0 = flight.occupancy.origin
        r = flight.occupancy.resolution
        w, h = flight.occupancy.width * r, flight.occupancy.height * r
        flight.field_bounds = (float(x0), float(y0), float(x0 + w), float(y0 + h))


def _load_built_map(flight: FlightData, reader: _Reader) -> None:
    """The last map the vehicle built in flight (``planner/map``, flying on its scans),
    its unknown cells kept as unknown and free (they are drawn apart)."""
    last = None
    for _, msg in reader.messages(names.PLANNER_MAP):
        last = msg
    if last is None:
        return
    try:
        flight.built_map = map_from_message(last, unknown_is_free=True)
    except MapError as err:
        flight.warnings.append(f'{names.PLANNER_MAP}: {err}')


def _load_state(bag: Bag, flight: FlightData, vehicle: str | None, reader: _Reader) -> None:
    """The odometry measured on: the truth when the bag has it (a flight on a sensor's
    odometry), else, or when the truth holds nothing usable (said), ``quad/odom``."""
    truth = topic_in(bag, names.ODOM_TRUTH, vehicle)
    if truth is not None:
        _load_odometry(bag, flight, truth, reader.decoded, names.ODOM_TRUTH)
        if len(flight.odom_t):
            flight.odometry_topic = names.ODOM_TRUTH
            return
        problem = flight.odometry_problem or f'{truth} holds no usable odometry'
        flight.warnings.append(f'{problem}: measured on {names.ODOM} instead')
        flight.odometry_problem = None
    _load_odometry(bag, flight, topic_in(bag, names.ODOM, vehicle), reader.decoded)


def _load_odometry(
    bag: Bag, flight: FlightData, topic: str | None, decoded, name: str = names.ODOM
) -> None:
    """The vehicle's odometry (``name``: ``quad/odom`` or ``quad/odom_truth``) as arrays,
    sorted by stamp: the samples with NaN or infinite values left out (a warning), none at
    all when the topic holds two sources (``flight.odometry_problem``: a second publisher,
    interleaved or on its own channel)."""
    if topic is None:
        return
    flight.present.add(names.ODOM)
    t, xyz, speed = array('d'), array('d'), array('d')
    expected = TOPIC_TYPES[name]
    channels, wrong_types = set(), set()
    for message in bag.on(topic):
        if _same_type(message.channel.type_name, expected):
            channels.add(message.channel.id)
        else:
            wrong_types.add(message.channel.type_name or 'an unknown type')
    for _, m in decoded(topic, name):
        position, v = m.pose.pose.position, m.twist.twist.linear
        t.append(_stamp(m.header))
        xyz.extend((position.x, position.y, position.z))
        # Body-frame velocity (docs/interfaces.md): its norm is the speed all the same.
        speed.append(math.hypot(v.x, v.y, v.z))
    if not t:
        if wrong_types:  # the messages' own warning says how many
            flight.odometry_problem = (
                f'{topic} is recorded as {", ".join(sorted(wrong_types))}, not {expected}'
            )
        return
    stamps, positions, speeds = np.array(t), np.array(xyz).reshape(-1, 3), np.array(speed)
    finite = np.isfinite(positions).all(axis=1) & np.isfinite(speeds)
    if not finite.all():
        flight.warnings.append(
            f'{topic}: {int(np.count_nonzero(~finite))} of {len(finite)} odometry samples hold '
            'NaN or infinite values: left out'
        )
        stamps, positions, speeds = stamps[finite], positions[finite], speeds[finite]
    problem = odometry_sources(topic, channels, stamps, positions)
    if problem is not None:
        flight.odometry_problem = problem
        flight.warnings.append(problem)
        return
    order = np.argsort(stamps, kind='stable')
    flight.odom_t, flight.odom_p = stamps[order], positions[order]
    flight.odom_speed = speeds[order]


def _load_mission_statuses(bag: Bag, flight: FlightData, vehicle, messages, decoded) -> None:
    """The vehicle's ``mission/status`` messages, in the order recorded: those on its own
    topic, else those on any other ``mission/status`` topic naming it in ``hardware_id``."""
    own = [(t, parse_status(msg)) for t, msg in messages(names.MISSION_STATUS)]
    if own:
        candidates = own
    elif vehicle is not None:
        candidates = [
            (t, parse_status(msg))
            for topic in sorted(bag.channels)
            if namespace_of(topic, names.MISSION_STATUS) is not None
            for t, msg in decoded(topic, names.MISSION_STATUS)
        ]
    else:
        candidates = []
    for t, status in candidates:
        if status is None:
            continue
        if not own and normalize_namespace(status.vehicle) != vehicle:
            continue
        flight.mission_statuses.append((t, status))
    if not own and flight.mission_statuses:
        flight.present.add(names.MISSION_STATUS)
