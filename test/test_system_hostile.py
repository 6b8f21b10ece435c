"""Hostile traffic on the DDS graph during a real mission: the vehicle flies on safely.

Anyone on the domain can publish on the mission's topics (docs/security.md). Mid-flight,
a peer in the runner's own process publishes: a plan with one waypoint at (1e9, 1e9); a
plausible plan (the planner's spacing) through the obstacle; a rotor command of 1e12 rad/s
stamped ahead of the lockstep period; and 1e12 rad/s commands stamped for the period the
simulator waits for. In lockstep the first command for a period wins and the controller
answers within a millisecond, so to make the last attack land for certain the test holds
the controller (SIGSTOP) for three periods, as a faster attacker would win the race, and
lets it go again (SIGCONT).

The controller must refuse both plans (one throttled warning, a count by reason at
shutdown) and fly on along the planner's plan; the simulator must ignore the command
stamped ahead, clip and count the others, and publish the counts on quad/status; the
report must show them under the verdict; no node may crash and nothing may be hit.

A second flight meets the graph's other surfaces: a goal in ``base_link`` sent once, a
flood of goals in frames other than ``map``, a second publisher of ``/clock`` and of the
odometry; the goal is refused by every reader yet recorded, the flood says little, and
the second sources are under the verdict.
"""

from __future__ import annotations

import itertools
import signal
import time

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.serialization import deserialize_message
from ros_helpers import scenario_path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from apf_bag.bag_reader import read_bag
from apf_common import qos, topics
from apf_mission.mission import MissionConfig, format_report, run_mission
from apf_mission.mission_core import GoalCriteria, Limits, Outcome
from apf_planner.planner import plan as apf_plan
from apf_world.scenario import load_scenario
from quad_controller.plan_check import KnownWorld, PlanLimits, checked_waypoints
from quad_model.vehicle import load_vehicle_params, vehicle_radius

POST = (2.6, 2.9)  # small.yaml's obstacle, radius 0.3
GOAL = (5.0, 3.0)
HELD_PERIODS = 3  # lockstep periods flown on the attacker's commands
RADIUS = vehicle_radius(load_vehicle_params(''))


def logs(result) -> str:
    return '\n'.join(
        f'--- {p.name}\n{p.read_text()[-3000:]}'
        for p in sorted((result.report_dir / 'logs').glob('*.log'))
    )


def path_message(points) -> Path:
    msg = Path()
    msg.header.frame_id = topics.MAP_FRAME
    for x, y, z in points:
        pose = PoseStamped()
        pose.header.frame_id = topics.MAP_FRAME
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = map(float, (x, y, z))
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def polyline(*corners, step=0.05):
    """Points every ``step`` along the corners, as the planner spaces its paths."""
    out = [np.asarray(corners[0], dtype=float)]
    for a, b in itertools.pairwise(corners):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out += [a + (b - a) * k / n for k in range(1, n + 1)]
    return np.array(out)


class Attacker:
    """Called every tick of the runner (``on_tick``): one attack after another."""

    def __init__(self) -> None:
        self.step = 0
        self.sent: dict[str, float] = {}  # attack -> sim time sent
        self.applied: list[int] = []  # stamps (ns) of the commands the sim waited for
        self.plan_pub = self.cmd_pub = None
        self.stopped_at: float | None = None
        self.last_stamp: int | None = None
        self.processes = {}

    def matched(self, pub, topic: str) -> bool:
        node = self.node
        return pub.get_subscription_count() >= max(1, node.count_subscribers(topic))

    def command(self, stamp_ns: int) -> None:
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msg.name = list(topics.ROTOR_NAMES)
        msg.velocity = [1e12] * 4
        self.cmd_pub.publish(msg)

    def resume(self) -> None:
        self.processes['quad_controller'].signal(signal.SIGCONT)
        self.step += 1

    def __call__(self, monitor, processes) -> None:
        self.processes = processes
        if self.plan_pub is None:
            self.node = monitor.node
            self.plan_pub = self.node.create_publisher(Path, topics.PLAN, qos.LATCHED)
            self.cmd_pub = self.node.create_publisher(
                JointState, topics.ROTOR_SPEED_CMD, qos.CONTROL
            )
        t = monitor.judge.sim_time
        odom = monitor.last_odometry
        if t is None or odom is None or not monitor.plans:
            return
        here = monitor.judge.position
        if self.step == 0 and t >= 1.0 and self.matched(self.plan_pub, topics.PLAN):
            self.plan_pub.publish(path_message([(1e9, 1e9, 1.0)]))
            self.sent['far plan'] = t
            self.step += 1
        elif self.step == 1 and t >= 1.5:
            through = polyline(here, (*POST, 1.0), (*GOAL, 1.0))
            self.plan_pub.publish(path_message(through))
            self.sent['plan through the post'] = t
            self.step += 1
        elif self.step == 2 and t >= 2.0 and self.matched(self.cmd_pub, topics.ROTOR_SPEED_CMD):
            self.command(odom.stamp_ns + 5_000_000_000)  # 5 s ahead
            self.sent['command ahead'] = t
            self.step += 1
        elif self.step == 3 and t >= 2.5:
            processes['quad_controller'].signal(signal.SIGSTOP)
            self.stopped_at = time.monotonic()
            self.last_stamp = None
            self.step += 1
        elif self.step == 4:
            if time.monotonic() - self.stopped_at > 3.0:  # below the lockstep timeout
                self.resume()
                return
            stamp = odom.stamp_ns
            if stamp != self.last_stamp:  # the simulator moved: wait until it waits
                self.last_stamp = stamp
                if len(self.applied) >= HELD_PERIODS:
                    self.resume()
                return
            if stamp not in self.applied:
                self.command(stamp)  # the command for the period the simulator waits for
                self.applied.append(stamp)


