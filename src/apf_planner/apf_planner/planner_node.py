"""apf_planner_node: plans with the APF field and publishes nav_msgs/Path on ``plan``.

A thin ROS layer over :mod:`apf_planner.planner` (docs/interfaces.md):

- publishes ``plan`` (nav_msgs/Path, LATCHED, frame ``frame_id``, z = scenario altitude),
  ``planner/markers`` (visualization_msgs/MarkerArray, LATCHED: obstacles, walls, local
  minima) and ``planner/events`` (std_msgs/String, EVENTS: one JSON object per local
  minimum, the keys of ``apf_plan --json``'s ``local_minima`` plus plan_id and stamp);
- subscribes ``quad/odom`` (the current position), ``goal_pose`` (a new goal: replan at
  once) and ``world/obstacles`` (the simulator's obstacles now); every ``replan_period``
  it replans from the current position when a known obstacle has moved or an unknown one
  has come within ``sensing_range``.

With ``replan_sync`` (lockstep missions) the replans follow the protocol of
:mod:`apf_common.contracts.replan_sync` instead: a check at every ``replan_period`` of sim time, on
the odometry and world stamped for it (awaited), each plan stamped with the sim time it
takes effect at (``planning_latency`` after its inputs), and every check answered on
``planner/sync``; a new goal or method waits for the next check.

One plan is published at start-up from the scenario's start, so a mission can begin at
once. Planning is deterministic: the same scenario, start and goal give the same path.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from rclpy.node import Node
from rclpy.time import Time
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from apf_common import qos, topics
from apf_common.contracts import planner_events
from apf_common.contracts.odometry_cdr import read_odometry_or_warn
from apf_common.contracts.replan_sync import ReplanSchedule, SyncAnswer
from apf_common.limits import MAX_GAIN, MAX_ROBOT_RADIUS, MAX_VEHICLE_SPEED
from apf_common.node_main import WARN_THROTTLE_S, run_node, stop_requested
from apf_common.params import FROM_FILE, ParameterError, ParamSpec, declare_parameters
from apf_common.safe_yaml import excerpt
from apf_common.untrusted import control_character
from apf_planner.give_way import GiveWay, KeepRight
from apf_planner.planner import PlanCancelled, PlanResult
from apf_planner.replan_checks import ReplanChecks
from apf_planner.sensed import FULL
from apf_planner.sensing_link import SensingLink
from apf_planner.vehicle_planner import (
    given_way,
    plan_by_the_rules,
    planned_around,
    priority_goals,
    published_waypoints,
)
from apf_world.goals import goal_refusal
from apf_world.map_messages import MAP_QOS, map_from_message
from apf_world.marker_cdr import MarkerArrayView, MarkerDecodeError, read_marker_array
from apf_world.markers import (
    obstacle_marker,
    obstacles_from_markers,
    serialized_markers_stamp_ns,
    shape_marker,
    walls_marker,
)
from apf_world.occupancy import MapError
from apf_world.scenario import (
    PLANNER_METHODS,
    UNKNOWN_CELLS,
    Obstacle,
    Scenario,
    ScenarioError,
    check_robot_fits,
    load_scenario,
    vehicle_for_namespace,
)
from apf_world.world import default_obstacle_height

NODE_NAME = 'apf_planner'
SUMMARY = (
    'Plans a path with the APF field and the Verlet local-minimum escape, with a navigation '
    'function behind it; publishes plan.'
)

PARAMS = (
    ParamSpec('scenario_file', '', 'scenario YAML; empty: the embedded paper scenario'),
    ParamSpec(
        'method',
        'hybrid',
        "path generation method: hybrid (the paper's verlet, and the navigation function "
        'where verlet is trapped), verlet, plain or navigation; set at run time: replans at '
        'once',
        choices=PLANNER_METHODS,
        dynamic=True,
    ),
    ParamSpec(
        'frame_id',
        topics.MAP_FRAME,
        'frame of the published path and markers (goals are taken in map whatever it is)',
    ),
    ParamSpec(
        'attractive_gain',
        FROM_FILE,
        'AFC; negative: the scenario value',
        min=FROM_FILE,
        max=MAX_GAIN,
    ),
    ParamSpec(
        'robot_radius',
        FROM_FILE,
        'robot size: paths keep more than this from obstacles and walls; negative: the '
        "scenario's planner.robot_radius",
        min=FROM_FILE,
        max=MAX_ROBOT_RADIUS,
        unit='m',
    ),
    ParamSpec(
        'sensing_range',
        0.0,
        'obstacles farther are unknown; 0: all known up front',
        min=0.0,
        max=100.0,
        unit='m',
    ),
    ParamSpec(
        'replan_period',
        0.5,
        'how often moving/sensed obstacles are checked',
        min=0.01,
        max=60.0,
        unit='s',
    ),
    ParamSpec(
        'replan_sync',
        False,
        'lockstep replans (docs/interfaces.md): check at every replan_period of sim time on '
        'the odometry and world stamped for it, stamp each plan with the time it takes '
        'effect, answer each check on planner/sync',
    ),
    ParamSpec(
        'planning_latency',
        0.1,
        'replan_sync: a plan takes effect this long after the stamp of its inputs',
        min=0.001,
        max=10.0,
        unit='s',
    ),
    ParamSpec(
        'prediction_horizon',
        3.0,
        'moving obstacles (velocities from world/obstacles, or the scenario) are planned around '
        'as the region each sweeps over this time; 0: the snapshot of where they are',
        min=0.0,
        max=60.0,
        unit='s',
    ),
    ParamSpec(
        'prediction_speed',
        1.0,
        "the vehicle's speed for the prediction (the controller's max_speed): a sweep is "
        'kept only where the vehicle may be when the obstacle is, and a plan no moving '
        'obstacle comes near at those times is kept as it is; 0: sweep every moving obstacle '
        'over the whole horizon',
        min=0.0,
        max=MAX_VEHICLE_SPEED,
        unit='m/s',
    ),
    ParamSpec(
        'move_tolerance',
        0.02,
        'an obstacle that moved more than this triggers a replan',
        min=0.0,
        max=10.0,
        unit='m',
    ),
    ParamSpec(
        'fleet_priority',
        True,
        "a fleet's tie-break: plan around only the vehicles listed before this one in the "
        "scenario (the later ones give way; every vehicle's reactive layer keeps clear of "
        'all); false: plan around every other vehicle',
    ),
    ParamSpec(
        'map_topic',
        '',
        "empty: plan on the scenario's map (if it has one); a topic name (/map, or relative "
        "to the node's namespace; remappable): take the map from that nav_msgs/OccupancyGrid "
        "topic (map_server's QoS) instead, each new valid map replacing the last (the field "
        'is its extent) and replanning; nothing is planned until the first one comes',
    ),
    ParamSpec(
        'map_unknown',
        'occupied',
        "map_topic: what the map's unknown cells (-1) are, as a scenario's unknown: key",
        choices=UNKNOWN_CELLS,
    ),
)


def _obstacle_offset(a: Obstacle, b: Obstacle) -> float:
    """How far ``b`` lies from ``a`` (m): centre shift, plus radius or vertex changes."""
    if a.is_circle != b.is_circle:
        return np.inf
    if a.is_circle:
        return float(np.linalg.norm(a.center - b.center) + abs(a.radius - b.radius))
    if a.vertices.shape != b.vertices.shape:
        return np.inf
    return float(np.abs(a.vertices - b.vertices).max())


def _stamp_ns(stamp: TimeMsg) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def plan_events(result: PlanResult) -> list[dict[str, Any]]:
    """The ``planner/events`` of one plan: each local minimum (``kind`` local_minimum, made
    by ``method`` verlet), then, when the navigation function took over, one ``fallback``
    event with where and why, and the path's segments by method."""
    out = [planner_events.local_minimum_event(event.to_dict()) for event in result.local_minima]
    if result.fallback is not None:
        out.append(
            planner_events.fallback_event(
                result.status, result.failure, result.segments, result.fallback
            )
        )
    return out


class PlannerNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        try:
            self._set_up()
        except BaseException:
            self.destroy_node()  # a refused start leaves no node on the graph
            raise

    def _set_up(self) -> None:
        self.params = declare_parameters(self, PARAMS, self.on_parameters)
        scenario = self._vehicle_scenario()
        self.map_topic: str | None = None  # the resolved map_topic, None: the scenario's map
        if self.params['map_topic']:
            self.map_topic = self.resolved_map_topic(self.params['map_topic'])
            scenario = replace(scenario, occupancy=None)  # the topic's maps replace it
        self.maps_taken = 0
        self.maps_refused = 0
        self.scenario = scenario
        self.world = scenario.obstacles  # the obstacles now (world/obstacles)
        # sensing: lidar: told nothing of the obstacles, the planner plans on the map it
        # builds from the scans (the world's markers still place the other vehicles).
        self.sensing: SensingLink | None = None
        if scenario.sensing.lidar:
            self.sensing = SensingLink(
                self, scenario, self.replan_now_or_at_check, self.scans_until, self.try_check,
                method=self.params['method'],
            )  # fmt: skip
            self.scenario = self.sensing.sensed.told
        self.planned_world: tuple[Obstacle, ...] = ()  # what the last plan used
        self.known = np.zeros(len(scenario.obstacles), dtype=bool)
        self.position = np.asarray(scenario.start, dtype=float)
        self.goal = np.asarray(scenario.goal, dtype=float)
        self.plan_id = 0
        self.goals_refused = 0
        self.goals_taken = 0
        self.methods_set = 0  # run-time sets of method (the parameter service)
        self.last_result: PlanResult | None = None
        self.path_pub = self.create_publisher(Path, topics.PLAN, qos.LATCHED)
        self.marker_pub = self.create_publisher(MarkerArray, topics.PLANNER_MARKERS, qos.LATCHED)
        self.event_pub = self.create_publisher(String, topics.PLANNER_EVENTS, qos.EVENTS)
        self.sync = bool(self.params['replan_sync'])
        # Only moving obstacles and sensing can change the planner's world: without them
        # there is nothing to check (a new goal or method replans at once).
        self.moving = any(o.is_moving for o in scenario.obstacles)
        self.checks = self.moving or self.params['sensing_range'] > 0.0 or bool(self.sensing)
        try:
            self.schedule = ReplanSchedule.from_seconds(
                self.params['replan_period'], self.params['planning_latency']
            )
        except ValueError as err:
            raise ParameterError(f'parameter replan_period or planning_latency: {err}') from None
        self.checks_run = ReplanChecks(self.schedule, self.moving)  # replan_sync's checks
        self.sync_pub = None
        odom_qos, world_qos = qos.CONTROL, qos.LATCHED
        if self.sync:
            self.sync_pub = self.create_publisher(String, topics.PLANNER_SYNC, qos.SYNC)
            odom_qos, world_qos = qos.STREAM, qos.LATCHED_STREAM
        # Raw: the stamp and position read from the bytes (apf_common.contracts.odometry_cdr).
        self.create_subscription(Odometry, topics.ODOM, self.on_odom, odom_qos, raw=True)
        self.create_subscription(PoseStamped, topics.GOAL_POSE, self.on_goal, qos.CONTROL)
        # Raw: kept by stamp as bytes and converted only for the check that uses it (a
        # fleet's world comes every period; a check needs one in replan_period's worth).
        self.create_subscription(
            MarkerArray, topics.WORLD_OBSTACLES, self.on_world, world_qos, raw=True
        )
        self.worlds_undecodable = 0  # world/obstacles messages that were not a MarkerArray
        if not self.sync:
            self.create_timer(self.params['replan_period'], self.on_timer)
        up = f'apf_planner up: scenario {scenario.name}, method {self.params["method"]}'
        if self.map_topic is not None:
            self.create_subscription(OccupancyGrid, self.map_topic, self.on_map, MAP_QOS)
            self.get_logger().info(
                f'{up}; waiting for a map on {self.map_topic}: nothing is planned until one comes'
            )
        elif self.start_up('start-up') is not None:
            self.get_logger().info(up)

    def _vehicle_scenario(self) -> Scenario:
        """The scenario of this planner's vehicle (a fleet's: the one of its namespace,
        the others as obstacles) with the gain and robot radius the parameters give;
        ``given_way``: the vehicles that give way to it (the fleet's tie-break)."""
        try:
            fleet = load_scenario(self.params['scenario_file'] or None)
            # A fleet's planner plans for the vehicle of its namespace, around the others.
            vehicle = vehicle_for_namespace(fleet, self.get_namespace())
        except ScenarioError as err:
            raise ParameterError(f'parameter scenario_file: {err}') from None
        scenario = fleet.for_vehicle(vehicle)
        names = [v.name for v in fleet.vehicles]
        self.given_way = given_way(names, vehicle, self.params['fleet_priority'])
        goals = priority_goals(fleet, vehicle, self.params['fleet_priority'])
        if self.params['attractive_gain'] >= 0.0:
            settings = replace(scenario.planner, attractive_gain=self.params['attractive_gain'])
            scenario = replace(scenario, planner=settings)
        if self.params['robot_radius'] >= 0.0:
            settings = replace(scenario.planner, robot_radius=self.params['robot_radius'])
            scenario = replace(scenario, planner=settings)
            try:
                for key in ('start', 'goal'):
                    check_robot_fits(
                        key,
                        getattr(scenario, key),
                        scenario.field_size,
                        scenario.obstacles,
                        settings.robot_radius,
                        origin=scenario.field_origin,
                        occupancy=scenario.occupancy,
                    )
            except ScenarioError as err:
                raise ParameterError(f'parameter robot_radius: {err}') from None
        # The fleet's give-way rules (apf_planner.give_way); a lone vehicle has none.
        self.give_way = GiveWay(scenario, goals) if goals else None
        self.keep_right = None
        if len(fleet.vehicles) > 1:
            self.keep_right = KeepRight(speed=self.params['prediction_speed'])
        return scenario

    def resolved_map_topic(self, name: str) -> str:
        """``map_topic`` as the graph names it (in the node's namespace, remapped)."""
        if control_character(name):  # rcl would cut the name at a NUL without a word
            raise ParameterError(
                f'parameter map_topic: {excerpt(name)} is not a topic name (a control '
                f'character, {control_character(name)})'
            )
        try:
            return self.resolve_topic_name(name)
        except RuntimeError as err:  # rclpy's RCLError: rcl's reason, then where in rcl
            reason = str(err).splitlines()[0].split(', at ')[0]
            reason = reason.removeprefix('failed to resolve name: ')
            raise ParameterError(
                f'parameter map_topic: {excerpt(name)} is not a topic name ({reason})'
            ) from None

    def start_up(self, reason: str) -> PlanResult | None:
        """The first plan, from the scenario's start (under replan_sync stamped 0 and
        answered as the check at 0, which the simulator holds sim time for); None when a
        stop came during it."""
        self.update_known()
        started = self.replan(reason, 0 if self.sync else None)
        if self.sync and started is not None:
            if self.checks:
                self.checks_run.start()
            self.answer(0, 0, 0, self.plan_id, reason)
        return started

    @property
    def waiting_for_map(self) -> bool:
        """True while map_topic's first valid map has not come (nothing is planned)."""
        return self.map_topic is not None and self.maps_taken == 0

    # --- inputs -------------------------------------------------------------------------
    def on_odom(self, msg: bytes | Odometry) -> None:
        odometry = read_odometry_or_warn(msg, self.get_logger(), topics.ODOM, WARN_THROTTLE_S)
        if odometry is None:
            return
        self.position = np.array(odometry.position[:2])
        check_input = self.checks_run.odometry(odometry.stamp_ns, self.position)
        if self.sensing is not None:  # after the check's input: its scans may be taken
            self.sensing.odometry(odometry)
        if check_input:
            self.try_check()

    def on_goal(self, msg: PoseStamped) -> None:
        """A new goal, taken by the rule every reader of goal_pose shares
        (:func:`apf_world.goals.goal_refusal`: frame map, in the field, room for the
        robot clear of the still obstacles), so the monitors judge the goal flown to."""
        x, y = msg.pose.position.x, msg.pose.position.y
        # Before the first map there is no field to check against: the map will judge it.
        scenario = None if self.waiting_for_map else self.scenario
        reason = goal_refusal(msg.header.frame_id, x, y, scenario)
        if reason is not None:
            self.refuse_goal(reason)
            return
        self.goal = np.array([x, y], dtype=float)
        self.goals_taken += 1
        self.replan_now_or_at_check(f'new goal, {self.goals_taken} taken so far')

    def replan_now_or_at_check(self, reason: str) -> None:
        """Replan now; under replan_sync with checks, at the next check instead (so the
        plan's time is the protocol's, not the message's arrival); while waiting for the
        first map, not at all (that map plans)."""
        if self.waiting_for_map:
            return
        if self.checks_run.awaiting:
            self.checks_run.defer(reason)
        else:
            self.replan(reason, self.now_ns() if self.sync else None)

    def refuse_goal(self, reason: str) -> None:
        """Anyone can publish goal_pose: a flood of bad goals gives one line per
        WARN_THROTTLE_S, with the count."""
        self.goals_refused += 1
        self.get_logger().warning(
            f'{reason}: ignored ({self.goals_refused} goals refused so far)',
            throttle_duration_sec=WARN_THROTTLE_S,
        )

    def on_map(self, msg: OccupancyGrid) -> None:
        """A map on map_topic: taken when :func:`apf_world.map_messages.map_from_message`
        reads it and its extent is a field; it replaces the last one and the active goal is
        replanned (the first one makes the start-up plan). Anyone can publish a map: each
        refused one is one line per WARN_THROTTLE_S, with the count."""
        try:
            occupancy = map_from_message(msg, unknown_is_free=self.params['map_unknown'] == 'free')
            scenario = self.scenario.with_map(occupancy)
        except (MapError, ScenarioError) as err:
            self.maps_refused += 1
            self.get_logger().warning(
                f'map on {self.map_topic} refused: {err} ({self.maps_refused} refused so far)',
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            return
        first = self.waiting_for_map
        self.scenario = scenario
        self.maps_taken += 1
        x0, y0, x1, y1 = scenario.field_bounds
        text = (
            f'map {self.maps_taken} on {self.map_topic} taken: {occupancy.width} x '
            f'{occupancy.height} cells of {occupancy.resolution:g} m, the field '
            f'[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}]'
        )
        if first:
            self.get_logger().info(text)
            self.start_up('first map')
        else:
            self.get_logger().info(text, throttle_duration_sec=WARN_THROTTLE_S)
            self.replan_now_or_at_check(f'new map, {self.maps_taken} taken so far')

    def on_world(self, msg: bytes | MarkerArray) -> None:
        if not self.checks_run.awaiting or not self.moving:
            markers = self.world_markers(msg)
            if markers is not None:
                self.world = obstacles_from_markers(markers, self.world)
            return
        # Moving obstacles under replan_sync: kept by stamp until the check that needs it.
        if isinstance(msg, bytes):
            stamp = serialized_markers_stamp_ns(msg)
            if stamp is None:
                self.world_markers(b'')  # counted and said, as any undecodable one
                return
        else:
            stamp = _stamp_ns(msg.markers[0].header.stamp) if msg.markers else -1
        if self.checks_run.world(stamp, msg):
            self.try_check()

    def world_markers(self, msg: bytes | MarkerArray) -> MarkerArray | MarkerArrayView | None:
        """A world/obstacles message as markers (bytes read by apf_world.marker_cdr: the
        fields an obstacle is made of, rclpy's numbers, without its Python message); None
        (counted, one throttled warning) for bytes that are not a MarkerArray's."""
        if not isinstance(msg, bytes):
            return msg
        try:
            return read_marker_array(msg)
        except MarkerDecodeError as err:
            self.worlds_undecodable += 1
            self.get_logger().warning(
                f'{topics.WORLD_OBSTACLES}: not a MarkerArray ({err}): '
                f'ignored ({self.worlds_undecodable} so far)',
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            return None

    def on_parameters(self, changed: dict[str, Any]) -> None:
        """Run-time parameter changes (``method``, the only dynamic one): replan now."""
        if 'method' in changed:
            self.methods_set += 1
            self.replan_now_or_at_check(
                f'method {changed["method"]}, {self.methods_set} set so far'
            )

    def on_timer(self) -> None:
        if self.waiting_for_map:
            return
        reason = self.world_changed()
        if reason is not None:
            self.replan(reason)

    def world_changed(self) -> str | None:
        """Why the world calls for a replan (an obstacle sensed or moved), or None."""
        if self.sensing is not None:  # on the scans: the plan stands until found blocked
            vehicles = any(o.vehicle for o in self.world)
            return None if self.sensing.sensed.stands and not vehicles else 'sensing'
        newly_known = self.update_known()
        moved = any(
            self.known[i]
            and b.name not in self.given_way
            and _obstacle_offset(a, b) > self.params['move_tolerance']
            for i, (a, b) in enumerate(zip(self.planned_world, self.world, strict=True))
        )
        if newly_known or moved:
            return 'obstacle sensed' if newly_known else 'obstacle moved'
        if self.give_way is not None and self.give_way.yielding_to:
            return 'giving way'  # until the other is through, whether it moves or not
        return None

    # --- replans in lockstep (replan_sync) ------------------------------------------------
    def now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    @property
    def next_check_ns(self) -> int | None:
        """replan_sync: the check awaited (None: none)."""
        return self.checks_run.next_check_ns

    def scans_until(self) -> int | None:
        """replan_sync: the latest stamp a scan may go into the map at now (None: any).
        A check plans on the scans stamped up to its input, none after: the later ones
        wait for it."""
        if not self.checks_run.awaiting:
            return None
        if self.checks_run.input is not None:
            return self.checks_run.input[0]
        return self.checks_run.next_check_ns - 1

    def try_check(self) -> None:
        """Run the awaited check once its odometry, (moving obstacles) its world and (on
        the scans) every scan stamped up to its input are here; answer it on planner/sync."""
        check = self.checks_run.ready()
        if check is None or (
            self.sensing is not None and not self.sensing.complete(check.input_ns)
        ):
            return
        if check.late_world:
            self.get_logger().error(
                f'world/obstacles stamped {check.input_ns * 1e-9:.3f} s never came; the check '
                f'at {check.check_ns * 1e-9:.3f} s uses the next one',
                throttle_duration_sec=WARN_THROTTLE_S,
            )
        markers = self.world_markers(check.world) if check.world is not None else None
        if markers is not None:
            self.world = obstacles_from_markers(markers, self.world)
        self.position = check.position
        changed = self.world_changed()
        effective, reasons = self.checks_run.done(check)
        if changed is not None:
            reasons.append(changed)
        reason = ', '.join(dict.fromkeys(reasons)) or None  # each reason once
        plan_id = None
        if reason is not None:
            if self.replan(reason, effective) is None:
                return  # stopping
            plan_id = self.plan_id
        self.answer(check.check_ns, check.input_ns, effective, plan_id, reason)
        if self.sensing is not None:  # the scans that waited for the check
            self.sensing.release()

    def answer(
        self,
        check_ns: int,
        input_ns: int,
        effective_ns: int,
        plan_id: int | None,
        reason: str | None,
    ) -> None:
        answer = SyncAnswer(
            check_ns=check_ns,
            input_ns=input_ns,
            effective_ns=effective_ns,
            replanned=plan_id is not None,
            next_check_ns=self.next_check_ns,
            latency_ns=self.schedule.latency_ns,
            plan_id=plan_id,
            reason=reason,
        )
        self.sync_pub.publish(String(data=answer.to_json()))

    def update_known(self) -> bool:
        """Mark obstacles within sensing range as known; True when one became known."""
        sensing = self.params['sensing_range']
        before = self.known.copy()
        if sensing <= 0.0:
            self.known[:] = True
        else:
            for i, o in enumerate(self.world):
                if o.signed_distance(self.position)[0] <= sensing:
                    self.known[i] = True
        return bool((self.known & ~before).any())

    # --- planning -----------------------------------------------------------------------
    def planning_world(self, attempt: str = '') -> tuple[Scenario, tuple[Obstacle, ...]]:
        """The scenario the next plan is made in (from where the vehicle is to its goal)
        and the known obstacles, before the fleet's rules."""
        known = tuple(o for o, k in zip(self.world, self.known, strict=True) if k)
        base = self.scenario
        if self.sensing is not None:  # the map built so far; of the world, the vehicles
            known = tuple(o for o in known if o.vehicle)
            base = self.sensing.sensed.planning_scenario(self.position, attempt or FULL)
        return replace(base, start=self.position.copy(), goal=self.goal.copy()), known

    def current_scenario(self, attempt: str = '') -> Scenario:
        """The scenario of the next plan: from where the vehicle is to its goal, around
        the known obstacles by the fleet's rules (apf_planner.vehicle_planner)."""
        base, known = self.planning_world(attempt)
        kept = planned_around(known, self.given_way, (self.position, self.goal), base.planner)
        return base.with_obstacles(kept)

    def replan(self, reason: str, stamp_ns: int | None = None) -> PlanResult | None:
        """Plan now and publish it, stamped ``stamp_ns`` (the time it takes effect; None:
        now); None when a stop (SIGINT/SIGTERM) came during the plan: the plan is given up
        at its next step, so the node stops promptly."""
        try:
            attempts = self.sensing.sensed.attempts() if self.sensing is not None else ('',)
            for attempt in attempts:  # on the scans: on narrower terms until one reaches
                result, target = self.plan_in(attempt)
                if result.success:
                    break
        except PlanCancelled:
            self.get_logger().info(f'plan {self.plan_id + 1} ({reason}) given up: stopping')
            return None
        self.planned_world = self.world
        if self.sensing is not None:
            self.sensing.sensed.took(result)
        self.plan_id += 1
        self.last_result = result
        waypoints = published_waypoints(result)
        text = (
            f'plan {self.plan_id} ({reason}): {result.status}, {result.path_length_m:.2f} m, '
            f'{len(result.local_minima)} local minima, {result.plan_time_s * 1e3:.1f} ms'
            + (f'; {result.failure} at {result.failure_point}' if result.failure else '')
            + (f'; giving way to {", ".join(self.give_way.yielding_to)}: retreat to '
               f'({target[0]:.2f}, {target[1]:.2f})' if self.give_way and self.give_way.yielding_to
               else '')
        )  # fmt: skip
        # Throttled when anyone may ask for it at will (a goal, a method: the reason's
        # count says how many so far); failures always, as every new goal replans.
        log = self.get_logger()
        if not result.success:
            log.warning(text, throttle_duration_sec=WARN_THROTTLE_S)
        elif reason.startswith(('new goal', 'method', 'new map')):
            log.info(text, throttle_duration_sec=WARN_THROTTLE_S)
        else:
            log.info(text)
        stamp = self.get_clock().now() if stamp_ns is None else Time(nanoseconds=stamp_ns)
        self.path_pub.publish(self.path_message(waypoints, stamp.to_msg()))
        planned = self.current_scenario(attempt)
        self.marker_pub.publish(self.markers(planned, result, stamp.to_msg()))
        for payload in plan_events(result):
            text = planner_events.encode(payload, self.plan_id, stamp.nanoseconds * 1e-9)
            self.event_pub.publish(String(data=text))
        return result

    def plan_in(self, attempt: str = '') -> tuple[PlanResult, np.ndarray]:
        """The plan from the vehicle's position by the fleet's rules and the parameters,
        and where it goes (the goal, or the retreat point while it gives way)."""
        base, known = self.planning_world(attempt)
        return plan_by_the_rules(
            base,
            self.params['method'],
            self.position,
            known,
            self.given_way,
            self.give_way,
            self.keep_right,
            should_stop=stop_requested,
            prediction_horizon=self.params['prediction_horizon'],
            prediction_speed=self.params['prediction_speed'],
        )

    def path_message(self, waypoints: np.ndarray, stamp: TimeMsg) -> Path:
        msg = Path()
        msg.header.frame_id = self.params['frame_id']
        msg.header.stamp = stamp
        z = float(self.scenario.altitude)
        for x, y in waypoints:
            pose = PoseStamped()
            pose.header = msg.header
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (
                float(x),
                float(y),
                z,
            )
            pose.pose.orientation.w = 1.0
            msg.poses.append(pose)
        return msg

    def markers(self, scenario: Scenario, result: PlanResult, stamp: TimeMsg) -> MarkerArray:
        frame = self.params['frame_id']
        z = float(scenario.altitude)
        out = MarkerArray()
        clear = Marker(action=Marker.DELETEALL)
        clear.header.frame_id = frame
        out.markers.append(clear)

        height = default_obstacle_height(z)
        for i, o in enumerate(scenario.obstacles):
            out.markers.append(
                obstacle_marker(
                    o,
                    i,
                    height,
                    frame_id=frame,
                    stamp=stamp,
                    circle_rgba=(0.4, 0.4, 0.4, 0.8),
                    polygon_rgba=(0.4, 0.4, 0.4, 1.0),
                    polygon_z=z,
                    closed=True,
                )
            )
        out.markers.append(
            walls_marker(
                scenario.field_size,
                z,
                (0.0, 0.0, 0.0, 1.0),
                frame,
                stamp,
                scenario.field_origin,
            )
        )
        for k, event in enumerate(result.local_minima):
            m = shape_marker('local_minima', k, Marker.SPHERE, (1.0, 0.0, 0.0, 0.9), frame, stamp)
            m.pose.position.x, m.pose.position.y = event.predicted
            m.pose.position.z = z
            m.scale.x = m.scale.y = m.scale.z = 0.2
            m.text = 'neglected: ' + ', '.join(event.neglected)
            out.markers.append(m)
        return out


def main(argv: list[str] | None = None) -> int:
    return run_node(PlannerNode, 'apf_planner_node', SUMMARY, PARAMS, argv, node_name=NODE_NAME)


if __name__ == '__main__':
    raise SystemExit(main())
