"""The mission's in-process watcher: odometry, status, events and plans into the judge.

A small rclpy node in ``apf_mission``'s own process. It listens and publishes a new goal
on request; the verdict comes from the mission monitor node's ``mission/status`` (the
graph's judge, shared with the launch file), and the process-level watchdogs (a node
that died, a flight that never starts or stalls) are
:class:`apf_mission.mission_core.MissionJudge`'s.
Odometry is taken with a history of one: the monitor looks at the newest state when it
gets to it and never slows the lockstep loop, whose messages it does not need all of
(the bag has them).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from apf_common import qos, topics
from apf_common.contracts import evasion, json_message
from apf_common.contracts.mission_status import MissionStatus, parse_status
from apf_common.contracts.odometry_cdr import OdometryDecodeError, OdometrySample, read_odometry
from apf_common.contracts.planner_events import FALLBACK, event_kind
from apf_common.node_main import WARN_THROTTLE_S
from apf_common.time_sources import BackwardsStamps, extra_publishers
from apf_mission.mission_core import (
    MissionJudge,
    Progress,
    RateMeter,
    format_event,
)
from apf_world.geometry import polyline_length
from apf_world.goals import goal_refusal
from apf_world.odometry import true_state_topic
from apf_world.scenario import Scenario

NEWEST_ONLY = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


# quad/evasion as any reliable writer offers it (volatile or transient local): a volatile
# reader matches both.
EVASION_READER = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


GRAPH_CHECK_PERIOD = 1.0  # wall s between looks at the publishers of /clock and quad/odom
# Lines of one kind said freely before they are throttled (NoteThrottle).
NOTE_BURST = 10


class NoteThrottle:
    """The watcher's lines of one kind (a plan, a goal, an event): anyone on the graph can
    publish those topics at will, so after the first ``burst`` lines of a kind, one per
    ``period`` wall seconds, with how many of that kind came so far."""

    def __init__(
        self, say: Callable[[str], None], burst: int = NOTE_BURST, period: float = WARN_THROTTLE_S
    ) -> None:
        self.say = say
        self.burst = burst
        self.period = period
        self.counts: dict[str, int] = {}
        self._last: dict[str, float] = {}

    def note(self, kind: str, text: str, now: float) -> bool:
        """Say ``text`` unless throttled; True when said."""
        count = self.counts[kind] = self.counts.get(kind, 0) + 1
        if count > self.burst:
            if now - self._last.get(kind, -math.inf) < self.period:
                return False
            text = f'{text} ({count} {kind} so far; one line per {self.period:g} s)'
        self._last[kind] = now
        self.say(text)
        return True


def stamp_seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


@dataclass
class PlanInfo:
    stamp: float
    waypoints: np.ndarray  # (N, 3)

    @property
    def length(self) -> float:
        return polyline_length(self.waypoints[:, :2]) if len(self.waypoints) else 0.0


class MissionMonitor:
    """Subscribes to ``quad/odom``, ``quad/status``, ``planner/events``, ``plan``, ``goal_pose``,
    ``quad/evasion``.

    ``on_text`` receives one human line per notable thing (a local-minimum event, a plan,
    the sim's status). ``namespace``: the vehicle watched (a fleet's ``/uav1``: the node
    runs there, so every relative topic is that vehicle's); None: the root. ``scenario``:
    the vehicle's (:meth:`Scenario.for_vehicle`), whose goals are taken by the planner's
    rule (:func:`apf_world.goals.goal_refusal`); None: any goal in ``map`` that is finite.
    """

    def __init__(
        self,
        context: Context,
        judge: MissionJudge,
        on_text: Callable[[str], None] | None = None,
        node_name: str = 'apf_mission',
        goal_listeners: tuple[str, ...] = ('apf_planner', 'mission_monitor'),
        namespace: str | None = None,
        scenario: Scenario | None = None,
    ) -> None:
        self.node = Node(node_name, namespace=namespace, context=context)
        self.judge = judge
        self.scenario = scenario
        self.rate = RateMeter()
        self.on_text = on_text or (lambda text: None)
        self.notes = NoteThrottle(self.on_text)
        self.goals_refused = 0
        self.events: list[dict] = []  # local minima
        self.fallbacks: list[dict] = []  # plans the navigation function took over
        self.plans: list[PlanInfo] = []
        self.statuses: list[dict] = []
        self.evasions: list[dict] = []  # the controller's evasive actions (quad/evasion)
        self.odometry: list[tuple[float, np.ndarray]] = []  # thinned samples (t, xyz)
        self.not_json: dict[str, int] = {}  # topic -> messages that were not JSON objects
        self.last_odometry: OdometrySample | None = None
        self.not_odometry = 0  # quad/odom messages that were not an Odometry's bytes
        self.callbacks = 0  # messages taken so far (any topic): Mission.tick drains by it
        self._t0 = time.monotonic()
        node = self.node
        # The true state: beside a sensor's quad/odom, quad/odom_truth (docs/mission.md).
        self.odom_topic = topics.ODOM if scenario is None else true_state_topic(scenario.odometry)
        # quad/odom is taken only once a plan is here: the simulator's start gate waits
        # for this node on quad/odom, and a gate that sees a subscription does not know
        # whether the latched plan has reached it yet (it can come after a replan has
        # replaced it), so the flight could start with the t = 0 plan never seen here.
        self._odom_subscription = None
        node.create_subscription(String, topics.SIM_STATUS, self._on_status, qos.LATCHED)
        node.create_subscription(String, topics.PLANNER_EVENTS, self._on_event, qos.EVENTS)
        node.create_subscription(Path, topics.PLAN, self._on_plan, qos.LATCHED)
        node.create_subscription(String, topics.EVASION, self._on_evasion, EVASION_READER)
        node.create_subscription(
            DiagnosticStatus, topics.MISSION_STATUS, self._on_mission_status, qos.LATCHED
        )
        self.mission_status: MissionStatus | None = None
        node.create_subscription(PoseStamped, topics.GOAL_POSE, self._on_goal, qos.CONTROL)
        self._goal_pub = node.create_publisher(PoseStamped, topics.GOAL_POSE, qos.CONTROL)
        self._pending_goal: PoseStamped | None = None
        # A new goal goes out once these nodes read goal_pose (and every reader is matched).
        self.goal_listeners = set(goal_listeners)
        # A second source of sim time or odometry, said under the verdict (graph_warnings).
        self.backwards = BackwardsStamps(node.resolve_topic_name(self.odom_topic))
        self._extra_sources: dict[str, str] = {}  # topic -> the first line about it
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        node.create_timer(GRAPH_CHECK_PERIOD, self.check_sources, clock=steady)

    def wall(self) -> float:
        return time.monotonic() - self._t0

    # -- callbacks ------------------------------------------------------------------------

    def _on_odom(self, msg: bytes | Odometry) -> None:
        self.callbacks += 1
        try:
            odometry = read_odometry(msg)
        except OdometryDecodeError as err:
            self.not_odometry += 1
            if self.not_odometry == 1:
                self.on_text(f'{self.odom_topic}: {err} (further ones counted)')
            return
        t = odometry.stamp
        position = np.array(odometry.position)
        vx, vy, vz = odometry.linear  # body frame: its norm is the speed all the same
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        if self.backwards.update(t) and self.backwards.count == 1:
            self.on_text(self.backwards.note())
        self.last_odometry = odometry
        self.odometry.append((t, position))
        wall = self.wall()
        self.rate.update(t, wall)
        self.judge.on_odometry(t, position, speed, wall)

    def _json_object(self, topic: str, data: str) -> dict | None:
        """The message as a JSON object; None (said once per topic, then counted) if not:
        anyone can publish on these topics."""
        value = json_message.decode(data)
        if value is not None:
            return value
        count = self.not_json[topic] = self.not_json.get(topic, 0) + 1
        if count == 1:
            self.on_text(f'{topic} is not a JSON object: {data[:200]!r} (further ones counted)')
        return None

    def _on_status(self, msg: String) -> None:
        self.callbacks += 1
        status = self._json_object(topics.SIM_STATUS, msg.data)
        if status is None:
            return
        self.statuses.append(status)
        self.judge.on_status(status)

    def _on_event(self, msg: String) -> None:
        self.callbacks += 1
        event = self._json_object(topics.PLANNER_EVENTS, msg.data)
        if event is None:
            return
        if event_kind(event) == FALLBACK:
            self.fallbacks.append(event)
        else:
            self.events.append(event)
        self.notes.note('events', format_event(event), self.wall())

    def _on_evasion(self, msg: String) -> None:
        action = self._json_object(topics.EVASION, msg.data)
        if action is None:
            return
        self.evasions.append(action)
        text = f'evasive action: {evasion.describe(action)}'
        self.notes.note('evasive actions', text, self.wall())

    def _on_mission_status(self, msg: DiagnosticStatus) -> None:
        self.callbacks += 1
        status = parse_status(msg)
        if status is None:
            return
        self.mission_status = status
        self.judge.on_mission_status(status)

    def _on_plan(self, msg: Path) -> None:
        self.callbacks += 1
        waypoints = np.array(
            [[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in msg.poses]
        ).reshape(-1, 3)
        plan = PlanInfo(stamp_seconds(msg.header.stamp), waypoints)
        self.plans.append(plan)
        if self._odom_subscription is None:
            self._odom_subscription = self.node.create_subscription(
                Odometry, self.odom_topic, self._on_odom, NEWEST_ONLY, raw=True
            )
        self.judge.on_plan()
        ending = ''
        if len(waypoints):
            ending = f', ends at ({waypoints[-1, 0]:.2f}, {waypoints[-1, 1]:.2f})'
        text = f'plan {len(self.plans)}: {len(waypoints)} waypoints, {plan.length:.2f} m{ending}'
        self.notes.note('plans', text, self.wall())

    def _on_goal(self, msg: PoseStamped) -> None:
        self.callbacks += 1
        x, y = msg.pose.position.x, msg.pose.position.y
        reason = goal_refusal(msg.header.frame_id, x, y, self.scenario)
        if reason is not None:
            self.goals_refused += 1
            self.notes.note('goals refused', f'{reason}: not a goal for the mission', self.wall())
            return
        self.judge.set_goal((x, y))
        self.notes.note('goals', f'new goal: ({x:.2f}, {y:.2f})', self.wall())

    def check_sources(self) -> None:
        """Look for a second publisher of ``/clock`` or of this vehicle's ``quad/odom``;
        each topic said once, when first seen."""
        for topic in (topics.CLOCK, self.odom_topic):
            line = extra_publishers(self.node, topic)
            if line is not None and topic not in self._extra_sources:
                self._extra_sources[topic] = line
                self.on_text(line)

    @property
    def graph_warnings(self) -> list[str]:
        """What the verdict must say about the graph: a second publisher of /clock or of
        the odometry, odometry stamps that went back in time."""
        lines = list(self._extra_sources.values())
        backwards = self.backwards.note()
        return lines + ([backwards] if backwards else [])

    # -- actions --------------------------------------------------------------------------

    def publish_goal(self, x: float, y: float) -> None:
        """Send a new goal to the planner and the mission monitor node (as RViz's '2D Goal
        Pose' would), as soon as every subscriber of ``goal_pose`` on the graph is
        matched (:meth:`flush_goal`): a goal the monitor node missed would keep it
        judging the old one."""
        msg = PoseStamped()
        msg.header.frame_id = topics.MAP_FRAME
        if self.last_odometry is not None:
            msg.header.stamp.sec = self.last_odometry.sec
            msg.header.stamp.nanosec = self.last_odometry.nanosec
        msg.pose.position.x = float(x)
        msg.pose.position.y = float(y)
        msg.pose.position.z = float(self.judge.goal[2])
        msg.pose.orientation.w = 1.0
        self.judge.set_goal((x, y))
        self._pending_goal = msg
        self.flush_goal()

    def flush_goal(self) -> bool:
        """Publish the pending goal once every subscriber on the graph is matched; True
        when nothing is pending."""
        if self._pending_goal is None:
            return True
        readers = self.node.get_subscriptions_info_by_topic(topics.GOAL_POSE)
        names = {info.node_name for info in readers}
        if not self.goal_listeners <= names:
            return False  # the planner or the mission monitor node not discovered yet
        if self._goal_pub.get_subscription_count() < len(readers):
            return False
        self._goal_pub.publish(self._pending_goal)
        self._pending_goal = None
        return True

    def progress(self) -> Progress:
        return Progress(
            sim_time=self.judge.sim_time,
            distance_to_goal=self.judge.distance_to_goal(),
            speed=self.judge.speed,
            local_minima=len(self.events),
            plans=len(self.plans),
            real_time_factor=self.rate.factor,
        )

    def destroy(self) -> None:
        self.node.destroy_node()
