"""quad_sim_node: integrates the quadrotor and publishes quad/odom and /clock.

Beyond the paper, ``quad/odom`` is what each vehicle's odometry sensor hands out
(:mod:`quad_sim.sim_sensing`; the truth on ``quad/odom_truth`` when they differ) and, with
the aerodynamics on, ``world/wind`` the wind each period.

The node maps parameters, topics and wall timers onto :class:`quad_sim.simulation.Simulation`
(docs/simulator.md; the lockstep protocol of docs/interfaces.md), or, for a fleet scenario,
onto :class:`quad_sim.fleet.Fleet` with each vehicle's topics under its name
(docs/simulator.md, 'Fleet'). It is the clock source,
so its own timers run on the steady wall clock, never on sim time. Frames are REP 105's:
odometry in ``odom``, which is ``map`` (the identity: the odometry is ground truth); where
tf2_msgs is installed, ``map -> odom`` goes on /tf_static and ``odom -> base_link`` on /tf.
A namespaced or fleet vehicle's frames carry its name (``uav1/odom``, ``uav1/base_link``:
:func:`apf_common.topics.vehicle_frame`); ``map`` is every vehicle's, and one /tf message
per period holds every vehicle's body.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from apf_common import qos, topics
from apf_common.contracts.mission_status import parse_status
from apf_common.contracts.replan_sync import AnswerReader, SyncFollower
from apf_common.contracts.sim_status import encode as encode_status
from apf_common.contracts.sim_status import status_record
from apf_common.limits import MAX_MOTOR_STEP
from apf_common.node_main import WARN_THROTTLE_S, run_node
from apf_common.params import ParameterError, declare_parameters
from apf_world.air import NO_GUSTS
from apf_world.map_messages import MAP_QOS, occupancy_grid_message
from apf_world.markers import obstacle_markers
from apf_world.scenario import Scenario, ScenarioError, load_scenario
from apf_world.world import Contact, World
from quad_model.vehicle import (
    VehicleParams,
    VehicleParamsError,
    load_vehicle_params,
    vehicle_radius,
)
from quad_sim.aerodynamics import vehicle_dynamics
from quad_sim.dynamics import QuadState
from quad_sim.fleet import Fleet, FleetMember, fleet_members
from quad_sim.fleet_markers import FleetWorldMarkers
from quad_sim.gusts import gusty_wind
from quad_sim.lockstep_rules import (
    AHEAD,
    LATE,
    MAX_CATCH_UP,
    NOW,
    LockstepTurn,
    MissionVerdicts,
    Pacer,
    ReplanWait,
    command_timing,
    fleet_phase,
)
from quad_sim.scan_publisher import ScanPublisher, laser_transforms, lidar_settings
from quad_sim.sim_messages import (
    fill_body_transform,
    fill_odometry,
    identity_transform,
    stamp_time,
)
from quad_sim.sim_params import PARAMS, simulated_air, simulated_odometry
from quad_sim.sim_sensing import VehicleSensing, sensed_settings_line
from quad_sim.simulation import Simulation, SoleVehicle, beyond_limits, check_rotor_command
from quad_sim.start_gate import StartGate, gate_pairs, qualified

try:  # not among the ROS 2 PyPI wheels; a full ROS install has it
    from tf2_msgs.msg import TFMessage
except ImportError:
    TFMessage = None

NODE_NAME = 'quad_sim'
SUMMARY = 'Simulates the quadrotor (eqs. 1-8, Table II); publishes odometry and /clock.'

STARTUP_REPUBLISH = 0.1  # wall s between republications of t_0 while waiting (lockstep)
FAST_BATCH = 0.005  # wall s of integration per timer callback when real_time_factor = 0
STATUS_PERIOD = 1.0  # wall s: quad/status goes out at most this often for new command counts


# All read at start-up, so all read-only (set_parameters refuses them, with the reason).


TF_UNAVAILABLE = (
    '/tf and /tf_static are not published: tf2_msgs cannot be imported (it is not among '
    'the ROS 2 PyPI wheels; a full ROS install has it)'
)


class VehicleLink:
    """One hosted vehicle's end of the graph: its topics (relative names under ``name/``;
    none for the single vehicle, whose ``name`` is ''), its messages (built once, refilled),
    the counts of its commands, and where it is in the lockstep and in the mission."""

    def __init__(
        self, node: SimNode, index: int, name: str, vehicle: VehicleParams, sync: bool
    ) -> None:
        self.index = index
        self.name = name
        self.vehicle = vehicle
        self.tag = f'{name}: ' if name else ''  # what its log lines start with
        prefix = f'{name}/' if name else ''
        self.pub_odom = node.create_publisher(Odometry, prefix + topics.ODOM, qos.STREAM)
        self.pub_rotors = node.create_publisher(
            JointState, prefix + topics.ROTOR_SPEEDS, qos.STREAM
        )
        self.pub_status = node.create_publisher(String, prefix + topics.SIM_STATUS, qos.LATCHED)
        node.create_subscription(
            JointState,
            prefix + topics.ROTOR_SPEED_CMD,
            lambda msg: node._on_command(self, msg),
            qos.CONTROL,
        )
        # The mission's verdict stops the flight: sim time holds, the graph can shut down.
        node.create_subscription(
            DiagnosticStatus,
            prefix + topics.MISSION_STATUS,
            lambda msg: node._on_mission_status(self, msg),
            qos.LATCHED,
        )
        self.sync: SyncFollower | None = None
        if sync:
            self.sync = SyncFollower()
            node.create_subscription(
                String,
                prefix + topics.PLANNER_SYNC,
                lambda msg: node._on_sync(self, msg),
                qos.SYNC,
            )
        # REP 105's frames of this vehicle: under the node's namespace and the vehicle's
        # name ('uav1/odom', 'uav1/base_link'), as they are for the root's one vehicle.
        owner = '/'.join(part for part in (node.get_namespace().strip('/'), name) if part)
        self.odom_frame = topics.vehicle_frame(owner, topics.ODOM_FRAME)
        self.body_frame = topics.vehicle_frame(owner, topics.BODY_FRAME)
        self.odom = Odometry()
        self.odom.header.frame_id = self.odom_frame
        self.odom.child_frame_id = self.body_frame
        self.sensing = VehicleSensing(node.odometry, node.period, index, self.odom)
        self.pub_truth = None
        if self.sensing.truth is not None:
            self.pub_truth = node.create_publisher(
                Odometry, prefix + topics.ODOM_TRUTH, qos.STREAM
            )
        self.rotors = JointState()
        self.rotors.name = list(topics.ROTOR_NAMES)
        self.rejected = 0  # invalid commands (not finite, negative, wrong size or names)
        self.saturated = 0  # valid commands beyond the rotor limits, clipped and applied
        self.stale = 0  # lockstep: commands answering an earlier period, ignored
        self.future = 0  # lockstep: commands stamped for a period not reached, ignored
        self.answers = AnswerReader(node.get_logger(), WARN_THROTTLE_S, self.tag)
        self.status_counts = self.command_counts()  # the counts quad/status last had
        self._verdicts = node.verdicts

    def command_counts(self) -> tuple[int, int, int]:
        return self.saturated, self.rejected, self.future

    @property
    def phase(self) -> str | None:
        """The mission's terminal phase for this vehicle, once it has one."""
        return self._verdicts.phases[self.index]


