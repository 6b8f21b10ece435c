"""quad_controller_node in-process: a Path and odometry in, rotor-speed commands out at the
control rate (lockstep: stamped like the odometry), the trajectory and the reference out."""

import math

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory

from apf_common import qos, topics
from apf_common.contracts import evasion
from apf_common.contracts.replan_sync import SyncAnswer
from apf_common.testing import spin_until
from quad_controller.controller_node import ControllerNode
from quad_model.vehicle import VehicleParams

ODOM_PERIOD_NS = 10_000_000  # 100 Hz odometry
CONTROL_RATE = 50.0  # decimated by 2


def make_graph(**params):
    context = Context()
    rclpy.init(context=context)
    controller = ControllerNode(
        context=context,
        parameter_overrides=[
            Parameter('use_sim_time', value=True),
            Parameter('control_rate', value=CONTROL_RATE),
            *(Parameter(name, value=value) for name, value in params.items()),
        ],
    )
    probe = Node('controller_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(controller)
    executor.add_node(probe)
    return context, (controller, probe, executor)


def close_graph(context, nodes):
    controller, probe, executor = nodes
    executor.shutdown()
    probe.destroy_node()
    controller.destroy_node()
    context.try_shutdown()


@pytest.fixture
def graph():
    # These plans lie in no scenario: only the checks that need no world apply.
    context, nodes = make_graph(plan_world_check=False)
    yield nodes
    close_graph(context, nodes)


@pytest.fixture
def paper_graph():
    """The controller checking plans against the paper's scenario (the default)."""
    context, nodes = make_graph()
    yield nodes
    close_graph(context, nodes)


def path_message(points):
    msg = Path()
    msg.header.frame_id = topics.MAP_FRAME
    for x, y, z in points:
        pose = PoseStamped()
        pose.header.frame_id = topics.MAP_FRAME
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, y, z
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def to_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_plan_and_odometry_give_commands_at_the_control_rate(graph):
    controller, probe, executor = graph
    commands, references, trajectories = [], [], []
    probe.create_subscription(JointState, topics.ROTOR_SPEED_CMD, commands.append, qos.CONTROL)
    probe.create_subscription(
        MultiDOFJointTrajectory, topics.REFERENCE, references.append, qos.CONTROL
    )
    probe.create_subscription(
        MultiDOFJointTrajectory, topics.TRAJECTORY, trajectories.append, qos.LATCHED
    )
    pub_clock = probe.create_publisher(Clock, topics.CLOCK, qos.CONTROL)
    pub_odom = probe.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
    pub_plan = probe.create_publisher(Path, topics.PLAN, qos.LATCHED)
    assert spin_until(executor, lambda: pub_odom.get_subscription_count() >= 1)

    odom = Odometry()
    odom.header.frame_id = topics.ODOM_FRAME
    odom.child_frame_id = topics.BODY_FRAME
    odom.pose.pose.position.x, odom.pose.pose.position.y, odom.pose.pose.position.z = (
        1.0,
        1.0,
        1.0,
    )
    odom.pose.pose.orientation.w = 1.0
    clock = Clock()

    def send(ns):
        clock.clock.sec, clock.clock.nanosec = divmod(ns, 1_000_000_000)
        odom.header.stamp = clock.clock
        pub_clock.publish(clock)
        pub_odom.publish(odom)

    # wait_for_plan: odometry alone gives no command.
    send(0)
    spin_until(executor, lambda: False, 0.5)
    assert not commands

    pub_plan.publish(path_message([(1.0, 1.0, 1.0), (3.0, 1.0, 1.0), (3.0, 2.0, 1.0)]))
    assert spin_until(executor, lambda: controller.core.plan is not None)
    sent = []
    for k in range(1, 101):  # 1 s of odometry at 100 Hz
        ns = k * ODOM_PERIOD_NS
        sent.append(ns)
        send(ns)
        # Lockstep: the next odometry only when the controller has taken this one.
        assert spin_until(executor, lambda n=k: controller.odometry_received == n + 1), ns
    sent_by_node = controller.commands_sent
    assert spin_until(executor, lambda: len(commands) == len(references) == sent_by_node)
    assert trajectories
    stamps = [to_ns(c.header.stamp) for c in commands]
    # One command per 1/control_rate of sim time, each stamped with the odometry it answers.
    assert np.all(np.diff(stamps) == round(1e9 / CONTROL_RATE))
    assert set(stamps) <= set(sent) and len(stamps) == 50
    hover = VehicleParams().hover_rotor_speed
    for c in commands:
        assert list(c.name) == ['rotor_1', 'rotor_2', 'rotor_3', 'rotor_4']
        assert len(c.velocity) == 4 and np.all(np.isfinite(c.velocity))
    assert any(abs(w - hover) > 1e-3 for c in commands for w in c.velocity)
    # The reference: one point per command, stamped like it, moving along +x from (1, 1, 1).
    ref = references[-1]
    assert len(ref.points) == 1 and to_ns(ref.header.stamp) == stamps[-1]
    assert 1.0 < ref.points[0].transforms[0].translation.x < 1.5
    assert ref.points[0].velocities[0].linear.x > 0.0
    # The trajectory (RotorS): joint base_link, starts at the first odometry after the plan
    # (where the vehicle was), ends at the last waypoint at rest.
    traj = trajectories[-1]
    assert list(traj.joint_names) == ['base_link']
    assert traj.header.frame_id == 'map'
    first, last = traj.points[0], traj.points[-1]
    assert (first.transforms[0].translation.x, first.transforms[0].translation.y) == (1.0, 1.0)
    assert (last.transforms[0].translation.x, last.transforms[0].translation.y) == \
        pytest.approx((3.0, 2.0))  # fmt: skip
    assert last.velocities[0].linear.x == pytest.approx(0.0, abs=1e-6)
    times = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in traj.points]
    assert np.all(np.diff(times) > 0)

    # A new plan mid-flight: a new trajectory starting now, from the current reference.
    before = references[-1].points[0].transforms[0].translation
    count = len(trajectories)
    pub_plan.publish(path_message([(1.5, 1.0, 1.0), (1.5, 3.0, 1.2)]))
    assert spin_until(executor, lambda: len(trajectories) > count)
    replanned = trajectories[-1]
    assert to_ns(replanned.header.stamp) >= stamps[-1]
    start = replanned.points[0].transforms[0].translation
    assert abs(start.x - before.x) < 0.02 and abs(start.y - before.y) < 0.02
    assert replanned.points[-1].transforms[0].translation.z == pytest.approx(1.2)


