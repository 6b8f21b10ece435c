"""mission_monitor_node: the mission's judge on the graph; publishes ``mission/status``.

The same judge as ``apf_mission``'s (:class:`apf_mission.mission_core.MissionJudge`: at
the goal and slow for long enough, a collision reported by the simulator, a sim-time or
wall-clock limit), as a node, so that a launch file, ``ros2 run`` and ``apf_mission`` fly
the same graph (docs/mission.md). It publishes the phase latched on ``mission/status``
(``diagnostic_msgs/DiagnosticStatus``, contract in docs/interfaces.md): ``waiting`` until
sim time moves, ``flying``, then the verdict, ``reached``, ``collided``, ``timed_out``, or
``failed`` when sim time stops advancing while flying (for ``stall_limit`` wall seconds:
the simulator died or hangs). At the verdict it logs it (one line,
:func:`apf_common.contracts.mission_status.verdict_line`, which a launch file reads) on
/rosout; the simulator, which listens, holds its clock, and the node exits
(``exit_on_verdict``) with ``apf_mission``'s status for it: 0 reached, 1 collided or
timed out, 3 failed.
"""

from __future__ import annotations

import math
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import String

from apf_common import qos, topics
from apf_common.contracts import mission_status as ms
from apf_common.contracts import sim_status
from apf_common.contracts.odometry_cdr import read_odometry_or_warn
from apf_common.node_main import WARN_THROTTLE_S, run_node
from apf_common.params import ParameterError, ParamSpec, declare_parameters
from apf_common.time_sources import BackwardsStamps, extra_publishers
from apf_mission.mission_core import GoalCriteria, Limits, MissionJudge, Outcome
from apf_world.goals import goal_refusal
from apf_world.odometry import true_state_topic
from apf_world.scenario import ScenarioError, load_vehicle_scenario

NODE_NAME = 'mission_monitor'
SUMMARY = 'Judges the mission (at the goal, collided, timed out); publishes mission/status.'

TICK = 0.1  # wall s between looks at the wall-clock limit
SOURCES_EVERY = 10  # ticks between looks at the publishers of /clock and quad/odom
EXIT_GRACE = 0.5  # wall s between the verdict and the exit, for the status to go out

PARAMS = (
    ParamSpec('scenario_file', '', 'scenario YAML (the goal); empty: the paper scenario'),
    ParamSpec(
        'goal_tolerance',
        0.25,
        'reached within this 3-D distance of the goal (at the scenario altitude)',
        min=0.001,
        max=100.0,
        unit='m',
    ),
    ParamSpec(
        'hold_speed', 0.1, 'reached only slower than this', min=0.001, max=100.0, unit='m/s'
    ),
    ParamSpec(
        'hold_time', 1.0, 'reached after this long near the goal', min=0.0, max=600.0, unit='s'
    ),
    ParamSpec(
        'sim_time_limit',
        120.0,
        'timed out after this much sim time of flight',
        min=0.1,
        max=1e6,
        unit='s',
    ),
    ParamSpec(
        'wall_time_limit',
        900.0,
        'timed out after this much wall time since the flight began',
        min=0.1,
        max=1e6,
        unit='s',
    ),
    ParamSpec(
        'status_period',
        1.0,
        'wall time between status messages while flying (a change of phase: at once)',
        min=0.05,
        max=60.0,
        unit='s',
    ),
    ParamSpec(
        'stall_limit',
        Limits().stall,
        'failed when sim time stands still this long (wall) while flying',
        min=0.1,
        max=1e6,
        unit='s',
    ),
    ParamSpec('exit_on_verdict', True, 'exit after the verdict (0 reached, 1 not, 3 failed)'),
)

PHASE_OF = {
    Outcome.REACHED: ms.REACHED,
    Outcome.COLLIDED: ms.COLLIDED,
    Outcome.TIMEOUT: ms.TIMED_OUT,
    Outcome.NODE_FAILED: ms.FAILED,
}


