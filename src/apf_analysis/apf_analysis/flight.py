"""The decoded flight (:class:`FlightData`: numpy arrays of one vehicle's topics), the
topics it is decoded from and their types, the rules a flight can end by, and which
vehicle of a bag the topics are (its namespace)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from apf_bag.bag_reader import Bag
from apf_common import topics as names
from apf_common.contracts.mission_status import MissionStatus
from apf_world.scenario import Obstacle

# Where a flight ends (``flight_end``), in the order they are looked for.
END_VERDICT = 'mission status verdict'
END_COLLISION = 'collision'
END_HOVER = 'hover at the goal'
END_RECORDING = 'end of the recording'

# Topics that only a vehicle has: the namespaces holding one of them are the bag's vehicles.
# Names such as ``plan`` do not tell vehicles apart: bags of earlier apf_mission versions
# hold the planner's own output remapped to ``planner/plan``, which would look like a
# vehicle ``/planner``.
VEHICLE_TOPICS = (
    names.ODOM,
    names.ODOM_TRUTH,
    names.REFERENCE,
    names.ROTOR_SPEEDS,
    names.ROTOR_SPEED_CMD,
    names.SIM_STATUS,
    names.TRAJECTORY,
    names.EVASION,
)
FLIGHT_TOPICS = (
    names.ODOM,
    names.PLAN,
    names.REFERENCE,
    names.SIM_STATUS,
    names.PLANNER_EVENTS,
    names.WORLD_OBSTACLES,
    names.ROTOR_SPEEDS,
    names.MISSION_STATUS,
)


# The type each topic read here must have (docs/interfaces.md): a channel of another type
# on one of these names is reported and not decoded.
TOPIC_TYPES = {
    names.ODOM: 'nav_msgs/msg/Odometry',
    names.ODOM_TRUTH: 'nav_msgs/msg/Odometry',
    names.PLAN: 'nav_msgs/msg/Path',
    names.GOAL_POSE: 'geometry_msgs/msg/PoseStamped',
    names.REFERENCE: 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    names.SIM_STATUS: 'std_msgs/msg/String',
    names.MISSION_STATUS: 'diagnostic_msgs/msg/DiagnosticStatus',
    names.PLANNER_EVENTS: 'std_msgs/msg/String',
    names.EVASION: 'std_msgs/msg/String',
    names.WORLD_OBSTACLES: 'visualization_msgs/msg/MarkerArray',
    names.PLANNER_MARKERS: 'visualization_msgs/msg/MarkerArray',
    names.ROTOR_SPEEDS: 'sensor_msgs/msg/JointState',
    names.CLOCK: 'rosgraph_msgs/msg/Clock',
    names.MAP: 'nav_msgs/msg/OccupancyGrid',
    names.PLANNER_MAP: 'nav_msgs/msg/OccupancyGrid',
}


class AnalysisError(ValueError):
    """The bag cannot be analysed at all (not a bag, nothing of a flight in it)."""


@dataclass
class FlightData:
    """The decoded flight: arrays in SI units, times in seconds (sim time)."""

    # The odometry measured on: the truth (quad/odom_truth) when the bag has it, beside a
    # sensor's quad/odom; else quad/odom, the state itself in a flight without a sensor.
    odometry_topic: str = names.ODOM
    odom_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    odom_p: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    odom_speed: np.ndarray = field(default_factory=lambda: np.zeros(0))  # |twist.linear|
    plans: list[tuple[float, np.ndarray]] = field(default_factory=list)  # (t, (M, 3))
    goal_poses: list[tuple[float, np.ndarray]] = field(default_factory=list)  # (t, [x, y])
    reference_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    reference_p: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    statuses: list[dict[str, Any]] = field(default_factory=list)
    status_t: list[float] = field(default_factory=list)  # sim time of each of statuses
    mission_statuses: list[tuple[float, MissionStatus]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)  # local minima
    fallbacks: list[dict[str, Any]] = field(default_factory=list)
    obstacles: list[tuple[float, tuple[Obstacle, ...]]] = field(default_factory=list)
    evasions: list[dict[str, Any]] = field(default_factory=list)  # quad/evasion, by stamp
    field_bounds: tuple[float, float, float, float] | None = None  # xmin, ymin, xmax, ymax
    occupancy: Any = None  # the world's occupancy map (apf_world.occupancy), when known
    built_map: Any = None  # the last map built in flight (planner/map), unknown cells free
    rotor_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rotor_w: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    topics: dict[str, int] = field(default_factory=dict)
    present: set[str] = field(default_factory=set)  # relative names of topics in the bag
    namespace: str | None = None  # the vehicle analysed ('/' the root); None: not known
    scenario_goal: np.ndarray | None = None  # [x, y], when a scenario was given
    warnings: list[str] = field(default_factory=list)
    # Why the odometry is not measured (two sources on it, a channel of the wrong type):
    # one line, None when it is.
    odometry_problem: str | None = None
    clock_problem: str | None = None  # /clock going back (a second publisher), or None

    @property
    def plan(self) -> np.ndarray | None:
        return self.plans[-1][1] if self.plans else None

    @property
    def goal_and_source(self) -> tuple[np.ndarray | None, str | None]:
        """The goal (x, y) and where it came from: ``goal_pose``, ``scenario``,
        ``mission status``, or (None, None)."""
        if self.goal_poses:
            return self.goal_poses[-1][1], 'goal_pose'
        if self.scenario_goal is not None:
            return self.scenario_goal, 'scenario'
        for _, status in reversed(self.mission_statuses):
            if status.goal is not None:
                return np.array(status.goal[:2], dtype=float), 'mission status'
        return None, None

    @property
    def goal(self) -> np.ndarray | None:
        return self.goal_and_source[0]

    @property
    def verdict(self) -> MissionStatus | None:
        """The first terminal ``mission/status`` that gives its verdict time."""
        for _, status in self.mission_statuses:
            if status.terminal and status.verdict_time_s is not None:
                return status
        return None

    @property
    def t0(self) -> float:
        return float(self.odom_t[0]) if len(self.odom_t) else 0.0


def namespace_of(topic: str, name: str) -> str | None:
    """The namespace (``''`` for the root) in which ``topic`` is the relative ``name``."""
    suffix = '/' + name
    if topic == suffix:
        return ''
    if topic.endswith(suffix):
        return topic[: -len(suffix)]
    return None


def normalize_namespace(namespace: str) -> str:
    """``/uav1`` for ``uav1``, ``/uav1/`` or ``/uav1``; ``/`` for the root (``''``, ``/``)."""
    return '/' + '/'.join(part for part in namespace.split('/') if part)


def vehicle_namespaces(topic_names: Iterable[str]) -> list[str]:
    """The vehicles of a bag: the namespaces (``/`` for the root) that hold one of the
    vehicle's own topics (:data:`VEHICLE_TOPICS`), sorted."""
    found = set()
    for topic in topic_names:
        for name in VEHICLE_TOPICS:
            namespace = namespace_of(topic, name)
            if namespace is not None:
                found.add(namespace or '/')
    return sorted(found)


