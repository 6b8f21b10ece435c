"""quad_sim_node with an odometry sensor (beyond the paper): quad/odom is what the sensor
hands out (noisy, late, at its rate, some lost), the truth beside it on quad/odom_truth,
the wind on world/wind; lockstep waits only for the commands that answer odometry; the
parameters and their refusals."""

import time

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from apf_common import qos, topics
from apf_common.params import ParameterError
from apf_world.odometry import OdometrySettings
from quad_model.vehicle import VehicleParams
from quad_sim.odometry_sensor import OdometrySensor
from quad_sim.sim_node import SimNode

pytestmark = pytest.mark.ros
HOVER = VehicleParams().hover_rotor_speed
STILL = """
name: sensed
field: {size: [10.0, 8.0]}
start: [2.0, 2.0]
goal: [8.0, 6.0]
"""
SENSOR = {'position_noise': 0.01, 'delay': 0.02, 'rate': 50, 'drop': 0.2, 'seed': 3}
NOISY = STILL + (
    'aerodynamics: true\nwind: {velocity: [6.0, 0.0, 0.0]}\n'
    'odometry: {position_noise: 0.01, delay: 0.02, rate: 50, drop: 0.2, seed: 3}\n'
)


def _sim(context, tmp_path, text, **params):
    path = tmp_path / 'scenario.yaml'
    path.write_text(text)
    overrides = [Parameter('scenario_file', value=str(path))]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return SimNode(context=context, parameter_overrides=overrides)


def _s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class Controller(Node):
    """Answers each quad/odom with hover stamped with its stamp; records the truth and the
    wind."""

    def __init__(self, context) -> None:
        super().__init__('sensed_probe', context=context)
        self.odom, self.truth, self.wind = [], [], []
        self.pub = self.create_publisher(JointState, topics.ROTOR_SPEED_CMD, qos.CONTROL)
        self.create_subscription(Odometry, topics.ODOM, self._on_odom, qos.STREAM)
        self.create_subscription(Odometry, topics.ODOM_TRUTH, self.truth.append, qos.STREAM)
        self.create_subscription(Vector3Stamped, topics.WIND, self.wind.append, qos.STREAM)

    def _on_odom(self, msg: Odometry) -> None:
        self.odom.append(msg)
        cmd = JointState(name=list(topics.ROTOR_NAMES), velocity=[HOVER] * 4)
        cmd.header.stamp = msg.header.stamp
        self.pub.publish(cmd)


def _spin_until(context, nodes, condition, timeout=30.0) -> None:
    executor = SingleThreadedExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    deadline = time.monotonic() + timeout
    try:
        while not condition() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
    assert condition(), 'timed out'