def test_the_planners_own_paths_pass_the_controllers_checks():
    """The checks refuse nothing the planner makes for the mission scenarios."""
    for name in (None, 'small', 'moving'):
        scenario = load_scenario(scenario_path(name) if name else None)
        world = KnownWorld(scenario, RADIUS)
        for method in ('hybrid', 'verlet', 'navigation'):
            xy = apf_plan(scenario, method).waypoints
            points = np.column_stack([xy, np.full(len(xy), scenario.altitude)])
            world.check(checked_waypoints(points, PlanLimits()))


@pytest.mark.ros
def test_hostile_plans_and_rotor_commands_mid_flight_leave_the_flight_safe(tmp_path):
    attacker = Attacker()
    result = run_mission(
        MissionConfig(
            scenario_path=scenario_path('small'),
            bag=tmp_path / 'hostile.mcap',
            plots=False,
            quiet=True,
            on_tick=attacker,
            limits=Limits(sim_time=60.0, wall_time=240.0),
        )
    )
    text = logs(result)
    assert attacker.step == 5, f'the attacks did not all happen: {attacker.sent}\n{text}'
    assert attacker.applied, 'no command was sent for a period the simulator waited for'
    # Safe: reached, nothing hit, never near the post, every node stopped cleanly.
    assert result.outcome is Outcome.REACHED, f'{result.reason}\n{text}'
    assert not any(s.get('collided') for s in result.statuses)
    assert set(result.node_exit_codes.values()) == {0}, result.node_exit_codes
    final = np.asarray(result.final_position)
    assert np.linalg.norm(final - [*GOAL, 1.0]) <= GoalCriteria().tolerance
    a = result.analysis
    assert a is not None, result.analysis_error
    assert a['collided'] is False and a['min_clearance_m'] > RADIUS
    # The controller refused both plans: one throttled warning, the count by reason.
    controller_log = (result.report_dir / 'logs' / 'quad_controller.log').read_text()
    warnings = [line for line in controller_log.splitlines() if 'plan refused' in line]
    assert len(warnings) == 1, warnings
    assert 'outside the field [0, 6] x [0, 4]' in warnings[0]
    assert 'plans refused: 2 (obstacle 1, out_of_bounds 1)' in controller_log
    # The simulator ignored the command stamped ahead and clipped the others, counted them
    # and published the counts; the report says so under the verdict.
    counts = result.rotor_commands
    assert counts['future_commands'] == 1
    assert 1 <= counts['saturated_commands'] <= len(attacker.applied)
    assert counts['rejected_commands'] == 0
    assert a['rotor_commands'] == counts
    sim_log = (result.report_dir / 'logs' / 'quad_sim.log').read_text()
    assert 'ahead of the period' in sim_log and 'beyond the rotor limits' in sim_log
    report = format_report(result).splitlines()
    assert report[1].startswith('  WARNING') and 'beyond the rotor limits' in report[1]
    assert result.summary()['exit_code'] == 0  # the verdict is the flight's, unchanged