def _planned(graph):
    """A plan taken by the controller: (controller, executor, the rotor commands it sends,
    a publisher of odometry to it)."""
    controller, probe, executor = graph
    commands = []
    probe.create_subscription(JointState, topics.ROTOR_SPEED_CMD, commands.append, qos.CONTROL)
    pub_odom = probe.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
    pub_plan = probe.create_publisher(Path, topics.PLAN, qos.LATCHED)
    pub_plan.publish(path_message([(0.0, 0.0, 1.0), (2.0, 0.0, 1.0)]))
    assert spin_until(executor, lambda: controller.core.plan is not None)
    return controller, executor, commands, pub_odom


def test_nan_odometry_gives_the_hover_command(graph):
    controller, executor, commands, pub_odom = _planned(graph)
    odom = Odometry()
    odom.pose.pose.orientation.w = 1.0
    odom.pose.pose.position.x = float('nan')
    pub_odom.publish(odom)
    assert spin_until(executor, lambda: commands)
    hover = VehicleParams().hover_rotor_speed
    assert list(commands[0].velocity) == pytest.approx([hover] * 4, abs=1e-9)
    assert controller.core.in_failsafe


def test_bytes_that_are_not_an_odometry_are_counted_and_never_answered(graph):
    """The controller reads quad/odom from its bytes: a peer that publishes anything else
    on the topic (serialized junk) gets no command out of it, and good odometry after it
    is flown as before."""
    controller, executor, commands, pub_odom = _planned(graph)
    for junk in (b'\x00\x01\x00\x00' + b'\xff' * 40, b'\x07\x07'):
        pub_odom.publish(junk)  # bytes: published as they are
    assert spin_until(executor, lambda: controller.odometry_undecodable == 2)
    assert not commands
    odom = Odometry()
    odom.pose.pose.orientation.w = 1.0
    pub_odom.publish(odom)
    assert spin_until(executor, lambda: commands)
    assert not controller.core.in_failsafe