class MonitorNode(Node):
    """``**node_options`` go to :class:`rclpy.node.Node` (tests pass a context, overrides)."""

    def __init__(self, **node_options: Any) -> None:
        super().__init__(NODE_NAME, **node_options)
        p = declare_parameters(self, PARAMS)
        self.params = p
        try:
            # A fleet's monitor judges the vehicle of its namespace.
            scenario = load_vehicle_scenario(p['scenario_file'] or None, self.get_namespace())
        except ScenarioError as err:
            raise ParameterError(f'parameter scenario_file: {err}') from None
        self.scenario = scenario
        criteria = GoalCriteria(p['goal_tolerance'], p['hold_speed'], p['hold_time'])
        criteria = criteria.in_gusts(scenario.air.gusty)  # gusts: the hold's mean speed
        # Start-up is the launcher's to watch (apf_mission does; by hand the nodes may come
        # in any order); a stall counts once sim time moved (the start gate holds t_0).
        limits = Limits(
            p['sim_time_limit'],
            p['wall_time_limit'],
            startup=math.inf,
            stall=p['stall_limit'],
            stall_from_start=False,
        )
        goal = [float(scenario.goal[0]), float(scenario.goal[1]), float(scenario.altitude)]
        self.judge = MissionJudge(goal, criteria, limits)
        self.phase = ms.WAITING
        self.reason = 'waiting for sim time to start'
        self.flight_start: float | None = None  # sim s of the first odometry
        self._flying_since: float | None = None  # wall s when sim time first moved
        self._verdict_wall: float | None = None
        self._outcome: Outcome | None = None
        self._last_status = -math.inf
        self.exit_code: int | None = None  # set: the node's main loop ends (run_node)
        self.vehicle = self.get_namespace()
        self.goals_taken = 0
        self.goals_refused = 0
        self.pub = self.create_publisher(DiagnosticStatus, topics.MISSION_STATUS, qos.LATCHED)
        self._msg = DiagnosticStatus(name=ms.NAME, hardware_id=self.vehicle)
        # Every odometry message, in order: the verdict's time is then the stamp the hover
        # rule holds at, whatever the load (with only the newest, a busy machine skips
        # samples and moves the verdict; so would the bag's end and its analysis).
        # Raw: the stamp, position and speed read from the bytes
        # (apf_common.contracts.odometry_cdr).
        # The true state: beside a sensor's quad/odom, quad/odom_truth (docs/mission.md).
        self.odom_topic = true_state_topic(scenario.odometry)
        self.create_subscription(Odometry, self.odom_topic, self._on_odom, qos.STREAM, raw=True)
        self.create_subscription(String, topics.SIM_STATUS, self._on_sim_status, qos.LATCHED)
        self.create_subscription(PoseStamped, topics.GOAL_POSE, self._on_goal, qos.CONTROL)
        # A second source of sim time or odometry: logged when first seen (sources_seen).
        self.backwards = BackwardsStamps(self.resolve_topic_name(self.odom_topic))
        self.sources_seen: dict[str, str] = {}
        self._ticks = 0
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(TICK, self._on_tick, clock=steady)
        self.publish_status()
        self.get_logger().info(
            f'mission monitor up: scenario {scenario.name}, goal ({goal[0]:.2f}, {goal[1]:.2f}, '
            f'{goal[2]:.2f}), reached within {criteria.tolerance:g} m for {criteria.hold_time:g} s'
        )

    # -- inputs ---------------------------------------------------------------------------
    def _wall(self) -> float:
        return time.monotonic()

    def _on_odom(self, msg: bytes | Odometry) -> None:
        odometry = read_odometry_or_warn(msg, self.get_logger(), self.odom_topic, WARN_THROTTLE_S)
        if odometry is None:
            return
        t = odometry.stamp
        vx, vy, vz = odometry.linear
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)  # body frame: same norm
        if self.backwards.update(t):
            self.get_logger().warning(
                f'{self.backwards.note()}; the verdict may judge it',
                throttle_duration_sec=WARN_THROTTLE_S,
            )
        if self.flight_start is None:
            self.flight_start = t
        flying = self.phase == ms.WAITING and t > self.flight_start
        if flying:
            self._flying_since = self._wall()
        self.judge.on_odometry(t, odometry.position, speed, self._flight_wall())
        if flying:
            self._set_phase(ms.FLYING, 'sim time is running')
        self._judge()

    def _flight_wall(self) -> float:
        """Wall s since sim time first moved (the wall-clock limit and the stall count from
        there); 0 before."""
        return 0.0 if self._flying_since is None else self._wall() - self._flying_since

    def _on_sim_status(self, msg: String) -> None:
        status = sim_status.decode(msg.data)
        if status is not None:
            self.judge.on_status(status)
            self._judge()

    def _on_goal(self, msg: PoseStamped) -> None:
        """A new goal, taken by the planner's rule (:func:`apf_world.goals.goal_refusal`):
        the goal judged is the goal flown to. Anyone may publish goal_pose: one line per
        WARN_THROTTLE_S either way, with the count so far."""
        x, y = msg.pose.position.x, msg.pose.position.y
        reason = goal_refusal(msg.header.frame_id, x, y, self.scenario)
        log = self.get_logger()
        if reason is not None:  # the planner refuses it too: keep the old goal
            self.goals_refused += 1
            log.warning(
                f'{reason}: not a goal for the mission ({self.goals_refused} refused so far)',
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            return
        self.goals_taken += 1
        self.judge.set_goal((x, y))
        log.info(
            f'new goal ({x:.2f}, {y:.2f}) ({self.goals_taken} taken so far)',
            throttle_duration_sec=WARN_THROTTLE_S,
        )
        self.publish_status()

    def check_sources(self) -> None:
        """Log a second publisher of /clock or of the vehicle's odometry, once per topic
        when first seen (and a changed one throttled: publishers come and go at will)."""
        for topic in (topics.CLOCK, self.odom_topic):
            line = extra_publishers(self, topic)
            if line is None or self.sources_seen.get(topic) == line:
                continue
            first = topic not in self.sources_seen
            self.sources_seen[topic] = line
            text = f'{line}; the verdict may judge it'
            if first:
                self.get_logger().warning(text)
            else:
                self.get_logger().warning(text, throttle_duration_sec=WARN_THROTTLE_S)

    def _on_tick(self) -> None:
        now = self._wall()
        self._ticks += 1
        if self._ticks % SOURCES_EVERY == 0:
            self.check_sources()
        if self._verdict_wall is not None:
            if self.params['exit_on_verdict'] and now - self._verdict_wall >= EXIT_GRACE:
                self.exit_code = self._outcome.exit_code
            return
        self._judge()
        if self.phase == ms.FLYING and now - self._last_status >= self.params['status_period']:
            self.publish_status()

    # -- the verdict ------------------------------------------------------------------------
    def _judge(self) -> None:
        if self._verdict_wall is not None:
            return
        verdict = self.judge.verdict(self._flight_wall())
        if verdict is None:
            return
        phase = PHASE_OF[verdict.outcome]
        self._verdict_wall = self._wall()
        self._outcome = verdict.outcome
        self._set_phase(phase, verdict.reason)
        log = self.get_logger()
        text = ms.verdict_line(phase, verdict.reason)
        if phase == ms.REACHED:
            log.info(text)
        elif phase in (ms.COLLIDED, ms.FAILED):
            log.error(text)
        else:
            log.warning(text)

    def _set_phase(self, phase: str, reason: str) -> None:
        self.phase, self.reason = phase, reason
        self.publish_status()

    def status(self) -> ms.MissionStatus:
        judge = self.judge
        verdict = judge.verdict(0.0) if self._verdict_wall is not None else None
        return ms.MissionStatus(
            phase=self.phase,
            reason=self.reason,
            goal=tuple(float(v) for v in judge.goal),
            distance_to_goal_m=judge.distance_to_goal(),
            sim_time_s=judge.sim_time,
            flight_start_s=self.flight_start,
            verdict_time_s=None if verdict is None else verdict.sim_time,
            vehicle=self.vehicle,
        )

    def publish_status(self) -> None:
        fields = ms.status_fields(self.status())
        msg = self._msg
        msg.level = bytes([fields['level']])
        msg.message = fields['message']
        msg.values = [KeyValue(key=k, value=v) for k, v in fields['values']]
        self.pub.publish(msg)
        self._last_status = self._wall()


def main(argv: list[str] | None = None) -> int:
    return run_node(
        MonitorNode, 'mission_monitor_node', SUMMARY, PARAMS, argv, node_name=NODE_NAME
    )


if __name__ == '__main__':
    raise SystemExit(main())