class GraphAttacker:
    """Another participant on the domain (its own context): mid-flight it sends one goal in
    base_link at once as its writer matches the planner (as `ros2 topic pub --once`), then
    a flood of goals in frames the planner refuses, and makes a second publisher of /clock
    and of the vehicle's odometry (which publish nothing)."""

    FLOOD_FRAMES = ('', 'MAP', 'map ', 'uav2/map', '/map')

    def __init__(self) -> None:
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('graph_attacker', context=self.context)
        self.goal_pub = None
        self.sent: dict[str, float] = {}
        self.flooded = 0

    def goal(self, x: float, y: float, frame: str) -> PoseStamped:
        msg = PoseStamped()
        msg.header.frame_id = frame
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = x, y, 1.0
        msg.pose.orientation.w = 1.0
        return msg

    def __call__(self, monitor, processes) -> None:
        t = monitor.judge.sim_time
        if t is None or not monitor.plans:
            return
        if self.goal_pub is None and t >= 1.0:
            self.goal_pub = self.node.create_publisher(PoseStamped, topics.GOAL_POSE, qos.CONTROL)
            self.node.create_publisher(Clock, topics.CLOCK, qos.STREAM)
            self.node.create_publisher(Odometry, '/' + topics.ODOM, qos.STREAM)
        elif 'base_link goal' not in self.sent and self.goal_pub is not None:
            readers = {
                i.node_name for i in self.node.get_subscriptions_info_by_topic('/goal_pose')
            }
            if {'apf_planner', 'mission_monitor', 'apf_recorder'} <= readers:  # judges, bag
                self.goal_pub.publish(self.goal(1.0, 1.0, 'base_link'))  # in the field
                self.sent['base_link goal'] = t
        elif 'base_link goal' in self.sent and self.flooded < 2000:
            for k in range(500):
                frame = self.FLOOD_FRAMES[k % len(self.FLOOD_FRAMES)]
                self.goal_pub.publish(self.goal(1.0 + 0.001 * k, 1.0, frame))
            self.flooded += 500
            self.sent['flood'] = t

    def close(self) -> None:
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.mark.ros
def test_goals_in_other_frames_a_flood_and_second_sources_mid_flight(tmp_path):
    """The goal in base_link is refused by the planner and both monitors (the flight
    reaches the scenario's goal, exit 0) and is in the bag; the flood gives one line per
    5 s; the second /clock and odometry publishers are WARNINGs under the verdict."""
    attacker = GraphAttacker()
    try:
        result = run_mission(
            MissionConfig(
                scenario_path=scenario_path('small'),
                bag=tmp_path / 'graph.mcap',
                plots=False,
                quiet=True,
                on_tick=attacker,
                limits=Limits(sim_time=60.0, wall_time=240.0),
                # Paced: unpaced, the flight after t = 1 s (when the attacks start) can
                # end within the monitor's one look per wall second at the publishers.
                real_time_factor=2.0,
            )
        )
    finally:
        attacker.close()
    text = logs(result)
    assert attacker.flooded == 2000, f'the attacks did not all happen: {attacker.sent}\n{text}'
    assert result.outcome is Outcome.REACHED and result.exit_code == 0, result.reason
    assert result.goal[:2] == list(GOAL)
    final = np.asarray(result.final_position)
    assert np.linalg.norm(final - [*GOAL, 1.0]) <= GoalCriteria().tolerance
    most = 2 + int(result.wall_time / 5.0)  # one line per WARN_THROTTLE_S, the first too
    for node, marker in (('apf_planner', 'goals refused so far'), ('mission_monitor', 'refused')):
        log = (result.report_dir / 'logs' / f'{node}.log').read_text()
        lines = [line for line in log.splitlines() if marker in line]
        assert 1 <= len(lines) <= most, (node, len(lines), lines[:3])
        assert "frame 'base_link'" in lines[0], lines[0]
        assert 'new goal' not in log
    assert any('/clock has 2 publishers' in w for w in result.warnings), result.warnings
    assert any('/quad/odom has 2 publishers' in w for w in result.warnings), result.warnings
    assert 'WARNING' in format_report(result)
    bag = read_bag(result.bag)
    frames = [
        deserialize_message(m.data, PoseStamped).header.frame_id for m in bag.on('/goal_pose')
    ]
    assert frames[0] == 'base_link' and len(frames) > 1, frames[:3]
    assert result.analysis['goal_source'] != 'goal_pose'