@pytest.mark.parametrize(
    ('override', 'message'),
    [('attitude_bandwidth:=19.0', 'motor_gain'), ('max_speed:=0.0', 'max_speed'),
     ('vehicle_file:=/nonexistent.yaml', 'vehicle_file')],
)  # fmt: skip
def test_bad_parameters_exit_2_with_one_line(override, message, capsys):
    from quad_controller.controller_node import main

    code = main(['quad_controller_node', '--ros-args', '-p', override])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert message in err and len(err.splitlines()) == 1 and 'Traceback' not in err


def test_odometry_that_stops_engages_the_failsafe_on_sim_time(graph):
    controller, probe, executor = graph
    commands = []
    probe.create_subscription(JointState, topics.ROTOR_SPEED_CMD, commands.append, qos.CONTROL)
    pub_clock = probe.create_publisher(Clock, topics.CLOCK, qos.CONTROL)
    pub_odom = probe.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
    pub_plan = probe.create_publisher(Path, topics.PLAN, qos.LATCHED)
    pub_plan.publish(path_message([(0.0, 0.0, 1.0), (2.0, 0.0, 1.0)]))
    assert spin_until(executor, lambda: controller.core.plan is not None)
    odom = Odometry()
    odom.pose.pose.orientation.w = 1.0
    odom.pose.pose.position.z = 1.0
    clock = Clock()
    for k in range(60):  # odometry for 0.1 s, then only the clock, to 0.6 s
        clock.clock.sec, clock.clock.nanosec = divmod(k * ODOM_PERIOD_NS, 1_000_000_000)
        pub_clock.publish(clock)
        if k <= 10:
            odom.header.stamp = clock.clock
            pub_odom.publish(odom)
        spin_until(executor, lambda: False, 0.01)
    assert spin_until(executor, lambda: controller.core.in_failsafe)
    assert spin_until(executor, lambda: any(to_ns(c.header.stamp) > 200_000_000 for c in commands))
    hover = VehicleParams().hover_rotor_speed
    late = [c for c in commands if to_ns(c.header.stamp) > 100_000_000]
    assert late and min(to_ns(c.header.stamp) for c in late) > 200_000_000  # after the timeout
    for c in late:
        assert list(c.velocity) == pytest.approx([hover] * 4, abs=1e-9)


def odometry_at(x, y, z):
    odom = Odometry()
    odom.header.frame_id = topics.ODOM_FRAME
    odom.child_frame_id = topics.BODY_FRAME
    odom.pose.pose.position.x, odom.pose.pose.position.y, odom.pose.pose.position.z = x, y, z
    odom.pose.pose.orientation.w = 1.0
    return odom