class SimNode(Node):
    """``**node_options`` go to :class:`rclpy.node.Node` (tests pass a context, overrides).

    A single-vehicle scenario is one :class:`Simulation` on the topics of
    docs/simulator.md; a fleet (``scenario.is_fleet``) is one :class:`Fleet` with each
    vehicle's topics under its name (docs/simulator.md, 'Fleet')."""

    def __init__(self, **node_options) -> None:
        super().__init__(NODE_NAME, **node_options)
        p = declare_parameters(self, PARAMS)
        self.params = p
        try:
            vehicle = load_vehicle_params(p['vehicle_file'])
        except VehicleParamsError as err:
            raise ParameterError(f'vehicle_file: {err}') from None
        try:
            self.scenario = scenario = load_scenario(p['scenario_file'])
        except ScenarioError as err:
            raise ParameterError(f'scenario_file: {err}') from None
        self.step_ns = round(p['physics_step'] * 1e9)
        self.steps_per_period = max(1, round(1.0 / (p['odom_rate'] * p['physics_step'])))
        self.period_ns = self.steps_per_period * self.step_ns
        self.period = self.period_ns * 1e-9
        self.rotor_speeds_period_ns = round(1e9 / p['rotor_speeds_rate'])
        self._rotor_speeds_slot: int | None = None  # stamp // that period, last published
        self.vehicle: VehicleParams = vehicle  # the node's vehicle_file (each link has its own)
        vehicles = self._build_simulation(p, scenario, vehicle)
        self.odometry = simulated_odometry(p, scenario)  # each vehicle's sensor
        if abs(self.period - 1.0 / p['odom_rate']) > 1e-9:
            self.get_logger().warning(
                f'odometry period rounded to {self.steps_per_period} physics steps '
                f'({1.0 / self.period:.3f} Hz)'
            )
        self.lockstep: bool = p['lockstep']
        self.rtf: float = p['real_time_factor']
        self.timeout: float = p['lockstep_timeout']
        names = [v.name for v in scenario.vehicles]
        self.turn = LockstepTurn(names, self.timeout)
        self.turn.started = not self.lockstep  # lockstep: every vehicle has sent a command
        # Lockstep replans: the planners' answers bound how far sim time may run.
        self.replan_wait = ReplanWait(p['replan_sync_timeout'])
        self.verdicts = MissionVerdicts(len(names))
        self.pacer = Pacer(self.rtf, self.period_ns)
        sync = p['replan_sync'] and self.lockstep
        if p['replan_sync'] and not self.lockstep:
            self.get_logger().info(
                'replan_sync applies in lockstep only: not waiting for the planner'
            )
        self._create_publishers(names, vehicles, sync)
        fleet_names = names if self.fleet is not None else []
        self.gate = StartGate(
            parse_start_gate(p['start_gate'], self.get_namespace(), fleet_names),
            p['start_gate_timeout'],
            self._subscribers,
            self.get_logger(),
        )
        self._create_timers()
        self._sense()
        for link in self.links:
            self._publish_status(link)
        self._publish_world()
        self._publish_vehicle_worlds()
        self._publish_state()
        self._log_up(names)

    def _build_simulation(
        self, p: dict, scenario: Scenario, vehicle: VehicleParams
    ) -> list[VehicleParams]:
        """The simulation of the scenario's vehicle or fleet at its start (refused where a
        vehicle touches something); every vehicle's parameters."""
        self.fleet: Fleet | None = None
        self.air = air = simulated_air(p, scenario)
        # The gusts are uniform in space: one draw for the whole fleet.
        self.gusts = gusts = gusty_wind(
            air.gusts, air.seed, float(scenario.altitude), air.wind, self.step_ns * 1e-9
        )
        if scenario.is_fleet:
            members, vehicles = self._fleet_members(p, scenario, vehicle)
            self.world = World(scenario, members[0].radius)
            self.fleet = Fleet(members, self.world, self.step_ns * 1e-9, gusts)
            self._refuse_start_contacts(members)
            self.sim: Simulation | Fleet = self.fleet
            self.vehicles: Fleet | SoleVehicle = self.fleet
        else:
            self.radius = radius = vehicle_radius(vehicle, p['vehicle_radius'])
            self.world = World(scenario, radius)
            x = p['initial_x'] if p['initial_x'] >= 0.0 else float(scenario.start[0])
            y = p['initial_y'] if p['initial_y'] >= 0.0 else float(scenario.start[1])
            z = p['initial_z'] if p['initial_z'] >= 0.0 else float(scenario.altitude)
            initial = QuadState.hover([x, y, z], vehicle, yaw=p['initial_yaw'])
            contact = self.world.contact(initial.position, 0.0)
            if contact is not None:
                raise ParameterError(
                    f'initial pose [{x}, {y}, {z}]: the vehicle (radius {radius:.3f} m) '
                    f'touches {contact.kind} {contact.name!r}'
                )
            vehicles = [vehicle]
            dynamics = vehicle_dynamics(vehicle, air.aerodynamics, air.wind)
            self.sim = Simulation(dynamics, self.world, initial, self.step_ns * 1e-9, gusts=gusts)
            self.vehicles = SoleVehicle(self.sim)
        for params in vehicles:
            if params.motor_gain * p['physics_step'] > MAX_MOTOR_STEP:
                raise ParameterError(
                    f'parameter physics_step: {p["physics_step"]:g} s is too long for a '
                    f'motor_gain of {params.motor_gain:g} 1/s (RK4 needs motor_gain x '
                    f'physics_step <= {MAX_MOTOR_STEP:g})'
                )
        return vehicles

    def _create_publishers(
        self, names: Sequence[str], vehicles: Sequence[VehicleParams], sync: bool
    ) -> None:
        """The clock, the world, each vehicle's link, TF and the map."""
        world = self.world
        self.pub_clock = self.create_publisher(ClockMsg, topics.CLOCK, qos.STREAM)
        # Published every period when obstacles move: a deep history, as the streams'.
        world_qos = qos.LATCHED_STREAM if world.has_moving_obstacles else qos.LATCHED
        self.pub_world = self.create_publisher(MarkerArray, topics.WORLD_OBSTACLES, world_qos)
        self.pub_wind = None
        if self.air.aerodynamics:  # the air's one wind, every period
            self.pub_wind = self.create_publisher(Vector3Stamped, topics.WIND, qos.STREAM)
            self._wind = Vector3Stamped()
            self._wind.header.frame_id = topics.MAP_FRAME
        self.links = [
            VehicleLink(self, i, name, params, sync)
            for i, (name, params) in enumerate(zip(names, vehicles, strict=True))
        ]
        self._syncs = [link.sync for link in self.links if link.sync is not None]
        self.sync: SyncFollower | None = None if self.fleet else self.links[0].sync
        self.fleet_markers: FleetWorldMarkers | None = None
        self.pub_vehicle_worlds = []
        if self.fleet is not None:
            # Each vehicle's world moves with the other vehicles: every period, latched.
            self.fleet_markers = FleetWorldMarkers(
                self.scenario, self.fleet.radii, world.height, world.has_moving_obstacles
            )
            self.pub_vehicle_worlds = [
                self.create_publisher(
                    MarkerArray, f'{name}/{topics.WORLD_OBSTACLES}', qos.LATCHED_STREAM
                )
                for name in names
            ]
        lidar = lidar_settings(self.params, self.scenario)
        self.scans = None if lidar is None else ScanPublisher(self, self.links, world, lidar)
        self._create_tf()
        self.pub_map = None
        if self.scenario.occupancy is not None:
            # The world's map, once and latched as map_server publishes it, stamped with the
            # sim time at start-up: for RViz, a bag, a planner that reads its map from /map.
            self.pub_map = self.create_publisher(OccupancyGrid, topics.MAP, MAP_QOS)
            self.pub_map.publish(occupancy_grid_message(self.scenario.occupancy, self.now_ns))
        # Messages are built once and refilled: rclpy serializes at publish time.
        self._clock = ClockMsg()

    def _create_tf(self) -> None:
        self.pub_tf = None
        if self.params['publish_tf'] and TFMessage is None:
            self.get_logger().info(TF_UNAVAILABLE)
        elif self.params['publish_tf']:
            # One tree for every vehicle: map -> <vehicle>/odom -> <vehicle>/base_link,
            # every vehicle's body in one /tf message per period.
            self._body_tfs = [identity_transform(k.odom_frame, k.body_frame) for k in self.links]
            self._tf = TFMessage(transforms=self._body_tfs)
            self._tf_stamp_ns = -1  # the stamp last sent on /tf
            self.pub_tf = self.create_publisher(TFMessage, topics.TF, qos.TF)
            self.pub_tf_static = self.create_publisher(TFMessage, topics.TF_STATIC, qos.TF_STATIC)
            static = [
                identity_transform(topics.MAP_FRAME, k.odom_frame, self.now_ns) for k in self.links
            ]
            if self.scans is not None:
                static += laser_transforms(self.links, self.now_ns, identity_transform)
            self.pub_tf_static.publish(TFMessage(transforms=static))

    def _create_timers(self) -> None:
        """The wall timers that step sim time (lockstep, paced or as fast as it goes)."""
        self.periods = 0  # odometry periods integrated
        self._wall_published = time.monotonic()
        self._wall_republished = self._wall_published
        self.pacer.restart(self._wall_published, 0)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.lockstep:
            tick = min(STARTUP_REPUBLISH, self.timeout / 4.0)
            if self.rtf > 0.0:
                tick = min(tick, self.period / self.rtf)
            self.create_timer(tick, self._on_lockstep_tick, clock=steady)
        elif self.rtf > 0.0:
            self.create_timer(self.period / self.rtf, self._on_paced_tick, clock=steady)
        else:
            self.create_timer(0.0005, self._on_fast_tick, clock=steady)
        self.create_timer(STATUS_PERIOD, self._on_status_tick, clock=steady)

    def _subscribers(self, topic: str) -> set[str]:
        """The fully qualified names of the nodes subscribed to ``topic``."""
        return {
            qualified(i.node_namespace, i.node_name)
            for i in self.get_subscriptions_info_by_topic(topic)
        }

    def _log_up(self, names: Sequence[str]) -> None:
        common = (
            f'step {self.sim.physics_step * 1e3:g} ms, odometry every {self.steps_per_period} '
            f'steps, lockstep {self.lockstep}, real_time_factor {self.rtf:g}'
        )
        if self.fleet is None:
            x, y, z = self.sim.vector[0:3]
            self.get_logger().info(
                f'quad_sim up: scenario {self.scenario.name!r}, start [{x:.2f}, {y:.2f}, '
                f'{z:.2f}], {common}, vehicle radius {self.radius:.3f} m, hover '
                f'{self.vehicle.hover_rotor_speed:.1f} rad/s'
            )
        else:
            starts = ', '.join(
                f'{n} [{s[0]:.2f}, {s[1]:.2f}, {s[2]:.2f}] (radius {r:.3f} m)'
                for n, s, r in zip(names, self.fleet.vectors, self.fleet.radii, strict=True)
            )
            self.get_logger().info(
                f'quad_sim up: scenario {self.scenario.name!r}, a fleet of {len(names)}: '
                f'{starts}; {common}'
            )
        if self.air.aerodynamics:
            self.get_logger().info(
                "aerodynamics on (beyond the paper; RotorPy's Hummingbird coefficients), wind "
                f'{list(self.air.wind)} m/s'
                + (
                    f', {self.air.gusts} Dryden gusts (seed {self.air.seed})'
                    if self.air.gusts != NO_GUSTS
                    else ''
                )
            )
        if not self.odometry.perfect:
            self.get_logger().info(sensed_settings_line(self.odometry))

    def _fleet_members(
        self, p: dict, scenario: Scenario, default: VehicleParams
    ) -> tuple[list[FleetMember], list[VehicleParams]]:
        """Every vehicle of a fleet at its start, at the scenario's altitude, with its own
        vehicle file (else the node's ``vehicle_file``)."""
        for key in ('initial_x', 'initial_y', 'initial_z'):
            if p[key] >= 0.0:
                raise ParameterError(
                    f'parameter {key}: names the start of one vehicle, but the scenario is a '
                    f'fleet of {len(scenario.vehicles)}: each starts at its vehicles[].start, '
                    'at the altitude'
                )
        try:
            return fleet_members(
                scenario, default, p['vehicle_radius'], p['initial_yaw'], self.air
            )
        except VehicleParamsError as err:
            raise ParameterError(str(err)) from None

    def _refuse_start_contacts(self, members: Sequence[FleetMember]) -> None:
        for member, contact in zip(members, self.fleet.contacts, strict=True):
            if contact is not None:
                x, y, z = contact.position
                raise ParameterError(
                    f'vehicle {member.name}: its start [{x}, {y}, {z}] (radius '
                    f'{member.radius:.3f} m) touches {contact.kind} {contact.name!r}'
                )

    # -- sim time -------------------------------------------------------------------------
    @property
    def now_ns(self) -> int:
        return self.sim.steps * self.step_ns

    # The command counts of every vehicle (one for a single-vehicle scenario).
    @property
    def rejected(self) -> int:
        return sum(link.rejected for link in self.links)

    @property
    def saturated(self) -> int:
        return sum(link.saturated for link in self.links)

    @property
    def future(self) -> int:
        return sum(link.future for link in self.links)

    @property
    def stale(self) -> int:
        return sum(link.stale for link in self.links)

    def _vector(self, link: VehicleLink) -> tuple[float, ...]:
        return self.vehicles.vectors[link.index]

    def _contact(self, link: VehicleLink) -> Contact | None:
        return self.vehicles.contacts[link.index]

    def _advance_period(self) -> None:
        try:
            self._advance_and_publish()
        except RCLError:
            # SIGINT shut the context down in the middle of a publish: a clean stop.
            if self.context.ok():
                raise

    def _advance_and_publish(self) -> None:
        collided = [self.links[i] for i in self.vehicles.advance(self.steps_per_period)]
        self.periods += 1
        if self.world.has_moving_obstacles:
            # Every period, before the odometry of the same stamp: a consumer that needs
            # the world at t waits for the message stamped t (docs/interfaces.md).
            self._publish_world()
        self._publish_vehicle_worlds()
        self._sense()
        self._publish_state()
        for sync in self._syncs:
            sync.due(self.now_ns)  # answers whose time has passed
        for link in collided:
            contact = self._contact(link)
            self.get_logger().error(
                f'{link.tag}collision with {contact.kind} {contact.name!r} at t = '
                f'{contact.time:.3f} s, position [{contact.position[0]:.3f}, '
                f'{contact.position[1]:.3f}, {contact.position[2]:.3f}]: the vehicle stops'
            )
            self._publish_status(link)

    # -- commands -------------------------------------------------------------------------
    def _on_command(self, link: VehicleLink, msg: JointState) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        sensing = link.sensing
        timing = command_timing(stamp, self.now_ns, sensing.awaited_ns) if self.lockstep else None
        if timing == NOW and not sensing.handed:
            timing = LATE  # no odometry went out this period: nothing to answer
        if timing == LATE:  # the start-up's t_0 is published more than once
            link.stale += 1
            return
        if timing == AHEAD:
            link.future += 1
            self.get_logger().warning(
                f'{link.tag}rotor command stamped t = {stamp * 1e-9:.3f} s, ahead of the '
                f'period t = {self.now_ns * 1e-9:.3f} s: ignored ({link.future} so far)',
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            self._status_on_first(link, link.future)
            return
        command, reason = check_rotor_command(msg.velocity, msg.name, topics.ROTOR_NAMES)
        if command is None:
            link.rejected += 1
            self.get_logger().warning(
                f'{link.tag}rotor command rejected ({reason}); keeping the last valid command '
                f'({link.rejected} so far)',
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            self._status_on_first(link, link.rejected)
        else:
            limits = link.vehicle.rotor_speed_min, link.vehicle.rotor_speed_max
            beyond = beyond_limits(command, *limits)
            if beyond is not None:
                link.saturated += 1
                self.get_logger().warning(
                    f'{link.tag}rotor command beyond the rotor limits ({beyond}): clipped to '
                    f'[{limits[0]:g}, {limits[1]:g}] rad/s ({link.saturated} so far)',
                    throttle_duration_sec=WARN_THROTTLE_S,
                )
                self._status_on_first(link, link.saturated)
            self.vehicles.set_command(link.index, command)
        if self.lockstep and (self.turn.command(link.index) or self.turn.all_answered):
            self._try_lockstep()

    # -- command counts on quad/status ----------------------------------------------------
    def _status_on_first(self, link: VehicleLink, count: int) -> None:
        """The first command of a kind is on quad/status at once; later ones within
        STATUS_PERIOD (a flood) go out with the next status tick."""
        if count == 1:
            self._publish_status(link)

    def _on_status_tick(self) -> None:
        for link in self.links:
            if link.command_counts() != link.status_counts:
                self._publish_status(link)

    # -- replans in lockstep -------------------------------------------------------------
    def _on_sync(self, link: VehicleLink, msg: String) -> None:
        answer = link.answers.read(msg.data)
        if answer is None:
            return
        if link.sync is not None and link.sync.on_answer(answer) and self._turn_open:
            self._try_lockstep()

    def _sync_blocks(self, now: float) -> bool:
        """True while the next period needs an answer of a planner that has not come;
        after ``replan_sync_timeout`` that planner is given up on (logged once)."""
        followers = [None if k.sensing.input_pending(k.sync) else k.sync for k in self.links]
        next_ns = self.now_ns + self.period_ns
        blocked, given_up = self.replan_wait.blocks(followers, next_ns, self.period_ns, now)
        for link in (self.links[i] for i in given_up):
            self.get_logger().error(
                f'{link.tag}no answer of the planner for the replan check at '
                f'{(link.sync.expected_ns or 0) * 1e-9:.3f} s within '
                f'{self.replan_wait.timeout:g} s: sim time runs on without waiting for the '
                'planner (replans are no longer deterministic)'
            )
            link.sync.stop_following()
        return blocked

    def _on_mission_status(self, link: VehicleLink, msg: DiagnosticStatus) -> None:
        status = parse_status(msg)
        if status is None or not status.terminal:
            return
        if not self.verdicts.verdict(link.index, status.phase):
            return
        reason = f' ({status.reason})' if status.reason else ''
        log = self.get_logger()
        at = f't = {self.now_ns * 1e-9:.3f} s'
        if self.fleet is None:
            log.info(f'mission {status.phase}: sim time holds at {at}' + reason)
        else:
            log.info(f'{link.tag}mission {status.phase} at {at}' + reason)
            if self.held is None:
                return  # the others fly on (a vehicle that reached hovers)
            log.info(
                f'fleet mission {self.held} (every vehicle has its verdict): sim time holds '
                f'at {at}'
            )
        self._on_status_tick()  # the counts of the flight, before the graph is stopped

    @property
    def held(self) -> str | None:
        """Why sim time holds (the mission's verdict), None while flying."""
        return self.verdicts.held

    @property
    def timeouts(self) -> int:
        """Lockstep periods integrated without every command (the last ones held)."""
        return self.turn.timeouts

    def _may_advance(self) -> bool:
        """False while the start gate is closed or after the mission's verdict."""
        if self.held is not None:
            return False
        if not self.gate.open:
            if not self.gate.check():
                return False
            # Open now: t_0 once more, for the subscribers that just matched (so a bag
            # holds the flight from t = 0; the controller has answered t_0 already, or
            # answers this one), and the pacing starts now.
            self._wall_published = time.monotonic()
            self.pacer.restart(self._wall_published, self.now_ns)
            self._publish_state()
        return True

    @property
    def _turn_open(self) -> bool:
        """Lockstep: the flight started, or the period awaits no command."""
        return self.turn.started or self.turn.all_answered

    # -- timers ---------------------------------------------------------------------------
    def _on_lockstep_tick(self) -> None:
        now = time.monotonic()
        if self.held is not None:
            return
        if not self._may_advance() or not self._turn_open:
            # Waiting at t_0 (for the gate, or the first command): keep t_0 on the wire
            # for late subscribers and for a controller that just got its plan.
            if now - self._wall_republished >= STARTUP_REPUBLISH:
                self._wall_republished = now
                self._publish_state()
            return
        self._try_lockstep()

    def _try_lockstep(self) -> None:
        # On through the periods that await no command (no odometry handed out).
        while self._lockstep_step() and self.turn.all_answered:
            pass

    def _lockstep_step(self) -> bool:
        """Integrate the period when it is due; True when it was."""
        if not self._may_advance():
            return False
        now = time.monotonic()
        timeouts = self.turn.timeouts
        if not self.turn.due(now - self._wall_published):
            return False
        if self.turn.timeouts == 1 and timeouts == 0:
            missing = ', '.join(self.turn.missing)
            self.get_logger().warning(
                f'no command{f" of {missing}" if self.fleet else ""} for t = '
                f'{self.now_ns * 1e-9:.3f} s within {self.timeout:g} s: holding the last '
                'command (further timeouts counted)'
            )
        if self._sync_blocks(now):
            return False
        if self.rtf > 0.0 and not self.pacer.due(now, self.now_ns):
            return False
        self.turn.advanced()
        self._advance_period()
        self._wall_published = time.monotonic()
        return True

    def _on_paced_tick(self) -> None:
        if not self._may_advance():
            return
        for _ in range(MAX_CATCH_UP):
            if not self.pacer.due(time.monotonic(), self.now_ns):
                return
            self._advance_period()

    def _on_fast_tick(self) -> None:
        if not self._may_advance():
            return
        deadline = time.monotonic() + FAST_BATCH
        while time.monotonic() < deadline and self.context.ok():
            self._advance_period()

    # -- publishing -----------------------------------------------------------------------
    def _sense(self) -> None:
        """Each vehicle's odometry of the period now, once (republished as it is)."""
        for link, s in zip(self.links, self.vehicles.vectors, strict=True):
            link.sensing.sense(self.now_ns, s)
        self.turn.expect([link.sensing.handed for link in self.links])

    def _publish_state(self) -> None:
        stamp_ns = self.now_ns
        stamp_time(stamp_ns, self._clock.clock)
        self.pub_clock.publish(self._clock)
        if self.pub_wind is not None:
            wind = self.gusts.last if self.gusts is not None else self.air.wind
            stamp_time(stamp_ns, self._wind.header.stamp)
            self._wind.vector.x, self._wind.vector.y, self._wind.vector.z = wind
            self.pub_wind.publish(self._wind)
        vectors = self.vehicles.vectors
        for link in self.links:
            if link.pub_truth is not None:
                link.pub_truth.publish(link.sensing.truth)
            if link.sensing.handed:
                link.pub_odom.publish(link.odom)
        # A stamp once only: lockstep republishes t_0 while it waits, and tf2 listeners
        # warn about (and drop) a transform repeated with the same stamp.
        if self.pub_tf is not None and stamp_ns != self._tf_stamp_ns:
            self._tf_stamp_ns = stamp_ns
            for transform, s in zip(self._body_tfs, vectors, strict=True):
                fill_body_transform(transform, stamp_ns, s)
            self.pub_tf.publish(self._tf)
        # The first period of each rotor-speeds period, and t_0 each time it goes out.
        slot = stamp_ns // self.rotor_speeds_period_ns
        if slot == self._rotor_speeds_slot and stamp_ns != 0:
            return
        self._rotor_speeds_slot = slot
        for link, s in zip(self.links, vectors, strict=True):
            stamp_time(stamp_ns, link.rotors.header.stamp)
            link.rotors.velocity = s[13:17]
            link.pub_rotors.publish(link.rotors)
        if self.scans is not None:
            self.scans.publish(stamp_ns, vectors)

    def _publish_status(self, link: VehicleLink) -> None:
        contact = self._contact(link)
        link.status_counts = counts = link.command_counts()
        if contact is not None:
            status = contact.to_status(*counts)
        else:
            status = status_record(self.now_ns * 1e-9, self._vector(link)[0:3], *counts)
        link.pub_status.publish(String(data=encode_status(status)))

    def _publish_world(self) -> None:
        msg = obstacle_markers(self.world.obstacles, self.world.height, self.now_ns)
        self.pub_world.publish(msg)
        if self.fleet_markers is not None and self.world.has_moving_obstacles:
            self.fleet_markers.set_world(msg.markers)  # the same markers, in every world

    def _publish_vehicle_worlds(self) -> None:
        """A fleet's ``<name>/world/obstacles``: every period, before the clock and the
        odometry of the same stamp (the other vehicles always move)."""
        if self.fleet_markers is None:
            return
        self.fleet_markers.update(self.now_ns, self.fleet.vectors)
        worlds = self.fleet_markers.serialized()  # bytes: rclpy converts no Marker
        for pub, world in zip(self.pub_vehicle_worlds, worlds, strict=True):
            pub.publish(world)

    def destroy_node(self) -> None:
        log = self.get_logger()
        for link in self.links:
            if link.sync is not None:
                log.info(
                    f'{link.tag}replan sync: {link.sync.taken} answers of the planner taken, '
                    f'{link.sync.ignored} ignored, {link.answers.refused} refused'
                )
        timeouts = self.timeouts
        for link in self.links:
            if link.rejected or link.saturated or link.future or timeouts or link.stale:
                log.info(
                    f'{link.tag}{link.rejected} rotor commands rejected, {link.saturated} '
                    f'beyond the rotor limits (clipped), {link.future} stamped ahead ignored, '
                    f'{timeouts} lockstep timeouts, {link.stale} late commands ignored'
                )
        super().destroy_node()


def parse_start_gate(
    spec: str, namespace: str = '/', vehicles: Sequence[str] = ()
) -> list[tuple[str, str]]:
    """The start gate's (node, topic) pairs (:func:`quad_sim.start_gate.gate_pairs`);
    raises ParameterError naming a malformed entry."""
    try:
        return gate_pairs(spec, namespace, vehicles)
    except ValueError as err:
        raise ParameterError(str(err)) from None


__all__ = [
    'PARAMS',
    'TF_UNAVAILABLE',
    'SimNode',
    'fill_body_transform',
    'fill_odometry',
    'fleet_phase',
    'identity_transform',
    'main',
    'parse_start_gate',
]


def main(argv: list[str] | None = None) -> int:
    return run_node(SimNode, 'quad_sim_node', SUMMARY, PARAMS, argv, node_name=NODE_NAME)


if __name__ == '__main__':
    raise SystemExit(main())
