"""quad_controller_node: trajectory through /plan, nested PD on /quad/odom, rotor speeds out.

A thin map of topics, parameters and a timer onto :class:`FlightController`
(docs/controller.md). Event driven per the lockstep protocol (docs/interfaces.md): each
odometry message (decimated to ``control_rate``) gives one ``quad/rotor_speed_cmd``
stamped with the odometry's stamp, and one ``quad/reference``. A sim-time timer engages
the failsafe when odometry stops.

Frames (REP 105): the plan comes in ``map``, the odometry in ``odom`` with its twist in
``base_link``. ``map -> odom`` is the identity here (the simulator's odometry is drift-free
ground truth), so both are used as they are; a message in another frame is used as is too,
with one warning per frame it comes in.

With ``replan_sync`` (lockstep missions) a plan takes effect at the sim time it is
stamped with, exactly: the node answers no odometry stamped at or after a replan check's
effective time before the planner's answer to that check (``planner/sync``,
:mod:`apf_common.contracts.replan_sync`) and the plan it announces are here, and switches to that
plan at the first odometry stamped at or after the plan's stamp. Without it a plan is
flown from the moment it is received.

Plans come from anyone on the graph (docs/security.md): each passes the core's checks
(:mod:`quad_controller.plan_check`) against the limits and the scenario's field and static
obstacles before it is flown; a refused one leaves the flight as it was and gives one
throttled warning naming the reason.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Transform, Twist
from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import MarkerArray

from apf_common import qos, topics
from apf_common.contracts import evasion as evasion_records
from apf_common.contracts.odometry_cdr import OdometryDecodeError, OdometrySample, read_odometry
from apf_common.contracts.replan_sync import AnswerReader
from apf_common.limits import MAX_VEHICLE_RADIUS
from apf_common.node_main import WARN_THROTTLE_S, run_node
from apf_common.params import FROM_FILE, ParameterError, ParamSpec, declare_parameters, specs_from
from apf_common.settings import settings_of
from apf_world.marker_cdr import MarkerDecodeError
from apf_world.scenario import ScenarioError, load_vehicle_scenario
from apf_world.sensing import told_world
from apf_world.world_reader import WorldReader
from quad_controller import disturbance as rejections
from quad_controller import gain_sets
from quad_controller.control import PositionGains
from quad_controller.flight import FlightController, StepResult
from quad_controller.frame_check import FrameCheck
from quad_controller.plan_check import TOO_LONG, KnownWorld, PlanLimits, PlanRefusedError
from quad_controller.reactive import EvasionSettings
from quad_controller.scan_link import ScanLink
from quad_controller.synced_plans import SyncedPlans
from quad_controller.trajectory import ReferencePoint, TrajectoryError, TrajectoryLimits
from quad_model.rotation import quaternion_from_yaw, rotation_from_quaternion
from quad_model.vehicle import (
    PROPELLER_RADIUS,
    VehicleParamsError,
    load_vehicle_params,
    vehicle_radius,
)

NODE_NAME = 'quad_controller'
SUMMARY = 'Designs a trajectory through /plan and flies it with the nested PD loops (eqs. 9-12).'

PARAMS = (
    ParamSpec(
        'control_rate',
        100.0,
        'control loop rate, in sim time (odometry is decimated to it)',
        min=1.0,
        max=1000.0,
        unit='Hz',
    ),
    ParamSpec(
        'reference_rate',
        1000.0,
        'quad/reference at most this often, in sim time (by stamp: the command of each '
        'period of 1 / reference_rate has its reference)',
        min=0.1,
        max=1000.0,
        unit='Hz',
    ),
    ParamSpec('wait_for_plan', True, 'send no command before the first plan', dynamic=True),
    # The trajectory limits: set at run time, a trajectory in flight is replanned with them.
    *specs_from(TrajectoryLimits),
    ParamSpec(
        'position_kp_xy',
        1.0,
        'eq. 11 kp for x and y (Table II: 1)',
        min=0.0,
        max=100.0,
        unit='1/s^2',
    ),
    ParamSpec(
        'position_kp_z', 1.0, 'eq. 11 kp for z (Table II: 1)', min=0.0, max=100.0, unit='1/s^2'
    ),
    ParamSpec(
        'position_kd_xy',
        1.0,
        'eq. 11 kd for x and y (Table II: 1)',
        min=0.0,
        max=100.0,
        unit='1/s',
    ),
    ParamSpec(
        'position_kd_z', 1.0, 'eq. 11 kd for z (Table II: 1)', min=0.0, max=100.0, unit='1/s'
    ),
    ParamSpec(
        'attitude_bandwidth',
        6.0,
        'roll/pitch loop: natural frequency of the pole pair that sets the eq. 10 gains',
        min=0.1,
        max=50.0,
        unit='rad/s',
    ),
    ParamSpec(
        'attitude_damping', 0.7, 'roll/pitch loop: damping of that pole pair', min=0.05, max=2.0
    ),
    ParamSpec(
        'yaw_bandwidth',
        3.0,
        'yaw loop: natural frequency of its pole pair',
        min=0.1,
        max=50.0,
        unit='rad/s',
    ),
    *gain_sets.PARAMS,
    ParamSpec(
        'disturbance_rejection',
        rejections.FROM_SCENARIO,
        "beyond the paper, added to eq. 11: none (the paper's PD), integral, observer; "
        "scenario: the scenario_file's controller.disturbance_rejection, else none",
        choices=(rejections.FROM_SCENARIO, *rejections.DISTURBANCE_REJECTIONS),
    ),
    *specs_from(rejections.DisturbanceSettings, 'disturbance_'),
    ParamSpec(
        'max_tilt', 0.35, 'limit of the desired roll and pitch', min=0.01, max=1.0, unit='rad'
    ),
    ParamSpec(
        'odom_timeout',
        0.1,
        'odometry older than this engages the failsafe',
        min=0.001,
        max=10.0,
        unit='s',
    ),
    ParamSpec(
        'trajectory_sample_period',
        0.1,
        'spacing of the points of quad/trajectory',
        min=0.001,
        max=10.0,
        unit='s',
        dynamic=True,
    ),
    ParamSpec(
        'replan_sync',
        False,
        "lockstep replans: answer no odometry past a replan check's effective time before "
        "the planner's answer (planner/sync) and its plan, and switch plans exactly at the "
        "plan's stamp (docs/interfaces.md)",
    ),
    ParamSpec(
        'replan_sync_timeout',
        30.0,
        'wall time to wait for an answer of the planner; then it logs it and flies plans '
        'as they come (0: wait for ever)',
        min=0.0,
        max=3600.0,
        unit='s',
    ),
    ParamSpec('vehicle_file', '', 'vehicle parameter YAML; empty: Table II'),
    # What a plan may be (docs/controller.md, 'Plans from the graph').
    ParamSpec(
        'scenario_file',
        '',
        'scenario YAML whose field and static obstacles plans must keep clear of; empty: '
        "the paper's",
    ),
    ParamSpec(
        'plan_world_check',
        True,
        'refuse plans that leave the field or pass within vehicle_radius of a static '
        'obstacle or wall of scenario_file',
    ),
    ParamSpec(
        'vehicle_radius',
        FROM_FILE,
        'the vehicle as a sphere, for plan_world_check; negative: arm_length + '
        f'propeller radius ({PROPELLER_RADIUS} m), as the simulator',
        min=FROM_FILE,
        max=MAX_VEHICLE_RADIUS,
        unit='m',
    ),
    ParamSpec(
        'max_plan_waypoints',
        100_000,
        'plans with more waypoints are refused',
        min=1,
        max=1_000_000,
    ),
    ParamSpec(
        'max_plan_length',
        1000.0,
        'plans longer than this (polyline length) are refused',
        min=0.1,
        max=100_000.0,
        unit='m',
    ),
    ParamSpec(
        'min_waypoint_spacing',
        1e-4,
        'plans with consecutive waypoints closer than this (once exact repeats are '
        'dropped) are refused',
        min=0.0,
        max=1.0,
        unit='m',
    ),
    ParamSpec(
        'plan_frame',
        topics.MAP_FRAME,
        'frame expected of the plan; quad/trajectory and quad/reference are given in it',
    ),
    ParamSpec(
        'odom_frame',
        topics.ODOM_FRAME,
        'frame expected of the odometry pose (header.frame_id); taken to be the plan frame '
        "(map -> odom is the identity); in a namespace, under it ('uav1/odom')",
    ),
    ParamSpec(
        'base_frame',
        topics.BODY_FRAME,
        "frame expected of the odometry twist (child_frame_id); the trajectory's joint name; "
        "in a namespace without a '/' of its own, under it ('uav1/base_link')",
    ),
    # The reactive layer (docs/controller.md, 'The reactive layer'), with the paper's symbols.
    ParamSpec(
        'evasion',
        True,
        "the reactive layer: the paper's repulsion of the moving obstacles of world/obstacles "
        'at the vehicle, in real time, adjusts the reference (evasive actions on quad/evasion)',
    ),
    *specs_from(EvasionSettings, 'evasion_'),
    ParamSpec(
        'evasion_handback_delay',
        0.5,
        'an evasive action ends, and the trajectory is designed afresh from the vehicle onto '
        'the plan, once the layer has not acted for this long',
        min=0.0,
        max=10.0,
        unit='s',
    ),
)


LIMIT_PARAMS = frozenset(settings_of(TrajectoryLimits))
# The reactive layer's settings given by parameters (evasion_<name>).
EVASION_PARAMS = tuple(settings_of(EvasionSettings))
MAX_TRAJECTORY_POINTS = 10_000  # points of one quad/trajectory message
SYNC_CHECK_PERIOD = 0.5  # wall s between looks at a wait for the planner


def _ns(stamp: Any) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _duration(seconds: float) -> Duration:
    ns = max(0, round(seconds * 1e9))
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def fill_trajectory_point(
    point: MultiDOFJointTrajectoryPoint, ref: ReferencePoint, time_from_start: float
) -> MultiDOFJointTrajectoryPoint:
    """Fill a RotorS point (one transform, velocity and acceleration, world) in place."""
    qx, qy, qz, qw = quaternion_from_yaw(ref.yaw)
    transform = point.transforms[0]
    t = transform.translation
    t.x, t.y, t.z = float(ref.position[0]), float(ref.position[1]), float(ref.position[2])
    r = transform.rotation
    r.x, r.y, r.z, r.w = float(qx), float(qy), float(qz), float(qw)
    v = point.velocities[0].linear
    v.x, v.y, v.z = float(ref.velocity[0]), float(ref.velocity[1]), float(ref.velocity[2])
    a = point.accelerations[0].linear
    a.x, a.y, a.z = (
        float(ref.acceleration[0]), float(ref.acceleration[1]), float(ref.acceleration[2])
    )  # fmt: skip
    point.time_from_start = _duration(time_from_start)
    return point


def trajectory_point(ref: ReferencePoint, time_from_start: float) -> MultiDOFJointTrajectoryPoint:
    """One RotorS point: pose (yaw as a quaternion), velocity, acceleration (world)."""
    point = MultiDOFJointTrajectoryPoint(
        transforms=[Transform()], velocities=[Twist()], accelerations=[Twist()]
    )
    return fill_trajectory_point(point, ref, time_from_start)


class ControllerNode(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        # Every node but the simulator runs on /clock (docs/interfaces.md, 'Time') unless
        # told otherwise on the command line.
        if 'use_sim_time' not in getattr(self, '_parameter_overrides', {}):
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        self.params = p = declare_parameters(self, PARAMS, self._on_parameters)
        self._told: frozenset[str] | None = None  # on the scans: the vehicles it is told of
        self._scans: ScanLink | None = None  # on the scans: their nearest returns
        world, evasion, position, attitude = self._build_core(p)
        self._control_period = 1.0 / p['control_rate']
        self._reference_period_ns = round(1e9 / p['reference_rate'])
        self._reference_slot: int | None = None  # stamp // reference period, last published
        self._last_control_stamp: float | None = None
        self._last_control_ns: int | None = None
        # Lockstep replans (replan_sync): the planner's answers, the plans held for their
        # time, the odometry held for an answer and since when (wall s).
        self.sync = SyncedPlans(scans=self._scans) if p['replan_sync'] else None
        self.answers = AnswerReader(self.get_logger(), WARN_THROTTLE_S)
        self._published_trajectory = None
        self.commands_sent = 0
        self.odometry_received = 0
        self.odometry_undecodable = 0  # quad/odom messages that were not an Odometry's bytes
        self.worlds_undecodable = 0  # world/obstacles messages that were not a MarkerArray's
        self.world_reader = WorldReader()  # the bytes of one world after the other
        self.plans_taken = 0  # plans flown (logged throttled, with this count)
        self.limit_sets = 0  # run-time sets of the trajectory limits (the parameter service)
        # The vehicle's own frames carry its namespace, as the simulator names them
        # ('uav1/base_link' in /uav1); map is every vehicle's.
        ns = self.get_namespace()
        self.odom_frame = topics.vehicle_frame(ns, p['odom_frame'])
        self.base_frame = topics.vehicle_frame(ns, p['base_frame'])
        self._frame_checks = (
            FrameCheck(topics.PLAN, 'header.frame_id', p['plan_frame']),
            FrameCheck(topics.ODOM, 'header.frame_id', self.odom_frame),
            FrameCheck(topics.ODOM, 'child_frame_id', self.base_frame),
        )

        self._create_messages()
        self._create_io(world, evasion)
        self._log_up(world, position, attitude)

    def _create_messages(self) -> None:
        """The command and reference messages, built once and refilled."""
        self._cmd_msg = JointState()
        self._cmd_msg.header.frame_id = self.base_frame
        self._cmd_msg.name = list(topics.ROTOR_NAMES)
        self._ref_msg = MultiDOFJointTrajectory()
        self._ref_msg.header.frame_id = self.params['plan_frame']
        self._ref_msg.joint_names = [self.base_frame]
        self._ref_msg.points = [
            MultiDOFJointTrajectoryPoint(
                transforms=[Transform()], velocities=[Twist()], accelerations=[Twist()]
            )
        ]

    def _create_io(self, world: Any, evasion: EvasionSettings | None) -> None:
        """The publishers, the subscriptions and the timers."""
        self._cmd_pub = self.create_publisher(JointState, topics.ROTOR_SPEED_CMD, qos.STREAM)
        self._ref_pub = self.create_publisher(
            MultiDOFJointTrajectory, topics.REFERENCE, qos.STREAM
        )
        self._traj_pub = self.create_publisher(
            MultiDOFJointTrajectory, topics.TRAJECTORY, qos.LATCHED
        )
        # Made at the first evasive action: a flight with none has no quad/evasion topic,
        # so a static world's bag is as before (EVENTS is transient local: a subscriber
        # that comes later still gets the records).
        self._evasion_pub = None
        self.create_subscription(Path, topics.PLAN, self._on_plan, qos.LATCHED)
        # Raw: the fields read from the bytes (apf_common.contracts.odometry_cdr), a fraction of
        # what rclpy's conversion into an Odometry costs, on the lockstep's critical path.
        self.create_subscription(Odometry, topics.ODOM, self._on_odom, qos.CONTROL, raw=True)
        if self.sync is not None:
            self.create_subscription(String, topics.PLANNER_SYNC, self._on_sync, qos.SYNC)
            self.create_timer(
                SYNC_CHECK_PERIOD,
                self._on_sync_timer,
                clock=Clock(clock_type=ClockType.STEADY_TIME),
            )
        # replan_sync with moving obstacles: odometry t is answered with the world stamped t
        # (awaited, as the planner awaits it), never with whichever came last; the world
        # then comes every period, on a deep history as the streams do.
        if self.sync is not None:
            self.sync.world_moving = bool(world is not None and world.moving)
        if evasion is not None:
            self.create_subscription(
                MarkerArray,
                topics.WORLD_OBSTACLES,
                self._on_world,
                qos.LATCHED_STREAM if self.sync is not None else qos.LATCHED,
                raw=True,  # read from its bytes (apf_world.world_reader): a fleet's, every period
            )
        # The stale-odometry check, on the node's clock (sim time): it fires while /clock
        # advances, also when odometry has stopped.
        self.create_timer(max(self.params['odom_timeout'] / 2.0, 0.001), self._on_timer)

    def _log_up(self, world: Any, position: PositionGains, attitude: Any) -> None:
        checks = KnownWorld.checks_line(world)
        self.get_logger().info(
            f'quad_controller up: gains kp {position.kp} kd {position.kd}, attitude kp '
            f'{tuple(round(float(v), 1) for v in attitude.kp)} kd '
            f'{tuple(round(float(v), 1) for v in attitude.kd)}, disturbance rejection '
            f'{self.core.controller.disturbance.settings.rejection}; {checks}'
        )

    def _build_core(self, p: dict) -> tuple[Any, Any, PositionGains, Any]:
        """The flight controller of the parameters: its vehicle, limits, gains, plan
        checks against the scenario's world and reactive layer."""
        try:
            vehicle = load_vehicle_params(p['vehicle_file'])
        except VehicleParamsError as err:
            raise ParameterError(f'parameter vehicle_file: {err}') from None
        plan_limits = PlanLimits(
            max_waypoints=p['max_plan_waypoints'], max_length=p['max_plan_length'],
            min_spacing=p['min_waypoint_spacing'],
        )  # fmt: skip
        world = scenario = None
        radius = vehicle_radius(vehicle, p['vehicle_radius'])
        if p['plan_world_check'] or p['evasion'] or gain_sets.scenario_decides(p):
            try:
                # A fleet's controller: its vehicle's world, the others as moving obstacles.
                scenario = load_vehicle_scenario(p['scenario_file'] or None, self.get_namespace())
            except ScenarioError as err:
                raise ParameterError(f'parameter scenario_file: {err}') from None
            if scenario.sensing.lidar:  # on the scans: told nothing but the other vehicles
                scenario = told_world(scenario)
                self._told = frozenset(o.name for o in scenario.obstacles)
                if p['evasion']:  # its reactive layer on the scans' nearest returns
                    self._scans = ScanLink(self, scenario, self._release_held_odometry)
        p = gain_sets.with_gain_set(p, scenario)
        try:
            limits = self._limits()  # with the told world's corner rule (lidar)
            controller = gain_sets.nested_controller(vehicle, p, scenario)
        except ValueError as err:
            raise ParameterError(f'parameter {err}') from None
        if p['plan_world_check']:
            world = KnownWorld(scenario, radius)
        evasion = None
        if p['evasion']:
            evasion = self._evasion_settings(radius, scenario)
        self.core = FlightController(
            vehicle, limits, controller, p['odom_timeout'], plan_limits, world, evasion,
            p['evasion_handback_delay'], gain_sets.late_odometry(vehicle, p, scenario),
        )  # fmt: skip
        self._scenario_obstacles = scenario.obstacles if scenario is not None else ()
        if evasion is not None:
            # Until the first world/obstacles message: the scenario's obstacles at t = 0.
            self.core.set_obstacles(0.0, self._scenario_obstacles)
        return world, evasion, controller.position_gains, controller.attitude_gains

    def _evasion_settings(self, radius: float, scenario: Any) -> EvasionSettings:
        p = self.params
        given = {name: p[f'evasion_{name}'] for name in EVASION_PARAMS}
        return EvasionSettings.for_scenario(scenario, radius, p['max_speed'], **given)

    def _limits(self) -> TrajectoryLimits:
        limits = TrajectoryLimits(**{name: self.params[name] for name in LIMIT_PARAMS})
        if self._told is not None:  # no obstacle known to give a corner room
            limits = replace(limits, open_corner_tolerance=limits.corner_tolerance)
        return limits.validated()

    def _on_parameters(self, changed: dict[str, Any]) -> None:
        """Run-time changes: new trajectory limits replan the flight now; wait_for_plan and
        trajectory_sample_period are read from ``self.params`` where they are used."""
        if 'max_speed' in changed and self.core.evasion is not None:
            self.core.evasion = replace(self.core.evasion, max_speed=self.params['max_speed'])
        if LIMIT_PARAMS & changed.keys():
            t = self._last_control_stamp if self._last_control_stamp is not None else self._now()
            # Throttled, with the count: anyone on the graph may set parameters at will.
            self.limit_sets += 1
            count = f' ({self.limit_sets} limit sets so far)'
            try:
                self.core.set_limits(self._limits(), t)
            except TrajectoryError as err:
                # The limits hold from the next plan; the trajectory in flight is kept.
                self.get_logger().warning(
                    f'trajectory not replanned with the new limits: {err}{count}',
                    throttle_duration_sec=WARN_THROTTLE_S,
                )
            self.get_logger().info(
                'trajectory limits: '
                + ', '.join(f'{name} {self.params[name]:g}' for name in sorted(LIMIT_PARAMS))
                + count,
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            self._publish_trajectory()

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # -- callbacks ----------------------------------------------------------------------
    def _check_frame(self, check: FrameCheck, frame: str) -> None:
        if frame != check.expected:  # the common case costs one comparison
            warning = check.check(frame)
            if warning is not None:
                self.get_logger().warning(warning)

    def _on_plan(self, msg: Path) -> None:
        self._check_frame(self._frame_checks[0], msg.header.frame_id)
        limit = self.core.plan_limits.max_waypoints
        if len(msg.poses) > limit:  # refused before any work that grows with it
            self._refused(
                PlanRefusedError(
                    TOO_LONG, f'{len(msg.poses)} waypoints, more than max_plan_waypoints {limit}'
                ),
                count=True,
            )
            return
        points = np.array(
            [[ps.pose.position.x, ps.pose.position.y, ps.pose.position.z] for ps in msg.poses],
            dtype=float,
        ).reshape(-1, 3)
        stamp_ns = _ns(msg.header.stamp)
        if self.sync is not None and self.sync.hold_plan(stamp_ns, points, self._last_control_ns):
            # For later: it takes effect at the first odometry stamped at or after it.
            self._release_held_odometry()
            return
        t = self._last_control_stamp if self._last_control_stamp is not None else self._now()
        self._apply_plan(points, t, stamp_ns)

    def _apply_plan(self, points: np.ndarray, t: float, stamp_ns: int) -> None:
        """Fly the plan from sim time ``t`` (or refuse it, keeping the flight as it was)."""
        if self.sync is not None:
            self.sync.taken(stamp_ns)
        try:
            trajectory = self.core.set_plan(points, t)
        except PlanRefusedError as err:
            self._refused(err)
            return
        self.plans_taken += 1
        self.get_logger().info(
            f'plan of {len(points)} waypoints'
            + (f', trajectory {trajectory.duration:.1f} s' if trajectory is not None else '')
            + f' ({self.plans_taken} plans taken so far)',
            throttle_duration_sec=WARN_THROTTLE_S,  # anyone may publish a plan
        )
        self._publish_trajectory()

    def _on_world(self, msg: bytes | MarkerArray) -> None:
        """The obstacles now, with their velocities and the message's stamp: the reactive
        layer carries them to each odometry stamp."""
        try:
            stamp, obstacles = self.world_reader.read(msg)
        except MarkerDecodeError as err:
            self.worlds_undecodable += 1
            self.get_logger().warning(
                f'{topics.WORLD_OBSTACLES}: {err}: ignored ({self.worlds_undecodable} so far)',
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            return
        if stamp is None:
            return
        if self._told is None:
            self.core.set_obstacles(stamp, obstacles)
        else:  # on the scans: of the world's markers, only the other vehicles
            self.core.set_obstacles(*self._scans.with_vehicles(stamp, obstacles))
        if self.sync is not None:
            self.sync.world(round(stamp * 1e9), any(o.is_moving for o in obstacles))
            if self.sync.held is not None:
                self._release_held_odometry()

    def _refused(self, err: PlanRefusedError, count: bool = False) -> None:
        """One warning per WARN_THROTTLE_S however many plans are refused, with the count."""
        core = self.core
        if count:
            core.count_refusal(err)
        doing = 'flying the previous plan' if core.trajectory is not None else 'holding position'
        self.get_logger().warning(
            f'plan refused ({core.plans_refused} so far): {err}; {doing}',
            throttle_duration_sec=WARN_THROTTLE_S,
        )

    def _waiting_for_plan(self) -> bool:
        """wait_for_plan: no command until a plan came; a refused one counts, so the
        vehicle holds its position (closed loop) rather than wait for ever."""
        return (
            self.params['wait_for_plan'] and self.core.plan is None and not self.core.plans_refused
        )

    # -- replans in lockstep (replan_sync) ----------------------------------------------
    def _on_sync(self, msg: String) -> None:
        answer = self.answers.read(msg.data)
        if answer is None:
            return
        if self.sync is not None and self.sync.follower.on_answer(answer):
            self._release_held_odometry()

    def _sync_ready(self, stamp_ns: int) -> bool:
        """replan_sync: True when odometry stamped ``stamp_ns`` may be answered; the plans
        that take effect by then are switched to first, each at its own stamp."""
        if not self.sync.world_ready(stamp_ns, self.core.evasion is not None):
            return False
        ready, switches = self.sync.ready(stamp_ns)
        for points, t, stamp in switches:
            self._apply_plan(points, t, stamp)
        return ready

    def _release_held_odometry(self) -> None:
        msg = self.sync.release() if self.sync is not None else None
        if msg is not None:
            self._on_odom(msg, counted=False)

    def _on_sync_timer(self) -> None:
        timeout = self.params['replan_sync_timeout']
        if not self.sync.timed_out(time.monotonic(), timeout):
            return
        self.get_logger().error(
            'no answer of the planner (or its plan, or the world or scans stamped for it) for the '
            f'odometry stamped {self.sync.held.stamp:.3f} s within '
            f'{timeout:g} s: flying '
            'plans as they come from now on (replans are no longer deterministic)'
        )
        t = self._last_control_stamp if self._last_control_stamp is not None else self._now()
        for points, start, stamp in self.sync.give_up(t):
            self._apply_plan(points, start, stamp)
        self._release_held_odometry()

    def _on_odom(self, msg: bytes | Odometry | OdometrySample, counted: bool = True) -> None:
        if counted:
            self.odometry_received += 1
        try:
            odometry = read_odometry(msg)
        except OdometryDecodeError as err:
            self.odometry_undecodable += 1
            self.get_logger().warning(
                f'{topics.ODOM}: {err}: ignored ({self.odometry_undecodable} so far)',
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            return
        self._check_frame(self._frame_checks[1], odometry.frame_id)
        self._check_frame(self._frame_checks[2], odometry.child_frame_id)
        if self._waiting_for_plan():
            return
        stamp = odometry.stamp
        if stamp == self._last_control_stamp and self.commands_sent:
            # The same period again (the simulator republishes t_0 while it waits at its
            # start gate): the same answer again, for subscribers that came since.
            self._cmd_pub.publish(self._cmd_msg)
            self._ref_pub.publish(self._ref_msg)
            return
        if (
            self._last_control_stamp is not None
            and stamp - self._last_control_stamp < self._control_period - 1e-6
            and stamp >= self._last_control_stamp
        ):
            return  # decimation to control_rate
        if self.sync is not None:
            if not self._sync_ready(odometry.stamp_ns):
                # Answered when the planner's answer (its plan, its world) is here.
                self.sync.hold(odometry, time.monotonic())
                return
            self.sync.answered()
        if self._scans is not None:  # the step's scan, its returns to the reactive layer
            self._scans.step(odometry, self.core.set_obstacles)
        quat = np.array(odometry.orientation)
        position = np.array(odometry.position)
        body_velocity = np.array(odometry.linear)
        body_rates = np.array(odometry.angular)
        if np.all(np.isfinite(quat)) and np.linalg.norm(quat) > 1e-6:
            rotation = rotation_from_quaternion(quat)
        else:
            rotation = np.full((3, 3), math.nan)
        velocity = rotation @ body_velocity  # twist is in base_link (REP-105)
        now = max(self._now(), stamp) if math.isfinite(stamp) else self._now()
        result = self.core.on_odometry(now, stamp, position, velocity, rotation, body_rates)
        if math.isfinite(stamp):
            self._last_control_stamp, self._last_control_ns = stamp, odometry.stamp_ns
        self._publish(result, TimeMsg(sec=odometry.sec, nanosec=odometry.nanosec))

    def _on_timer(self) -> None:
        if self._waiting_for_plan():
            return
        now = self._now()
        result = self.core.on_timer(now)
        if result is not None:
            self._publish(result, Time(nanoseconds=round(now * 1e9)).to_msg())

    # -- output -------------------------------------------------------------------------
    def _publish(self, result: StepResult, stamp: Any) -> None:
        if result.event is not None:
            # Throttled: a peer alternating bad and good odometry would otherwise give two
            # lines per message.
            if result.event == 'resumed':
                self.get_logger().info(
                    'odometry good again: failsafe cleared, flying on',
                    throttle_duration_sec=WARN_THROTTLE_S,
                )
            else:
                self.get_logger().warning(
                    f'{result.event}: holding hover (m g, no moment)',
                    throttle_duration_sec=WARN_THROTTLE_S,
                )
        if result.notice is not None:  # once a flight
            self.get_logger().warning(result.notice)
        if result.refused is not None:
            self._refused(result.refused)
        if result.evasion_event is not None:
            record = result.evasion_event
            if self._evasion_pub is None:
                self._evasion_pub = self.create_publisher(String, topics.EVASION, qos.EVENTS)
            self._evasion_pub.publish(String(data=evasion_records.encode(record)))
            # Throttled (the action's number counts them; quad/evasion has every one): any
            # peer can publish obstacles on world/obstacles that start and end actions.
            if evasion_records.is_start(record):
                self.get_logger().info(
                    f'evasive action {record["action"]} at t = {record["stamp"]:.2f} s: '
                    f'{record["obstacle"]} {record["clearance_m"]:.2f} m from the vehicle, '
                    f'closing at {record["closing_speed_mps"]:.2f} m/s',
                    throttle_duration_sec=WARN_THROTTLE_S,
                )
            else:
                self.get_logger().info(
                    f'evasive action {record["action"]} ended at t = {record["stamp"]:.2f} s '
                    f'({record["duration_s"]:.2f} s, closest {record["min_clearance_m"]:.2f} m); '
                    f'handed back: {record["handback"]}',
                    throttle_duration_sec=WARN_THROTTLE_S,
                )
        speeds = np.asarray(result.rotor_speeds, dtype=float)
        if not np.all(np.isfinite(speeds)):  # never reached: the core guards it
            speeds = self.core.controller.hover_output().rotor_speeds
        # One message of each kind, filled in place: building them anew every period
        # costs more than the control law itself.
        cmd = self._cmd_msg
        cmd.header.stamp = stamp
        cmd.velocity = [float(w) for w in speeds]
        self._cmd_pub.publish(cmd)
        self.commands_sent += 1
        slot = _ns(stamp) // self._reference_period_ns
        if slot != self._reference_slot:  # the first command of each reference period
            self._reference_slot = slot
            ref = self._ref_msg
            ref.header.stamp = stamp
            fill_trajectory_point(ref.points[0], result.reference, 0.0)
            self._ref_pub.publish(ref)
        self._publish_trajectory()

    def _publish_trajectory(self) -> None:
        trajectory = self.core.trajectory
        if trajectory is None or trajectory is self._published_trajectory:
            return
        self._published_trajectory = trajectory
        # At most MAX_TRAJECTORY_POINTS points: a long flight is sampled more coarsely.
        period = max(
            self.params['trajectory_sample_period'], trajectory.duration / MAX_TRAJECTORY_POINTS
        )
        times = np.append(np.arange(0.0, trajectory.duration, period), trajectory.duration)
        msg = MultiDOFJointTrajectory()
        msg.header.stamp = Time(nanoseconds=round(trajectory.start_time * 1e9)).to_msg()
        msg.header.frame_id = self.params['plan_frame']
        msg.joint_names = [self.base_frame]
        msg.points = [
            trajectory_point(trajectory.sample(trajectory.start_time + t), float(t)) for t in times
        ]
        self._traj_pub.publish(msg)

    def destroy_node(self) -> None:
        core = self.core
        if core.plans_refused:
            kinds = ', '.join(f'{kind} {n}' for kind, n in sorted(core.refusals.items()))
            self.get_logger().info(f'plans refused: {core.plans_refused} ({kinds})')
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    return run_node(
        ControllerNode, 'quad_controller_node', SUMMARY, PARAMS, argv, node_name=NODE_NAME
    )


if __name__ == '__main__':
    raise SystemExit(main())