def test_a_flood_of_refused_plans_gives_one_warning_and_the_vehicle_holds(paper_graph, capfd):
    controller, probe, executor = paper_graph
    commands = []
    probe.create_subscription(JointState, topics.ROTOR_SPEED_CMD, commands.append, qos.CONTROL)
    pub_clock = probe.create_publisher(Clock, topics.CLOCK, qos.CONTROL)
    pub_odom = probe.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
    pub_plan = probe.create_publisher(Path, topics.PLAN, qos.LATCHED)
    assert spin_until(executor, lambda: pub_plan.get_subscription_count() >= 1)
    # The paper's start, at rest (no plan yet: wait_for_plan sends nothing).
    odom, clock = odometry_at(0.98, 5.26, 1.0), Clock()

    def send(ns):
        clock.clock.sec, clock.clock.nanosec = divmod(ns, 1_000_000_000)
        odom.header.stamp = clock.clock
        pub_clock.publish(clock)
        pub_odom.publish(odom)

    send(0)
    spin_until(executor, lambda: False, 0.2)
    assert not commands
    for k in range(1, 51):  # each one taken (the subscription keeps the newest only)
        pub_plan.publish(path_message([(1e9, 1e9, 1.0)]))
        assert spin_until(executor, lambda n=k: controller.core.plans_refused == n)
    assert controller.core.plan is None and controller.core.refusals == {'out_of_bounds': 50}
    # A refused plan still ends the wait: the vehicle holds where it is, in closed loop.
    for k in range(1, 11):
        send(k * ODOM_PERIOD_NS)
        assert spin_until(executor, lambda n=k: controller.odometry_received == n + 1)
    assert spin_until(executor, lambda: len(commands) >= 5)
    assert controller.core.trajectory is None
    assert controller.core.reference(0.1).position.tolist() == [0.98, 5.26, 1.0]
    hover = VehicleParams().hover_rotor_speed
    assert commands[-1].velocity.tolist() == pytest.approx([hover] * 4, abs=1.0)
    warnings = [line for line in capfd.readouterr().err.splitlines() if 'plan refused' in line]
    assert len(warnings) == 1, warnings
    assert (
        'outside the field [0, 14] x [0, 6]' in warnings[0] and 'holding position' in warnings[0]
    )


def test_a_plan_through_an_obstacle_is_refused_and_the_previous_plan_flown(paper_graph):
    controller, probe, executor = paper_graph
    trajectories = []
    probe.create_subscription(
        MultiDOFJointTrajectory, topics.TRAJECTORY, trajectories.append, qos.LATCHED
    )
    pub_clock = probe.create_publisher(Clock, topics.CLOCK, qos.CONTROL)
    pub_odom = probe.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
    pub_plan = probe.create_publisher(Path, topics.PLAN, qos.LATCHED)
    assert spin_until(executor, lambda: pub_odom.get_subscription_count() >= 1)
    odom, clock = odometry_at(1.0, 1.0, 1.0), Clock()
    clock.clock.sec = 0
    odom.header.stamp = clock.clock
    pub_clock.publish(clock)
    pub_odom.publish(odom)
    # Clear of every obstacle of the paper's field: flown.
    pub_plan.publish(path_message([(1.0, 1.0, 1.0), (5.0, 1.0, 1.0)]))
    assert spin_until(executor, lambda: controller.core.trajectory is not None)
    assert spin_until(executor, lambda: trajectories)
    flown = controller.core.trajectory
    # Straight through the obstacle 'left' (centre (2.97, 2.97), radius 0.7): refused.
    pub_plan.publish(path_message([(1.0, 1.0, 1.0), (2.97, 2.97, 1.0), (5.0, 4.0, 1.0)]))
    assert spin_until(executor, lambda: controller.core.plans_refused == 1)
    assert controller.core.refusals == {'obstacle': 1}
    assert controller.core.trajectory is flown
    assert controller.core.plan[-1].tolist() == [5.0, 1.0, 1.0]
    spin_until(executor, lambda: False, 0.2)
    assert len(trajectories) == 1  # no new trajectory went out


def sync_answer(check_ms: int, replanned: bool, next_ms: int | None = None) -> str:
    ms = 1_000_000
    effective = (check_ms + 100) * ms if check_ms else 0
    return SyncAnswer(
        check_ns=check_ms * ms,
        input_ns=check_ms * ms,
        effective_ns=effective,
        replanned=replanned,
        next_check_ns=(check_ms + 500) * ms if next_ms is None else next_ms * ms,
        latency_ns=100 * ms,
        plan_id=1 if replanned else None,
    ).to_json()


