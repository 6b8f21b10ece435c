"""(5) When the simulator's odometry stops, the controller's failsafe engages; it clears again.

The real controller process runs on sim time. The test plays the simulator: it publishes
/clock and quad/odom period by period and waits for each command, as the lockstep sim
does. Then odometry stops while /clock goes on (the controller's stale-odometry check is a
sim-time timer: with no clock there is no time for odometry to be late in). The controller
must then command every rotor at the hover speed of eq. 8 (m g of thrust, no moment), never
a NaN, log the failsafe, and fly on when odometry comes back.
"""

import math

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from ros_helpers import RosProbe, start, stop
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from apf_common import qos, topics
from quad_model.vehicle import load_vehicle_params

PERIOD_NS = 10_000_000  # 10 ms, the sim's default odometry period
ODOM_TIMEOUT = 0.1


@pytest.fixture
def probe():
    probe = RosProbe('failsafe_probe')
    yield probe
    probe.close()


def stamp(ns: int, msg) -> None:
    msg.sec, msg.nanosec = divmod(ns, 1_000_000_000)


def test_controller_failsafe_engages_on_stale_odometry_and_clears(probe):
    node = probe.node
    commands: list[tuple[int, list[float]]] = []

    def on_command(msg: JointState) -> None:
        commands.append(
            (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, list(msg.velocity))
        )

    node.create_subscription(JointState, topics.ROTOR_SPEED_CMD, on_command, qos.CONTROL)
    pub_clock = node.create_publisher(Clock, topics.CLOCK, qos.CONTROL)
    pub_odom = node.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
    pub_plan = node.create_publisher(Path, topics.PLAN, qos.LATCHED)

    plan = Path()
    plan.header.frame_id = topics.MAP_FRAME
    for x in (1.0, 2.0, 3.0):
        pose = PoseStamped()
        pose.header.frame_id = topics.MAP_FRAME
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, 1.0, 1.0
        pose.pose.orientation.w = 1.0
        plan.poses.append(pose)
    pub_plan.publish(plan)

    proc = start(
        'quad_controller_node', '-p', 'use_sim_time:=true', '-p', f'odom_timeout:={ODOM_TIMEOUT}'
    )
    try:
        assert probe.spin_until(
            lambda: (
                node.count_subscribers(topics.ODOM) >= 1
                and node.count_publishers(topics.ROTOR_SPEED_CMD) >= 1
            ),
            60.0,
        )
        clock, odom = Clock(), Odometry()
        odom.header.frame_id = topics.ODOM_FRAME
        odom.child_frame_id = topics.BODY_FRAME
        odom.pose.pose.position.x, odom.pose.pose.position.y = 1.0, 1.0
        odom.pose.pose.position.z = 1.0
        odom.pose.pose.orientation.w = 1.0

        def step(ns: int, with_odom: bool) -> None:
            stamp(ns, clock.clock)
            pub_clock.publish(clock)
            if with_odom:
                stamp(ns, odom.header.stamp)
                pub_odom.publish(odom)

        # 1. Lockstep flight on good odometry: one command per period, stamped like it.
        ns = 0
        # The controller needs the plan and a clock first: repeat t_0 until it answers.
        assert probe.spin_until(lambda: (step(0, True), bool(commands))[1], 60.0), (
            'no command for t = 0'
        )
        for _ in range(50):
            ns += PERIOD_NS
            step(ns, True)
            assert probe.spin_until(lambda n=ns: any(c[0] == n for c in commands), 10.0), (
                f'no command for t = {ns * 1e-9:.2f} s'
            )
        last_odom_ns = ns
        flying = [c for c in commands if c[0] <= last_odom_ns]
        hover = load_vehicle_params('').hover_rotor_speed
        assert all(np.all(np.isfinite(v)) and len(v) == 4 for _, v in flying)
        assert any(abs(w - hover) > 1e-3 for _, v in flying for w in v), (
            'the tracking commands should differ from open-loop hover'
        )

        # 2. Odometry stops; sim time goes on for 0.5 s.
        before = len(commands)
        for _ in range(50):
            ns += PERIOD_NS
            step(ns, False)
            probe.spin_until(lambda: False, 0.005)
        assert probe.spin_until(
            lambda: any(c[0] > last_odom_ns + ODOM_TIMEOUT * 1e9 for c in commands[before:]),
            10.0,
        ), 'no failsafe command after the odometry stopped'
        late = [c for c in commands[before:] if c[0] > last_odom_ns + ODOM_TIMEOUT * 1e9]
        for _, speeds in late:
            assert all(math.isfinite(w) for w in speeds)
            assert speeds == pytest.approx([hover] * 4, abs=1e-9)
        early = [c for c in commands[before:] if c[0] < last_odom_ns + ODOM_TIMEOUT * 1e9 - 1]
        assert not early, 'the failsafe engaged before odom_timeout had passed'

        # 3. Odometry returns: closed-loop commands again, stamped with the odometry.
        resumed_from = ns + PERIOD_NS
        for _ in range(20):
            ns += PERIOD_NS
            step(ns, True)
            assert probe.spin_until(lambda n=ns: any(c[0] == n for c in commands), 10.0)
        after = [v for t, v in commands if t >= resumed_from]
        assert any(abs(w - hover) > 1e-6 for v in after for w in v)
    finally:
        code, output = stop(proc)
    assert code == 0, output
    assert 'failsafe' in output and 'no odometry' in output
    assert 'good again' in output
    assert 'Traceback' not in output