def resolve_namespace(bag: Bag, namespace: str | None = None) -> str | None:
    """The vehicle to analyse: ``namespace`` normalized, or the bag's only vehicle, or None
    when the bag has no vehicle topic at all (then any one namespace is accepted per topic).

    Raises :class:`AnalysisError` when ``namespace`` is None and the bag holds several
    vehicles, or when the namespace given has none of the flight topics.
    """
    vehicles = vehicle_namespaces(bag.channels)
    if namespace is not None:
        chosen = normalize_namespace(namespace)
        if not any(topic_in(bag, name, chosen) for name in FLIGHT_TOPICS):
            found = ', '.join(vehicles) if vehicles else 'none'
            raise AnalysisError(
                f'{bag.path}: no flight topic under the namespace {chosen} '
                f'(the vehicles in the bag: {found})'
            )
        return chosen
    if len(vehicles) > 1:
        raise AnalysisError(
            f'{bag.path}: the bag holds {len(vehicles)} vehicles ({", ".join(vehicles)}): '
            'choose one with --namespace'
        )
    return vehicles[0] if vehicles else None


def topic_in(bag: Bag, name: str, namespace: str | None) -> str | None:
    """The recorded topic of the relative ``name`` for the vehicle in ``namespace``."""
    if namespace is None:
        return bag.find_topic(name)
    topic = ('' if namespace == '/' else namespace) + '/' + name
    return topic if topic in bag.channels else None