def test_replan_sync_switches_to_a_plan_exactly_at_its_stamp():
    """replan_sync: no command at or after a check's hold time (0.6 s for the check at
    0.5 s) before the planner's answer; the plan stamped 0.6 s, received early, is held and
    flown from the odometry stamped 0.6 s on; an answer without a plan lets time go on."""
    context, nodes = make_graph(plan_world_check=False, replan_sync=True)
    controller, probe, executor = nodes
    try:
        commands, trajectories = [], []
        probe.create_subscription(JointState, topics.ROTOR_SPEED_CMD, commands.append, qos.CONTROL)
        probe.create_subscription(
            MultiDOFJointTrajectory, topics.TRAJECTORY, trajectories.append, qos.LATCHED
        )
        pub_clock = probe.create_publisher(Clock, topics.CLOCK, qos.CONTROL)
        pub_odom = probe.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
        pub_plan = probe.create_publisher(Path, topics.PLAN, qos.LATCHED)
        pub_sync = probe.create_publisher(String, topics.PLANNER_SYNC, qos.SYNC)
        assert spin_until(
            executor,
            lambda: (
                pub_odom.get_subscription_count() >= 1 and pub_sync.get_subscription_count() >= 1
            ),
        )
        odom = Odometry()
        odom.header.frame_id = topics.ODOM_FRAME
        odom.child_frame_id = topics.BODY_FRAME
        odom.pose.pose.position.x = odom.pose.pose.position.y = odom.pose.pose.position.z = 1.0
        odom.pose.pose.orientation.w = 1.0
        clock = Clock()

        def send(ms: int) -> None:
            clock.clock.sec, clock.clock.nanosec = divmod(ms * 1_000_000, 1_000_000_000)
            odom.header.stamp = clock.clock
            pub_clock.publish(clock)
            pub_odom.publish(odom)

        def stamps() -> list[int]:
            return [to_ns(c.header.stamp) // 1_000_000 for c in commands]

        pub_plan.publish(path_message([(1.0, 1.0, 1.0), (3.0, 1.0, 1.0)]))  # stamp 0
        assert spin_until(executor, lambda: controller.core.plan is not None)
        send(0)
        spin_until(executor, lambda: False, 0.3)
        assert not commands, 'answered t = 0 before the start-up answer'
        pub_sync.publish(String(data=sync_answer(0, True)))
        assert spin_until(executor, lambda: stamps() == [0])
        for ms in range(20, 600, 20):  # up to the hold time of the check at 0.5 s
            send(ms)
            assert spin_until(executor, lambda m=ms: stamps()[-1:] == [m]), ms
        # The plan of the check at 0.5 s comes early, stamped 0.6 s: held.
        new_plan = path_message([(1.2, 1.0, 1.0), (1.2, 3.0, 1.0)])
        new_plan.header.stamp.nanosec = 600_000_000
        pub_plan.publish(new_plan)
        spin_until(executor, lambda: False, 0.2)
        assert controller.core.plan[-1].tolist() == [3.0, 1.0, 1.0]
        count = len(trajectories)
        send(600)
        spin_until(executor, lambda: False, 0.3)
        assert stamps()[-1] == 580, 'answered 0.6 s before the answer to the check at 0.5 s'
        pub_sync.publish(String(data=sync_answer(500, True)))
        assert spin_until(executor, lambda: stamps()[-1] == 600)
        assert controller.core.plan[-1].tolist() == [1.2, 3.0, 1.0]
        assert spin_until(executor, lambda: len(trajectories) > count)
        switched = to_ns(trajectories[-1].header.stamp)
        assert 580_000_000 < switched <= 600_000_000  # at the plan's stamp (its 10 ms grid)
        # The next check answered without a plan: time goes on, the trajectory stays.
        pub_sync.publish(String(data=sync_answer(1000, False)))
        for ms in range(620, 1200, 20):
            send(ms)
            assert spin_until(executor, lambda m=ms: stamps()[-1:] == [m]), ms
        assert len(trajectories) == count + 1
        # A malformed answer is refused and counted, and waits on nothing.
        pub_sync.publish(String(data='{"check_ns": "soon"}'))
        assert spin_until(executor, lambda: controller.answers.refused == 1)
    finally:
        close_graph(context, nodes)


def test_a_mover_on_world_obstacles_makes_an_evasive_action_on_quad_evasion(graph):
    """The controller holds (a one-point plan) at (8, 3); a mover comes at it on
    world/obstacles: the reference is moved away and quad/evasion has the action."""

    from std_msgs.msg import String
    from visualization_msgs.msg import MarkerArray

    from apf_world.markers import obstacle_markers
    from apf_world.scenario import Obstacle

    controller, probe, executor = graph
    events, references = [], []
    probe.create_subscription(String, topics.EVASION, events.append, qos.EVENTS)
    probe.create_subscription(
        MultiDOFJointTrajectory, topics.REFERENCE, references.append, qos.CONTROL
    )
    pub_clock = probe.create_publisher(Clock, topics.CLOCK, qos.CONTROL)
    pub_odom = probe.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
    pub_plan = probe.create_publisher(Path, topics.PLAN, qos.LATCHED)
    pub_world = probe.create_publisher(MarkerArray, topics.WORLD_OBSTACLES, qos.LATCHED)
    assert spin_until(
        executor,
        lambda: pub_odom.get_subscription_count() >= 1 and pub_world.get_subscription_count(),
    )
    mover = Obstacle(
        'mover', 1.0, center=np.array([9.6, 3.0]), radius=0.4, velocity=np.array([-0.8, 0.0])
    )
    pub_world.publish(obstacle_markers((mover,), 3.0, stamp_ns=0))
    pub_plan.publish(path_message([(8.0, 3.0, 1.0)]))
    assert spin_until(executor, lambda: controller.core.plan is not None)
    odom = Odometry()
    odom.header.frame_id = topics.ODOM_FRAME
    odom.child_frame_id = topics.BODY_FRAME
    odom.pose.pose.position.x, odom.pose.pose.position.y, odom.pose.pose.position.z = (
        8.0, 3.0, 1.0
    )  # fmt: skip
    odom.pose.pose.orientation.w = 1.0
    clock = Clock()
    for k in range(60):  # 0.6 s: the mover comes from 0.88 m to 0.4 m off the surface
        clock.clock.sec, clock.clock.nanosec = divmod(k * 2 * ODOM_PERIOD_NS, 1_000_000_000)
        odom.header.stamp = clock.clock
        pub_clock.publish(clock)
        pub_odom.publish(odom)
        assert spin_until(executor, lambda n=k: controller.odometry_received == n + 1)
    assert spin_until(executor, lambda: len(events) >= 1)
    record = evasion.decode(events[0].data)
    assert record['kind'] == 'evasion_start' and record['obstacle'] == 'mover'
    assert record['action'] == 1 and 0.0 <= record['stamp'] < 0.6
    assert record['closing_speed_mps'] == pytest.approx(0.8)
    # The reference now asks to move away (-x), where the hold asked nothing. (Held still by
    # the test's odometry, the vehicle can no longer side-step a mover 0.4 m off: the
    # escape check's prediction leaves it straight back.)
    assert spin_until(executor, lambda: len(references) >= 60)
    a = references[-1].points[0].accelerations[0].linear
    assert a.x < -0.3 and math.hypot(a.x, a.y) <= 2.5 + 1e-9
    # The world is read from its bytes: bytes that are no MarkerArray's are counted and
    # ignored, and the mover stays where the last good message had it.
    seen = controller.core.evasion is not None
    for hostile in (b'', b'\x00\x01\x00\x00\xff\xff\xff\xff', bytes(range(256))):
        controller._on_world(hostile)
    assert controller.worlds_undecodable == 3 and seen


SENSED = """
name: sensed
field: {size: [8.0, 4.0]}
start: [1.0, 2.0]
goal: [7.0, 2.0]
obstacles:
  - name: block
    polygon: [[3.6, 1.2], [4.2, 1.2], [4.2, 2.8], [3.6, 2.8]]
planner: {robot_radius: 0.37}
sensing: {mode: lidar, beams: 180, range: 6.0, rate: 10.0, noise: 0.0, seed: 5}
"""


def test_on_the_scans_the_reactive_layer_has_the_nearest_returns_of_the_step_s_scan(tmp_path):
    """sensing: lidar, replan_sync: the odometry stamped t waits for the scan of t; the
    reactive layer then has that scan's nearest returns (the block 0.6 m ahead), not the
    block the controller is told nothing of."""
    from sensor_msgs.msg import LaserScan

    from apf_world.lidar import NEAREST_RETURNS, nearest_returns, scan_world
    from apf_world.scenario import load_scenario
    from apf_world.world import World

    path = tmp_path / 'sensed.yaml'
    path.write_text(SENSED)
    scenario = load_scenario(path)
    settings = scenario.sensing.lidar_settings()
    context, nodes = make_graph(scenario_file=str(path), replan_sync=True)
    controller, probe, executor = nodes
    try:
        commands = []
        probe.create_subscription(JointState, topics.ROTOR_SPEED_CMD, commands.append, qos.CONTROL)
        pub_clock = probe.create_publisher(Clock, topics.CLOCK, qos.CONTROL)
        pub_odom = probe.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
        pub_plan = probe.create_publisher(Path, topics.PLAN, qos.LATCHED)
        pub_sync = probe.create_publisher(String, topics.PLANNER_SYNC, qos.SYNC)
        pub_scan = probe.create_publisher(LaserScan, topics.SCAN, qos.STREAM)
        assert spin_until(
            executor,
            lambda: min(p.get_subscription_count() for p in (pub_odom, pub_sync, pub_scan)) >= 1,
        )
        odom = Odometry()
        odom.header.frame_id = topics.ODOM_FRAME
        odom.child_frame_id = topics.BODY_FRAME
        odom.pose.pose.position.x, odom.pose.pose.position.y = 3.0, 2.0
        odom.pose.pose.position.z = 1.0
        odom.pose.pose.orientation.w = 1.0
        clock = Clock()

        def send(ms: int) -> None:
            clock.clock.sec, clock.clock.nanosec = divmod(ms * 1_000_000, 1_000_000_000)
            odom.header.stamp = clock.clock
            pub_clock.publish(clock)
            pub_odom.publish(odom)

        def scan(ms: int):
            taken = scan_world(World(scenario, 0.3), settings, (3.0, 2.0, 1.0), 0.0, ms * 1e-3)
            msg = LaserScan()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ms * 10**6, 10**9)
            msg.header.frame_id = topics.LASER_FRAME
            msg.angle_min, msg.angle_increment = settings.angle_min, settings.angle_increment
            msg.range_min, msg.range_max = settings.range_min, settings.range_max
            msg.ranges = taken.ranges.astype(np.float32).tolist()
            pub_scan.publish(msg)
            return taken

        def stamps() -> list[int]:
            return [to_ns(c.header.stamp) // 1_000_000 for c in commands]

        pub_plan.publish(path_message([(3.0, 2.0, 1.0), (3.0, 3.0, 1.0)]))
        assert spin_until(executor, lambda: controller.core.plan is not None)
        pub_sync.publish(String(data=sync_answer(0, True)))
        send(0)
        spin_until(executor, lambda: False, 0.3)
        assert not commands, 'answered t = 0 before the scan stamped 0'
        first = scan(0)
        assert spin_until(executor, lambda: stamps() == [0])
        held = controller.core.obstacles.at(0.0)
        expected = nearest_returns(first, scenario.planner.repulsive_gain)
        assert len(held) == len(expected) == NEAREST_RETURNS
        for got, want in zip(held, expected, strict=True):
            assert got.name == want.name and got.radius == want.radius
            np.testing.assert_allclose(got.center, want.center, atol=1e-6)  # float32 ranges
        assert min(o.center[0] for o in held) == pytest.approx(3.6, abs=0.02)
        assert 'block' not in {o.name for o in held}  # told nothing of the world
        for ms in (20, 40, 60, 80):  # the scan of 0 holds until the one of 100 ms
            send(ms)
            assert spin_until(executor, lambda m=ms: stamps()[-1:] == [m]), ms
        send(100)
        spin_until(executor, lambda: False, 0.3)
        assert stamps()[-1] == 80, 'answered 0.1 s before the scan stamped 0.1 s'
        scan(100)
        assert spin_until(executor, lambda: stamps()[-1] == 100)
        assert controller._scans.taken == 2 and controller._scans.refused == 0
    finally:
        close_graph(context, nodes)