def test_in_lockstep_quad_odom_is_the_sensors_and_the_truth_and_wind_go_beside(context, tmp_path):
    gate = 'sensed_probe:quad/odom sensed_probe:quad/odom_truth sensed_probe:world/wind'
    sim = _sim(context, tmp_path, NOISY, lockstep=True, real_time_factor=0.0, start_gate=gate)
    probe = Controller(context)
    try:
        _spin_until(context, [sim, probe], lambda: len(probe.truth) > 80)
        truth = {round(_s(m.header.stamp) * 100): m for m in probe.truth}
        assert sorted(truth)[:80] == list(range(80))  # every period
        # The core's sensor with the same settings hands out these measurements.
        sensor = OdometrySensor(OdometrySettings(**SENSOR), 0.01)
        expected = []
        for k in range(80):
            m = truth[k].pose.pose.position
            sample = sensor.sense(k * 0.01, np.array([m.x, m.y, m.z]), np.zeros(3), np.eye(3),
                                  np.zeros(3))  # fmt: skip
            if sample is not None:
                expected.append((round(sample.stamp * 100), sample.position))
        sensed = {round(_s(m.header.stamp) * 100): m for m in probe.odom}
        assert [k for k, _ in expected] == sorted(k for k in sensed if k <= expected[-1][0])
        assert all(k % 2 == 0 for k in sensed) and len(expected) < 40  # 50 Hz, some lost
        for k, position in expected:
            m = sensed[k]
            got = [m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
            assert got == pytest.approx(position.tolist(), abs=1e-12)
            assert m.pose.covariance[0] == pytest.approx(1e-4) and m.pose.covariance[21] == 0.0
            assert m.header.frame_id == truth[k].header.frame_id == 'odom'
            assert m.child_frame_id == truth[k].child_frame_id == 'base_link'
        # The periods without odometry were integrated with the held command, no timeout.
        assert sim.timeouts == 0
        wind = {round(_s(m.header.stamp) * 100): m for m in probe.wind}
        assert sorted(wind)[:80] == list(range(80))
        assert wind[40].header.frame_id == 'map'
        assert (wind[40].vector.x, wind[40].vector.y, wind[40].vector.z) == (6.0, 0.0, 0.0)
    finally:
        sim.destroy_node()
        probe.destroy_node()


def test_a_perfect_sensor_publishes_no_truth_and_still_air_no_wind(context, tmp_path):
    sim = _sim(context, tmp_path, STILL)
    try:
        assert sim.odometry.perfect
        assert sim.count_publishers(topics.ODOM_TRUTH) == 0
        assert sim.count_publishers(topics.WIND) == 0
        assert list(sim.links[0].odom.pose.covariance) == [0.0] * 36
    finally:
        sim.destroy_node()


def test_the_parameters_override_the_scenarios_odometry(context, tmp_path):
    sim = _sim(context, tmp_path, NOISY, odom_position_noise=0.0, odom_delay=0.05, odom_seed=9)
    try:
        s = sim.odometry
        assert (s.position_noise, s.delay, s.rate, s.drop, s.seed) == (0.0, 0.05, 50.0, 0.2, 9)
        assert sim.links[0].sensing.sensor.delay_periods == 5
    finally:
        sim.destroy_node()


@pytest.mark.parametrize(
    ('params', 'message'),
    [
        ({'odom_delay': 0.025}, r'odometry\.delay: 0\.025 s is not a whole number .* odom_delay'),
        ({'odom_sensor_rate': 30.0}, r'30 Hz does not divide .* odom_sensor_rate'),
        ({'odom_sensor_rate': 200.0}, r'200 Hz is above the odometry rate 100 Hz'),
        ({'odom_drop': 1.0}, r'odom_drop: 1 is not a probability'),
        ({'odom_position_noise': 2.0}, 'odom_position_noise'),
        ({'odom_seed': 2**32}, 'odom_seed'),
        ({'odom_attitude_noise': 1}, 'odom_attitude_noise'),
    ],
)
def test_a_bad_odometry_parameter_is_refused(context, tmp_path, params, message):
    with pytest.raises(ParameterError, match=message):
        _sim(context, tmp_path, STILL, **params)


FLEET = """
name: sensed_fleet
field: {size: [14.0, 6.0]}
aerodynamics: true
odometry: {position_noise: 0.02, seed: 5}
vehicles:
  - {name: uav1, start: [1.0, 1.0], goal: [13.0, 5.0]}
  - {name: uav2, start: [13.0, 5.0], goal: [1.0, 1.0]}
"""


def test_a_fleets_vehicles_each_have_a_sensor_of_their_own_and_their_truth(context, tmp_path):
    sim = _sim(context, tmp_path, FLEET, real_time_factor=0.0)
    try:
        names = {t for t, _ in sim.get_topic_names_and_types()}
        assert {'/uav1/quad/odom_truth', '/uav2/quad/odom_truth', '/world/wind'} <= names
        assert '/uav1/world/wind' not in names  # one air for all
        a, b = (link.sensing for link in sim.links)
        sim._advance_period()
        # The same seed, two streams: independent noise about each vehicle's truth.
        errors = []
        for sensing in (a, b):
            sensed = sensing.odom.pose.pose.position
            truth = sensing.truth.pose.pose.position
            errors.append((sensed.x - truth.x, sensed.y - truth.y))
            assert sensing.odom.header.frame_id == sensing.truth.header.frame_id
        assert errors[0] != errors[1] and all(0.0 < abs(e) < 0.1 for e in errors[0])
        assert a.odom.header.frame_id == 'uav1/odom' and b.odom.header.frame_id == 'uav2/odom'
    finally:
        sim.destroy_node()
